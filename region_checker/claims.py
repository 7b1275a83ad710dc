"""Set claims over a box domain D: subset, equality, emptiness, witnesses, disjointness, cover.

Every claim is about the parts of the sets inside D (A ⊆ B means A ∩ D ⊆ B).
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from region_checker.domain import Domain, SearchOutcome
from region_checker.search import find_point
from region_checker.verdict import Result, Verdict


def _result(claim: str, outcome: SearchOutcome, *, empty_is: Verdict, point_key: str) -> Result:
    if outcome.status == "empty":
        verdict = empty_is
        detail = ""
    elif outcome.status == "witness":
        verdict = Verdict.REFUTED if empty_is is Verdict.PROVED else Verdict.PROVED
        detail = ""
    else:
        verdict, detail = Verdict.UNKNOWN, "no counterexample found and no proof within the budget"
    result = Result(claim, verdict, outcome.method, detail=detail, boxes=outcome.boxes, depth=outcome.depth,
                    undecided_fraction=outcome.undecided_fraction, samples=outcome.samples,
                    seconds=outcome.seconds)
    if outcome.witness is not None:
        setattr(result, point_key, outcome.witness)
    return result


def is_empty(A: Any, domain: Domain, claim: str = "A = ∅", **budget: Any) -> Result:
    """Proved: no point of D satisfies A. Refuted: a verified point of A (the counterexample)."""
    return _result(claim, find_point(A, domain, **budget), empty_is=Verdict.PROVED, point_key="counterexample")


def nonempty(A: Any, domain: Domain, claim: str = "A ≠ ∅", **budget: Any) -> Result:
    """Proved with a verified witness; refuted when A ∩ D is proved empty."""
    return _result(claim, find_point(A, domain, **budget), empty_is=Verdict.REFUTED, point_key="witness")


def subset(A: Any, B: Any, domain: Domain, claim: str = "A ⊆ B", **budget: Any) -> Result:
    """A ⊆ B on D, i.e. A ∩ Bᶜ ∩ D = ∅; a counterexample lies in A but not in B."""
    return is_empty(sp.And(A, sp.Not(B)), domain, claim, **budget)


def disjoint(A: Any, B: Any, domain: Domain, claim: str = "A ∩ B = ∅", **budget: Any) -> Result:
    return is_empty(sp.And(A, B), domain, claim, **budget)


def covers(sets: list[Any], domain: Domain, claim: str = "∪ A_i ⊇ D", **budget: Any) -> Result:
    return is_empty(sp.Not(sp.Or(*sets)), domain, claim, **budget)


def equal(A: Any, B: Any, domain: Domain, claim: str = "A = B", **budget: Any) -> Result:
    first = subset(A, B, domain, claim, **budget)
    if first.verdict is not Verdict.PROVED:
        return first
    second = subset(B, A, domain, claim, **budget)
    if second.verdict is Verdict.PROVED:
        second.boxes += first.boxes
        second.seconds += first.seconds
    return second
