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
