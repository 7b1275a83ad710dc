"""Bounds for one tick of a sampled-data loop: ẋ = f(x, u) with u held constant for a period h.

Three pieces, each sound with outward-rounded intervals:

* :func:`apriori_box` — a box E that holds every solution over [0, h] from a box D, whatever the
  held input in its box U: the Picard test D + [0, h]·f(E, U) ⊆ E (Picard–Lindelöf: the solution
  cannot leave E before h, so it stays in the image); :func:`apriori_boxes`, the same for many
  boxes at once.
* :func:`sup_abs` — an upper bound of |g| over a box, from intervals on a grid of sub-boxes.
* :func:`smooth_on_box` — the functions a tick's bounds differentiate, proved analytic on the box.
* :func:`certified_exit` — a one-tick exit made rigorous: the validated enclosure of the flow
  from a point under a held input (:class:`region_checker.flow.SampledLoop`) lies, at time t ≤ h,
  entirely where a predicate is certainly true.

The inter-sample rule that uses them (btlang's sampled tree safety) is stated in docs/checks.md.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, UnsupportedExpression, interval_truth
from region_checker.flow import NOT_SMOOTH, SampledLoop, Sets

Array = NDArray[np.float64]

PICARD_ATTEMPTS = 8
MAX_SUP_BOXES = 4096    # sub-boxes sup_abs bounds over, at most MAX_SPLITS per coordinate
MAX_SPLITS = 64
SUP_ROUNDS = 60          # bisection rounds of sup_abs after the grid, at most
SUP_SPLIT_BOXES = 512    # sub-boxes bisected per round, at most (the ones with the largest bounds)
SUP_STALLED_ROUNDS = 6   # rounds without a 1 % gain before sup_abs stops
SUP_BOXES = 40_000       # sub-boxes kept, at most


def _boxes(symbols: Sequence[sp.Symbol], lo: Array, hi: Array) -> dict[sp.Symbol, iv.Interval]:
    return {s: (np.array([lo[j]]), np.array([hi[j]])) for j, s in enumerate(symbols)}


def apriori_box(states: Sequence[sp.Symbol], dynamics: Sequence[Any], inputs: Sequence[sp.Symbol],
                lo: Array, hi: Array, u_lo: Array, u_hi: Array, h: float) -> tuple[Array, Array] | None:
    """A box holding every solution of ẋ = f(x, u) over [0, h] from a state of [lo, hi] under any
    constant u in [u_lo, u_hi]; None when the Picard test does not close."""
    E_lo, E_hi, closed = apriori_boxes(states, dynamics, inputs, np.asarray(lo, float)[None, :],
                                       np.asarray(hi, float)[None, :], u_lo, u_hi, h)
    return (E_lo[0], E_hi[0]) if closed[0] else None


def apriori_boxes(states: Sequence[sp.Symbol], dynamics: Sequence[Any], inputs: Sequence[sp.Symbol],
                  lo: Array, hi: Array, u_lo: Array, u_hi: Array, h: float) -> tuple[Array, Array, NDArray[np.bool_]]:
    """:func:`apriori_box` for each row of ``lo``/``hi`` (N × len(states)) at once: the enclosures
    (N × len(states)) and whether each one's Picard test closed (a row that did not is no
    enclosure: its values must not be used). The input box is one for all rows (``u_lo``/``u_hi``
    of one row) or one per row (N rows).

    Any trial box E with D + [0, h]·f(E, U) ⊆ E is an enclosure, however it was found; two ways
    of guessing one are tried. First the image grown by a widening that doubles per attempt,
    which closes fast where the motion is of one scale. The rows it leaves open are tried again
    with the image of the last trial, widened by a fixed tenth: a coordinate that barely moves by
    itself but is pushed by the others' spread (ẇ₃ = u₃ + 2 w₁ w₂ at a state where ẇ₃ ≈ 0)
    needs a width that its own width times a growing factor never reaches."""
    n = len(lo)
    X = (np.asarray(lo, float), np.asarray(hi, float))
    u_lo, u_hi = (np.broadcast_to(np.asarray(b, float), (n, len(inputs))) for b in (u_lo, u_hi))

    def image(box: tuple[Array, Array], rows: NDArray[np.int64]) -> tuple[Array, Array]:
        m = len(rows)
        U = {u: (u_lo[rows, k].copy(), u_hi[rows, k].copy()) for k, u in enumerate(inputs)}
        ev = IntervalEvaluator({**{s: (box[0][:, j].copy(), box[1][:, j].copy()) for j, s in enumerate(states)},
                                **U}, m)
        span = iv.const(0.0, h, m)
        out_lo, out_hi = np.empty((m, len(states))), np.empty((m, len(states)))
        for j, fj in enumerate(dynamics):
            a, b = iv.add((X[0][rows, j], X[1][rows, j]), iv.mul(span, ev.value(fj)))
            out_lo[:, j], out_hi[:, j] = a, b
        return out_lo, out_hi

    def widened(box: tuple[Array, Array], factor: float) -> tuple[Array, Array]:
        width = (box[1] - box[0]) * factor + 1e-9 * (1 + np.abs(box[0]) + np.abs(box[1]))
        return box[0] - width, box[1] + width

    closed = np.zeros(n, bool)
    E_lo, E_hi = np.full((n, len(states)), -np.inf), np.full((n, len(states)), np.inf)
    everyone = np.arange(n)
    with np.errstate(all="ignore"):
        first = image(X, everyone)
        guess = first
        for attempt in range(PICARD_ATTEMPTS):
            trial = widened(guess, 0.1 * 2 ** attempt)
            got = image(trial, everyone)
            finite = np.all(np.isfinite(got[0]) & np.isfinite(got[1]), axis=1)
            now = ~closed & finite & np.all((got[0] >= trial[0]) & (got[1] <= trial[1]), axis=1)
            E_lo[now], E_hi[now] = got[0][now], got[1][now]
            closed |= now
            if closed.all() or not (finite | closed).any():
                break
            guess = (np.minimum(trial[0], got[0]), np.maximum(trial[1], got[1]))
        rows = np.flatnonzero(~closed & np.all(np.isfinite(first[0]) & np.isfinite(first[1]), axis=1))
        guess = (first[0][rows], first[1][rows])
        for _ in range(PICARD_ATTEMPTS):
            if not len(rows):
                break
            trial = widened(guess, 0.1)
            got = image(trial, rows)
            finite = np.all(np.isfinite(got[0]) & np.isfinite(got[1]), axis=1)
            now = finite & np.all((got[0] >= trial[0]) & (got[1] <= trial[1]), axis=1)
            E_lo[rows[now]], E_hi[rows[now]] = got[0][now], got[1][now]
            closed[rows[now]] = True
            going = finite & ~now
            rows, guess = rows[going], (got[0][going], got[1][going])
    return E_lo, E_hi, closed


def sup_abs(g: Any, symbols: Sequence[sp.Symbol], lo: Array, hi: Array, where: Any = None) -> float:
    """An upper bound of |g| on the part of the box [lo, hi] where ``where`` can hold (all of it
    when None): the largest interval bound over sub-boxes that cover it, leaving out the sub-boxes
    where ``where`` is certainly false. A grid first; then the sub-boxes whose bound is within
    half of the largest are bisected along their widest side (relative to the box), a round at a
    time, while that lowers the bound: interval overestimation shrinks with the width, and the
    sub-boxes always cover the box, so every bound on the way is sound. inf when intervals cannot
    bound it."""
    n = len(symbols)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    with np.errstate(over="ignore", invalid="ignore"):
        if not np.isfinite(hi - lo).all():  # a side wider than the largest float: no grid of it
            return float("inf")
    k = max(1, min(MAX_SPLITS, int(np.floor(MAX_SUP_BOXES ** (1 / max(n, 1)) + 1e-9))))
    edges = [np.linspace(lo[j], hi[j], k + 1) for j in range(n)]
    grid = _grid(k, n)
    blo = np.stack([edges[j][grid[:, j]] for j in range(n)], axis=1)
    bhi = np.stack([edges[j][grid[:, j] + 1] for j in range(n)], axis=1)
    # The grid's edges are floats inside [lo, hi]; the outer ones are lo and hi themselves.
    try:
        bound = _sub_box_bounds(g, symbols, blo, bhi, where)
        if bound is None:
            return 0.0
        blo, bhi, top = bound
        best = float(np.max(top))
        scale = np.where(hi > lo, hi - lo, 1.0)
        stalled = 0
        for _ in range(SUP_ROUNDS):
            if not np.isfinite(best) or best == 0.0:
                break
            split = np.flatnonzero(top >= 0.5 * best)
            if len(split) > SUP_SPLIT_BOXES:
                split = split[np.argsort(top[split])[-SUP_SPLIT_BOXES:]]
            keep = np.ones(len(blo), bool)
            keep[split] = False
            axis = np.argmax((bhi[split] - blo[split]) / scale, axis=1)
            rows = np.arange(len(split))
            mid = 0.5 * (blo[split, axis] + bhi[split, axis])
            left_hi, right_lo = bhi[split].copy(), blo[split].copy()
            left_hi[rows, axis] = mid
            right_lo[rows, axis] = mid
            children = _sub_box_bounds(g, symbols, np.concatenate([blo[split], right_lo]),
                                       np.concatenate([left_hi, bhi[split]]), where)
            if children is None:  # every child is outside `where`: only the kept boxes remain
                blo, bhi, top = blo[keep], bhi[keep], top[keep]
            else:
                blo = np.concatenate([blo[keep], children[0]])
                bhi = np.concatenate([bhi[keep], children[1]])
                top = np.concatenate([top[keep], children[2]])
            if len(top) == 0:
                return 0.0
            new = float(np.max(top))
            stalled = stalled + 1 if new > 0.99 * best else 0
            best = min(best, new)
            if stalled >= SUP_STALLED_ROUNDS or len(top) > SUP_BOXES:
                break
    except UnsupportedExpression:
        return float("inf")
    return best if np.isfinite(best) else float("inf")


@functools.lru_cache(maxsize=64)
def _grid(k: int, n: int) -> NDArray[np.int64]:
    """The cells of a k-per-side grid in n coordinates, as rows of indices (read-only: shared)."""
    grid = np.array(list(itertools.product(range(k), repeat=n)), dtype=np.int64).reshape(-1, n)
    grid.flags.writeable = False
    return grid


def _sub_box_bounds(g: Any, symbols: Sequence[sp.Symbol], blo: Array, bhi: Array,
                    where: Any) -> tuple[Array, Array, Array] | None:
    """The sub-boxes where ``where`` can hold and the interval bound of |g| on each; None if none."""
    with np.errstate(all="ignore"):
        if where is not None:
            _, false = interval_truth(where, list(symbols), blo, bhi)
            blo, bhi = blo[~false], bhi[~false]
            if len(blo) == 0:
                return None
        boxes = {s: (blo[:, j].copy(), bhi[:, j].copy()) for j, s in enumerate(symbols)}
        a, b = IntervalEvaluator(boxes, len(blo)).value(g)
        top = np.maximum(np.abs(np.asarray(a, float)), np.abs(np.asarray(b, float)))
        top = np.where(np.isnan(top), np.inf, top)
    return blo, bhi, np.broadcast_to(top, (len(blo),)).copy()


def smooth_on_box(exprs: Sequence[Any], symbols: Sequence[sp.Symbol], lo: Array, hi: Array) -> str | None:
    """None when every expression is proved analytic on the box [lo, hi] (intervals decide every
    root, power, pole, branch cut and kink on it: :func:`region_checker.regularity.irregularity`),
    else why not. What a Taylor or mean-value bound over a tick needs of the functions themselves:
    their derivatives alone can hide a jump (d/dx wrap(x) = 1, d/dx atan(tan x) = 1)."""
    from region_checker.regularity import irregularity

    ev = IntervalEvaluator(_boxes(symbols, np.asarray(lo, float), np.asarray(hi, float)), 1)
    with np.errstate(all="ignore"):
        for e in exprs:
            try:
                reason = irregularity(e, ev)
            except UnsupportedExpression as err:
                reason = f"{sp.sstr(e)[:60]}: {err}"
            if reason is not None:
                return reason
    return None


def smooth_in(g: Any) -> bool:
    """No |·|, Min, Max, if-then-else, sign, wrap or rounding in ``g``: it is C¹ where it is defined."""
    return not any(isinstance(a, NOT_SMOOTH) for a in sp.preorder_traversal(g))


def certified_exit(states: Sequence[sp.Symbol], dynamics: Sequence[Any], inputs: Sequence[sp.Symbol],
                   controls: Sequence[Any], x0: Array, t: float, outside: Any) -> bool:
    """Is the solution from ``x0`` under the inputs ``controls`` (evaluated at ``x0`` and held)
    certainly in ``outside`` at time ``t``? Proved by the validated one-tick enclosure."""
    try:
        loop = SampledLoop(states, dynamics, inputs, controls, t)
        x = np.asarray(x0, float)[None, :]
        # The controller's smooth piece that certainly holds at x0 (an if-then-else is split).
        piece = next((k for k, (true, _) in enumerate(loop.piece_truth((x, x))) if true[0]), None)
        if piece is None:
            return False
        sets, _, lost = loop.step(Sets.of_boxes(x, x, np.zeros(1, dtype=np.int64)), piece)
    except (UnsupportedExpression, ValueError, ZeroDivisionError):
        return False
    if lost[0] != 0:
        return False
    lo, hi = sets.hull()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return False
    certain, _ = interval_truth(outside, list(states), lo, hi)
    return bool(certain[0])
