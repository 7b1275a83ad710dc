"""The imported ONNX networks' forward pass against the matmul-only bound of their own shapes.

    python benchmarks/bench_networks.py [ROWS]     (default 10 000 rows per batch, one BLAS thread)

For each network of specs/arch_comp/ as btlang imported it (btlang.onnx_import), side by side in
one run: btlang's forward pass in float64 (what both simulate backends run: the network is
BLAS matmuls and numpy activations on the rows where its leaf is active) and the bound — the
same matmuls and bias adds with no activation at all. The ratio bound / forward is the share of
the bound the forward pass reaches (goal ≥ 0.5). Each time is the best of 7 repeats.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core: the forward pass against its bound, not BLAS threading

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_mlp import best  # noqa: E402  (the best of 7 timed calls)
from btlang.network import Affine, Network  # noqa: E402
from btlang.onnx_import import load_onnx  # noqa: E402

NETWORKS = ("acc_controller_5_20.onnx", "tora_controller.onnx", "single_pendulum_controller.onnx",
            "docking_controller.onnx", "attitude_control_3_64.onnx")


def matmul_bound(net: Network, X: np.ndarray) -> np.ndarray:
    h = X
    for layer in net.layers:
        if isinstance(layer, Affine):
            h = h @ layer.W + layer.b
    return h


def main(argv: list[str]) -> int:
    rows = int(argv[0]) if argv else 10_000
    rng = np.random.default_rng(0)
    print(f"{rows} rows per batch, float64, one BLAS thread")
    print(f"{'network':34s} {'layers (widths)':28s} {'forward':>10s} {'bound':>10s} {'bound/forward':>14s}")
    worst = 1.0
    for name in NETWORKS:
        net = load_onnx(ROOT / "specs" / "arch_comp" / name)
        X = rng.standard_normal((rows, net.n_inputs))
        forward, bound = best(net, X), best(lambda x, n=net: matmul_bound(n, x), X)
        share = bound / forward
        worst = min(worst, share)
        kinds = sorted({layer.kind for layer in net.layers if not isinstance(layer, Affine)})
        print(f"{name:34s} {str(net.sizes) + ' ' + ','.join(kinds):28s} {forward * 1e3:8.2f} ms {bound * 1e3:8.2f} ms "
              f"{share:14.2f}")
    print(f"worst share of the bound: {worst:.2f} (goal ≥ 0.5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
