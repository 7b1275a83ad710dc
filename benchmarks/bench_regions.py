"""Region compiler and dispatcher benchmarks, measured side by side in one run.

    python benchmarks/bench_regions.py

1. Dispatcher vs reference tick walker on the pendulum tree, N = 10 000 states (goal ≥ 100×).
2. Compile time and dispatch cost for random trees of 10, 50 and 200 nodes (goal: ≤ 2 s to
   compile 200 nodes; dispatch cost about linear in the number of leaves).
3. Big trees: generated trees of 100, 300 and 1 000 nodes, leaves with atoms of their own
   and leaves that all name two shared regions: compile time and its growth per node (goal:
   1 000 nodes ≤ 1 s, per-node time from 100 to 1 000 nodes grows ≤ 1.5×), and `btlang regions`
   on the 1 000-node tree as a user runs it, three fresh processes (goal ≤ 2 s), with its output size.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from sympy.core.cache import clear_cache

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from btlang.regions.dispatch import Dispatcher  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.regions.semantics import TickWalker  # noqa: E402
from btlang.lang.spec import load_spec  # noqa: E402
from helpers import sized_tree, spec_from_data, system  # noqa: E402


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def pendulum() -> None:
    spec = load_spec(ROOT / "specs" / "pendulum_paper.yaml")
    compiled = compile_tree(spec)
    dispatcher, walker = Dispatcher(compiled), TickWalker(spec)
    rng = np.random.default_rng(0)
    n = 10_000
    X = np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-25, 25, n), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(-10, 10, n), rng.uniform(0, 60, n)])
    M = rng.random((n, 1)) < 0.5
    bit = spec.memory_symbols[0]
    t_dispatch = best_of(lambda: dispatcher.active(X, M), repeat=20)
    t_walk = best_of(lambda: [walker.tick(X[i], {bit: bool(M[i, 0])}) for i in range(n)], repeat=2)
    print("pendulum tree, N = 10 000 states")
    print(f"  dispatcher   {n / t_dispatch:14,.0f} states/s")
    print(f"  tick walker  {n / t_walk:14,.0f} states/s")
    print(f"  ratio        {t_walk / t_dispatch:14,.0f} x   (goal >= 100x)")


def random_tree(target_nodes: int, rng: np.random.Generator) -> dict:
    counter = [0]

    def node(depth: int, budget: int) -> dict:
        counter[0] += 1
        if budget <= 1 or depth >= 6:
            k = counter[0]
            return {"action": f"a{k}", "controller": "c", "success": f"x1 + {rng.integers(-3, 4)}*x2 > {rng.integers(-2, 3)}",
                    "failure": f"x1 - x2 < {rng.integers(-9, -4)}"}
        kids = int(rng.integers(2, 5))
        share = max(1, (budget - 1) // kids)
        kind = "sequence" if depth % 2 == 0 else "fallback"
        return {kind: [node(depth + 1, share) for _ in range(kids)]}

    return node(0, target_nodes)


def scaling() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(-5, 5, (10_000, 2))
    print("random trees: compile and dispatch (N = 10 000 states)")
    print(f"  {'nodes':>6} {'leaves':>7} {'compile s':>10} {'dispatch ms':>12} {'us per leaf':>12}")
    for target in (10, 50, 200):
        data = {"btlang": 1, "system": system({"x1": {}, "x2": {}}), "controllers": {"c": "0"},
                "tree": random_tree(target, rng)}
        spec = spec_from_data(data)
        start = time.perf_counter()
        compiled = compile_tree(spec)
        t_compile = time.perf_counter() - start
        dispatcher = Dispatcher(compiled)
        t_dispatch = best_of(lambda: dispatcher.active(X), repeat=5)
        leaves = len(spec.leaves)
        print(f"  {len(spec.nodes):>6} {leaves:>7} {t_compile:>10.3f} {t_dispatch * 1e3:>12.2f} "
              f"{t_dispatch * 1e6 / leaves:>12.1f}")


# One `btlang regions` in a fresh process, timed by phase: what the command's time is made of.
PHASES = r"""
import gc, json, sys, time
start = time.perf_counter()
from btlang import cli
tuned = sys.argv[2] == "tuned"
if tuned:
    gc.set_threshold(*cli.GC_THRESHOLDS)  # as the entry point (cli.run) does
