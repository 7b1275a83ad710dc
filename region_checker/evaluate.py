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

import numpy as np
import sympy as sp
from numpy.typing import NDArray


from region_checker import interval as iv
from region_checker.exact import NotCertified, float_enclosure, point_truth

Bool = NDArray[np.bool_]
Truth = tuple[Bool, Bool]  # (certainly true, certainly false)


class UnsupportedExpression(ValueError):
    """The expression uses something the checker has no sound enclosure for."""


def is_wrap(e: Any) -> bool:
    """atan2(sin(u), cos(u)) with the same u: btlang's wrap(u)."""
    if not isinstance(e, sp.atan2):
        return False
    y, x = e.args
    return isinstance(y, sp.sin) and isinstance(x, sp.cos) and y.args[0] == x.args[0]


def is_neg_wrap_pair(e: Any) -> Any:
    """atan2(-sin(u), -cos(u)) = wrap(u + π), how sympy writes wrap(u - π)."""
    if not isinstance(e, sp.atan2):
        return None
    y, x = e.args
    if isinstance(-y, sp.sin) and isinstance(-x, sp.cos) and (-y).args[0] == (-x).args[0]:
        return (-y).args[0]
    return None


def constant_interval(c: Any) -> tuple[float, float]:
    """A float interval certainly enclosing the real constant ``c`` (see :mod:`region_checker.exact`)."""
    try:
        return float_enclosure(c)
    except NotCertified as err:
        raise UnsupportedExpression(f"constant {c}: {err}") from err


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
        if is_wrap(e):
            return iv.ipow(iv.abs_wrap(self.value(e.args[0].args[0])), 2)
        return iv.ipow(self.value(e), 2)

    def _value(self, e: Any) -> iv.Interval:
        n = self.n
        if isinstance(e, sp.Symbol):
            if e not in self.boxes:
                raise UnsupportedExpression(f"no bounds for {e}")
            return self.boxes[e]
        if e.is_number:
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
            if isinstance(exponent, sp.Float) and sp.Rational(exponent).is_Integer and abs(exponent) < 2**31:
                # x**3.0 is real for negative x (sympy evaluates it so): the integer power.
                exponent = sp.Integer(int(exponent))
            if exponent == 2:
                return self.square(base)
            if exponent.is_Integer:
                return iv.ipow(self.value(base), int(exponent))
            if base is sp.E:
                return iv.exp(self.value(exponent))
            # A non-integer power is real only for a nonnegative base (sympy's principal branch
            # is complex below 0): where the base may be negative, nothing is known.
            b = self.value(base)
            if exponent == sp.Rational(1, 2):
                out = iv.sqrt(b)
            elif exponent == sp.Rational(-1, 2):
                out = iv.reciprocal(iv.sqrt(b))
            else:
                out = iv.exp(iv.mul(self.value(exponent), iv.log(b)))
            real = b[0] >= 0
            return np.where(real, out[0], -np.inf), np.where(real, out[1], np.inf)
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
            if is_wrap(e):
                return iv.wrap(self.value(e.args[0].args[0]))
            shifted = is_neg_wrap_pair(e)
            if shifted is not None:
                return iv.wrap(iv.add(self.value(shifted), iv.const(float(iv.PI_LO), float(iv.PI_HI), n)))
            return iv.atan2(self.value(e.args[0]), self.value(e.args[1]))
        if isinstance(e, sp.Abs):
            if is_wrap(e.args[0]):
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
        """Hull of the branches that can be taken (first true condition wins). A condition that may
        be undefined somewhere (a log, a root, a quotient) is never decided: where it is NaN, the
        interpreter's comparison is false and takes a later branch, while intervals enclose only
        where it is defined."""
        lo = np.full(self.n, np.inf)
        hi = np.full(self.n, -np.inf)
        earlier_surely_true = np.zeros(self.n, dtype=bool)
        for value, cond in e.args:
            if defined_everywhere(cond):
                t, f = self.truth(cond)
            else:
                t, f = np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=bool)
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


def exact_truth(p: Any, symbols: Sequence[sp.Symbol], point: Sequence[Any]) -> bool | None:
    """Is ``p`` true at ``point``? Certified (mpmath interval arithmetic, then exact algebra);
    None when it cannot be decided. Floats are taken at their exact binary values."""
    return point_truth(p, symbols, point)


_TOTAL = (sp.Add, sp.Mul, sp.Min, sp.Max, sp.Abs, sp.sign, sp.sin, sp.cos, sp.tanh, sp.atan, sp.atan2, sp.Piecewise,
          sp.functions.elementary.piecewise.ExprCondPair, sp.And, sp.Or, sp.Not, sp.Xor, sp.core.relational.Relational, sp.logic.boolalg.BooleanAtom)


def defined_everywhere(e: Any) -> bool:
    """Whether ``e`` is built only from operations defined at every real argument — sums,
    products, whole non-negative powers, min, max, abs, sign, sin, cos, tanh, atan, atan2,
    if-then-else, comparisons and connectives — so that a float evaluation is never NaN for
    finite arguments that do not overflow. A log, a root, a fractional or negative power, tan, exp
    (which overflows to ∞, and ∞ − ∞ is NaN) or anything else: not known to be."""
    if not isinstance(e, sp.Basic):
        return isinstance(e, bool)
    if e.is_Number:
        return bool(e.is_finite)
    if e.is_Symbol or isinstance(e, sp.logic.boolalg.BooleanAtom) or e is sp.pi:
        return True
    if isinstance(e, sp.Pow):
        return bool(e.exp.is_Integer and e.exp >= 0) and defined_everywhere(e.base)
    if isinstance(e, _TOTAL):
        return all(defined_everywhere(a) for a in e.args)
    return False
