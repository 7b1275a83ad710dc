"""DAgger for the learned leaf: labels of visited states, aggregation, rounds kept by the
closed-loop measures, and the quick end-to-end run through ``btlang train --dagger``."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from btlang.cli import main
from btlang.learn.dagger import MIN_TIME_TO_GO, aggregate, anchors, label_states, score
from btlang.learn.optimal import NOMINAL_COSTATE, NOMINAL_START, Problem, solve
from btlang.learn.train import TrainResult, train

from conftest import SPECS


@pytest.fixture(scope="module")
def nominal():
    """The nominal swing-up as a one-trajectory dataset (states, costates, time to go per pair)."""
    traj = solve(Problem(), NOMINAL_START, NOMINAL_COSTATE)
    assert traj is not None
    return {"states": traj.states, "controls": traj.controls, "costates": traj.costates,
            "time_to_go": traj.horizon - traj.times, "trajectory_index": np.zeros(len(traj.controls), int)}


def _end_state(x0: np.ndarray, lam0: np.ndarray, horizon: float) -> np.ndarray:
    sol = Problem(horizon=horizon).integrate(x0, lam0)
    return sol.y[:4, -1]


def test_a_visited_state_is_labelled_by_an_optimal_solve_at_the_data_s_phase(nominal) -> None:
    """A state off the nominal trajectory 3 s in: the label is the optimal control from that very
    state over the remaining horizon of the nearest pair, and that solution reaches upright rest."""
    k = 300
    x = nominal["states"][k] + np.array([0.05, -0.03, 0.04, 0.02])
    x_a, lam, tau = anchors(nominal, x[None])
    assert tau[0] == pytest.approx(nominal["time_to_go"][k], abs=0.05)
    (found,) = label_states(x[None], x_a, lam, tau, 2.0, 2.0)
    assert found is not None and found["reached_target"]
    np.testing.assert_allclose(found["states"][0], x, atol=1e-12)
    assert len(found["controls"]) == 200                       # keep_s = 2 s at 0.01 s
    # Re-derive independently: integrate state and costate from the label's start and check the end.
    lam0 = found["costates"][0]
    assert np.max(np.abs(_end_state(x, lam0, float(found["time_to_go"][0])))) < 1e-7
    z0 = np.concatenate([x, lam0])
    assert found["controls"][0] == pytest.approx(float(Problem().control(z0)))
    # A different state gets a different control: the label is not the anchor's.
    assert abs(found["controls"][0] - nominal["controls"][k]) > 1e-4


def test_the_angle_branch_of_a_visited_state_does_not_change_its_label(nominal) -> None:
    """θ and θ ± 2π are the same pendulum: the label is the same (it once was a failed solve)."""
    x = nominal["states"][200] + np.array([0.02, 0.0, -0.03, 0.01])
    shifted = x + np.array([0.0, 0.0, -2 * math.pi, 0.0])
    labels = []
    for target in (x, shifted):
        x_a, lam, tau = anchors(nominal, target[None])
        (found,) = label_states(target[None], x_a, lam, tau, 2.0, 1.0)
        assert found is not None and found["reached_target"]
        labels.append(found["controls"])
    np.testing.assert_allclose(labels[0], labels[1], atol=1e-7)


def test_anchors_never_take_the_last_seconds_of_a_trajectory(nominal) -> None:
    """Near the end the remaining horizon is too short to steer an off-trajectory state home."""
    end = nominal["states"][-1][None]
    _, _, tau = anchors(nominal, end)
    assert tau[0] >= MIN_TIME_TO_GO


def _assert_an_honest_label(found, x: np.ndarray, x_a: np.ndarray) -> None:
    """What holds of any label, whichever course the solver took: its first state lies on the
    straight path from the anchor to x, it says whether it is x itself, and it is optimal from that
    state (its own state and costate, integrated independently, reach upright rest)."""
    x0 = found["states"][0]
    assert found["reached_target"] == bool(np.allclose(x0, x))
    direction = (x - x_a) / np.linalg.norm(x - x_a)
    offset = x0 - x_a
    np.testing.assert_allclose(offset, (offset @ direction) * direction, atol=1e-9)
    assert 0.0 < offset @ direction <= np.linalg.norm(x - x_a) * (1 + 1e-12)
    assert np.max(np.abs(_end_state(x0, found["costates"][0], float(found["time_to_go"][0])))) < 1e-7


def test_a_state_out_of_reach_is_labelled_part_way_or_not_at_all(nominal) -> None:
    """Far from every pair (30 m down the track, 8 m/s), the continuation fails somewhere: at its
    first step (no label) or a few steps out (a part-way label). Which of the two depends on the
    rounding of the matrix kernels (the path is numerically delicate), so only what holds of
    either is asserted: never a label at the target, and any label is an optimal solution from the
    state it names. The continuation's stopping rule itself is tested below on a robust path."""
    x = np.array([30.0, 8.0, 3.0, 0.0])
    x_a, lam, tau = anchors(nominal, x[None])
    (found,) = label_states(x[None], x_a, lam, tau, 2.0, 1.0)
    if found is not None:
        assert not found["reached_target"]
        _assert_an_honest_label(found, x, x_a[0])


