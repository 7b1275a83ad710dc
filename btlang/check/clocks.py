"""Clocks: states that grow at a positive rate, and the leaves they switch off for good.

A state c is a **clock** when ċ ≥ κ > 0 at every state of the domain and every input within its
bounds (an interval enclosure of ċ, outward rounded; the paper's cost J with L ≥ c > 0). Starting
from c ≥ c₀ (the domain's lower bound), c ≥ c* holds from time T = (c* − c₀)/κ on, whatever the
tree does. A leaf whose operating region lies in {c < c*} (proved, within B₀) is therefore never
active after T: the leaf graph leaves it out and adds T to τ₀. This is how the paper's learned
leaf, which promises nothing, still lets the tree reach its goal in bounded time.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from btlang.lang.spec import Spec
from region_checker import Domain, Verdict, subset
from region_checker.evaluate import UnsupportedExpression, constant_interval, interval_value
from region_checker.exact import sign


@dataclass(frozen=True)
class Clock:
    symbol: sp.Symbol
    name: str
    rate: float  # κ: a proved lower bound of ċ
    start: float  # c₀: the domain's lower bound of c


@dataclass(frozen=True)
class ClockBound:
    clock: Clock
    threshold: Any  # c*: the leaf is active only where c < c*
    time: float  # T = (c* − c₀)/κ, rounded up


def clocks(spec: Spec, domain: Domain) -> list[Clock]:
    """Every state whose rate is bounded below by a positive constant, by intervals."""
    symbols = list(domain.symbols) + [i.symbol for i in spec.inputs.values()]
    lo_in, hi_in = [], []
    for inp in spec.inputs.values():
        if inp.bounds is None:
            return []  # an unbounded input bounds no rate
        lo_in.append(constant_interval(inp.bounds[0])[0])
        hi_in.append(constant_interval(inp.bounds[1])[1])
    lo = np.concatenate([domain.float_box[0], lo_in])[None, :]
    hi = np.concatenate([domain.float_box[1], hi_in])[None, :]
    found = []
    for j, (name, st) in enumerate(spec.states.items()):
        if st.angle:
            continue  # an angle wraps: it grows, but returns
        try:
            low, _ = interval_value(spec.dynamics[name], symbols, lo, hi)
        except UnsupportedExpression:
            continue
        rate = float(low[0])
        start = float(domain.float_box[0][j])
        if rate > 0 and np.isfinite(start):
            found.append(Clock(st.symbol, name, rate, start))
    return found


def thresholds(predicates: Iterable[Any], clock: Clock) -> list[Any]:
    """Constants the predicates compare the clock with: the candidates c* for a bound. Each
    predicate on its own: a conjunction of disjoint regions folds to False and loses its atoms."""
    out = set()
    for rel in (r for p in predicates if isinstance(p, sp.Basic) for r in p.atoms(sp.Rel)):
        for side, other in ((rel.lhs, rel.rhs), (rel.rhs, rel.lhs)):
            if side == clock.symbol and other.is_number and other.is_real:
                out.add(other)
    return sorted(out, key=lambda c: float(c))


def clock_bound(omega: Any, regions: Iterable[Any], clock_list: list[Clock], domain: Domain, seed: int) -> ClockBound | None:
    """The earliest time after which the leaf with operating region ``omega`` is never active."""
    best: ClockBound | None = None
    for clock in clock_list:
        upper = domain.upper[domain.symbols.index(clock.symbol)]
        for c_star in thresholds(regions, clock):
            if sign(upper - c_star) != 1:
                break  # c* at or past the domain's bound: {c < c*} is proved only where c ≤ that bound
            high = constant_interval(c_star)[1]
            if high <= clock.start:
                continue
            if subset(omega, clock.symbol < c_star, domain, seed=seed, max_boxes=20_000,
                      deadline=5.0).verdict is not Verdict.PROVED:
                continue
            time = float(np.nextafter(np.nextafter(high - clock.start, np.inf) / clock.rate, np.inf))
            if best is None or time < best.time:
                best = ClockBound(clock, c_star, time)
            break  # thresholds ascend: the first that bounds the region is the best for this clock
    return best


__all__ = ["Clock", "ClockBound", "clock_bound", "clocks", "thresholds"]
