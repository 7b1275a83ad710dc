"""Where a turn can hand over to another leaf, in continuous time: the face rule.

The leaf graph (:mod:`btlang.check.leaf_graph`) needs, for each pair of leaves, a set that holds
every state where a turn of leaf i confined to W can give way to leaf j — a superset, so that a
proof that it is empty removes the edge soundly. Over ticks the graph uses its own rule (the
constraints a tick keeps); this module is the continuous-time one.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from btlang.check.closure import closure_superset
from region_checker.vector_field import lie_derivative


def handover_points(W: Any, omega_j: Any, B0: Any, constraints: list[Any] | None, f_j: dict[Any, Any] | None,
                     closure: Any = closure_superset, f_i: dict[Any, Any] | None = None,
                     meets_interior: bool = True) -> Any:
    """Empty only if a turn confined to W never hands over to j (no bit change).

    At a handover at x*, x* ∈ W (closed, the turn stays in it) and x* ∈ cl(Ω_j). Either Ω_j meets W
    near x*, or x* lies on a face b_k = 0 of W and the solution enters Ω_j ⊆ Wᶜ from there under
    j's field, which needs ∇b_k · f_j ≤ 0 at x* (were it > 0 the state would move into W, away
    from Ω_j); and it got there under i's field inside W (b_k ≥ 0 before), which needs
    ∇b_k · f_i ≤ 0 (continuous fields, C¹ constraints). Without constraints or j's field, every
    point of W ∩ cl(Ω_j) counts.

    When Ω_j misses W's interior {b > 0} (``meets_interior`` False, proved by the caller), Ω_j
    meeting W is no handover by itself: j's turn from x* runs in Ω_j, outside the interior, so
    some face b_k = 0 at x* has b_k non-increasing under f_j, and under f_i too, as the state came
    from inside W — the face rule covers every handover point.
    """
    cl = closure(omega_j)
    if constraints is None or not f_j:
        return sp.And(W, cl, B0)
    faces = [sp.And(sp.Eq(b, 0), lie_derivative(b, f_j) <= 0, *([lie_derivative(b, f_i) <= 0] if f_i else []))
             for b in constraints]
    if not meets_interior:
        return sp.And(B0, W, cl, sp.Or(*faces))
    return sp.And(B0, sp.Or(sp.And(W, omega_j), sp.And(W, cl, sp.Or(*faces))))
