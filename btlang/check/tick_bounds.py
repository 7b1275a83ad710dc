"""The sampled rule's one-tick lower bounds on h_j (:class:`TickBounds`, constants over the
domain) and the same bounds taken over a box of tick states and its own motion
(:class:`LocalTickBounds`).

The sampled rule (:mod:`btlang.check.sampled_safety`) bounds |ḣ_j| and |ḧ_j| once, over every
solution of one tick from anywhere in the domain; its shell {h_j ≤ h·F_j} is then as wide as the
fastest motion anywhere. A box B of tick states moves less. Let U_B be the inputs a tick from B can
hold: the input box U, or for a closed-form leaf the interval of its saturated law over B (inside U).
For the solutions of one tick from B under any held input in U_B, the Picard test gives an
enclosure E_B (intersected with the domain's E, which holds them too), and intervals over
E_B × U_B give F_B ≥ |ḣ_j| and M_B ≥ |ḧ_j| along each of them. For x_k ∈ B ∩ B₀ and t ∈ [0, h]:

* h_j(x(t)) ≥ h_j(x_k) − t·F_B, so ``min_B h_j ≥ h·F_B`` keeps h_j ≥ 0 over the tick, whatever
  the held input in U_B (a network's too);
* h_j(x(t)) ≥ h_j(x_k) + t·ḣ_j(x_k, u_k) − t²·M_B/2, concave in t: its least value on [0, h] is at
  t = 0 (h_j(x_k) ≥ 0, x_k being in B₀) or at t = h. So ``min_B [h_j + h·ḣ_j(x, u(x))] ≥ h²·M_B/2``
  keeps it for a closed-form leaf, and ``min_{B×U_B} [h_j + h·ḣ_j(x, u)] ≥ h²·M_B/2`` for any leaf;
* ``min_B ḣ_j(x, u(x)) ≥ h·M_B/2`` makes the same bound ≥ h_j(x_k) on [0, h].

The two bounds that hold for any input are also taken slice by slice of U_B (INPUT_PIECES slices of
a one-input box, each with its own E, F and M): the held input lies in one slice, and every slice
must keep h_j. Where B₀ is open (strict inequalities), each is required > 0 instead of ≥ 0 except
the rate one (which keeps h_j(x(t)) ≥ h_j(x_k) > 0). A box whose Picard test does not close, or
whose bounds are not finite, is not discharged. The domain's C² check on its E covers E_B ∩ E,
where the solutions are. Each box is decided by outward-rounded intervals: a box discharged holds
no tick state from which h_j's inequality fails within the tick.
"""

from __future__ import annotations

import functools
import itertools
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.check.context import affine_in
from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, UnsupportedExpression
from region_checker.sampled_data import apriori_boxes, smooth_in, sup_abs
from region_checker.vector_field import lie_derivative

Array = NDArray[np.float64]

INPUT_PIECES = 4  # slices of a one-input box that the local bounds take the motion over, one at a time


def band_bounds(hj: Any, g1: Any, g2: Any, symbols: list[Any], lo: np.ndarray, hi: np.ndarray,
                h: float) -> tuple[float, float]:
    """F ≥ |ḣ_j| and M ≥ |ḧ_j| where the rule needs them, on E × U (the box [lo, hi]).

    F bounds ḣ_j in the band {h_j ≤ δ} that a solution from {h_j > δ} must cross to reach
    h_j = 0, with δ = h·F: first F₀ on all of E, then on the band {h_j ≤ h·F₀}, which contains the
    band of the smaller δ. M bounds ḧ_j along a tick from the shell {h_j ≤ δ}, which stays in
    {h_j ≤ δ + h·F₀}."""
    F0 = sup_abs(g1, symbols, lo, hi)
    if not np.isfinite(F0):
        return F0, F0
    F = min(F0, sup_abs(g1, symbols, lo, hi, where=sp.Le(hj, sp.Rational(h) * sp.Rational(F0))))
    M = sup_abs(g2, symbols, lo, hi, where=sp.Le(hj, sp.Rational(h) * (sp.Rational(F) + sp.Rational(F0))))
    return F, M


