"""What one stage of ``btlang check`` hands to the next.

The checker is a pipeline (:class:`btlang.check.Checker`): every stage reads the shared
:class:`~btlang.check.context.CheckContext` (the spec, its compiled regions, the domain, the
samplers) and the facts named in its constructor, adds its checks to the report, and returns the
facts a later stage may build on. Nothing else passes between stages, so a stage's inputs are
visible in its signature, and a claim that rests on another stage's result carries that
:class:`~region_checker.Result` (and with it the result's assumptions) by reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from region_checker import Result

if TYPE_CHECKING:
    from btlang.check.activity import Activity
    from btlang.check.context import CheckContext
    from btlang.lang.spec import TreeNode

ROLES = ("safety", "high_cost", "data_driven", "model_based")


class Stage:
    """One stage of the argument: the context it reads is ``self.ctx``; the facts it needs from
    earlier stages are its constructor's other arguments; ``run()`` returns what it establishes."""

    def __init__(self, ctx: CheckContext) -> None:
        self.ctx = ctx


@dataclass(frozen=True)
class SafetyFacts:
    """The tree-safety stage: B₀ (the start set) invariant under the whole tree, or why not."""

    tree_safety: Result | None  # None when the spec names no unsafe region


@dataclass(frozen=True)
class ContractFacts:
    """The contracts stage: each stated fts contract's verdict, and the activities the proved or
    tested ones give the leaf graph."""

    fts: dict[str, Result] = field(default_factory=dict)  # by leaf name
    activities: tuple[Activity, ...] = ()


@dataclass(frozen=True)
class Roles:
    """The paper's template roles, each with the tree node that plays it (Assumption 1's stage)."""

    nodes: dict[str, TreeNode]

    @property
    def complete(self) -> bool:
        return all(r in self.nodes for r in ROLES)

    def leaf(self, role: str) -> TreeNode | None:
        return self.nodes.get(role)


@dataclass(frozen=True)
class TemplateFacts:
    """Assumption 3's stage: the activities its reach claims establish, and the safety leaf's
    reach time τ1 when proved or tested."""

    activities: tuple[Activity, ...] = ()
    tau1: float | None = None
