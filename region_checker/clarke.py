"""A controller on sets of states: its smooth pieces, their Clarke gradients, and three-valued
truth of a predicate on boxes.

Min, Max and |·| (sat, clip, a braking filter) are Lipschitz: they enter the mean-value form
through the hull of their one-sided gradients (Clarke's generalized Jacobian); an if-then-else is
split into its smooth branches, at most :data:`MAX_PIECES` of them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, UnsupportedExpression, is_neg_wrap_pair, is_wrap

Truth = tuple[NDArray[np.bool_], NDArray[np.bool_]]  # (certainly true, certainly false) per box

MAX_PIECES = 16


# --- the controller: smooth pieces and Clarke gradients --------------------------------------------
def smooth_pieces(exprs: Sequence[Any]) -> list[tuple[Any, list[Any]]]:
    """The if-then-else branches of ``exprs`` jointly: (condition, expressions without Piecewise)."""
    for i, e in enumerate(exprs):
        pw = next((a for a in sp.preorder_traversal(e) if isinstance(a, sp.Piecewise)), None)
        if pw is None:
            continue
        out: list[tuple[Any, list[Any]]] = []
        earlier: Any = sp.true
        for value, cond in pw.args:
            here = sp.And(earlier, cond)
            earlier = sp.And(earlier, sp.Not(cond))
            replaced = [x.xreplace({pw: value}) for x in exprs]
            for c2, rest in smooth_pieces(replaced):
                out.append((sp.And(here, c2), rest))
            if len(out) > MAX_PIECES:
                raise UnsupportedExpression(f"more than {MAX_PIECES} if-then-else branches in the controller")
        del i
        return out
    return [(sp.true, list(exprs))]


class ClarkeGradient:
    """Interval value and an enclosure of the generalized gradient of expressions on boxes.

    ``jumps`` marks the boxes where an expression may be discontinuous (a wrap or sign whose
    argument box meets its jump): the mean-value form does not hold there."""

    def __init__(self, ev: IntervalEvaluator, variables: Sequence[sp.Symbol]):
        self.ev = ev
        self.vars = list(variables)
        self.n = ev.n
        self.memo: dict[Any, list[iv.Interval]] = {}
        self.jumps = np.zeros(ev.n, dtype=bool)
        self._zero = iv.const(0.0, 0.0, ev.n)

    def grad(self, e: Any) -> list[iv.Interval]:
        hit = self.memo.get(e)
        if hit is None:
            hit = self._grad(e)
            self.memo[e] = hit
        return hit

    def _scale(self, s: iv.Interval, g: list[iv.Interval]) -> list[iv.Interval]:
        return [iv.mul(s, gi) for gi in g]

    def _sum(self, gs: list[list[iv.Interval]]) -> list[iv.Interval]:
        out = gs[0]
        for g in gs[1:]:
            out = [iv.add(a, b) for a, b in zip(out, g)]
        return out

    def _hull_where(self, masks: list[NDArray[np.bool_]], gs: list[list[iv.Interval]]) -> list[iv.Interval]:
        """Per box, the hull of the gradients whose mask is set there."""
        out = []
        for k in range(len(self.vars)):
            lo = np.full(self.n, np.inf)
            hi = np.full(self.n, -np.inf)
            for m, g in zip(masks, gs):
                lo = np.where(m, np.minimum(lo, g[k][0]), lo)
                hi = np.where(m, np.maximum(hi, g[k][1]), hi)
            out.append((lo, hi))
        return out

    def _jump_at(self, u: iv.Interval, offset: float) -> NDArray[np.bool_]:
        """Does the box of u meet offset + 2πk (as intervals, outward)?"""
        lo, hi = u
        finite = np.isfinite(lo) & np.isfinite(hi)
        k = np.floor((np.where(finite, hi, 0.0) - offset) / (2 * math.pi))
        nearest_lo = k * 2 * math.pi + offset
        # The multiple at or below hi, and the next one, compared with a margin of 1e-12 (sound:
        # a false "may jump" only loses the set).
        margin = 1e-9 * (1 + np.abs(np.where(finite, hi, 0.0)))
        meets = (nearest_lo >= lo - margin) | (nearest_lo + 2 * math.pi <= hi + margin)
        return ~finite | meets | (hi - lo >= 2 * math.pi - 1e-9)

    def _grad(self, e: Any) -> list[iv.Interval]:
        ev, n = self.ev, self.n
        if isinstance(e, sp.Symbol):
            return [iv.const(1.0, 1.0, n) if v == e else self._zero for v in self.vars]
        if e.is_number:
            return [self._zero for _ in self.vars]
        if isinstance(e, sp.Add):
            return self._sum([self.grad(a) for a in e.args])
        if isinstance(e, sp.Mul):
            terms = []
            for i, a in enumerate(e.args):
                others = [ev.value(b) for j, b in enumerate(e.args) if j != i]
                s = others[0] if others else iv.const(1.0, 1.0, n)
                for o in others[1:]:
                    s = iv.mul(s, o)
                terms.append(self._scale(s, self.grad(a)))
            return self._sum(terms)
        if isinstance(e, sp.Pow):
            base, expo = e.args
            if expo.is_Integer:
                k = int(expo)
                s = iv.mul(iv.const(k, k, n), iv.ipow(ev.value(base), k - 1))
                return self._scale(s, self.grad(base))
            if expo == sp.Rational(1, 2):
                b = ev.value(base)
                s = iv.div(iv.const(0.5, 0.5, n), iv.sqrt(b))
                self.jumps |= ~(b[0] > 0)   # not Lipschitz at 0
                return self._scale(s, self.grad(base))
            raise UnsupportedExpression(f"no gradient rule for the power {sp.sstr(e)}")
        if isinstance(e, sp.sin):
            return self._scale(iv.cos(ev.value(e.args[0])), self.grad(e.args[0]))
        if isinstance(e, sp.cos):
            return self._scale(iv.neg(iv.sin(ev.value(e.args[0]))), self.grad(e.args[0]))
        if isinstance(e, sp.exp):
            return self._scale(ev.value(e), self.grad(e.args[0]))
        if isinstance(e, sp.atan2):
            if is_wrap(e):
                u = e.args[0].args[0]
                self.jumps |= self._jump_at(ev.value(u), math.pi)
                return self.grad(u)
            shifted = is_neg_wrap_pair(e)
            if shifted is not None:   # wrap(u + π): jumps where u meets 2πk
                self.jumps |= self._jump_at(ev.value(shifted), 0.0)
                return self.grad(shifted)
            raise UnsupportedExpression("no gradient rule for atan2")
        if isinstance(e, sp.Abs):
            a = e.args[0]
            if is_wrap(a):   # |wrap(u)| is continuous; its slope is ±1, both at 0 and at the jump
                s = iv.sign(ev.value(a))
                return self._scale(s, self.grad(a.args[0].args[0]))
            return self._scale(iv.sign(ev.value(a)), self.grad(a))
        if isinstance(e, sp.Min | sp.Max):
            vals = [ev.value(a) for a in e.args]
            if isinstance(e, sp.Min):
                bound = np.minimum.reduce([v[1] for v in vals])
                masks = [v[0] <= bound for v in vals]
            else:
                bound = np.maximum.reduce([v[0] for v in vals])
                masks = [v[1] >= bound for v in vals]
            return self._hull_where(masks, [self.grad(a) for a in e.args])
        if isinstance(e, sp.sign):
            v = ev.value(e.args[0])
            self.jumps |= (v[0] <= 0) & (v[1] >= 0)
            return [self._zero for _ in self.vars]
        raise UnsupportedExpression(f"no gradient rule for {type(e).__name__}")


# --- three-valued truth with the boolean skeleton --------------------------------------------------
def _atoms(p: Any) -> list[Any]:
    if isinstance(p, sp.And | sp.Or | sp.Not):
        out: list[Any] = []
        for a in p.args:
            out.extend(x for x in _atoms(a) if x not in out)
        return out
    return [p]


def _skeleton(p: Any, value: dict[Any, NDArray[np.bool_]]) -> NDArray[np.bool_]:
    if isinstance(p, sp.And):
        return np.logical_and.reduce([_skeleton(a, value) for a in p.args])
    if isinstance(p, sp.Or):
        return np.logical_or.reduce([_skeleton(a, value) for a in p.args])
    if isinstance(p, sp.Not):
        return ~_skeleton(p.args[0], value)
    return value[p]


def box_truth(p: Any, ev: IntervalEvaluator, max_free: int = 8) -> Truth:
    """(surely true, surely false) on each box. Beyond Kleene's rules, the atoms that intervals
    leave undecided are enumerated as free booleans (sound: every real combination is among
    them), so (a ∧ x) ∨ (b ∧ ¬x) is true where a and b are, whatever x is."""
    t, f = ev.truth(p)
    open_ = ~t & ~f
    if not open_.any() or p in (sp.true, sp.false):
        return t, f
    atoms = _atoms(p)
    truths = {a: ev.truth(a) for a in atoms}
    free = [a for a in atoms if (open_ & ~truths[a][0] & ~truths[a][1]).any()]
    if len(free) > max_free:
        return t, f
    all_true = np.ones(ev.n, dtype=bool)
    all_false = np.ones(ev.n, dtype=bool)
    for bits in itertools.product((False, True), repeat=len(free)):
        value = {}
        for a in atoms:
            at, af = truths[a]
            decided = at | af
            value[a] = at.copy()
            if a in free:
                bit = bits[free.index(a)]
                value[a] = np.where(decided, at, bit)
        v = _skeleton(p, value)
        all_true &= v
        all_false &= ~v
    return t | (open_ & all_true), f | (open_ & all_false)
