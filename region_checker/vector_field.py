"""Vector fields ẋ = f(x): Lie derivatives, and expressions specialised to a box.

The claims about a field live in :mod:`region_checker.invariance` (positive invariance of
{h ≥ 0}) and :mod:`region_checker.stability` (Lyapunov decrease, exponential stability).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, is_wrap
from region_checker.exact import rationalized
from region_checker.regularity import irregularity

Field = dict[sp.Symbol, Any]


def lie_derivative(h: Any, f: Field) -> Any:
    """ḣ = ∇h · f."""
    return sp.Add(*[sp.diff(h, x) * fx for x, fx in f.items()])


# --- specialisation: resolve branches that are certain on a box ---------------------------------
class Undecided(Exception):
    pass


def specialize(e: Any, boxes: dict[sp.Symbol, tuple[float, float]]) -> Any:
    """``e`` with every Min/Max/Abs/sign/Piecewise/wrap replaced by the branch that holds on the
    whole box; raises Undecided if some branch is not determined."""
    ev = IntervalEvaluator({s: (np.array([lo]), np.array([hi])) for s, (lo, hi) in boxes.items()}, 1)

    def rec(x: Any) -> Any:
        if not isinstance(x, sp.Basic) or x.is_Atom:
            return x
        if isinstance(x, sp.Min | sp.Max):
            # Choose the branch first, then smooth only that branch: a kink inside a branch that
            # is inactive on the box does not matter.
            vals = [ev.value(a) for a in x.args]
            for i, (lo_i, hi_i) in enumerate(vals):
                others = [v for j, v in enumerate(vals) if j != i]
                if isinstance(x, sp.Min) and all(hi_i[0] <= v[0][0] for v in others):
                    return rec(x.args[i])
                if isinstance(x, sp.Max) and all(lo_i[0] >= v[1][0] for v in others):
                    return rec(x.args[i])
            raise Undecided(str(x))
        if isinstance(x, sp.Abs):
            a = rec(x.args[0])
            lo, hi = ev.value(a)
            if lo[0] >= 0:
                return a
            if hi[0] <= 0:
                return -a
            raise Undecided(str(x))
        if isinstance(x, sp.sign):
            lo, hi = ev.value(x.args[0])
            if lo[0] > 0:
                return sp.Integer(1)
            if hi[0] < 0:
                return sp.Integer(-1)
            raise Undecided(str(x))
        if isinstance(x, sp.Piecewise):
            for value, cond in x.args:
                t, f = ev.truth(cond)
                if t[0]:
                    return rec(value)
                if not f[0]:
                    raise Undecided(str(x))
            raise Undecided(str(x))
        if is_wrap(x):
            u = rec(x.args[0].args[0])
            lo, hi = ev.value(u)
            k = round((lo[0] + hi[0]) / 2 / (2 * np.pi))
            wlo, whi = iv.wrap((lo, hi))
            if wlo[0] > -np.pi + 1e-12 and whi[0] < np.pi - 1e-12:
                return u - 2 * k * sp.pi
            raise Undecided(str(x))
        return x.func(*[rec(a) for a in x.args])

    out = rec(e)
    # Every remaining node must be analytic on the box: atan2 off its cut (wrap(u - π) is
    # atan2(-sin u, -cos u), a jump at u = 0), no pole, no root or log of a value near 0.
    reason = irregularity(out, ev)
    if reason is not None:
        raise Undecided(reason)
    return out


def exact_field(f: Field) -> Field:
    """The field with its float constants replaced by the rationals they are (for exact algebra)."""
    return {x: rationalized(fx) for x, fx in f.items()}
