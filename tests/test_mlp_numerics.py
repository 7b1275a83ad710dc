"""The MLP's softplus without subnormals (#17): the same values as the textbook form to within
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
