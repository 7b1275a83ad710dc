"""Data aggregation for the learned leaf (DAgger, Ross, Gordon & Bagnell 2011).

Behavioral cloning fits the optimal controller on the states the *optimal* trajectories visit;
the network, run in closed loop, drifts to states that no trajectory came near, where its error is
~100× the pair-split figure. DAgger labels the states the network itself visits and retrains:

1. **Collect**: run the current network in closed loop from fixed seeded starts inside the tree
   (near downright rest and in B1: the safety leaf keeps those runs in K, the paper's way of using
   an unreliable controller) and alone from B1 (``alone``: without its own states the network
   forgets how to reach G alone, measured below). Keep the states where the network acts and the
   goal has not been reached yet (alone: while in B1).
2. **Label**: for each kept state x (a seeded subsample), find the dataset pair nearest in the
   network's input space; it carries the optimal costate λ and the time to go τ of its trajectory.
   Solve the optimal-control problem from x over the horizon τ (so the label is the optimal
   control *at the same phase* as the data around it, the convention behavioral cloning learned),
   by continuation along the straight path from the pair's state to x, each step warm-started by
   the last (the first at λ); a path that fails stops where it is, and the furthest state solved
   is labelled instead ("part way"), which widens the data towards x for the next round. Keep
   the first ``keep_s`` seconds of each solved trajectory: the visited state and its optimal
   continuation. A state whose first step fails is counted, not labelled.
3. **Retrain**: continue Adam from the current weights on the aggregated pairs (the input
   normalization stays the base data's, the held-out trajectories stay out), then measure in
   closed loop on starts of another seed.

The rounds' networks are compared by those closed-loop measures, never by a pair MSE, and the
best is kept (round 0, plain behavioral cloning, included).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.learn.optimal import Problem, solve

Array = NDArray[np.float64]
SAMPLING_S = 0.01
MAX_STEP = 0.5          # continuation step, in the scaled input space of :func:`_input_space`
MAX_STEPS = 8           # solves per labelled state at most: a state further out is labelled part way
MIN_TIME_TO_GO = 2.0                    # a shorter horizon from an off-trajectory state is rarely feasible


@dataclass(frozen=True)
class DaggerSettings:
    rounds: int = 4
    starts: int = 100             # rollout starts per start set and round
    labels: int = 400             # states labelled per round
    rollout_s: float = 40.0       # closed-loop rollout length
    keep_s: float = 2.0           # seconds of each labelled trajectory added to the data
    iterations: int = 60_000      # Adam iterations per round (continuing from the current weights)
    # Also collect from the controller alone in B1, not only inside the tree: with the tree's
    # states only, the rounds speed the tree up but the controller alone forgets how to reach G
    # from B1 (the states the tree never lets it visit leave its data).
    alone: bool = True
    seed: int = 0


# --- labelling --------------------------------------------------------------------------------------
def _input_space(states: Array) -> Array:
    """(y, v, sin θ, cos θ, ω) with y and v scaled to the angle's range: where "nearest" is measured."""
    y, v, theta, omega = states.T
    return np.column_stack([y / 5.0, v / 2.0, np.sin(theta), np.cos(theta), omega / 2.0])


def anchors(data: dict[str, Any], states: Array) -> tuple[Array, Array, Array]:
    """For each state, the nearest dataset pair's state, costate and time to go."""
    from scipy.spatial import cKDTree

    keep = data["time_to_go"] >= MIN_TIME_TO_GO
    index = np.flatnonzero(keep)
    _, nearest = cKDTree(_input_space(data["states"][index])).query(_input_space(states))
    rows = index[nearest]
    return data["states"][rows], data["costates"][rows], data["time_to_go"][rows]


