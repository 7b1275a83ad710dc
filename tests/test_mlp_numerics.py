"""The MLP's softplus without subnormals: the same values as the textbook form to within
4.3e-18, and the shipped controller's outputs unchanged."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from btlang.mlp import load_mlp, softplus

from conftest import SPECS


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.integers(1, 64), elements=st.floats(-1e4, 1e4, allow_nan=False)))
def test_softplus_matches_logaddexp_to_within_its_tail_bound(z: np.ndarray) -> None:
    reference = np.logaddexp(0.0, z)
    got = softplus(z.copy())
    assert np.all(np.abs(got - reference) <= 4.3e-18 + 2 * np.spacing(np.maximum(reference, 1e-300)))
    assert np.all(got >= 0)


def test_softplus_computes_no_subnormals_in_place() -> None:
    z = np.array([-1e4, -800.0, -709.0, -40.0, 0.0, 40.0, 709.0, 1e4])
    buffer = z.copy()
    out = softplus(buffer, out=buffer)
    assert out is buffer
    tiny = np.finfo(np.float64).tiny
    assert not np.any((out != 0) & (np.abs(out) < tiny))


def test_the_shipped_controller_gives_the_same_u_as_the_plain_formula() -> None:
    mlp = load_mlp(SPECS / "pendulum" / "mlp.npz").with_scale(2.0)
    rng = np.random.default_rng(3)
    S = np.column_stack([rng.uniform(-25, 25, 5000), rng.uniform(-20, 20, 5000), rng.uniform(-np.pi, np.pi, 5000),
                         rng.uniform(-10, 10, 5000)])
    X = np.column_stack([S[:, 0], S[:, 1], np.sin(S[:, 2]), np.cos(S[:, 2]), S[:, 3]])
    h = (X - mlp.input_mean) / mlp.input_std
    for w, b in zip(mlp.weights[:-1], mlp.biases[:-1]):
        z = h @ w + b
        h = np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))
    plain = mlp.scale * np.tanh(h @ mlp.weights[-1] + mlp.biases[-1])
    assert np.max(np.abs(plain - mlp(X))) <= 1e-12


def _pendulum_with_float32():
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    path = SPECS / "pendulum.yaml"
    text = path.read_text().replace("scale: u_m}", "scale: u_m, precision: float32}")
    assert "precision: float32" in text
    return resolve(load_text(text, str(path), "yaml", path))


def test_float32_forward_stays_within_its_measured_tolerance() -> None:
    mlp = load_mlp(SPECS / "pendulum" / "mlp.npz").with_scale(2.0)
    mlp32 = mlp.with_precision("float32")
    assert mlp.with_precision("float64") is mlp
    assert all(w.dtype == np.float32 for w in mlp32.weights) and mlp32.input_mean.dtype == np.float64
    rng = np.random.default_rng(3)
    S = np.column_stack([rng.uniform(-25, 25, 5000), rng.uniform(-20, 20, 5000), rng.uniform(-np.pi, np.pi, 5000),
                         rng.uniform(-10, 10, 5000)])
    X = np.column_stack([S[:, 0], S[:, 1], np.sin(S[:, 2]), np.cos(S[:, 2]), S[:, 3]])
    u64, u32 = mlp(X), mlp32(X)
    assert u32.dtype == np.float64 and u32.shape == u64.shape
    assert 0 < np.max(np.abs(u32 - u64)) < 1e-3  # measured 9.6e-5 (benchmarks/bench_mlp.py)


def test_precision_is_part_of_the_spec_in_both_formats_and_the_closed_loop_barely_moves() -> None:
    from btlang.lang.emit import to_bt
    from btlang.lang.loader import load_text
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator
    from btlang.lang.spec import load_spec, resolve

    spec32 = _pendulum_with_float32()
    assert spec32.controllers["u_DD"].mlp.precision == "float32"
    bt = to_bt(spec32.source.document)
    assert "precision float32" in bt
    again = resolve(load_text(bt, str(SPECS / "p.bt"), "bt", SPECS / "pendulum.yaml"))
    assert again.controllers["u_DD"].mlp.precision == "float32"
    # 20 starts in S1'' with the bit on (the learned leaf runs), 10 s: same leaves, states within 1e-3.
    spec = load_spec(SPECS / "pendulum.yaml")
    rng = np.random.default_rng(5)
    X0 = np.column_stack([rng.uniform(-2, 2, 20), rng.uniform(-0.5, 0.5, 20), rng.uniform(2.0, 4.2, 20),
                          rng.uniform(-0.5, 0.5, 20), np.zeros(20)])
    r64 = Simulator(compile_tree(spec)).run(X0, 10.0, 0.01, record=True)
    r32 = Simulator(compile_tree(spec32)).run(X0, 10.0, 0.01, record=True)
    assert np.array_equal(r64.trace["leaf"], r32.trace["leaf"])
    assert (r64.trace["leaf"] == spec.node("data_driven").id).mean() > 0.05  # the MLP did run (11 % of ticks)
    assert 0 < np.max(np.abs(r64.trace["x"] - r32.trace["x"])) < 1e-3
