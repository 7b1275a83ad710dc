"""The boolean skeleton of a predicate: unsatisfiable whatever its relations' truth values (a truth
table over the relations, or DPLL on small formulas), and the size of its DNF.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp
from sympy.core.relational import Relational


def propositionally_unsatisfiable(p: Any) -> bool:
    """Is p false whatever truth values its relations take (a relation and its negation taken
    as complementary)? Sound where every relation is defined at every point, so only for
    relations between total functions (polynomials, sin, cos, exp, atan, Abs, Min, Max, the
    angle wrap); a DPLL search on the boolean skeleton, which sees K ∧ ¬(J ≥ 30 ∧ K) ∧ J ≥ 30
    empty where boxes straddling the boundary of K never would."""
    from sympy.logic.inference import satisfiable

    relations = p.atoms(Relational)
    if not relations or any(not _total(side) for r in relations for side in r.args):
        return False
    letters: dict[Any, Any] = {}
    subs: dict[Any, Any] = {}
    for rel in sorted(relations, key=sp.default_sort_key):
        canonical, negation = rel.canonical, rel.negated.canonical
        if negation in letters:
            subs[rel] = sp.Not(letters[negation])
        else:
            subs[rel] = letters.setdefault(canonical, sp.Dummy())
    skeleton = p.xreplace(subs)
    letters_used = sorted(skeleton.atoms(sp.Dummy), key=sp.default_sort_key)
    if len(letters_used) <= TRUTH_TABLE_LETTERS:
        # Every assignment at once, on bit columns: linear in the formula (sympy's DPLL converts to
        # CNF first, which blew up on the operating regions of big trees).
        value = truth_table(skeleton, letters_used)
        if value is not None:
            return not value.any()
    if sp.count_ops(skeleton) > PROPOSITIONAL_OPS:
        return False  # not tried: unknown, never a wrong answer
    return satisfiable(skeleton) is False


def truth_table(formula: Any, letters: list[Any]) -> np.ndarray | None:
    """The formula's value on every assignment of ``letters`` (None if it is not built from
    And, Or, Not and the letters), each shared subformula evaluated once."""
    rows = np.arange(2 ** len(letters), dtype=np.int64)
    columns = {a: ((rows >> k) & 1).astype(bool) for k, a in enumerate(letters)}
    memo: dict[Any, np.ndarray] = {}
    stack: list[tuple[Any, bool]] = [(formula, False)]
    while stack:  # post-order without recursion: deep formulas do not hit Python's limit
        node, ready = stack.pop()
        if node in memo:
            continue
        if node is sp.true or node is sp.false:
            memo[node] = np.full(len(rows), node is sp.true)
        elif node in columns:
            memo[node] = columns[node]
        elif isinstance(node, sp.Not | sp.And | sp.Or):
            if not ready:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if a not in memo)
                continue
            values = [memo[a] for a in node.args]
            if isinstance(node, sp.Not):
                memo[node] = ~values[0]
            else:
                op = np.logical_and if isinstance(node, sp.And) else np.logical_or
                out = values[0].copy()
                for v in values[1:]:
                    op(out, v, out=out)
                memo[node] = out
        else:
            return None
    return memo[formula]


def _total(e: Any) -> bool:
    """Defined and real at every real point."""
    if not isinstance(e, sp.Basic) or e.is_Atom:
        return not isinstance(e, sp.Basic) or e.is_real is not False
    if e.is_number:
        return bool(e.is_real)
    if isinstance(e, sp.Pow):
        return bool(e.exp.is_Integer and e.exp >= 0) and _total(e.base)
    if isinstance(e, sp.atan2):  # total only as an angle wrap: atan2(0, 0) is undefined
        from region_checker.regularity import wrap_argument

        u = wrap_argument(e)
        return u is not None and _total(u)
    if isinstance(e, sp.Add | sp.Mul | sp.sin | sp.cos | sp.exp | sp.atan | sp.Abs | sp.Min | sp.Max):
        return all(_total(a) for a in e.args)
    return False


DNF_TERMS = 256  # a DNF is built only up to this many terms (counted first)


TRUTH_TABLE_LETTERS = 16   # a skeleton with at most this many relations is decided on its truth table


PROPOSITIONAL_OPS = 400    # past that, sympy's DPLL runs only on formulas this small


def dnf_terms(p: Any, cap: int = 10_000) -> int:
    """How many conjunctions p's DNF has before simplification (p in NNF), capped."""
    if isinstance(p, sp.Or):
        return min(cap, sum(dnf_terms(a, cap) for a in p.args))
    if isinstance(p, sp.And):
        out = 1
        for a in p.args:
            out = min(cap, out * dnf_terms(a, cap))
        return out
    return 1
