"""The symbolic stage of a search: relations decided exactly before any box is split —
contradictory bounds, relations sympy decides, a symbol solved for, constants shifted into an
extremum.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.core.relational import Relational

from region_checker.exact import exact_rational, is_algebraic, sign

_DECIDED: dict[Any, Any] = {}  # relations decided once, by their sympy object


SYMBOLIC_OPS_LIMIT = 60


def _contradictory_bounds(conjuncts: tuple[Any, ...]) -> bool:
    """Do two conjuncts bound the same expression from both sides with an empty gap?"""
    lower: dict[Any, list[tuple[Any, bool]]] = {}
    upper: dict[Any, list[tuple[Any, bool]]] = {}
    for c in conjuncts:
        if not isinstance(c, Relational) or isinstance(c, sp.Eq | sp.Ne):
            continue
        for expr, bound, is_lower in ((c.lhs, c.rhs, isinstance(c, sp.Gt | sp.Ge)),
                                      (c.rhs, c.lhs, isinstance(c, sp.Lt | sp.Le))):
            if bound.is_number and not expr.is_number:
                strict = isinstance(c, sp.Gt | sp.Lt)
                (lower if is_lower else upper).setdefault(expr, []).append((bound, strict))
    for expr, lows in lower.items():
        for lo, lo_strict in lows:
            for hi, hi_strict in upper.get(expr, []):
                gap = sign(hi - lo)
                if gap is not None and (gap < 0 or (gap == 0 and (lo_strict or hi_strict))):
                    return True
    return False


_TRIG = (sp.sin, sp.cos, sp.tan)
# trigsimp's rules rewrite sin(n·x) through multiple-angle formulas, whose size grows with n: sin(10¹²·x)
# exhausts memory. Identities between small multiples are all it is here to find.
MAX_ANGLE_MULTIPLE = 16


def _small_multiple_angles(expr: Any) -> bool:
    """Whether every trigonometric argument's numeric coefficients are at most MAX_ANGLE_MULTIPLE in size."""
    for f in expr.atoms(*_TRIG):
        for term in sp.Add.make_args(f.args[0]):
            coefficient, _ = term.as_coeff_Mul()
            if abs(coefficient) > MAX_ANGLE_MULTIPLE:
                return False
    return True


def _decide_relation(p: Any) -> Any:
    """A relation whose sides differ by a constant, decided; otherwise the relation itself.

    Cheap first (expand), trigonometric identities only where there are trigonometric functions;
    cached, because the same relations recur across claims.
    """
    hit = _DECIDED.get(p)
    if hit is not None:
        return hit
    out = _shift_into_extremum(_without_zero_constants(p))
    difference = out.lhs - out.rhs
    if difference.is_number:
        out = _decided(out, difference)
    elif 0 < sp.count_ops(difference) <= SYMBOLIC_OPS_LIMIT:
        try:
            reduced = sp.expand(difference)
            if (not reduced.is_number and reduced.has(*_TRIG) and sp.count_ops(reduced) <= 30
                    and _small_multiple_angles(reduced)):
                reduced = sp.trigsimp(reduced)
        except (TypeError, ValueError):  # sympy rebuilding Min/Max of incomparable constants
            reduced = None
        if reduced is not None:
            out = _decided(out, reduced) if reduced.is_number else _solved_for_symbol(out, reduced)
    _DECIDED[p] = out
    return out


_FLIPPED = {sp.Lt: sp.Gt, sp.Le: sp.Ge, sp.Gt: sp.Lt, sp.Ge: sp.Le}


def _solved_for_symbol(p: Any, difference: Any) -> Any:
    """a·x + b ⋈ 0 (numbers a, b) as x ⋈ −b/a, flipped when a < 0: a bound on x alone, which the
    search intersects with D exactly (10²⁰⁰·x < 10²⁰⁰/3 on [1/3, 1] is then empty)."""
    symbols = difference.free_symbols
    if len(symbols) != 1:
        return p
    (x,) = symbols
    a = sp.diff(difference, x)
    b = difference - a * x
    if not (a.is_number and sp.expand(b).is_number):
        return p
    s = sign(a)
    if not s:
        return p
    relation = type(p) if s > 0 else _FLIPPED[type(p)]
    return relation(x, -b / a)


def _decided(p: Any, difference: Any) -> Any:
    """The relation decided from the certified sign of lhs − rhs (itself when undecided)."""
    s = sign(difference)
    if s is None:
        return p
    holds = {sp.Lt: s < 0, sp.Le: s <= 0, sp.Gt: s > 0, sp.Ge: s >= 0}[type(p)]
    return sp.true if holds else sp.false


def _without_zero_constants(p: Any) -> Any:
    """Constant subterms that are exactly rational in disguise replaced by that rational: Z = cos π/7
    − cos 2π/7 + cos 3π/7 − 1/2 by 0, 1 + Z by 1 (exact algebra, :func:`exact_rational`), so that
    intervals, which can only enclose such constants, need not decide them."""
    mapping: dict[Any, Any] = {}

    def visit(e: Any) -> None:
        if e.is_Atom:
            return
        if e.is_number:
            r = exact_rational(e)
            if r is not None:
                mapping[e] = r
                return
            if isinstance(e, sp.Add):  # π + Z is flattened: its algebraic terms together are 0
                algebraic = [a for a in e.args if is_algebraic(a)]
                if 2 <= len(algebraic) < len(e.args):
                    r = exact_rational(sp.Add(*algebraic))
                    if r is not None:
                        mapping[e] = sp.Add(*[a for a in e.args if a not in algebraic], r)
                        return
        for a in e.args:
            visit(a)

    visit(p.lhs)
    visit(p.rhs)
    if not mapping:
        return p
    return type(p)(p.lhs.xreplace(mapping), p.rhs.xreplace(mapping), evaluate=False)


def _shift_into_extremum(p: Any) -> Any:
    """Max(a, b) ⋈ c as Max(a − c, b − c) ⋈ 0 for a constant c (likewise Min): an interval then
    sees that Max(x, c) ≥ c, which evaluating the two sides apart cannot."""
    for lhs, rhs, flip in ((p.lhs, p.rhs, False), (p.rhs, p.lhs, True)):
        if isinstance(lhs, sp.Min | sp.Max) and rhs.is_number and rhs != 0:
            shifted = lhs.func(*[a - rhs for a in lhs.args], evaluate=False)
            return type(p)(sp.Integer(0), shifted, evaluate=False) if flip else \
                type(p)(shifted, sp.Integer(0), evaluate=False)
    return p


def symbolic_stage(p: Any) -> Any:
    """Decide relations whose two sides differ by a constant (sin²+cos² ≤ 1 + ε, say), and
    conjunctions that bound one expression from both sides with nothing in between."""
    if isinstance(p, sp.And):
        args = [symbolic_stage(a) for a in p.args]
        out = sp.And(*args)
        if isinstance(out, sp.And) and _contradictory_bounds(out.args):
            return sp.false
        return out
    if isinstance(p, sp.Or | sp.Not):
        return type(p)(*[symbolic_stage(a) for a in p.args])
    if isinstance(p, Relational) and not isinstance(p, sp.Eq | sp.Ne):
        return _decide_relation(p)
    return p
