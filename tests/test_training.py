"""Optimal trajectories (Pontryagin), behavioral cloning and the weights files."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from btlang.cli import main
from btlang.mlp import Mlp, MlpFormatError, load_mlp
from btlang.learn.optimal import NOMINAL_COSTATE, NOMINAL_START, NOMINAL_T, Problem, solve
from btlang.learn.train import generate_dataset, init_params, loss_and_grad

from conftest import SPECS


def test_nominal_trajectory_is_reproduced() -> None:
    problem = Problem()
    assert problem.horizon == pytest.approx(NOMINAL_T, abs=1e-9)
    traj = solve(problem, NOMINAL_START, NOMINAL_COSTATE)
    assert traj is not None
    np.testing.assert_allclose(traj.costate0, NOMINAL_COSTATE, atol=1e-6)
    assert traj.residual < 1e-6
    assert np.max(np.abs(traj.controls)) == pytest.approx(0.875, abs=2e-3)


@pytest.fixture(scope="module")
def small_dataset():
    return generate_dataset(4, seed=3, workers=2)


def test_pontryagin_conditions_hold_along_generated_trajectories(small_dataset) -> None:
    assert small_dataset["trajectories"] == 4
    assert small_dataset["max_residual"] < 1e-8
    assert small_dataset["max_hamiltonian_spread"] < 1e-6  # H is constant along each trajectory
    problem = Problem()
    traj = solve(problem, small_dataset["starts"][-1], NOMINAL_COSTATE)
    assert traj is not None
    sol = problem.integrate(traj.x0, traj.costate0, dense=True)
    z = sol.sol(np.linspace(0, problem.horizon, 50))
    u_star = problem.control(z)
    grid = np.linspace(-problem.u_max, problem.u_max, 401)
    for k in range(z.shape[1]):
        zk = z[:, k]
        # H as a function of u with everything else fixed: u* must minimise it on [-u_m, u_m].
        H = lambda u: u**2 + zk[4] * zk[1] + zk[5] * u + zk[6] * zk[3] + zk[7] * (np.sin(zk[2]) - u * np.cos(zk[2]))  # noqa: E731
        assert H(u_star[k]) <= H(grid).min() + 1e-9


def test_mlp_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    params = init_params([5, 7, 6, 1], rng)
    x = rng.normal(size=(13, 5))
    t = rng.normal(size=13)
    _, grads = loss_and_grad(params, x, t, 2.0)
    eps = 1e-6
    for k, p in enumerate(params):
        for idx in [tuple(rng.integers(0, s) for s in p.shape) for _ in range(4)]:
            old = p[idx]
            p[idx] = old + eps
            up, _ = loss_and_grad(params, x, t, 2.0)
            p[idx] = old - eps
            down, _ = loss_and_grad(params, x, t, 2.0)
            p[idx] = old
            assert grads[k][idx] == pytest.approx((up - down) / (2 * eps), rel=1e-5, abs=1e-9)


def test_bad_weights_files_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(MlpFormatError, match="does not exist"):
        load_mlp(tmp_path / "none.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(MlpFormatError, match="is not an .npz archive"):
        load_mlp(garbage)
    shaped = tmp_path / "shaped.npz"
    np.savez(shaped, W0=np.zeros((4, 3)), b0=np.zeros(3), W1=np.zeros((2, 1)), b1=np.zeros(1))
    with pytest.raises(MlpFormatError, match="W1 takes 2 inputs but layer 0 gives 3"):
        load_mlp(shaped)
    nan = tmp_path / "nan.npz"
    np.savez(nan, W0=np.full((2, 1), np.nan), b0=np.zeros(1))
    with pytest.raises(MlpFormatError, match="non-finite"):
        load_mlp(nan)
    nobias = tmp_path / "nobias.npz"
    np.savez(nobias, W0=np.zeros((2, 1)))
    with pytest.raises(MlpFormatError, match="has no bias"):
        load_mlp(nobias)


def test_mlp_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    params = init_params([5, 4, 1], rng)
    mlp = Mlp(tuple(params[0::2]), tuple(params[1::2]), np.zeros(5), np.ones(5), 2.0)
    mlp.save(tmp_path / "m.npz")
    back = load_mlp(tmp_path / "m.npz").with_scale(2.0)
    x = rng.normal(size=(9, 5))
    np.testing.assert_allclose(back(x), mlp(x), rtol=0, atol=0)
    assert np.all(np.abs(back(x)) <= 2.0)


def test_quick_training_pipeline_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "mlp.npz"
    stdout, stderr = io.StringIO(), io.StringIO()
    code = main(["train", str(SPECS / "pendulum_paper.yaml"), "--quick", "--quiet", "--out", str(out)],
                stdout=stdout, stderr=stderr)
    assert code == 0, stderr.getvalue()
    provenance = json.loads(out.with_suffix(".provenance.json").read_text())
    assert provenance["trajectories"] == 4 and provenance["seed"] == 0
    assert provenance["max_terminal_residual"] < 1e-8
    assert provenance["test_mse"] < 0.2
    # The honest figure next to the paper's: one of the 4 trajectories held out whole.
    held = provenance["heldout_trajectories"]
    assert held["trajectories"] == 1 and held["pairs"] > 0 and np.isfinite(held["mse"])
    assert provenance["split"].startswith("10 % of the trajectories held out")
    assert len(provenance["data_sha256"]) == 64
    # Closed loop after training (--quick: 10 starts per set, 30 s): alone and in the tree.
    loop = provenance["closed_loop"]
    assert loop["B1"]["starts"] == 10 and {"tree", "u_DD alone"} <= set(loop["B1"])
    assert loop["near the safety equilibrium"]["starts"] == 10  # the paper's S1' is a single point
    assert all(0 <= r["reached_goal"] <= 10 for r in (loop["B1"]["tree"], loop["B1"]["u_DD alone"]))
    mlp = load_mlp(out)
    assert mlp.n_inputs == 5 and mlp.hidden_sizes == (50, 50, 50)
    # The paper's pairs as generated by default; --mirror adds (x, u) -> (-x, -u), from the same
    # dataset (reused with --data).
    assert provenance["mirrored"] is False and provenance["pairs"] == provenance["pairs_generated"]
    data = tmp_path / "data.npz"
    for extra in ([], ["--mirror"]):
        code = main(["train", str(SPECS / "pendulum_paper.yaml"), "--quick", "--quiet", "--out", str(out),
                     "--data", str(data), "--iterations", "20", "--closed-loop", "0", *extra],
                    stdout=stdout, stderr=stderr)
        assert code == 0, stderr.getvalue()
    mirrored = json.loads(out.with_suffix(".provenance.json").read_text())
    assert mirrored["mirrored"] is True and mirrored["dataset_reused"] is True
    assert mirrored["pairs"] == 2 * mirrored["pairs_generated"] == 2 * provenance["pairs_generated"]


def test_shipped_weights_have_provenance() -> None:
    weights = SPECS / "pendulum" / "mlp.npz"
    provenance = json.loads(weights.with_suffix(".provenance.json").read_text())
    assert provenance["seed"] == 0
    assert provenance["command"].startswith("btlang train")
    mlp = load_mlp(weights)
    assert mlp.n_inputs == provenance["architecture"]["inputs"]
    assert provenance["max_terminal_residual"] < 1e-8
    assert provenance["mirrored"] is False
    # The paper's pair-split figure and the honest ones side by side: whole trajectories held
    # out (their error far above the pair split's, as expected), the data's hash, DAgger's rounds
    # with the closed-loop measures that chose the kept one.
    held = provenance["heldout_trajectories"]
    assert held["trajectories"] > 0 and held["mse"] > provenance["test_mse"] > 0
    assert len(provenance["data_sha256"]) == 64
    dagger = provenance["dagger"]
    assert "--dagger" in provenance["command"] and len(dagger["rounds"]) >= 2
    kept = [r for r in dagger["rounds"] if r["kept"]]
    assert len(kept) == 1 and provenance["closed_loop"] == kept[0]["closed_loop"]
    from btlang.learn.dagger import score

    assert kept[0]["score"] == list(score(kept[0]["closed_loop"]))
    assert all(tuple(r["score"]) <= tuple(kept[0]["score"]) for r in dagger["rounds"])
    assert all(rows["tree"]["entered_unsafe"] == 0 for rows in provenance["closed_loop"].values()
               if isinstance(rows, dict) and "tree" in rows)


def test_evaluate_measures_the_weights_on_fresh_trajectories_and_records_it(tmp_path: Path) -> None:
    """train --evaluate: the shipped weights on 2 fresh optimal trajectories from seed 5; the result
    is the error against the solver's controls, recorded in the provenance file."""
    import shutil

    shutil.copytree(SPECS / "pendulum", tmp_path / "pendulum")
    spec = tmp_path / "pendulum.yaml"
    shutil.copy(SPECS / "pendulum.yaml", spec)
    out = io.StringIO()
    assert main(["train", str(spec), "--evaluate", "2", "--seed", "5", "--workers", "1", "--quiet"], out,
                io.StringIO()) == 0
    recorded = json.loads((tmp_path / "pendulum" / "mlp.provenance.json").read_text())["fresh_evaluations"]
    result = next(e for e in recorded if e["seed"] == 5)
    assert result["trajectories"] == 2 and result["pairs"] > 1000
    # Recompute the error directly: the solver's controls against the network's.
    data = generate_dataset(2, 5, 1)
    mlp = load_mlp(tmp_path / "pendulum" / "mlp.npz").with_scale(2.0)
    S = data["states"]
    X = np.column_stack([S[:, 0], S[:, 1], np.sin(S[:, 2]), np.cos(S[:, 2]), S[:, 3]])
    assert result["mse"] == pytest.approx(float(np.mean((mlp(X).ravel() - data["controls"].ravel()) ** 2)))
    assert "MSE(u) on 2 fresh optimal trajectories" in out.getvalue()
    # The training seed is refused: that would not be fresh data.
    err = io.StringIO()
    assert main(["train", str(spec), "--evaluate", "2", "--seed", "0", "--quiet"], io.StringIO(), err) == 2
    assert "the seed the weights were trained on" in err.getvalue()


