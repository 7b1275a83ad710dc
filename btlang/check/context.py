"""What every check needs: the spec's domain, the closed-loop field under a controller, sampling
and the simulator."""

from __future__ import annotations

import dataclasses
import functools
import itertools
from concurrent.futures import Executor
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.check.report import Report
from btlang.lang.spec import ExpressionController, Spec
from btlang.regions import CompiledTree, NodeRegions, compile_tree
from btlang.sim.workers import CHUNK
from region_checker import Domain, Result, Verdict, inherit
from region_checker.invariance import Mode, invariant, shell_hull
from region_checker.regularity import box_evaluator
from region_checker.scope import domain_scope
from region_checker.search import sample_region


MAX_BITS = 6  # switching bits enumerated exactly; more would be 2^n region variants per leaf
MAX_CHECK_REGION_NODES = 400  # an operating region larger than this (written out) is not used as is


class CheckContext:
    """The spec, its compiled regions and domain, and the report being filled."""

    def __init__(self, spec: Spec, compiled: CompiledTree | None = None, seed: int = 0,
                 samples: int | None = None, validated: bool = False, executor: Executor | None = None,
                 spec_path: str | None = None, chunk_size: int = CHUNK):
        self.spec = spec
        # The campaign seam: the tested reach claims' simulations run on ``executor`` in
        # pieces of ``chunk_size`` starts; its workers load the spec from ``spec_path``.
        self.executor = executor
        self.spec_path = spec_path
        self.chunk_size = chunk_size
        self.validated = validated  # also try validated integration on the tested reach claims
        self.compiled = compiled or compile_tree(spec)
        self.seed = seed
        g = spec.guarantees
        self.samples = samples or (g.samples if g else 200)
        self.report = Report(spec, warnings=list(self.compiled.warnings))
        self.cost_states = [s for s in spec.states.values() if s.cost]
        self.domain = self._domain()
        self._sim = None
        self._corner_proofs: dict[Any, Result | None] = {}
        self._fields: dict[tuple[str | None, bool], dict[sp.Symbol, Any]] = {}

    # --- helpers -----------------------------------------------------------------------------
    def _domain(self) -> Domain | None:
        bounds = {}
        for name, st in self.spec.states.items():
            b = self.spec.domain.get(name)
            if b is None:
                return None
            bounds[st.symbol] = b
        # An angle is a coordinate of the circle only where the checks see a whole period of it;
        # a slice of it (guarantees.domain th in [0, 1]) is a bounded coordinate like any other, or
        # a proof over the slice would be read as covering the whole circle.
        periodic = {st.symbol for st in self.spec.states.values()
                    if st.angle and sp.simplify(bounds[st.symbol][1] - bounds[st.symbol][0] - 2 * sp.pi) == 0}
        return Domain.of(bounds, periodic)

    @functools.cached_property
    def domain_box(self) -> Any:
        """An interval evaluator on the whole domain box (regularity and continuity proofs)."""
        assert self.domain is not None
        lo, hi = self.domain.float_box
        return box_evaluator({s: (a, b) for s, a, b in zip(self.domain.symbols, lo, hi)})

    def region(self, name: str | None) -> Any:
        return self.spec.regions[name] if name else None

    def operating_region(self, leaf: NodeRegions) -> tuple[Any, Any] | None:
        """Ω_i over the states, for every value of the switching bits: (where the leaf may be
        active for some bit value, where it is active whatever the bits). None past MAX_BITS bits."""
        if self.region_too_large(leaf):
            return sp.true, sp.false  # may be active anywhere, certainly active nowhere: sound, weaker
        omega = self.compiled.concrete(leaf.omega)
        states = set(self.spec.state_symbols)
        bits = sorted((s for s in omega.free_symbols if s not in states), key=str)
        if len(bits) > MAX_BITS:
            return None
        variants = [omega.xreplace(dict(zip(bits, values)))
                    for values in itertools.product((sp.true, sp.false), repeat=len(bits))]
        return sp.Or(*variants), sp.And(*variants)

    def region_too_large(self, leaf: NodeRegions) -> int | None:
        """The size of Ω_i written out over the states (nodes), when it exceeds
        MAX_CHECK_REGION_NODES: the sound methods cost grows with it (a propositional search, box
        search on its relations), so a larger region is over-approximated or its stage skipped,
        and the report says so, rather than the check running for minutes. None when it fits."""
        size = self.compiled.shared.size(leaf.omega)
        return size if size > MAX_CHECK_REGION_NODES else None

    def start_set(self) -> Any:
        """B₀: guarantees.from, else the complement of the unsafe region."""
        g = self.spec.guarantees
        assert g is not None and g.unsafe is not None
        return g.start if g.start is not None else sp.Not(self.region(g.unsafe))

    def field_under(self, controller: str | None, with_cost: bool = False) -> dict[sp.Symbol, Any]:
        """ẋ = f(x, u(x)) with u saturated to its bounds: the non-cost states, or all states
        (built once per controller: sympy's Min/Max construction is slow)."""
        key = (controller, with_cost)
        if key not in self._fields:
            self._fields[key] = self._field_under(controller, with_cost)
        return dict(self._fields[key])

    def held_inputs(self, controller: str | None) -> list[Any] | None:
        """The inputs a closed-form controller gives, saturated to their bounds, in the spec's
        input order (None for a network or no controller)."""
        ctrl = self.spec.controllers.get(controller) if controller else None
        if not isinstance(ctrl, ExpressionController):
            return None
        out = []
        for name, inp in self.spec.inputs.items():
            u = ctrl.outputs[name]
            if inp.bounds is not None:
                u = sp.Min(sp.Max(u, inp.bounds[0]), inp.bounds[1])
            out.append(u)
        return out

    def _field_under(self, controller: str | None, with_cost: bool) -> dict[sp.Symbol, Any]:
        spec = self.spec
        held = self.held_inputs(controller)
        if held is None:
            return {}
        subs = {inp.symbol: u for inp, u in zip(spec.inputs.values(), held)}
        return {st.symbol: spec.dynamics[n].xreplace(subs) for n, st in spec.states.items()
                if with_cost or not st.cost}

    def input_envelope(self, controller: str | None, keep: set[Any]) -> list[dict[sp.Symbol, Any]] | None:
        """The fields at the corners of the range that the controller's outer caps (Min/Max: sat,
        clip, the input bounds) put on each input, when those corners involve only ``keep``
        coordinates and the dynamics are affine in the inputs; [] when the caps are the controller
        itself (nothing to widen); else None.

        Every field the controller can produce is then a convex combination of the corner fields,
        pointwise, so a condition linear in f (the exterior-shell condition) proved for each corner
        holds for the controller, whatever its uncapped part does: the braking filter bounds the
        safety law's cart acceleration by terms in y and v alone, so K's proof needs no bound on ω.
        """
        spec = self.spec
        ctrl = spec.controllers[controller] if controller else None
        if ctrl is None or not isinstance(ctrl, ExpressionController):
            return None
        inputs = list(spec.inputs.values())
        ranges = []
        widened = False
        for inp in inputs:
            u = ctrl.outputs[inp.name]  # type: ignore[union-attr]
            if inp.bounds is not None:
                u = sp.Min(sp.Max(u, inp.bounds[0]), inp.bounds[1])
            low, high = _cap_range(u, keep)
            if low is None or high is None:
                return None
            widened = widened or not (low is u and high is u)
            ranges.append((low, high))
        if not widened:
            return []
        symbols = [inp.symbol for inp in inputs]
        dynamics = {st.symbol: spec.dynamics[n] for n, st in spec.states.items()}
        if not all(affine_in(fx, symbols) for fx in dynamics.values()):
            return None  # not affine in the inputs (u_i·u_j, u², |u|, a branch on u): corners do not bound it
        corners = []
        for choice in itertools.product((0, 1), repeat=len(inputs)):
            values = {u: ranges[k][ch] for k, (u, ch) in enumerate(zip(symbols, choice))}
            corners.append({x: fx.xreplace(values) for x, fx in dynamics.items()})
        return corners

    def scoped(self, result: Result, reads: list[Any], invariant_set: Any,
               bounded: dict[sp.Symbol, bool] | None = None,
               kept_by: str = "the proved invariant set keeps it inside") -> Result:
        """``result``, a claim proved over the domain, with the domain assumptions of what it reads
        (:func:`region_checker.scope.domain_scope`): those ``invariant_set`` (proved invariant by
        the caller, or None) does not keep inside the domain and that are not thresholds."""
        assert self.domain is not None
        assumed, discharged = domain_scope(reads, invariant_set, self.domain, self.seed, bounded, kept_by)
        return inherit(result, Result(result.claim, result.verdict, result.method, assumptions=assumed,
                                      discharged=discharged))

    def corner_proof(self, h: list[Any], modes: list[Mode], claim: str, reads: tuple[Any, ...] = ()) -> Result | None:
        """{h ≥ 0} invariant with each leaf's input at the corners of its caps' range over the
        coordinates of h (:meth:`input_envelope`), when some leaf's input depends on other
        coordinates: then the shell conditions never look at those, and the proof needs no bound
        on them. None when it does not apply or does not prove. Corner modes only prove (a corner
        field is not a run, so it never refutes)."""
        assert self.domain is not None
        keep: set[Any] = set().union(*(hk.free_symbols for hk in h)) if h else set()
        corner_modes: list[Mode] = []
        widened = []
        for m in modes:
            node = self.spec.node(m.name) if m.name else None
            if m.field is None or node is None:
                corner_modes.append(m)
                continue
            corners = self.input_envelope(node.controller, keep)
            if corners is None:
                return None
            if not corners:
                corner_modes.append(m)  # the caps are the controller itself: nothing to widen
                continue
            widened.append(m.name)
            corner_modes += [Mode(f"{m.name} (input at corner {k})", c, m.region, sp.false)
                             for k, c in enumerate(corners)]
        if not widened:
            return None
        # The same corner claim recurs (the template's B1 and the tree's safety, when only the
        # safety leaf reaches the shell): proved once; what else the caller's argument reads is
        # scoped per call.
        key = (tuple(h), tuple((m.name, m.region) for m in corner_modes))
        cache = self._corner_proofs
        if key not in cache:
            result = invariant(h, None, self.domain, claim=claim, seed=self.seed, modes=corner_modes,
                               max_boxes=200_000)
            if result.verdict is Verdict.PROVED and not result.assumptions:
                result.detail = (f"{result.detail}; {', '.join(widened)}: the input proved at every corner of the "
                                 "range its caps (sat, clip, the input bounds) allow, which involve only the "
                                 "constraints' coordinates, so no bound on the others is needed")
                cache[key] = result
            else:
                cache[key] = None
        found = cache[key]
        if found is None:
            return None
        found = dataclasses.replace(found, claim=claim)
        if reads:
            found = self.scoped(found, list(reads), shell_hull(h))  # the searched shells must lie in the domain
        return None if found.assumptions else found

    def state_domain(self) -> Domain:
        assert self.domain is not None
        keep = [st.symbol for st in self.spec.states.values() if not st.cost]
        return self.domain.restrict(keep)

    def sample(self, predicate: Any, n: int, seed: int) -> NDArray[np.float64]:
        """Up to n states of the domain satisfying ``predicate``, with no accumulated cost."""
        assert self.domain is not None
        free = predicate.free_symbols
        costs = [st.symbol for st in self.cost_states if st.symbol not in free]
        out = sample_region(predicate, self.domain, n, seed)
        for j, st in enumerate(self.spec.states.values()):
            if st.cost and st.symbol in costs:
                out[:, j] = 0.0  # trajectories start with no accumulated cost
        return out

    def simulator(self):  # type: ignore[no-untyped-def]
        if self._sim is None:
            from btlang.sim.simulate import Simulator

            self._sim = Simulator(self.compiled)
        return self._sim


