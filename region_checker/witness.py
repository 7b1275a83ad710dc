"""Witnesses: float candidates proposed by sampling, reported only once they re-evaluate as true
exactly (sympy) or with mpmath at 50 digits.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy.stats import qmc

from region_checker.domain import Domain
from region_checker.evaluate import UnsupportedExpression, constant_interval, exact_truth, float_function


def _exact_near(value: float) -> list[Any]:
    """Exact numbers near a float, most structured first: 0, multiples of π/4, small rationals."""
    out: list[Any] = []
    if abs(value) < 1e-7:
        out.append(sp.Integer(0))
    quarter = round(value / (math.pi / 4))
    if quarter != 0 and abs(value - quarter * math.pi / 4) < 1e-6 * (1 + abs(value)):
        out.append(sp.Rational(quarter, 4) * sp.pi)
    frac = Fraction(value).limit_denominator(1000)
    if abs(float(frac) - value) < 1e-9 * (1 + abs(value)):
        out.append(sp.Rational(frac.numerator, frac.denominator))
    return out


def _clamped(domain: Domain, floats: list[float]) -> list[Any]:
    """The point with every coordinate outside D, or within a hair of its bound, set to the exact
    bound: the float box around D is rounded outward, and thin sets touch D's faces."""
    lo, hi = domain.float_box
    out: list[Any] = []
    for v, a, b, lower, upper in zip(floats, lo, hi, domain.lower, domain.upper):
        hair = 1e-12 * (1.0 + abs(v))
        out.append(lower if v <= a + hair else upper if v >= b - hair else v)
    return out


@functools.lru_cache(maxsize=1024)
def _constants_of(p: Any) -> tuple[tuple[float, Any], ...]:
    """The irrational constants of a predicate (and their negatives) with their float values:
    thin sets such as x = √2 are hit only by snapping to them."""
    found: dict[Any, float] = {}
    for node in sp.preorder_traversal(p):
        if isinstance(node, sp.Basic) and node.is_number and not node.is_Rational and len(found) < 64:
            for c in (node, -node):
                try:
                    found.setdefault(c, sum(constant_interval(c)) / 2)
                except UnsupportedExpression:
                    pass
    return tuple((v, c) for c, v in found.items())


def _nearest_constant(v: float, constants: tuple[tuple[float, Any], ...]) -> Any:
    for value, c in constants:
        if abs(v - value) <= 1e-9 * (1 + abs(v)):
            return c
    return v


def verify_point(p: Any, domain: Domain, x: NDArray[np.float64]) -> dict[str, Any] | None:
    """A verified point of ``p`` in the exact domain near ``x`` (exact snapped values and the
    domain's exact bounds tried too), or None. Both memberships are decided exactly."""
    symbols = domain.symbols
    floats = [float(v) for v in x]
    if not all(math.isfinite(v) for v in floats):
        return None
    near = [_exact_near(v) for v in floats]
    constants = _constants_of(p)
    candidates = [
        floats,
        [opts[0] if opts else v for opts, v in zip(near, floats)],
        [opts[-1] if opts else v for opts, v in zip(near, floats)],
        _clamped(domain, floats),
        [_nearest_constant(v, constants) for v in floats],
    ]
    seen = set()
    for cand in candidates:
        key = tuple(map(str, cand))
        if key in seen:
            continue
        seen.add(key)
        if domain.contains(cand) and exact_truth(p, symbols, cand) is True:
            return {s.name: v for s, v in zip(symbols, cand)}
    return None


def _simplest_in(lo: float, hi: float) -> Any:
    """The simplest exact number in [lo, hi]: 0, then k·π/4 with smallest |k|, then a rational."""
    if lo <= 0 <= hi:
        return sp.Integer(0)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return lo if math.isfinite(lo) else hi
    n_lo, n_hi = math.ceil(lo), math.floor(hi)
    if n_lo <= n_hi:
        return sp.Integer(n_lo if abs(n_lo) <= abs(n_hi) else n_hi)
    step = math.pi / 4
    k_lo, k_hi = math.ceil(lo / step), math.floor(hi / step)
    if k_lo <= k_hi:
        k = k_lo if abs(k_lo) <= abs(k_hi) else k_hi
        if lo < k * step < hi:  # strictly inside, so float error in k·π/4 cannot matter
            return sp.Rational(k, 4) * sp.pi
    mid = Fraction(lo / 2 + hi / 2)
    for denominator in (1, 2, 4, 10, 100, 1000, 10**6):
        frac = mid.limit_denominator(denominator)
        if lo <= frac <= hi:
            return sp.Rational(frac.numerator, frac.denominator)
    return lo / 2 + hi / 2


def verify_box(p: Any, domain: Domain, lo: NDArray[np.float64],
               hi: NDArray[np.float64]) -> dict[str, Any] | None:
    """A verified point of ``p`` in the box and in D: its simplest exact point, or its midpoint."""
    cand = [_simplest_in(float(a), float(b)) for a, b in zip(lo, hi)]
    if domain.contains(cand) and exact_truth(p, domain.symbols, cand) is True:
        return {s.name: v for s, v in zip(domain.symbols, cand)}
    return verify_point(p, domain, (lo + hi) / 2)


def _sample_points(lo: NDArray[np.float64], hi: NDArray[np.float64], n: int, seed: int) -> NDArray[np.float64]:
    d = len(lo)
    sobol = qmc.Sobol(d, scramble=True, seed=seed).random(n // 2)
    rand = np.random.default_rng(seed).random((n - n // 2, d))
    unit = np.vstack([sobol, rand])
    finite_lo = np.where(np.isfinite(lo), lo, -1e6)
    finite_hi = np.where(np.isfinite(hi), hi, 1e6)
    return finite_lo + unit * (finite_hi - finite_lo)


def falsify(p: Any, domain: Domain, samples: int = 4096, seed: int = 0, max_verify: int = 20,
            box: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
            ) -> tuple[dict[str, Any] | None, int]:
    """Look for a point of ``p`` by sampling ``box`` (default: D); verify candidates exactly,
    membership of D included. Returns (witness, samples)."""
    lo, hi = box if box is not None else domain.float_box
    points = _sample_points(lo, hi, samples, seed)
    try:
        f = float_function(domain.symbols, p)
        with np.errstate(all="ignore"):
            hits = np.broadcast_to(np.asarray(f(*points.T), dtype=bool), (len(points),))
    except (TypeError, ValueError, NameError, ArithmeticError):
        return None, 0
    for i in np.flatnonzero(hits)[:max_verify]:
        w = verify_point(p, domain, points[i])
        if w is not None:
            return w, samples
    return None, samples