class TickBounds:
    """The one-tick lower bounds on h_j(x(t)), t in [0, h], from a tick state x under a held input,
    each a predicate of x that keeps h_j's inequality over the tick where it holds:

    * the **input-box margin**, for any leaf (inputs affine in the dynamics): with A(x) the least
      value of ḣ_j(x, u) over the input box (exact: the box's corner that each coefficient points
      away from), h_j(x) + h·A(x) − h²·M/2 > 0. The Taylor bound h_j(x) + t·A − t²·M/2 is concave
      in t, so on [0, h] it is above its values at t = 0 (h_j(x) itself) and t = h;
    * the **exact first order**, for a closed-form leaf: the same with A = ḣ_j(x, u(x));
    * the **third order**, for a closed-form leaf whose ḧ_j is C¹ in the state: with a = ḣ_j and
      b = ḧ_j at the tick under its input, N ≥ |d³h_j/dt³| on the tick's box and
      c = b/2 − N·h/6, the quadratic h_j(x) + a·t + c·t² is a lower bound (t³ ≤ h·t² on [0, h]),
      positive on (0, h] when it is at t = h and, if its vertex lies inside, at the vertex.

    Each bound is required > 0; where the set is closed (B₀ has no strict inequality), ≥ 0: a
    concave lower bound on [0, h] is then ≥ min(h_j(x), its value at t = h) ≥ 0, so h_j ≥ 0 holds
    over the tick, and a tick that ends on the boundary stays in the closed set."""

    def __init__(self, hj: Any, g1: Any, g2: Any, open_field: dict[Any, Any], symbols: list[Any],
                 lo: np.ndarray, hi: np.ndarray, h: float, inputs: list[Any], u_box: list[Any], M: float,
                 closed: bool):
        self.hj, self.g1, self.g2, self.field = hj, g1, g2, open_field
        # ≥ 0 where the set is closed (h_j = 0 at the tick's end keeps h_j ≥ 0), > 0 where it is open.
        self.positive = (lambda e: e >= 0) if closed else (lambda e: e > 0)
        self.symbols, self.lo, self.hi = symbols, lo, hi
        self.h, self.M = sp.Rational(h), sp.Rational(M)
        self.inputs, self.u_box = inputs, u_box  # the exact input bounds
        self.closed, self.period = closed, h
        self._N: float | None = None

    def local(self, rate: Any | None, held: list[Any] | None, domain_symbols: list[Any]) -> LocalTickBounds | None:
        """The same bounds over each box of tick states and its own one-tick motion, for a leaf
        that holds the inputs ``held`` and under them moves h_j at ``rate`` (both None: a leaf
        without a closed-form input)."""
        k = len(self.symbols) - len(self.inputs)
        coords = self.symbols[:k]
        return local_discharger(self.hj, self.g1, self.g2, rate, held, coords, self.field, self.inputs,
                                self.lo[k:], self.hi[k:], self.period, (self.lo[:k], self.hi[:k]), domain_symbols,
                                self.closed)

    @functools.cached_property
    def _margin(self) -> Any | None:
        return self._build_margin()

    def margin(self) -> Any | None:
        """The input-box margin, or None when an input enters the dynamics non-affinely (built
        once per constraint: every leaf asks for it)."""
        return self._margin

    def _build_margin(self) -> Any | None:
        if not affine_in(self.g1, self.inputs):
            return None
        A = self.g1.xreplace({u: 0 for u in self.inputs})
        for u, (a, b) in zip(self.inputs, self.u_box):
            c = sp.diff(self.g1, u)
            A += (a + b) / 2 * c - (b - a) / 2 * sp.Abs(c)
        return self.positive(self.hj + self.h * A - self.h ** 2 * self.M / 2)

    def exact_margin(self, rate: Any) -> Any:
        """h_j(x) + h·ḣ_j(x, u(x)) − h²·M/2: the exact first order's value at the tick's end."""
        return self.hj + self.h * rate - self.h ** 2 * self.M / 2

    def exact(self, rate: Any) -> Any:
        """The exact first order, with the leaf's own rate ḣ_j(x, u(x))."""
        return self.positive(self.exact_margin(rate))

    def third_order(self, rate: Any, held: list[Any]) -> Any | None:
        """The third-order bound for a leaf holding the inputs ``held`` (None when ḧ_j is not C¹
        or its derivative has no finite bound)."""
        if not smooth_in(self.g2):
            return None
        if self._N is None:
            self._N = sup_abs(lie_derivative(self.g2, self.field), self.symbols, self.lo, self.hi)
        if not np.isfinite(self._N):
            return None
        b = self.g2.xreplace(dict(zip(self.inputs, held)))
        a, h = rate, self.h
        c = b / 2 - sp.Rational(self._N) * h / 6
        at_end = self.positive(self.hj + a * h + c * h ** 2)
        vertex_inside = sp.And(a < 0, c > 0, a + 2 * c * h > 0)
        return sp.And(at_end, sp.Or(sp.Not(vertex_inside), self.positive(4 * c * self.hj - a ** 2)))


