"""How well a trained controller generalizes, measured where it matters: on optimal
trajectories from a seed the training never saw, whole trajectories at a time.

The paper's 90/10 split is of the state–control *pairs*, sampled every 0.01 s along each
trajectory, so almost every test pair has a training neighbour a few milliseconds away; its test
MSE says little about states the network has not seen. Here a fresh set of trajectories is solved
(the same Pontryagin shooting as the training data, another seed) and the network's squared error
on u is reported overall, per trajectory (quantiles), and by where along a trajectory it sits.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.learn.train import generate_dataset

Array = NDArray[np.float64]
EARLY_SWING_S = 2.0     # the first seconds of a swing-up from near downright
SAMPLING_S = 0.01       # pairs are recorded every 0.01 s along each trajectory


def fresh_trajectory_error(predict: Callable[[Array], Array], features: Callable[[Array], Array], scale: float,
                           trajectories: int, seed: int, workers: int = 2,
                           progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """MSE(u) of ``predict`` on ``trajectories`` fresh optimal trajectories from ``seed``."""
    start = time.perf_counter()
    data = generate_dataset(trajectories, seed, workers, u_max=scale, progress=progress)
    states, controls, index = data["states"], data["controls"].ravel(), data["trajectory_index"]
    error = (predict(features(states)).ravel() - controls) ** 2
    per_trajectory = np.array([error[index == k].mean() for k in range(data["trajectories"])])
    # Position along each trajectory: pairs are consecutive within a trajectory.
    first = np.r_[0, np.flatnonzero(np.diff(index)) + 1]
    position = np.arange(len(index)) - np.repeat(first, np.diff(np.r_[first, len(index)]))
    t = position * SAMPLING_S
    up = np.abs(np.arctan2(np.sin(states[:, 2]), np.cos(states[:, 2]))) < 0.5
    saturated = np.abs(controls) >= 0.99 * scale
    phases = {"early swing (t < 2 s)": t < EARLY_SWING_S, "saturated (|u| ≥ 0.99 u_max)": saturated & ~up,
              "near upright (|θ| < 0.5)": up}
    phases["elsewhere"] = ~np.logical_or.reduce(list(phases.values()))
    return {
        "seed": seed, "trajectories": int(data["trajectories"]), "pairs": int(len(controls)),
        "solves": int(data["solves"]), "mse": float(error.mean()),
        "per_trajectory_mse": {q: float(np.quantile(per_trajectory, p)) for q, p in
                               (("median", 0.5), ("p90", 0.9), ("max", 1.0))},
        "by_phase": {name: {"share_of_pairs": float(mask.mean()),
                            "mse": float(error[mask].mean()) if mask.any() else None}
                     for name, mask in phases.items()},
        "seconds": round(time.perf_counter() - start, 1),
    }


def closed_loop(spec: Any, controller: str, weights: Any, starts: int, seed: int, t_max: float) -> dict[str, Any]:
    """The learned controller in closed loop, where its design is meant to pay off: alone
    and inside the tree, from the same fixed starts near downright rest (S1') and in B1 = Oᶜ.
    ``weights`` is the trained network (it replaces the one the spec points to). Rates of reaching
    G, being in G at the end and entering O; the mean time to G; the mean cost J at t_max."""
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator

    g = spec.guarantees
    if g is None or g.unsafe is None or g.goal is None:
        return {"skipped": "the spec names no guarantees.unsafe and goal"}
    spec = spec.with_mlp(controller, weights)
    sim = Simulator(compile_tree(spec))
    cost = [j for j, st in enumerate(spec.states.values()) if st.cost]
    out: dict[str, Any] = {"seed": seed, "starts": starts, "t_max": t_max}
    for name, X0 in start_sets(spec, starts, seed).items():
        if len(X0) == 0:
            out[name] = {"starts": 0}
            continue
        rows = {}
        for run, only in (("tree", None), (f"{controller} alone", controller)):
            res = sim.run(X0, t_max, 0.01, only=only)
            reached = ~np.isnan(res.time_to_goal)
            rows[run] = {"reached_goal": int(reached.sum()), "in_goal_at_end": int(res.in_goal_at_end.sum()),
                         "entered_unsafe": int(res.entered_unsafe.sum()),
                         "time_to_goal_mean": float(res.time_to_goal[reached].mean()) if reached.any() else None,
                         "cost_at_end_mean": float(res.final[:, cost[0]].mean()) if cost else None}
        out[name] = {"starts": int(len(X0)), **rows}
    return out


def start_sets(spec: Any, starts: int, seed: int) -> dict[str, Array]:
    """The fixed start sets of the closed-loop measures: ``starts`` states near downright rest
    (the safety leaf's inner success region S1', seed) and in B1 = Oᶜ (seed + 1)."""
    from btlang.check import Checker

    g = spec.guarantees
    checker = Checker(spec, samples=10)
    safety = next((leaf for leaf in spec.leaves if leaf.success is not None
                   and hasattr(leaf.success, "inner")), None)
    sets = {"B1": ~spec.regions[g.unsafe]}
    if safety is not None:
        sets = {"near downright (S1')": safety.success.inner.predicate, **sets}  # type: ignore[union-attr]
    out: dict[str, Array] = {}
    for k, (name, region) in enumerate(sets.items()):
        X0 = checker.sample(region, starts, seed + k)
        if len(X0) < starts and k == 0 and g.safety_equilibrium:
            # S1' a single point (the literal paper): a box of 1 % of the domain around it instead.
            X0, name = _around(spec, checker, g.safety_equilibrium, starts, seed + k), "near the safety equilibrium"
        out[name] = X0
    return out


def _around(spec: Any, checker: Any, point: dict[str, Any], n: int, seed: int) -> Array:
    """n states uniform in a box of 1 % of the domain's widths around ``point`` (cost states 0)."""
    assert checker.domain is not None
    lo, hi = checker.domain.float_box
    centre = np.array([float(point.get(name, 0.0)) for name in spec.states])
    half = 0.005 * np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    X = np.random.default_rng(seed).uniform(centre - half, centre + half, (n, len(centre)))
    for j, st in enumerate(spec.states.values()):
        if st.cost:
            X[:, j] = 0.0
    return np.clip(X, lo, hi)
