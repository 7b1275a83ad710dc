"""Reach claims refuted exactly: a rest point of the leaf's closed loop in the start set, outside the
target, holds the state there forever.

Sampling cannot see it: the set of such starts has measure zero. The pendulum's energy swing-up
u = sat(5·E·ω·cos θ − …) is zero at downright rest, which is inside S1': from that one state the
model-based leaf never swings up, so "reaches G from S1'" is false however many random starts
arrive. Candidates come from the spec's named equilibria and from least squares on the field from
sampled starts; a candidate counts only when it is verified exactly — every non-cost component of
f(x*, u(x*)) is 0, x* is in the start set and not in the target (certified point truth) — and the
field and the target do not depend on the accumulated cost, which keeps growing at x*.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.errors import BtlangError
from region_checker.evaluate import exact_truth

CANDIDATE_STARTS = 8
RESIDUAL = 1e-10


def _exact_number(x: float) -> Any:
    """A short exact number near a float root: 0, a rational or a rational multiple of π with a
    small denominator, else the float's exact binary value (which verification will likely reject)."""
    if abs(x) < 1e-9:
        return sp.Integer(0)
    for scale, unit in ((1.0, sp.Integer(1)), (math.pi, sp.pi)):
        q = Fraction(x / scale).limit_denominator(1000)
        if abs(float(q) * scale - x) < 1e-9:
            return sp.Rational(q.numerator, q.denominator) * unit
    return sp.Rational(x)


def rest_point(symbols: list[sp.Symbol], field: dict[sp.Symbol, Any], numeric: Callable[[Any], Any],
               entry: Any, target: Any, lower: NDArray[np.float64], upper: NDArray[np.float64],
               starts: NDArray[np.float64], named: list[dict[sp.Symbol, Any]]) -> dict[sp.Symbol, Any] | None:
    """An exact point x* with f(x*) = 0 on ``field``'s coordinates, x* ∈ entry, x* ∉ target; or None.

    ``field`` holds the closed-loop dynamics of the non-cost states (exact, for the verification);
    ``numeric`` evaluates the whole closed-loop field on rows of states (for the search). The
    other coordinates (the accumulated cost) take their value from each start and must not occur
    in the field or the target. ``starts`` seed the least squares inside the box [lower, upper]."""
    from scipy.optimize import least_squares

    moving = [s for s in symbols if s in field]
    if not moving:
        return None
    frozen = [s for s in symbols if s not in field]
    if any(s in e.free_symbols for e in field.values() for s in frozen) or target.free_symbols & set(frozen):
        return None
    idx = [symbols.index(s) for s in moving]
    candidates: list[dict[sp.Symbol, Any]] = list(named)
    rows = starts[: CANDIDATE_STARTS]

    for row in rows:
        def residual(z: NDArray[np.float64], row: NDArray[np.float64] = row) -> NDArray[np.float64]:
            x = row.copy()
            x[idx] = z
            with np.errstate(all="ignore"):
                return np.asarray(numeric(x[None, :]), dtype=float)[0, idx]

        def jacobian(z: NDArray[np.float64], row: NDArray[np.float64] = row) -> NDArray[np.float64]:
            # Forward differences, all n + 1 points in one vectorized call of the field.
            step = 1e-7 * (1 + np.abs(z))
            X = np.tile(row, (len(z) + 1, 1))
            X[:, idx] = z
            X[1 + np.arange(len(z)), np.array(idx)] += step
            with np.errstate(all="ignore"):
                F = np.asarray(numeric(X), dtype=float)[:, idx]
            return ((F[1:] - F[0]) / step[:, None]).T

        lo, hi = lower[idx], upper[idx]
        z0 = np.clip(row[idx], lo, hi)
        try:
            sol = least_squares(residual, z0, jac=jacobian, bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14,
                                max_nfev=200)
        except (ValueError, BtlangError):   # a field that is not finite near the start: no candidate
            continue
        if not np.all(np.isfinite(sol.fun)) or float(np.max(np.abs(sol.fun))) > RESIDUAL:
            continue
        point = {s: _exact_number(v) for s, v in zip(moving, sol.x)}
        point.update({s: _exact_number(row[symbols.index(s)]) for s in frozen})
        if point not in candidates:
            candidates.append(point)
    for point in candidates:
        full = dict(point)
        for j, s in enumerate(symbols):
            full.setdefault(s, _exact_number(rows[0][j]) if len(rows) else sp.Integer(0))
        values = [full[s] for s in symbols]
        if exact_truth(entry, symbols, values) is not True or exact_truth(target, symbols, values) is not False:
            continue
        if all(exact_truth(sp.Eq(field[s], 0), symbols, values) is True for s in moving):
            return full
    return None
