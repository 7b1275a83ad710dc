"""A leaf contract for the sampled loop: a ranking certificate's decrease, counted in ticks.

In a spec with a period h, an action's contract ``fts(from = B, certificate = V, decrease = ε)``
is about the loop that runs: the leaf alone, its input u_k = sat(k(x_k)) computed at t_k = k·h and
held until t_{k+1}. It promises that from every x₀ ∈ B the solution stays in B for all time, and
that some tick state x_k with k ≤ N lies in the leaf's success region S (where the tree sees the
success): τ = N·h. An ``exits`` contract promises that within N ticks a tick state is in S or
outside B.

**Rule.** With cl(B) the closure of B:

1. B ∩ F = ∅, proved on cl(B) — a tick state in B never fails;
2. B invariant under the sampled leaf: the one-tick Taylor barrier of the sampled tree-safety rule,
   with the leaf alone active at every tick (dropped for ``exits``);
3. V is C¹ on cl(B) ∖ S and V̇(x) = ∇V(x)·f(x, u(x)) ≤ −ε there: at a tick the held input *is* the
   law, so this is g(x_k, u_k) ≤ −ε for g(y, u) = ∇V(y)·f(y, u);
4. **the drift over a tick** (:func:`tick_decrease`): for a box X of tick states — B's box hull,
   or each box of an adaptive cover of cl(B) ∖ S (the tick states that count) — U_X is the input
   box U narrowed to the interval enclosure of the leaf's held input over X (a closed-form leaf),
   E a box holding every solution over [0, h] from X under any held input of U_X (the Picard test);
   L_j ≥ sup |∂g/∂y_j| and F_j ≥ sup |f_j| on E × U_X, K = Σ_j L_j·F_j, and
   δ = h·(ε − K·h/2) > 0, the least over the boxes;
5. inf V ≥ a and sup V ≤ b on B (intervals on a box cover).

Proof, for a tick from x_k ∈ cl(B) ∖ S, in a box X of the cover: u_k = sat(k(x_k)) ∈ U_X, the
solution stays in E, so |x_j(s) − x_{k,j}| ≤ s·F_j; g(·, u_k) is C¹ on the convex box E, and by
the mean value theorem g(x(s), u_k) ≤ g(x_k, u_k) + K·s ≤ −ε + K·s. Hence
V(x_{k+1}) − V(x_k) = ∫₀ʰ g(x(s), u_k) ds ≤ −ε·h + K·h²/2 = −δ. By (2) every tick state is in B;
if x₀ … x_n are all outside S, then a ≤ V(x_n) ≤ b − n·δ, so n ≤ (b − a)/δ, and some x_k with
k ≤ N = ⌊(b − a)/δ⌋ + 1 lies in S. For ``exits`` the same holds up to the first tick state
outside B. The bounds are taken over the tick length rounded up to a float (E, K), and δ with the
exact period h (δ = h(ε − K·h/2) is not monotone in h). Side conditions, each checked: every input
bounded; V and the dynamics proved analytic on each tick's box E × U (intervals decide every root,
pole, branch cut and kink there: a jump that the derivatives hide, as in wrap or atan(tan x), or V's
singular centre crossed within a tick, is never differentiated across); g 2π-periodic in every
angle it reads; the Picard test closes; ε > K·h/2; tick states outside the domain box are an assumption unless B keeps them inside.
"""

from __future__ import annotations

import heapq
import itertools
import math
from typing import Any

import numpy as np
import sympy as sp

from btlang.check.context import CheckContext
from btlang.check.report import assumed_unknown
from btlang.check.sampled_safety import not_periodic
from region_checker import Result, Verdict
from region_checker.evaluate import UnsupportedExpression, constant_interval, interval_truth, interval_value
from region_checker.sampled_data import apriori_box, smooth_in, smooth_on_box, sup_abs
from region_checker.search import cover, halve_boxes
from region_checker.vector_field import lie_derivative

