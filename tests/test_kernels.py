"""The numba backend (btlang.kernels) against the numpy backend: same algorithm, same results.

Every comparison is between two independent implementations of the same semantics: sympy's
numpy printer (lambdify) and the kernel printer; the dispatcher's whole-array passes and the fused
tick; numpy's RK4 and the compiled one. Transcendental functions may round differently in the
last bit (numpy's SIMD routines against the C library's), so trajectories are compared to a
tolerance and decisions (active leaf, memory bits) exactly where no ulp can flip them."""

from __future__ import annotations

import io
import random
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from btlang.cli import main  # noqa: E402
from btlang.errors import SimulationError  # noqa: E402
from btlang.kernels import RowKernel  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.sim.simulate import Simulator  # noqa: E402
from btlang.lang.spec import load_spec  # noqa: E402

from conftest import SPECS  # noqa: E402
from helpers import spec_from_data, system  # noqa: E402
from test_fuzz import random_structure  # noqa: E402

x0, x1 = sp.symbols("x0 x1")
# Values where the functions' edge cases live: 0 (sign, 1/x, log), negatives (log, sqrt), ±1,
# large magnitudes (exp overflow), NaN and inf inputs (min/max propagation).
SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 3.0, 1e-300, -1e3, 800.0, np.inf, -np.inf, np.nan]


def _grid() -> np.ndarray:
    rng = np.random.default_rng(0)
    pairs = [(a, b) for a in SPECIAL for b in SPECIAL]
    return np.vstack([np.array(pairs), rng.normal(scale=3.0, size=(200, 2))])


GRID = _grid()

leaves = st.sampled_from([x0, x1, sp.Integer(2), sp.Rational(-1, 3), sp.Float(0.7), sp.pi])
unary = [sp.sin, sp.cos, sp.exp, sp.log, sp.sqrt, sp.Abs, sp.sign, sp.atan, sp.tan]
binary = [lambda a, b: a + b, lambda a, b: a * b, lambda a, b: a - b, lambda a, b: a / b,
          lambda a, b: sp.Min(a, b), lambda a, b: sp.Max(a, b), sp.atan2, lambda a, b: a ** 2 + b ** 3,
          lambda a, b: sp.Piecewise((a, b > 0), (-a, True))]
expressions = st.recursive(
    leaves,
    lambda inner: st.one_of(st.tuples(st.sampled_from(unary), inner).map(lambda t: t[0](t[1])),
                            st.tuples(st.sampled_from(binary), inner, inner).map(lambda t: t[0](t[1], t[2]))),
    max_leaves=6).filter(lambda e: not e.has(sp.I, sp.zoo, sp.nan, sp.oo, -sp.oo))  # as the grammar refuses


