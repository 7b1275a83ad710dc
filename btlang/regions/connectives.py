"""``And`` and ``Or`` built the way sympy builds them, without sympy's second look at the arguments.

sympy's ``And(*args)`` sorts its arguments twice (once in ``And._new_args_filter``, once in
``LatticeOp.__new__``) and converts each through ``as_Boolean``; on a 1 000-node tree that is most
of the region compiler's time. The compiler only ever joins booleans it has built itself (names,
their negations, and joins of those), so :func:`conjunction` and :func:`disjunction` do the one
sort sympy's result needs and construct the same object: equal to ``sp.And(*args)`` /
``sp.Or(*args)``, with the same ``args`` in the same order and the same ``_argset``
(``tests/test_connectives.py`` checks that property over random arguments).

Anything this module does not reproduce exactly is handed to sympy itself: a relational argument
(sympy merges ``x < 1`` with ``1 > x`` and cancels it against its negation), anything that is not a
sympy boolean, and two distinct arguments sympy's order cannot tell apart (their order would then be
the order of a frozenset's iteration).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import sympy as sp
from sympy.core.operations import AssocOp
from sympy.core.sorting import _nodes, default_sort_key
from sympy.logic.boolalg import Boolean, BooleanAtom


def conjunction(*args: Any) -> Any:
    """``sp.And(*args)``, built with one sort of the flattened arguments."""
    return _join(sp.And, args)


def disjunction(*args: Any) -> Any:
    """``sp.Or(*args)``, built with one sort of the flattened arguments."""
    return _join(sp.Or, args)


def _order_key(expr: Any) -> tuple[Any, Any]:
    """The key sympy's ``ordered`` sorts a lattice's arguments by: smaller expressions first, ties
    broken by ``default_sort_key`` (ordered computes the second key only for ties; same order).
    A name, the compiler's commonest argument, is one node with its own key: sympy's functions
    say so too, through three calls each."""
    if type(expr) is sp.Symbol:
        return 1, expr.sort_key()
    return _nodes(expr), default_sort_key(expr)


def _join(cls: Any, args: tuple[Any, ...]) -> Any:
    zero, identity = cls.zero, cls.identity  # And: false absorbs, true is dropped; Or the dual
    unique: dict[Any, None] = {}  # insertion-ordered set: the flattened arguments, each once
    for arg in args:
        if arg is zero:
            return zero
        if arg is identity:
            continue
        if not isinstance(arg, Boolean) or isinstance(arg, BooleanAtom) or arg.is_Relational:
            return cls(*args)
        for part in (arg.args if arg.func is cls else (arg,)):
            if part.is_Relational:
                return cls(*args)
            unique[part] = None
    if not unique:
        return identity
    if len(unique) == 1:
        return next(iter(unique))
    keys = {a: _order_key(a) for a in unique}
    ordered_args = sorted(unique, key=keys.__getitem__)
    if any(keys[a] == keys[b] for a, b in zip(ordered_args, ordered_args[1:])):
        return cls(*args)
    # What LatticeOp.__new__ does after its filter: the Application constructor (cached by sympy
    # on its arguments), then the argument set the lattice operations read.
    obj = super(AssocOp, cls).__new__(cls, *ordered_args)  # type: ignore[misc]
    obj._argset = frozenset(unique)
    return obj


def substitute(expr: Any, rule: Mapping[Any, Any]) -> Any:
    """``expr.xreplace(rule)``, with the joins it rebuilds built by :func:`conjunction` and
    :func:`disjunction` (and a subexpression met twice rebuilt once): the same object."""
    memo: dict[Any, tuple[Any, bool]] = {}

    def walk(e: Any) -> tuple[Any, bool]:  # (the result, whether anything was replaced), as sympy
        if e in rule:
            return rule[e], True
        if not e.args:
            return e, False
        if e in memo:
            return memo[e]
        func = e.func
        if func is sp.And or func is sp.Or or func is sp.Not:
            parts = [walk(a) for a in e.args]
            if any(changed for _, changed in parts):
                args = [value for value, _ in parts]
                join = conjunction if func is sp.And else disjunction if func is sp.Or else sp.Not
                result = join(*args), True
            else:
                result = e, False
        else:  # anything else is sympy's to rebuild (some classes have their own _xreplace)
            result = e._xreplace(rule)
        memo[e] = result
        return result

    return walk(expr)[0]
