"""btlang against a fair peer: the pendulum tree as a user would hand-write it with py_trees.

    python benchmarks/bench_peer.py [N] [--write PAGE]   (needs py_trees: pip install 'btlang[py_trees]';
                                                          --write also puts the output into PAGE)

The peer is what a robotics engineer would write without btlang: py_trees' memoryless Sequence
and Selector (reactive, as btlang ticks), leaves whose statuses are the spec's regions written
with `math` on one state, the two expression controllers with `math`, the shipped MLP in numpy on
one 5-vector, and a float RK4 with the input held over the step (zero-order hold). It is checked
against btlang before it is timed: the same starts, the same active leaves, final states equal to
round-off. (`bench_simulate.py`'s py_trees row calls btlang's own compiled functions on 1-row
arrays: a slower peer, kept there and labelled as such.)

With numba installed (the `fast` extra) each workload also gets a row for `backend="numba"`:
the tick, the expression controllers and RK4 as one compiled loop over states.

Workloads, each from its own set of starts and timed for btlang's batch at N (default 10 000)
against the peer per state:
  safety  — starts outside S1 near the track's ends: the safety leaf (braking filter) is active;
  mlp     — starts in S1'' ∖ (C ∪ G) with the switching bit on: the learned leaf is active;
  mixed   — a Monte Carlo from B1 as `simulate --samples` draws it, over its first 20 s.
"""

from __future__ import annotations

import os

# One core each: the peer is single-threaded, so btlang's matmuls get one BLAS thread too (set
# before numpy loads).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from btlang.kernels import numba_available  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.sim.simulate import Simulator  # noqa: E402
from btlang.lang.spec import load_spec  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import recorded  # noqa: E402

SPEC = Path(__file__).resolve().parent.parent / "specs" / "pendulum.yaml"
DT = 0.01

# specs/pendulum.yaml, by hand.
U_M, ALPHA, T_C, GAMMA, V_EPS = 2.0, 1.0, 30.0, 1.0, 0.01
Y_M = math.pi ** 2 * (math.pi + U_M)
V_M = math.pi * U_M
V_O = math.sqrt(U_M * Y_M)


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def sat(a: float, m: float) -> float:
    return min(max(a, -m), m)


def lyapunov(y: float, v: float, th: float, w: float) -> float:
    t = wrap(th)
    return (4.0729 * y * y + 23.4787 * v * v + 36.8822 * t * t + 35.8184 * w * w
            + 2 * (7.7943 * y * v + 8.2668 * y * t + 8.7943 * y * w + 24.8756 * v * t + 27.5516 * v * w
                   + 33.6699 * t * w))


def braking_point(y: float, v: float) -> float:
    return y + v * abs(v) / (2 * U_M)


def in_K(y: float, v: float) -> bool:
    return abs(y) <= Y_M and abs(braking_point(y, v)) <= Y_M


def in_G(x: list[float]) -> bool:
    return lyapunov(x[0], x[1], x[2], x[3]) <= 1


def in_C(x: list[float]) -> bool:
    return x[4] >= T_C and in_K(x[0], x[1])


def in_S1_in(x: list[float]) -> bool:
    return abs(x[0]) <= 0.5 and abs(x[1]) <= 0.1 and abs(wrap(x[2] - math.pi)) <= 0.05 and abs(x[3]) <= 0.05


def in_S1_out(x: list[float]) -> bool:
    y, v = x[0], x[1]
    if not in_K(y, v):
        return False
    g_or_c = in_G(x) or in_C(x)
    return (abs(y) <= Y_M and abs(v) <= V_M and g_or_c) or (abs(y) <= Y_M / 2 and abs(v) <= V_O and not g_or_c)


def u_safety(x: list[float]) -> float:
    y, v, th, w = x[0], x[1], x[2], x[3]
    energy = 0.5 * w * w + math.cos(th) - 1
    s = braking_point(y, v)
    nominal = -0.1 * y - 0.6 * v + 0.25 * math.sin(th) + (1 + (energy + 2)) * w * math.cos(th)
    hi = U_M * (GAMMA * (Y_M - s) / max(v, V_EPS) - 1)
    lo = -U_M * (GAMMA * (Y_M + s) / max(-v, V_EPS) - 1)
    return sat(min(max(nominal, lo), hi), U_M)


