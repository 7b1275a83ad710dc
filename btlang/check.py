"""`btlang check`: the paper's assumptions and theorems, verdict by verdict.

Each check is decided by :mod:`region_checker` where a sound method exists (symbolic identity,
interval branch-and-bound, exact algebra) and otherwise *tested* — by dense sampling or by
simulating sampled starts — and says so, with the sample count and the 95 % upper confidence
bound on the probability of a violation. Unknown is never a pass.
"""

from __future__ import annotations

import dataclasses

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.regions import CompiledTree, compile_tree
from btlang.spec import Region, Spec, SwitchingRegion, TreeNode
from region_checker import (Domain, Result, Verdict, disjoint, equal, exp_stable,
                            invariant, is_empty, lyapunov_decrease, nonempty, subset)
from region_checker.evaluate import constant_interval, float_function, interval_value
from region_checker.search import sample_region

ROLES = ("safety", "high_cost", "data_driven", "model_based")


def _timed(method):  # type: ignore[no-untyped-def]
    """Record the wall time of a check that computes its Result in a helper (simulations)."""
    def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        result = method(*args, **kwargs)
        if isinstance(result, Result) and not result.seconds:
            result.seconds = time.perf_counter() - start
        return result

    return wrapper


@dataclass
class Check:
    key: str
    title: str
    reference: str
    result: Result

    @property
    def verdict(self) -> Verdict:
        return self.result.verdict


@dataclass
class Report:
    spec: Spec
    checks: list[Check] = field(default_factory=list)
    roles: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    bounds: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def holds(self) -> bool:
        return bool(self.checks) and all(c.verdict.passes for c in self.checks)

    @property
    def exit_code(self) -> int:
        return 0 if self.holds else 1

    def add(self, key: str, title: str, reference: str, result: Result) -> Result:
        self.checks.append(Check(key, title, reference, result))
        return result


def _assumed_unknown(claim: str, why: str) -> Result:
    return Result(claim, Verdict.UNKNOWN, "not checked", detail=why)


def _structural(claim: str, ok: bool, detail: str, counter: str | None = None) -> Result:
    return Result(claim, Verdict.PROVED if ok else Verdict.REFUTED, "structure of the spec", detail=detail,
                  counterexample={"explanation": counter} if (counter and not ok) else None)


