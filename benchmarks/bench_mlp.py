"""The shipped MLP's forward pass at N states, measured side by side in one run:

- the plain softplus (max(z, 0) + log1p(exp(-|z|)), where exp underflows into subnormals past
  |z| = 708) against btlang's (the tail clipped at |z| = 40, computed in place);
- both against the matmul-only bound: the same matmuls and bias adds with no activation at all.

States are drawn from B1 (the safe set) and near downright rest, where the pre-activations differ.
Run: python benchmarks/bench_mlp.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from btlang.mlp import load_mlp

ROOT = Path(__file__).resolve().parents[1]


def plain_softplus_forward(mlp, x):  # type: ignore[no-untyped-def]
    h = (x - mlp.input_mean) / mlp.input_std
    for w, b in zip(mlp.weights[:-1], mlp.biases[:-1]):
        z = h @ w + b
        h = np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))
    return mlp.scale * np.tanh(h @ mlp.weights[-1] + mlp.biases[-1])


def matmul_only(mlp, x):  # type: ignore[no-untyped-def]
    h = x
    for w, b in zip(mlp.weights, mlp.biases):
        h = h @ w
        h += b
    return h


def best(fn, x, repeats: int = 7) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    mlp = load_mlp(ROOT / "specs" / "pendulum" / "mlp.npz").with_scale(2.0)
    rng = np.random.default_rng(0)
    n = 10_000
    wide = np.column_stack([rng.uniform(-25, 25, n), rng.uniform(-20, 20, n), rng.uniform(-np.pi, np.pi, n),
                            rng.uniform(-10, 10, n)])
    near = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.1, 0.1, n),
                            np.pi + rng.uniform(-0.05, 0.05, n), rng.uniform(-0.05, 0.05, n)])
    for label, S in (("B1 (wide)", wide), ("near downright", near)):
        X = np.column_stack([S[:, 0], S[:, 1], np.sin(S[:, 2]), np.cos(S[:, 2]), S[:, 3]])
        h, counts = (X - mlp.input_mean) / mlp.input_std, []
        for w, b in zip(mlp.weights[:-1], mlp.biases[:-1]):
            z = h @ w + b
            counts.append(np.abs(z) > 708)
            h = np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))
        big = float(np.mean(np.concatenate([c.ravel() for c in counts])))
        t_plain, t_new, t_mm = best(lambda x: plain_softplus_forward(mlp, x), X), best(mlp, X), best(
            lambda x: matmul_only(mlp, x), X)
        err = float(np.max(np.abs(plain_softplus_forward(mlp, X) - mlp(X))))
        print(f"{label:16s} N={n}: plain {t_plain * 1e3:7.2f} ms, btlang {t_new * 1e3:7.2f} ms "
              f"({t_plain / t_new:4.2f}x), matmul-only bound {t_mm * 1e3:6.2f} ms "
              f"(btlang at {t_mm / t_new:4.2f} of it); hidden |z| > 708: {big:.0%}; max |Δu| {err:.1e}")


if __name__ == "__main__":
    main()
