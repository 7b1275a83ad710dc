"""Evaluating sympy expressions and predicates on boxes (intervals) and on points (floats).

Predicates evaluate to two boolean arrays: ``certainly_true`` and ``certainly_false``; where
neither holds the box is undecided. Both are sound: a box reported certainly false contains no
point satisfying the predicate.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import mpmath
import numpy as np
import sympy as sp
from numpy.typing import NDArray

from sympy.core.relational import Relational

from region_checker import interval as iv

Bool = NDArray[np.bool_]
Truth = tuple[Bool, Bool]  # (certainly true, certainly false)


class UnsupportedExpression(ValueError):
    """The expression uses something the checker has no sound enclosure for."""


def _is_wrap(e: Any) -> bool:
    """atan2(sin(u), cos(u)) with the same u: btlang's wrap(u)."""
    if not isinstance(e, sp.atan2):
        return False
    y, x = e.args
    return isinstance(y, sp.sin) and isinstance(x, sp.cos) and y.args[0] == x.args[0]


def _is_neg_wrap_pair(e: Any) -> Any:
    """atan2(-sin(u), -cos(u)) = wrap(u + π), how sympy writes wrap(u - π)."""
    if not isinstance(e, sp.atan2):
        return None
    y, x = e.args
    if isinstance(-y, sp.sin) and isinstance(-x, sp.cos) and (-y).args[0] == (-x).args[0]:
        return (-y).args[0]
    return None


def constant_interval(c: Any) -> tuple[float, float]:
    """A float interval enclosing the real constant ``c``."""
    if c is sp.pi:
        return float(iv.PI_LO), float(iv.PI_HI)
    if isinstance(c, sp.Integer) and abs(int(c)) < 2**53:
        return float(c), float(c)
    if isinstance(c, sp.Rational):
        value = float(c)
        if sp.Rational(value) == c:
            return value, value
        return float(np.nextafter(value, -np.inf)), float(np.nextafter(value, np.inf))
    # Any other real constant: 30 correct digits, then outward.
    value = sp.N(c, 30)
    if not value.is_real:
        raise UnsupportedExpression(f"constant {c} is not real")
    f = float(value)
    return float(np.nextafter(np.nextafter(f, -np.inf), -np.inf)), float(np.nextafter(np.nextafter(f, np.inf), np.inf))


_FORMS: dict[Any, Any] = {}


def quadratic_form(e: Any) -> tuple[list[Any], float] | None:
    """If ``e`` is Σ c_ij·a_i·a_j (numeric c, a_i non-numeric factors) with Q positive definite,
    the atoms a_i and a μ > 0 with xᵀQx ≥ μ‖x‖², certified by an exact LDLᵀ of Q − μI."""
    if e in _FORMS:
        return _FORMS[e]  # type: ignore[no-any-return]
    result = None
    atoms: list[Any] = []
    entries: dict[tuple[int, int], Any] = {}
    ok = len(e.args) >= 2
    for term in e.args if ok else ():
        coeff, rest = term.as_coeff_Mul()
        factors = []
        for f in sp.Mul.make_args(rest):
            if isinstance(f, sp.Pow) and f.exp == 2:
                factors += [f.base, f.base]
            else:
                factors.append(f)
        if len(factors) != 2 or not coeff.is_Rational or any(f.is_number for f in factors):
            ok = False
            break
        idx = []
        for f in factors:
            if f not in atoms:
                atoms.append(f)
            idx.append(atoms.index(f))
        i, j = sorted(idx)
        entries[(i, j)] = entries.get((i, j), 0) + coeff
    if ok and 2 <= len(atoms) <= 12:
        from fractions import Fraction

        n = len(atoms)
        Q = [[Fraction(0)] * n for _ in range(n)]
        for (i, j), c in entries.items():
            c = Fraction(int(c.p), int(c.q))
            if i == j:
                Q[i][i] += c
            else:
                Q[i][j] += c / 2
                Q[j][i] += c / 2
        eig = np.linalg.eigvalsh(np.array([[float(q) for q in row] for row in Q]))
        mu = Fraction(float(eig[0]) * 0.99)
        if eig[0] > 0 and positive_definite([[Q[i][j] - (mu if i == j else 0) for j in range(n)] for i in range(n)]):
            result = (atoms, float(mu))
    _FORMS[e] = result
    return result


