"""The resolved spec: the typed model :func:`btlang.lang.spec.resolve` builds from a document.

Symbols, exact constants and sympy expressions; the tree numbered in pre-order from 0 (the paper's
numbering). Nothing here parses or looks up names: that is :mod:`btlang.lang.names` and
:mod:`btlang.lang.spec`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import sympy as sp

from btlang.lang import document as d
from btlang.lang.loader import DataPath, LoadedDocument
from btlang.mlp import Mlp
from btlang.network import Network

@dataclass(frozen=True)
class StateVar:
    name: str
    symbol: sp.Symbol
    bounds: tuple[sp.Expr, sp.Expr] | None
    angle: bool
    cost: bool


@dataclass(frozen=True)
class InputVar:
    name: str
    symbol: sp.Symbol
    bounds: tuple[sp.Expr, sp.Expr] | None


@dataclass(frozen=True)
class Region:
    """A leaf's success or failure region: a predicate, named when the spec names it."""

    predicate: Any
    name: str | None = None


@dataclass(frozen=True)
class SwitchingRegion:
    """Success region with memory (docs/semantics.md): S = outer if the bit is set, else inner."""

    inner: Region
    outer: Region
    initial: Literal["inner", "outer", "auto"]
    memory: sp.Symbol

    def predicate_with(self, bit: Any) -> Any:
        return sp.Or(sp.And(bit, self.outer.predicate), sp.And(sp.Not(bit), self.inner.predicate))


@dataclass(frozen=True)
class ExpressionController:
    name: str
    outputs: dict[str, sp.Expr]


@dataclass(frozen=True)
class MlpControllerSpec:
    name: str
    path: Path
    inputs: tuple[sp.Expr, ...]
    input_names: tuple[str, ...]
    output: str
    scale: sp.Expr
    mlp: Mlp | None  # None only when resolved for training (the weights do not exist yet)


@dataclass(frozen=True)
class OnnxControllerSpec:
    """A network read from an ONNX file: features → network → outputs f0, f1, … → each plant
    input by its expression (of the outputs, states and params)."""

    name: str
    path: Path
    inputs: tuple[sp.Expr, ...]
    input_names: tuple[str, ...]
    output_map: dict[str, sp.Expr]          # plant input → expression of ``results`` and the state
    results: tuple[sp.Symbol, ...]          # f0, f1, …: the network's outputs
    network: Network | None                 # None only when resolved without loading networks


ControllerSpec = ExpressionController | MlpControllerSpec | OnnxControllerSpec


@dataclass(frozen=True)
class FtsSpec:
    """A leaf's finite-time-success contract: from B it reaches its success region, with the
    ranking certificate V decreasing at rate ε on B outside that region."""

    start: Region
    certificate: sp.Expr | None  # None: the reach claim is tested by simulation
    decrease: sp.Expr | None
    safe: bool = False  # also B ∩ O = ∅
    safeguarding: bool = False  # safe, and S ⊆ B
    rate: sp.Expr | None = None  # λ: V̇ ≤ −λV on B ∖ S (then decrease is None)
    exits: bool = False  # reaches S *or leaves B* within τ; B need not be invariant


@dataclass(eq=False)
class TreeNode:
    """A node of the resolved tree. ``id`` is its pre-order number; ``path`` its data path."""

    id: int
    kind: Literal["sequence", "fallback", "action", "condition"]
    name: str
    path: DataPath
    children: list["TreeNode"] = field(default_factory=list)
    controller: str | None = None
    success: Region | SwitchingRegion | None = None
    failure: Region | None = None
    fts: FtsSpec | None = None

    @property
    def is_leaf(self) -> bool:
        return self.kind in ("action", "condition")

    def walk(self) -> Iterator["TreeNode"]:
        """Pre-order traversal (iterative: deep trees must not hit the recursion limit)."""
        stack = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.children))


@dataclass(frozen=True)
class ResolvedGuarantees:
    theorem: Literal["constant", "switching"]
    unsafe: str | None
    goal: str | None
    high_cost: str | None
    roles: dict[str, str]
    b5: Any | None
    safety_equilibrium: dict[str, sp.Expr] | None = None
    goal_equilibrium: dict[str, sp.Expr] | None = None
    samples: int = 200
    horizon: float = 120.0
    start: Any | None = None  # B₀, the start set of the tree's guarantees (None: not unsafe)



@dataclass
class Spec:
    """A validated spec: symbols, exact constants, sympy expressions and the numbered tree."""

    source: LoadedDocument
    states: dict[str, StateVar]
    inputs: dict[str, InputVar]
    params: dict[str, sp.Expr]
    definitions: dict[str, sp.Expr]
    dynamics: dict[str, sp.Expr]
    regions: dict[str, Any]
    controllers: dict[str, ControllerSpec]
    root: TreeNode
    guarantees: ResolvedGuarantees | None
    domain: dict[str, tuple[sp.Expr, sp.Expr] | None]
    period: float | None = None  # h (s): the sampled loop's tick period; None: the continuous-time reading
    period_exact: Any = None     # the same as the spec wrote it, an exact number (3/10, not float(0.3))

    @property
    def reading(self) -> str:
        """Which closed loop the spec is about: "sampled (h = … s)" or "continuous-time"."""
        return "continuous-time" if self.period is None else f"sampled (h = {self.period:g} s)"

    @property
    def document(self) -> d.Document:
        return self.source.document

    @property
    def nodes(self) -> list[TreeNode]:
        return list(self.root.walk())

    @property
    def leaves(self) -> list[TreeNode]:
        return [n for n in self.root.walk() if n.is_leaf]

    def node(self, name: str) -> TreeNode:
        for n in self.root.walk():
            if n.name == name:
                return n
        raise KeyError(name)

    def with_mlp(self, controller: str, mlp: Mlp) -> "Spec":
        """The same spec with the network of the mlp controller ``controller`` replaced (freshly
        trained weights, another precision), its scale kept."""
        ctrl = self.controllers[controller]
        assert isinstance(ctrl, MlpControllerSpec)
        swapped = dataclasses.replace(ctrl, mlp=mlp.with_scale(float(ctrl.scale)))
        return dataclasses.replace(self, controllers={**self.controllers, controller: swapped})

    @property
    def state_symbols(self) -> list[sp.Symbol]:
        return [s.symbol for s in self.states.values()]

    @property
    def memory_symbols(self) -> list[sp.Symbol]:
        return [n.success.memory for n in self.leaves if isinstance(n.success, SwitchingRegion)]
