"""Safety of the sampled loop: B₀ invariant when the tree ticks every h seconds and holds inputs.

The loop that runs: at t_k = k·h the bits update, a leaf i is dispatched at x_k, its input
u_k = sat(k_i(x_k)) is computed and held, and ẋ = f(x, u_k) until t_{k+1}. B₀ = {h_j ≥ 0 (or > 0)}.

**Rule (one tick's Taylor bound).** Let E be a box holding every solution over [0, h] from the
domain box D under any held u in the input box U (the Picard test, :func:`apriori_box`). For each
constraint h_j let F_j ≥ |ḣ_j| and M_j ≥ |ḧ_j| on E × U, where ḣ_j = ∇h_j·f(x, u) and, u being
constant over a tick, ḧ_j = ∇(ḣ_j)·f(x, u); let δ_j = h·F_j. If for every leaf i that can be
active at a tick, on B₀ ∩ Ω_i ∩ {h_j ≤ δ_j}:

    ḣ_j(x, sat(k_i(x))) ≥ h·M_j / 2                              (the shell condition)

then every solution of the sampled loop from B₀ stays in B₀ for all time. Proof, for one tick
from x_k ∈ B₀ ∩ D and t ∈ [0, h]: the solution stays in E, so by Taylor with the Lagrange
remainder h_j(x(t)) ≥ h_j(x_k) + t·ḣ_j(x_k, u_k) − t²M_j/2. Where h_j(x_k) ≤ δ_j the shell
condition gives t·(ḣ_j − t·M_j/2) ≥ 0, so h_j(x(t)) ≥ h_j(x_k); elsewhere h_j(x(t)) ≥ h_j(x_k) − t·F_j
> δ_j − h·F_j = 0. Either way h_j(x(t)) keeps B₀'s (strict or not) inequality, for every j at once,
so x(t) ∈ B₀ over the tick and at the next one; induction over the ticks. A leaf whose input is
not a closed form (a network) or that runs nothing (a condition) must not be active in any shell
{h_j ≤ δ_j} ∩ B₀: the inter-sample margin, one period's worth of motion. Side conditions, each
checked: ḣ_j smooth in x (C¹, so the remainder form holds), every input bounded (U is a box), the
Picard test closes; and as for the continuous-time rule, tick states outside the domain box are an
assumption of the verdict unless B₀ keeps them inside.

**Refutation.** A start x₀ ∈ B₀ at which a leaf is certainly active and whose held input takes the
state out of B₀ within one tick, certified by the validated enclosure of that tick
(:func:`certified_exit`): the sampled loop itself, from t = 0, leaves B₀.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from btlang.check.branches import branches_on
from btlang.check.facts import SafetyFacts, Stage
from btlang.check.report import assumed_unknown
from btlang.check.tick_bounds import TickBounds, band_bounds
from btlang.lang.model import OnnxControllerSpec
from btlang.regions.constraints import as_constraints, relaxed
from region_checker import Result, Verdict, disjoint, is_empty
from region_checker.cases import Atom, BudgetedCases
from region_checker.evaluate import (IntervalEvaluator, UnsupportedExpression, constant_interval, defined_everywhere,
                                     exact_truth, float_function)
from region_checker.regularity import periodic_in
from region_checker.sampled_data import apriori_box, certified_exit, smooth_in, smooth_on_box
from region_checker.search import sample_region
from region_checker.vector_field import lie_derivative

# A shell search's budget is its boxes; the seconds are only a guard against a runaway search, set
# well above what the boxes take, so that a verdict does not depend on how loaded the machine is.
SHELL_BOXES = 100_000
SHELL_SECONDS = 90.0
CASE_BOXES = 64        # boxes one shell's search may hand to the case analysis (sympy per box: costly)
REFUTE_SAMPLES = 200   # candidate tick states per layer of a failing shell, for a certified one-tick exit
REFUTE_LAYERS = 5      # the shell {h_j ≤ δ}, then {h_j ≤ δ/10}, … {h_j ≤ δ/10⁴}


class SampledTreeSafety(Stage):
    """B₀ invariant under the tree ticked every ``spec.period`` seconds (the sampled loop)."""

    def run(self) -> SafetyFacts:
        ctx = self.ctx
        g, D, h = ctx.spec.guarantees, ctx.domain, ctx.spec.period
        if g is None or g.unsafe is None or D is None or h is None:
            return SafetyFacts(None)
        rep = ctx.report
        reference = "sampled-data safety (one tick's Taylor bound; docs/checks.md)"
        O, B0 = ctx.region(g.unsafe), ctx.start_set()
        title = (f"{'B₀' if g.start is not None else 'Oᶜ'} invariant under the tree ticked every {h:g} s "
                 "(inputs held between ticks)")
        if g.start is not None:
            apart = disjoint(B0, O, D, "B₀ ∩ O = ∅", seed=ctx.seed)
            if apart.verdict is Verdict.PROVED:
                apart = ctx.scoped(apart, [B0, O], relaxed(B0), kept_by="B₀ itself bounds it")
            rep.add("B0⊂Oc", "the start set B₀ (guarantees.from) lies in Oᶜ", reference, apart, safety=True)
        result = self._invariance(B0)
        return SafetyFacts(rep.add("tree-safety", title, reference, result, safety=True))

    # --- the rule ----------------------------------------------------------------------------
    def _invariance(self, B0: Any) -> Result:
        return self.invariance(B0, self._leaves(), "B₀ invariant under the sampled loop", "B₀")

    def invariance(self, B0: Any, leaves: list[LeafAtTick], claim: str, set_name: str) -> Result:
        """``B0`` invariant under the sampled loop in which each of ``leaves`` can be dispatched at a
        tick where it is listed as active (the tree's partition, or one leaf alone for a contract);
        ``set_name`` is how messages name the set."""
        ctx, spec = self.ctx, self.ctx.spec
        D, h = ctx.domain, ctx.spec.period
        assert D is not None and h is not None
        h, self._exit_within = period_bounds(spec)
        hs = as_constraints(sp.to_nnf(B0))
        closed = is_closed(B0)
        if hs is None:
            return assumed_unknown(claim, f"{set_name} is not a conjunction of inequalities")
        missing = [n for n, i in spec.inputs.items() if i.bounds is None]
        if missing:
            return assumed_unknown(claim, f"inputs without bounds ({', '.join(missing)}): the held input's range is "
                                          "what bounds the motion between ticks")
        inputs = [i.symbol for i in spec.inputs.values()]
        # The input box rounded outward for the interval bounds (E, F, M, N), and exact for the
        # margin's predicate: the held input is saturated to the exact bounds (1/3, not float(1/3)).
        u_lo = np.array([constant_interval(i.bounds[0])[0] for i in spec.inputs.values()])  # type: ignore[index]
        u_hi = np.array([constant_interval(i.bounds[1])[1] for i in spec.inputs.values()])  # type: ignore[index]
        u_exact = [i.bounds for i in spec.inputs.values()]
        dynamics = {st.symbol: spec.dynamics[n] for n, st in spec.states.items()}
        lo_d, hi_d = D.float_box
        index = {s: k for k, s in enumerate(D.symbols)}
        details, reads = [], [B0]
        for hj in hs:
            coords = _closure(hj, dynamics)
            f = [dynamics[s] for s in coords]
            E = apriori_box(coords, f, inputs, lo_d[[index[s] for s in coords]], hi_d[[index[s] for s in coords]],
                            u_lo, u_hi, h)
            if E is None:
                return assumed_unknown(claim, f"no a-priori enclosure of one tick's motion for {sp.sstr(hj)} ≥ 0 "
                                              "(the Picard test does not close: shorten the period or the domain)")
            wrapped = not_periodic([hj, *f], D)
            if wrapped is not None:
                return assumed_unknown(claim, wrapped)
            rough = smooth_on_box([hj, *f], list(coords) + inputs, np.concatenate([E[0], u_lo]),
                                  np.concatenate([E[1], u_hi]))
            if rough is not None:  # a jump in h_j or the plant that the derivatives do not show
                return assumed_unknown(claim, f"{sp.sstr(hj)} ≥ 0 and the dynamics it reads are not proved smooth "
                                              f"over one tick's box ({rough}): the Taylor bound needs them C²")
            # Everything the tick's bounds are taken over is read: each coordinate of the closure
            # (its domain bounds shape the enclosure E, hence F and M) and its dynamics.
            reads += [*coords, *f]
            open_field = dict(zip(coords, f))
            g1 = lie_derivative(hj, open_field)
            if not smooth_in(g1):
                return assumed_unknown(claim, f"d/dt of {sp.sstr(hj)} is not smooth in the state "
                                              f"({sp.sstr(g1)}): the one-tick Taylor bound needs it C¹")
            g2 = lie_derivative(g1, open_field)
            symbols = list(coords) + inputs
            lo = np.concatenate([E[0], u_lo])
            hi = np.concatenate([E[1], u_hi])
            F, M = band_bounds(hj, g1, g2, symbols, lo, hi, h)
            if not (np.isfinite(F) and np.isfinite(M)):
                return assumed_unknown(claim, f"no interval bound on the motion of {sp.sstr(hj)} over a tick")
            delta = sp.Rational(h) * sp.Rational(F)   # exact products of the floats: no rounding
            need = sp.Rational(h) * sp.Rational(M) / 2
            shell = sp.And(B0, hj <= delta)
            bounds = TickBounds(hj, g1, g2, open_field, symbols, lo, hi, h, inputs, u_exact, M, closed)
            failures = []
            for name, region, closed_loop, surely, held, box in leaves:
                where = sp.And(shell, region)
                weights = {s: 1.0 if s in hj.free_symbols else 0.02 for s in D.symbols}
                if not_periodic([where], D) is None and is_empty(
                        where, D, seed=ctx.seed, max_boxes=20_000, deadline=5.0,
                        split_weights=weights).verdict is Verdict.PROVED:
                    reads.append(where)  # never active on the shell (at any angle): its input is not read
                    continue
                # On the shell the input may take one branch of an if-then-else: the proof then reads
                # that one, and the conditions that decided it.
                decided: list[Any] = []
                if closed_loop is not None and held is not None:
                    closed_loop, held, decided = branches_on(where, closed_loop, held, D, ctx.seed, weights)
                # A network whose output map keeps its input in a smaller box: its bounds over that
                # box (F and M stay the input box's, which hold for it too).
                mine = bounds if box is None else TickBounds(
                    hj, g1, g2, open_field, symbols, np.concatenate([E[0], [constant_interval(b[0])[0] for b in box]]),
                    np.concatenate([E[1], [constant_interval(b[1])[1] for b in box]]), h, inputs, box, M, closed)
                ok, why, read = self._shell(where, hj, closed_loop, need, mine, held,
                                            [Atom(c) for c in hs] + [Atom(delta - hj)] if closed else None)
                reads += [*read, *decided]
                wrapped = not_periodic([*read, *decided], D)
                if wrapped is not None:
                    return assumed_unknown(claim, f"leaf {name}: {wrapped}")
                if ok.verdict is not Verdict.PROVED:
                    failures.append((name, why, where, surely, ok))
            for name, _, where, surely, ok in failures:
                refuted = self._refute(B0, hj, h, name, where, surely, inputs, delta, claim, set_name,
                                       ok.counterexample)
                if refuted is not None:
                    return refuted
            if failures:
                name, why, _, _, ok = failures[0]
                return Result(claim, Verdict.UNKNOWN, "sampled-data barrier (one tick's Taylor bound)",
                              counterexample=ok.counterexample,
                              detail=f"h = {h:g} s: leaf {name} {why} (shell {sp.sstr(hj)} ≤ {float(delta):.3g}); "
                                     "no one-tick exit found either")
            details.append(f"{sp.sstr(hj)} ≥ 0: |ḣ| ≤ {F:.3g}, |ḧ| ≤ {M:.3g} over a tick, shell {float(delta):.3g}")
        result = Result(claim, Verdict.PROVED, "sampled-data barrier (one tick's Taylor bound, inputs held)",
                        detail=f"h = {h:g} s; " + "; ".join(details))
        return ctx.scoped(result, reads, relaxed(B0), kept_by="the proved invariant set keeps it inside")

    def _shell(self, where: Any, hj: Any, closed_loop: dict[Any, Any] | None, need: Any, bounds: TickBounds,
               held: list[Any] | None, atoms: list[Atom] | None) -> tuple[Result, str, list[Any]]:
        """The tick condition for one leaf on ``where`` (B₀ ∩ its region ∩ {h_j ≤ δ_j}): at each of
        its states one of the one-tick bounds keeps h_j's inequality (docs/checks.md). A leaf without
        a closed-form input has only the input-box margin; without that, it must not be there.
        ``atoms``: constraints every state of ``where`` meets (B₀'s and the shell's), given when B₀ is
        closed; a box where case analysis on them proves the exact first-order bound ≥ 0 has no
        state that breaks it (the bound is then often tight: a law that stops exactly at the boundary)."""
        D = self.ctx.domain
        assert D is not None
        fine: list[Any] = []
        margin = bounds.margin()
        if margin is not None:
            fine.append(margin)
        read = [where, *fine]
        rate = None
        if closed_loop is not None and held is not None:
            rate = lie_derivative(hj, closed_loop)
            fine += [rate >= need, bounds.exact(rate)]
            third = bounds.third_order(rate, held)
            if third is not None:
                fine.append(third)
            read += [rate, *fine]  # every bound's predicate reads coordinates: all are in the scope
        # Boxes of tick states whose own one-tick motion keeps h_j (tighter than the domain's
        # constants where the motion is slower than its fastest).
        local = bounds.local(rate, held if rate is not None else None, list(D.symbols))
        # Split the coordinates whose motion moves h_j first: the shell is thin in h_j's own, the
        # local bounds shrink with the box in each of them; the others usually matter only
        # through the leaf's region (as in the continuous-time shell search).
        moved = set(bounds.symbols) | hj.free_symbols
        weights = {s: 1.0 if s in moved else 0.02 for s in D.symbols}
        if not fine:
            return (is_empty(where, D, seed=self.ctx.seed, max_boxes=SHELL_BOXES // 2, deadline=SHELL_SECONDS / 2,
                             prune=local, split_weights=weights),
                    "runs no closed-form input (a network or a condition) and can be active within one period's "
                    "motion of the boundary", read)
        bad = sp.And(where, *[sp.Not(c) for c in fine])
        why = (f"has a held input not proved to keep {sp.sstr(hj)} ≥ 0 over a tick" if closed_loop is not None
               else "runs no closed-form input and is not proved one period's motion inside")
        result = is_empty(bad, D, seed=self.ctx.seed, max_boxes=SHELL_BOXES, deadline=SHELL_SECONDS, prune=local,
                          split_weights=weights)
        if result.verdict is Verdict.PROVED or atoms is None or closed_loop is None or held is None:
            return result, why, read
        # The boxes intervals leave undecided, once more with the case analysis of the exact bound
        # (sympy per box: slower, so only where intervals alone did not decide).
        cases = BudgetedCases(bounds.exact_margin(lie_derivative(hj, closed_loop)), atoms, D.symbols, CASE_BOXES)
        return is_empty(bad, D, seed=self.ctx.seed, max_boxes=SHELL_BOXES, deadline=SHELL_SECONDS, prune=local,
                        discharge=cases, split_weights=weights), why, read

    def _leaves(self) -> list[LeafAtTick]:
        """Every leaf of the partition, where it can be and where it certainly is active at a tick."""
        out = []
        for leaf in self.ctx.compiled.partition:
            regions = self.ctx.operating_region(leaf)
            possible, surely = regions if regions is not None else (sp.true, sp.false)
            out.append(leaf_at_tick(self.ctx, leaf.node, possible, surely))
        return out

    # --- refutation --------------------------------------------------------------------------
    def _refute(self, B0: Any, hj: Any, h: float, name: str, where: Any, surely: Any,
                inputs: list[Any], delta: Any, claim: str, set_name: str,
                hint: dict[str, Any] | None = None) -> Result | None:
        """A start of the set where ``name`` certainly runs and whose held input leaves it within h.
        ``hint``: a state the shell search found breaking the bounds, tried first (an exit from a
        single point, such as a law's switch, is not among random samples)."""
        ctx, spec = self.ctx, self.ctx.spec
        D = ctx.domain
        assert D is not None
        node = spec.node(name)
        if not (node.kind == "action" and node.controller is not None or node.kind == "condition"):
            return None
        states = [st.symbol for st in spec.states.values()]
        assert list(D.symbols) == states
        # An exit starts close to the boundary: the shell, then thinner and thinner parts of it.
        parts = [sample_region(sp.And(where, surely, hj <= sp.Rational(1, 10 ** m) * delta), D, REFUTE_SAMPLES,
                               ctx.seed + 31 + m) for m in range(REFUTE_LAYERS)]
        if hint is not None and all(s.name in hint for s in states):
            parts.insert(0, np.array([[float(hint[s.name]) for s in states]]))
        candidates = np.concatenate([c for c in parts if len(c)]) if any(len(c) for c in parts) else np.zeros((0, 1))
        if len(candidates) == 0:
            return None
        sim = ctx.simulator()
        # The held input each candidate gets, as the interpreter computes it (to find the exit) ...
        if node.kind == "condition":  # it ends the tick and holds sat(0)
            raw = np.zeros((len(candidates), len(inputs)))
        else:
            with np.errstate(invalid="ignore"):  # a law undefined somewhere gives NaN there, skipped below
                raw = sim.controllers.rows(node.controller, candidates, None)
        U = sim.plant.saturate(raw)
        dyn = [spec.dynamics[n] for n in spec.states]
        f = [float_function(states + inputs, e) for e in dyn]
        hfun = float_function(states, hj)
        # ... and, to prove it, the input exactly: the saturated closed form, or the network's value.
        held = leaf_at_tick(ctx, node)[4] if node.kind == "condition" else ctx.held_inputs(node.controller)
        steps = 64
        bounds = [i.bounds for i in spec.inputs.values() if i.bounds is not None]  # all bounded (checked above)
        for x0, u, r in zip(candidates, U, raw):
            if not np.all(np.isfinite(u)):  # no held input, so no sampled trajectory from x0
                continue
            # A fine RK4 sweep of the tick proposes the exit time; the enclosure proves it.
            x = np.array(x0, float)
            for k in range(1, steps + 1):
                x = _rk4(f, x, u, self._exit_within / steps)
                if not np.all(np.isfinite(x)) or float(hfun(*x)) < 0:
                    t = k * self._exit_within / steps
                    if exact_truth(B0, states, list(x0)) is not True or exact_truth(surely, states, list(x0)) \
                            is not True:
                        break
                    # A network's input: its float64 output, or the exact bound it saturates to.
                    controls = held if held is not None else [
                        b[0] if v <= float(b[0]) else b[1] if v >= float(b[1]) else sp.Float(float(v), 17)
                        for v, b in zip(r, bounds)]
                    if certified_exit(states, dyn, inputs, controls, x0, t, sp.Lt(hj, 0)):
                        point = {s.name: float(v) for s, v in zip(states, x0)}
                        return Result(claim, Verdict.REFUTED,
                                      "a one-tick exit of the sampled loop, certified by a validated enclosure",
                                      counterexample=point,
                                      detail=f"from this start of {set_name}, leaf {name} holds u = "
                                             f"{', '.join(f'{v:.6g}' for v in u)} and {sp.sstr(hj)} < 0 at "
                                             f"t = {t:.4g} s, before the next tick at {h:g} s")
                    break
        return None


def is_closed(B0: Any) -> bool:
    """Whether B₀ is written with non-strict inequalities only. Such a set may be reached at its
    boundary at a tick's end: its one-tick bounds need only be ≥ 0 there; a strict one needs > 0."""
    return not any(isinstance(n, sp.StrictLessThan | sp.StrictGreaterThan)
                   for n in sp.preorder_traversal(sp.to_nnf(B0)))


def period_bounds(spec: Any) -> tuple[float, float]:
    """(h_up, h_down) for the spec's exact period h: the proofs cover every tick length up to
    h_up, the smallest float at or above h (0.3 is 3/10, and float(0.3) < 3/10); a refutation's
    exit lies within h_down, the largest float at or below it."""
    exact = spec.period_exact if spec.period_exact is not None else sp.Rational(spec.period)
    h_up = float(exact)
    if sp.Rational(h_up) < exact:
        h_up = float(np.nextafter(h_up, np.inf))
    h_down = h_up if sp.Rational(h_up) <= exact else float(np.nextafter(h_up, -np.inf))
    return h_up, h_down


# A leaf as the sampled rule sees it: (name, where it can be active at a tick, its closed-loop field
# or None, where it certainly is active, the inputs it holds or None, and for a network the box its
# output map keeps its held input in, or None for the input box); the field and the inputs are None
# for a leaf without a closed-form input (a network) or without an input (a condition).
LeafAtTick = tuple[str, Any, "dict[Any, Any] | None", Any, "list[Any] | None", "list[tuple[Any, Any]] | None"]


def leaf_at_tick(ctx: Any, node: Any, possible: Any = sp.true, surely: Any = sp.true) -> LeafAtTick:
    """``node`` as the sampled rule sees it; by default alone (active at every tick). A condition
    that ends the tick holds sat(0), the point of the input box nearest 0 (what the interpreter
    and the exported tree do), a closed form like any other when every input is bounded."""
    if node.kind == "condition":
        inputs = list(ctx.spec.inputs.values())
        if any(i.bounds is None for i in inputs):
            return (node.name, possible, None, surely, None)
        held = [sp.Min(sp.Max(sp.Integer(0), i.bounds[0]), i.bounds[1]) for i in inputs]
        subs = {i.symbol: u for i, u in zip(inputs, held)}
        field = {st.symbol: ctx.spec.dynamics[n].xreplace(subs) for n, st in ctx.spec.states.items()}
        return (node.name, possible, field, surely, held, None)
    field = ctx.field_under(node.controller, with_cost=True) if node.kind == "action" else None
    held = ctx.held_inputs(node.controller) if node.kind == "action" and node.controller else None
    box = network_held_box(ctx.spec, node.controller) if node.kind == "action" and not field else None
    return (node.name, possible, field or None, surely, held if field else None, box)


def network_held_box(spec: Any, controller: str | None) -> list[tuple[Any, Any]] | None:
    """The exact box a network leaf's held input lies in, when its output map bounds an input
    whatever the network outputs (``u = clip(f1, -0.8, 0.8)``): the interval of each input's map
    over every real output (outward-rounded floats, as exact numbers), saturated into the input's
    bounds as the held input is (``max(f0, 2)`` with bounds [-1, 1] holds 1). Only a map of the
    outputs alone, built from operations defined everywhere (``defined_everywhere``), counts: one that
    reads the state would make its range depend on the domain. None when no input's range is
    narrower than its bounds, or any input is unbounded."""
    ctrl = spec.controllers.get(controller) if controller else None
    if not isinstance(ctrl, OnnxControllerSpec) or any(i.bounds is None for i in spec.inputs.values()):
        return None
    everything = {f: (np.array([-np.inf]), np.array([np.inf])) for f in ctrl.results}
    box, narrower = [], False
    for name, inp in spec.inputs.items():
        lo, hi = inp.bounds
        expr = ctrl.output_map.get(name)
        if expr is not None and expr.free_symbols <= set(ctrl.results) and defined_everywhere(expr):
            try:
                a, b = (float(np.asarray(v, float).reshape(-1)[0])
                        for v in IntervalEvaluator(everything, 1).value(expr))
            except UnsupportedExpression:
                a, b = -np.inf, np.inf
            # The loop holds sat(map(f)): the map's range saturated into the bounds (clip is
            # monotone), so a range beyond a bound leaves that bound alone, not an empty box.
            a_, b_ = (min(max(sp.Rational(v), lo), hi) if np.isfinite(v) else None for v in (a, b))
            if a_ is not None and a_ > lo:
                lo, narrower = a_, True
            if b_ is not None and b_ < hi:
                hi, narrower = b_, True
        box.append((lo, hi))
    return box if narrower else None


def not_periodic(exprs: list[Any], D: Any) -> str | None:
    """Why an expression the rule reads is not about the circle: an angle coordinate (which the
    domain wraps at ±π) read by an expression not proved 2π-periodic in it."""
    for j, s in enumerate(D.symbols):
        if not (D.periodic and D.periodic[j]):
            continue
        for e in exprs:
            if s in getattr(e, "free_symbols", set()) and not periodic_in(e, s):
                return (f"{sp.sstr(e)[:80]} is not proved 2π-periodic in the angle {s.name}: the one-tick bound takes "
                        f"{s.name} in [−π, π], where it wraps")
    return None


def _closure(hj: Any, dynamics: dict[Any, Any]) -> list[Any]:
    """The states h_j reads and, transitively, those their dynamics read (in the spec's order)."""
    order = list(dynamics)
    need = {s for s in hj.free_symbols if s in dynamics}
    while True:
        more = {t for s in need for t in dynamics[s].free_symbols if t in dynamics} - need
        if not more:
            return [s for s in order if s in need]
        need |= more


def _rk4(f: list[Any], x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    def rhs(y: np.ndarray) -> np.ndarray:
        return np.array([float(fi(*y, *u)) for fi in f])

    k1 = rhs(x)
    k2 = rhs(x + dt / 2 * k1)
    k3 = rhs(x + dt / 2 * k2)
    k4 = rhs(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
