"""Supersets of a region's closure, where handovers between leaves happen.

A solution hands over from leaf i to leaf j at a state x* on the boundary of where j is active:
x* lies in the closure of Ω_j, not necessarily in Ω_j. For a relation a < b with a − b continuous,
cl{a < b} ⊆ {a ≤ b}, and {a ≤ b} is closed; for a relation whose sides may jump (sign, Piecewise,
a product with an angle wrap) nothing that simple holds, so :func:`closure` replaces it by *true*,
a superset of anything. Continuity is proved per relation with intervals on the domain box
(:func:`region_checker.regularity.discontinuity`).
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from region_checker.evaluate import IntervalEvaluator, is_wrap
from region_checker.regularity import discontinuity


def has_jump(p: Any) -> bool:
    return any(isinstance(n, sp.sign | sp.Piecewise | sp.atan2) or is_wrap(n) for n in sp.preorder_traversal(p))


def closure_superset(p: Any, ev: IntervalEvaluator | None = None) -> Any:
    """A predicate that holds on the closure of {p}: strict relations relaxed, ≠ dropped (after
    negations are pushed to the relations). Without ``ev`` the relations are taken to be
    continuous (the caller has checked :func:`has_jump`); with it, a relation not proved
    continuous on the domain becomes *true*."""
    p = sp.to_nnf(p)

    def continuous(q: Any) -> bool:
        return ev is None or discontinuity(q.lhs - q.rhs, ev) is None

    def relax(q: Any) -> Any:
        if isinstance(q, sp.And | sp.Or):
            return type(q)(*[relax(a) for a in q.args])
        if isinstance(q, sp.Unequality):
            return sp.true
        if isinstance(q, sp.Rel) and not continuous(q):
            return sp.true
        if isinstance(q, sp.StrictLessThan):
            return sp.LessThan(q.lhs, q.rhs)
        if isinstance(q, sp.StrictGreaterThan):
            return sp.GreaterThan(q.lhs, q.rhs)
        return q

    return relax(p)