def sqrt_upper(q: Fraction) -> Fraction:
    """A rational upper bound of √q (q ≥ 0)."""
    s = Fraction(float(np.nextafter(math.sqrt(float(q)), np.inf)))
    while s * s < q:
        s *= Fraction(1000001, 1000000)
    return s


def positive_definite(M: list[list[Any]]) -> bool:
    """Exact LDLᵀ on rationals: positive definite iff every pivot is positive."""
    M = [row[:] for row in M]
    n = len(M)
    for k in range(n):
        if M[k][k] <= 0:
            return False
        for i in range(k + 1, n):
            factor = M[i][k] / M[k][k]
            for j in range(k, n):
                M[i][j] -= factor * M[k][j]
    return True


class IntervalEvaluator:
    """Evaluates expressions over boxes. ``boxes`` maps each symbol to (lo, hi) arrays."""

    def __init__(self, boxes: dict[sp.Symbol, iv.Interval], n: int):
        self.boxes = boxes
        self.n = n
        self.cache: dict[Any, Any] = {}

    def value(self, e: Any) -> iv.Interval:
        hit = self.cache.get(e)
        if hit is not None:
            return hit  # type: ignore[no-any-return]
        out = self._value(e)
        self.cache[e] = out
        return out

    def square(self, e: Any) -> iv.Interval:
        """e², sharp for wrap(u) at the jump (|wrap| near π there, not near 0)."""
        if _is_wrap(e):
            return iv.ipow(iv.abs_wrap(self.value(e.args[0].args[0])), 2)
        return iv.ipow(self.value(e), 2)

    def _value(self, e: Any) -> iv.Interval:
        n = self.n
        if isinstance(e, sp.Symbol):
            if e not in self.boxes:
                raise UnsupportedExpression(f"no bounds for {e}")
            return self.boxes[e]
        if e.is_number and not e.has(sp.Piecewise):
            lo, hi = constant_interval(e)
            return iv.const(lo, hi, n)
        if isinstance(e, sp.Add):
            out = self.value(e.args[0])
            for a in e.args[1:]:
                out = iv.add(out, self.value(a))
            form = quadratic_form(e)
            if form is not None:
                # xᵀQx ≥ μ·Σ x_i² with μ certified exactly: much tighter than term-by-term bounds.
                atoms, mu = form
                squares = iv.const(0.0, 0.0, n)
                for a in atoms:
                    squares = iv.add(squares, self.square(a))
                lower = iv.down(squares[0] * mu) if mu >= 0 else -np.inf
                out = (np.maximum(out[0], lower), out[1])
            return out
        if isinstance(e, sp.Mul):
            out = self.value(e.args[0])
            for a in e.args[1:]:
                out = iv.mul(out, self.value(a))
            return out
        if isinstance(e, sp.Pow):
            base, exponent = e.args
            if exponent == 2:
                return self.square(base)
            if exponent.is_Integer:
                return iv.ipow(self.value(base), int(exponent))
            if exponent == sp.Rational(1, 2):
                return iv.sqrt(self.value(base))
            if exponent == sp.Rational(-1, 2):
                return iv.reciprocal(iv.sqrt(self.value(base)))
            if base is sp.E:
                return iv.exp(self.value(exponent))
            return iv.exp(iv.mul(self.value(exponent), iv.log(self.value(base))))
        if isinstance(e, sp.exp):
            return iv.exp(self.value(e.args[0]))
        if isinstance(e, sp.log):
            return iv.log(self.value(e.args[0]))
        if isinstance(e, sp.sin):
            return iv.sin(self.value(e.args[0]))
        if isinstance(e, sp.cos):
            return iv.cos(self.value(e.args[0]))
        if isinstance(e, sp.tan):
            return iv.tan(self.value(e.args[0]))
        if isinstance(e, sp.atan):
            return iv.atan(self.value(e.args[0]))
        if isinstance(e, sp.atan2):
            if _is_wrap(e):
                return iv.wrap(self.value(e.args[0].args[0]))
            shifted = _is_neg_wrap_pair(e)
            if shifted is not None:
                return iv.wrap(iv.add(self.value(shifted), iv.const(float(iv.PI_LO), float(iv.PI_HI), n)))
            return iv.atan2(self.value(e.args[0]), self.value(e.args[1]))
        if isinstance(e, sp.Abs):
            if _is_wrap(e.args[0]):
                return iv.abs_wrap(self.value(e.args[0].args[0].args[0]))
            return iv.iabs(self.value(e.args[0]))
        if isinstance(e, sp.sign):
            return iv.sign(self.value(e.args[0]))
        if isinstance(e, sp.Min):
            return iv.imin(*[self.value(a) for a in e.args])
        if isinstance(e, sp.Max):
            return iv.imax(*[self.value(a) for a in e.args])
        if isinstance(e, sp.Piecewise):
            return self._piecewise(e)
        raise UnsupportedExpression(f"no interval enclosure for {type(e).__name__}")

    def _piecewise(self, e: sp.Piecewise) -> iv.Interval:
        """Hull of the branches that can be taken (first true condition wins)."""
        lo = np.full(self.n, np.inf)
        hi = np.full(self.n, -np.inf)
        earlier_surely_true = np.zeros(self.n, dtype=bool)
        for value, cond in e.args:
            t, f = self.truth(cond)
            possible = ~f & ~earlier_surely_true
            if possible.any():
                vlo, vhi = self.value(value)
                lo = np.where(possible, np.minimum(lo, vlo), lo)
                hi = np.where(possible, np.maximum(hi, vhi), hi)
            earlier_surely_true |= t
        # No branch possible cannot happen for a total Piecewise; stay sound regardless.
        lo = np.where(lo > hi, -np.inf, lo)
        hi = np.where(np.isneginf(hi), np.inf, hi)
        return lo, hi

    # --- predicates ------------------------------------------------------------------------
    def truth(self, p: Any) -> Truth:
        key = ("truth", p)
        hit = self.cache.get(key)
        if hit is not None:
            return hit  # type: ignore[no-any-return]
        out = self._truth(p)
        self.cache[key] = out
        return out

    def _truth(self, p: Any) -> Truth:
        n = self.n
        if p is sp.true or p is True:
            return np.ones(n, bool), np.zeros(n, bool)
        if p is sp.false or p is False:
            return np.zeros(n, bool), np.ones(n, bool)
        if isinstance(p, sp.And):
            parts = [self.truth(a) for a in p.args]
            return np.logical_and.reduce([t for t, _ in parts]), np.logical_or.reduce([f for _, f in parts])
        if isinstance(p, sp.Or):
            parts = [self.truth(a) for a in p.args]
            return np.logical_or.reduce([t for t, _ in parts]), np.logical_and.reduce([f for _, f in parts])
        if isinstance(p, sp.Not):
            t, f = self.truth(p.args[0])
            return f, t
        if isinstance(p, sp.ITE):
            c, a, b = p.args
            return self.truth(sp.Or(sp.And(c, a), sp.And(sp.Not(c), b)))
        if isinstance(p, (sp.Lt, sp.Le, sp.Gt, sp.Ge)):
            lhs, rhs = self.value(p.lhs), self.value(p.rhs)
            if isinstance(p, (sp.Gt, sp.Ge)):
                lhs, rhs = rhs, lhs  # now lhs < rhs or lhs <= rhs
            if isinstance(p, (sp.Lt, sp.Gt)):
                return lhs[1] < rhs[0], lhs[0] >= rhs[1]
            return lhs[1] <= rhs[0], lhs[0] > rhs[1]
        if isinstance(p, sp.Eq):
            lhs, rhs = self.value(p.lhs), self.value(p.rhs)
            disjoint = (lhs[1] < rhs[0]) | (rhs[1] < lhs[0])
            point = (lhs[0] == lhs[1]) & (rhs[0] == rhs[1]) & (lhs[0] == rhs[0])
            return point, disjoint
        if isinstance(p, sp.Ne):
            t, f = self.truth(sp.Eq(p.lhs, p.rhs))
            return f, t
        raise UnsupportedExpression(f"not a predicate the checker understands: {type(p).__name__}")