@pytest.fixture(scope="module")
def four_walked_on_one_process() -> dict:
    """Two walks, two trajectories each (the first of a walk is the nominal start, the same for
    every seed; the second is the seeded proposal), seed 3, on one process: the reference the
    other executors must reproduce."""
    from btlang.learn.train import generate_dataset

    return generate_dataset(4, seed=3, workers=1)


def test_the_dataset_depends_on_the_seed_not_on_the_worker_count(four_walked_on_one_process: dict) -> None:
    """The same walks on two processes: the same pairs; another seed: other pairs."""
    from btlang.learn.train import generate_dataset

    one = four_walked_on_one_process
    two = generate_dataset(4, seed=3, workers=2)
    assert one["trajectories"] == two["trajectories"] == 4
    assert one["sha256"] == two["sha256"]
    assert np.array_equal(one["states"], two["states"]) and np.array_equal(one["controls"], two["controls"])
    assert generate_dataset(4, seed=4, workers=1)["sha256"] != one["sha256"]


def test_walks_on_a_dask_cluster_give_the_same_data(four_walked_on_one_process: dict) -> None:
    """The execution seam for train: the walks on a 2-worker Dask LocalCluster (loopback)."""
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    from btlang.learn.train import generate_dataset

    local = four_walked_on_one_process
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        remote = generate_dataset(4, seed=3, executor=client.get_executor())
    assert remote["sha256"] == local["sha256"] and remote["trajectories"] == 4


