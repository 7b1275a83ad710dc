"""Leaf contracts: a finite-time-success (FTS) contract proved by a ranking certificate.

A contract ``fts(from = B, certificate = V, decrease = ε)`` on an action leaf i promises that
under its own controller, from every state of B, the state reaches the leaf's success region S_i
(the inner part S' of a switching region) within τ_i. It is proved from four claims:

1. B ∩ F_i = ∅ — from B the leaf never fails (B ⊆ R_i ∪ S_i);
2. B is positively invariant under the leaf's field f_i (the exterior-shell criterion);
3. V is C¹ near B ∖ S_i, and V̇ = ∇V · f_i ≤ −ε on B ∖ S_i;
4. V is bounded on B: inf_B V ≥ a and sup_B V ≤ b, by intervals over a box cover of B.

Then a solution from B stays in B (2); while it is outside S_i, V(x(t)) decreases at rate ≥ ε (3),
and V stays ≥ a (4), so it cannot stay outside S_i longer than (b − a)/ε: τ_i ≤ (b − a)/ε.
With ``rate = λ`` instead, (3) is V̇ ≤ −λV and (4) is 0 < c ≤ V on B ∖ S_i: V(x(t)) ≤ V(x(0))e^{−λt},
so τ_i ≤ ln(sup_B V / c)/λ.

An ``exits`` contract promises less: from B the leaf reaches S_i *or leaves B* within τ_i. Claim 2
is dropped; the argument is the same up to the first time the solution leaves B. It is the
activity bound of a leaf that the tree preempts outside B (the model-based leaf's turn, which ends
when it reaches G or leaves S1''), where B is not invariant under the leaf alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from btlang.check.activity import Activity
from btlang.check.context import CheckContext
from btlang.check.facts import ContractFacts
from btlang.check.report import assumed_unknown
from btlang.check.sampled import SampledStage
from btlang.check.sampled_contracts import tick_decrease, ticks_to_success
from btlang.check.sampled_safety import SampledTreeSafety, leaf_at_tick, period_bounds
from btlang.lang.spec import FtsSpec, SwitchingRegion, TreeNode
from btlang.regions.constraints import as_constraints, relaxed
from region_checker import Result, Verdict, disjoint, inherit, invariant, is_empty, nonempty, subset
from region_checker.evaluate import UnsupportedExpression, constant_interval, float_function, interval_value
from region_checker.regularity import periodic_in, singular_sets
from region_checker.search import cover, find_point
from region_checker.vector_field import lie_derivative


class Contracts(SampledStage):
    """Every leaf contract the spec states, proved or refuted on its own."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self._invariance: dict[str, Result] = {}  # each fts contract's B-invariance proof, by leaf
        self._sampled: set[str] = set()  # the leaves whose contract is proved for the sampled loop

    def run(self) -> ContractFacts:
        fts: dict[str, Result] = {}
        activities: list[Activity] = []
        if self.ctx.domain is None:
            return ContractFacts()
        for leaf in self.ctx.spec.leaves:
            if leaf.kind == "action" and leaf.fts is not None:
                result = self.prove(leaf, leaf.fts)
                tau, ticks = result.extra.get("tau"), result.extra.get("ticks")
                sampled = leaf.name in self._sampled
                # The whole promise, so that a refutation of any part of it is a violation of the title.
                at = " at a tick" if sampled else ""
                reach = (f"from B, never failing, reaches its success region or {'is outside' if sampled else 'leaves'} "
                         f"B{at}" if leaf.fts.exits else
                         f"from B, staying in B and never failing, reaches its success region{at}")
                title = (f"{leaf.name} {reach} within {ticks} ticks (τ = {tau:.4g} s)" if ticks is not None
                         else f"{leaf.name} {reach} within τ = {tau:.4g} s" if tau is not None
                         else f"{leaf.name} {reach} in finite time")
                how = ("ranking certificate, counted in ticks" if sampled else "ranking certificate"
                       if leaf.fts.certificate is not None else "no certificate: simulated")
                self.ctx.report.add(f"fts:{leaf.name}", title, f"FTS contract ({how}; docs/checks.md)", result,
                                    reading="sampled" if sampled else "any")
                fts[leaf.name] = result
                if tau is not None:
                    self.ctx.report.bounds[f"tau_{leaf.name}"] = tau
                if leaf.fts.safe:
                    self._safe(leaf, leaf.fts, result)
                if result.verdict in (Verdict.PROVED, Verdict.TESTED):
                    B = leaf.fts.start.predicate
                    # Entered from B; the turn stays in the set the proof covers, B's closure {b ≥ 0}.
                    activities.append(Activity(leaf.name, "fts contract", entry=B, within=relaxed(B),
                                               target=self._target(leaf), tau=result.extra["tau"],
                                               basis=((f"fts:{leaf.name}", result),), exits=leaf.fts.exits,
                                               loop="sampled" if sampled else "continuous-time"))
        return ContractFacts(fts, tuple(activities))

    def _safe(self, leaf: TreeNode, c: FtsSpec, fts: Result) -> None:
        """The paper's *safe* (B ⊆ Oᶜ, B invariant) and *safeguarding* (also FTS, and S ⊆ B)."""
        g = self.ctx.spec.guarantees
        assert self.ctx.domain is not None
        word = "safeguarding" if c.safeguarding else "safe"
        claim = f"{leaf.name} {word} w.r.t. O"
        title = (f"{leaf.name} is safeguarding: FTS from B, B ∩ O = ∅, its success region inside B" if c.safeguarding
                 else f"{leaf.name} is safe: B ∩ O = ∅ and B invariant under it")
        key, reference = f"{word}:{leaf.name}", f"{word} leaf (docs/checks.md)"
        if g is None or g.unsafe is None:
            self.ctx.report.add(key, title, reference, assumed_unknown(claim, "name the unsafe region: guarantees.unsafe"),
                            safety=True)
            return
        B = c.start.predicate
        O = self.ctx.region(g.unsafe)
        # Invariance is proved for B's closure {b ≥ 0}: that is the set that must miss O (the state
        # can reach ∂B ∖ B). A state of the closure in O, outside B, refutes nothing.
        closed = relaxed(B)
        apart = _on_closure(disjoint(B, O, self.ctx.domain, "B ∩ O = ∅", seed=self.ctx.seed), B, closed,
                            lambda: disjoint(closed, O, self.ctx.domain, "cl(B) ∩ O = ∅", seed=self.ctx.seed),
                            consequence="the state may reach O on B's boundary")
        if apart.verdict is Verdict.PROVED:
            apart = self.ctx.scoped(apart, [closed, O], closed)
        parts = [("B ∩ O = ∅", apart)]
        if c.safeguarding:
            success = leaf.success
            regions = [success.inner, success.outer] if isinstance(success, SwitchingRegion) else [success]
            for part in regions:
                parts.append((f"{part.name or 'S'} ⊆ B", subset(part.predicate, B, self.ctx.domain,  # type: ignore[union-attr]
                                                               seed=self.ctx.seed)))
        # Safe: B invariant under the leaf (from the fts proof); safeguarding: the whole fts contract.
        if c.safeguarding:
            parts.append(("FTS", fts))
        else:
            invariance = self._invariance.get(leaf.name)
            if invariance is None:
                # Only the invariance step of the fts proof shows B invariant: a contract that may
                # exit B, or whose proof stopped before that step, shows nothing about it.
                invariance = assumed_unknown("B invariant", "B is not proved invariant under the leaf"
                                             + (" (its contract exits B)" if c.exits else ""))
            parts.append(("B invariant", invariance))
        failed = next(((n, r) for n, r in parts if r.verdict is Verdict.REFUTED), None)
        if failed is not None:
            n, r = failed
            result = Result(claim, Verdict.REFUTED, f"{n}: {r.method}", detail=r.detail,
                            counterexample=r.counterexample or r.witness)
        elif all(r.verdict is Verdict.PROVED for _, r in parts):
            result = inherit(Result(claim, Verdict.PROVED, ", ".join(n for n, _ in parts) + " (proved)"),
                             *(r for _, r in parts))
        else:
            n, r = next((n, r) for n, r in parts if r.verdict is not Verdict.PROVED)
            result = Result(claim, Verdict.UNKNOWN, f"{n}: {r.method}", detail=r.detail or r.evidence())
        self.ctx.report.add(key, title, reference, result, safety=True,
                            reading="sampled" if leaf.name in self._sampled else "any")

    @staticmethod
    def _target(leaf: TreeNode) -> Any:
        success = leaf.success
        return success.inner.predicate if isinstance(success, SwitchingRegion) else success.predicate  # type: ignore[union-attr]

    def prove(self, leaf: TreeNode, c: FtsSpec) -> Result:
        """The contract ``c`` on ``leaf``, proved, refuted or left unknown (also what ``certify``
        runs on each candidate certificate, so that what it reports is what ``check`` proves)."""
        result = self._fts_unscoped(leaf, c)
        if result.verdict.passes:
            # Every claim of the proof is over the domain: a coordinate the contract's set does not
            # keep inside it, and that the proof reads, is an assumption; so are the invariance's.
            B = c.start.predicate
            f = self.ctx.field_under(leaf.controller, with_cost=True)
            V = c.certificate
            reads = [relaxed(B), self._target(leaf), leaf.failure.predicate if leaf.failure is not None else sp.false]
            if V is not None:
                reads += [V, lie_derivative(V, f)]
            if leaf.name in self._sampled and V is not None:  # the drift bound reads the open-loop field
                dynamics = {st.symbol: self.ctx.spec.dynamics[n] for n, st in self.ctx.spec.states.items()}
                reads += [lie_derivative(V, dynamics), *dynamics.values()]
            # An exits contract ends when the state leaves B: B bounds it for as long as the claim runs.
            result = self.ctx.scoped(result, reads, relaxed(B), kept_by="B keeps it inside while the contract runs"
                                 if c.exits else "the proved invariant set keeps it inside")
            invariance = self._invariance.get(leaf.name)
            if invariance is not None and not c.exits:
                inherit(result, invariance)
        return result

    def _fts_unscoped(self, leaf: TreeNode, c: FtsSpec) -> Result:
        D = self.ctx.domain
        assert D is not None
        claim = f"FTS of {leaf.name}"
        f = self.ctx.field_under(leaf.controller, with_cost=True)
        if not f:
            return assumed_unknown(claim, "the controller has no closed form to differentiate (a learned leaf)")
        B = c.start.predicate
        S = self._target(leaf)
        F = leaf.failure.predicate if leaf.failure is not None else sp.false
        steps: list[tuple[str, Result]] = []
        # In a spec with a period, a decrease certificate is proved for the loop that runs.
        sampled = self.ctx.spec.period is not None and c.certificate is not None and c.decrease is not None
        if sampled:
            self._sampled.add(leaf.name)
        else:
            self._sampled.discard(leaf.name)
        if nonempty(B, D, "B ≠ ∅", seed=self.ctx.seed, max_boxes=20_000, deadline=5.0).verdict is Verdict.REFUTED:
            # Starts are states within the declared bounds: from none, the contract promises nothing.
            return assumed_unknown(claim, "B has no state within the declared bounds of the states: the contract "
                                          "would hold vacuously")
        # The invariance proof covers B's closure {b ≥ 0} (strict inequalities relaxed), and a
        # solution from B may reach its boundary: every other claim is proved on that closure too.
        h = as_constraints(sp.to_nnf(B))
        closed = relaxed(B)
        steps.append(("B ∩ F = ∅", _on_closure(disjoint(B, F, D, "B ∩ F = ∅", seed=self.ctx.seed), B, closed,
                                               lambda: disjoint(closed, F, D, "cl(B) ∩ F = ∅", seed=self.ctx.seed))))
        if c.exits:
            pass  # reach S or leave B: nothing to prove about staying in B
        elif h is None:
            steps.append(("B invariant", assumed_unknown("B invariant", "B is not a conjunction of inequalities")))
        elif sampled:
            steps.append(("B invariant", SampledTreeSafety(self.ctx).invariance(
                B, [leaf_at_tick(self.ctx, leaf)], "B invariant under the leaf ticked every "
                f"{self.ctx.spec.period:g} s", "B")))
            self._invariance[leaf.name] = steps[-1][1]  # the safe promise rests on it too
        else:
            steps.append(("B invariant", invariant(h, f, D, "B invariant under the leaf", seed=self.ctx.seed,
                                                   max_boxes=200_000)))
            self._invariance[leaf.name] = steps[-1][1]  # the safe promise rests on it too
        V, eps, lam = c.certificate, c.decrease, c.rate
        if V is None:  # no certificate: the reach claim is simulated, and says so
            return self._tested_fts(leaf, claim, B, S, steps)
        refuted = _first_refuted(claim, steps)
        if refuted is not None:  # the certificate cannot save a contract whose B fails or leaks
            return refuted
        B = closed
        singular = singular_sets(V)
        outside = sp.And(B, sp.Not(S))
        wrapped = [st.name for st in self.ctx.spec.states.values()
                   if st.angle and st.symbol in V.free_symbols and not periodic_in(V, st.symbol)]
        if wrapped:
            # V(x(t)) is continuous along a solution only if V is: on an angle that wraps, V must
            # be 2π-periodic in it, or it jumps where the angle wraps and its decrease proves nothing.
            steps.append(("V periodic", assumed_unknown("V periodic", f"V is not 2π-periodic in the angle "
                                                        f"{', '.join(wrapped)}: it jumps where the angle wraps")))
        elif singular is None or any(find_point(sp.And(outside, s), D, max_boxes=50_000, deadline=10.0,
                                                falsify_samples=0).status != "empty" for s in singular):
            steps.append(("V C¹", assumed_unknown("V C¹", "V is not proved C¹ on the closure of B outside the "
                                                  "success region")))
        else:
            Vdot = lie_derivative(V, f)
            if lam is not None:
                steps.append(("V̇ ≤ −λV on B ∖ S", is_empty(sp.And(outside, Vdot + lam * V > 0), D,
                                                             "V̇ ≤ −λV on B ∖ S", seed=self.ctx.seed, max_boxes=200_000)))
            else:
                assert eps is not None
                steps.append(("V̇ ≤ −ε on B ∖ S", is_empty(sp.And(outside, Vdot > -eps), D, "V̇ ≤ −ε on B ∖ S",
                                                            seed=self.ctx.seed, max_boxes=200_000)))
                if sampled:
                    steps.append(("δ per tick", tick_decrease(self.ctx, V, eps, B, outside,
                                                                period_bounds(self.ctx.spec)[0],
                                                                held=leaf_at_tick(self.ctx, leaf)[4])))
        refuted = _first_refuted(claim, steps)
        if refuted is not None:
            if refuted.method.startswith(CERTIFICATE_PREMISES):
                # V fails as a certificate there: that refutes the proof, not the leaf's reaching S
                # (the state may well get there). The verified state is evidence, not a violation.
                return Result(claim, Verdict.UNKNOWN, refuted.method, counterexample=refuted.counterexample,
                              detail=f"the certificate's premise {refuted.method.split(':')[0]} is refuted at the "
                                     "state below (verified exactly), so V proves nothing; whether the leaf "
                                     "reaches S is not decided" + (f" ({refuted.detail})" if refuted.detail else ""))
            return refuted
        undecided = next(((n, r) for n, r in steps if r.verdict is not Verdict.PROVED), None)
        if undecided is not None:
            name, result = undecided
            return Result(claim, Verdict.UNKNOWN, f"{name}: {result.method}", detail=result.detail or result.evidence())
        invariance = steps[1][1] if not c.exits else None
        caveat = (f"; B invariant: {invariance.detail.split('; ')[-1]}" if invariance is not None and invariance.detail
                  else "; reaches S or leaves B (exits)" if c.exits else "")
        if is_empty(outside, D, seed=self.ctx.seed, max_boxes=2_000, deadline=1.0).verdict is Verdict.PROVED:
            return Result(claim, Verdict.PROVED, "B ⊆ S: B ∩ F = ∅" + ("" if c.exits else ", B invariant"),
                          extra={"tau": 0.0},
                          detail=f"τ = 0: every state of B is in S already{caveat}")
        if lam is not None:
            bound = self._log_time_bound(B, outside, V, lam, S)
            if bound is None:
                return assumed_unknown(claim, "no positive lower bound of V on B ∖ S, or no upper bound on B, "
                                       "by intervals")
            log_tau, low, high = bound
            return Result(claim, Verdict.PROVED, "exponential ranking certificate: B ∩ F = ∅, "
                          + ("" if c.exits else "B invariant, ") + "V̇ ≤ −λV on B ∖ S, 0 < c ≤ V on B ∖ S",
                          extra={"tau": log_tau},
                          detail=f"τ ≤ ln(sup_B V / c)/λ = ln({high:.4g}/{low:.4g})/λ = {log_tau:.4g} s{caveat}")
        if sampled:
            return self._in_ticks(claim, B, V, steps[-1][1], c.exits, caveat)
        tau = self._time_bound(B, V, eps)
        if tau is None:
            return assumed_unknown(claim, "V is not bounded on B by intervals")
        return Result(claim, Verdict.PROVED, "ranking certificate: B ∩ F = ∅, " + ("" if c.exits else "B invariant, ")
                      + "V̇ ≤ −ε on B ∖ S, V bounded on B", detail=f"τ ≤ (sup_B V − inf_B V)/ε = {tau:.4g} s{caveat}",
                      extra={"tau": tau})

    def _in_ticks(self, claim: str, B: Any, V: Any, drift: Result, exits: bool, caveat: str) -> Result:
        """The sampled contract's bound: N = ⌊(sup_B V − inf_B V)/δ⌋ + 1 ticks."""
        spread = self._spread(B, V)
        if spread is None:
            return assumed_unknown(claim, "V is not bounded on B by intervals")
        ticks = ticks_to_success(spread, drift.extra["delta"])
        h = self.ctx.spec.period_exact if self.ctx.spec.period_exact is not None else sp.Rational(self.ctx.spec.period)
        tau = float(ticks * h)
        tau = tau if sp.Rational(tau) >= ticks * h else float(np.nextafter(tau, np.inf))
        return Result(claim, Verdict.PROVED, "ranking certificate counted in ticks: B ∩ F = ∅, "
                      + ("" if exits else "B invariant under the sampled leaf, ")
                      + "V̇ ≤ −ε on B ∖ S at the ticks, one tick's drift, V bounded on B",
                      detail=f"N = ⌊(sup_B V − inf_B V)/δ⌋ + 1 = {ticks} ticks, τ ≤ {tau:.4g} s; {drift.detail}{caveat}",
                      extra={"tau": tau, "ticks": ticks})

    def _log_time_bound(self, B: Any, outside: Any, V: Any, lam: Any, S: Any = None) -> tuple[float, float, float] | None:
        """ln(b / c)/λ, rounded up, with b ≥ sup_B V (intervals on a box cover of B) and c > 0 proved
        ≤ V on B ∖ S (an emptiness claim, for c a little below the smallest sampled value): while
        outside S, V(t) ≤ V(0)e^{−λt}, and a state of B with V < c is in S."""
        assert self.ctx.domain is not None
        try:
            lo, hi = cover(B, self.ctx.domain)
            _, vhi = interval_value(V, self.ctx.domain.symbols, lo, hi)
            lam_lo = constant_interval(lam)[0]
        except UnsupportedExpression:
            return None
        top = float(np.max(vhi)) if len(vhi) else 0.0
        X = self.ctx.sample(outside, 4096, self.ctx.seed + 11)
        if S is not None:  # the infimum sits just outside S: states of a shell around S's cover
            X = np.vstack([X, self._shell_samples(S, outside, 4096)]) if len(X) else X
        if len(X) == 0:
            return None
        with np.errstate(all="ignore"):
            values = np.broadcast_to(np.asarray(float_function(self.ctx.domain.symbols, V)(*X.T), dtype=float), (len(X),))
        smallest = float(np.nanmin(values)) if np.isfinite(values).any() else 0.0
        if not (smallest > 0 and np.isfinite(top) and lam_lo > 0):
            return None
        # The infimum sits on S's boundary, which samples rarely come close to; the bound grows only
        # with ln(1/share), so small shares cost little.
        for share in (0.9, 0.5, 0.25, 0.1, 0.01, 0.001):
            c = sp.Rational(f"{smallest * share:.3g}")
            if c > 0 and is_empty(sp.And(outside, V < c), self.ctx.domain, seed=self.ctx.seed, max_boxes=50_000,
                                  deadline=10.0).verdict is Verdict.PROVED:
                c_low = constant_interval(c)[0]
                ratio = np.nextafter(top / c_low, np.inf)
                tau = float(np.nextafter(np.nextafter(np.log(ratio), np.inf) / lam_lo, np.inf)) if ratio > 1 else 0.0
                return tau, c_low, top
        return None

    def _shell_samples(self, S: Any, outside: Any, n: int) -> np.ndarray:
        """States of ``outside`` in S's box cover widened by a quarter of each box's width: where
        a certificate centred in S takes its smallest values outside S (a guess for c only)."""
        from btlang.regions.dispatch import vectorize_predicate

        assert self.ctx.domain is not None
        try:
            lo, hi = cover(S, self.ctx.domain, max_boxes=256)
        except UnsupportedExpression:
            return np.zeros((0, len(self.ctx.domain.symbols)))
        if len(lo) == 0:
            return np.zeros((0, len(self.ctx.domain.symbols)))
        dlo, dhi = self.ctx.domain.float_box
        pad = (hi - lo) / 4 + 1e-9 * np.maximum(np.abs(lo), 1.0)
        lo, hi = np.maximum(lo - pad, dlo), np.minimum(hi + pad, dhi)
        rng = np.random.default_rng(self.ctx.seed + 12)
        k = rng.integers(0, len(lo), n)
        X = lo[k] + rng.random((n, lo.shape[1])) * (hi[k] - lo[k])
        with np.errstate(all="ignore"):
            keep = np.broadcast_to(np.asarray(vectorize_predicate(list(self.ctx.domain.symbols), outside)(*X.T),
                                              dtype=bool), (n,))
        return X[keep]

    def _tested_fts(self, leaf: TreeNode, claim: str, B: Any, S: Any, steps: list[tuple[str, Result]]) -> Result:
        """B ∩ F = ∅ and B invariant as proved (or not); reaching S from B within τ by simulating
        sampled starts of B under the leaf's field, staying in B: tested, τ the worst time."""
        refuted = _first_refuted(claim, steps)
        if refuted is not None:
            return refuted
        g = self.ctx.spec.guarantees
        horizon = g.horizon if g is not None else 150.0
        starts = self.ctx.sample(B, self.ctx.samples, self.ctx.seed + 7)
        if leaf.fts is not None and leaf.fts.exits:
            reach = self._reach(starts, leaf.controller, sp.Or(S, sp.Not(B)), horizon,
                                f"{leaf.name} reaches S or leaves B", entry=B)
        else:
            reach = self._reach(starts, leaf.controller, S, horizon, f"{leaf.name} reaches S from B staying in B",
                                stay_in=B, entry=B)
        if reach.verdict is not Verdict.TESTED:
            return Result(claim, reach.verdict, f"simulation: {reach.method}", detail=reach.detail,
                          counterexample=reach.counterexample)
        undecided = next(((n, r) for n, r in steps if r.verdict is not Verdict.PROVED), None)
        proved = "; ".join(f"{n}: {r.verdict.value}" for n, r in steps)
        return Result(claim, Verdict.TESTED if undecided is None or undecided[1].verdict.passes else Verdict.UNKNOWN,
                      "no certificate: simulation of sampled starts of B (RK4, dt = 0.01 s)",
                      detail=f"{proved}; {reach.detail}", samples=reach.samples,
                      extra={"tau": reach.extra["worst_time"]})

    def _time_bound(self, B: Any, V: Any, eps: Any) -> float | None:
        """(sup_B V − inf_B V)/ε, rounded up, from intervals on a box cover of B ∩ D."""
        spread = self._spread(B, V)
        try:
            eps_lo = constant_interval(eps)[0]
        except UnsupportedExpression:
            return None
        if spread is None or eps_lo <= 0:
            return None
        return float(np.nextafter(spread / eps_lo, np.inf))

    def _spread(self, B: Any, V: Any) -> float | None:
        """sup_B V − inf_B V, rounded up, from intervals on a box cover of B ∩ D (None when
        intervals do not bound V)."""
        assert self.ctx.domain is not None
        lo, hi = cover(B, self.ctx.domain)
        if len(lo) == 0:
            return 0.0
        try:
            vlo, vhi = interval_value(V, self.ctx.domain.symbols, lo, hi)
        except UnsupportedExpression:
            return None
        spread = float(np.max(vhi)) - float(np.min(vlo))
        return float(np.nextafter(spread, np.inf)) if np.isfinite(spread) else None