spent = [0.0, 0.0]
def clock(phase, info):
    if phase == "start":
        spent[1] = time.perf_counter()
    else:
        spent[0] += time.perf_counter() - spent[1]
gc.callbacks.append(clock)
marks = {}
def mark(name):
    marks[name] = time.perf_counter()
import sympy
mark("import sympy")
from btlang.regions import render
from btlang.lang.loader import load_document
from btlang.regions import compile_tree
from btlang.lang.spec import resolve
mark("import the rest")
from btlang.lang.grammar import parser
parser()
mark("parser tables")
loaded = load_document(sys.argv[1])
mark("YAML")
spec = resolve(loaded)
mark("expressions")
compiled = compile_tree(spec)
mark("compile")
text = render.regions_text(compiled, "abstract")
mark("print")
if tuned:
    gc.freeze()  # as the entry point does
times, last = {}, start
for name, at in marks.items():
    times[name], last = at - last, at
times["(of which cycle collection)"] = spent[0]
sys.stdout.write(json.dumps({"phases": times, "inside": last - start, "chars": len(text)}))
"""


def command_phases(path: Path, cwd: str) -> str:
    """The phases of one command with the entry point's collector settings and, side by side,
    with Python's defaults (what `main()` alone would see)."""
    import json
    import subprocess

    lines = []
    for mode in ("tuned", "default"):
        start = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", PHASES, str(path), mode], check=True, capture_output=True,
                             cwd=cwd).stdout
        wall = time.perf_counter() - start
        report = json.loads(out)
        parts = ", ".join(f"{name} {t:.2f}" for name, t in report["phases"].items())
        label = "as `btlang` runs" if mode == "tuned" else "default collector"
        lines.append(f"    by phase, {label} (s): {parts}; start-up and shutdown "
                     f"{wall - report['inside']:.2f}; wall {wall:.2f}")
    return "\n".join(lines)


def big_trees() -> None:
    import subprocess
    import tempfile

    import yaml

    print("big generated trees: compile (best of 3, sympy's cache cleared before each) and `btlang regions` (fastest-slowest of 3 fresh processes)")
    print(f"  {'leaves':>14} {'nodes':>6} {'compile s':>10} {'ms/node':>8} {'regions s':>10} {'output kB':>10}")
    for label, shared in (("own atoms", ()), ("2 shared", ("A", "B"))):
        per_node = {}
        for nodes in (100, 300, 1000):
            data = {"btlang": 1, "system": system({"x1": {}, "x2": {}}), "controllers": {"c": "0"},
                    "tree": sized_tree(nodes, np.random.default_rng(1), shared)}
            if shared:
                data["regions"] = {"A": "x1 > 0", "B": "x2 > 1"}
            spec = spec_from_data(data)
            # Each compile starts with sympy's cache empty, as in a fresh process: a warm cache
            # holds all of a 100-node tree's objects but not a 1 000-node tree's, which made the
            # small tree look faster per node than a user ever sees it.
            t_compile = best_of(lambda: (clear_cache(), compile_tree(spec)), repeat=3)
            per_node[nodes] = t_compile / nodes
            t_cli, size, phases = "", float("nan"), ""
            if nodes == 1000:
                with tempfile.TemporaryDirectory() as tmp:
                    path = Path(tmp) / "big.yaml"
                    path.write_text(yaml.safe_dump(data, sort_keys=False))
                    runs = []
                    for _ in range(3):  # three fresh processes: the machine's speed drifts between runs
                        start = time.perf_counter()
                        out = subprocess.run([sys.executable, "-m", "btlang", "regions", str(path)], check=True,
                                             capture_output=True, cwd=tmp).stdout
                        runs.append(time.perf_counter() - start)
                    t_cli, size = f"{min(runs):.2f}-{max(runs):.2f}", len(out) / 1e3
                    phases = command_phases(path, tmp)
            print(f"  {label:>14} {nodes:>6} {t_compile:>10.3f} {t_compile / nodes * 1e3:>8.2f} {t_cli:>10} "
                  f"{size:>10.0f}")
            if phases:
                print(phases)
        print(f"  {label}: per-node compile time, 1 000 vs 100 nodes: {per_node[1000] / per_node[100]:.2f}x "
              "(goal <= 1.5x)")


if __name__ == "__main__":
    pendulum()
    scaling()
    big_trees()
