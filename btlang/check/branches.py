"""A controller's if-then-else branches that a region decides.

A proof about a region W may read a controller's expression; where every state of W takes the same
branch of an ``if c then a else b``, the expression *equals* that branch on W, and a proof on W may
use the branch instead. That matters for what the proof reads: a safety law that brakes near the
boundary and runs a nominal law elsewhere reads, on the boundary's shell, only the braking branch
and the coordinates it needs — not the nominal law's, whose bounds would otherwise become
assumptions of the proof.

A branch is taken only when W ⊆ c (or W ⊆ ¬c, and the branch is dropped) is *proved* by the region
checker; an undecided condition keeps the whole expression. So the result is equal to the input on
every state of W ∩ D, which is all a proof on W uses (values at states of W, never derivatives of
the controller across W's edge). The decision is made over the domain box D, so every condition it
decides is *read* by the proof: a coordinate only the condition reads (a clock's threshold, an
angle) stays in the verdict's scope, as it would were the condition written into W itself.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from region_checker import Verdict, is_empty
from region_checker.evaluate import defined_everywhere

# A decision is a small region claim; a condition that needs more is left undecided.
DECIDE_BOXES = 100_000
DECIDE_SECONDS = 20.0


def decided_on(expr: Any, where: Any, domain: Any, seed: int, weights: dict[Any, float] | None = None,
               cache: dict[Any, Verdict] | None = None) -> tuple[Any, list[Any]]:
    """``expr`` with each Piecewise whose leading conditions are decided on ``where`` replaced by
    the branch every state of ``where`` takes (innermost first), equal to ``expr`` on ``where`` ∩ D;
    and the conditions the decisions rest on, which the proof reads. ``cache`` keeps the decisions
    on this ``where`` across expressions (the same input appears in several equations)."""
    cache = {} if cache is None else cache
    decided: list[Any] = []

    def always(cond: Any) -> bool:
        """Every state of ``where`` meets ``cond`` (proved). A condition that may be undefined
        somewhere (a log, a root) is never decided: where it is NaN, the interpreter's comparison
        is false, which the region claim, over where it is defined, does not see."""
        if cond is sp.true:
            return True
        if not defined_everywhere(cond):
            return False
        if cond not in cache:
            cache[cond] = is_empty(sp.And(where, sp.Not(cond)), domain, seed=seed, max_boxes=DECIDE_BOXES,
                                   deadline=DECIDE_SECONDS, split_weights=weights).verdict
        if cache[cond] is Verdict.PROVED and cond not in decided:
            decided.append(cond)
        return cache[cond] is Verdict.PROVED

    def resolve(node: Any) -> Any:
        if not isinstance(node, sp.Piecewise):
            return node
        pieces = list(node.args)
        while pieces:
            branch, cond = pieces[0]
            if always(cond):
                return branch
            if len(pieces) > 1 and always(sp.Not(cond)):
                pieces = pieces[1:]
                continue
            break
        return node if len(pieces) == len(node.args) else sp.Piecewise(*pieces)

    # Inner if-then-elses first: an outer branch that is taken may hold inner ones still to decide.
    if not isinstance(expr, sp.Basic):
        return expr, decided
    return expr.replace(lambda e: isinstance(e, sp.Piecewise), resolve), decided


def branches_on(where: Any, field: dict[Any, Any], held: list[Any], domain: Any, seed: int,
                weights: dict[Any, float] | None = None) -> tuple[dict[Any, Any], list[Any], list[Any]]:
    """A leaf's closed-loop field and held inputs with the branches ``where`` decides (each equal
    to the original on ``where`` ∩ D), and every condition a decision rests on."""
    cache: dict[Any, Verdict] = {}
    pairs = {s: decided_on(e, where, domain, seed, weights, cache) for s, e in field.items()}
    inputs = [decided_on(e, where, domain, seed, weights, cache) for e in held]
    decided = [c for _, used in [*pairs.values(), *inputs] for c in used]
    return {s: e for s, (e, _) in pairs.items()}, [e for e, _ in inputs], decided
