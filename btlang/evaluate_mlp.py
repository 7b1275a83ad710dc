"""How well a trained controller generalizes, measured where it matters (#16): on optimal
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

from btlang.train import generate_dataset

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
