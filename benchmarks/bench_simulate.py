"""Simulation throughput, measured side by side in one run.

    python benchmarks/bench_simulate.py        (needs the bench extra: py_trees)

State-steps per second on specs/pendulum.yaml for N = 1, 100, 10 000 trajectories (RK4,
dt = 0.01 s, zero-order hold), against (a) a per-state loop with the reference tick walker and
(b) the same tree built in py_trees (memoryless Sequence/Selector) ticked per state, with the same
controllers and the same RK4 step. Also: the share of step time spent in the controllers
(goal ≥ 50 %: the tree machinery costs less than the controllers it dispatches).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from btlang.regions import compile_tree
from btlang.regions.semantics import TickWalker
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec

SPEC = Path(__file__).resolve().parent.parent / "specs" / "pendulum.yaml"


def starts(sim: Simulator, n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(-2, 2, n), np.zeros(n)])
    return X


def batch_rate(sim: Simulator, n: int, steps: int) -> tuple[float, dict[str, float]]:
    X = starts(sim, n)
    M = sim.dispatcher.initial_memory(X)
    parts = {"memory": 0.0, "dispatch": 0.0, "controllers": 0.0, "plant": 0.0}
    start = time.perf_counter()
    for _ in range(steps):
        t0 = time.perf_counter()
        M, active = sim.dispatcher.step(X, M)  # memory update and dispatch, one fused pass
        t1 = t2 = time.perf_counter()
        U = sim.inputs(X, active)
        t3 = time.perf_counter()
        X = sim._rk4(X, U, 0.01, active, None)
        t4 = time.perf_counter()
        parts["memory"] += t1 - t0
        parts["dispatch"] += t2 - t1
        parts["controllers"] += t3 - t2
        parts["plant"] += t4 - t3
    total = time.perf_counter() - start
    return n * steps / total, {k: v / total for k, v in parts.items()}


def walker_rate(sim: Simulator, n: int, steps: int) -> float:
    walker = TickWalker(sim.spec)
    X = starts(sim, n)
    bit = sim.spec.memory_symbols[0]
    memory = [{bit: False} for _ in range(n)]
    start = time.perf_counter()
    for _ in range(steps):
        for i in range(n):
            memory[i] = walker.update_memory(X[i], memory[i])
            _, leaf = walker.tick(X[i], memory[i])
            row = X[i:i + 1]
            U = sim.plant.saturate(sim.controllers(leaf.controller, row)) if leaf.controller else np.zeros((1, 1))
            X[i] = sim._rk4(row, U, 0.01, np.array([leaf.id]), None)[0]
    return n * steps / (time.perf_counter() - start)


def py_trees_rate(sim: Simulator, n: int, steps: int) -> float | None:
    try:
        import py_trees
    except ImportError:
        return None
    spec = sim.spec
    walker = TickWalker(spec)  # its compiled leaf predicates, so both evaluate the same regions
    bit = spec.memory_symbols[0]
    state = {"args": None, "active": None}

    class Leaf(py_trees.behaviour.Behaviour):
        def __init__(self, node):  # type: ignore[no-untyped-def]
            super().__init__(node.name)
            self.node = node

        def update(self):  # type: ignore[no-untyped-def]
            status = walker.leaf_status(self.node, state["args"])
            state["active"] = self.node
            return {"S": py_trees.common.Status.SUCCESS, "F": py_trees.common.Status.FAILURE,
                    "R": py_trees.common.Status.RUNNING}[status.value]

    def build(node):  # type: ignore[no-untyped-def]
        if node.is_leaf:
            return Leaf(node)
        cls = py_trees.composites.Sequence if node.kind == "sequence" else py_trees.composites.Selector
        return cls(node.name, memory=False, children=[build(c) for c in node.children])

    root = build(spec.root)
    root.setup_with_descendants()
    X = starts(sim, n)
    memory = [{bit: False} for _ in range(n)]
    start = time.perf_counter()
    for _ in range(steps):
        for i in range(n):
            memory[i] = walker.update_memory(X[i], memory[i])
            state["args"] = [float(v) for v in X[i]] + [memory[i][bit]]
            root.tick_once()
            leaf = state["active"]
            row = X[i:i + 1]
            U = sim.plant.saturate(sim.controllers(leaf.controller, row)) if leaf.controller else np.zeros((1, 1))
            X[i] = sim._rk4(row, U, 0.01, np.array([leaf.id]), None)[0]
    return n * steps / (time.perf_counter() - start)


def main() -> None:
    sim = Simulator(compile_tree(load_spec(SPEC)))
    print("specs/pendulum.yaml, RK4, dt = 0.01 s")
    rates = {}
    for n, steps in ((1, 400), (100, 200), (10_000, 30)):
        rate, share = batch_rate(sim, n, steps)
        rates[n] = rate
        machinery = share["memory"] + share["dispatch"]
        print(f"  btlang batch   N = {n:>6}: {rate:14,.0f} state-steps/s  (controllers {share['controllers']:5.1%}, "
              f"tree machinery (memory + dispatch) {machinery:5.1%}, plant RK4 {share['plant']:5.1%}; "
              f"controllers / (controllers + machinery) {share['controllers'] / (share['controllers'] + machinery):5.1%})")
    w = walker_rate(sim, 50, 20)
    print(f"  tick walker per state  (N = 50): {w:10,.0f} state-steps/s")
    p = py_trees_rate(sim, 50, 20)
    if p is None:
        print("  py_trees: not installed (pip install 'btlang[bench]')")
    else:
        print(f"  py_trees per state     (N = 50): {p:10,.0f} state-steps/s")
        print(f"  ratio btlang N = 10 000 / py_trees: {rates[10_000] / p:8,.0f} x   (goal >= 100x)")
    print(f"  ratio btlang N = 10 000 / tick walker: {rates[10_000] / w:8,.0f} x")


if __name__ == "__main__":
    main()