# The steps that are about the certificate V rather than the leaf: refuting one refutes the proof.
CERTIFICATE_PREMISES = ("V̇ ≤ −ε on B ∖ S", "V̇ ≤ −λV on B ∖ S", "δ per tick")


def _first_refuted(claim: str, steps: list[tuple[str, Result]]) -> Result | None:
    """The contract refuted by its first refuted step, with that step's verified state."""
    for name, result in steps:
        if result.verdict is Verdict.REFUTED:
            return Result(claim, Verdict.REFUTED, f"{name}: {result.method}", detail=result.detail,
                          counterexample=result.counterexample or result.witness, boxes=result.boxes)
    return None


def _on_closure(on_B: Result, B: Any, closed: Any, on_closed: Any,
                consequence: str = "a solution from B can reach it") -> Result:
    """A claim proved on B, re-proved on B's closure when the two differ (a solution from B can
    reach ∂B ∖ B); a failure only on the closure is unknown, never a refutation of the claim on B."""
    if on_B.verdict is not Verdict.PROVED or closed == B:
        return on_B
    result = on_closed()
    if result.verdict is Verdict.PROVED:
        return result
    return Result(on_B.claim, Verdict.UNKNOWN, result.method, witness=result.counterexample,
                  detail=f"{on_B.claim} holds, but it is not proved on B's closure, which the invariance proof "
                         f"covers: {consequence}")