def test_the_first_failed_continuation_step_ends_the_path_at_the_last_solved_state(nominal, monkeypatch) -> None:
    """The stopping rule on a path whose every step is robust: continuation steps of 0.01 (in the
    scaled input space) from a converged pair towards a state ~0.04 away, so each solve starts from
    a costate that already nearly solves it. A single failure injected at the third solve (the real
    solver does the others) leaves the label at the second step's state; a failure at the first leaves
    no label; with none, the label is the target's."""
    import btlang.learn.dagger as dagger

    monkeypatch.setattr(dagger, "MAX_STEP", 0.01)
    k = 300
    x = nominal["states"][k] + np.array([0.1, -0.05, 0.04, 0.02])
    x_a, lam, tau = anchors(nominal, x[None])
    steps = int(np.ceil(np.max(np.abs(dagger._input_space(x[None]) - dagger._input_space(x_a))) / 0.01))
    assert steps >= 4

    def failing_from(n: int):
        calls = {"n": 0}

        def solve_until_failure(*args, **kwargs):
            calls["n"] += 1
            return None if calls["n"] == n else solve(*args, **kwargs)   # one failure, then the real solver
        return solve_until_failure

    monkeypatch.setattr(dagger, "solve", failing_from(3))
    (part,) = label_states(x[None], x_a, lam, tau, 2.0, 1.0)
    assert part is not None and not part["reached_target"]
    np.testing.assert_allclose(part["states"][0], x_a[0] + (2 / steps) * (x - x_a[0]), atol=1e-12)
    _assert_an_honest_label(part, x, x_a[0])

    monkeypatch.setattr(dagger, "solve", failing_from(1))
    assert label_states(x[None], x_a, lam, tau, 2.0, 1.0) == [None]

    monkeypatch.setattr(dagger, "solve", solve)
    (whole,) = label_states(x[None], x_a, lam, tau, 2.0, 1.0)
    assert whole is not None and whole["reached_target"]
    _assert_an_honest_label(whole, x, x_a[0])