def u_model_based(x: list[float]) -> float:
    y, v, th, w = x[0], x[1], x[2], x[3]
    up = wrap(th)
    if abs(up) < 0.5:
        return sat(y + 4.0729 * v + 8.7943 * up + 8.2668 * w, U_M)
    energy = 0.5 * w * w + math.cos(th) - 1
    rest = max(0.0, 1 - 20 * (energy + 2))
    return sat(5 * energy * w * math.cos(th) - (1 - rest) * 0.05 * y - 0.3 * v + 0.5 * rest, U_M)


class Network:
    """The shipped MLP on one state, in numpy: what a user would write around the weights file."""

    def __init__(self, path: Path):
        with np.load(path) as data:
            layers = sum(1 for k in data.files if k.startswith("W"))
            self.weights = [data[f"W{i}"] for i in range(layers)]
            self.biases = [data[f"b{i}"] for i in range(layers)]
            self.mean, self.std = data["input_mean"], data["input_std"]

    def __call__(self, x: list[float]) -> float:
        h = (np.array([x[0], x[1], math.sin(x[2]), math.cos(x[2]), x[3]]) - self.mean) / self.std
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            z = h @ w + b
            h = np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))
        return float(U_M * math.tanh(float((h @ self.weights[-1] + self.biases[-1])[0])))


def field(x: list[float], u: float) -> list[float]:
    return [x[1], u, x[3], math.sin(x[2]) - u * math.cos(x[2]), ALPHA + (1 - ALPHA) * u * u]


def rk4(x: list[float], u: float) -> list[float]:
    k1 = field(x, u)
    k2 = field([a + 0.5 * DT * k for a, k in zip(x, k1)], u)
    k3 = field([a + 0.5 * DT * k for a, k in zip(x, k2)], u)
    k4 = field([a + DT * k for a, k in zip(x, k3)], u)
    return [a + (DT / 6.0) * (p + 2 * q + 2 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4)]


class PeerTree:
    """Seq[safety, Fal[high_cost?, data_driven], model_based] in py_trees, ticked per state."""

    def __init__(self, network: Network):
        import py_trees

        status = py_trees.common.Status
        self.state: list[float] = []
        self.bit = False
        self.active: str = ""
        peer = self

        class Leaf(py_trees.behaviour.Behaviour):
            def __init__(self, name: str, success, failure):  # type: ignore[no-untyped-def]
                super().__init__(name)
                self.success, self.failure = success, failure

            def update(self):  # type: ignore[no-untyped-def]
                peer.active = self.name
                if self.success(peer.state):
                    return status.SUCCESS
                if self.failure(peer.state):
                    return status.FAILURE
                return status.RUNNING

        never = lambda x: False  # noqa: E731
        safety = Leaf("safety", lambda x: in_S1_out(x) if peer.bit else in_S1_in(x),
                      lambda x: not in_K(x[0], x[1]))
        high_cost = Leaf("high_cost", in_C, lambda x: not in_C(x))
        data_driven = Leaf("data_driven", in_G, never)
        model_based = Leaf("model_based", in_G, never)
        fallback = py_trees.composites.Selector("fallback", memory=False, children=[high_cost, data_driven])
        self.root = py_trees.composites.Sequence("root", memory=False, children=[safety, fallback, model_based])
        self.root.setup_with_descendants()
        self.controllers = {"safety": u_safety, "data_driven": network, "model_based": u_model_based}

    def step(self, x: list[float], bit: bool) -> tuple[list[float], bool, str]:
        """One tick: the switching bit updated first, then the tree, then RK4 under the leaf's input."""
        if in_S1_in(x):
            bit = True
        elif not in_S1_out(x):
            bit = False
        self.state, self.bit = x, bit
        self.root.tick_once()
        u = sat(self.controllers[self.active](x), U_M)
        return rk4(x, u), bit, self.active


