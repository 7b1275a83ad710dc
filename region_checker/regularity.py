"""Smoothness and periodicity, proved on a box: the preconditions of the derivative-based rules.

A Lie derivative ḣ = ∇h·f, a Jacobian, a mean-value or a Taylor form is only meaningful where
the expression is differentiable. :func:`irregularity` proves, node by node with intervals on a
box, that an expression is C¹ (``allow_abs_products``) or analytic there:

* polynomials, sin, cos, exp, atan are analytic everywhere;
* log, √ and other non-integer powers need their argument > 0 on the box, negative powers a
  nonzero base, tan a nonzero cosine, atan2 a box off its branch cut {x ≤ 0, y = 0};
* Abs, sign, Min, Max, Piecewise and the angle wrap (an atan2) are kinks or jumps: allowed only
  where intervals decide their branch on the whole box, and, for C¹, the product a·|a| (which is
  sign(a)·a², C¹ with derivative 2|a|·a′).

It returns None when the property is proved, else the reason it is not: never a false "smooth".
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from region_checker.evaluate import IntervalEvaluator, is_wrap


def _interval(ev: IntervalEvaluator, e: Any) -> tuple[float, float]:
    lo, hi = ev.value(e)
    return float(np.min(lo)), float(np.max(hi))


def irregularity(e: Any, ev: IntervalEvaluator, allow_abs_products: bool = False) -> str | None:
    """None if ``e`` is proved C¹ (analytic unless ``allow_abs_products``) on every box of ``ev``;
    otherwise why not."""
    if not isinstance(e, sp.Basic) or e.is_Atom:
        return None
    if e.is_number:
        return None
    if isinstance(e, sp.Mul) and allow_abs_products:
        factors = list(e.args)
        for a in [f for f in factors if isinstance(f, sp.Abs)]:
            inner = a.args[0]
            compensated = any(f == inner or (isinstance(f, sp.Pow) and f.base == inner and f.exp.is_Integer
                                             and f.exp > 0) for f in factors)
            if compensated:
                reason = irregularity(inner, ev, allow_abs_products)
                if reason is not None:
                    return reason
                factors.remove(a)
        return next((r for f in factors if (r := irregularity(f, ev, allow_abs_products)) is not None), None)
    reason = _node(e, ev)
    if reason is not None:
        return reason
    return next((r for a in e.args if (r := irregularity(a, ev, allow_abs_products)) is not None), None)


def _node(e: Any, ev: IntervalEvaluator) -> str | None:
    """The regularity of the node itself, given C¹/analytic arguments."""
    if isinstance(e, sp.Add | sp.Mul | sp.sin | sp.cos | sp.exp | sp.atan):
        return None
    if isinstance(e, sp.Pow):
        base, exponent = e.args
        if exponent.is_Integer and exponent >= 0:
            return None
        lo, hi = _interval(ev, base)
        if exponent.is_Integer:
            return None if lo > 0 or hi < 0 else f"{e}: the base may be 0"
        return None if lo > 0 else f"{e}: a non-integer power of a base not proved positive"
    if isinstance(e, sp.log):
        return None if _interval(ev, e.args[0])[0] > 0 else f"{e}: the argument is not proved positive"
    if isinstance(e, sp.tan):
        lo, hi = _interval(ev, sp.cos(e.args[0]))
        return None if lo > 0 or hi < 0 else f"{e}: the argument may reach a pole"
    if isinstance(e, sp.atan2):
        ylo, yhi = _interval(ev, e.args[0])
        xlo, _ = _interval(ev, e.args[1])
        if xlo > 0 or ylo > 0 or yhi < 0:
            return None
        what = "the angle wrap" if is_wrap(e) else "atan2"
        return f"{e}: {what} jumps on its branch cut, which the box meets"
    if isinstance(e, sp.Abs):
        lo, hi = _interval(ev, e.args[0])
        return None if lo > 0 or hi < 0 else f"{e}: a kink where the argument is 0"
    if isinstance(e, sp.sign):
        lo, hi = _interval(ev, e.args[0])
        return None if lo > 0 or hi < 0 else f"{e}: a jump where the argument is 0"
    if isinstance(e, sp.Min | sp.Max):
        vals = [_interval(ev, a) for a in e.args]
        for i, (lo_i, hi_i) in enumerate(vals):
            others = [v for j, v in enumerate(vals) if j != i]
            if isinstance(e, sp.Min) and all(hi_i < v[0] for v in others):
                return None
            if isinstance(e, sp.Max) and all(lo_i > v[1] for v in others):
                return None
        return f"{e}: a kink where two arguments meet"
    if isinstance(e, sp.Piecewise):
        return f"{e}: a piecewise definition (may jump at a branch boundary)"
    return f"{type(e).__name__}: not known to be smooth"


def discontinuity(e: Any, ev: IntervalEvaluator) -> str | None:
    """None if ``e`` is proved continuous on every box of ``ev``, else why not. Kinks (Abs, Min,
    Max) are continuous; so are the even functions of an angle wrap (|wrap(u)|, wrap(u)², the
    distance to a multiple of 2π), whose jump from π to −π they do not see."""
    if not isinstance(e, sp.Basic) or e.is_Atom or e.is_number:
        return None
    wrap_arg = wrap_argument(e.args[0]) if e.args else None
    if wrap_arg is not None and (isinstance(e, sp.Abs | sp.sin | sp.cos)
                                 or isinstance(e, sp.Pow) and e.exp.is_Integer and e.exp > 0 and e.exp % 2 == 0):
        return discontinuity(wrap_arg, ev)
    if isinstance(e, sp.Add | sp.Mul | sp.sin | sp.cos | sp.exp | sp.atan | sp.Abs | sp.Min | sp.Max):
        reason = None
    elif isinstance(e, sp.Pow) and not e.exp.is_Integer and e.exp.is_positive:
        reason = None if _interval(ev, e.base)[0] >= 0 else f"{e}: a non-integer power of a base not proved >= 0"
    else:
        reason = _node(e, ev)  # where smooth on the box, certainly continuous there
    if reason is not None:
        return reason
    return next((r for a in e.args if (r := discontinuity(a, ev)) is not None), None)


def wrap_argument(e: Any) -> Any:
    """u for btlang's wrap(u) = atan2(sin u, cos u), or for atan2(−sin u, −cos u) = wrap(u + π)."""
    if not isinstance(e, sp.atan2):
        return None
    if is_wrap(e):
        return e.args[0].args[0]
    y, x = e.args
    if isinstance(-y, sp.sin) and isinstance(-x, sp.cos) and (-y).args[0] == (-x).args[0]:
        return (-y).args[0]
    return None


