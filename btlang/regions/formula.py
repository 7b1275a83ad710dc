"""Abstract boolean formulas over atoms, evaluated on boolean masks (one entry per state or per
row of a truth table). Shared by the compiler (truth tables), the dispatcher and the checker."""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

BoolArray = NDArray[np.bool_]


def evaluate_formula(expr: Any, atoms: dict[sp.Symbol, BoolArray], cache: dict[Any, BoolArray], n: int) -> BoolArray:
    """Evaluate an abstract boolean formula over atom masks, sharing sub-formulas."""
    hit = cache.get(expr)
    if hit is not None:
        return hit
    if expr is sp.true:
        out = np.ones(n, dtype=bool)
    elif expr is sp.false:
        out = np.zeros(n, dtype=bool)
    elif isinstance(expr, sp.Symbol):
        out = atoms[expr]
    elif isinstance(expr, sp.Not):
        out = ~evaluate_formula(expr.args[0], atoms, cache, n)
    elif isinstance(expr, sp.And | sp.Or):
        # Pairwise into one new array: ufunc.reduce over a list first stacks it into a 2-D copy.
        op = np.logical_and if isinstance(expr, sp.And) else np.logical_or
        first, *rest = (evaluate_formula(a, atoms, cache, n) for a in expr.args)
        if not rest:
            out = first
        else:
            out = op(first, rest[0])
            for mask in rest[1:]:
                op(out, mask, out=out)
    else:  # pragma: no cover - abstract regions contain only the above
        raise TypeError(f"not an abstract region: {expr!r}")
    cache[expr] = out
    return out