def interval_truth(p: Any, symbols: Sequence[sp.Symbol], lo: NDArray[np.float64],
                   hi: NDArray[np.float64]) -> Truth:
    """Three-valued truth of ``p`` on boxes ``lo[k] ≤ x ≤ hi[k]`` (arrays of shape (K, n))."""
    boxes = {s: (lo[:, j].copy(), hi[:, j].copy()) for j, s in enumerate(symbols)}
    return IntervalEvaluator(boxes, lo.shape[0]).truth(p)


def interval_value(e: Any, symbols: Sequence[sp.Symbol], lo: NDArray[np.float64],
                   hi: NDArray[np.float64]) -> iv.Interval:
    boxes = {s: (lo[:, j].copy(), hi[:, j].copy()) for j, s in enumerate(symbols)}
    return IntervalEvaluator(boxes, lo.shape[0]).value(e)


def float_function(symbols: Sequence[sp.Symbol], e: Any) -> Callable[..., Any]:
    """Fast numpy evaluation at points (for falsification only; never for proofs)."""
    return _lambdified(tuple(symbols), e)


@functools.lru_cache(maxsize=1024)
def _lambdified(symbols: tuple[sp.Symbol, ...], e: Any) -> Callable[..., Any]:
    # cse=True evaluates faster but takes far longer to build for the large predicates of the
    # vector-field claims, which are evaluated only a few times.
    return sp.lambdify(list(symbols), e, modules="numpy", cse=sp.count_ops(e) < 200)


