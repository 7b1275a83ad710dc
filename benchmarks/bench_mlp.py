"""The shipped MLP's forward pass at N states, measured side by side in one run (one BLAS thread):

- the plain softplus (max(z, 0) + log1p(exp(-|z|)), where exp underflows into subnormals past
  |z| = 708) against btlang's (the tail clipped at |z| = 40, computed in place);
- btlang's in float64 and in float32 (``precision: float32`` on the spec's mlp controller), each
  against its own matmul-only bound: the same matmuls and bias adds with no activation at all,
  the faster of whole and in btlang's row blocks;
- with numba installed, the numba backend's float32 network (one compiled softplus pass per
  layer, btlang.kernels.FusedMlp) against the same float32 bound;
- the closed loop in float32 (and float32 on the numba backend) against float64: the pendulum
  tree from the same starts (B1 and near downright, 150 s), the states' divergence over time and
  the Monte Carlo summary side by side;
- `btlang check`'s verdicts on the pendulum spec with the network in float32 against float64.

States are drawn from B1 (the safe set) and near downright rest, where the pre-activations differ.
Run: python benchmarks/bench_mlp.py [STARTS] [--write PAGE]   (closed-loop starts per set, default 200;
--write also puts the output into PAGE)
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core: the forward pass against its bound, not BLAS threading

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from btlang.kernels import numba_available  # noqa: E402
from btlang.mlp import load_mlp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from machine import recorded  # noqa: E402


def plain_softplus_forward(mlp, x):  # type: ignore[no-untyped-def]
    h = (x - mlp.input_mean) / mlp.input_std
    for w, b in zip(mlp.weights[:-1], mlp.biases[:-1]):
        z = h @ w + b
        h = np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))
    return mlp.scale * np.tanh(h @ mlp.weights[-1] + mlp.biases[-1])


def matmul_only(mlp, x, block=None):  # type: ignore[no-untyped-def]
    """The same matmuls and bias adds with no activation: whole, or in row blocks like the MLP."""
    if block is not None:
        return [matmul_only(mlp, x[k:k + block]) for k in range(0, len(x), block)]
    h = x.astype(mlp.weights[0].dtype)
    for w, b in zip(mlp.weights, mlp.biases):
        h = h @ w
        h += b
    return h


def matmul_bound(mlp, x):  # type: ignore[no-untyped-def]
    """The faster of the matmul-only pass whole and in the MLP's row blocks: the bound is the best
    the matmuls alone can do, however they are batched."""
    from btlang.mlp import BLOCK_ROWS

    return min(best(lambda v: matmul_only(mlp, v), x), best(lambda v: matmul_only(mlp, v, BLOCK_ROWS), x))


def closed_loop(starts: int) -> None:
    """The tree with the MLP in float32 against float64, from the same starts."""
    from btlang.check import Checker
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator
    from btlang.lang.spec import load_spec

    spec = load_spec(ROOT / "specs" / "pendulum.yaml")
    ctrl = spec.controllers["u_DD"]
    spec32 = spec.with_mlp("u_DD", ctrl.mlp.with_precision("float32"))
    sims = {"float64": Simulator(compile_tree(spec)), "float32": Simulator(compile_tree(spec32))}
    if numba_available():  # the numba backend with the float32 network: the fused softplus
        sims["float32 numba"] = Simulator(compile_tree(spec32), backend="numba")
    checker = Checker(spec, samples=10)
    sets = {"B1": checker.sample(~spec.regions["O"], starts, 18),
            "near downright": checker.sample(spec.regions["S1_in"], starts, 19)}
    for sim in sims.values():  # untimed: the numba backend compiles some loops on their first call
        for X0 in sets.values():
            sim.run(X0[:2], 0.05)
    for name, X0 in sets.items():
        runs = {}
        for label, sim in sims.items():
            t = time.perf_counter()
            runs[label] = (sim.run(X0, 150.0, 0.01, record=True), time.perf_counter() - t)
        r64 = runs["float64"][0]
        print(f"closed loop from {len(X0)} starts in {name}, 150 s, against float64:")
        for label, (r32, _) in runs.items():
            if label == "float64":
                continue
            x64, x32 = r64.trace["x"], r32.trace["x"]
            dev = np.max(np.abs(x64[..., :4] - x32[..., :4]), axis=(1, 2))
            at = {t: float(dev[int(t / 0.01)]) for t in (1.0, 10.0, 150.0) if int(t / 0.01) < len(dev)}
            same_leaf = float(np.mean(r64.trace["leaf"] == r32.trace["leaf"]))
            both = ~np.isnan(r64.time_to_goal) & ~np.isnan(r32.time_to_goal)
            dt_goal = float(np.max(np.abs(r64.time_to_goal[both] - r32.time_to_goal[both]))) if both.any() else 0.0
            print(f"  {label}: max |Δx| at t = " + ", ".join(f"{t:g} s: {v:.1e}" for t, v in at.items())
                  + f"; same active leaf at {same_leaf:.2%} of ticks; max |Δ t_G| {dt_goal:.3g} s")
        for label, (r, wall) in runs.items():
            print(f"  {label}: reached G {int((~np.isnan(r.time_to_goal)).sum())}/{len(X0)}, mean t_G "
                  f"{float(np.nanmean(r.time_to_goal)):.2f} s, entered O {int(r.entered_unsafe.sum())}, wall {wall:.2f} s")


def best(fn, x, repeats: int = 7) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    mlp = load_mlp(ROOT / "specs" / "pendulum" / "mlp.npz").with_scale(2.0)
    mlp32 = mlp.with_precision("float32")
    fused = None
    if numba_available():
        from btlang.kernels import FusedMlp

        fused = FusedMlp(mlp32)
        fused(np.zeros((4, mlp.n_inputs)))  # compile before timing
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
        t_plain, t_new, t_mm = best(lambda x: plain_softplus_forward(mlp, x), X), best(mlp, X), matmul_bound(mlp, X)
        err = float(np.max(np.abs(plain_softplus_forward(mlp, X) - mlp(X))))
        print(f"{label:16s} N={n}: plain {t_plain * 1e3:7.2f} ms, btlang {t_new * 1e3:7.2f} ms "
              f"({t_plain / t_new:4.2f}x), matmul-only bound {t_mm * 1e3:6.2f} ms "
              f"(btlang at {t_mm / t_new:4.2f} of it); hidden |z| > 708: {big:.0%}; max |Δu| {err:.1e}")
        t32, t_mm32 = best(mlp32, X), matmul_bound(mlp32, X)
        err32 = float(np.max(np.abs(mlp32(X) - mlp(X))))
        print(f"{'':16s} float32: {t32 * 1e3:7.2f} ms ({t_new / t32:4.2f}x float64), its matmul-only bound "
              f"{t_mm32 * 1e3:6.2f} ms (at {t_mm32 / t32:4.2f} of it); max |Δu| vs float64 {err32:.1e}")
        if fused is not None:  # the numba backend's float32 network: one compiled softplus pass per layer
            t_f = best(fused, X)
            err_f, err_f32 = (float(np.max(np.abs(fused(X) - ref(X)))) for ref in (mlp, mlp32))
            print(f"{'':16s} float32 fused (numba): {t_f * 1e3:7.2f} ms ({t32 / t_f:4.2f}x numpy float32), "
                  f"at {t_mm32 / t_f:4.2f} of the float32 bound; max |Δu| vs float64 {err_f:.1e}, "
                  f"vs numpy float32 {err_f32:.1e}")


def per_op() -> None:
    """The hidden layers' elementwise work, op by op, against the matmul per hidden unit (float64,
    10⁴ states × 50 units): what keeps the forward pass from its matmul-only bound."""
    rng = np.random.default_rng(1)
    z = rng.uniform(-40.0, 0.0, (10_000, 50))
    t = np.exp(z)
    out = np.empty_like(z)
    w = rng.normal(size=(50, 50))
    ops = {"exp": lambda: np.exp(z, out=out), "log1p": lambda: np.log1p(t, out=out),
           "one-pass ufunc (add)": lambda: np.add(z, t, out=out), "matmul 50x50": lambda: np.matmul(z, w, out=out)}
    per_unit = {name: best(lambda _: fn(), None, repeats=20) / z.size * 1e9 for name, fn in ops.items()}
    print("per hidden unit, float64, N = 10^4: " + ", ".join(f"{k} {v:.2f} ns" for k, v in per_unit.items()))


def verdicts() -> None:
    """`btlang check` on specs/pendulum.yaml with the network in float32 against float64: the
    error budget float32 must keep (the check's simulations run the network too)."""
    from btlang.check import check
    from btlang.lang.spec import load_spec

    spec = load_spec(ROOT / "specs" / "pendulum.yaml")
    spec32 = spec.with_mlp("u_DD", spec.controllers["u_DD"].mlp.with_precision("float32"))
    a, b = ([(c.title, c.verdict.value) for c in check(s).checks] for s in (spec, spec32))
    differ = [(x, y) for x, y in zip(a, b) if x != y]
    print(f"check verdicts, float32 network vs float64: {len(a) - len(differ)} of {len(a)} identical"
          + (f"; differ: {differ}" if differ or len(a) != len(b) else ""))


if __name__ == "__main__":
    with recorded(sys.argv, "The shipped network's forward pass and closed loop",
                  "The pendulum's MLP against the matmul-only bound of its shapes (float64, float32, numba), "
                  "and the closed loop in float32 against float64.") as argv:
        per_op()
        main()
        closed_loop(int(argv[1]) if len(argv) > 1 else 200)
        verdicts()
