"""The reference semantics: reactive ticking, literally as the paper defines Seq and Fal.

This is the oracle the compiled regions and the vectorized dispatcher are tested against. It is
deliberately simple: recursive over the tree, one state at a time.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.lang.spec import Spec, SwitchingRegion, TreeNode


class Status(enum.Enum):
    """A node's metadata value r_i(x): running, success or failure."""

    RUNNING = "R"
    SUCCESS = "S"
    FAILURE = "F"


def tick(node: TreeNode, leaf_status: Callable[[TreeNode], Status]) -> tuple[Status, TreeNode]:
    """Tick ``node``: its status and the leaf whose status it returned (the active leaf).

    A Sequence returns the first child that does not succeed, else its last child; a Fallback the
    first child that does not fail, else its last child. Every tick starts from the root again
    (memoryless, like BehaviorTree.CPP's Reactive nodes).
    """
    if node.is_leaf:
        return leaf_status(node), node
    passing = Status.SUCCESS if node.kind == "sequence" else Status.FAILURE
    result: tuple[Status, TreeNode] | None = None
    for child in node.children:
        result = tick(child, leaf_status)
        if result[0] is not passing:
            return result
    assert result is not None
    return result


def _scalar_function(symbols: list[sp.Symbol], predicate: Any) -> Callable[..., Any]:
    return sp.lambdify(symbols, predicate, modules="numpy")


class TickWalker:
    """Concrete reference ticking on states: leaf statuses from the spec's own predicates."""

    def __init__(self, spec: Spec):
        self.spec = spec
        self.symbols = spec.state_symbols + spec.memory_symbols
        self._success: dict[int, Callable[..., Any]] = {}
        self._failure: dict[int, Callable[..., Any]] = {}
        self._switching: dict[sp.Symbol, tuple[Callable[..., Any], Callable[..., Any]]] = {}
        for leaf in spec.leaves:
            assert leaf.success is not None and leaf.failure is not None
            success = leaf.success
            pred = success.predicate_with(success.memory) if isinstance(success, SwitchingRegion) \
                else success.predicate
            self._success[leaf.id] = _scalar_function(self.symbols, pred)
            self._failure[leaf.id] = _scalar_function(self.symbols, leaf.failure.predicate)
            if isinstance(success, SwitchingRegion):
                self._switching[success.memory] = (
                    _scalar_function(self.symbols, success.inner.predicate),
                    _scalar_function(self.symbols, success.outer.predicate),
                )

    def in_switching_sets(self, bit: sp.Symbol, args: list[Any]) -> tuple[bool, bool]:
        """Whether the state is in the inner and in the outer set of the switching region of ``bit``."""
        inner, outer = self._switching[bit]
        return bool(inner(*args)), bool(outer(*args))

    def leaf_status(self, leaf: TreeNode, args: list[Any]) -> Status:
        if bool(self._success[leaf.id](*args)):
            return Status.SUCCESS
        if bool(self._failure[leaf.id](*args)):
            return Status.FAILURE
        return Status.RUNNING

    def tick(self, x: NDArray[np.float64], memory: Mapping[sp.Symbol, bool] | None = None
             ) -> tuple[Status, TreeNode]:
        """Status of the root at state ``x`` with memory bits ``memory``, and the active leaf."""
        memory = memory or {}
        args = [float(v) for v in x] + [bool(memory.get(m, False)) for m in self.spec.memory_symbols]
        return tick(self.spec.root, lambda leaf: self.leaf_status(leaf, args))

    def update_memory(self, x: NDArray[np.float64], memory: Mapping[sp.Symbol, bool]
                      ) -> dict[sp.Symbol, bool]:
        """Switching metadata: latch to outer on entering inner, drop to inner on leaving outer."""
        args = [float(v) for v in x] + [bool(memory.get(m, False)) for m in self.spec.memory_symbols]
        out = dict(memory)
        for bit, (inner, outer) in self._switching.items():
            if bool(inner(*args)):
                out[bit] = True
            elif not bool(outer(*args)):
                out[bit] = False
        return out
