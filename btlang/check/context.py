"""What every check needs: the spec's domain, the closed-loop field under a controller, sampling
and the simulator."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.check.activity import Activity
from btlang.check.report import Report
from btlang.regions import CompiledTree, NodeRegions, compile_tree
from btlang.spec import Spec, TreeNode
from region_checker import Domain
from region_checker.search import sample_region


MAX_BITS = 6  # switching bits enumerated exactly; more would be 2^n region variants per leaf


class CheckContext:
    """The spec, its compiled regions and domain, and the report being filled."""

    def __init__(self, spec: Spec, compiled: CompiledTree | None = None, seed: int = 0,
                 samples: int | None = None):
        self.spec = spec
        self.compiled = compiled or compile_tree(spec)
        self.seed = seed
        g = spec.guarantees
        self.samples = samples or (g.samples if g else 200)
        self.report = Report(spec, warnings=list(self.compiled.warnings))
        self.cost_states = [s for s in spec.states.values() if s.cost]
        self.domain = self._domain()
        self._sim = None
        self.activities: list[Activity] = []  # what the leaf graph composes (contracts.py, assumption3.py)

    # --- helpers -----------------------------------------------------------------------------
    def _domain(self) -> Domain | None:
        bounds = {}
        for name, st in self.spec.states.items():
            b = self.spec.domain.get(name)
            if b is None:
                return None
            bounds[st.symbol] = b
        periodic = {st.symbol for st in self.spec.states.values() if st.angle}
        return Domain.of(bounds, periodic)

    def region(self, name: str | None) -> Any:
        return self.spec.regions[name] if name else None

    def operating_region(self, leaf: NodeRegions) -> tuple[Any, Any] | None:
        """Ω_i over the states, for every value of the switching bits: (where the leaf may be
        active for some bit value, where it is active whatever the bits). None past MAX_BITS bits."""
        omega = self.compiled.concrete(leaf.omega)
        states = set(self.spec.state_symbols)
        bits = sorted((s for s in omega.free_symbols if s not in states), key=str)
        if len(bits) > MAX_BITS:
            return None
        variants = [omega.xreplace(dict(zip(bits, values)))
                    for values in itertools.product((sp.true, sp.false), repeat=len(bits))]
        return sp.Or(*variants), sp.And(*variants)

    def start_set(self) -> Any:
        """B₀: guarantees.from, else the complement of the unsafe region."""
        g = self.spec.guarantees
        assert g is not None and g.unsafe is not None
        return g.start if g.start is not None else sp.Not(self.region(g.unsafe))

    def leaf(self, role: str) -> TreeNode | None:
        name = self.report.roles.get(role)
        return self.spec.node(name) if name else None

    def field_under(self, controller: str | None, with_cost: bool = False) -> dict[sp.Symbol, Any]:
        """ẋ = f(x, u(x)) with u saturated to its bounds: the non-cost states, or all states."""
        spec = self.spec
        ctrl = spec.controllers[controller] if controller else None
        subs = {}
        for name, inp in spec.inputs.items():
            if ctrl is None or not hasattr(ctrl, "outputs"):
                return {}
            u = ctrl.outputs[name]  # type: ignore[union-attr]
            if inp.bounds is not None:
                u = sp.Min(sp.Max(u, inp.bounds[0]), inp.bounds[1])
            subs[inp.symbol] = u
        return {st.symbol: spec.dynamics[n].xreplace(subs) for n, st in spec.states.items()
                if with_cost or not st.cost}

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
            from btlang.simulate import Simulator

            self._sim = Simulator(self.compiled)
        return self._sim