CLAIM = "V decreases by δ > 0 over every tick from B ∖ S"


REFINED_BOXES = 256  # drift bounds tried on boxes of cl(B) ∖ S, each box with its own one-tick enclosure


def tick_decrease(ctx: CheckContext, V: Any, eps: Any, closed_B: Any, outside: Any, h_up: float,
                  held: list[Any] | None = None) -> Result:
    """Claim 4 of the rule: PROVED with ``extra["delta"]`` (an exact rational δ) and the drift
    bound ``extra["K"]``, or unknown saying which side condition fails. The drift is bounded from
    B's box hull first; when that gives no δ > 0, from each box of a cover of the tick states
    that count, cl(B) ∖ S (``outside``), each with its own one-tick enclosure, and δ is the least.
    ``held``: the leaf's held inputs as expressions of the tick state, when it has a closed form:
    on a box of tick states, the held input lies in their interval enclosure (within the input
    box), which bounds the drift more tightly than the whole input box."""
    spec, D = ctx.spec, ctx.domain
    assert D is not None and spec.period is not None
    missing = [n for n, i in spec.inputs.items() if i.bounds is None]
    if missing:
        return assumed_unknown(CLAIM, f"inputs without bounds ({', '.join(missing)}): the held input's range is "
                                      "what bounds the drift over a tick")
    states = list(D.symbols)
    dynamics = [spec.dynamics[n] for n in spec.states]
    assert [st.symbol for st in spec.states.values()] == states
    g = lie_derivative(V, dict(zip(states, dynamics)))
    if not smooth_in(g):
        return assumed_unknown(CLAIM, f"∇V·f is not smooth in the state ({sp.sstr(g)[:80]}): the drift bound "
                                      "needs it C¹")
    wrapped = not_periodic([g, *dynamics], D)
    if wrapped is not None:
        return assumed_unknown(CLAIM, wrapped)
    lo, hi = cover(closed_B, D)
    if len(lo) == 0:
        return Result(CLAIM, Verdict.PROVED, "B is empty", extra={"delta": sp.oo, "K": 0.0})
    eps_lo = sp.Rational(constant_interval(eps)[0])
    h_exact = spec.period_exact if spec.period_exact is not None else sp.Rational(spec.period)
    drift = _Drift(ctx, V, g, states, dynamics, h_up, held)
    K, why = drift(lo.min(axis=0), hi.max(axis=0))
    where = "on the tick's box"
    if K is None or h_exact * (eps_lo - K * sp.Rational(h_up) / 2) <= 0:
        refined, reason = _refined(drift, outside, D, lambda k: h_exact * (eps_lo - k * sp.Rational(h_up) / 2) > 0,
                                   lambda k: k * sp.Rational(h_up) / 2 <= eps_lo / 4)
        if refined is not None:
            K, why, where = refined, None, "on the worst box of an adaptive cover of cl(B) ∖ S"
        elif K is None:
            why = reason
    if K is None:
        return assumed_unknown(CLAIM, str(why))
    delta = h_exact * (eps_lo - K * sp.Rational(h_up) / 2)
    detail = (f"h = {spec.period:g} s: drift K = Σ sup|∂(∇V·f)/∂x_j|·sup|f_j| ≤ {float(K):.4g} {where}, "
              f"δ = h(ε − K·h/2) = {float(delta):.4g}")
    if delta <= 0:
        hint = f"a period below {float(2 * eps_lo / K):.4g} s, " if K > 0 else ""
        return Result(CLAIM, Verdict.UNKNOWN, "one tick's drift bound", extra={"K": float(K)},
                      detail=f"{detail} ≤ 0: the decrease ε = {float(eps_lo):.4g} does not outlast the drift; "
                             f"{hint}a larger ε or a tighter B is needed")
    return Result(CLAIM, Verdict.PROVED, "one tick's drift bound (mean value over the Picard box)",
                  extra={"delta": delta, "K": float(K)}, detail=detail)