def _cap_range(e: Any, keep: set[Any]) -> tuple[Any, Any]:
    """Expressions (L, U) over ``keep`` with L ≤ e ≤ U, from the Min/Max caps around e; None for
    an end that nothing caps (e depends on other coordinates there)."""
    if e.free_symbols <= keep:
        return e, e
    if isinstance(e, sp.Min | sp.Max):
        parts = [_cap_range(a, keep) for a in e.args]
        lows, highs = [p[0] for p in parts], [p[1] for p in parts]
        if isinstance(e, sp.Min):  # min ≤ every argument's upper end; ≥ the least lower end
            known = [h for h in highs if h is not None]
            high = sp.Min(*known) if known else None
            low = sp.Min(*lows) if all(v is not None for v in lows) else None
        else:
            known = [v for v in lows if v is not None]
            low = sp.Max(*known) if known else None
            high = sp.Max(*highs) if all(h is not None for h in highs) else None
        return low, high
    return None, None


def affine_in(expr: Any, symbols: list[sp.Symbol]) -> bool:
    """Whether ``expr`` is affine in ``symbols``, decided on its structure: after expanding products
    and powers, every term has at most one factor that involves them, and that factor is one of
    the symbols itself. Conservative by design: a branch on u (``if u > 0 then u else -u``), |u|,
    min/max or any function of u is not affine even where it happens to be piecewise linear, and
    second derivatives are not used (sympy differentiates a Piecewise branch by branch, which
    calls |u| affine)."""
    wanted = set(symbols)
    for term in sp.Add.make_args(sp.expand(expr)):
        involved = [f for f in sp.Mul.make_args(term) if f.free_symbols & wanted]
        if len(involved) > 1 or (involved and involved[0] not in wanted):
            return False
    return True
