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

import time

from btlang.check.assumption3 import Assumption3
from btlang.check.context import CheckContext
from btlang.check.contracts import Contracts
from btlang.check.facts import ContractFacts, Roles, SafetyFacts, Stage, TemplateFacts
from btlang.check.leaf_graph import LeafGraph
from btlang.check.report import Check, Report
from btlang.check.template import TemplateMetadata, TemplateShape, Theorems
from btlang.check.tree_safety import TreeSafety
from btlang.check.well_formed import WellFormedness
from btlang.lang.spec import Spec

__all__ = ["Assumption3", "Check", "Checker", "ContractFacts", "Contracts", "LeafGraph", "Report", "Roles",
           "SafetyFacts", "Stage", "TemplateFacts", "TemplateMetadata", "TemplateShape", "Theorems", "TreeSafety",
           "WellFormedness", "check"]


class Checker(CheckContext):
    """Runs every check that applies to one spec: the context (spec, compiled regions, domain,
    samplers, report) and the pipeline of stages over it.

    The stages run in this order, each given exactly the facts it builds on::

        WellFormedness()                                  -> None
        TreeSafety()                                      -> SafetyFacts
        Contracts()                                       -> ContractFacts
        TemplateShape()                                   -> Roles | None      (Assumption 1)
        TemplateMetadata(roles)                           -> bool              (Assumption 2)
        Assumption3(roles, contracts)                     -> TemplateFacts
        Theorems(roles, template)                         -> None
        LeafGraph(safety, contracts + template activities) -> None
    """

    def run(self) -> Report:
        start = time.perf_counter()
        WellFormedness(self).run()
        safety = TreeSafety(self).run()
        contracts = Contracts(self).run()
        roles = TemplateShape(self).run()
        template = TemplateFacts()
        # The template's later stages need its regions; without them Assumption 2 says which to name.
        if roles is not None and roles.complete and TemplateMetadata(self, roles).run():
            template = Assumption3(self, roles, contracts).run()
            Theorems(self, roles, template).run()
        # Convergence, composed from the activities the stages above established.
        LeafGraph(self, safety, contracts.activities + template.activities).run()
        self.report.seconds = time.perf_counter() - start
        return self.report


def check(spec: Spec, seed: int = 0, samples: int | None = None, validated: bool = False) -> Report:
    return Checker(spec, seed=seed, samples=samples, validated=validated).run()