def label_states(targets: Array, anchor_states: Array, anchor_costates: Array, anchor_tau: Array,
                 u_max: float, keep_s: float) -> list[dict[str, Any] | None]:
    """Optimal trajectories from each target state (see the module's step 2); None where the first
    continuation step fails. A task on the executor: depends on its arguments only."""
    out: list[dict[str, Any] | None] = []
    keep = max(1, int(round(keep_s / SAMPLING_S)))
    for x, x_a, lam, tau in zip(targets, anchor_states, anchor_costates, anchor_tau):
        problem = Problem(u_max=u_max, horizon=float(tau))
        # The target is moved to the anchor's branch of θ: the dynamics are 2π-periodic in θ, and
        # the anchor's costate steers to the upright rest of its own branch, θ = 0.
        x = x.copy()
        x[2] -= 2 * np.pi * np.round((x[2] - x_a[2]) / (2 * np.pi))
        # Continuation: a straight path from the anchor to x in steps of at most MAX_STEP in the
        # input space, each solve warm-started by the last; the first failure ends the path, and
        # the furthest state solved is labelled (part way).
        steps = int(np.ceil(np.max(np.abs(_input_space(x[None]) - _input_space(x_a[None]))) / MAX_STEP))
        found = None
        guess = lam
        for k in range(1, min(max(steps, 1), MAX_STEPS) + 1):
            candidate = x if k == steps else x_a + (k / steps) * (x - x_a)
            traj = solve(problem, candidate, guess)
            if traj is None:
                break
            found, guess = traj, traj.costate0
        if found is None:
            out.append(None)
            continue
        reached = bool(np.allclose(found.x0, x))
        out.append({"states": found.states[:keep], "controls": found.controls[:keep],
                    "costates": found.costates[:keep], "time_to_go": found.horizon - found.times[:keep],
                    "reached_target": reached, "residual": found.residual})
    return out


def label(data: dict[str, Any], targets: Array, u_max: float, keep_s: float, executor: Executor | None,
          chunk: int = 25) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """Labels for ``targets`` in chunks (on ``executor`` when given), in target order."""
    from btlang.sim.workers import run_tasks

    x_a, lam, tau = anchors(data, targets)
    tasks = [(targets[k:k + chunk], x_a[k:k + chunk], lam[k:k + chunk], tau[k:k + chunk], u_max, keep_s)
             for k in range(0, len(targets), chunk)]
    parts = run_tasks(executor, label_states, tasks, lambda k: f"DAgger labels {k * chunk}–{(k + 1) * chunk - 1}")
    found = [r for part in parts for r in part if r is not None]
    counts = {"targets": int(len(targets)), "solved_at_target": sum(r["reached_target"] for r in found),
              "solved_part_way": sum(not r["reached_target"] for r in found),
              "failed": int(len(targets)) - len(found)}
    return found, counts


def aggregate(data: dict[str, Any], labelled: list[dict[str, Any]], first_index: int) -> dict[str, Any]:
    """The dataset with the labelled pieces appended, each a trajectory of its own index."""
    if not labelled:
        return data
    out = dict(data)
    for key in ("states", "controls", "costates", "time_to_go"):
        out[key] = np.concatenate([data[key], *[np.asarray(r[key]) for r in labelled]])
    out["trajectory_index"] = np.concatenate(
        [data["trajectory_index"], *[np.full(len(r["controls"]), first_index + i) for i, r in enumerate(labelled)]])
    return out


# --- collecting ------------------------------------------------------------------------------------
def visited_states(spec: Any, controller: str, mlp: Any, starts: int, seed: int, t_max: float,
                   count: int, alone: bool = True) -> tuple[Array, dict[str, int]]:
    """``count`` states (seeded subsample, as (y, v, θ, ω)) where ``controller`` acts before the goal
    is reached: inside the tree from near downright rest and from B1 (and alone from B1, in B1, with
    ``alone``)."""
    from btlang.learn.evaluate_mlp import start_sets
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator

    spec = spec.with_mlp(controller, mlp)
    sim = Simulator(compile_tree(spec))
    leaf_ids = [leaf.id for leaf in spec.leaves if leaf.controller == controller]
    columns = [list(spec.states).index(s) for s in ("y", "v", "theta", "omega")]
    pools: list[Array] = []
    sources: dict[str, int] = {}
    for name, X0 in start_sets(spec, starts, seed).items():
        runs = [("tree", None)] + ([("alone", controller)] if name == "B1" and alone else [])
        for run, only in runs:
            res = sim.run(X0, t_max, SAMPLING_S, only=only, record=True)
            x, t = res.trace["x"], res.trace["t"]
            before_goal = t[:, None] < np.where(np.isnan(res.time_to_goal), np.inf, res.time_to_goal)[None, :]
            flat = x.reshape(-1, x.shape[2])
            finite = np.all(np.isfinite(flat), axis=1)
            # The tree's states where the leaf acts; the controller alone's while it is still in B1.
            acting = (np.isin(res.trace["leaf"], leaf_ids).ravel() if only is None
                      else ~sim.in_unsafe(np.where(finite[:, None], flat, 0.0)))
            mask = before_goal.ravel() & acting & finite
            states = flat[mask][:, columns]
            sources[f"{run} from {name}"] = int(len(states))
            pools.append(states)
    # An equal share from each source: the controller alone acts at every step, the tree's leaf
    # only part of the time, and a pooled subsample would be the alone runs' almost only.
    rng = np.random.default_rng(seed)
    picked = []
    for k, states in enumerate(pools):
        share = count // len(pools) + (1 if k < count % len(pools) else 0)
        rows = (rng.choice(len(states), size=min(share, len(states)), replace=False) if len(states)
                else np.zeros(0, dtype=np.int64))
        picked.append(states[np.sort(rows)])
    return (np.concatenate(picked) if picked else np.zeros((0, 4))), sources


