"""`btlang check`: guarantees for a behavior tree, verdict by verdict.

One module per stage of the argument:

* :mod:`.well_formed` — Def. 1 and the operating-regions theorem (any tree);
* :mod:`.tree_safety` — the safe set invariant under the tree's switched system (any tree);
* :mod:`.contracts` — each leaf's finite-time-success contract, by a ranking certificate;
* :mod:`.leaf_graph` — convergence of any tree, composed from those contracts (and, for the
  paper's template, from the activities its Assumption 3 checks establish);
* :mod:`.template` — the paper's Assumptions 1–2 and Theorems 2–3, where its roles match;
* :mod:`.assumption3` — the paper's Assumption 3 and Lemma 1 for those roles;
* :mod:`.sampled` — tested checks (simulated starts), which say that they are tested.

Each check is decided by :mod:`region_checker` where a sound method exists (symbolic identity,
interval branch-and-bound, exact algebra) and otherwise *tested*, with the sample count and the
95 % upper confidence bound on the probability of a violation. Unknown is never a pass.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator

from btlang.check.assumption3 import Assumption3
from btlang.check.context import CheckContext
from btlang.check.contracts import Contracts
from btlang.check.facts import ContractFacts, Roles, SafetyFacts, Stage, TemplateFacts
from btlang.check.leaf_graph import LeafGraph
from btlang.check.report import Check, Report
from btlang.check.sampled_safety import SampledTreeSafety
from btlang.check.template import TemplateMetadata, TemplateShape, Theorems
from btlang.check.tree_safety import TreeSafety
from btlang.check.well_formed import WellFormedness
from btlang.lang.spec import Spec
from region_checker import Assumption

# Assumption 3's claims about sets alone (true of either loop).
SET_CLAIMS = frozenset({"C=J>=T", "C∩G"})

__all__ = ["Assumption3", "Check", "Checker", "ContractFacts", "Contracts", "LeafGraph", "Report", "Roles",
           "SafetyFacts", "Stage", "TemplateFacts", "TemplateMetadata", "TemplateShape", "Theorems", "TreeSafety",
           "WellFormedness", "check"]


class Checker(CheckContext):
    """Runs every check that applies to one spec: the context (spec, compiled regions, domain,
    samplers, report) and the pipeline of stages over it.

    The stages run in this order, each given exactly the facts it builds on::

        WellFormedness()                                  -> None
        TreeSafety() or, with a period, SampledTreeSafety() -> SafetyFacts
        Contracts()                                       -> ContractFacts
        TemplateShape()                                   -> Roles | None      (Assumption 1)
        TemplateMetadata(roles)                           -> bool              (Assumption 2)
        Assumption3(roles, contracts)                     -> TemplateFacts
        Theorems(roles, template)                         -> None
        LeafGraph(safety, contracts + template activities) -> None

    Each check says which closed loop it is about (``Check.reading``); in a spec with a period,
    the claims proved only for the continuous-time loop are marked as resting on that reading.
    """

    progress: Callable[[str], None] | None = None  # told the name of each stage as it starts

    def _stage(self, name: str) -> None:
        if self.progress is not None:
            self.progress(name)

    def run(self) -> Report:
        start = time.perf_counter()
        safety = self._safety()
        self._stage("leaf contracts")
        with self._reading("continuous-time"):
            contracts = Contracts(self).run()
        roles = TemplateShape(self).run()
        template = TemplateFacts()
        # The template's later stages need its regions; without them Assumption 2 says which to name.
        if roles is not None and roles.complete and TemplateMetadata(self, roles).run():
            self._stage("the paper's Assumption 3")
            with self._reading("continuous-time", keep=SET_CLAIMS):
                template = Assumption3(self, roles, contracts).run()
            Theorems(self, roles, template).run()
        # Convergence, composed from the activities the stages above established.
        self._stage("the leaf graph")
        with self._reading("continuous-time"):
            LeafGraph(self, safety, contracts.activities + template.activities).run()
        self.report.seconds = time.perf_counter() - start
        return self.report

    def run_safety(self) -> Report:
        """Only what a simulation needs before it runs: well-formedness, the tree's safety for the
        spec's loop, and the template's roles (Assumption 1). The contracts and convergence, which
        are about the runs and not needed to make them, are left to :meth:`run`."""
        start = time.perf_counter()
        self._safety()
        TemplateShape(self).run()
        self.report.seconds = time.perf_counter() - start
        return self.report

    def _safety(self) -> SafetyFacts:
        self._stage("well-formedness")
        WellFormedness(self).run()
        self._stage("tree safety" if self.spec.period is None else "sampled-loop safety")
        if self.spec.period is None:
            with self._reading("continuous-time"):
                return TreeSafety(self).run()
        with self._reading("sampled"):
            return SampledTreeSafety(self).run()

    @contextlib.contextmanager
    def _reading(self, reading: str, keep: frozenset[str] = frozenset()) -> Iterator[None]:
        """Label the checks a stage adds with the loop they are about. A continuous-time claim in a
        spec that ticks at a period is not about the loop that runs: it carries that as an
        assumption, so it never counts as a pass for the sampled loop."""
        first = len(self.report.checks)
        yield
        for c in self.report.checks[first:]:
            if c.key in keep or c.reading != "any":  # kept, or labelled by the stage that proved it
                continue
            c.reading = reading
            if reading == "continuous-time" and self.spec.period is not None and c.verdict.passes:
                c.result.assumptions += (Assumption(
                    "reading", "reading:continuous-time",
                    f"the controllers act at every instant (this spec ticks every {self.spec.period:g} s; the claim "
                    "is proved for the continuous-time loop only)"),)


def check(spec: Spec, seed: int = 0, samples: int | None = None, validated: bool = False) -> Report:
    return Checker(spec, seed=seed, samples=samples, validated=validated).run()
