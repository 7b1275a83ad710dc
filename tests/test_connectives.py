"""btlang.regions.connectives builds the very objects sympy's And/Or build: equal, same args, same order.

The region compiler's regions are compared, hashed, substituted into and printed by sympy; a join
built in another argument order would be a different sympy object (``==`` compares ``args``), so
this is checked as identity of structure, not only of truth tables."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sympy.core.cache import clear_cache

from btlang.regions.connectives import conjunction, disjunction, substitute

NAMES = sp.symbols("a b c S1 S10 S2 x_1 P3_2")
x, y = sp.symbols("x y", real=True)
# sp.Gt(1, x) is another object than x < 1 with the same canonical form; x >= 1 is its negation
RELATIONS = [x < 1, sp.Gt(1, x), x >= 1, sp.Le(1, x), y > 0, x < y]


def _booleans(relations: bool) -> st.SearchStrategy:
    literal = st.sampled_from(NAMES).flatmap(lambda s: st.sampled_from([s, sp.Not(s)]))
    leaves = st.one_of(literal, st.sampled_from([sp.true, sp.false]),
                       *([st.sampled_from(RELATIONS)] if relations else []))
    return st.recursive(
        leaves,
        lambda inner: st.one_of(
            st.lists(inner, min_size=0, max_size=4).map(lambda a: sp.And(*a)),
            st.lists(inner, min_size=0, max_size=4).map(lambda a: sp.Or(*a)),
            inner.map(sp.Not),
        ),
        max_leaves=10,
    )


def _same(build: Callable[[], Any], reference: Callable[[], Any]) -> None:
    """sympy caches constructed objects, so the two may be one object; the reference's attributes
    are read first, and the cache is cleared before ours is built, so ours is built afresh."""
    theirs = reference()
    expected = (type(theirs), theirs.args, getattr(theirs, "_argset", None), hash(theirs), sp.srepr(theirs))
    clear_cache()
    ours = build()
    assert ours == theirs
    assert (type(ours), ours.args, getattr(ours, "_argset", None), hash(ours), sp.srepr(ours)) == expected


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_booleans(relations=True), min_size=0, max_size=6))
def test_conjunction_and_disjunction_build_what_sympy_builds(args: list) -> None:
    _same(lambda: conjunction(*args), lambda: sp.And(*args))
    _same(lambda: disjunction(*args), lambda: sp.Or(*args))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_booleans(relations=False), min_size=2, max_size=6))
def test_joins_of_joins_are_the_same_objects_all_the_way_down(args: list) -> None:
    """Built from our own joins (as the compiler does), the result is still sympy's."""
    ours = [conjunction(*args[: len(args) // 2]), disjunction(*args[len(args) // 2:])]
    theirs = [sp.And(*args[: len(args) // 2]), sp.Or(*args[len(args) // 2:])]
    _same(lambda: conjunction(*ours), lambda: sp.And(*theirs))
    _same(lambda: disjunction(*ours), lambda: sp.Or(*theirs))


def test_the_cases_sympy_simplifies_are_left_to_sympy() -> None:
    a = NAMES[0]
    # relations merged by their canonical form and cancelled against their negation
    assert conjunction(x < 1, 1 > x) == sp.And(x < 1, 1 > x) == (x < 1)
    assert conjunction(x < 1, x >= 1) is sp.false
    assert disjunction(x < 1, x >= 1) is sp.true
    # ... also when a relation comes inside a join that is flattened into this one
    assert conjunction(sp.And(x < 1, a), x >= 1) is sp.false
    # (sympy's Or compares relations before it flattens: the same object as sympy's, not true)
    assert disjunction(sp.Or(x < 1, a), x >= 1).args == sp.Or(sp.Or(x < 1, a), x >= 1).args
    assert conjunction(sp.And(x < 1, a), sp.And(x >= 1, NAMES[1])) is sp.false
    assert conjunction(sp.And(sp.Gt(1, x), a), x < 1) == sp.And(sp.Gt(1, x), a, x < 1)
    # absorbing and neutral elements, flattening, one argument, none
    assert conjunction(a, sp.false) is sp.false and disjunction(a, sp.true) is sp.true
    assert conjunction() is sp.true and disjunction() is sp.false
    assert conjunction(a, sp.true) is a
    assert conjunction(sp.And(a, NAMES[1]), NAMES[2]).args == sp.And(a, NAMES[1], NAMES[2]).args
    # two objects sympy's order cannot tell apart (same name, other assumptions): its order is
    # a frozenset's, so ours must be whatever sympy's is
    twin = sp.Symbol("a", positive=True)
    for args in ((a, twin), (twin, a), (sp.Not(a), sp.Not(twin), NAMES[1])):
        _same(lambda: conjunction(*args), lambda: sp.And(*args))
        _same(lambda: disjunction(*args), lambda: sp.Or(*args))
    # python booleans are sympy's to convert
    assert conjunction(a, True) is a and disjunction(a, False) is a


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_booleans(relations=True),
       st.dictionaries(st.sampled_from(NAMES + (x < 1, sp.And(*NAMES[:2]), sp.Not(NAMES[2]))),
                       _booleans(relations=True), max_size=4))
def test_substitute_is_xreplace(expr: Any, rule: dict) -> None:
    """What the compiler's name expansion uses: the same object as sympy's xreplace, including a
    replacement that makes a join collapse (true into an And, a name and its negation)."""
    _same(lambda: substitute(expr, rule), lambda: expr.xreplace(rule))


def test_substitute_leaves_other_classes_to_sympy() -> None:
    a, b = NAMES[:2]
    expr = sp.Piecewise((x, sp.And(a, b)), (1, True)) < 2
    _same(lambda: substitute(expr, {a: sp.true}), lambda: expr.xreplace({a: sp.true}))
    _same(lambda: substitute(sp.And(a, b), {}), lambda: sp.And(a, b).xreplace({}))
    # a whole join as the key, as xreplace matches it
    assert substitute(sp.Or(sp.And(a, b), NAMES[2]), {sp.And(a, b): sp.true}) is sp.true
