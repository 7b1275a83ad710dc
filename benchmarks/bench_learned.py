"""The learned leaf in closed loop: what the tree's time to G is made of, and how low it can go.

    python benchmarks/bench_learned.py [WEIGHTS ...]

For the repaired pendulum tree (specs/pendulum.yaml), with the shipped weights or each WEIGHTS
file given, from the start sets of docs/learning.md (200 states in B1, seed 1; 200 in S1', seed 2), prints:

- reached G / entered O for the tree and the learned controller alone, and the tree's mean time
  to G (the quantities of docs/learning.md's table, the same sampling as `btlang simulate --samples
  200 --compare`);
- the tree's time to G split by the leaf acting before G (safety, learned, model-based): the
  safety leaf's share does not depend on the learned leaf at all;
- a floor for imitation: the optimal swing-up the leaf is trained to imitate (from downright rest,
  fixed horizon, least control energy) enters G at a fixed time (solved here), so a leaf that
  imitates it perfectly cannot bring the tree's mean below mean(time before the learned leaf first
  acts) + that time. (A faster expert, say time-optimal, would lower the floor: it is the training
  target's floor, not the plant's.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from btlang.sim.campaign import plan
from btlang.check import Checker
from btlang.mlp import load_mlp
from btlang.learn.optimal import NOMINAL_COSTATE, NOMINAL_START, Problem, solve
from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec

SPEC = Path(__file__).resolve().parent.parent / "specs" / "pendulum.yaml"
SETS = (("B1", "O", True, 1, 150.0), ("S1'", "S1_in", False, 2, 150.0))


def optimal_time_to_goal(sim: Simulator) -> float:
    """When the optimal swing-up from downright rest (the training data's nominal start) enters G."""
    traj = solve(Problem(), NOMINAL_START, NOMINAL_COSTATE)
    assert traj is not None
    X = np.column_stack([traj.states, np.zeros(len(traj.states))])   # J: not in G's formula
    inside = sim.in_goal(X)
    return float(traj.times[np.argmax(inside)])


def measure(spec_path: Path, weights: Path | None) -> None:
    spec = load_spec(spec_path)
    if weights is not None:
        spec = spec.with_mlp("u_DD", load_mlp(weights))
    sim = Simulator(compile_tree(spec))
    checker = Checker(spec, samples=10)
    floor = optimal_time_to_goal(sim)
    print(f"weights: {weights or 'shipped'}; the optimal swing-up from downright rest enters G at {floor:.2f} s")
    for name, region, complement, seed, t_max in SETS:
        predicate = ~spec.regions[region] if complement else spec.regions[region]
        (chunk,) = plan(200, seed)    # the starts `btlang simulate --samples 200 --seed S` draws
        X0 = checker.sample(predicate, chunk.size, chunk.seed)
        tree = sim.run(X0, t_max, 0.01, record=True)
        alone = sim.run(X0, t_max, 0.01, only="u_DD")
        leaf, t = tree.trace["leaf"], tree.trace["t"]
        reached = ~np.isnan(tree.time_to_goal)
        before = t[:, None] < np.where(reached, tree.time_to_goal, np.inf)[None, :]
        shares = {node.name: float(((leaf == node.id) & before).sum(axis=0).mean() * 0.01) for node in spec.leaves
                  if node.controller is not None}
        learned = next(node.id for node in spec.leaves if node.controller == "u_DD")
        acts = leaf == learned
        first = np.where(acts.any(axis=0), t[np.argmax(acts, axis=0)], np.nan)
        print(f"  {name} ({len(X0)} starts, seed {seed}, {t_max:.0f} s): tree reached G {int(reached.sum())}, "
              f"entered O {int(tree.entered_unsafe.sum())}, mean time to G "
              f"{np.nanmean(tree.time_to_goal):.1f} s; u_DD alone reached G "
              f"{int((~np.isnan(alone.time_to_goal)).sum())}, entered O {int(alone.entered_unsafe.sum())}")
        print("    tree's time before G by leaf (mean s): " + ", ".join(f"{k} {v:.1f}" for k, v in shares.items()))
        if np.isfinite(first).any():
            print(f"    the learned leaf first acts at {np.nanmean(first):.1f} s on average: imitating the optimal "
                  f"swing-up perfectly would bring the tree's mean to {np.nanmean(first) + floor:.1f} s at best")


def main() -> None:
    paths: list[Path | None] = [Path(p) for p in sys.argv[1:]] or [None]
    for weights in paths:
        measure(SPEC, weights)


if __name__ == "__main__":
    main()
