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
from btlang.check.contracts import Contracts
from btlang.check.leaf_graph import LeafGraph
from btlang.check.report import Check, Report
from btlang.check.template import ROLES, PaperTemplate
from btlang.check.tree_safety import TreeSafety
from btlang.check.well_formed import WellFormedness
from btlang.lang.spec import Spec

__all__ = ["Check", "Checker", "Report", "check"]


class Checker(WellFormedness, TreeSafety, Contracts, LeafGraph, PaperTemplate, Assumption3):
    """Runs every check that applies to one spec."""

    def run(self) -> Report:
        start = time.perf_counter()
        self.well_formedness()
        self.tree_safety()
        self.contracts()
        self.structure()
        # The template's later stages need its regions; without them metadata() says which to name.
        if all(r in self.report.roles for r in ROLES) and self.metadata():
            self.stability()
            self.theorem()
        self.leaf_graph()  # convergence composed from the activities the checks above established
        self.report.seconds = time.perf_counter() - start
        return self.report


def check(spec: Spec, seed: int = 0, samples: int | None = None, validated: bool = False) -> Report:
    return Checker(spec, seed=seed, samples=samples, validated=validated).run()