def peer_run(peer: PeerTree, X0: np.ndarray, bits: np.ndarray, steps: int) -> tuple[np.ndarray, float]:
    out = np.empty_like(X0)
    start = time.perf_counter()
    for i in range(len(X0)):
        x, bit = [float(v) for v in X0[i]], bool(bits[i])
        for _ in range(steps):
            x, bit, _ = peer.step(x, bit)
        out[i] = x
    return out, len(X0) * steps / (time.perf_counter() - start)


class _TimedControllers:
    """Stands in for a simulator's ControllerBank and adds up the time spent in it."""

    def __init__(self, bank) -> None:  # type: ignore[no-untyped-def]
        self.bank, self.seconds = bank, 0.0

    def __call__(self, name, X):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        out = self.bank(name, X)
        self.seconds += time.perf_counter() - t
        return out

    def rows(self, name, X, rows):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        out = self.bank.rows(name, X, rows)
        self.seconds += time.perf_counter() - t
        return out


def btlang_run(sim: Simulator, X0: np.ndarray, bits: np.ndarray, steps: int) -> tuple[np.ndarray, float, float]:
    """The batch loop of Simulator.run (its `step`: tick, controllers, RK4), timed, with the
    share of the step spent in the controllers that run outside the fused tick (on the numba
    backend the expression controllers are inside it, so only the MLP's share is measured)."""
    X = X0.copy()
    M = np.asarray(bits, dtype=bool)[:, None].copy()
    sim.step(X[:8], M[:8], DT)  # untimed: the numba backend compiles some loops on their first call
    bank = sim.controllers
    timed = _TimedControllers(bank)
    sim.controllers = timed  # type: ignore[assignment]
    try:
        start = time.perf_counter()
        for _ in range(steps):
            M, _active, _U, X = sim.step(X, M, DT)
        total = time.perf_counter() - start
    finally:
        sim.controllers = bank
    return X, len(X0) * steps / total, timed.seconds / total


def workload(sim: Simulator, name: str, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Starts where the workload's leaf is active, and their switching bits."""
    spec = sim.spec
    if name == "safety":  # near the track's ends, cart moving: outside S1, inside K
        X = np.column_stack([rng.uniform(20, 40, n) * rng.choice([-1, 1], n), rng.uniform(-2, 2, n),
                             rng.uniform(-np.pi, np.pi, n), rng.uniform(-1, 1, n), np.zeros(n)])
        return X, np.zeros(n, bool)
    if name == "mlp":  # S1'' without C or G, bit on: the learned leaf runs (the swing-up's states)
        X = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-1, 1, n), rng.uniform(1.5, 4.7, n),
                             rng.uniform(-1, 1, n), np.zeros(n)])
        return X, np.ones(n, bool)
    from btlang.check import Checker

    X = Checker(spec, samples=10).sample(~spec.regions["O"], n, 17)
    return X, np.zeros(n, bool)