def _agree(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise: both NaN, the same infinity, or close (a few ulps, amplified by the formula)."""
    both_nan = np.isnan(a) & np.isnan(b)
    same = a == b
    close = np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) <= 1e-7 * (1.0 + np.abs(a)))
    return both_nan | same | close


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(expressions, min_size=4, max_size=4))
def test_a_row_kernel_computes_what_lambdify_computes(exprs: list[sp.Expr]) -> None:
    kernel = RowKernel([x0, x1], exprs)
    got = kernel(GRID)
    with np.errstate(all="ignore"):
        for j, e in enumerate(exprs):
            want = np.broadcast_to(np.asarray(sp.lambdify([x0, x1], e, modules="numpy")(GRID[:, 0], GRID[:, 1]),
                                              dtype=float), (len(GRID),))
            # Where the numpy value is finite but huge, a last-bit difference inside is no bug.
            ok = _agree(want, got[:, j]) | (np.abs(want) > 1e12)
            bad = np.flatnonzero(~ok)
            assert not len(bad), (e, GRID[bad[0]], want[bad[0]], got[bad[0], j])


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(expressions, st.sampled_from([-1.0, 0.0, 0.5, 2.0]))
def test_predicates_agree_wherever_no_rounding_can_decide_them(e: sp.Expr, c: float) -> None:
    predicates = [e > c, sp.And(e <= c, x0 < 1), sp.Or(sp.Not(e > c), x1 >= 0)]
    got = RowKernel([x0, x1], predicates, boolean=True)(GRID)
    with np.errstate(all="ignore"):
        value = np.broadcast_to(np.asarray(sp.lambdify([x0, x1], e, modules="numpy")(GRID[:, 0], GRID[:, 1]),
                                           dtype=float), (len(GRID),))
        decided = ~(np.abs(value - c) <= 1e-7 * (1.0 + abs(c)))
        for j, p in enumerate(predicates):
            want = np.broadcast_to(np.asarray(sp.lambdify([x0, x1], p, modules="numpy")(GRID[:, 0], GRID[:, 1]),
                                              dtype=bool), (len(GRID),))
            assert np.array_equal(want[decided], got[decided, j]), p


@pytest.mark.parametrize("smuggled", [sp.Symbol("__import__"), sp.Symbol("os"), sp.Function("system")(x0)])
def test_generated_code_refuses_any_name_it_did_not_print(smuggled: sp.Expr) -> None:
    """A symbol the renaming missed (or a function outside the printer's) never reaches exec."""
    with pytest.raises((ValueError, NotImplementedError)):   # the name check, or the printer refusing
        RowKernel([x0, x1], [x0 + smuggled])


def _starts(sim: Simulator, n: int, seed: int) -> np.ndarray:
    """States inside the spec's state bounds (or a unit box), outside its unsafe region."""
    rng = np.random.default_rng(seed)
    cols = []
    for st_ in sim.spec.states.values():
        lo, hi = (float(b) for b in st_.bounds) if st_.bounds else (-1.0, 1.0)
        cols.append(rng.uniform(lo, hi, n))
    X = np.column_stack(cols)
    return X[~sim.in_unsafe(X)]


def _compare(spec, X0: np.ndarray, t_max: float, dt: float = 0.01, tol: float = 1e-9) -> None:
    compiled = compile_tree(spec)
    a, b = Simulator(compiled), Simulator(compiled, backend="numba")
    ra = a.run(X0, t_max, dt, record=True)
    rb = b.run(X0, t_max, dt, record=True)
    assert np.array_equal(ra.trace["leaf"], rb.trace["leaf"])
    assert np.array_equal(ra.trace["memory"], rb.trace["memory"])
    assert np.max(np.abs(ra.trace["x"] - rb.trace["x"]), initial=0.0) <= tol
    assert np.max(np.abs(ra.trace["u"] - rb.trace["u"]), initial=0.0) <= tol
    assert np.array_equal(ra.switches, rb.switches)
    assert np.array_equal(ra.max_switches_per_second, rb.max_switches_per_second)
    assert np.array_equal(ra.entered_unsafe, rb.entered_unsafe)
    assert np.array_equal(np.isnan(ra.time_to_goal), np.isnan(rb.time_to_goal))
    for name in ra.leaf_time:
        assert np.array_equal(ra.leaf_time[name], rb.leaf_time[name])
    assert np.allclose(ra.min_margin, rb.min_margin, rtol=0, atol=tol, equal_nan=True)


@pytest.fixture(scope="module")
def pendulum_sims():
    compiled = compile_tree(load_spec(SPECS / "pendulum.yaml"))
    return Simulator(compiled), Simulator(compiled, backend="numba")


def test_the_pendulum_tree_runs_the_same_on_both_backends(pendulum_sims) -> None:
    """Every tick's leaf, memory bit and input, over 5 s from B1 and from near downright."""
    a, b = pendulum_sims
    rng = np.random.default_rng(3)
    X0 = np.vstack([_starts(a, 40, 3), np.column_stack([rng.uniform(-0.5, 0.5, 20), rng.uniform(-0.1, 0.1, 20),
                                                        np.pi + rng.uniform(-0.05, 0.05, 20),
                                                        rng.uniform(-0.05, 0.05, 20), np.zeros(20)])])
    ra, rb = a.run(X0, 5.0, record=True), b.run(X0, 5.0, record=True)
    leaves = set(np.unique(ra.trace["leaf"]))
    assert {1, 4} <= leaves, "the starts exercise the safety and the learned (MLP, deferred) leaves"
    assert np.array_equal(ra.trace["leaf"], rb.trace["leaf"])
    assert np.array_equal(ra.trace["memory"], rb.trace["memory"])
    assert np.max(np.abs(ra.trace["x"] - rb.trace["x"])) <= 1e-9


def test_a_long_pendulum_campaign_has_the_same_outcomes(pendulum_sims) -> None:
    a, b = pendulum_sims
    X0 = _starts(a, 60, 11)
    ra, rb = a.run(X0, 60.0, stop_in_goal=True), b.run(X0, 60.0, stop_in_goal=True)
    assert np.array_equal(np.isnan(ra.time_to_goal), np.isnan(rb.time_to_goal))
    assert np.nanmax(np.abs(ra.time_to_goal - rb.time_to_goal)) <= 0.05
    assert np.array_equal(ra.entered_unsafe, rb.entered_unsafe)


def test_a_controller_alone_runs_the_same(pendulum_sims) -> None:
    a, b = pendulum_sims
    X0 = _starts(a, 30, 5)
    for only in ("u_MB", "u_DD"):
        ra, rb = a.run(X0, 3.0, only=only, record=True), b.run(X0, 3.0, only=only, record=True)
        assert np.max(np.abs(ra.trace["x"] - rb.trace["x"])) <= 1e-9
        assert np.array_equal(ra.trace["memory"], rb.trace["memory"])


@pytest.mark.parametrize("name", ["double_integrator.yaml", "undo_cycle.yaml", "robot_dock.bt",
                                  "robot_door.bt", "learned_leaf.yaml", "pendulum_paper.yaml"])
def test_the_shipped_specs_run_the_same_on_both_backends(name: str) -> None:
    spec = load_spec(SPECS / name)
    X0 = _starts(Simulator(compile_tree(spec)), 30, 1)
    _compare(spec, X0, 3.0)


def test_random_structures_tick_the_same_leaves_and_bits() -> None:
    """Conditions (u = 0), switching successes, shared regions, two inputs: the fused tick's
    printed Ω's and memory logic against the dispatcher's passes, tick by tick."""
    rng = random.Random(7)
    for k in range(3):
        spec = spec_from_data(random_structure(rng, 12 + 8 * k))
        X0 = np.random.default_rng(k).uniform(-3, 3, (200, 2))
        _compare(spec, X0, 2.0, dt=0.05)


def test_unbounded_inputs_and_a_tree_without_guarantees_run_the_same() -> None:
    """An input without bounds (no saturation in the kernel) next to a bounded one, a condition."""
    spec = spec_from_data({
        "btlang": 1,
        "system": {"states": {"x": {}, "y": {}}, "inputs": {"u": {}, "w": {"bounds": [-1, 1]}},
                   "dynamics": {"x": "u", "y": "w - y"}},
        "controllers": {"c": {"outputs": {"u": "-3*x + sin(y)", "w": "x**2 - 2"}}},
        "tree": {"fallback": [{"condition": "near", "success": "x**2 + y**2 < 0.01"},
                              {"action": "go", "controller": "c", "success": "abs(x) < 0.001"}]}})
    X0 = np.random.default_rng(4).uniform(-2, 2, (100, 2))
    _compare(spec, X0, 4.0)


def _one_state(controller: str, dynamics: str = "u", period: float | None = None) -> object:
    data = {"btlang": 1, "system": system({"x": {"bounds": [-2, 2]}}), "controllers": {"c": controller},
            "tree": {"action": "broken", "controller": "c", "success": "x > 5"}}
    if period is not None:
        data["period"] = period
    data["system"]["dynamics"] = {"x": dynamics}
    return spec_from_data(data)


@pytest.mark.parametrize("controller, dynamics, message", [
    ("log(x - 1)", "u", r"the controller of leaf 'broken' gave \[nan\] at state \{'x': 0.0\}"),
    ("1/x", "u", r"the controller of leaf 'broken' gave \[inf\] at state \{'x': 0.0\}"),
])
def test_a_non_finite_value_stops_both_backends_with_the_same_error(controller: str, dynamics: str,
                                                                      message: str) -> None:
    spec = _one_state(controller, dynamics)
    X0 = np.array([[1.5], [0.0], [-1.0]])
    for backend in ("numpy", "numba"):
        sim = Simulator(compile_tree(spec), backend=backend)
        with pytest.raises(SimulationError, match=message):
            sim.run(X0, 1.0, 0.01)


@pytest.mark.parametrize("dynamics, exact_escape", [
    # ẋ = x²: x(t) = x₀/(1 − x₀t) escapes at t = 1/x₀ from x₀ > 0 and exists for all time from x₀ ≤ 0.
    ("x**2", [1.0, 2.0, np.nan, np.nan]),
    # ẋ = 1/x from 0: no solution at all (the field is infinite there); from x₀ ≠ 0, x₀·sqrt(1 + 2t/x₀²).
    ("1/(x - 0)", [np.nan, np.nan, np.nan, 0.0]),
])
def test_a_run_that_escapes_is_counted_and_frozen_the_same_on_both_backends(dynamics: str,
                                                                             exact_escape: list[float]) -> None:
    spec = _one_state("0", dynamics)
    X0 = np.array([[1.0], [0.5], [-1.0], [0.0]])
    exact = np.array(exact_escape)
    results = [Simulator(compile_tree(spec), backend=b).run(X0, 3.0, 0.01) for b in ("numpy", "numba")]
    for res in results:
        gone = ~np.isnan(exact)
        assert np.array_equal(np.isnan(res.escape_time), ~gone), res.escape_time
        # RK4 leaves the floats a few steps after the exact escape, never before it.
        assert np.all((res.escape_time[gone] >= exact[gone]) & (res.escape_time[gone] <= exact[gone] + 0.1))
        assert np.isfinite(res.final).all()  # frozen at the last finite state
        # The time a leaf ran stops with the run.
        ran = res.leaf_time["broken"]
        assert np.allclose(ran[gone], res.escape_time[gone] - 0.01) and np.allclose(ran[~gone], 3.0)
        if dynamics == "x**2":  # the run that exists: -1/(1 + t) at t = 3
            assert res.final[2, 0] == pytest.approx(-0.25, abs=1e-7)
    assert np.array_equal(results[0].escape_time, results[1].escape_time, equal_nan=True)


def test_an_escaped_run_stays_frozen_when_its_law_cannot_be_evaluated_at_its_last_state() -> None:
    """With a period the escape happens between ticks, at a state where the next tick's law is NaN
    (sin of an overflowed square): that run is frozen and stops nothing (a live run's NaN still
    stops the batch: the test above)."""
    spec = _one_state("sin(x**2)", "x**2 + 0*u", period=1)
    X0 = np.array([[1.0], [0.3], [0.9]])  # exact escapes at 1, 10/3 (after the run ends) and 10/9
    for backend in ("numpy", "numba"):
        res = Simulator(compile_tree(spec), backend=backend).run(X0, 3.0, 0.01)
        assert np.isnan(res.escape_time[1]) and res.final[1, 0] == pytest.approx(0.3 / (1 - 0.9), rel=1e-6)
        assert 1.0 <= res.escape_time[0] <= 1.1 and 10 / 9 <= res.escape_time[2] <= 10 / 9 + 0.1
        assert np.isfinite(res.final).all()


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    return main(list(argv), stdout=out, stderr=err), out.getvalue(), err.getvalue()


def test_simulate_with_the_numba_backend_prints_the_same_table() -> None:
    argv = ["simulate", str(SPECS / "learned_leaf.yaml"), "--samples", "40", "--t-max", "20", "--seed", "4",
            "--check-samples", "10", "--quiet", "--workers", "1"]
    code_a, out_a, _ = _cli(*argv)
    code_b, out_b, err_b = _cli(*argv, "--backend", "numba")
    assert code_a == code_b == 0, err_b
    assert out_a == out_b and "reached G" in out_a


def test_the_numba_backend_without_numba_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import btlang.kernels

    monkeypatch.setattr(btlang.kernels, "numba_available", lambda: False)
    out_file = tmp_path / "trace.csv"
    code, out, err = _cli("simulate", str(SPECS / "double_integrator.yaml"), "--backend", "numba",
                          "--trace", str(out_file))
    assert code == 2
    assert "pip install 'btlang[fast]'" in err and "Traceback" not in err
    assert not out_file.exists()
    code, _, err = _cli("simulate", str(SPECS / "double_integrator.yaml"), "--backend", "numba",
                        "--integrator", "events")
    assert code == 2 and "--integrator rk4" in err


def test_the_compiled_float32_softplus_is_softplus_to_float32_precision() -> None:
    from btlang.kernels import softplus_f32
    from btlang.mlp import softplus

    z = np.concatenate([np.linspace(-50, 50, 20_000), [1e30, -1e30, 0.0, -0.0, 40.0, -40.0, 17.0, -17.0, 88.0,
                                                       -88.0, np.inf, -np.inf, np.nan]]).astype(np.float32)
    z = np.concatenate([z, np.zeros((-len(z)) % 50, np.float32)]).reshape(-1, 50)
    bias = np.linspace(-1, 1, 50).astype(np.float32)
    got = softplus_f32(z.copy(), bias).astype(np.float64)
    with np.errstate(invalid="ignore"):
        want = softplus(z.astype(np.float64) + bias.astype(np.float64))
    finite = np.isfinite(want)
    assert np.max(np.abs(got[finite] - want[finite]) / np.maximum(1.0, np.abs(want[finite]))) <= 1e-6
    assert np.array_equal(np.isnan(got), np.isnan(want)) and np.array_equal(np.isinf(got), np.isinf(want))
    assert np.all(got[finite] >= 0.0)


def test_the_fused_float32_network_is_the_float32_network(pendulum_sims) -> None:
    from btlang.kernels import FusedMlp

    spec = pendulum_sims[0].spec
    mlp32 = spec.controllers["u_DD"].mlp.with_precision("float32")
    fused = FusedMlp(mlp32)
    rng = np.random.default_rng(2)
    S = np.column_stack([rng.uniform(-50, 50, 3000), rng.uniform(-20, 20, 3000), rng.uniform(-4, 4, 3000),
                         rng.uniform(-10, 10, 3000)])
    X = np.column_stack([S[:, 0], S[:, 1], np.sin(S[:, 2]), np.cos(S[:, 2]), S[:, 3]])
    assert np.max(np.abs(fused(X) - mlp32(X))) <= 3e-5   # bench_mlp: 1e-5; float32 vs float64: 7e-5
    with pytest.raises(ValueError, match="float32"):
        FusedMlp(spec.controllers["u_DD"].mlp)


def test_a_float32_network_on_the_numba_backend_keeps_the_closed_loop(pendulum_sims) -> None:
    spec = pendulum_sims[0].spec
    spec32 = spec.with_mlp("u_DD", spec.controllers["u_DD"].mlp.with_precision("float32"))
    compiled = compile_tree(spec32)
    a, b = Simulator(compiled), Simulator(compiled, backend="numba")
    rng = np.random.default_rng(8)
    X0 = np.column_stack([rng.uniform(-0.5, 0.5, 40), rng.uniform(-0.1, 0.1, 40), np.pi + rng.uniform(-0.05, 0.05, 40),
                          rng.uniform(-0.05, 0.05, 40), np.zeros(40)])
    ra, rb = a.run(X0, 12.0, record=True), b.run(X0, 12.0, record=True)
    assert np.mean(ra.trace["leaf"] == rb.trace["leaf"]) >= 0.999
    assert np.max(np.abs(ra.trace["x"][:100] - rb.trace["x"][:100])) <= 1e-4   # the first second
    assert np.array_equal(np.isnan(ra.time_to_goal), np.isnan(rb.time_to_goal))
    assert np.nanmax(np.abs(ra.time_to_goal - rb.time_to_goal)) <= 0.05
