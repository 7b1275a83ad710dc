"""Well-formedness (Def. 1 and the operating-regions theorem): S_i ∩ F_i = ∅ for every action,
every named region non-empty, and the operating regions a partition of the state space."""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from btlang.check.facts import Stage
from btlang.check.report import assumed_unknown, timed
from btlang.lang.spec import Region, SwitchingRegion
from region_checker import Result, Verdict, disjoint, nonempty
from region_checker.regularity import periodic_in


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
        # Starts are states within the declared bounds: a start set that has none there makes every
        # claim about it vacuous (x >= 5 with x in [-1, 1]), the default one, Oᶜ, too (O = x > -5).
        start = _start_set(spec)
        if start is not None:
            title, short, predicate = start
            rep.add("nonempty:B0", f"the start set {title} has a state within the declared bounds", "—",
                    nonempty(predicate, self.ctx.domain, f"{short} ≠ ∅", seed=self.ctx.seed))
        rep.add("partition", "operating regions partition the state space", "Thm. (operating regions)",
                self._partition())
        angles = [st for st in spec.states.values() if st.angle]
        if angles:
            rep.add("angles-periodic", "angle states are read only through 2π-periodic expressions", "—",
                    self._angles_periodic(angles))

    def _angles_periodic(self, angles: list[Any]) -> Result:
        """An angle is one point of the circle: every expression of the spec that reads it must be
        2π-periodic in it. Then the checks, which take an angle in [−π, π], and the simulator,
        which does not wrap it, are about the same loop."""
        spec = self.ctx.spec
        claim = "angles read periodically"
        for text, e in _angle_readers(spec):
            for st in angles:
                if st.symbol in getattr(e, "free_symbols", set()) and not periodic_in(e, st.symbol):
                    return assumed_unknown(claim, f"{text} ({sp.sstr(e)[:80]}) is not proved 2π-periodic in the angle "
                                                  f"{st.name}: write it through sin, cos or wrap({st.name}), or drop "
                                                  "`angle`")
        return Result(claim, Verdict.PROVED, "structural: the angles appear only inside sin, cos and wrap "
                      "(or an identity e(θ + 2π) = e(θ))", detail=", ".join(st.name for st in angles))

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


def _start_set(spec: Any) -> tuple[str, str, Any] | None:
    """(how the report names the start set, its short name, its predicate), when it needs its own
    non-emptiness check: a start set that names a region has that region's check."""
    g = spec.guarantees
    if g is None:
        return None
    if g.start is not None:
        return None if g.start in spec.regions.values() else ("B₀ (guarantees.from)", "B₀", g.start)
    if g.unsafe in spec.regions:
        return "B₀ = Oᶜ", "Oᶜ", sp.Not(spec.regions[g.unsafe])
    return None


def _angle_readers(spec: Any) -> list[tuple[str, Any]]:
    """Every expression of the resolved spec that the checks or the simulator evaluate."""
    out: list[tuple[str, Any]] = [(f"the dynamics of {n}", e) for n, e in spec.dynamics.items()]
    out += [(f"region {n}", e) for n, e in spec.regions.items()]
    for leaf in spec.leaves:
        success = leaf.success
        parts = [success.inner, success.outer] if isinstance(success, SwitchingRegion) else [success]
        out += [(f"the success region of {leaf.name}", part.predicate) for part in parts if part is not None]
        if leaf.failure is not None:
            out.append((f"the failure region of {leaf.name}", leaf.failure.predicate))
        if leaf.fts is not None:
            out.append((f"the contract start set of {leaf.name}", leaf.fts.start.predicate))
            out += [(f"the contract of {leaf.name}", e) for e in (leaf.fts.certificate, leaf.fts.decrease, leaf.fts.rate)
                    if e is not None]
    g = spec.guarantees
    if g is not None:
        out += [(f"guarantees.{k}", e) for k, e in (("from", g.start), ("b5", g.b5)) if e is not None]
    for name, ctrl in spec.controllers.items():
        out += [(f"controller {name}", e) for e in getattr(ctrl, "outputs", {}).values()]
        out += [(f"an input of controller {name}", e) for e in getattr(ctrl, "inputs", ())]
        out += [(f"an output of controller {name}", e) for e in getattr(ctrl, "output_map", {}).values()]
    return out