def _timed(fn) -> float:  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv: list[str]) -> None:
    n = int(argv[1]) if len(argv) > 1 else 10_000
    try:
        import py_trees  # noqa: F401
    except ImportError:
        print("py_trees is not installed: pip install 'btlang[py_trees]'")
        return
    spec = load_spec(SPEC)
    sim = Simulator(compile_tree(spec))
    ctrl = spec.controllers["u_DD"]
    spec32 = spec.with_mlp("u_DD", ctrl.mlp.with_precision("float32"))
    sim32 = Simulator(compile_tree(spec32))
    # The numba backend (the `fast` extra), when installed: the same tree, compiled per-row loops.
    fast = {}
    compile_seconds = 0.0
    if numba_available():
        start = time.perf_counter()
        fast["float64"] = Simulator(compile_tree(spec), backend="numba")
        compile_seconds = time.perf_counter() - start
        fast["float32"] = Simulator(compile_tree(spec32), backend="numba")
    mlp_path = ctrl.path
    peer = PeerTree(Network(mlp_path))
    rng = np.random.default_rng(0)
    leaf_of = {leaf.id: leaf.name for leaf in spec.leaves}
    print(f"specs/pendulum.yaml, RK4, dt = {DT} s; btlang batch at N = {n} vs the hand-written py_trees peer")
    # Agreement first: 20 starts per workload, 300 ticks, same active leaf at every tick.
    for label, checked in (("numpy", sim), ("numba", fast.get("float64"))):
        if checked is None:
            continue
        worst = 0.0
        for name in ("safety", "mlp", "mixed"):
            X0, bits = workload(sim, name, 20, rng)
            X, M = X0.copy(), bits[:, None].copy()
            xs = [[float(v) for v in row] for row in X0]
            bs = [bool(b) for b in bits]
            for _ in range(300):
                M, active, _, X = checked.step(X, M, DT)
                for i in range(len(xs)):
                    xs[i], bs[i], leaf = peer.step(xs[i], bs[i])
                    assert leaf == leaf_of[int(active[i])], (name, i, leaf, leaf_of[int(active[i])])
            worst = max(worst, float(np.max(np.abs(X - np.array(xs)))))
        print(f"  agreement ({label} backend): same active leaf at every tick; max |x_btlang − x_peer| after "
              f"300 ticks = {worst:.2g}")
    if not fast:
        print("  (numba is not installed: pip install 'btlang[fast]' adds the numba backend's rows)")
    else:
        print(f"  numba backend: building the simulator (compiling its kernels) took {compile_seconds:.1f} s "
              "(not in the rates below)")
    for name, steps_batch, peer_states, steps_peer in (("safety", 200, 40, 100), ("mlp", 200, 40, 100),
                                                       ("mixed", 2000, 20, 500)):
        X0, bits = workload(sim, name, n, rng)
        _, rate, share = btlang_run(sim, X0, bits, steps_batch)
        _, peer_rate = peer_run(peer, X0[:peer_states], bits[:peer_states], steps_peer)
        if name == "safety":
            peer_safety = peer_rate
        print(f"  {name:<7} btlang {rate:12,.0f} state-steps/s (controllers {share:5.1%} of the step)   "
              f"peer {peer_rate:9,.0f}   ratio {rate / peer_rate:7.1f}x")
        rows = []
        if name == "mlp":  # the same spec with `precision: float32` on the MLP controller
            rows.append(("float32", sim32))
        if fast:
            rows.append(("numba", fast["float64"]))
            if name == "mlp":
                rows.append(("numba f32", fast["float32"]))
        for label, other in rows:
            _, rate_other, share_other = btlang_run(other, X0, bits, steps_batch)
            where = (f"(controllers {share_other:5.1%} of the step)" if share_other > 0
                     else "(controllers inside the fused tick)")
            print(f"  {'':<7} {label:<9} {rate_other:9,.0f} state-steps/s {where:<34}"
                  f"   {'':>13}ratio {rate_other / peer_rate:7.1f}x")
    # The rate by batch size with the MLP active (a dip at N = 10³ shows a per-pass overhead).
    by_size = [("numpy", sim)] + ([("numba f32", fast["float32"])] if fast else [])
    for label, other in by_size:
        rates = {}
        for size in (100, 1_000, 10_000):
            X0, bits = workload(sim, "mlp", size, np.random.default_rng(1))
            rates[size] = max(btlang_run(other, X0, bits, max(20, 200_000 // size))[1] for _ in range(3))
        print(f"  mlp by N ({label}): " + ", ".join(f"N = {k:,}: {r:,.0f}" for k, r in rates.items())
              + f" state-steps/s; N = 1,000 at {rates[1_000] / rates[10_000]:.2f} of N = 10,000")
    # What bounds the safety step: the plant's trigonometry, four RK4 stages of sin θ and cos θ.
    theta = rng.uniform(-np.pi, np.pi, n)
    out = np.empty(n)
    trig = min(_timed(lambda: (np.sin(theta, out=out), np.cos(theta, out=out))) for _ in range(50))
    print(f"  plant trigonometry: sin + cos of {n} float64 angles {trig * 1e6:.0f} us; x 4 RK4 stages = "
          f"{4 * trig * 1e3:.2f} ms of a step; 100x the peer's safety rate allows "
          f"{n / (100 * peer_safety) * 1e3:.2f} ms")


if __name__ == "__main__":
    with recorded(sys.argv, "The batch simulator against a hand-written peer, and the numba backend",
                  "The pendulum tree in btlang's batch simulator (numpy, float32, numba) against the same tree "
                  "hand-written with py_trees, checked first to agree tick by tick, then timed per workload."
                  ) as argv:
        main(argv)