MP_DIGITS = 50


def exact_truth(p: Any, symbols: Sequence[sp.Symbol], point: Sequence[Any]) -> bool | None:
    """Is ``p`` true at ``point``, evaluated with mpmath at 50 digits? None when too close to call.

    Points are taken as the exact values of their floats (or the sympy numbers given).
    """
    values = {s: (sp.Rational(v) if isinstance(v, float) else v) for s, v in zip(symbols, point)}
    with mpmath.workdps(MP_DIGITS):
        return _mp_truth(p, values)


def _mp_value(e: Any, values: dict[sp.Symbol, Any]) -> Any:
    if isinstance(e, sp.Piecewise):
        for value, cond in e.args:
            t = _mp_truth(cond, values)
            if t is None:
                raise _TooClose()
            if t:
                return _mp_value(value, values)
        raise _TooClose()
    substituted = e.xreplace(values)
    if substituted.has(sp.Piecewise):
        return _mp_value(sp.piecewise_fold(substituted), values)
    number = sp.N(substituted, MP_DIGITS)
    if not number.is_real or not number.is_finite:
        raise _TooClose()
    return mpmath.mpf(str(number))


class _TooClose(Exception):
    pass


def _mp_truth(p: Any, values: dict[sp.Symbol, Any]) -> bool | None:
    if p is sp.true or p is True:
        return True
    if p is sp.false or p is False:
        return False
    try:
        if isinstance(p, sp.And):
            results = [_mp_truth(a, values) for a in p.args]
            if False in results:
                return False
            return None if None in results else True
        if isinstance(p, sp.Or):
            results = [_mp_truth(a, values) for a in p.args]
            if True in results:
                return True
            return None if None in results else False
        if isinstance(p, sp.Not):
            r = _mp_truth(p.args[0], values)
            return None if r is None else not r
        if isinstance(p, sp.ITE):
            return _mp_truth(sp.Or(sp.And(p.args[0], p.args[1]), sp.And(sp.Not(p.args[0]), p.args[2])), values)
        if isinstance(p, Relational):
            exact = p.xreplace(values)
            if exact is sp.true or exact is sp.false:  # sympy decided it exactly
                return bool(exact)
            lhs, rhs = _mp_value(p.lhs, values), _mp_value(p.rhs, values)
            gap = lhs - rhs
            tolerance = mpmath.mpf(10) ** (-(MP_DIGITS - 10)) * (1 + abs(lhs) + abs(rhs))
            if abs(gap) <= tolerance:
                return None  # equality or a boundary: not decidable numerically
            if isinstance(p, (sp.Lt, sp.Le)):
                return bool(gap < 0)
            if isinstance(p, (sp.Gt, sp.Ge)):
                return bool(gap > 0)
            if isinstance(p, sp.Eq):
                return False
            if isinstance(p, sp.Ne):
                return True
    except (_TooClose, TypeError, ValueError, ZeroDivisionError):
        return None  # undefined (atan2(0, 0), 0/0) or too close to call
    raise UnsupportedExpression(f"cannot evaluate {type(p).__name__} exactly")