def _refined(drift: _Drift, outside: Any, D: Any, positive: Any, enough: Any) -> tuple[Any, str]:
    """The largest drift over an adaptive cover of the tick states ``outside``: a box whose drift
    leaves δ ≤ 0 (or has no bound: V's centre, say) is halved along its widest coordinate, and a
    half where ``outside`` is certainly false is dropped. (None, why) past REFINED_BOXES boxes.
    Once every box leaves δ > 0, the worst box is split while that lowers the largest drift
    (:func:`_tightened`), until the drift costs at most a quarter of ε (``enough``): N is set by
    the worst box alone, and past that point refining could lower N by a third at most."""
    lo, hi = cover(outside, D, max_boxes=16)
    dlo, dhi = D.float_box
    widths = np.where(dhi > dlo, dhi - dlo, 1.0)
    pending = list(zip(lo, hi))
    done: list[tuple[Any, np.ndarray, np.ndarray]] = []
    reason = ""
    for _ in range(REFINED_BOXES):
        if not pending:
            return _tightened(drift, outside, D, positive, enough, done, widths), ""
        blo, bhi = pending.pop()
        K, why = drift(blo, bhi)
        if K is not None and positive(K):
            done.append((K, blo, bhi))
            continue
        reason = why or "the drift leaves no δ > 0 on some part of cl(B) ∖ S"
        pending += _halves(outside, D, blo, bhi, widths)
    if not pending:
        return _tightened(drift, outside, D, positive, enough, done, widths), ""
    return None, f"{reason} (after {REFINED_BOXES} boxes)"


TIGHTENING_SPLITS = 32  # further splits of the worst box, once every box leaves δ > 0
STALLED_SPLITS = 3       # splits in a row that do not lower a box's bound before it is kept whole


