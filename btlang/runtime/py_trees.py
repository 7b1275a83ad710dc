"""A btlang tree as a py_trees tree (``btlang[py_trees]``): ``build(spec)`` returns the root of
memoryless composites (``Sequence``/``Selector`` with ``memory=False``) over leaves whose update()
returns the status btlang's regions give them at the state on the blackboard (key ``/btlang/x``, with
the memory bits at ``/btlang/bits``) and, for actions, writes the controller's u to ``/btlang/u``.

A py_trees application drops the root into its own tree; :func:`run` closes the loop on the plant.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.errors import BtlangError
from btlang.runtime.common import LeafOracle, Trajectory, closed_loop
from btlang.semantics import Status
from btlang.spec import Spec, TreeNode

NAMESPACE = "/btlang"


def _py_trees() -> Any:
    try:
        import py_trees
    except ImportError:
        raise BtlangError("the py_trees adapter needs py_trees: pip install 'btlang[py_trees]'") from None
    return py_trees


def build(spec: Spec) -> Any:
    """The root behaviour of the spec's tree in py_trees."""
    pt = _py_trees()
    from btlang.regions import compile_tree
    from btlang.simulate import Simulator

    oracle = LeafOracle(spec)
    sim = Simulator(compile_tree(spec))
    statuses = {Status.RUNNING: pt.common.Status.RUNNING, Status.SUCCESS: pt.common.Status.SUCCESS,
                Status.FAILURE: pt.common.Status.FAILURE}

    class Leaf(pt.behaviour.Behaviour):  # type: ignore[misc, name-defined]
        """One btlang leaf: its status from btlang's regions at the blackboard's state."""

        def __init__(self, leaf: TreeNode):
            super().__init__(name=leaf.name)
            self.leaf = leaf
            self.bb = self.attach_blackboard_client(name=leaf.name, namespace=NAMESPACE)
            self.bb.register_key("x", access=pt.common.Access.READ)
            self.bb.register_key("bits", access=pt.common.Access.READ)
            if leaf.kind == "action":
                self.bb.register_key("u", access=pt.common.Access.WRITE)

        def update(self) -> Any:
            x = np.asarray(self.bb.x, dtype=float)
            oracle.set_state(x, np.asarray(self.bb.bits, dtype=bool))
            status = oracle.status(self.leaf)
            if self.leaf.kind == "action" and self.leaf.controller is not None:
                self.bb.u = sim.controllers(self.leaf.controller, x[None, :])[0]
            return statuses[status]

    def convert(node: TreeNode) -> Any:
        if node.is_leaf:
            return Leaf(node)
        children = [convert(c) for c in node.children]
        composite = pt.composites.Sequence if node.kind == "sequence" else pt.composites.Selector
        return composite(name=node.name, memory=False, children=children)

    return convert(spec.root)


class PyTreesTree:
    """The spec's tree in a py_trees BehaviourTree, ticked one state at a time."""

    def __init__(self, spec: Spec):
        pt = _py_trees()
        self.spec = spec
        self.root = build(spec)
        self.tree = pt.trees.BehaviourTree(self.root)
        self.tree.setup(timeout=5)
        self.bb = pt.blackboard.Client(name="btlang-driver", namespace=NAMESPACE)
        self.bb.register_key("x", access=pt.common.Access.WRITE)
        self.bb.register_key("bits", access=pt.common.Access.WRITE)
        self._ids = {leaf.name: leaf.id for leaf in spec.leaves}

    def tick(self, x: NDArray[np.float64], bits: NDArray[np.bool_]) -> int:
        self.bb.x = np.asarray(x, dtype=float)
        self.bb.bits = np.asarray(bits, dtype=bool)
        self.tree.tick()
        tip = self.tree.tip()
        return int(self._ids[tip.name])


def run(spec: Spec, x0: NDArray[np.float64], t_max: float, dt: float = 0.01) -> Trajectory:
    tree = PyTreesTree(spec)
    return closed_loop(spec, tree.tick, x0, t_max, dt)