class LocalTickBounds:
    """A discharger for the shell search (``(lo, hi) -> mask`` over boxes of the domain's
    coordinates): the boxes whose own one-tick motion keeps h_j's inequality (module docstring).

    ``coords`` and ``field`` are h_j's closure and its open-loop dynamics (inputs as symbols);
    ``g1``/``g2`` are ḣ_j and ḧ_j under a held input; ``rate`` is ḣ_j under the leaf's closed-form
    input, None for a leaf without one; ``E`` is the domain's one-tick enclosure of ``coords``."""

    def __init__(self, hj: Any, g1: Any, g2: Any, rate: Any | None, held: list[Any] | None, coords: list[Any],
                 field: dict[Any, Any], inputs: list[Any], u_lo: Array, u_hi: Array, h: float,
                 E: tuple[Array, Array], domain_symbols: list[Any], closed: bool):
        self.hj, self.g1, self.g2, self.rate, self.held = hj, g1, g2, rate, held
        self.coords, self.dynamics = coords, [field[s] for s in coords]
        self.inputs, self.u_lo, self.u_hi = inputs, np.asarray(u_lo, float), np.asarray(u_hi, float)
        self.h, self.E, self.closed = float(h), E, closed
        self.symbols = list(domain_symbols)
        self.index = [self.symbols.index(s) for s in coords]
        # h_j + h·ḣ_j with like terms collected: intervals then see h_j's own coordinates once
        # (h_j's rise and its rate's fall along a coordinate cancel instead of adding up).
        step = sp.Rational(self.h)
        self.end_any = sp.expand(hj + step * g1)
        self.end = sp.expand(hj + step * rate) if rate is not None else None

    def __call__(self, lo: Array, hi: Array) -> NDArray[np.bool_]:
        n = len(lo)
        if n == 0:
            return np.zeros(0, bool)
        try:
            with np.errstate(all="ignore"):
                return self._decide(lo, hi)
        except UnsupportedExpression:
            return np.zeros(n, bool)

    def _decide(self, lo: Array, hi: Array) -> NDArray[np.bool_]:
        n = len(lo)
        at_tick = {s: (lo[:, j].copy(), hi[:, j].copy()) for j, s in enumerate(self.symbols)}
        ticks = IntervalEvaluator(at_tick, n)
        # The inputs a tick from the box can hold: the input box, or for a closed-form leaf the
        # interval of its (saturated) law over the box, inside the input box.
        u_lo, u_hi = np.tile(self.u_lo, (n, 1)), np.tile(self.u_hi, (n, 1))
        for k, law in enumerate(self.held or []):
            a, b = ticks.value(law)
            a, b = np.broadcast_to(np.asarray(a, float), (n,)), np.broadcast_to(np.asarray(b, float), (n,))
            u_lo[:, k] = np.where(np.isnan(a), u_lo[:, k], np.maximum(u_lo[:, k], a))
            u_hi[:, k] = np.where(np.isnan(b), u_hi[:, k], np.minimum(u_hi[:, k], b))
        h = self.h
        keep = (lambda v: v >= 0) if self.closed else (lambda v: v > 0)
        hj_lo = np.broadcast_to(np.asarray(ticks.value(self.hj)[0], float), (n,))
        done = np.zeros(n, bool)
        if self.rate is not None and self.end is not None:
            # The closed-form leaf's own rate, with the motion under every input it can hold.
            ok, F, M = self._motion(lo, hi, u_lo, u_hi)
            need_end = _up(h * _up(h * M) / 2)      # ≥ h²·M/2
            done |= keep(_down(ticks.value(self.end)[0] - need_end))
            done |= ticks.value(self.rate)[0] >= _up(h * M) / 2
            done &= ok
        # Any input held from the box, in pieces: each piece's motion and the input-box margin
        # over B × the piece (the held input lies in one of them, so all must keep h_j). Only for
        # the rows not decided above, and each piece only for the rows every earlier one kept.
        rows = np.flatnonzero(~done)
        alive = np.ones(len(rows), bool)
        for p_lo, p_hi in _pieces(u_lo[rows], u_hi[rows]) if len(rows) else []:
            k = np.flatnonzero(alive)
            if not len(k):
                break
            r = rows[k]
            ok, F, M = self._motion(lo[r], hi[r], p_lo[k], p_hi[k])
            need_end = _up(h * _up(h * M) / 2)
            boxes = {s: (lo[r, j].copy(), hi[r, j].copy()) for j, s in enumerate(self.symbols)}
            boxes.update({u: (p_lo[k, j].copy(), p_hi[k, j].copy()) for j, u in enumerate(self.inputs)})
            margin = IntervalEvaluator(boxes, len(r)).value(self.end_any)[0]
            alive[k] = ok & (keep(_down(hj_lo[r] - _up(h * F))) | keep(_down(margin - need_end)))
        done[rows[alive]] = True
        return done

    def _motion(self, lo: Array, hi: Array, u_lo: Array, u_hi: Array
                ) -> tuple[NDArray[np.bool_], Array, Array]:
        """For each box of tick states and its box of held inputs: whether its one-tick enclosure
        exists, and F ≥ |ḣ_j|, M ≥ |ḧ_j| over it."""
        n = len(lo)
        ok = np.all(u_lo <= u_hi, axis=1)
        E_lo, E_hi, closed = apriori_boxes(self.coords, self.dynamics, self.inputs, lo[:, self.index],
                                           hi[:, self.index], u_lo, u_hi, self.h)
        E_lo, E_hi = np.maximum(E_lo, self.E[0][None, :]), np.minimum(E_hi, self.E[1][None, :])
        ok &= closed & np.all(E_lo <= E_hi, axis=1)
        U = {u: (u_lo[:, k].copy(), u_hi[:, k].copy()) for k, u in enumerate(self.inputs)}
        moving = IntervalEvaluator({**{s: (E_lo[:, j].copy(), E_hi[:, j].copy()) for j, s in enumerate(self.coords)},
                                    **U}, n)
        F, M = _sup_abs(moving.value(self.g1)), _sup_abs(moving.value(self.g2))
        return ok & np.isfinite(F) & np.isfinite(M), F, M


