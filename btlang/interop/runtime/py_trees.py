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
from btlang.interop.runtime.common import LeafOracle, Trajectory, closed_loop
from btlang.regions.semantics import Status
from btlang.lang.spec import Spec, TreeNode

NAMESPACE = "/btlang"


def _py_trees() -> Any:
    try:
        import py_trees
    except ImportError:
        raise BtlangError("the py_trees adapter needs py_trees: pip install 'btlang[py_trees]'") from None
    return py_trees


def _leaf_class(pt: Any, leaf: TreeNode, oracle: LeafOracle, sim: Any, with_ports: bool) -> Any:
    """A py_trees behaviour for one btlang leaf: its status from btlang's regions at the state on
    the blackboard, u written for actions. With ports (for py_trees' XML loader) it is also a
    PortsMixin with no ports: the state travels on the blackboard, as in :func:`build`."""
    statuses = {Status.RUNNING: pt.common.Status.RUNNING, Status.SUCCESS: pt.common.Status.SUCCESS,
                Status.FAILURE: pt.common.Status.FAILURE}

    def __init__(self: Any, name: str = leaf.name, **_attributes: Any) -> None:
        pt.behaviour.Behaviour.__init__(self, name=name)
        self.bb = self.attach_blackboard_client(name=leaf.name, namespace=NAMESPACE)
        self.bb.register_key("x", access=pt.common.Access.READ)
        self.bb.register_key("bits", access=pt.common.Access.READ)
        if leaf.kind == "action":
            self.bb.register_key("u", access=pt.common.Access.WRITE)

    def update(self: Any) -> Any:
        x = np.asarray(self.bb.x, dtype=float)
        oracle.set_state(x, np.asarray(self.bb.bits, dtype=bool))
        status = oracle.status(leaf)
        if leaf.kind == "action" and leaf.controller is not None:
            self.bb.u = sim.controllers(leaf.controller, x[None, :])[0]
        return statuses[status]

    body = {"__init__": __init__, "update": update, "btlang_leaf_id": leaf.id, "__doc__": f"btlang leaf {leaf.name}"}
    if not with_ports:
        return type(f"btlang_{leaf.name}", (pt.behaviour.Behaviour,), body)
    from py_trees.ports import PortsMixin

    body.update({"INPUT_PORTS": {}, "OUTPUT_PORTS": {}})
    return type(f"btlang_{leaf.name}", (PortsMixin, pt.behaviour.Behaviour), body)


def _context(spec: Spec) -> tuple[Any, LeafOracle, Any]:
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator

    return _py_trees(), LeafOracle(spec), Simulator(compile_tree(spec))


def build(spec: Spec) -> Any:
    """The root behaviour of the spec's tree in py_trees."""
    pt, oracle, sim = _context(spec)
    classes = {leaf.id: _leaf_class(pt, leaf, oracle, sim, with_ports=False) for leaf in spec.leaves}

    def convert(node: TreeNode) -> Any:
        if node.is_leaf:
            return classes[node.id]()
        children = [convert(c) for c in node.children]
        composite = pt.composites.Sequence if node.kind == "sequence" else pt.composites.Selector
        return composite(name=node.name, memory=False, children=children)

    return convert(spec.root)


def from_btcpp_xml(spec: Spec, path: str) -> Any:
    """The exported BT.CPP file read by py_trees' own (experimental) XML loader. It has no
    Reactive* tags and its memory defaults to true, so btlang registers ReactiveSequence and
    ReactiveFallback as memory=False composites, and each leaf's node type."""
    pt, oracle, sim = _context(spec)
    from py_trees.parsers.behaviour_tree_xml import parse_behaviour_tree_xml
    from py_trees.ports import PortsMixin

    def reactive(base: Any, tag: str) -> Any:
        def __init__(self: Any, name: str = tag, children: Any = None, **_attributes: Any) -> None:
            base.__init__(self, name=name, memory=False, children=children or [])

        return type(f"btlang_{tag}", (PortsMixin, base), {"__init__": __init__, "INPUT_PORTS": {},
                                                           "OUTPUT_PORTS": {}})

    registry = {"ReactiveSequence": reactive(pt.composites.Sequence, "ReactiveSequence"),
                "ReactiveFallback": reactive(pt.composites.Selector, "ReactiveFallback")}
    registry.update({leaf.name: _leaf_class(pt, leaf, oracle, sim, with_ports=True) for leaf in spec.leaves})
    return parse_behaviour_tree_xml(str(path), node_registry=registry)


class PyTreesTree:
    """The spec's tree in a py_trees BehaviourTree, ticked one state at a time."""

    def __init__(self, spec: Spec, xml: str | None = None):
        pt = _py_trees()
        self.spec = spec
        self.root = from_btcpp_xml(spec, xml) if xml is not None else build(spec)
        self.tree = pt.trees.BehaviourTree(self.root)
        self.tree.setup(timeout=5)
        self.bb = pt.blackboard.Client(name="btlang-driver", namespace=NAMESPACE)
        self.bb.register_key("x", access=pt.common.Access.WRITE)
        self.bb.register_key("bits", access=pt.common.Access.WRITE)

    def tick(self, x: NDArray[np.float64], bits: NDArray[np.bool_]) -> int:
        self.bb.x = np.asarray(x, dtype=float)
        self.bb.bits = np.asarray(bits, dtype=bool)
        self.tree.tick()
        return int(self.tree.tip().btlang_leaf_id)


def run(spec: Spec, x0: NDArray[np.float64], t_max: float, dt: float = 0.01) -> Trajectory:
    tree = PyTreesTree(spec)
    return closed_loop(spec, tree.tick, x0, t_max, dt)
