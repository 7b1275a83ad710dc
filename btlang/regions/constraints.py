"""Safe sets as conjunctions of inequalities {h_i ≥ 0}, shared by the checker and the simulator."""

from __future__ import annotations

from typing import Any

import sympy as sp


def as_constraints(p: Any) -> list[Any] | None:
    """A conjunction of inequalities as a list of h with h ≥ 0 (None when it is not one)."""
    parts = p.args if isinstance(p, sp.And) else (p,)
    out = []
    for c in parts:
        if isinstance(c, sp.GreaterThan | sp.StrictGreaterThan):
            out.append(c.lhs - c.rhs)
        elif isinstance(c, sp.LessThan | sp.StrictLessThan):
            out.append(c.rhs - c.lhs)
        else:
            return None
    expanded = []
    for h in out:  # |a| <= b  →  b - a >= 0 and b + a >= 0
        abs_terms = [a for a in h.atoms(sp.Abs) if h.coeff(a) == -1 and (h + a).free_symbols.isdisjoint(a.free_symbols)]
        if len(abs_terms) == 1 and sp.expand(h + abs_terms[0]).is_number is not None:
            a = abs_terms[0]
            rest = h + a
            expanded += [rest - a.args[0], rest + a.args[0]]
        else:
            expanded.append(h)
    return expanded


def relaxed(p: Any) -> Any:
    """``p`` with every strict inequality made non-strict. For a conjunction of inequalities this is
    exactly the set {h ≥ 0} of :func:`as_constraints`, the set invariance proofs cover (a superset
    of the closure of ``p`` where the sides are continuous). ``p`` itself, in the user's form, when
    it has no strict inequality, so that proofs about it see the expressions the user wrote."""
    nnf = sp.to_nnf(p)
    strict = {n for n in sp.preorder_traversal(nnf) if isinstance(n, sp.StrictLessThan | sp.StrictGreaterThan)}
    if not strict:
        return p
    return nnf.xreplace({n: (sp.LessThan if isinstance(n, sp.StrictLessThan) else sp.GreaterThan)(n.lhs, n.rhs)
                         for n in strict})