# --- the loop --------------------------------------------------------------------------------------
REACH_BAR = 0.9   # the controller alone should reach G from 90 % of the starts of each set


def _start_sets(loop: dict[str, Any]) -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """(set name, its rows, the controller-alone row) for each start set a closed loop measured."""
    return [(name, rows, next(v for k, v in rows.items() if k.endswith(" alone")))
            for name, rows in loop.items() if isinstance(rows, dict) and "tree" in rows]


def score(loop: dict[str, Any]) -> tuple[float, float]:
    """What the rounds are compared by: first the share of starts from which the controller alone
    reaches G, counted up to REACH_BAR in each start set (past the bar, reaching more is not worth
    a slower tree); then the tree's mean time to G summed over the sets (less is better)."""
    reached, time_to_goal = 0.0, 0.0
    for _, rows, alone in _start_sets(loop):
        if rows["starts"]:
            reached += min(alone["reached_goal"] / rows["starts"], REACH_BAR)
            time_to_goal += rows["tree"]["time_to_goal_mean"] or float("inf")
    return reached, -time_to_goal


def run_dagger(*, spec: Any, controller: str, data: dict[str, Any], result: Any, features: Callable[[Array], Array],
               scale: float, settings: DaggerSettings, evaluate: Callable[[Any], dict[str, Any]],
               executor: Executor | None, progress: Callable[[str], None] | None = None
               ) -> tuple[Any, dict[str, Any], list[dict[str, Any]]]:
    """DAgger rounds from the behavioral-cloning ``result``; returns the best training result, the
    aggregated data, and one record per round (round 0 is the starting network)."""
    from btlang.learn.train import to_mlp, train

    say = progress or (lambda message: None)
    history: list[dict[str, Any]] = []
    loop = evaluate(to_mlp(result, scale))
    history.append({"round": 0, "pairs": int(len(data["controls"])), "heldout_trajectories": result.heldout,
                    "closed_loop": loop, "score": score(loop)})
    best, best_round = result, 0
    say(f"DAgger round 0 (behavioral cloning): {_describe(loop)}")
    for r in range(1, settings.rounds + 1):
        start = time.perf_counter()
        targets, sources = visited_states(spec, controller, to_mlp(result, scale), settings.starts,
                                          settings.seed * 1000 + 200 + r, settings.rollout_s, settings.labels,
                                          settings.alone)
        say(f"DAgger round {r}: labelling {len(targets)} visited states")
        labelled, counts = label(data, targets, scale, settings.keep_s, executor)
        data = aggregate(data, labelled, int(data["trajectory_index"].max()) + 1)
        groups = data["trajectory_index"] if result.held_groups is not None else None
        result = train(features(data["states"]), data["controls"], scale, iterations=settings.iterations,
                       seed=settings.seed + r, initial=result, groups=groups)
        loop = evaluate(to_mlp(result, scale))
        record = {"round": r, "sources": sources, "labels": counts, "pairs": int(len(data["controls"])),
                  "heldout_trajectories": result.heldout,
                  "seconds": round(time.perf_counter() - start, 1), "closed_loop": loop, "score": score(loop)}
        history.append(record)
        if score(loop) > history[best_round]["score"]:
            best, best_round = result, r
        say(f"DAgger round {r}: {counts['solved_at_target']} labelled at the state, {counts['solved_part_way']} "
            f"part way, {counts['failed']} failed; {_describe(loop)} ({record['seconds']:.0f} s)")
    for record in history:
        record["kept"] = record["round"] == best_round
        record["score"] = list(record["score"])
    return best, data, history


def _describe(loop: dict[str, Any]) -> str:
    parts = []
    for name, rows, alone in _start_sets(loop):
        mean = rows["tree"]["time_to_goal_mean"]
        parts.append(f"{name}: alone reached G {alone['reached_goal']}/{rows['starts']}, tree mean time to G "
                     + (f"{mean:.1f} s" if mean is not None else "—"))
    return "; ".join(parts)
