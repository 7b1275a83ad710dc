"""Run a btlang tree in BehaviorTree.CPP v4 through its Python bindings (``btlang[btcpp]``:
behaviortreepy).

The XML is :func:`btlang.interop.btcpp_xml.to_btcpp_xml`'s. Each condition is registered as a
simple condition, each action as a stateful action (on_start and on_running both return the
status btlang's regions give it: RUNNING while it runs, SUCCESS or FAILURE otherwise, as BT.CPP's
reactive composites expect); BT.CPP's own ReactiveSequence/ReactiveFallback do the ticking. The
active leaf is the last one BT.CPP ticked, and its controller writes u.

With ``latch="host"`` this adapter latches the memory bits (btlang's own rule) and puts them on
the blackboard before each tick. With ``latch="tree"`` BT.CPP latches them with the exported
tree's own nodes (RunOnce, Fallback, Script, ScriptCondition), the adapter registering only the
conditions ``<leaf>_inner`` and ``<leaf>_outer``; every leaf then reads its bit from the
blackboard, so a tick agrees with btlang's only if the XML latches as btlang does.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from btlang.errors import BtlangError
from btlang.interop.btcpp_xml import bit_key, latch_conditions, to_btcpp_xml
from btlang.interop.runtime.common import LeafOracle, Trajectory, closed_loop
from btlang.regions.semantics import Status
from btlang.lang.spec import Spec


def _bindings() -> Any:
    try:
        import behaviortreepy
    except ImportError:
        raise BtlangError("running in BehaviorTree.CPP needs its bindings: pip install 'btlang[btcpp]'") from None
    return behaviortreepy


class BtcppTree:
    """The spec's tree, built by BT.CPP's factory from the exported XML."""

    def __init__(self, spec: Spec, latch: Literal["host", "tree"] = "host", xml: str | None = None):
        """``xml``: the file to run instead of the export (an exported file edited by hand, say),
        with this spec's leaves registered."""
        bt = _bindings()
        self.spec = spec
        self.latch = latch
        self.oracle = LeafOracle(spec)
        self.xml = to_btcpp_xml(spec, latch=latch) if xml is None else xml
        statuses = {Status.RUNNING: bt.NodeStatus.RUNNING, Status.SUCCESS: bt.NodeStatus.SUCCESS,
                    Status.FAILURE: bt.NodeStatus.FAILURE}
        self._bits = [leaf for leaf in spec.leaves if leaf.success is not None
                      and getattr(leaf.success, "memory", None) is not None]
        factory = bt.BehaviorTreeFactory()
        for leaf in spec.leaves:
            def status(_node: Any, leaf: Any = leaf) -> Any:
                if latch == "tree":   # the bits as BT.CPP's tree latched them this tick
                    self.oracle.set_bits(self.bits())
                return statuses[self.oracle.status(leaf)]

            if leaf.kind == "condition":
                factory.register_simple_condition(leaf.name, status)
            else:
                factory.register_simple_stateful_action(leaf.name, status, status, lambda _node: None)
        if latch == "tree":
            for leaf in self._bits:
                for name, which in zip(latch_conditions(leaf), ("inner", "outer")):
                    def inside(_node: Any, leaf: Any = leaf, which: str = which) -> Any:
                        # the bits of the previous tick: the tree commits the new ones after every latch
                        self.oracle.set_bits(self.bits())
                        return bt.NodeStatus.SUCCESS if self.oracle.inside(leaf, which) else bt.NodeStatus.FAILURE

                    factory.register_simple_condition(name, inside)
        self.tree = factory.create_tree_from_text(self.xml)
        self._blackboard = self.tree.root_blackboard()

    def bits(self) -> NDArray[np.bool_]:
        """The memory bits on BT.CPP's blackboard (False where the tree has not written one yet)."""
        keys = set(self._blackboard.get_keys())
        return np.array([bit_key(leaf) in keys and self._blackboard.get_bool(bit_key(leaf)) for leaf in self._bits],
                        dtype=bool)

    def tick(self, x: NDArray[np.float64], bits: NDArray[np.bool_]) -> int:
        """One BT.CPP tick at state x: the active leaf's id. With the host latching, ``bits`` are
        btlang's latched bits, put on the blackboard; with the tree latching, BT.CPP computes its
        own and ``bits`` is not read (compare it with :meth:`bits` after the tick)."""
        self.oracle.set_state(x, bits)
        if self.latch == "host":
            # The bits travel on the blackboard, where a BT.CPP application would keep them.
            for k, leaf in enumerate(self._bits):
                self._blackboard.set_bool(bit_key(leaf), bool(bits[k]))
        self.tree.tick_once()
        assert self.oracle.last is not None
        return int(self.oracle.last.id)


def run(spec: Spec, x0: NDArray[np.float64], t_max: float, dt: float = 0.01) -> Trajectory:
    """The closed loop with BT.CPP ticking the tree (see :func:`btlang.interop.runtime.common.closed_loop`)."""
    tree = BtcppTree(spec)
    return closed_loop(spec, tree.tick, x0, t_max, dt)


def run_monitored(spec: Spec, x0: NDArray[np.float64], t_max: float, dt: float, btlog: str | None = None,
                  groot2_port: int | None = None) -> Trajectory:
    """The closed loop with BT.CPP ticking the exported tree, watched by BT.CPP's own tools:
    its FileLogger2 writing ``btlog`` (what Groot2 replays; written whole, never through a
    symlink), and, with ``groot2_port``, its Groot2Publisher serving the live tree on that port
    (and the next). With a publisher the loop runs in real time, one tick per period of wall
    clock, so that Groot2 follows it."""
    import tempfile
    import time
    from pathlib import Path

    from btlang.output import write_file

    bt = _bindings()
    tree = BtcppTree(spec)
    with tempfile.TemporaryDirectory(prefix="btlang-btlog-") as folder:
        log_path = str(Path(folder) / "run.btlog")
        logger = bt.FileLogger(tree.tree, log_path) if btlog else None
        publisher = None
        if groot2_port is not None:
            if not getattr(bt, "GROOT2_AVAILABLE", False):
                raise BtlangError("--groot2: this BehaviorTree.CPP build has no Groot2 publisher (built without ZMQ)")
            publisher = bt.Groot2Publisher(tree.tree, groot2_port)
        start, paced = time.monotonic(), publisher is not None

        def after_tick(t: float) -> None:
            if paced:  # the next tick when the plant's clock says so
                time.sleep(max(0.0, start + t - time.monotonic()))

        trajectory = closed_loop(spec, tree.tick, x0, t_max, dt, after_tick)
        if logger is not None:
            logger.flush()
            del logger  # BT.CPP writes the file's end when the logger goes
            assert btlog is not None
            write_file(btlog, Path(log_path).read_bytes(), "--btlog")
        publisher = None  # the publisher's sockets close with it
    return trajectory
