"""Well-formedness (Def. 1 and the operating-regions theorem): S_i ∩ F_i = ∅ for every action,
every named region non-empty, and the operating regions a partition of the state space."""

from __future__ import annotations

import numpy as np
import sympy as sp

from btlang.check.facts import Stage
from btlang.check.report import assumed_unknown, timed
from btlang.lang.spec import Region, SwitchingRegion
from region_checker import Result, Verdict, disjoint, nonempty


class WellFormedness(Stage):
    """Def. 1 for every action, every named region non-empty, the operating regions a partition."""

    def run(self) -> None:
        rep, spec = self.ctx.report, self.ctx.spec
        if self.ctx.domain is None:
            missing = [n for n, b in spec.domain.items() if b is None]
            rep.add("domain", "bounded domain for the checks", "—",
                    assumed_unknown("domain", f"states without bounds: {', '.join(missing)}; give them "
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
                        "Def. 1", disjoint(part.predicate, leaf.failure.predicate, self.ctx.domain,
                                           f"S ∩ F = ∅ for {leaf.name}", seed=self.ctx.seed))
        for name, pred in spec.regions.items():
            rep.add(f"nonempty:{name}", f"region {name} is non-empty", "—",
                    nonempty(pred, self.ctx.domain, f"{name} ≠ ∅", seed=self.ctx.seed))
        rep.add("partition", "operating regions partition the state space", "Thm. (operating regions)",
                self._partition())

    @timed
    def _partition(self) -> Result:
        """Leaf Ω's pairwise disjoint and covering, as boolean formulas over the atoms (exact)."""
        leaves = self.ctx.compiled.partition
        omegas = [r.omega for r in leaves]
        atoms = sorted(self.ctx.compiled.abstract_atoms_in(omegas), key=str)
        if len(atoms) > 16:
            return assumed_unknown("partition", f"{len(atoms)} atoms: too many for the exact truth table")
        rows = np.arange(2 ** len(atoms))
        cols = {a: ((rows >> k) & 1).astype(bool) for k, a in enumerate(atoms)}
        masks = np.stack(self.ctx.compiled.evaluate(omegas, cols, len(rows)))
        counts = masks.sum(axis=0)
        if np.all(counts == 1):
            # Every assignment, with no precondition: success is tested before failure (F = Q ∖ S),
            # so a leaf's metadata is a partition even where its two predicates overlap.
            return Result("Ω partition", Verdict.PROVED, "exact truth table over the abstract atoms",
                          detail=f"{len(leaves)} leaves, {len(atoms)} atoms, every assignment")
        bad = int(np.flatnonzero(counts != 1)[0])
        assignment = {str(a): bool(cols[a][bad]) for a in atoms}
        return Result("Ω partition", Verdict.REFUTED, "exact truth table", counterexample=assignment,
                      detail="an assignment of the atoms in no or several operating regions")
