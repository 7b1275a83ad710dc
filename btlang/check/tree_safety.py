"""Safety of any tree: the safe set Oᶜ is positively invariant under the tree's switched system.

The closed loop is ẋ = f(x, u_a(x, m)), with a the active leaf for the state x and the switching
bits m. Oᶜ = {h_j ≥ 0} is invariant when, for every constraint h_j on its exterior shell
{−δ ≤ h_j < 0}, ḣ_j = ∇h_j · f_i ≥ 0 for **every leaf i that can be active there**
(region_checker's exterior-shell criterion with one obligation per leaf). A leaf whose
operating region cannot reach the shell needs nothing: that is how a tree keeps a learned leaf,
which promises nothing, from ever steering the state out of the safe set.

Where a leaf can be active: its concrete operating region Ω_i, united over every value of the
switching bits (each reachable bit value is covered). For solutions that slide along a switching
surface (Filippov), the field is a convex combination of the neighbouring leaves' fields; the
obligation is linear in f, so it is proved over the closure of Ω_i, which contains the surface,
whenever the region's relations are continuous (then cl{a < b} ⊆ {a ≤ b}). With a jump in a
region's definition (sign, Piecewise, an angle wrap) the obligation is proved over Ω_i itself,
which covers Carathéodory solutions, and the evidence says so.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from btlang.check.closure import closure_superset, has_jump
from btlang.check.context import MAX_BITS, MAX_CHECK_REGION_NODES
from btlang.check.facts import SafetyFacts, Stage
from btlang.check.report import assumed_unknown
from btlang.regions.constraints import as_constraints, relaxed
from region_checker import Result, Verdict, disjoint, inherit
from region_checker.invariance import Mode, invariant, shell_hull
from region_checker.scope import domain_scope, widen

class TreeSafety(Stage):
    """Oᶜ (or B₀) invariant under the whole tree, for any tree that names its unsafe region."""

    def run(self) -> SafetyFacts:
        g = self.ctx.spec.guarantees
        if g is None or g.unsafe is None or self.ctx.domain is None:
            return SafetyFacts(None)
        rep = self.ctx.report
        O = self.ctx.region(g.unsafe)
        B0 = self.ctx.start_set()
        reference = "safe tree (DDS invariance; docs/checks.md)"
        h = as_constraints(sp.to_nnf(B0))
        # What is proved invariant is {h ≥ 0}: B₀ with strict inequalities relaxed. Every claim
        # below is scoped by it: a coordinate it does not keep inside the domain is an assumption.
        closed = relaxed(B0)
        bounded: dict[sp.Symbol, bool] = {}
        if g.start is not None:
            apart = disjoint(B0, O, self.ctx.domain, "B₀ ∩ O = ∅", seed=self.ctx.seed)
            if apart.verdict is Verdict.PROVED:
                apart = self.ctx.scoped(apart, [B0, O], closed, kept_by="B₀ itself bounds it")
            rep.add("B0⊂Oc", "the start set B₀ (guarantees.from) lies in Oᶜ", reference, apart, safety=True)
            title = "B₀ positively invariant under the tree (every leaf that can be active at its boundary)"
        else:
            title = "Oᶜ positively invariant under the tree (every leaf that can be active at its boundary)"
        if h is None:
            return SafetyFacts(rep.add("tree-safety", title, reference, assumed_unknown(
                "tree safety", "B₀ is not a conjunction of inequalities"), safety=True))
        modes, notes = self._modes()
        if modes is None:
            return SafetyFacts(rep.add("tree-safety", title, reference, assumed_unknown("tree safety", notes[0]),
                                       safety=True))
        # The shell lies outside {h ≥ 0} ⊇ B₀: a leaf never active outside B₀ needs nothing there.
        # "Never active" must hold beyond the domain too, so it is proved for the region widened
        # in every coordinate that the invariant set does not keep inside the domain.
        outside = sp.Not(B0)
        kept, inside, removed = [], [], []
        # Which coordinates stay inside the domain on the shell: {h ≥ -δ} decides, not B₀ (whose own
        # invariance is what is being proved).
        hull, hull_bounded = shell_hull(h), {}
        for m in modes:
            assumed, _ = domain_scope([m.region, outside], hull, self.ctx.domain, self.ctx.seed, hull_bounded)
            loose = [_coordinate(a, self.ctx.domain) for a in assumed]
            region = widen(m.region, loose)
            if disjoint(region, widen(outside, loose), self.ctx.domain, seed=self.ctx.seed, max_boxes=20_000,
                        deadline=5.0).verdict is Verdict.PROVED:
                inside.append(m.name)
                removed.append(region)
            else:
                kept.append(m)
        if inside:
            where = "O" if g.start is None else "B₀ᶜ"
            notes.insert(0, f"{', '.join(inside)} never active in {where} (proved), so never at its boundary")
        modes = kept
        # First the stronger claim, each obligation on the whole shell (smaller predicates, often
        # enough: one leaf guards the boundary); only if it is undecided, where each leaf can be
        # active. A refutation needs its leaf certainly active either way.
        claim = "B₀ invariant under the tree"
        on_shell = [Mode(m.name, m.field, sp.true, m.active) for m in modes]
        reads = tuple(removed)
        result = invariant(h, None, self.ctx.domain, claim=claim, seed=self.ctx.seed, modes=on_shell, max_boxes=200_000,
                           reads=reads)
        if result.verdict is Verdict.UNKNOWN:
            on_shell = modes
            result = invariant(h, None, self.ctx.domain, claim=claim, seed=self.ctx.seed, modes=modes, max_boxes=200_000,
                               reads=reads)
        if result.verdict is Verdict.PROVED and result.assumptions:
            # Proved while some coordinates stay in the domain: with the inputs at the corners of
            # their caps the shell conditions may not read those coordinates at all (the
            # pendulum's ω, which only the uncapped part of the safety law reads).
            result = self.ctx.corner_proof(h, on_shell, claim, reads) or result
        if result.verdict is Verdict.PROVED:
            # {h ≥ 0} relaxes strict inequalities of B₀: it must still miss O, or the state may
            # reach O where O is closed.
            strict = any(isinstance(n, sp.StrictLessThan | sp.StrictGreaterThan)
                         for n in sp.preorder_traversal(sp.to_nnf(B0)))
            if strict:
                apart = disjoint(closed, O, self.ctx.domain, seed=self.ctx.seed)
                if apart.verdict is not Verdict.PROVED:
                    result = Result(result.claim, Verdict.UNKNOWN, result.method,
                                    detail=f"{{h >= 0}} is proved invariant, but it is not proved to miss O (O is "
                                           f"closed where it meets the boundary of B₀); {result.detail}")
                else:
                    inherit(result, self.ctx.scoped(apart, [closed, O], closed, bounded))
            if notes and result.verdict is Verdict.PROVED:
                result.detail = f"{result.detail}; {'; '.join(notes)}"
        return SafetyFacts(rep.add("tree-safety", title, reference, result, safety=True))

    def _modes(self) -> tuple[list[Mode] | None, list[str]]:
        modes: list[Mode] = []
        notes: list[str] = []
        for leaf in self.ctx.compiled.partition:
            node = leaf.node
            regions = self.ctx.operating_region(leaf)
            if regions is None:
                return None, [f"{node.name}: more than {MAX_BITS} switching bits"]
            possible, surely = regions
            size = self.ctx.region_too_large(leaf)
            if size is not None:
                notes.append(f"{node.name}'s operating region has {size:,} nodes written out (more than "
                             f"{MAX_CHECK_REGION_NODES}): taken as possibly active anywhere")
            if has_jump(possible):
                region = possible
                notes.append(f"{node.name}'s region has a jump: proved for Carathéodory solutions")
            else:
                region = closure_superset(possible)
            field = self.ctx.field_under(node.controller, with_cost=True) if node.kind == "action" else None
            modes.append(Mode(node.name, field or None, region, surely))
        return modes, notes



def _coordinate(assumption: Any, domain: Any) -> sp.Symbol:
    """The coordinate a domain assumption names."""
    name = assumption.key.split(":")[1]
    return next(s for s in domain.symbols if s.name == name)
