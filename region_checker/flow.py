"""Validated integration of a sampled-data closed loop: ẋ = f(x, u), u = k(x_k) held over each tick.

A set of states is kept in Lohner's form X = {c + A r : r ∈ R} (c a point, A a float matrix, R an
interval vector), which follows a contracting or rotating flow without the box-wrapping blow-up of
plain interval arithmetic. One tick of length h maps x to

    Φ(x) = ψ(x, k(x)) + ρ,   ψ(x, u) = x + h f + h²/2 (f_x f),   ρ ∈ h³/6 · (f_x (f_x f))(B, U)

(Taylor's theorem with the Lagrange remainder, u constant over the tick), where B is an a-priori
enclosure of every solution over [0, h] from the hull of X — proved by the Picard test
hull(X) + [0, h]·f(B, U) ⊆ B — and U = k(hull(X)). The mean-value form

    Φ(X) ⊆ ψ(c, k(c)) + ρ + DΦ(hull X)·A·R,   DΦ = ψ_x + ψ_u · ∂k

needs k Lipschitz on the set: Min, Max and |·| (sat, clip, the braking filter) enter through the
hull of their one-sided gradients (Clarke's generalized Jacobian); an if-then-else is split into its
smooth branches, and a set whose condition is undecided is carried on under every branch that can
be taken (the true image lies in their union). Every operation rounds outward
(:mod:`region_checker.interval`); the QR re-orthogonalisation uses a float matrix whose inverse is
enclosed rigorously (a Neumann bound on I − Aᵀ·A).

Limits, in plain words: the dynamics must be smooth (sin, cos, polynomials, exp; no |·|, Min, Max or
if-then-else in f itself); a set that straddles the jump of a ``wrap`` in k, or whose enclosure
cannot be proved, is lost (reported); the method is first-order in the set's size, so large start
sets must be split — :func:`reach_avoid` does that and reports the fraction of volume it proved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker import interval as iv
from region_checker.clarke import ClarkeGradient, Truth, box_truth, smooth_pieces
from region_checker.evaluate import IntervalEvaluator, UnsupportedExpression
from region_checker.interval_linalg import Array, imatmul, imatvec, inverse_enclosure, point

LOST = ("", "the controller may jump inside the set (a wrap, sign or square root at 0)",
        "no a-priori enclosure over the tick (Picard test failed)", "the enclosure is no longer finite")
NOT_SMOOTH = (sp.Abs, sp.Min, sp.Max, sp.Piecewise, sp.sign, sp.atan2, sp.floor, sp.ceiling)


# --- one tick ---------------------------------------------------------------------------------------
@dataclass
class Sets:
    """N sets c + A·R, with the start box each came from."""

    c: Array                 # (N, n)
    A: Array                 # (N, n, n)
    R: iv.Interval           # (N, n) each
    origin: NDArray[np.int64]
    # log-volume the set would have if the enclosure added nothing since its last split (the
    # exact flow's volume change is ∫ log|det DΦ|); the excess over it is the overestimation.
    ref: Array

    def __len__(self) -> int:
        return len(self.c)

    def take(self, idx: NDArray[np.int64]) -> "Sets":
        return Sets(self.c[idx], self.A[idx], (self.R[0][idx], self.R[1][idx]), self.origin[idx], self.ref[idx])

    def log_volume(self) -> Array:
        # A is orthogonal (or the identity), so the volume is that of R.
        # Widths below 1e-6 (a coordinate fixed at its start, the rounding on it) do not count.
        return np.sum(np.log(np.maximum(self.R[1] - self.R[0], 1e-6)), axis=1)

    def hull(self) -> iv.Interval:
        lo, hi = imatvec(point(self.A), self.R)
        return iv.add(point(self.c), (lo, hi))

    @staticmethod
    def of_boxes(lo: Array, hi: Array, origin: NDArray[np.int64]) -> "Sets":
        c = (lo + hi) / 2
        rlo, rhi = iv.sub(point(lo), point(c)), iv.sub(point(hi), point(c))
        n, d = lo.shape
        out = Sets(c, np.broadcast_to(np.eye(d), (n, d, d)).copy(), (rlo[0], rhi[1]), origin, np.zeros(n))
        out.ref = out.log_volume()
        return out

    @staticmethod
    def concat(parts: list["Sets"]) -> "Sets":
        return Sets(np.concatenate([p.c for p in parts]), np.concatenate([p.A for p in parts]),
                    (np.concatenate([p.R[0] for p in parts]), np.concatenate([p.R[1] for p in parts])),
                    np.concatenate([p.origin for p in parts]), np.concatenate([p.ref for p in parts]))


class SampledLoop:
    """The tick map of ẋ = f(x, u) with u = k(x) sampled and held (zero-order hold) for ``h``."""

    def __init__(self, states: Sequence[sp.Symbol], dynamics: Sequence[Any], inputs: Sequence[sp.Symbol],
                 controls: Sequence[Any], h: float):
        self.states = list(states)
        self.inputs = list(inputs)
        self.h = float(h)
        for e in dynamics:
            if any(isinstance(a, NOT_SMOOTH) for a in sp.preorder_traversal(e)):
                raise UnsupportedExpression(f"the dynamics are not smooth: {sp.sstr(e)}")
        x = sp.Matrix(self.states)
        f = sp.Matrix(list(dynamics))
        fx = f.jacobian(x)
        g2 = fx * f
        g3 = g2.jacobian(x) * f
        hh = sp.Float(self.h, 30)   # the float tick, exactly
        psi = x + hh * f + hh**2 / 2 * g2
        self.f = list(f)
        self.g3 = list(g3)
        self.psi = list(psi)
        self.psi_x = [[psi[i].diff(s) for s in self.states] for i in range(len(self.states))]
        self.psi_u = [[psi[i].diff(u) for u in self.inputs] for i in range(len(self.states))]
        self.pieces = smooth_pieces(list(controls))

    def _evaluator(self, box: iv.Interval, U: list[iv.Interval] | None = None) -> IntervalEvaluator:
        lo, hi = box
        boxes = {s: (lo[:, j], hi[:, j]) for j, s in enumerate(self.states)}
        if U is not None:
            boxes.update({u: U[j] for j, u in enumerate(self.inputs)})
        return IntervalEvaluator(boxes, len(lo))

    def piece_truth(self, box: iv.Interval) -> list[Truth]:
        ev = self._evaluator(box)
        return [box_truth(cond, ev) for cond, _ in self.pieces]

    def step(self, sets: Sets, piece: int) -> tuple[Sets, iv.Interval, NDArray[np.int64]]:
        """One tick under the piece's controller: the new sets, the a-priori enclosure of the flow
        over the tick (N, n) and per set why its step is not proved (an index into
        :data:`LOST`; 0: proved)."""
        n, N = len(self.states), len(sets)
        h = self.h
        controls = self.pieces[piece][1]
        X = sets.hull()
        ev = self._evaluator(X)
        grad = ClarkeGradient(ev, self.states)
        U = [ev.value(k) for k in controls]
        Dk = [grad.grad(k) for k in controls]          # m × n intervals
        lost = np.where(grad.jumps, 1, 0)
        # A-priori enclosure over [0, h] (Picard test), widened a few times if needed.
        span = iv.const(0.0, h, N)

        def picard(Bx: iv.Interval) -> iv.Interval:
            evB = self._evaluator(Bx, U)
            fB = [evB.value(fi) for fi in self.f]
            lo = np.stack([iv.add((X[0][:, j], X[1][:, j]), iv.mul(span, fB[j]))[0] for j in range(n)], axis=1)
            hi = np.stack([iv.add((X[0][:, j], X[1][:, j]), iv.mul(span, fB[j]))[1] for j in range(n)], axis=1)
            return lo, hi

        guess = picard(X)
        B = (guess[0].copy(), guess[1].copy())      # the proved enclosure, where ok
        ok = np.zeros(N, dtype=bool)
        for attempt in range(6):
            w = (guess[1] - guess[0]) * (0.1 * 2**attempt) + 1e-12 * (1 + np.abs(guess[0]) + np.abs(guess[1]))
            trial = (guess[0] - w, guess[1] + w)
            image = picard(trial)
            # X + [0, h]·f(T) ⊆ T: every solution stays in T over the tick, hence in the image.
            inside = np.all((image[0] >= trial[0]) & (image[1] <= trial[1]), axis=1) & ~ok
            B = (np.where(inside[:, None], image[0], B[0]), np.where(inside[:, None], image[1], B[1]))
            ok |= inside
            if ok.all():
                break
            guess = (np.minimum(trial[0], image[0]), np.maximum(trial[1], image[1]))
        lost = np.where((lost == 0) & ~ok, 2, lost)
        # Lagrange remainder on B.
        evB = self._evaluator(B, U)
        h3 = iv.div(iv.mul(iv.mul(iv.const(h, h, N), iv.const(h, h, N)), iv.const(h, h, N)), iv.const(6.0, 6.0, N))
        rho = [iv.mul(h3, evB.value(g)) for g in self.g3]
        # ψ at the centre, under the piece's controller at the centre.
        evc = self._evaluator(point(sets.c))
        Uc = [evc.value(k) for k in controls]
        evc2 = self._evaluator(point(sets.c), Uc)
        Z = [iv.add(evc2.value(p), r) for p, r in zip(self.psi, rho)]
        # DΦ on the hull: ψ_x + ψ_u ∂k, with u ranging over U.
        evX = self._evaluator(X, U)
        M_lo = np.empty((N, n, n))
        M_hi = np.empty((N, n, n))
        for i in range(n):
            for j in range(n):
                acc = evX.value(self.psi_x[i][j])
                for q in range(len(self.inputs)):
                    acc = iv.add(acc, iv.mul(evX.value(self.psi_u[i][q]), Dk[q][j]))
                M_lo[:, i, j], M_hi[:, i, j] = acc
        MA = imatmul((M_lo, M_hi), point(sets.A))
        # Lohner: the new axes are the orthogonalised midpoint of M·A, longest image first.
        # An enclosure that blew up gives inf/NaN here; such a set is marked lost below (not finite).
        with np.errstate(invalid="ignore", over="ignore"):
            mid = (MA[0] + MA[1]) / 2
            rad_r = (sets.R[1] - sets.R[0]) / 2
            order = np.argsort(-(np.linalg.norm(mid, axis=1) * rad_r), axis=1)
            ordered = np.take_along_axis(mid, order[:, None, :], axis=2)
            Q, _ = np.linalg.qr(np.where(np.isfinite(ordered), ordered, 0.0))
        Qinv = inverse_enclosure(Q)
        Zlo = np.stack([z[0] for z in Z], axis=1)
        Zhi = np.stack([z[1] for z in Z], axis=1)
        c_new = (Zlo + Zhi) / 2
        offset = iv.sub((Zlo, Zhi), point(c_new))
        R_new = iv.add(imatvec(imatmul(Qinv, MA), sets.R), imatvec(Qinv, offset))
        finite = np.all(np.isfinite(R_new[0]) & np.isfinite(R_new[1]) & np.isfinite(c_new), axis=1)
        lost = np.where((lost == 0) & ~finite, 3, lost)
        with np.errstate(all="ignore"):
            _, logdet = np.linalg.slogdet(np.where(np.isfinite((M_lo + M_hi) / 2), (M_lo + M_hi) / 2, 0.0))
        return Sets(c_new, Q, R_new, sets.origin.copy(), sets.ref + logdet), B, lost


# --- reach-avoid from a union of start boxes --------------------------------------------------------
@dataclass
class ReachResult:
    """Per start box: proved (reached the target within the horizon, stayed), its time, and for
    the others why and when the proof stopped."""

    proved: NDArray[np.bool_]
    time: Array
    reason: list[str]
    ticks: int = 0
    seconds: float = 0.0
    peak_sets: int = 0
    failures: dict[str, int] = field(default_factory=dict)


def _split_grown(sets: Sets, grow: float) -> Sets:
    """Bisect, along its widest generator, every set whose volume exceeds what the exact flow
    would give it by more than the factor ``grow`` since its last split: the mean-value form loses
    in proportion to the set's size, most where a sat or clip switches inside it, so smaller sets
    lose much less. (Growth the flow itself causes, a shear or an unstable direction, splits
    nothing.)"""
    if len(sets) == 0:
        return sets
    actual = sets.log_volume()
    grown = actual - sets.ref > math.log(grow)
    if not grown.any():
        return sets
    idx = np.flatnonzero(grown)
    part = sets.take(idx)
    contribution = np.linalg.norm(part.A, axis=1) * (part.R[1] - part.R[0])
    j = np.argmax(contribution, axis=1)
    rows = np.arange(len(idx))
    mid = (part.R[0][rows, j] + part.R[1][rows, j]) / 2
    low, high = part.take(rows), part.take(rows)
    low.R[1][rows, j] = mid
    high.R[0][rows, j] = mid
    low.ref, high.ref = low.log_volume(), high.log_volume()
    return Sets.concat([sets.take(np.flatnonzero(~grown)), low, high])


def advance(loop: SampledLoop, sets: Sets, stay: Any, grow: float) -> tuple[Sets, list[tuple[NDArray[np.int64], str]]]:
    """One tick for every set: each carried under every controller branch its hull may take,
    checked to stay in ``stay`` over the whole tick (None: no check), then split where the
    enclosure has grown. Returns the new sets and the (origins, reason) of the sets lost."""
    failures: list[tuple[NDArray[np.int64], str]] = []
    X = sets.hull()
    next_parts: list[Sets] = []
    for p, (_, f) in enumerate(loop.piece_truth(X)):
        idx = np.flatnonzero(~f)
        if len(idx) == 0:
            continue
        part = sets.take(idx)
        new, B, lost = loop.step(part, p)
        for code in np.unique(lost[lost > 0]):
            failures.append((part.origin[lost == code], LOST[code]))
        ok = lost == 0
        if stay is not None:
            inside, _ = box_truth(stay, loop._evaluator(B))
            failures.append((part.origin[ok & ~inside], "not proved to stay where it must"))
            ok &= inside
        next_parts.append(new.take(np.flatnonzero(ok)))
    out = Sets.concat(next_parts) if next_parts else sets.take(np.zeros(0, dtype=np.int64))
    return _split_grown(out, grow), failures


def track(loop: SampledLoop, lo: Array, hi: Array, ticks: int, grow: float = 2.0,
          max_sets: int = 64) -> list[list[iv.Interval]]:
    """The hulls of the sets enclosing every trajectory from the box [lo, hi] (one row), tick by
    tick, until ``ticks`` or until a set is lost or there are more than ``max_sets``."""
    sets = Sets.of_boxes(lo[None, :], hi[None, :], np.zeros(1, dtype=np.int64))
    out = [[sets.hull()]]
    for _ in range(ticks):
        sets, failures = advance(loop, sets, None, grow)
        if any(len(o) for o, _ in failures) or len(sets) == 0 or len(sets) > max_sets:
            break
        out.append([sets.hull()])
    return out


def reach_avoid(loop: SampledLoop, lo: Array, hi: Array, target: Any, stay: Any, horizon: float,
                max_sets_per_start: int = 64, grow: float = 2.0) -> ReachResult:
    """From each start box [lo_k, hi_k], prove that every sampled-data trajectory reaches
    ``target`` at a tick within ``horizon``, with the whole flow (between ticks too) in ``stay``
    until then. The proof of a start box is given up when one of its sets is lost, leaves where it
    must stay (undecided counts), or it needs more than ``max_sets_per_start`` sets."""
    t0 = time.perf_counter()
    K = len(lo)
    alive_start = np.ones(K, dtype=bool)
    reach_time = np.zeros(K)
    reason = [""] * K
    sets = Sets.of_boxes(lo, hi, np.arange(K))
    steps = int(math.floor(horizon / loop.h + 1e-9))
    peak = len(sets)
    failures: dict[str, int] = {}

    def fail(origins: NDArray[np.int64], why: str, tick: int) -> None:
        for k in np.unique(origins):
            if alive_start[k]:
                alive_start[k] = False
                reason[k] = f"{why} at t = {tick * loop.h:.2f} s"
                failures[why] = failures.get(why, 0) + 1

    tick = 0
    for tick in range(steps + 1):
        if len(sets) == 0:
            break
        in_target, _ = box_truth(target, loop._evaluator(sets.hull()))
        for k in np.unique(sets.origin[in_target]):
            reach_time[k] = max(reach_time[k], tick * loop.h)
        sets = sets.take(np.flatnonzero(~in_target & alive_start[sets.origin]))
        if len(sets) == 0 or tick == steps:
            break
        sets, lost = advance(loop, sets, stay, grow)
        for origins, why in lost:
            fail(origins, why, tick)
        crowded = np.bincount(sets.origin, minlength=K) > max_sets_per_start
        if crowded.any():
            fail(np.flatnonzero(crowded), f"more than {max_sets_per_start} sets needed (the enclosure grows "
                 "faster than splitting recovers)", tick)
        sets = sets.take(np.flatnonzero(alive_start[sets.origin]))
        peak = max(peak, len(sets))
    if len(sets):
        fail(sets.origin, "target not reached within the horizon", tick)
    proved = alive_start.copy()
    return ReachResult(proved, np.where(proved, reach_time, np.nan), reason, tick, time.perf_counter() - t0,
                       peak, failures)
