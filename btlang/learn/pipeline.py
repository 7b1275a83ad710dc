"""``btlang train``'s pipeline: data, behavioral cloning, optional DAgger rounds, artifacts.

The stages live below it — :mod:`btlang.learn.train` (data and fitting), :mod:`btlang.learn.dagger` (the
rounds), :mod:`btlang.learn.evaluate_mlp` (the closed-loop score) — and this module composes them, so
that none of those imports another upwards.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import platform
import sys
import time
from collections.abc import Callable
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from btlang.learn.optimal import Problem
from btlang.learn.train import (PAPER, WALKS, Array, TrainResult, dataset_digest, generate_dataset, load_dataset, mirror,
                          save_dataset, to_mlp, train)
from btlang.mlp import Mlp
from btlang.output import write_file


def run_pipeline(*, features: Callable[[Array], Array], scale: float, out: Path, trajectories: int,
                 iterations: int, seed: int, workers: int, command: str, data_path: Path | None = None,
                 final_learning_rate: float | None = None, mirrored: bool = False,
                 split: str = "pairs", walks: int = WALKS, executor: Executor | None = None,
                 dagger: Any = None, evaluate: Callable[[Mlp], dict[str, Any]] | None = None,
                 spec: Any = None, controller: str | None = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Data, training, artifacts. ``split``: "pairs" is the paper's 90/10 of the pairs;
    "trajectories" holds out 10 % of the trajectories whole first (then 90/10 of the rest's pairs).
    ``dagger`` (a :class:`btlang.learn.dagger.DaggerSettings`) adds DAgger rounds after behavioral
    cloning, run on ``spec``'s tree with ``controller`` and compared by ``evaluate`` (closed loop);
    the best round's network is written."""
    wall = time.perf_counter()
    reused = data_path is not None and data_path.exists()
    if reused:
        assert data_path is not None
        data = load_dataset(data_path)
        if progress:
            progress(f"reusing the dataset {data_path}")
    else:
        data = generate_dataset(trajectories, seed, workers, u_max=scale, progress=progress, walks=walks,
                                executor=executor)
        if data_path is not None:
            save_dataset(data_path, data)
    # The paper trains on the pairs as generated. Mirror images double the data but make the
    # function to fit harder: with the paper's iterations they raised the test MSE from 2.05e-3 to
    # 5.02e-3 (seed 0, same dataset), so they are opt-in.
    states, controls = (mirror(data["states"], data["controls"]) if mirrored
                        else (data["states"], data["controls"]))
    groups = np.asarray(data["trajectory_index"], dtype=np.int64)
    if mirrored:
        groups = np.concatenate([groups, groups])  # a mirror image belongs to its trajectory
    X = features(states)
    if progress:
        progress(f"{data['trajectories']} trajectories ({data['solves']} solves), {len(controls)} pairs"
                 f"{' with mirror images' if mirrored else ''}, in {data['seconds']:.1f} s; training")
    result = train(X, controls, scale, iterations=iterations, seed=seed,
                   final_learning_rate=final_learning_rate, groups=groups if split == "trajectories" else None,
                   progress=progress)
    cloning, history, aggregated = result, None, data
    if dagger is not None:
        assert evaluate is not None and controller is not None and not mirrored
        result, aggregated, history = run_dagger_rounds(spec, controller, data, result, features, scale, dagger, evaluate,
                                                  workers, executor, progress)
    mlp = to_mlp(result, scale)
    out.parent.mkdir(parents=True, exist_ok=True)
    mlp.save(out)
    provenance = {
        "command": command, "seed": seed, "workers": workers,
        "trajectories": data["trajectories"], "solves": data["solves"],
        "pairs": int(len(controls)), "mirrored": mirrored, "pairs_generated": int(len(data["controls"])),
        "sampling_interval_s": 0.01, "horizon_s": float(Problem().horizon), "alpha": 0.0, "u_max": scale,
        "max_terminal_residual": data["max_residual"],
        "max_hamiltonian_spread": data["max_hamiltonian_spread"],
        "architecture": {"inputs": int(X.shape[1]), "hidden": [50, 50, 50], "activation": "softplus",
                         "output": f"{scale} * tanh"},
        "optimizer": {"name": "adam", "learning_rate": 1e-3, "final_learning_rate": final_learning_rate,
                      "schedule": "cosine" if final_learning_rate is not None else "constant",
                      "batch": 256, "iterations": iterations},
        "dataset": str(data_path) if data_path is not None else None, "dataset_reused": reused,
        "split": ("90/10 of the pairs (seeded permutation)" if split == "pairs" else
                  "10 % of the trajectories held out whole (seed + 1), then 90/10 of the remaining pairs"),
        "train_mse": cloning.train_mse, "test_mse": cloning.test_mse, "paper": PAPER,
        "heldout_trajectories": result.heldout,
        "data_sha256": dataset_digest(data["states"], data["controls"]),
        "walks": walks,
        "data_seconds": round(data["seconds"], 1), "train_seconds": round(cloning.seconds, 1),
        "wall_seconds": round(time.perf_counter() - wall, 1),
        "python": sys.version.split()[0], "numpy": np.__version__, "machine": platform.machine(),
    }
    if history is not None:
        kept = next(r for r in history if r["kept"])
        provenance["dagger"] = {
            "settings": dataclasses.asdict(dagger), "kept_round": kept["round"], "rounds": history,
            "pairs": int(len(aggregated["controls"])),
            "data_sha256": dataset_digest(aggregated["states"], aggregated["controls"]),
            "behavioral_cloning_heldout_trajectories": cloning.heldout,
            "seconds": round(sum(r.get("seconds", 0.0) for r in history), 1),
            "note": "train_mse/test_mse are behavioral cloning's (round 0, the paper's protocol); "
                    "heldout_trajectories and closed_loop are the kept round's"}
        provenance["closed_loop"] = kept["closed_loop"]
    write_file(out.with_suffix(".provenance.json"), json.dumps(provenance, indent=2) + "\n", "provenance file")
    return provenance


def run_dagger_rounds(spec: Any, controller: str, data: dict[str, Any], result: TrainResult,
                features: Callable[[Array], Array], scale: float, settings: Any,
                evaluate: Callable[[Mlp], dict[str, Any]], workers: int, executor: Executor | None,
                progress: Callable[[str], None] | None) -> tuple[TrainResult, dict[str, Any], list[dict[str, Any]]]:
    """DAgger's rounds, labelling on ``executor``, or on ``workers`` local processes."""
    import contextlib
    from concurrent.futures import ProcessPoolExecutor

    from btlang.learn.dagger import run_dagger

    local = executor is None and workers > 1
    with (ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) if local
          else contextlib.nullcontext(executor)) as pool:
        return run_dagger(spec=spec, controller=controller, data=data, result=result, features=features, scale=scale,
                          settings=settings, evaluate=evaluate, executor=pool, progress=progress)
