"""The paper's template: Assumption 1 (the tree Seq[safety, Fal[high-cost?, data-driven],
model-based]), Assumption 2 (the leaves' metadata regions) and Theorems 2 and 3.

These checks apply where the roles match, from ``guarantees.roles`` or recognised from the shape;
any other tree is not refuted for having another shape (see :mod:`btlang.check.tree_safety`).
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from btlang.check.context import CheckContext
from btlang.check.facts import ROLES, Roles, Stage, TemplateFacts
from btlang.check.report import assumed_unknown, structural
from btlang.lang.spec import Region, SwitchingRegion
from region_checker import Result, Verdict, disjoint, equal, is_empty, subset

__all__ = ["ROLES", "TemplateMetadata", "TemplateShape", "Theorems"]


class TemplateShape(Stage):
    """Assumption 1: the roles, from ``guarantees.roles`` or recognised from the tree's shape;
    None when the template does not apply (another shape and no roles claimed)."""

    def run(self) -> Roles | None:
        rep, spec = self.ctx.report, self.ctx.spec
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
        if not shape_ok and not given:
            # Another tree, with no roles claimed: the template is not false, it does not apply, and
            # it is no claim to report. Safety and convergence come from the general engine.
            rep.notes.append("the paper's template Seq[safety, Fal[high-cost?, data-driven], model-based] does "
                             "not apply to this tree: its Assumption 1–3 checks are skipped; safety and "
                             "convergence come from the tree-safety check and the leaf graph")
            return None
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
                "Assumption 1", structural("Assumption 1", ok, f"roles: {text}", why))
        nodes = {r: spec.node(name) for r, name in roles.items() if name}
        return Roles(nodes)


class TemplateMetadata(Stage):
    """Assumption 2: the leaves' metadata regions are the template's O, G and C."""

    def __init__(self, ctx: CheckContext, roles: Roles) -> None:
        super().__init__(ctx)
        self.roles = roles

    def run(self) -> bool:
        """Assumption 2's checks; False when the regions the template needs are not named."""
        rep, spec, D = self.ctx.report, self.ctx.spec, self.ctx.domain
        assert D is not None
        g = spec.guarantees
        assert g is not None
        O, G, C = self.ctx.region(g.unsafe), self.ctx.region(g.goal), self.ctx.region(g.high_cost)
        safety, cond = self.roles.leaf("safety"), self.roles.leaf("high_cost")
        dd, mb = self.roles.leaf("data_driven"), self.roles.leaf("model_based")
        assert safety and cond and dd and mb
        if O is None or G is None or C is None:
            missing = ", ".join(k for k, v in (("unsafe", O), ("goal", G), ("high_cost", C)) if v is None)
            rep.add("assumption2", "unsafe, goal and high-cost regions named", "Assumption 2",
                    assumed_unknown("Assumption 2", f"name guarantees.{missing}: Assumption 3 and the theorems "
                                    "are about them"))
            return False
        assert safety.failure is not None
        rep.add("F1=O", f"F{safety.id} = O (safety fails exactly in the unsafe region)", "Assumption 2",
                self._same(safety.failure, g.unsafe, O, "F1 = O"))
        rep.add("R3=0", f"R{cond.id} = ∅ (the high-cost leaf is a condition)", "Assumption 2",
                structural("R3 = ∅", cond.kind == "condition", "a condition never runs",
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
                    is_empty(leaf.failure.predicate, D, label, seed=self.ctx.seed))
        rep.add("C⊂Oc", "C ⊂ Oᶜ", "Assumption 2", disjoint(C, O, D, "C ∩ O = ∅", seed=self.ctx.seed))
        rep.add("G⊂Oc", "G ⊂ Oᶜ", "Assumption 2", disjoint(G, O, D, "G ∩ O = ∅", seed=self.ctx.seed))
        return True

    def _same(self, region: Region, name: str | None, target: Any, claim: str) -> Result:
        if region.name is not None and region.name == name:
            return Result(claim, Verdict.PROVED, "symbolic: the leaf names the region")
        assert self.ctx.domain is not None
        return equal(region.predicate, target, self.ctx.domain, claim, seed=self.ctx.seed)

class Theorems(Stage):
    """Theorem 2 (S1 = G ∪ B5) or Theorem 3 (a switching S1) on the template's regions."""

    def __init__(self, ctx: CheckContext, roles: Roles, assumption3: TemplateFacts) -> None:
        super().__init__(ctx)
        self.roles, self.assumption3 = roles, assumption3

    def run(self) -> None:
        rep, spec = self.ctx.report, self.ctx.spec
        g = spec.guarantees
        assert g is not None and self.ctx.domain is not None
        safety = self.roles.leaf("safety")
        assert safety is not None
        G = self.ctx.region(g.goal)
        if g.theorem == "switching":
            if not isinstance(safety.success, SwitchingRegion):
                rep.add("theorem3", "switching S1 (Theorem 3)", "Theorem 3",
                        structural("Theorem 3", False, "", "the safety leaf's success region does not switch"))
                return
            inner, outer = safety.success.inner.predicate, safety.success.outer.predicate
            if g.b5 is not None:
                rep.add("S1'⊂G∪B5", "S1' ⊂ G ∪ B5", "Theorem 3", subset(inner, sp.Or(G, g.b5), self.ctx.domain, seed=self.ctx.seed))
                rep.add("G∪B5⊂S1''", "G ∪ B5 ⊂ S1''", "Theorem 3", subset(sp.Or(G, g.b5), outer, self.ctx.domain, seed=self.ctx.seed))
            else:
                rep.add("G⊂S1''", "G ⊂ S1''", "Theorem 3", subset(G, outer, self.ctx.domain, "G ⊂ S1''", seed=self.ctx.seed))
                rep.add("S1'⊂S1''", "S1' ⊂ S1''", "Theorem 3", subset(inner, outer, self.ctx.domain, "S1' ⊂ S1''", seed=self.ctx.seed))
        else:
            if g.b5 is None:
                rep.add("theorem2", "S1 = G ∪ B5 (Theorem 2)", "Theorem 2", assumed_unknown("S1 = G ∪ B5", "give guarantees.b5"))
            else:
                assert isinstance(safety.success, Region)
                rep.add("theorem2", "S1 = G ∪ B5", "Theorem 2",
                        equal(safety.success.predicate, sp.Or(G, g.b5), self.ctx.domain, seed=self.ctx.seed))
        if self.assumption3.tau1 is not None:
            rep.bounds["tau1"] = self.assumption3.tau1
        # τ₀ is composed by the leaf graph from the activities that Assumption 3's checks establish
        # (safety from Oᶜ, model-based from S1' or B5, and its turn after the clock runs out).