def test_labels_do_not_depend_on_who_computes_them(nominal) -> None:
    """Chunks of labels on two spawned processes give the same pairs as here, in target order."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from btlang.learn.dagger import label

    rng = np.random.default_rng(3)
    targets = nominal["states"][[100, 250, 400, 550]] + rng.normal(0.0, 0.03, (4, 4))
    here, counts = label(nominal, targets, 2.0, 0.5, None, chunk=2)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        there, _ = label(nominal, targets, 2.0, 0.5, pool, chunk=2)
    assert counts["targets"] == 4 and len(here) == len(there) > 0
    for a, b in zip(here, there):
        np.testing.assert_array_equal(a["states"], b["states"])
        np.testing.assert_array_equal(a["controls"], b["controls"])


def test_aggregation_appends_each_label_as_its_own_trajectory(nominal) -> None:
    piece = {k: nominal[k][:50] for k in ("states", "controls", "costates", "time_to_go")}
    out = aggregate(nominal, [piece, piece], first_index=7)
    assert len(out["controls"]) == len(nominal["controls"]) + 100
    assert set(np.unique(out["trajectory_index"])) == {0, 7, 8}
    assert aggregate(nominal, [], 1) is nominal


def test_continued_training_keeps_normalization_and_held_out_trajectories() -> None:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 3))
    y = np.tanh(X[:, 0])
    groups = np.repeat(np.arange(10), 40)
    first = train(X, y, 1.0, iterations=50, seed=1, hidden=(8,), groups=groups)
    assert first.held_groups is not None and len(first.held_groups) == 1
    more = np.concatenate([X, rng.normal(size=(40, 3)) + 3.0])
    more_y, more_groups = np.tanh(more[:, 0]), np.r_[groups, np.full(40, 10)]
    second = train(more, more_y, 1.0, iterations=50, seed=2, hidden=(8,), groups=more_groups, initial=first)
    np.testing.assert_array_equal(second.mean, first.mean)
    np.testing.assert_array_equal(second.std, first.std)
    np.testing.assert_array_equal(second.held_groups, first.held_groups)
    assert second.heldout is not None and second.heldout["pairs"] == 40
    assert not all(np.array_equal(a, b) for a, b in zip(first.params, second.params))
    assert isinstance(second, TrainResult)


def test_rounds_are_compared_by_the_controller_alone_up_to_the_bar_then_the_tree_s_time() -> None:
    def loop(alone: int, tree_time: float | None) -> dict:
        return {"seed": 0, "B1": {"starts": 100, "tree": {"time_to_goal_mean": tree_time},
                                  "u alone": {"reached_goal": alone}}}

    assert score(loop(80, 40.0)) > score(loop(70, 10.0))     # below the bar, reaching G comes first
    assert score(loop(90, 30.0)) > score(loop(99, 40.0))     # past it, the tree's time decides
    assert score(loop(95, 30.0)) > score(loop(95, 40.0))
    assert score(loop(0, None)) < score(loop(0, 100.0))      # never reaching G is the worst time


def _pendulum_copy(tmp_path: Path) -> Path:
    import shutil

    shutil.copytree(SPECS / "pendulum", tmp_path / "pendulum")
    spec = tmp_path / "pendulum.yaml"
    shutil.copy(SPECS / "pendulum.yaml", spec)
    return spec


@pytest.mark.slow
def test_quick_dagger_run_end_to_end(tmp_path: Path) -> None:
    """``btlang train specs/pendulum.yaml --quick --dagger 1``: one round on the repaired tree, its
    record in the provenance, and the kept round's closed-loop figures as the file's closed loop.
    (The default run covers the round's parts: labelling, aggregation, continued training, scoring.)"""
    spec = _pendulum_copy(tmp_path)
    out = tmp_path / "dagger.npz"
    stdout, stderr = io.StringIO(), io.StringIO()
    code = main(["train", str(spec), "--quick", "--quiet", "--dagger", "1", "--workers", "1", "--out", str(out)],
                stdout=stdout, stderr=stderr)
    assert code == 0, stderr.getvalue()
    provenance = json.loads(out.with_suffix(".provenance.json").read_text())
    dagger = provenance["dagger"]
    assert [r["round"] for r in dagger["rounds"]] == [0, 1]
    assert sum(r["kept"] for r in dagger["rounds"]) == 1
    kept = next(r for r in dagger["rounds"] if r["kept"])
    assert provenance["closed_loop"] == kept["closed_loop"]
    labels = dagger["rounds"][1]["labels"]
    assert labels["solved_at_target"] + labels["solved_part_way"] + labels["failed"] == labels["targets"]
    # Each labelled state adds the first 2 s of its solution (fewer when its horizon is shorter).
    added = dagger["pairs"] - provenance["pairs"]
    solved = labels["solved_at_target"] + labels["solved_part_way"]
    assert solved * MIN_TIME_TO_GO * 100 <= added <= solved * 200
    assert "DAgger: 1 rounds" in stdout.getvalue()


def test_dagger_refuses_a_spec_it_cannot_measure_and_writes_nothing(tmp_path: Path) -> None:
    """DAgger runs the network in the tree: a spec with no guarantees to measure it by is refused,
    with what to write instead, and nothing is written."""
    spec = _pendulum_copy(tmp_path)
    bare = tmp_path / "bare.yaml"
    bare.write_text(spec.read_text().split("\nguarantees:")[0] + "\n")
    for path, extra, message in ((bare, [], "the spec needs guarantees with unsafe and goal"),
                                 (spec, ["--mirror"], "--dagger and --mirror: choose one")):
        err = io.StringIO()
        target = tmp_path / "refused.npz"
        assert main(["train", str(path), "--quick", "--dagger", "1", "--out", str(target), *extra],
                    io.StringIO(), err) == 2
        assert message in err.getvalue() and "Traceback" not in err.getvalue()
        assert not target.exists()