@pytest.mark.slow
def test_regenerated_walks_give_the_shipped_data() -> None:
    """The provenance's seed regenerates the very pairs the shipped weights were trained
    on (their SHA-256 is recorded). About 8 min on 2 cores."""
    provenance = json.loads((SPECS / "pendulum" / "mlp.provenance.json").read_text())
    data = generate_dataset(provenance["trajectories"], provenance["seed"], workers=2, walks=provenance["walks"])
    assert data["solves"] == provenance["solves"]
    assert data["sha256"] == provenance["data_sha256"], (
        f"the regenerated pairs differ from the shipped ones: {provenance['data_sha256_scope']}")


@pytest.mark.slow
def test_the_shipped_training_command_reproduces_the_shipped_weights(tmp_path: Path) -> None:
    """The provenance's command, from scratch (no saved dataset), into a scratch file: the same data,
    the same kept round and closed-loop figures, and the goals docs/learning.md says are met.
    About 30 min on 2 cores."""
    shipped = json.loads((SPECS / "pendulum" / "mlp.provenance.json").read_text())
    out = tmp_path / "mlp.npz"
    args = ["train", str(SPECS / "pendulum.yaml"), "--seed", "0", "--dagger", "5", "--quiet", "--out", str(out)]
    assert main(args, io.StringIO(), io.StringIO()) == 0
    again = json.loads(out.with_suffix(".provenance.json").read_text())
    assert again["data_sha256"] == shipped["data_sha256"]
    assert again["dagger"]["kept_round"] == shipped["dagger"]["kept_round"]
    loop = again["closed_loop"]
    for name, rows in loop.items():
        if isinstance(rows, dict) and "tree" in rows:
            assert rows["tree"]["entered_unsafe"] == 0
            assert rows["u_DD alone"]["reached_goal"] >= 0.9 * rows["starts"]
            assert rows["tree"]["time_to_goal_mean"] == pytest.approx(
                shipped["closed_loop"][name]["tree"]["time_to_goal_mean"], abs=0.5)
    assert loop["near downright (S1')"]["tree"]["time_to_goal_mean"] <= 10.0