def box_evaluator(bounds: dict[sp.Symbol, tuple[float, float]]) -> IntervalEvaluator:
    """An interval evaluator on one box."""
    return IntervalEvaluator({s: (np.array([lo]), np.array([hi])) for s, (lo, hi) in bounds.items()}, 1)


def periodic_in(e: Any, t: sp.Symbol) -> bool:
    """Is ``e`` proved 2π-periodic in ``t``? Structurally (t only inside sin/cos of n·t + c with
    integer n), else when sympy simplifies e(t + 2π) − e(t) to 0 (an identity)."""
    if t not in e.free_symbols:
        return True
    if isinstance(e, sp.logic.boolalg.Boolean) and not isinstance(e, sp.Symbol):
        # A predicate: periodic when each relation's difference is (a relation θ < c is not).
        if isinstance(e, sp.core.relational.Relational):
            return periodic_in(e.lhs - e.rhs, t)
        return all(periodic_in(a, t) for a in e.args)
    if not isinstance(e, sp.Expr):
        return all(periodic_in(a, t) for a in e.args)  # a tuple of expressions, a (value, condition) pair

    def structural(x: Any) -> bool:
        if isinstance(x, sp.sin | sp.cos):
            arg = x.args[0]
            n = sp.diff(arg, t)
            return bool(n.is_Integer) and t not in n.free_symbols
        if x == t:
            return False
        return all(structural(a) for a in x.args)

    if structural(e):
        return True
    if sp.count_ops(e) > 200:
        return False
    return bool(sp.simplify(e.xreplace({t: t + 2 * sp.pi}) - e) == 0)


def singular_sets(e: Any) -> list[Any] | None:
    """Predicates whose union contains every point where ``e`` may fail to be C¹ (None: a node
    whose singular set is not known here, such as a Piecewise). a·|a| is C¹ and adds nothing."""
    out: list[Any] = []

    def visit(x: Any) -> bool:
        if not isinstance(x, sp.Basic) or x.is_Atom or x.is_number:
            return True
        args = list(x.args)
        if isinstance(x, sp.Mul):
            for a in [f for f in args if isinstance(f, sp.Abs)]:
                if any(f == a.args[0] for f in args):
                    args.remove(a)
                    args.append(a.args[0])
        elif isinstance(x, sp.Abs | sp.sign):
            out.append(sp.Eq(x.args[0], 0))
        elif isinstance(x, sp.Min | sp.Max):
            out.extend(sp.Eq(a, b) for i, a in enumerate(x.args) for b in x.args[i + 1:])
        elif isinstance(x, sp.atan2):
            out.append(sp.And(x.args[1] <= 0, sp.Eq(x.args[0], 0)))
        elif isinstance(x, sp.log):
            out.append(x.args[0] <= 0)
        elif isinstance(x, sp.tan):
            out.append(sp.Eq(sp.cos(x.args[0]), 0))
        elif isinstance(x, sp.Pow):
            if x.exp.is_Integer and x.exp < 0:
                out.append(sp.Eq(x.base, 0))
            elif not x.exp.is_Integer:
                out.append(x.base <= 0)
        elif not isinstance(x, sp.Add | sp.Mul | sp.sin | sp.cos | sp.exp | sp.atan):
            return False
        return all(visit(a) for a in args)

    return out if visit(e) else None
