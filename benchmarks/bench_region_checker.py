"""region_checker benchmarks, measured in one run.

    python benchmarks/bench_region_checker.py

1. Interval-evaluation throughput in boxes per second on a 4-D trigonometric predicate
   (goal ≥ 10⁵ boxes/s on 2 cores).
2. Time to decide each pendulum claim of tests/test_region_checker.py (goal < 1 s each).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from region_checker import Domain, disjoint, exp_stable, invariant, lyapunov_decrease, nonempty  # noqa: E402
from region_checker.evaluate import interval_truth  # noqa: E402
import test_region_checker as T  # noqa: E402


def throughput() -> None:
    y, v, th, om = T.yy, T.v, T.th, T.om
    pred = sp.And(T.V <= 1, sp.sin(th) - T.LQR * sp.cos(th) + om * v > sp.Rational(1, 10))
    rng = np.random.default_rng(0)
    for n in (1_000, 100_000):
        lo = rng.uniform(-1, 1, (n, 4))
        hi = lo + rng.uniform(0, 0.1, (n, 4))
        start = time.perf_counter()
        repeats = 5
        for _ in range(repeats):
            interval_truth(pred, (y, v, th, om), lo, hi)
        rate = n * repeats / (time.perf_counter() - start)
        print(f"  {n:>7} boxes per call: {rate:12,.0f} boxes/s  (goal >= 100,000)")


def _K() -> list[sp.Expr]:
    s = T._filtered_safety_law()[1]
    return [T.Y_M - T.yy, T.Y_M + T.yy, T.Y_M - s, T.Y_M + s]


D_K = Domain.of({T.yy: (-60, 60), T.v: (-21, 21), T.th: (-sp.pi, sp.pi), T.om: (-10, 10)}, {T.th})


def claims() -> None:
    D4 = Domain.of({T.yy: (-T.Y_M, T.Y_M), T.v: (-21, 21), T.th: (-sp.pi, sp.pi), T.om: (-10, 10)})
    cases = [
        ("O ∩ G = ∅", lambda: disjoint(T.O, T.G, T.DOMAIN5)),
        ("C ∩ G ≠ ∅ (witness)", lambda: nonempty(sp.And(T.C, T.G), T.DOMAIN5)),
        ("(y, v) box not invariant", lambda: invariant([T.Y_M - T.yy, T.Y_M + T.yy, T.V_O - T.v, T.V_O + T.v],
                                                     T._cart_pole(-T.U_M * sp.sign(T.yy)), D4)),
        ("K invariant (filtered safety law)", lambda: invariant(_K(), T._cart_pole(T._filtered_safety_law()[0]), D_K)),
        ("V̇ <= -0.15 V on G (saturated LQR)", lambda: lyapunov_decrease(T.V, T._cart_pole(T.LQR), 1, sp.Rational(15, 100),
                                                                      D_K, {T.yy: 0, T.v: 0, T.th: 0, T.om: 0})),
        ("upright exp. stable (LQR)", lambda: exp_stable(T._cart_pole(T.LQR), {T.yy: 0, T.v: 0, T.th: 0, T.om: 0})),
        ("downright under PD not exp. stable", lambda: exp_stable(T._cart_pole(-T.yy - 2 * T.v),
                                                                  {T.yy: 0, T.v: 0, T.th: sp.pi, T.om: 0})),
    ]
    for name, run in cases:
        start = time.perf_counter()
        result = run()
        print(f"  {name:<36} {result.verdict.value:<8} {time.perf_counter() - start:7.3f} s")


if __name__ == "__main__":
    print("interval evaluation, 4-D predicate (quadratic form, sin, cos, saturation)")
    throughput()
    print("pendulum claims")
    claims()