class Checker:
    """Runs every check on one spec."""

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

    # --- the checks --------------------------------------------------------------------------
    def run(self) -> Report:
        start = time.perf_counter()
        self.well_formedness()
        self.structure()
        if all(r in self.report.roles for r in ROLES):
            self.metadata()
            self.stability()
            self.theorem()
        self.report.seconds = time.perf_counter() - start
        return self.report

    def well_formedness(self) -> None:
        rep, spec = self.report, self.spec
        if self.domain is None:
            missing = [n for n, b in spec.domain.items() if b is None]
            rep.add("domain", "bounded domain for the checks", "—",
                    _assumed_unknown("domain", f"states without bounds: {', '.join(missing)}; give them "
                                     "bounds or guarantees.domain"))
            return
        for leaf in spec.leaves:
            if leaf.kind != "action" or leaf.failure is None or leaf.failure.predicate is sp.false:
                continue
            success = leaf.success
            parts = [success.inner, success.outer] if isinstance(success, SwitchingRegion) else [success]
            for part in parts:
                assert isinstance(part, Region)
                name = part.name or "success"
                rep.add(f"disjoint:{leaf.name}:{name}", f"{leaf.name}: success {name} ∩ failure = ∅",
                        "Def. 1", disjoint(part.predicate, leaf.failure.predicate, self.domain,
                                           f"S ∩ F = ∅ for {leaf.name}", seed=self.seed))
        for name, pred in spec.regions.items():
            rep.add(f"nonempty:{name}", f"region {name} is non-empty", "—",
                    nonempty(pred, self.domain, f"{name} ≠ ∅", seed=self.seed))
        rep.add("partition", "operating regions partition the state space", "Thm. (operating regions)",
                self._partition())

    @_timed
    def _partition(self) -> Result:
        """Leaf Ω's pairwise disjoint and covering, as boolean formulas over the atoms (exact)."""
        from btlang.dispatch import _evaluate

        leaves = self.compiled.partition
        atoms = sorted(set().union(*(r.omega.atoms(sp.Symbol) for r in leaves)), key=str)
        metadata = self.compiled._metadata_map
        if len(atoms) > 16:
            return _assumed_unknown("partition", f"{len(atoms)} atoms: too many for the exact truth table")
        rows = np.arange(2 ** len(atoms))
        cols = {a: ((rows >> k) & 1).astype(bool) for k, a in enumerate(atoms)}
        cache: dict[Any, Any] = {}
        for a in atoms:
            if a in metadata and a not in cols:
                cols[a] = _evaluate(metadata[a], cols, cache, len(rows))
        possible = np.ones(len(rows), dtype=bool)
        for la in self.compiled.leaf_atoms.values():
            if isinstance(la.success, sp.Symbol) and isinstance(la.failure, sp.Symbol) and \
                    la.success in cols and la.failure in cols:
                possible &= ~(cols[la.success] & cols[la.failure])
        masks = np.stack([_evaluate(r.omega, cols, cache, len(rows)) for r in leaves])
        counts = masks[:, possible].sum(axis=0)
        if np.all(counts == 1):
            return Result("Ω partition", Verdict.PROVED, "exact truth table over the abstract atoms",
                          detail=f"{len(leaves)} leaves, {len(atoms)} atoms, given S_i ∩ F_i = ∅ (checked above)")
        bad = int(np.flatnonzero(possible)[np.flatnonzero(counts != 1)[0]])
        assignment = {str(a): bool(cols[a][bad]) for a in atoms}
        return Result("Ω partition", Verdict.REFUTED, "exact truth table", counterexample=assignment,
                      detail="an assignment of the atoms in no or several operating regions")

    def structure(self) -> None:
        rep, spec = self.report, self.spec
        g = spec.guarantees
        given = dict(g.roles) if g else {}
        root = spec.root
        shape_ok = (root.kind == "sequence" and len(root.children) == 3 and root.children[0].kind == "action"
                    and root.children[1].kind == "fallback" and len(root.children[1].children) == 2
                    and root.children[1].children[0].kind == "condition"
                    and root.children[1].children[1].kind == "action" and root.children[2].kind == "action")
        recognised = {}
        if shape_ok:
            recognised = {"safety": root.children[0].name, "high_cost": root.children[1].children[0].name,
                          "data_driven": root.children[1].children[1].name, "model_based": root.children[2].name}
        roles = {**recognised, **given}
        rep.roles = roles
        expected = recognised
        mismatch = [r for r in ROLES if given.get(r) and expected.get(r) and given[r] != expected[r]]
        ok = shape_ok and not mismatch
        text = ", ".join(f"{r} = {roles.get(r, '?')}" for r in ROLES)
        why = None
        if not shape_ok:
            why = "the tree is not Seq[action, Fal[condition, action], action]"
        elif mismatch:
            why = f"roles {', '.join(mismatch)} do not sit where Assumption 1 puts them"
        rep.add("assumption1", "tree structure Seq[safety, Fal[high-cost?, data-driven], model-based]",
                "Assumption 1", _structural("Assumption 1", ok, f"roles: {text}", why))

    def metadata(self) -> None:
        rep, spec, D = self.report, self.spec, self.domain
        assert D is not None
        g = spec.guarantees
        assert g is not None
        O, G, C = self.region(g.unsafe), self.region(g.goal), self.region(g.high_cost)
        safety, cond = self.leaf("safety"), self.leaf("high_cost")
        dd, mb = self.leaf("data_driven"), self.leaf("model_based")
        assert safety and cond and dd and mb
        if O is None or G is None or C is None:
            rep.add("assumption2", "unsafe, goal and high-cost regions named", "Assumption 2",
                    _assumed_unknown("Assumption 2", "name guarantees.unsafe, goal and high_cost"))
            return
        assert safety.failure is not None
        rep.add("F1=O", f"F{safety.id} = O (safety fails exactly in the unsafe region)", "Assumption 2",
                self._same(safety.failure, g.unsafe, O, "F1 = O"))
        rep.add("R3=0", f"R{cond.id} = ∅ (the high-cost leaf is a condition)", "Assumption 2",
                _structural("R3 = ∅", cond.kind == "condition", "a condition never runs",
                            "the high-cost leaf is an action"))
        assert isinstance(cond.success, Region)
        rep.add("S3=C", f"S{cond.id} = C", "Assumption 2", self._same(cond.success, g.high_cost, C, "S3 = C"))
        for leaf, label in ((dd, "S4 = G"), (mb, "S5 = G")):
            assert isinstance(leaf.success, Region)
            rep.add(label, f"S{leaf.id} = G ({leaf.name})", "Assumption 2",
                    self._same(leaf.success, g.goal, G, label))
        for leaf, label in ((dd, "F4 = ∅"), (mb, "F5 = ∅")):
            assert leaf.failure is not None
            rep.add(label, f"F{leaf.id} = ∅ ({leaf.name} never fails)", "Assumption 2",
                    is_empty(leaf.failure.predicate, D, label, seed=self.seed))
        rep.add("C⊂Oc", "C ⊂ Oᶜ", "Assumption 2", disjoint(C, O, D, "C ∩ O = ∅", seed=self.seed))
        rep.add("G⊂Oc", "G ⊂ Oᶜ", "Assumption 2", disjoint(G, O, D, "G ∩ O = ∅", seed=self.seed))

    def _same(self, region: Region, name: str | None, target: Any, claim: str) -> Result:
        if region.name is not None and region.name == name:
            return Result(claim, Verdict.PROVED, "symbolic: the leaf names the region")
        assert self.domain is not None
        return equal(region.predicate, target, self.domain, claim, seed=self.seed)

    # --- Assumption 3 ------------------------------------------------------------------------
    def stability(self) -> None:
        rep, spec, D = self.report, self.spec, self.domain
        assert D is not None and spec.guarantees is not None
        g = spec.guarantees
        C, G, O = self.region(g.high_cost), self.region(g.goal), self.region(g.unsafe)
        self._cost_threshold(C)
        rep.add("C∩G", "C ∩ G ≠ ∅", "Assumption 3", nonempty(sp.And(C, G), D, "C ∩ G ≠ ∅", seed=self.seed))
        self._safety(O)
        self._model_based(G)

    def _cost_threshold(self, C: Any) -> None:
        rep, spec = self.report, self.spec
        if len(self.cost_states) != 1:
            rep.add("C=J>=T", "C = {J ≥ J*} on the cost state", "Assumption 3",
                    _assumed_unknown("C = {J ≥ J*}", "mark exactly one state `cost`"))
            return
        J = self.cost_states[0]
        conjuncts = C.args if isinstance(C, sp.And) else (C,)
        threshold = None
        for c in conjuncts:
            if isinstance(c, sp.GreaterThan) and c.lhs == J.symbol and c.rhs.is_number:
                threshold = c.rhs
            elif isinstance(c, sp.LessThan) and c.rhs == J.symbol and c.lhs.is_number:
                threshold = c.lhs
        rep.add("C=J>=T", f"C = {{{J.name} ≥ J*}} (within the safe set)", "Assumption 3",
                _structural("C = {J ≥ J*}", threshold is not None,
                            f"J* = {threshold}" if threshold is not None else "",
                            f"C has no conjunct {J.name} >= constant"))
        L = spec.dynamics[J.name]
        assert self.domain is not None
        symbols = list(self.domain.symbols) + [i.symbol for i in spec.inputs.values()]
        # Input bounds rounded outward, as the domain's are: float() would round to nearest.
        lows = [self.domain.float_box[0]] + [[constant_interval(i.bounds[0])[0] if i.bounds else -np.inf]
                                             for i in spec.inputs.values()]
        highs = [self.domain.float_box[1]] + [[constant_interval(i.bounds[1])[1] if i.bounds else np.inf]
                                              for i in spec.inputs.values()]
        lo = np.concatenate([np.atleast_1d(a) for a in lows])[None, :]
        hi = np.concatenate([np.atleast_1d(a) for a in highs])[None, :]
        low, _ = interval_value(L, symbols, lo, hi)
        c = float(low[0])
        if c > 0:
            T = float(np.nextafter(float(threshold) / c, np.inf)) if threshold is not None else float("nan")
            self.report.bounds["T"] = T
            rep.add("L>=c", f"running cost L = {sp.sstr(L)} ≥ {c:.4g} > 0", "Assumption 3",
                    Result("L ≥ c > 0", Verdict.PROVED, "interval enclosure over the domain and input bounds",
                           detail=f"C is reached by T = J*/c = {T:.4g} s at the latest"))
        elif not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            rep.add("L>=c", f"running cost {sp.sstr(L)} bounded below by a positive constant", "Assumption 3",
                    _assumed_unknown("L ≥ c > 0", "an input without bounds: no lower bound of the running cost"))
        else:
            dom = Domain.of({s: (float(a), float(b)) for s, a, b in zip(symbols, lo[0], hi[0])})
            result = is_empty(L <= 0, dom, "L > 0", seed=self.seed)
            if result.verdict is Verdict.PROVED:
                result = Result("L ≥ c > 0", Verdict.UNKNOWN, result.method,
                                detail="L > 0 proved but no positive lower bound found: T may be infinite")
            rep.add("L>=c", f"running cost {sp.sstr(L)} bounded below by a positive constant", "Assumption 3",
                    result)

    def _safety(self, O: Any) -> None:
        rep, spec = self.report, self.spec
        safety = self.leaf("safety")
        assert safety is not None and self.domain is not None
        f = self.field_under(safety.controller)
        # Invariance over the whole state, the cost state included: the safety law may depend on
        # it (through C), and it moves, which the exit certificate must account for.
        f_all = self.field_under(safety.controller, with_cost=True)
        not_O = sp.Not(O).simplify() if sp.count_ops(O) < 40 else sp.Not(O)
        h = _as_constraints(sp.to_nnf(sp.Not(O)))
        if h is None:
            inv = _assumed_unknown("B1 invariant", "Oᶜ is not a conjunction of inequalities")
        else:
            inv = invariant(h, f_all, self.domain, claim="B1 = Oᶜ positively invariant under the safety law",
                            seed=self.seed, max_boxes=200_000)
        if inv.verdict is Verdict.UNKNOWN:
            inv = self._tested_invariance(not_O, safety.controller, inv, h, f_all)
        rep.add("B1-invariant", "B1 = Oᶜ positively invariant under the safety controller",
                "Assumption 3 (safeguarding)", inv)
        success = safety.success
        parts = [success.inner, success.outer] if isinstance(success, SwitchingRegion) else [success]
        for part in parts:
            assert isinstance(part, Region)
            rep.add(f"S1⊂B1:{part.name}", f"S1 part {part.name or 'S1'} ⊂ B1 = Oᶜ", "Assumption 3 (safeguarding)",
                    disjoint(part.predicate, O, self.domain, f"{part.name} ∩ O = ∅", seed=self.seed))
        g = spec.guarantees
        assert g is not None
        inner = parts[0]
        if g.safety_equilibrium is None:
            rep.add("lemma1", "exponentially stable equilibrium of the safety law in S1", "Lemma 1",
                    _assumed_unknown("Lemma 1", "give guarantees.safety_equilibrium"))
        else:
            eq = {spec.states[k].symbol: v for k, v in g.safety_equilibrium.items()}
            result = self._exp_stable(f, eq, "safety equilibrium exponentially stable")
            point = [eq.get(s, sp.Integer(0)) for s in self.domain.symbols]
            from region_checker.evaluate import exact_truth

            assert isinstance(inner, Region)
            inside = exact_truth(inner.predicate, self.domain.symbols, point)
            if result.verdict is Verdict.PROVED and inside is not True:
                result = Result(result.claim, Verdict.REFUTED if inside is False else Verdict.UNKNOWN,
                                "exact evaluation", detail="the equilibrium is not inside S1'")
            rep.add("lemma1", "exponentially stable equilibrium of the safety law inside S1", "Lemma 1", result)
        # FTS of the safety leaf: reaches S1' from B1 — tested by simulating the safety law alone.
        assert isinstance(inner, Region)
        starts = self.sample(not_O, self.samples, self.seed + 1)
        result = self._reach(starts, safety.controller, inner.predicate, g.horizon, "safety reaches S1' from B1")
        rep.add("safety-FTS", "safety action reaches S1 from B1 in finite time τ1", "Lemma 1 / Assumption 3", result)

    @_timed
    def _exp_stable(self, f: dict[sp.Symbol, Any], eq: dict[sp.Symbol, Any], claim: str) -> Result:
        """Exponential stability; the cost state, which has no equilibrium (J̇ > 0), enters the
        field only as a parameter: it is fixed at each end of its domain and both must agree."""
        used = set().union(*(fx.free_symbols for fx in f.values())) if f else set()
        costs = [st for st in self.cost_states if st.symbol in used]
        if not costs:
            return exp_stable(f, eq, claim)
        assert self.domain is not None
        ranges = {st.symbol: tuple(float(b) for b in self.spec.domain[st.name]) for st in costs}  # type: ignore[union-attr]
        names = ", ".join(f"{st.name} in [{ranges[st.symbol][0]:g}, {ranges[st.symbol][1]:g}]" for st in costs)
        whole = exp_stable(f, eq, claim, parameters=ranges)  # type: ignore[arg-type]
        if whole.verdict is not Verdict.UNKNOWN:
            whole.detail = f"{whole.detail}; for every value of the cost parameter ({names})"
            return whole
        # Undecided over the whole range: a refutation at either end is still a real one.
        for end in (0, 1):
            values = {st.symbol: self.spec.domain[st.name][end] for st in costs}  # type: ignore[index]
            at_end = exp_stable({x: fx.xreplace(values) for x, fx in f.items()}, eq, claim)
            if at_end.verdict is Verdict.REFUTED:
                at_end.detail = (f"{at_end.detail}; with the cost state as a parameter fixed at "
                                 + ", ".join(f"{st.name} = {values[st.symbol]}" for st in costs))
                return at_end
        return Result(claim, Verdict.UNKNOWN, "linearization",
                      detail=f"not decided for every value of the cost parameter ({names}): {whole.detail}")

    @_timed
    def _tested_invariance(self, inside: Any, controller: str | None, unknown: Result,
                           constraints: list[Any] | None = None, f: dict[sp.Symbol, Any] | None = None) -> Result:
        """Simulate the controller from sampled states of the set. An exit is reported as refuted
        only when it is certified by intervals from the last state inside; otherwise it stays
        unknown, with the simulation as evidence."""
        from region_checker.vector_field import _certify_exit, lie_derivative, project_to_boundary

        starts = self.sample(inside, self.samples, self.seed + 2)
        if len(starts) == 0:
            return unknown
        sim = self.simulator()
        assert self.domain is not None
        fn = float_function(self.domain.symbols, inside)
        X = starts.copy()
        dt, steps = 0.01, int(20 / 0.01)
        left = np.zeros(len(X), dtype=bool)
        last_inside = X.copy()
        first_outside = X.copy()
        for _ in range(steps):
            U = sim.inputs(X, np.full(len(X), -1), only=controller)
            X_next = sim._rk4(X, U, dt, np.full(len(X), -1), controller)
            with np.errstate(all="ignore"):
                out = ~np.broadcast_to(np.asarray(fn(*X_next.T), dtype=bool), (len(X),))
            newly = out & ~left
            last_inside[newly] = X[newly]
            first_outside[newly] = X_next[newly]
            left |= out
            X = X_next
        if not left.any():
            return Result(unknown.claim, Verdict.TESTED, "simulation (RK4, dt = 0.01 s) after the proof was undecided",
                          detail=f"no proof ({unknown.detail}); 0 of {len(X)} sampled starts left the set within 20 s",
                          samples=len(X))
        rows = np.flatnonzero(left)
        if constraints is not None and f is not None:
            h_fns = [float_function(self.domain.symbols, h) for h in constraints]
            for k in rows[:10]:
                for i, h in enumerate(constraints):
                    # The constraint the trajectory crossed: project onto its boundary, certify there.
                    with np.errstate(all="ignore"):
                        if float(np.asarray(h_fns[i](*first_outside[k])).ravel()[0]) >= 0:
                            continue
                    x0 = project_to_boundary(h, self.domain.symbols, last_inside[k])
                    exit_ = _certify_exit(constraints, i, lie_derivative(h, f), f, self.domain, x0)
                    if exit_ is not None:
                        return Result(unknown.claim, Verdict.REFUTED,
                                      "simulation, then the exit certified by intervals",
                                      detail=(f"{len(rows)} of {len(X)} simulated starts left the set; from this "
                                              f"state the field leaves {sp.sstr(h)} >= 0 at rate "
                                              f"{exit_['outward_rate']:.4g}"),
                                      counterexample=exit_["state"], extra={"outward_rate": exit_["outward_rate"]})
        k = int(rows[0])
        return Result(unknown.claim, Verdict.UNKNOWN, "simulation (RK4, dt = 0.01 s)",
                      detail=(f"{len(rows)} of {len(X)} simulated starts left the set within 20 s (evidence "
                              "against invariance, not certified)"),
                      counterexample={s.name: float(v) for s, v in zip(self.domain.symbols, starts[k])})

    @_timed
    def _reach(self, starts: NDArray[np.float64], controller: str | None, target: Any, horizon: float,
               claim: str, stay_in: Any = None) -> Result:
        if len(starts) == 0:
            return _assumed_unknown(claim, "no sample states found")
        from btlang.dispatch import vectorize_predicate

        sim = self.simulator()
        assert self.domain is not None
        reach = vectorize_predicate(list(self.domain.symbols), target)
        stay = vectorize_predicate(list(self.domain.symbols), stay_in) if stay_in is not None else None
        X = starts.copy()
        n = len(X)
        dt = 0.01
        t_hit = np.full(n, np.nan)
        escaped = np.zeros(n, dtype=bool)
        for step in range(int(horizon / dt) + 1):
            with np.errstate(all="ignore"):
                hit = np.broadcast_to(np.asarray(reach(*X.T), dtype=bool), (n,)) & np.isnan(t_hit)
                t_hit[hit] = step * dt
                if stay is not None:
                    escaped |= np.isnan(t_hit) & ~np.broadcast_to(np.asarray(stay(*X.T), dtype=bool), (n,))
            if not np.isnan(t_hit).any():
                break
            U = sim.inputs(X, np.full(n, -1), only=controller)
            X = sim._rk4(X, U, dt, np.full(n, -1), controller)
        missed = np.isnan(t_hit) | escaped
        if missed.any():
            k = int(np.flatnonzero(missed)[0])
            why = "left the region it must stay in" if escaped[k] else f"did not arrive within {horizon:g} s"
            return Result(claim, Verdict.UNKNOWN, "simulation (RK4, dt = 0.01 s)",
                          detail=(f"{int(missed.sum())} of {n} sampled starts failed; this one {why} "
                                  "(evidence against, not a proof)"),
                          counterexample={s.name: float(v) for s, v in zip(self.domain.symbols, starts[k])})
        worst = float(np.nanmax(t_hit))
        return Result(claim, Verdict.TESTED, "simulation of sampled starts (RK4, dt = 0.01 s)",
                      detail=f"all {n} arrived; worst time {worst:.1f} s, mean {float(np.nanmean(t_hit)):.1f} s",
                      samples=n, extra={"worst_time": worst})

    def _model_based(self, G: Any) -> None:
        rep, spec = self.report, self.spec
        mb = self.leaf("model_based")
        assert mb is not None and self.domain is not None and spec.guarantees is not None
        g = spec.guarantees
        f = self.field_under(mb.controller)
        if g.goal_equilibrium is None:
            rep.add("MB-exp", "goal equilibrium exponentially stable under the model-based law", "Assumption 3",
                    _assumed_unknown("MB exp. stable", "give guarantees.goal_equilibrium"))
        else:
            eq = {spec.states[k].symbol: v for k, v in g.goal_equilibrium.items()}
            rep.add("MB-exp", "goal equilibrium exponentially stable under the model-based law", "Assumption 3",
                    self._exp_stable(f, eq, "goal equilibrium exponentially stable"))
        # G positively invariant and contracting: a Lyapunov sublevel set {V ≤ c}.
        if isinstance(G, sp.LessThan) and G.rhs.is_number and g.goal_equilibrium is not None:
            V, c = G.lhs, G.rhs
            eq = {spec.states[k].symbol: v for k, v in g.goal_equilibrium.items()}
            D4 = self.state_domain()
            result = lyapunov_decrease(V, f, c, sp.Rational(1, 100), D4, eq, "V̇ ≤ -0.01 V on G",
                                       max_boxes=20_000)
            if result.verdict is Verdict.UNKNOWN:
                result = self._sampled_decrease(V, f, c, D4, result)
            elif result.verdict is Verdict.PROVED and "quadratic certificate" in result.method:
                result = self._best_decay_rate(V, f, c, D4, eq, result)
            rep.add("G-invariant", "G = {V ≤ c} positively invariant and contracting under the model-based law",
                    "Assumption 3", result)
        else:
            rep.add("G-invariant", "G positively invariant under the model-based law", "Assumption 3",
                    _assumed_unknown("G invariant", "G is not of the form V <= c"))
        # FTS from B5 (or, for Theorem 3 without an explicit B5, the reach-avoid form from S1').
        safety = self.leaf("safety")
        assert safety is not None
        if g.b5 is not None:
            starts = self.sample(g.b5, self.samples, self.seed + 3)
            result = self._reach(starts, mb.controller, G, g.horizon, "model-based reaches G from B5")
        elif isinstance(safety.success, SwitchingRegion):
            inner, outer = safety.success.inner.predicate, safety.success.outer.predicate
            starts = self.sample(inner, self.samples, self.seed + 3)
            result = self._reach(starts, mb.controller, G, g.horizon,
                                 "from S1', the model-based leaf reaches G staying in S1''", stay_in=outer)
        else:
            result = _assumed_unknown("MB FTS", "give guarantees.b5")
        rep.add("MB-FTS", "model-based action FTS: reaches G from B5 in finite time τ5", "Assumption 3", result)
        if result.verdict is Verdict.TESTED:
            self.report.bounds["tau5"] = result.extra["worst_time"]

    def _best_decay_rate(self, V: Any, f: dict[sp.Symbol, Any], c: Any, D: Domain, eq: dict[sp.Symbol, Any],
                         proved: Result) -> Result:
        """The largest decay rate the quadratic certificate proves, by a short bisection (each try
        is a proof of its own; the reported rate is one that was proved)."""
        from region_checker.quadratic import NotApplicable, sector_lyapunov

        bounds = D.float_bounds()
        good, bad = sp.Rational(1, 100), sp.Integer(2)
        for _ in range(7):
            mid = sp.Rational(round(float(good + bad) / 2 * 1000), 1000)
            try:
                ok = sector_lyapunov(V, f, c, mid, eq, bounds)["proved"]
            except (NotApplicable, TypeError, ValueError, ZeroDivisionError):
                ok = False
            good, bad = (mid, bad) if ok else (good, mid)
        detail = f"{proved.detail}; the same certificate proves V̇ ≤ -{float(good):g} V"
        return dataclasses.replace(proved, detail=detail, extra={**proved.extra, "decay_rate": float(good)})

    @_timed
    def _sampled_decrease(self, V: Any, f: dict[sp.Symbol, Any], c: Any, D: Domain, unknown: Result) -> Result:
        from region_checker.vector_field import lie_derivative

        g_expr = lie_derivative(V, f) + sp.Rational(1, 100) * V
        fn_g = float_function(D.symbols, g_expr)
        X = sample_region(V <= c, D, 100_000, self.seed + 5)
        with np.errstate(all="ignore"):
            values = np.broadcast_to(np.asarray(fn_g(*X.T), dtype=float), (len(X),))
        if len(X) == 0:
            return unknown
        if np.any(values > 0):
            from region_checker.evaluate import exact_truth

            violation = sp.And(V <= c, g_expr > 0)
            for k in np.argsort(-values)[:20]:
                point = list(map(float, X[k]))
                if values[k] > 0 and D.contains(point) and exact_truth(violation, D.symbols, point) is True:
                    return Result(unknown.claim, Verdict.REFUTED, "sampling, counterexample verified exactly",
                                  detail=f"V̇ + 0.01 V = {values[k]:.3g} > 0 inside G",
                                  counterexample={s.name: float(v) for s, v in zip(D.symbols, X[k])})
            return Result(unknown.claim, Verdict.UNKNOWN, "sampling", detail="float samples violate the decrease "
                          "but none verified exactly")
        return Result(unknown.claim, Verdict.TESTED, "dense sampling after the proof was undecided",
                      detail=f"no proof ({unknown.evidence()}); max of V̇ + 0.01 V over samples {values.max():.3g}",
                      samples=len(X))

    # --- Theorems -------------------------------------------------------------------------------
    def theorem(self) -> None:
        rep, spec = self.report, self.spec
        g = spec.guarantees
        assert g is not None and self.domain is not None
        safety = self.leaf("safety")
        assert safety is not None
        G = self.region(g.goal)
        if g.theorem == "switching":
            if not isinstance(safety.success, SwitchingRegion):
                rep.add("theorem3", "switching S1 (Theorem 3)", "Theorem 3",
                        _structural("Theorem 3", False, "", "the safety leaf's success region does not switch"))
                return
            inner, outer = safety.success.inner.predicate, safety.success.outer.predicate
            if g.b5 is not None:
                rep.add("S1'⊂G∪B5", "S1' ⊂ G ∪ B5", "Theorem 3", subset(inner, sp.Or(G, g.b5), self.domain, seed=self.seed))
                rep.add("G∪B5⊂S1''", "G ∪ B5 ⊂ S1''", "Theorem 3", subset(sp.Or(G, g.b5), outer, self.domain, seed=self.seed))
            else:
                rep.add("G⊂S1''", "G ⊂ S1''", "Theorem 3", subset(G, outer, self.domain, "G ⊂ S1''", seed=self.seed))
                rep.add("S1'⊂S1''", "S1' ⊂ S1''", "Theorem 3", subset(inner, outer, self.domain, "S1' ⊂ S1''", seed=self.seed))
        else:
            if g.b5 is None:
                rep.add("theorem2", "S1 = G ∪ B5 (Theorem 2)", "Theorem 2", _assumed_unknown("S1 = G ∪ B5", "give guarantees.b5"))
            else:
                assert isinstance(safety.success, Region)
                rep.add("theorem2", "S1 = G ∪ B5", "Theorem 2",
                        equal(safety.success.predicate, sp.Or(G, g.b5), self.domain, seed=self.seed))
        tau1 = next((c.result.extra.get("worst_time") for c in rep.checks if c.key == "safety-FTS"), None)
        if tau1 is not None:
            rep.bounds["tau1"] = tau1
        if all(k in rep.bounds for k in ("T", "tau1", "tau5")):
            rep.bounds["tau0"] = rep.bounds["T"] + rep.bounds["tau1"] + rep.bounds["tau5"]


def _as_constraints(p: Any) -> list[Any] | None:
    """A conjunction of inequalities as a list of h with h ≥ 0 (None when it is not one)."""
    parts = p.args if isinstance(p, sp.And) else (p,)
    out = []
    for c in parts:
        if isinstance(c, sp.GreaterThan | sp.StrictGreaterThan):
            out.append(c.lhs - c.rhs)
        elif isinstance(c, sp.LessThan | sp.StrictLessThan):
            out.append(c.rhs - c.lhs)
        else:
            return None
    expanded = []
    for h in out:  # |a| <= b  →  b - a >= 0 and b + a >= 0
        abs_terms = [a for a in h.atoms(sp.Abs) if h.coeff(a) == -1 and (h + a).free_symbols.isdisjoint(a.free_symbols)]
        if len(abs_terms) == 1 and sp.expand(h + abs_terms[0]).is_number is not None:
            a = abs_terms[0]
            rest = h + a
            expanded += [rest - a.args[0], rest + a.args[0]]
        else:
            expanded.append(h)
    return expanded


def check(spec: Spec, seed: int = 0, samples: int | None = None) -> Report:
    return Checker(spec, seed=seed, samples=samples).run()
