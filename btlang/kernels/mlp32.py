"""A float32 network's softplus hidden layers as one compiled pass (:class:`FusedMlp`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.kernels.codegen import numba_module


Array = NDArray[np.float64]

# --- the MLP's hidden layers in float32 ---------------------------------------------------------
# numpy spends more on a softplus layer than on its matmul: eight passes over the activations
# (bias, |z|, clamp, negate, exp, log1p, max, add), each ~0.1-0.6 ns per element in float32. One
# compiled pass does it in ~1 ns, but numba's math.exp/log1p are scalar C calls (~8 ns per element:
# pip's llvmlite has no vector math), so the pass below uses only arithmetic LLVM vectorizes:
#   e = exp(-a) = exp(-a/32)^32 (a degree-7 Taylor polynomial on [-1.25, 0], five squarings),
#   log1p(e) = 2 atanh(e / (2 + e)) (odd series to s^13, s <= 1/3),
# with a = min(|z|, 40) as in btlang.mlp.softplus. Against the float64 softplus its absolute
# error is below 1e-6 on [-50, 50] (tests/test_kernels.py), the size of float32's own rounding
# of the pre-activations; float64 networks keep numpy's exact functions.
f32 = np.float32


def _softplus_f32_loop(z: NDArray[np.float32], b: NDArray[np.float32]) -> None:  # compiled by numba
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            x = z[i, j] + b[j]
            a = min(abs(x), f32(40.0))
            q = a * f32(-1.0 / 32.0)
            p = f32(1.0) + q * (f32(1.0) + q * (f32(0.5) + q * (f32(1.0 / 6.0) + q * (f32(1.0 / 24.0)
                + q * (f32(1.0 / 120.0) + q * (f32(1.0 / 720.0) + q * f32(1.0 / 5040.0)))))))
            p = p * p
            p = p * p
            p = p * p
            p = p * p
            p = p * p
            s = p / (f32(2.0) + p)
            s2 = s * s
            log1p = f32(2.0) * s * (f32(1.0) + s2 * (f32(1.0 / 3.0) + s2 * (f32(1.0 / 5.0) + s2 * (f32(1.0 / 7.0)
                    + s2 * (f32(1.0 / 9.0) + s2 * (f32(1.0 / 11.0) + s2 * f32(1.0 / 13.0)))))))
            z[i, j] = max(x, f32(0.0)) + log1p


_softplus_f32: Any = None


def softplus_f32(z: NDArray[np.float32], b: NDArray[np.float32]) -> NDArray[np.float32]:
    """``softplus(z + b)`` in place, float32, one compiled pass (see above)."""
    global _softplus_f32
    if _softplus_f32 is None:
        # Fast-math without "no NaNs / no infs": a NaN from the matmul stays NaN (the simulator's
        # finite check then names the leaf), +inf stays inf; the rest lets LLVM vectorize freely.
        _softplus_f32 = numba_module().njit("void(float32[:, ::1], float32[::1])", error_model="numpy",
                                      fastmath={"nsz", "arcp", "contract", "afn", "reassoc"})(_softplus_f32_loop)
    _softplus_f32(z, b)
    return z


class FusedMlp:
    """A float32 :class:`btlang.mlp.Mlp` with each hidden layer as a BLAS matmul plus one compiled
    bias-and-softplus pass; rows in the same blocks as ``Mlp.__call__``. Inputs are normalized in
    float64 first and outputs returned in float64, as there."""

    def __init__(self, mlp: Any):
        if mlp.precision != "float32":
            raise ValueError("FusedMlp computes in float32: use mlp.with_precision('float32')")
        self.mlp = mlp
        self.biases = tuple(np.ascontiguousarray(b, dtype=np.float32) for b in mlp.biases[:-1])

    def __call__(self, x: NDArray[np.floating]) -> Array:
        from btlang.mlp import BLOCK_ROWS

        rows = np.asarray(x, dtype=np.float64)
        out = np.empty((len(rows), self.mlp.n_outputs))
        for start in range(0, len(rows), BLOCK_ROWS):
            out[start:start + BLOCK_ROWS] = self._forward(rows[start:start + BLOCK_ROWS])
        return out

    def _forward(self, x: Array) -> Array:
        mlp = self.mlp
        h = ((x - mlp.input_mean) / mlp.input_std).astype(np.float32)
        for w, b in zip(mlp.weights[:-1], self.biases):
            h = softplus_f32(np.ascontiguousarray(h @ w), b)
        out = h @ mlp.weights[-1]
        out += mlp.biases[-1]
        np.tanh(out, out=out)
        out *= mlp.scale
        return out.astype(np.float64, copy=False)
