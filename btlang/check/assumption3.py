"""Assumption 3 and Lemma 1 for the paper's template: the running cost and the threshold T, the
safety leaf (B1 = Oᶜ invariant, S1 inside it, its equilibrium, reaching S1), and the model-based
leaf (its equilibrium, G invariant and contracting, reaching G)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import sympy as sp

from btlang.check.activity import Activity, Bits
from btlang.check.closure import closure_superset
from btlang.check.context import CheckContext
from btlang.check.facts import ContractFacts, Roles, TemplateFacts
from btlang.check.report import assumed_unknown, structural, timed
from btlang.check.sampled import SampledStage
from btlang.lang.spec import Region, SwitchingRegion
from btlang.regions.constraints import as_constraints
from region_checker import (Domain, Result, Verdict, inherit, disjoint, exp_stable, invariant, is_empty, lyapunov_decrease,
                            nonempty, subset)
from region_checker.evaluate import constant_interval, float_function, interval_value
from region_checker.invariance import Mode
from region_checker.search import sample_region


class Assumption3(SampledStage):
    """Assumption 3 and Lemma 1 on the template's roles; the leaf contracts may prove its reach
    claims. Returns the activities its claims establish, for the leaf graph."""

    def __init__(self, ctx: CheckContext, roles: Roles, contracts: ContractFacts) -> None:
        super().__init__(ctx)
        self.roles, self.contracts = roles, contracts
        self._results: dict[str, Result] = {}  # this stage's checks, by report key
        self._activities: list[Activity] = []

    def _add(self, key: str, title: str, reference: str, result: Result, safety: bool = False) -> Result:
        self._results[key] = result
        return self.ctx.report.add(key, title, reference, result, safety)

    def run(self) -> TemplateFacts:
        self._stability()
        tau1 = self._results["safety-FTS"].extra.get("worst_time") if "safety-FTS" in self._results else None
        return TemplateFacts(tuple(self._activities), tau1)

    def _stability(self) -> None:
        spec, D = self.ctx.spec, self.ctx.domain
        assert D is not None and spec.guarantees is not None
        g = spec.guarantees
        C, G, O = self.ctx.region(g.high_cost), self.ctx.region(g.goal), self.ctx.region(g.unsafe)
        self._cost_threshold(C)
        self._add("C∩G", "C ∩ G ≠ ∅", "Assumption 3", nonempty(sp.And(C, G), D, "C ∩ G ≠ ∅", seed=self.ctx.seed))
        self._safety(O)
        self._model_based(G)

    def _cost_threshold(self, C: Any) -> None:
        spec = self.ctx.spec
        if len(self.ctx.cost_states) != 1:
            self._add("C=J>=T", "C = {J ≥ J*} on the cost state", "Assumption 3",
                    assumed_unknown("C = {J ≥ J*}", "mark exactly one state `cost`"))
            return
        J = self.ctx.cost_states[0]
        conjuncts = C.args if isinstance(C, sp.And) else (C,)
        threshold = None
        for c in conjuncts:
            if isinstance(c, sp.GreaterThan) and c.lhs == J.symbol and c.rhs.is_number:
                threshold = c.rhs
            elif isinstance(c, sp.LessThan) and c.rhs == J.symbol and c.lhs.is_number:
                threshold = c.lhs
        self._add("C=J>=T", f"C = {{{J.name} ≥ J*}} (within the safe set)", "Assumption 3",
                structural("C = {J ≥ J*}", threshold is not None,
                            f"J* = {threshold}" if threshold is not None else "",
                            f"C has no conjunct {J.name} >= constant"))
        L = spec.dynamics[J.name]
        assert self.ctx.domain is not None
        symbols = list(self.ctx.domain.symbols) + [i.symbol for i in spec.inputs.values()]
        # Input bounds rounded outward, as the domain's are: float() would round to nearest.
        lows = [self.ctx.domain.float_box[0]] + [[constant_interval(i.bounds[0])[0] if i.bounds else -np.inf]
                                             for i in spec.inputs.values()]
        highs = [self.ctx.domain.float_box[1]] + [[constant_interval(i.bounds[1])[1] if i.bounds else np.inf]
                                              for i in spec.inputs.values()]
        lo = np.concatenate([np.atleast_1d(a) for a in lows])[None, :]
        hi = np.concatenate([np.atleast_1d(a) for a in highs])[None, :]
        low, _ = interval_value(L, symbols, lo, hi)
        c = float(low[0])
        if c > 0:
            T = float(np.nextafter(float(threshold) / c, np.inf)) if threshold is not None else float("nan")
            self.ctx.report.bounds["T"] = T
            self._add("L>=c", f"running cost L = {sp.sstr(L)} ≥ {c:.4g} > 0", "Assumption 3",
                    Result("L ≥ c > 0", Verdict.PROVED, "interval enclosure over the domain and input bounds",
                           detail=f"C is reached by T = J*/c = {T:.4g} s at the latest"))
        elif not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            self._add("L>=c", f"running cost {sp.sstr(L)} bounded below by a positive constant", "Assumption 3",
                    assumed_unknown("L ≥ c > 0", "an input without bounds: no lower bound of the running cost"))
        else:
            dom = Domain.of({s: (float(a), float(b)) for s, a, b in zip(symbols, lo[0], hi[0])})
            result = is_empty(L <= 0, dom, "L > 0", seed=self.ctx.seed)
            if result.verdict is Verdict.PROVED:
                result = Result("L ≥ c > 0", Verdict.UNKNOWN, result.method,
                                detail="L > 0 proved but no positive lower bound found: T may be infinite")
            self._add("L>=c", f"running cost {sp.sstr(L)} bounded below by a positive constant", "Assumption 3",
                    result)

    def _safety(self, O: Any) -> None:
        spec = self.ctx.spec
        safety = self.roles.leaf("safety")
        assert safety is not None and self.ctx.domain is not None
        f = self.ctx.field_under(safety.controller)
        # Invariance over the whole state, the cost state included: the safety law may depend on
        # it (through C), and it moves, which the exit certificate must account for.
        f_all = self.ctx.field_under(safety.controller, with_cost=True)
        not_O = sp.Not(O).simplify() if sp.count_ops(O) < 40 else sp.Not(O)
        h = as_constraints(sp.to_nnf(sp.Not(O)))
        claim = "B1 = Oᶜ positively invariant under the safety law"
        if h is None:
            inv = assumed_unknown("B1 invariant", "Oᶜ is not a conjunction of inequalities")
        else:
            inv = invariant(h, f_all, self.ctx.domain, claim=claim, seed=self.ctx.seed, max_boxes=200_000)
            if inv.verdict is Verdict.PROVED and inv.assumptions:
                inv = self.ctx.corner_proof(h, [Mode(safety.name, f_all)], claim) or inv
        if inv.verdict is Verdict.UNKNOWN:
            inv = self._tested_invariance(not_O, safety.controller, inv, h, f_all)
        self._add("B1-invariant", "B1 = Oᶜ positively invariant under the safety controller",
                "Assumption 3 (safeguarding)", inv)
        success = safety.success
        parts = [success.inner, success.outer] if isinstance(success, SwitchingRegion) else [success]
        for part in parts:
            assert isinstance(part, Region)
            self._add(f"S1⊂B1:{part.name}", f"S1 part {part.name or 'S1'} ⊂ B1 = Oᶜ", "Assumption 3 (safeguarding)",
                    disjoint(part.predicate, O, self.ctx.domain, f"{part.name} ∩ O = ∅", seed=self.ctx.seed))
        g = spec.guarantees
        assert g is not None
        inner = parts[0]
        if g.safety_equilibrium is None:
            self._add("lemma1", "exponentially stable equilibrium of the safety law in S1", "Lemma 1",
                    assumed_unknown("Lemma 1", "give guarantees.safety_equilibrium"))
        else:
            eq = {spec.states[k].symbol: v for k, v in g.safety_equilibrium.items()}
            result = self._exp_stable(f, eq, "safety equilibrium exponentially stable")
            point = [eq.get(s, sp.Integer(0)) for s in self.ctx.domain.symbols]
            from region_checker.evaluate import exact_truth

            assert isinstance(inner, Region)
            inside = exact_truth(inner.predicate, self.ctx.domain.symbols, point)
            if result.verdict is Verdict.PROVED and inside is not True:
                result = Result(result.claim, Verdict.REFUTED if inside is False else Verdict.UNKNOWN,
                                "exact evaluation", detail="the equilibrium is not inside S1'")
            self._add("lemma1", "exponentially stable equilibrium of the safety law inside S1", "Lemma 1", result)
        # FTS of the safety leaf: reaches S1' from B1 — by the leaf's own proved contract if it
        # covers B1, else tested by simulating the safety law alone.
        assert isinstance(inner, Region)
        # The target is S1' or the goal: reaching G ends the tree's claim as well, and it must be
        # allowed — a continuous safety law on the pendulum's circle cannot make one point
        # globally attractive (Bhat & Bernstein 2000), so it keeps a rest point elsewhere (upright,
        # inside G), and from there S1' is never reached.
        target = sp.Or(inner.predicate, self.ctx.region(g.goal)) if g.goal is not None else inner.predicate
        result = self._by_contract(safety.name, not_O, None)
        if result is None:
            starts = self.ctx.sample(not_O, self.ctx.samples, self.ctx.seed + 1)
            result = self._reach(starts, safety.controller, target, g.horizon,
                                 "safety reaches S1' (or the goal) from B1", entry=not_O)
            if result.verdict is Verdict.TESTED:
                result = dataclasses.replace(result, detail=f"{result.detail}; {self._why_no_contract(safety, not_O, starts)}")
        self._add("safety-FTS", "safety action reaches S1 (or the goal) from B1 in finite time τ1",
                "Lemma 1 / Assumption 3", result)
        if "contract" not in result.method:  # a proved contract is in the leaf graph already
            self._activity(safety.name, "from Oᶜ", not_O, not_O, target, ("B1-invariant", "safety-FTS"))

    def _why_no_contract(self, safety: Any, B1: Any, starts: Any) -> str:
        """Why τ1 is not proved: no proved contract covers B1 — and none can, when the safety law
        has a rest point in B1 outside S1' (then every ranking function fails there)."""
        inner = safety.success.inner if isinstance(safety.success, SwitchingRegion) else safety.success
        # Only the spec's named equilibria (the goal's, typically, where the law may also rest): a
        # search from sampled starts was just run for the claim itself and costs ~0.4 s more.
        stuck = self._rest_point(safety.controller, B1, inner.predicate, starts[:0], "rest point")
        if stuck is not None and stuck.counterexample:
            from region_checker.evaluate import exact_truth

            assert self.ctx.domain is not None
            where = ", ".join(f"{k} = {v:.4g}" for k, v in stuck.counterexample.items())
            g = self.ctx.spec.guarantees
            point = [stuck.counterexample[s.name] for s in self.ctx.domain.symbols]
            in_goal = (g is not None and g.goal is not None
                       and exact_truth(self.ctx.region(g.goal), self.ctx.domain.symbols, point) is True)
            return (f"not proved: no fts contract from B1 to S1' can exist, the safety law rests at {where} "
                    "(exactly), outside S1'" + (" (in the goal, which is why the claim allows it)" if in_goal else ""))
        return (f"not proved: no proved fts contract of {safety.name} covers B1 (`btlang certify SPEC --leaf "
                f"{safety.name}` looks for one)")

    @timed
    def _exp_stable(self, f: dict[sp.Symbol, Any], eq: dict[sp.Symbol, Any], claim: str) -> Result:
        """Exponential stability; the cost state, which has no equilibrium (J̇ > 0), enters the
        field only as a parameter: it is fixed at each end of its domain and both must agree."""
        used = set().union(*(fx.free_symbols for fx in f.values())) if f else set()
        costs = [st for st in self.ctx.cost_states if st.symbol in used]
        if not costs:
            return exp_stable(f, eq, claim)
        assert self.ctx.domain is not None
        ranges = {st.symbol: tuple(float(b) for b in self.ctx.spec.domain[st.name]) for st in costs}  # type: ignore[union-attr]
        names = ", ".join(f"{st.name} in [{ranges[st.symbol][0]:g}, {ranges[st.symbol][1]:g}]" for st in costs)
        whole = exp_stable(f, eq, claim, parameters=ranges)  # type: ignore[arg-type]
        if whole.verdict is not Verdict.UNKNOWN:
            whole.detail = f"{whole.detail}; for every value of the cost parameter ({names})"
            return whole
        # Undecided over the whole range: a refutation at either end is still a real one.
        for end in (0, 1):
            values = {st.symbol: self.ctx.spec.domain[st.name][end] for st in costs}  # type: ignore[index]
            at_end = exp_stable({x: fx.xreplace(values) for x, fx in f.items()}, eq, claim)
            if at_end.verdict is Verdict.REFUTED:
                at_end.detail = (f"{at_end.detail}; with the cost state as a parameter fixed at "
                                 + ", ".join(f"{st.name} = {values[st.symbol]}" for st in costs))
                return at_end
        return Result(claim, Verdict.UNKNOWN, "linearization",
                      detail=f"not decided for every value of the cost parameter ({names}): {whole.detail}")

    def _model_based(self, G: Any) -> None:
        spec = self.ctx.spec
        mb = self.roles.leaf("model_based")
        assert mb is not None and self.ctx.domain is not None and spec.guarantees is not None
        g = spec.guarantees
        f = self.ctx.field_under(mb.controller)
        if g.goal_equilibrium is None:
            self._add("MB-exp", "goal equilibrium exponentially stable under the model-based law", "Assumption 3",
                    assumed_unknown("MB exp. stable", "give guarantees.goal_equilibrium"))
        else:
            eq = {spec.states[k].symbol: v for k, v in g.goal_equilibrium.items()}
            self._add("MB-exp", "goal equilibrium exponentially stable under the model-based law", "Assumption 3",
                    self._exp_stable(f, eq, "goal equilibrium exponentially stable"))
        # G positively invariant and contracting: a Lyapunov sublevel set {V ≤ c}.
        if isinstance(G, sp.LessThan) and G.rhs.is_number and g.goal_equilibrium is not None:
            V, c = G.lhs, G.rhs
            eq = {spec.states[k].symbol: v for k, v in g.goal_equilibrium.items()}
            D4 = self.ctx.state_domain()
            result = lyapunov_decrease(V, f, c, sp.Rational(1, 100), D4, eq, "V̇ ≤ -0.01 V on G",
                                       max_boxes=20_000)
            if result.verdict is Verdict.UNKNOWN:
                result = self._sampled_decrease(V, f, c, D4, result)
            elif result.verdict is Verdict.PROVED and "quadratic certificate" in result.method:
                result = self._best_decay_rate(V, f, c, D4, eq, result)
            self._add("G-invariant", "G = {V ≤ c} positively invariant and contracting under the model-based law",
                    "Assumption 3", result)
        else:
            self._add("G-invariant", "G positively invariant under the model-based law", "Assumption 3",
                    assumed_unknown("G invariant", "G is not of the form V <= c"))
        # FTS from B5 (or, for Theorem 3 without an explicit B5, the reach-avoid form from S1').
        safety = self.roles.leaf("safety")
        assert safety is not None
        if g.b5 is not None:  # FTS from B5: B5 invariant (tested along the way) and reaching G
            entry, within, label = g.b5, g.b5, "from B5"
        elif isinstance(safety.success, SwitchingRegion):
            entry, within, label = safety.success.inner.predicate, safety.success.outer.predicate, "from S1'"
        else:
            entry = within = None
            label = ""
        if entry is None:
            result = assumed_unknown("MB FTS", "give guarantees.b5")
        else:
            proof = self._already_in_goal(entry, within, G) or self._by_contract(mb.name, entry, within)
            if proof is not None:
                result = proof
            else:
                starts = self.ctx.sample(entry, self.ctx.samples, self.ctx.seed + 3)
                result = self._reach(starts, mb.controller, G, g.horizon,
                                     f"{label}, the model-based leaf reaches G staying in "
                                     f"{'B5' if g.b5 is not None else 'S1′′'}", stay_in=within, entry=entry)
        self._add("MB-FTS", "model-based action FTS: reaches G from B5 in finite time τ5", "Assumption 3", result)
        if result.verdict.passes and entry is not None:
            self.ctx.report.bounds["tau5"] = result.extra["worst_time"]
            if "contract" not in result.method:
                self._activity(mb.name, label, entry, within, G, ("MB-FTS",))
        if isinstance(safety.success, SwitchingRegion):
            self._model_based_turn(mb, G)

    def _by_contract(self, leaf: str, entry: Any, within: Any, exits: bool = False) -> Result | None:
        """The template's reach claim from ``entry`` (staying in ``within``; with ``exits``, reach
        or leave ``within``), proved by the leaf's own fts contract when its B covers the entry and
        lies in ``within`` (with ``exits``: contains it, so that leaving B means leaving ``within``).
        An exits contract proves only a claim that allows exits."""
        contract = self.contracts.fts.get(leaf)
        node = self.ctx.spec.node(leaf)
        if contract is None or contract.verdict is not Verdict.PROVED or node.fts is None:
            return None
        if node.fts.exits and not exits:
            return None
        assert self.ctx.domain is not None
        B = node.fts.start.predicate
        if exits:
            if subset(sp.Or(entry, within), B, self.ctx.domain, seed=self.ctx.seed).verdict is not Verdict.PROVED:
                return None
            where = "its B contains where the leaf is active"
        else:
            if subset(entry, B, self.ctx.domain, seed=self.ctx.seed).verdict is not Verdict.PROVED:
                return None
            if within is not None and \
                    subset(B, within, self.ctx.domain, seed=self.ctx.seed).verdict is not Verdict.PROVED:
                return None
            where = "its B contains the start set"
        # The contract's scope and assumptions are this claim's too.
        return inherit(Result(contract.claim, Verdict.PROVED, f"the leaf's proved fts contract ({contract.method})",
                              detail=f"{where}; {contract.detail}", extra={"worst_time": contract.extra["tau"]}),
                       contract)

    def _already_in_goal(self, entry: Any, within: Any, G: Any) -> Result | None:
        """τ = 0, proved: the start set lies in G, G is proved invariant under the leaf (the
        G-invariant check) and lies in the set it must stay in."""
        assert self.ctx.domain is not None
        inv = self._results.get("G-invariant")
        if inv is None or inv.verdict is not Verdict.PROVED:
            return None
        if subset(entry, G, self.ctx.domain, seed=self.ctx.seed).verdict is not Verdict.PROVED:
            return None
        if within is not None and subset(G, within, self.ctx.domain, seed=self.ctx.seed).verdict is not Verdict.PROVED:
            return None
        return inherit(Result("MB FTS", Verdict.PROVED, "set claims: the start set ⊆ G, G invariant (proved), G "
                              "inside the set it must stay in", detail="τ5 = 0: it starts in G and never leaves it",
                              extra={"worst_time": 0.0}), inv)

    def _model_based_turn(self, mb: Any, G: Any) -> None:
        """Theorem 3's case that its proof leaves out: the clock runs out while the learned leaf
        holds the state in S1'' ∖ S1' (bit set), and the model-based leaf takes over from there, not
        from S1'. Tested: from the closure of everywhere it can be active, its turn ends — it reaches
        G or leaves that region (then the bit drops and the safety leaf runs) — within τ5'."""
        bits = Bits(self.ctx.spec)
        omega = self.ctx.compiled.concrete(self.ctx.compiled.by_name(mb.name).omega)
        B0 = self.ctx.start_set()
        region = sp.Or(*[sp.And(bits.refined(omega, m), B0) for m in bits.assignments()])
        entry = sp.And(closure_superset(region, self.ctx.domain_box), B0)
        g = self.ctx.spec.guarantees
        assert g is not None
        # Proved by the leaf's contract when its B contains everywhere the leaf can be active: reaching
        # its success region G, or leaving B (so leaving where it is active), ends the turn.
        result = self._by_contract(mb.name, entry, entry, exits=True)
        if result is None:
            starts = self.ctx.sample(entry, self.ctx.samples, self.ctx.seed + 4)
            result = self._reach(starts, mb.controller, sp.Or(G, sp.Not(region)), g.horizon,
                                 "the model-based leaf's turn ends: it reaches G or leaves where it is active",
                                 entry=sp.And(region, B0))
        self._add("MB-turn", "model-based turn from anywhere it can take over ends within τ5' (reaches G or "
                        "hands over)", "Theorem 3 (its proof assumes entry from S1')", result)
        if result.verdict.passes:
            self.ctx.report.bounds["tau5_turn"] = result.extra["worst_time"]
            if "contract" not in result.method:  # a proved contract is in the leaf graph already
                self._activity(mb.name, "any entry", entry, region, G, ("MB-turn",), exits=True)

    def _activity(self, leaf: str, label: str, entry: Any, within: Any, target: Any, keys: tuple[str, ...],
                  exits: bool = False) -> None:
        """Register what the checks ``keys`` establish together, for the leaf graph, if they pass."""
        basis = tuple((k, self._results[k]) for k in keys if k in self._results)
        if len(basis) != len(keys) or not all(r.verdict.passes for _, r in basis):
            return
        tau = next((r.extra["worst_time"] for _, r in basis if "worst_time" in r.extra), None)
        if tau is None:
            return
        self._activities.append(Activity(leaf, label, entry, within, target, tau, basis, exits))

    def _best_decay_rate(self, V: Any, f: dict[sp.Symbol, Any], c: Any, D: Domain, eq: dict[sp.Symbol, Any],
                         proved: Result) -> Result:
        """A large decay rate the quadratic certificate proves (each try is a proof of its own; the
        reported rate is one that was proved). With the linearization's bracket, rates just below it
        are tried first, since the saturation rarely costs much near the equilibrium: one proof
        instead of a bisection's five, when the first holds. Without one, a short bisection."""
        from region_checker.quadratic import NotApplicable, sector_lyapunov

        bounds = D.float_bounds()
        good, bad = sp.Rational(1, 100), _linear_rate_bound(V, f, eq, D.symbols)

        def proves(rate: Any) -> bool:
            try:
                return bool(sector_lyapunov(V, f, c, rate, eq, bounds)["proved"])
            except (NotApplicable, TypeError, ValueError, ZeroDivisionError):
                return False

        if bad < 2:  # a bracket from the linearization, not the fallback
            for share in ("19/20", "4/5", "1/2"):
                rate = sp.Rational(int(bad * sp.Rational(share) * 1000), 1000)
                if rate > good and proves(rate):
                    good = rate
                    break
                bad = rate
        else:
            for _ in range(7):
                mid = sp.Rational(round(float(good + bad) / 2 * 1000), 1000)
                good, bad = (mid, bad) if proves(mid) else (good, mid)
        detail = f"{proved.detail}; the same certificate proves V̇ ≤ -{float(good):g} V"
        return dataclasses.replace(proved, detail=detail, extra={**proved.extra, "decay_rate": float(good)})

    @timed
    def _sampled_decrease(self, V: Any, f: dict[sp.Symbol, Any], c: Any, D: Domain, unknown: Result) -> Result:
        from region_checker.vector_field import lie_derivative

        g_expr = lie_derivative(V, f) + sp.Rational(1, 100) * V
        fn_g = float_function(D.symbols, g_expr)
        X = sample_region(V <= c, D, 100_000, self.ctx.seed + 5)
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


