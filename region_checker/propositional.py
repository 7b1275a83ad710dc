"""The boolean skeleton of a predicate: unsatisfiable whatever its relations' truth values (a truth
table over the relations, or DPLL on small formulas), and the size of its DNF.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import sympy as sp
from sympy.core.relational import Relational


def propositionally_unsatisfiable(p: Any) -> bool:
    """Is p false whatever truth values its relations take (a relation and its negation taken
    as complementary)? Sound where every relation is defined at every point, so only for
    relations between total functions (polynomials, sin, cos, exp, atan, Abs, Min, Max, the
    angle wrap); a DPLL search on the boolean skeleton, which sees K ∧ ¬(J ≥ 30 ∧ K) ∧ J ≥ 30
    empty where boxes straddling the boundary of K never would.

    Then, on a skeleton small enough for its truth table only, the same with the order of
    constants: each absolute value written as the relations on ±g it stands for, and the pairs
    of letter values that no point takes (one function compared with constants in an order that
    rules the pair out) excluded."""
    relations = p.atoms(Relational)
    if not relations or any(not _total(side) for r in relations for side in r.args):
        return False
    if _skeleton_unsatisfiable(p, ordered=False):
        return True
    return _skeleton_unsatisfiable(p.xreplace({r: _without_abs(r) for r in relations}), ordered=True)


def _skeleton_unsatisfiable(p: Any, ordered: bool) -> bool:
    from sympy.logic.inference import satisfiable

    letters: dict[Any, Any] = {}
    subs: dict[Any, Any] = {}
    for rel in sorted(p.atoms(Relational), key=sp.default_sort_key):
        canonical, negation = rel.canonical, rel.negated.canonical
        if negation in letters:
            subs[rel] = sp.Not(letters[negation])
        else:
            subs[rel] = letters.setdefault(canonical, sp.Dummy())
    skeleton = p.xreplace(subs)
    letters_used = sorted(skeleton.atoms(sp.Dummy), key=sp.default_sort_key)
    excluded: list[tuple[tuple[Any, bool], tuple[Any, bool]]] = []
    if ordered:
        used = set(letters_used)
        excluded = ordering_conflicts({rel: a for rel, a in letters.items() if a in used})
        fixed = _propagate(skeleton, excluded)
        if fixed is None:
            return True
        skeleton = skeleton.xreplace({a: sp.true if v else sp.false for a, v in fixed.items()})
        if skeleton is sp.false:
            return True
        letters_used = sorted(skeleton.atoms(sp.Dummy), key=sp.default_sort_key)
        free = set(letters_used)  # letters the simplified skeleton still reads
        excluded = [e for e in excluded if e[0][0] in free and e[1][0] in free]
    if len(letters_used) <= TRUTH_TABLE_LETTERS:
        # Every assignment at once, on bit columns: linear in the formula (sympy's DPLL converts to
        # CNF first, which blew up on the operating regions of big trees).
        value = truth_table(skeleton, letters_used)
        if value is None:
            return False
        if excluded:
            rows = np.arange(2 ** len(letters_used), dtype=np.int64)
            bit = {a: ((rows >> k) & 1).astype(bool) for k, a in enumerate(letters_used)}
            for (a, va), (b, vb) in excluded:
                value &= ~((bit[a] == va) & (bit[b] == vb))
        return not value.any()
    if ordered or sp.count_ops(skeleton) > PROPOSITIONAL_OPS:
        return False  # not tried: unknown, never a wrong answer
    return satisfiable(skeleton) is False


def _propagate(skeleton: Any, excluded: list[tuple[tuple[Any, bool], tuple[Any, bool]]]) -> dict[Any, bool] | None:
    """The letter values a conjunction's literals force, closed under the exclusions (each a
    clause ¬(a = va ∧ b = vb)); None when two forced values are excluded: no point at all."""
    fixed: dict[Any, bool] = {}
    for c in sp.And.make_args(skeleton):
        if isinstance(c, sp.Dummy):
            fixed[c] = True
        elif isinstance(c, sp.Not) and isinstance(c.args[0], sp.Dummy):
            fixed[c.args[0]] = False
    changed = True
    while changed:
        changed = False
        for (a, va), (b, vb) in excluded:
            for (p, vp), (q, vq) in (((a, va), (b, vb)), ((b, vb), (a, va))):
                if fixed.get(p) is vp:
                    if fixed.get(q) is vq:
                        return None
                    if q not in fixed:
                        fixed[q] = not vq
                        changed = True
    return fixed


# --- relations that compare one function with constants -----------------------------------------
# A relation g(x) + k ⋈ 0, with k constant, is a half-line for the value t = g(x): t ≥ a, t > a,
# t ≤ b or t < b. At any point every such relation over the same g is evaluated at the same t, so
# two letters whose half-lines (for the values the letters take) are disjoint are never that pair
# of values at once; in one dimension pairwise intersection is enough for a common point (Helly),
# so these pairwise exclusions are all the order among the constants implies.
_Half = tuple[bool, Any, bool]  # (a lower bound, the bound, strict)
ORDERING_PAIRS = 4096  # pairs of letters over one function compared, at most
ORDERING_LETTERS = 200  # skeletons with more letters get no exclusions


@functools.lru_cache(maxsize=4096)
def _split(rel: Any) -> tuple[Any, Any, Any] | None:
    """rel as (g, s, k) with lhs − rhs = s·g + k, s a nonzero rational and k constant, g normalised
    (expanded, leading coefficient 1) so that equal functions get equal keys."""
    from region_checker.exact import rationalized

    d = sp.expand(rationalized(rel.lhs - rel.rhs))  # a float is its exact binary value
    if not d.free_symbols:
        return None
    k, g = d.as_independent(*d.free_symbols, as_Add=True)
    terms = sorted(sp.Add.make_args(g), key=sp.default_sort_key)
    s = terms[0].as_coeff_Mul()[0]
    if not isinstance(s, sp.Rational) or s == 0:
        return None
    return sp.expand(g / s), s, k


def _half_line(rel: Any) -> tuple[Any, _Half] | None:
    """The function a strict or weak inequality compares and its half-line; None for anything else."""
    if rel.rel_op not in (">=", ">", "<=", "<"):
        return None
    split = _split(rel)
    if split is None:
        return None
    g, s, k = split
    # s·g + k ⋈ 0  ⇔  g ⋈' −k/s, the relation reversed when s < 0.
    lower = rel.rel_op in (">=", ">")
    if s < 0:
        lower = not lower
    return g, (lower, -k / s, rel.rel_op in (">", "<"))


def _negated(half: _Half) -> _Half:
    lower, bound, strict = half
    return (not lower, bound, not strict)


def _disjoint(p: _Half, q: _Half) -> bool:
    """The two half-lines share no point, decided with certified signs (undecided: not disjoint)."""
    if p[0] == q[0]:
        return False
    (_, a, a_strict), (_, b, b_strict) = (p, q) if p[0] else (q, p)  # t ⋈ a from below, t ⋈ b from above
    from region_checker.exact import sign

    gap = sign(a - b)
    return gap == 1 or (gap == 0 and (a_strict or b_strict))


def ordering_conflicts(letters: dict[Any, Any]) -> list[tuple[tuple[Any, bool], tuple[Any, bool]]]:
    """Pairs ((letter, value), (letter, value)) that no point takes at once: the letters' relations
    compare one function with constants whose order rules the pair out."""
    groups: dict[Any, list[tuple[Any, _Half]]] = {}
    if len(letters) > ORDERING_LETTERS:
        return []  # not tried on big skeletons: fewer exclusions, never a wrong one
    for rel, letter in letters.items():
        half = _half_line(rel)
        if half is not None:
            groups.setdefault(half[0], []).append((letter, half[1]))
    out: list[tuple[tuple[Any, bool], tuple[Any, bool]]] = []
    budget = ORDERING_PAIRS
    for members in groups.values():
        for i in range(len(members)):
            for j in range(i + 1, len(members)):
                budget -= 1
                if budget < 0:
                    return out  # fewer exclusions: weaker, never wrong
                (a, pa), (b, pb) = members[i], members[j]
                for va in (True, False):
                    for vb in (True, False):
                        if _disjoint(pa if va else _negated(pa), pb if vb else _negated(pb)):
                            out.append(((a, va), (b, vb)))
    return out


def _without_abs(rel: Any) -> Any:
    """s·|g| + r ⋈ 0, with one absolute value as a term (s a nonzero rational), as the equivalent
    relations on g itself: for s > 0 the left side is max(s·g + r, −s·g + r), for s < 0 the min,
    and max ≤ 0 is both ≤ 0, max ≥ 0 either ≥ 0 (min the other way round): |g| ≤ c is g ≤ c and
    −g ≤ c. Anything else unchanged."""
    if rel.rel_op not in (">=", ">", "<=", "<"):
        return rel
    from region_checker.exact import rationalized

    d = sp.expand(rationalized(rel.lhs - rel.rhs))
    kinks = [t for t in sp.Add.make_args(d) if isinstance(t.as_coeff_Mul()[1], sp.Abs)]
    if len(kinks) != 1:
        return rel
    s, inner = kinks[0].as_coeff_Mul()
    if not isinstance(s, sp.Rational) or s == 0:
        return rel
    r, g = d - kinks[0], inner.args[0]
    both = [sp.Rel(s * g + r, 0, rel.rel_op), sp.Rel(-s * g + r, 0, rel.rel_op)]
    upper = rel.rel_op in ("<=", "<")
    return sp.And(*both) if upper == (s > 0) else sp.Or(*both)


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
        if e.exp.is_Integer and e.exp >= 0:
            return _total(e.base)
        # A root or negative power of a base sympy proves positive at every real point
        # (x**2 + y**2 + 1): defined and real everywhere.
        return bool(e.exp.is_Rational) and _total(e.base) and _positive_everywhere(e.base)
    if isinstance(e, sp.atan2):  # total only as an angle wrap: atan2(0, 0) is undefined
        from region_checker.regularity import wrap_argument

        u = wrap_argument(e)
        return u is not None and _total(u)
    if isinstance(e, sp.Add | sp.Mul | sp.sin | sp.cos | sp.exp | sp.atan | sp.Abs | sp.Min | sp.Max):
        return all(_total(a) for a in e.args)
    return False


def _positive_everywhere(e: Any) -> bool:
    """e > 0 at every real point, from sympy's assumptions on real symbols (a sum of even powers
    and a positive constant); anything sympy cannot show is not."""
    real = {s: sp.Dummy(real=True) for s in e.free_symbols}
    return bool(e.xreplace(real).is_positive)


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