def _halves(outside: Any, D: Any, blo: np.ndarray, bhi: np.ndarray,
            widths: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The two halves of a box along its widest coordinate (relative to the domain), without a half
    where ``outside`` is certainly false: together they cover the box's part of ``outside``."""
    halves = halve_boxes(blo[None, :], bhi[None, :], np.array([int(np.argmax((bhi - blo) / widths))]))
    _, false = interval_truth(outside, list(D.symbols), *halves)
    return [(halves[0][k], halves[1][k]) for k in range(2) if not false[k]]


def _tightened(drift: _Drift, outside: Any, D: Any, positive: Any, enough: Any,
               done: list[tuple[Any, np.ndarray, np.ndarray]], widths: np.ndarray) -> Any:
    """The largest drift over a cover of ``outside`` whose every box leaves δ > 0 (``done``), after
    splitting its worst box while the split lowers that box's bound. A split is kept only when
    both halves have a bound that leaves δ > 0, so the boxes always cover ``outside`` and every
    one of them has a valid bound; a box whose split does not lower its bound is kept whole."""
    if not done:
        return sp.Integer(0)
    order = itertools.count()
    heap = [(-float(K), next(order), 0, K, blo, bhi) for K, blo, bhi in done]
    heapq.heapify(heap)
    final: list[Any] = []
    for _ in range(TIGHTENING_SPLITS):
        if not heap:
            break
        if enough(max([heap[0][3]] + final)):
            break
        _, _, stalls, K, blo, bhi = heapq.heappop(heap)
        parts = [(drift(plo, phi)[0], plo, phi) for plo, phi in _halves(outside, D, blo, bhi, widths)]
        if not all(k is not None and positive(k) for k, _, _ in parts):
            final.append(K)   # a half without a usable bound: this box's own bound stands
            continue
        # A split that does not lower the bound may still set up one that does (a box cut along its
        # other coordinate next); a box whose bound has not fallen in STALLED_SPLITS splits stays.
        stalled = stalls + 1 if max((k for k, _, _ in parts), default=sp.Integer(0)) >= K else 0
        for k, plo, phi in parts:
            if stalled >= STALLED_SPLITS:
                final.append(k)
            else:
                heapq.heappush(heap, (-float(k), next(order), stalled, k, plo, phi))
    return max([K for _, _, _, K, _, _ in heap] + final, default=sp.Integer(0))


class _Drift:
    """K = Σ_j sup|∂g/∂y_j|·sup|f_j| over the one-tick enclosure of a box of tick states, exact
    (a rational built from the outward-rounded float bounds), or None with the reason."""

    def __init__(self, ctx: CheckContext, V: Any, g: Any, states: list[Any], dynamics: list[Any], h_up: float,
                 held: list[Any] | None = None):
        spec = ctx.spec
        self.held = held
        self.V, self.g, self.states, self.dynamics, self.h = V, g, states, dynamics, h_up
        self.inputs = [i.symbol for i in spec.inputs.values()]
        self.u_lo = np.array([constant_interval(i.bounds[0])[0] for i in spec.inputs.values()])  # type: ignore[index]
        self.u_hi = np.array([constant_interval(i.bounds[1])[1] for i in spec.inputs.values()])  # type: ignore[index]
        self.gradient = {s: sp.diff(g, s) for s in states if s in g.free_symbols}

    def held_box(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inputs the leaf can hold from a tick state in [lo, hi]: each held input's interval
        enclosure over the box, within the input box (the whole input box where it has none)."""
        u_lo, u_hi = self.u_lo.copy(), self.u_hi.copy()
        for k, u in enumerate(self.held or []):
            try:
                a, b = interval_value(u, self.states, lo[None, :], hi[None, :])
                a, b = float(np.asarray(a).reshape(-1)[0]), float(np.asarray(b).reshape(-1)[0])
            except (UnsupportedExpression, TypeError, ValueError, ZeroDivisionError):
                continue
            if math.isfinite(a) and math.isfinite(b) and max(a, u_lo[k]) <= min(b, u_hi[k]):
                u_lo[k], u_hi[k] = max(a, u_lo[k]), min(b, u_hi[k])
        return u_lo, u_hi

    def __call__(self, lo: np.ndarray, hi: np.ndarray) -> tuple[Any, str | None]:
        u_lo, u_hi = self.held_box(lo, hi)
        E = apriori_box(self.states, self.dynamics, self.inputs, lo, hi, u_lo, u_hi, self.h)
        if E is None:
            return None, ("no a-priori enclosure of one tick's motion from B (the Picard test does not close: "
                          "shorten the period)")
        symbols = self.states + self.inputs
        box_lo, box_hi = np.concatenate([E[0], u_lo]), np.concatenate([E[1], u_hi])
        rough = smooth_on_box([self.V, *self.dynamics], symbols, box_lo, box_hi)
        if rough is not None:  # V must be C² along the whole tick, in S and outside B too
            return None, f"V and the dynamics are not proved smooth over one tick's box ({rough})"
        K = sp.Integer(0)
        for s, fj in zip(self.states, self.dynamics):
            F = sup_abs(fj, symbols, box_lo, box_hi)
            if F == 0:
                continue  # a coordinate that does not move adds no drift
            L = sup_abs(self.gradient[s], symbols, box_lo, box_hi) if s in self.gradient else 0.0
            if not (math.isfinite(F) and math.isfinite(L)):
                return None, f"no interval bound on the drift of ∇V·f along {s.name} over a tick"
            K += sp.Rational(L) * sp.Rational(F)   # exact products of the floats: no rounding
        return K, None


def ticks_to_success(spread: float, delta: Any) -> int:
    """N = ⌊(b − a)/δ⌋ + 1 ticks, exact (``spread`` ≥ b − a is a float rounded up)."""
    if delta == sp.oo:
        return 0
    return int(sp.floor(sp.Rational(spread) / delta)) + 1