def _pieces(u_lo: Array, u_hi: Array) -> list[tuple[Array, Array]]:
    """The rows' input boxes cut into INPUT_PIECES slices along each input (fewer with more
    inputs); the slices of a row cover its box: neighbours share their float edge, and the first
    and last edges are the box's own."""
    m = u_lo.shape[1]
    k = INPUT_PIECES if m == 1 else 2 if m == 2 else 1
    edges = [[u_lo[:, j]] + [u_lo[:, j] + (u_hi[:, j] - u_lo[:, j]) * (i / k) for i in range(1, k)] + [u_hi[:, j]]
             for j in range(m)]
    out = []
    for cut in itertools.product(range(k), repeat=m):
        out.append((np.stack([edges[j][c] for j, c in enumerate(cut)], axis=1),
                    np.stack([edges[j][c + 1] for j, c in enumerate(cut)], axis=1)))
    return out


def _sup_abs(a: iv.Interval) -> Array:
    top = np.maximum(np.abs(np.asarray(a[0], float)), np.abs(np.asarray(a[1], float)))
    return np.where(np.isnan(top), np.inf, top)


def _down(x: Array) -> Array:
    """x rounded down by one float: a lower bound of an exact difference computed in floats."""
    return np.nextafter(np.asarray(x, float), -np.inf)


def _up(x: Array) -> Array:
    """x rounded up by one float: an upper bound of an exact non-negative product computed in floats."""
    return np.nextafter(np.asarray(x, float), np.inf)


def local_discharger(hj: Any, g1: Any, g2: Any, rate: Any | None, held: list[Any] | None, coords: list[Any],
                     field: dict[Any, Any], inputs: list[Any], u_lo: Array, u_hi: Array, h: float,
                     E: tuple[Array, Array], domain_symbols: list[Any], closed: bool) -> LocalTickBounds | None:
    """A :class:`LocalTickBounds`, or None when an expression it reads has a symbol the boxes do
    not bound (``held`` and ``rate`` come together: a closed-form leaf's inputs and ḣ_j under them)."""
    known = set(domain_symbols) | set(inputs)
    exprs = [hj, g1, g2] + ([rate] if rate is not None else []) + list(held or [])
    if (rate is None) != (held is None) or any(not (getattr(e, "free_symbols", set()) <= known) for e in exprs):
        return None
    return LocalTickBounds(hj, g1, g2, rate, held, coords, field, inputs, u_lo, u_hi, h, E, domain_symbols, closed)

