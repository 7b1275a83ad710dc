"""The published ARCH-COMP networks in trees that keep them safe for all time (specs/arch_comp)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

ort = pytest.importorskip("onnxruntime")

from btlang.check import check  # noqa: E402
from btlang.lang.spec import load_spec  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.sim.simulate import Simulator  # noqa: E402

ARCH = Path(__file__).resolve().parent.parent / "specs" / "arch_comp"
P = np.array([[1.125, 0.125], [0.125, 0.15625]])  # V = xᵀPx of the spec


def _V(x: np.ndarray) -> np.ndarray:
    return np.einsum("...i,ij,...j->...", x, P, x)


def test_the_single_pendulum_tree_is_proved_safe_for_the_loop_that_ticks() -> None:
    report = check(load_spec(ARCH / "single_pendulum.bt"), samples=20)
    safety = next(c for c in report.checks if c.key == "tree-safety")
    assert safety.reading == "sampled" and safety.result.passes, safety.result.evidence()
    assert report.holds and report.exit_code == 0


def test_our_own_sample_and_hold_loop_with_onnxruntime_never_leaves_the_safe_set() -> None:
    """The truth the proof claims, from the hardest starts (near the edge V = 8), by our own loop:
    onnxruntime computes the network's torque, the tree's rule picks the leaf at each tick, the
    input is held, solve_ivp integrates between ticks."""
    session = ort.InferenceSession(str(ARCH / "single_pendulum_controller.onnx"), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(4)
    angles = rng.uniform(0, 2 * np.pi, 24)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    starts = [d * np.sqrt(7.95 / _V(d)) for d in directions]  # on V = 7.95
    worst = 0.0
    for x in starts:
        for _ in range(60):  # 3 s: every start is back in the network's core well before
            if _V(x) > 3:
                u = -(2 * np.sin(x[0]) + 4 * x[0] + 4 * x[1]) / 8
            else:
                u = float(session.run(None, {"sequential_2_input": x[None, :].astype(np.float32)})[0][0, 0])
            u = float(np.clip(u, -4, 4))
            sol = solve_ivp(lambda _t, y: [y[1], 2 * np.sin(y[0]) + 8 * u], (0, 0.05), x, rtol=1e-10, atol=1e-12,
                            dense_output=True)
            worst = max(worst, float(_V(sol.sol(np.linspace(0, 0.05, 26)).T).max()))
            x = sol.y[:, -1]
    assert worst <= 8


def test_the_network_does_the_work() -> None:
    """From the competition's box the network runs all the time; from anywhere in the safe set,
    nearly all of it."""
    sim = Simulator(compile_tree(load_spec(ARCH / "single_pendulum.bt")))
    rng = np.random.default_rng(2)
    box = np.column_stack([rng.uniform(1.0, 1.2, 200), rng.uniform(0.0, 0.2, 200)])
    run = sim.run(box, 5.0, 0.01)
    assert run.leaf_time["recovering"].max() == 0 and not run.entered_unsafe.any()
    X = rng.uniform([-3, -8], [3, 8], size=(4000, 2))
    X = X[_V(X) < 7.9][:500]
    run = sim.run(X, 10.0, 0.01)
    assert not run.entered_unsafe.any()
    assert run.leaf_time["learned"].sum() > 0.95 * 10.0 * len(X)


# --- spacecraft docking --------------------------------------------------------------------------
N_ORBIT, MASS = 0.001027, 12.0
A_LIM, D_LIM, B_LIM = 0.1375, 4900.0, 4 * 0.001027 * 70
KP, KD, X_BRAKE = 5e-5, 0.08, 200.0
C_BRAKE = (KD - np.sqrt(KD**2 - 4 * KP)) / (2 * KP)


def _limit(q: np.ndarray) -> np.ndarray:
    return A_LIM + B_LIM - B_LIM * D_LIM / (D_LIM + q**2)


def _in_B0(S: np.ndarray, slack: float = 0.0) -> np.ndarray:
    x, y, vx, vy = S[..., 0], S[..., 1], S[..., 2], S[..., 3]
    return ((np.abs(vx) <= _limit(x) + slack) & (np.abs(vy) <= _limit(y) + slack)
            & (np.abs(x + C_BRAKE * vx) <= X_BRAKE + slack) & (np.abs(y + C_BRAKE * vy) <= X_BRAKE + slack))


def _speed_limit_broken(S: np.ndarray) -> np.ndarray:
    return np.hypot(S[..., 2], S[..., 3]) > 0.2 + 2 * N_ORBIT * np.hypot(S[..., 0], S[..., 1])


def test_the_docking_tree_is_proved_safe_for_the_loop_that_ticks_every_second() -> None:
    report = check(load_spec(ARCH / "docking.bt"), samples=10)
    by_key = {c.key: c for c in report.checks}
    assert by_key["tree-safety"].reading == "sampled" and by_key["tree-safety"].result.passes
    assert by_key["B0⊂Oc"].result.passes
    assert report.holds and report.exit_code == 0


def test_docking_B0_holds_the_competitions_box_and_is_over_a_hundred_times_larger() -> None:
    # The limit l grows with |q|, and |x + c·vx| is largest at the far corner: the box's worst
    # states are x = y = 70 with |v| = 0.28, and x = y = 106 with v = 0.28.
    assert _limit(np.array(70.0)) >= 0.28 and 106 + C_BRAKE * 0.28 <= X_BRAKE
    rng = np.random.default_rng(1)
    box = rng.uniform([70, 70, -0.28, -0.28], [106, 106, 0.28, 0.28], (100_000, 4))
    assert _in_B0(box).all()
    lo, hi = np.array([-230, -230, -0.7, -0.7]), np.array([230, 230, 0.7, 0.7])
    P = rng.uniform(lo, hi, (1_000_000, 4))
    volume = _in_B0(P).mean() * np.prod(hi - lo)
    assert volume >= 100 * (36 * 36 * 0.56 * 0.56)
    assert not _speed_limit_broken(P[_in_B0(P)]).any()


def _hold_exactly(h: float, substeps: int):  # type: ignore[no-untyped-def]
    """The Clohessy–Wiltshire plant under a held thrust, solved exactly: x(t) = e^{At}x + Γ(t)u,
    at `substeps` times within the tick (matrix exponential of the augmented system)."""
    from scipy.linalg import expm

    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [3 * N_ORBIT**2, 0, 0, 2 * N_ORBIT], [0, 0, -2 * N_ORBIT, 0]])
    B = np.array([[0, 0], [0, 0], [1 / MASS, 0], [0, 1 / MASS]])
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4:] = A, B
    maps = [expm(aug * h * (k + 1) / substeps)[:4] for k in range(substeps)]  # [e^{At} | Γ(t)]
    return lambda S, U: np.stack([S @ m[:, :4].T + U @ m[:, 4:].T for m in maps])


def test_our_own_exact_sample_and_hold_loop_with_onnxruntime_never_leaves_B0() -> None:
    """The truth the proof claims, from B₀'s edges (each velocity at its limit, braking points
    at ±X), by our own loop: onnxruntime computes the network's thrust, the tree's rule picks the
    leaf at each tick, the thrust is held for the second, and the plant is solved exactly."""
    session = ort.InferenceSession(str(ARCH / "docking_controller.onnx"), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(5)
    P = rng.uniform([-230, -230, -0.7, -0.7], [230, 230, 0.7, 0.7], (400_000, 4))
    edge = P[_in_B0(P) & ~_in_B0(P, -0.01)][:300]  # within 0.01 of B₀'s boundary
    S = edge.copy()
    step = _hold_exactly(1.0, 10)
    network_ticks = 0
    for _ in range(300):
        x, y, vx, vy = S.T
        core = ((np.abs(vx) <= _limit(x) - 0.1) & (np.abs(vy) <= _limit(y) - 0.1)
                & (np.abs(x + C_BRAKE * vx) <= X_BRAKE - 6) & (np.abs(y + C_BRAKE * vy) <= X_BRAKE - 6))
        backup = MASS * np.column_stack([-KP * x - KD * vx - 2 * N_ORBIT * vy - 3 * N_ORBIT**2 * x,
                                         -KP * y - KD * vy + 2 * N_ORBIT * vx])
        learned = session.run(None, {"input_1": S.astype(np.float32)})[0].astype(float)
        U = np.clip(np.where(core[:, None], learned, backup), -1, 1)
        network_ticks += int(core.sum())
        within = step(S, U)
        assert _in_B0(within, 1e-9).all() and not _speed_limit_broken(within).any()
        S = within[-1]
    assert network_ticks > 0.1 * 300 * len(edge)  # from the edges the backup brakes first