def _linear_rate_bound(V: Any, f: dict[sp.Symbol, Any], eq: dict[sp.Symbol, Any], symbols: Any) -> Any:
    """An upper bracket for the decay rate a quadratic V can prove: at the equilibrium V̇ ≈ xᵀ(AᵀP +
    PA)x, so no λ above the smallest eigenvalue of P^(-1/2) Q P^(-1/2), Q = −(AᵀP + PA), holds near
    it. Floats suffice: the bracket only steers the bisection, each try is its own proof. Falls back
    to 2 when the linearization is not at hand."""
    try:
        xs = [s for s in symbols if s in f]
        at = {s: eq.get(s, sp.Integer(0)) for s in symbols}
        A = np.array(sp.Matrix([f[s] for s in xs]).jacobian(xs).xreplace(at).evalf(), dtype=float)
        P = np.array(sp.hessian(V, xs).xreplace(at).evalf(), dtype=float) / 2
        Q = -(A.T @ P + P @ A)
        w, U = np.linalg.eigh(P)
        root_inv = U @ np.diag(1 / np.sqrt(w)) @ U.T
        rate = float(np.linalg.eigvalsh(root_inv @ Q @ root_inv).min())
    except (TypeError, ValueError, np.linalg.LinAlgError):
        return sp.Integer(2)
    if not np.isfinite(rate) or rate <= 0.01:
        return sp.Integer(2)
    return sp.Rational(int(rate * 1000) + 1, 1000)
