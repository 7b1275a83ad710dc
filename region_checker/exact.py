"""Certified evaluation of real constants: enclosures, signs and truth values at exact points.

Every number that decides a verdict (a domain bound, a constant in a predicate, a witness checked
against a predicate) goes through here. Constants are enclosed by mpmath's interval arithmetic
(``mpmath.iv``, directed rounding at every step), first at 60 then at 250 significant digits.
When an enclosure still contains 0 the constant may be exactly zero in disguise
(cos π/7 − cos 2π/7 + cos 3π/7 − 1/2 is): an algebraic constant is then decided by its minimal
polynomial (exact algebra); anything else is *undecided*, never guessed.

Floats are taken at their exact binary value: 0.1 is 3602879701896397/2⁵⁵, not 1/10.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import mpmath
import numpy as np
import sympy as sp
from mpmath import libmp
from sympy.core.relational import Relational

PRECISIONS = (60, 250)  # significant digits tried in turn
MINPOLY_OPS_LIMIT = 60  # larger constants are not given to minimal_polynomial (it can be slow)
FLOAT_MAX = float(np.finfo(np.float64).max)

_iv = mpmath.iv


class NotCertified(ValueError):
    """The constant has no certified enclosure here (not real, undefined, or unsupported)."""


def _iv_rational(r: sp.Rational) -> Any:
    return _iv.mpf(int(r.p)) / int(r.q)


def _enclose(e: Any, memo: dict[Any, Any]) -> Any:
    hit = memo.get(e)
    if hit is not None:
        return hit
    out = _enclose_uncached(e, memo)
    memo[e] = out
    return out


def _enclose_uncached(e: Any, memo: dict[Any, Any]) -> Any:
    if e.free_symbols:
        raise NotCertified(f"{e} is not a constant")
    if isinstance(e, sp.Integer | sp.Rational):
        return _iv_rational(sp.Rational(e))
    if isinstance(e, sp.Float):
        return _iv_rational(sp.Rational(e))  # the exact binary value
    if e is sp.pi:
        return _iv.pi
    if e is sp.E:
        return _iv.e
    if e in (sp.nan, sp.zoo, sp.oo, -sp.oo):
        raise NotCertified(f"{e} is not a finite real number")
    args = [_enclose(a, memo) for a in e.args] if not isinstance(e, sp.Piecewise) else []
    if isinstance(e, sp.Add):
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if isinstance(e, sp.Mul):
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if isinstance(e, sp.Pow):
        base, exponent = e.args
        if exponent.is_Integer:
            n = int(exponent)
            if n < 0 and args[0].a <= 0 <= args[0].b:
                raise NotCertified(f"{e}: division by a value that may be zero")
            return args[0] ** n
        if not args[0].a > 0:
            raise NotCertified(f"{e}: a non-integer power of a base not proved positive")
        return _iv.exp(args[1] * _iv.log(args[0]))
    if isinstance(e, sp.exp):
        return _iv.exp(args[0])
    if isinstance(e, sp.log):
        if not args[0].a > 0:
            raise NotCertified(f"{e}: the logarithm of a value not proved positive")
        return _iv.log(args[0])
    if isinstance(e, sp.sin):
        return _iv.sin(args[0])
    if isinstance(e, sp.cos):
        return _iv.cos(args[0])
    if isinstance(e, sp.tan):
        c = _iv.cos(args[0])
        if c.a <= 0 <= c.b:
            raise NotCertified(f"{e}: the argument may be at a pole")
        return _iv.sin(args[0]) / c
    if isinstance(e, sp.atan):
        return _iv.atan2(args[0], _iv.mpf(1))
    if isinstance(e, sp.atan2):
        y, x = args
        if x.a <= 0 and y.a <= 0 <= y.b:
            raise NotCertified(f"{e}: the point may be on the branch cut of atan2")
        return _iv.atan2(y, x)
    if isinstance(e, sp.Abs):
        a = args[0]
        if a.a >= 0:
            return a
        if a.b <= 0:
            return -a
        return _iv.mpf([0, max(-a.a, a.b)])
    if isinstance(e, sp.sign):
        s = sign(e.args[0])
        if s is None:
            raise NotCertified(f"{e}: the sign of the argument is undecided")
        return _iv.mpf(s)
    if isinstance(e, sp.Min):
        return _iv.mpf([min(a.a for a in args), min(a.b for a in args)])
    if isinstance(e, sp.Max):
        return _iv.mpf([max(a.a for a in args), max(a.b for a in args)])
    if isinstance(e, sp.Piecewise):
        for value, cond in e.args:
            t = truth(cond, {})
            if t is None:
                raise NotCertified(f"{e}: a branch condition is undecided")
            if t:
                return _enclose(value, memo)
        raise NotCertified(f"{e}: no branch applies")
    raise NotCertified(f"no certified enclosure for {type(e).__name__}")


def enclose(e: Any, digits: int = PRECISIONS[0]) -> Any:
    """An ``mpmath.iv`` interval that certainly contains the real constant ``e``."""
    old = _iv.dps
    _iv.dps = digits
    try:
        return _enclose(e if isinstance(e, sp.Basic) else exact_value(e), {})
    except (TypeError, ValueError, ZeroDivisionError, ArithmeticError) as err:
        if isinstance(err, NotCertified):
            raise
        raise NotCertified(str(err)) from err
    finally:
        _iv.dps = old


def is_algebraic(e: Any) -> bool:
    """Built from rationals, √ and rational powers, and sin/cos/tan of rational multiples of π."""
    for node in sp.preorder_traversal(e):
        if isinstance(node, sp.sin | sp.cos | sp.tan):
            if not (node.args[0] / sp.pi).is_Rational:
                return False
        elif isinstance(node, sp.Pow):
            if not node.exp.is_Rational:
                return False
        elif node is sp.pi:
            continue
        elif isinstance(node, sp.Function) and not isinstance(node, sp.Abs):
            return False
        elif node is sp.E or isinstance(node, sp.Float):
            return False
    # π itself is transcendental: it may appear only inside the trigonometric arguments.
    return not any(n is sp.pi for n in _outside_trig(e))


def _outside_trig(e: Any) -> list[Any]:
    if isinstance(e, sp.sin | sp.cos | sp.tan):
        return []
    if not e.args:
        return [e]
    return [n for a in e.args for n in _outside_trig(a)]


def _exactly_zero(e: Any) -> bool:
    """A proof that the constant e is 0, by exact algebra (False: no proof, not a disproof)."""
    if e == 0:
        return True
    if isinstance(e, sp.Abs):  # |a| = 0 iff a = 0
        return _exactly_zero(e.args[0])
    if isinstance(e, sp.Mul):  # a product of finite factors is 0 iff a factor is
        return any(_exactly_zero(a) for a in e.args)
    if isinstance(e, sp.Pow) and e.exp.is_positive:
        return _exactly_zero(e.base)
    if sp.count_ops(e) > MINPOLY_OPS_LIMIT or not is_algebraic(e):
        return False
    t = sp.Dummy("t")
    try:
        return bool(sp.minimal_polynomial(e, t) == t)
    except Exception:  # noqa: BLE001 - sympy raises many kinds here; no proof is the safe answer
        return False


def rationalized(e: Any) -> Any:
    """``e`` with every float replaced by its exact binary value (an integral float exponent by
    the integer), so that substituting exact numbers evaluates exactly instead of in floats."""
    if isinstance(e, bool):
        return sp.true if e else sp.false
    if isinstance(e, int | float):
        return exact_value(e)
    return _rationalized(e)


@functools.lru_cache(maxsize=4096)
def _rationalized(e: Any) -> Any:
    floats = e.atoms(sp.Float)
    if not floats:
        return e
    mapping = {f: sp.Rational(f) for f in floats}  # an integral float becomes an Integer
    return e.xreplace(mapping)


def sign(e: Any) -> int | None:
    """The certified sign of a real constant: -1, 0, +1, or None when it cannot be decided."""
    e = e if isinstance(e, sp.Basic) else exact_value(e)
    if isinstance(e, sp.Rational):
        return int(sp.sign(e))
    if isinstance(e, sp.Float):
        return int(sp.sign(sp.Rational(e)))
    for digits in PRECISIONS:
        try:
            box = enclose(e, digits)
        except NotCertified:
            return None
        if box.a > 0:
            return 1
        if box.b < 0:
            return -1
        if box.a == 0 and box.b == 0:
            return 0
    return 0 if _exactly_zero(e) else None


def exact_rational(e: Any) -> sp.Rational | None:
    """The rational r that the constant e equals, when e is within 1e-12 of a rational of small
    denominator and e − r is proved 0 by exact algebra; else None (also for e already rational)."""
    if isinstance(e, sp.Rational) or not e.is_number:
        return None
    try:
        box = enclose(e)
    except NotCertified:
        return None
    if box.a <= 0 <= box.b:
        return sp.Integer(0) if sign(e) == 0 else None
    mid = (box.a + box.b) / 2
    value = float(mpmath.mpf(mid.a))
    if not math.isfinite(value):
        return None
    from fractions import Fraction

    q = Fraction(value).limit_denominator(10**6)
    if abs(value - float(q)) > 1e-12 * (1 + abs(value)):
        return None
    r = sp.Rational(q.numerator, q.denominator)
    return r if sign(e - r) == 0 else None


def _to_float(raw: Any, upward: bool) -> float:
    value = libmp.to_float(raw, rnd=libmp.round_ceiling if upward else libmp.round_floor)
    # Directed rounding keeps the bound; an overflow to ±inf in the wrong direction would lose it.
    if value == math.inf and not upward:
        return FLOAT_MAX
    if value == -math.inf and upward:
        return -FLOAT_MAX
    return value


def float_enclosure(e: Any) -> tuple[float, float]:
    """Floats lo ≤ e ≤ hi (outward rounded; ±inf only where e is beyond the float range)."""
    try:
        return _float_enclosure_cached(e)
    except TypeError:  # not hashable: enclosed afresh
        return _float_enclosure(e)


@functools.lru_cache(maxsize=1 << 16)
def _float_enclosure_cached(e: Any) -> tuple[float, float]:
    # Interval evaluation meets the same constants in every sub-box pass; the enclosure is a
    # function of the constant's value alone (equal keys are equal numbers), so it is kept.
    return _float_enclosure(e)


def _float_enclosure(e: Any) -> tuple[float, float]:
    box = enclose(e)
    lo_raw, hi_raw = box._mpi_
    return _to_float(lo_raw, upward=False), _to_float(hi_raw, upward=True)


# --- truth at exact points ------------------------------------------------------------------------
def truth(p: Any, values: dict[sp.Symbol, Any]) -> bool | None:
    """Is the predicate true at the exact point ``values``? None when it cannot be decided (a
    boundary point where sides are equal but not provably so, or a value that is not real)."""
    if p is sp.true or p is True:
        return True
    if p is sp.false or p is False:
        return False
    if isinstance(p, sp.And):
        results = [truth(a, values) for a in p.args]
        if False in results:
            return False
        return None if None in results else True
    if isinstance(p, sp.Or):
        results = [truth(a, values) for a in p.args]
        if True in results:
            return True
        return None if None in results else False
    if isinstance(p, sp.Not):
        r = truth(p.args[0], values)
        return None if r is None else not r
    if isinstance(p, sp.ITE):
        c = truth(p.args[0], values)
        return None if c is None else truth(p.args[1] if c else p.args[2], values)
    if isinstance(p, Relational):
        try:
            difference = rationalized(p.lhs - p.rhs).xreplace(values)
        except (TypeError, ValueError):
            return None
        if difference.free_symbols:
            return None
        s = sign(difference)
        if s is None:
            return None
        if isinstance(p, sp.Lt):
            return s < 0
        if isinstance(p, sp.Le):
            return s <= 0
        if isinstance(p, sp.Gt):
            return s > 0
        if isinstance(p, sp.Ge):
            return s >= 0
        if isinstance(p, sp.Eq):
            return s == 0
        if isinstance(p, sp.Ne):
            return s != 0
    return None


def exact_value(v: Any) -> Any:
    """A point coordinate as an exact sympy number (a float at its exact binary value)."""
    if isinstance(v, sp.Basic):
        return sp.Rational(v) if isinstance(v, sp.Float) else v
    if isinstance(v, bool):
        raise TypeError("a coordinate must be a number")
    if isinstance(v, int | np.integer):
        return sp.Integer(int(v))
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"coordinate {f} is not finite")
    return sp.Rational(f)


def point_truth(p: Any, symbols: Sequence[sp.Symbol], point: Sequence[Any]) -> bool | None:
    """:func:`truth` with the point given as coordinates in the order of ``symbols``."""
    try:
        values = {s: exact_value(v) for s, v in zip(symbols, point)}
    except (TypeError, ValueError):
        return None
    return truth(p, values)
