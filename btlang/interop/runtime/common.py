"""What every runtime adapter shares: a leaf's status at one state (btlang's own predicates, the
tick walker's), the memory bits latched before each tick, and the closed loop with the zero-order
hold that ``btlang simulate`` runs — so that a foreign tick can be compared with btlang's."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from btlang.regions import compile_tree
from btlang.regions.semantics import Status, TickWalker
from btlang.sim.simulate import Simulator, substeps
from btlang.lang.spec import Spec, TreeNode

Array = NDArray[np.float64]


class LeafOracle:
    """Leaf statuses at the state and memory bits last set; records the last leaf ticked (the
    active leaf of a memoryless tree: ticking stops at it)."""

    def __init__(self, spec: Spec):
        self.spec = spec
        self.walker = TickWalker(spec)
        self.args: list[float | bool] = []
        self.last: TreeNode | None = None

    def set_state(self, x: Array, bits: NDArray[np.bool_]) -> None:
        self.args = [float(v) for v in x] + [bool(b) for b in bits]
        self.last = None

    def set_bits(self, bits: NDArray[np.bool_]) -> None:
        """Replace the memory bits, keeping the state."""
        self.args = self.args[:len(self.spec.states)] + [bool(b) for b in bits]

    def inside(self, leaf: TreeNode, which: str) -> bool:
        """Whether the state is in the ``which`` ("inner" or "outer") set of the leaf's switching region."""
        inner, outer = self.walker.in_switching_sets(leaf.success.memory, self.args)  # type: ignore[union-attr]
        return inner if which == "inner" else outer

    def status(self, leaf: TreeNode) -> Status:
        self.last = leaf
        return self.walker.leaf_status(leaf, self.args)


@dataclass
class Trajectory:
    t: Array
    x: Array         # (steps, n): the state at each tick, before the step
    u: Array
    leaf: NDArray[np.int64]
    final: Array | None = None   # the state after the last tick's hold


def closed_loop(spec: Spec, tick: Callable[[Array, NDArray[np.bool_]], int], x0: Array, t_max: float,
                dt: float = 0.01, after_tick: Callable[[float], None] | None = None) -> Trajectory:
    """Run the plant under a foreign tick, exactly as :meth:`Simulator.run` does for one state:
    bits latched, then the tick picks the active leaf, its controller gives u, held until the
    next tick — dt without a period; with one, the spec's period in ⌈h/dt⌉ RK4 steps
    (:func:`btlang.sim.simulate.substeps`). ``after_tick(t)`` is called after each tick with the
    time the next one is due (a wall-clock pace)."""
    sim = Simulator(compile_tree(spec))
    X = np.array([x0], dtype=float)
    M = sim.dispatcher.initial_memory(X)
    n, step_dt = substeps(spec.period, dt)
    tick_dt = n * step_dt
    ticks = int(round(t_max / tick_dt))
    ts, xs, us, leaves = [], [], [], []
    for k in range(ticks):
        M = sim.dispatcher.update_memory(X, M)
        active = np.array([tick(X[0], M[0])])
        U = sim.inputs(X, active)
        ts.append(k * tick_dt)
        xs.append(X[0].copy())
        us.append(U[0].copy())
        leaves.append(int(active[0]))
        for _ in range(n):
            X = sim.hold(X, U, step_dt, active)
        if after_tick is not None:
            after_tick((k + 1) * tick_dt)
    return Trajectory(np.array(ts), np.array(xs), np.array(us), np.array(leaves), X[0].copy())
