"""The sampled loop: a tree ticked every h seconds, each input held until the next tick.

The period is part of the spec; `simulate` runs the loop that ticks; `check` proves or refutes
safety for that loop, not for the continuous-time one. Every verdict below is compared with a
truth established here without btlang: exact algebra where the loop has a closed form, and our
own sample-and-hold simulation (``solve_ivp`` between ticks, tight tolerances, events at the
boundary) from the worst start. Each side condition of the rule is also removed (monkeypatched
away) to show that a test fails without it.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import btlang.check.sampled_safety as sampled_safety
from btlang.check import check
from btlang.errors import SpecValidationError
from btlang.lang.emit import to_bt, to_yaml
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from btlang.mlp import Mlp
from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator, substeps
from region_checker import Verdict

from helpers import safety_checks, without_period


def _spec(text: str, tmp_path: Path | None = None, name: str = "case.bt"):
    path = (tmp_path / name) if tmp_path is not None else Path(name)
    if tmp_path is not None:
        path.write_text(text)
    return resolve(load_text(text, str(path), "bt", path))


def held_run(rhs: Callable[[np.ndarray, np.ndarray], np.ndarray], control: Callable[[np.ndarray], np.ndarray],
             x0: list[float], h: float, ticks: int, margin: Callable[[np.ndarray], float]) -> float:
    """Our own sample-and-hold loop: the control computed at each tick and held, the plant between
    ticks by an adaptive integrator; the smallest ``margin`` seen, at the ticks and between them
    (events locate its zero crossings)."""
    x = np.array(x0, float)
    smallest = margin(x)

    def crossing(_t: float, y: np.ndarray) -> float:
        return margin(y)

    for _ in range(ticks):
        u = control(x)
        sol = solve_ivp(lambda _t, y: rhs(y, u), (0.0, h), x, rtol=1e-11, atol=1e-13, events=crossing,
                        dense_output=True, max_step=h / 20)
        grid = sol.sol(np.linspace(0.0, h, 201))
        smallest = min(smallest, float(min(margin(grid[:, k]) for k in range(grid.shape[1]))))
        if len(sol.t_events[0]):
            smallest = min(smallest, 0.0)
        x = sol.y[:, -1]
    return smallest


# --- the period in the language ---------------------------------------------------------------------
WALL = """btlang 1

# A cart on a line pushed toward a wall at x = 1, braked near it.
state x in [-2, 1]
input u in [-1, 1]
param a = {a}

dynamics {{
  x' = {gain}u
}}

region O = x >= 1
region near = x > a
{regions}
controller brake = -1
{push}

period {h}

tree sequence {{
  action braking(brake) success not near
  action pushing(pusher) success false
}}

guarantees {{
  unsafe O
  from = x >= -2 and x < 1
}}
"""


def wall(a: float, h: float, gain: str = "", push: str = "controller pusher = 1", regions: str = "") -> str:
    return WALL.format(a=a, h=h, gain=gain, push=push, regions=regions)


def test_the_period_round_trips_through_both_formats(tmp_path: Path) -> None:
    spec = _spec(wall(0.5, 0.1), tmp_path)
    assert spec.period == pytest.approx(0.1) and spec.reading == "sampled (h = 0.1 s)"
    for text, fmt in ((to_bt(spec.document), "bt"), (to_yaml(spec.document), "yaml")):
        again = resolve(load_text(text, f"x.{fmt}", fmt, tmp_path / f"x.{fmt}"))
        assert again.period == pytest.approx(0.1)
    assert "period: '0.1'" in to_yaml(spec.document) or "period: 0.1" in to_yaml(spec.document)
    no_period = _spec(wall(0.5, 0.1).replace("period 0.1", ""), tmp_path)
    assert no_period.period is None and no_period.reading == "continuous-time"


@pytest.mark.parametrize("period, message", [("0", "the period must be"), ("-1", "the period must be"),
                                             ("100", "the period must be"), ("x", "'x' is a state")])
def test_a_bad_period_is_a_located_error(tmp_path: Path, period: str, message: str) -> None:
    text = wall(0.5, 0.1).replace("period 0.1", f"period {period}")
    with pytest.raises(SpecValidationError) as err:
        _spec(text, tmp_path)
    assert message in str(err.value)
    line = text.splitlines().index(f"period {period}") + 1
    assert err.value.location.line == line


def test_substeps_divide_the_period_exactly() -> None:
    assert substeps(None, 0.01) == (1, 0.01)
    assert substeps(0.1, 0.01) == (10, pytest.approx(0.01))
    n, step = substeps(0.25, 0.01)
    assert n == 25 and n * step == pytest.approx(0.25, abs=1e-15)
    n, step = substeps(0.005, 0.01)  # a period shorter than dt: one step of the period
    assert (n, step) == (1, 0.005)


# --- simulate runs the loop that ticks ----------------------------------------------------------------
PENDULUM_LIKE = """btlang 1
state th in [-4, 4]
state w in [-10, 10]
input u in [-2, 2]
dynamics {{
  th' = w
  w' = -sin(th) - 0.1*w + u
}}
region O = abs(th) > 3.5
region up = abs(th) < 0.3
controller kick = sat(-2*th - w, 2)
controller coast = -0.5*w
period {h}
tree fallback {{
  condition settled success up
  action stabilise(kick) success false
}}
guarantees {{
  unsafe O
}}
"""


def _hand_loop(h: float, dt: float, x0: np.ndarray, t_max: float) -> np.ndarray:
    """The same loop written out: at each tick the leaf and its input, then RK4 substeps."""
    n = max(1, math.ceil(h / dt * (1 - 1e-9)))
    step = h / n

    def f(x: np.ndarray, u: float) -> np.ndarray:
        return np.array([x[1], -np.sin(x[0]) - 0.1 * x[1] + u])

    x = x0.astype(float).copy()
    out = [x.copy()]
    u = 0.0
    for k in range(int(round(t_max / step))):
        if k % n == 0:
            u = 0.0 if abs(x[0]) < 0.3 else float(np.clip(-2 * x[0] - x[1], -2, 2))
        k1 = f(x, u)
        k2 = f(x + step / 2 * k1, u)
        k3 = f(x + step / 2 * k2, u)
        k4 = f(x + step * k3, u)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("h", [0.01, 0.1, 0.25])
def test_simulate_at_a_period_is_the_hand_written_sample_and_hold_loop(h: float) -> None:
    spec = _spec(PENDULUM_LIKE.format(h=h))
    x0 = np.array([[2.0, 0.5], [-1.0, 3.0]])
    run = Simulator(compile_tree(spec)).run(x0, 5.0, 0.01, record=True)
    for row in range(len(x0)):
        mine = _hand_loop(h, 0.01, x0[row], 5.0)
        np.testing.assert_allclose(run.trace["x"][:, row], mine[:-1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(run.final[row], mine[-1], rtol=0, atol=1e-12)
    # Within a tick the input is held: it changes only at multiples of h.
    u = run.trace["u"][:, 0, 0]
    n, _ = substeps(h, 0.01)
    changes = np.flatnonzero(np.diff(u)) + 1
    assert np.all(changes % n == 0)


def test_a_long_period_is_a_different_loop_from_the_continuous_one() -> None:
    fast = Simulator(compile_tree(_spec(PENDULUM_LIKE.format(h=0.01)))).run(np.array([[2.0, 0.5]]), 5.0, 0.01)
    slow = Simulator(compile_tree(_spec(PENDULUM_LIKE.format(h=0.5)))).run(np.array([[2.0, 0.5]]), 5.0, 0.01)
    assert np.max(np.abs(fast.final - slow.final)) > 1e-2


def test_the_events_integrator_refuses_a_sampled_spec(tmp_path: Path, capsys) -> None:
    from btlang.cli import main

    path = tmp_path / "p.bt"
    path.write_text(PENDULUM_LIKE.format(h=0.1))
    code = main(["simulate", str(path), "--x0", "th=2, w=0", "--integrator", "events"])
    err = capsys.readouterr().err
    assert code == 2 and "continuous-time loop" in err and "Traceback" not in err


# --- safety of the sampled loop: a wall, exactly ------------------------------------------------------
# x' = u with |u| <= 1: the push leaf runs where x <= a and moves the cart by at most h per tick
# (u = 1: exactly h). From x = a the cart reaches a + h before the next tick, so the sampled loop
# is safe exactly when a + h < 1 (O = {x >= 1} is closed); the brake runs where x > a and moves
# away. In continuous time the tree is safe for every a < 1.
WALL_CASES = [(a, h) for a in (0.5, 0.8, 0.9, 0.95) for h in (0.04, 0.15, 0.3, 0.55)]


def _wall_truth(a: float, h: float) -> bool:
    margin = held_run(lambda y, u: np.array([u[0]]), lambda y: np.array([1.0 if y[0] <= a else -1.0]),
                      [a], h, 3, lambda y: 1.0 - y[0])
    safe = a + h < 1
    assert (margin > 0) == safe  # the exact answer and the simulation agree
    return safe


@pytest.mark.parametrize("a, h", WALL_CASES)
def test_the_wall_is_proved_safe_exactly_when_the_sampled_loop_is(tmp_path: Path, a: float, h: float) -> None:
    safe = _wall_truth(a, h)
    report = check(_spec(wall(a, h), tmp_path))
    result = next(c for c in report.checks if c.key == "tree-safety")
    assert result.reading == "sampled"
    if safe:
        assert result.result.passes, result.result.evidence()
    else:
        assert not result.result.verdict.passes
        if a + h > 1 + 1e-6:  # strictly past the wall within the tick: a certified exit
            assert result.verdict is Verdict.REFUTED
            x0 = result.result.counterexample["x"]
            assert x0 < 1 and held_run(lambda y, u: np.array([u[0]]), lambda y: np.array([1.0]), [x0], h, 1,
                                       lambda y: 1.0 - y[0]) < 0


def test_the_same_wall_tree_in_continuous_time_is_another_claim(tmp_path: Path) -> None:
    # a + h > 1: refuted for the sampled loop; without the period the checker does not speak of it.
    sampled = check(_spec(wall(0.95, 0.3), tmp_path))
    continuous = check(_spec(wall(0.95, 0.3).replace("period 0.3", ""), tmp_path))
    s = next(c for c in sampled.checks if c.key == "tree-safety")
    c = next(c for c in continuous.checks if c.key == "tree-safety")
    assert s.verdict is Verdict.REFUTED and s.reading == "sampled"
    assert c.verdict is not Verdict.REFUTED and c.reading == "continuous-time"


# --- a nonlinear gain: x' = (1 + x²/4) u --------------------------------------------------------------
# From x = a under u = 1 the cart reaches x = 1 at T = 2 (atan(1/2) − atan(a/2)); the sampled loop
# is safe exactly when T > h. The rule is conservative here (|ẋ| is bounded on a band), so some
# safe cases stay unknown; none of the unsafe ones is proved.
GAIN_CASES = [(0.5, 0.1), (0.8, 0.1), (0.8, 0.2), (0.9, 0.05), (0.9, 0.12), (0.6, 0.5)]


def _gain_truth(a: float, h: float) -> bool:
    T = 2 * (math.atan(0.5) - math.atan(a / 2))
    margin = held_run(lambda y, u: np.array([(1 + y[0] ** 2 / 4) * u[0]]),
                      lambda y: np.array([1.0 if y[0] <= a else -1.0]), [a], h, 3, lambda y: 1.0 - y[0])
    assert (margin > 0) == (T > h)
    return T > h


@pytest.mark.parametrize("a, h", GAIN_CASES)
def test_a_nonlinear_gain_is_never_proved_unsafe_and_the_clear_cases_are_proved(tmp_path: Path, a: float,
                                                                                   h: float) -> None:
    safe = _gain_truth(a, h)
    report = check(_spec(wall(a, h, gain="(1 + x**2/4)*"), tmp_path))
    result = next(c for c in report.checks if c.key == "tree-safety").result
    if not safe:
        assert not result.verdict.passes
    T = 2 * (math.atan(0.5) - math.atan(a / 2))
    if T > 2 * h:  # a clear margin: the rule proves it
        assert result.passes, result.evidence()


# --- a network near the wall ------------------------------------------------------------------------
NETWORK_WALL = """btlang 1

# The push is a network now; a recovery leaf keeps it away from the far end of the rail.
state x in [-2, 1]
input u in [-1, 1]
param a = {a}
dynamics {{
  x' = u
}}
region O = x >= 1
region near = x > a
region far = x < -3/2
controller brake = -1
controller recover = 1
controller pusher = mlp "push.npz" inputs [x]
period {h}
tree sequence {{
  action braking(brake) success not near
  action recovering(recover) success not far
  action pushing(pusher) success false
}}
guarantees {{
  unsafe O
  from = x >= -2 and x < 1
}}
"""


def _pushing_network(path: Path) -> Path:
    """A small network whose output is within 1e-3 of 1 on the whole rail: it pushes into the wall."""
    rng = np.random.default_rng(7)
    w0, b0 = rng.normal(size=(1, 8)), rng.normal(size=8)
    w1 = rng.normal(size=(8, 1)) * 0.01
    b1 = np.array([4.5])
    Mlp((w0, w1), (b0, b1), np.zeros(1), np.ones(1)).save(path)
    return path


@pytest.mark.parametrize("a, h, safe", [(0.6, 0.1, True), (0.85, 0.3, False), (0.7, 0.25, True), (0.9, 0.2, False)])
def test_a_learned_leaf_must_sit_one_period_inside(tmp_path: Path, a: float, h: float, safe: bool) -> None:
    net = _pushing_network(tmp_path / "push.npz")
    spec = _spec(NETWORK_WALL.format(a=a, h=h), tmp_path)
    mlp = spec.controllers["pusher"].mlp
    lo = float(mlp(np.linspace(-2, 1, 301)[:, None]).min())
    assert lo > 0.99 and net.exists()
    # The truth: safe for any input of size <= 1 when a + h < 1 (exact); otherwise our own loop
    # with this network's pushes from x = a crosses the wall.
    margin = held_run(lambda y, u: np.array([u[0]]),
                      lambda y: (np.array([-1.0]) if y[0] > a else np.array([1.0]) if y[0] < -1.5
                                 else mlp(y[None, :])[0]), [a], h, 2,
                      lambda y: 1.0 - y[0])
    assert (margin > 0) == safe == (a + h < 1)
    result = next(c for c in check(spec).checks if c.key == "tree-safety").result
    assert result.passes == safe, result.evidence()
    if not safe:
        assert result.verdict is Verdict.REFUTED


# --- curvature: the shell condition needs the second derivative ---------------------------------------
# x' = v, v' = u; O = {x + v²/2 > 1} (past the braking limit at unit deceleration). Moving away
# (v < 0) a leaf accelerates toward the wall with u = +1/2; otherwise it brakes with u = −1, which
# keeps x + v²/2 constant. In continuous time the set {x + v²/2 <= 1} is invariant (ḣ = −1.5 v > 0
# where the first leaf runs, 0 where the second does). Ticked at h, from the boundary with v = −η
# (η < h/4) the held push turns v positive within the tick and h = 1 − x − v²/2 drops below 0.
CURVE = """btlang 1
state x in [-2, 1.2]
state v in [-1, 1]
input u in [-1, 1]
dynamics {{
  x' = v
  v' = u
}}
region O = x + v**2/2 > 1
region away = v < 0
controller brake = -1
controller push = 1/2
period {h}
tree fallback {{
  sequence {{
    condition moving_away success away
    action pushing(push) success false
  }}
  action braking(brake) success false
}}
guarantees {{
  unsafe O
}}
"""


@pytest.mark.parametrize("h", [0.1, 0.3])
def test_a_push_that_curves_out_within_a_tick_is_refuted(tmp_path: Path, h: float) -> None:
    eta = h / 8
    x0 = [1 - eta ** 2 / 2, -eta]  # on the boundary of O, moving away
    margin = held_run(lambda y, u: np.array([y[1], u[0]]),
                      lambda y: np.array([0.5 if y[1] < 0 else -1.0]), x0, h, 1,
                      lambda y: 1 - y[0] - y[1] ** 2 / 2)
    assert margin < 0  # the sampled loop leaves the safe set
    result = next(c for c in check(_spec(CURVE.format(h=h), tmp_path)).checks if c.key == "tree-safety").result
    assert result.verdict is Verdict.REFUTED, result.evidence()
    ce = result.counterexample
    assert held_run(lambda y, u: np.array([y[1], u[0]]), lambda y: np.array([0.5 if y[1] < 0 else -1.0]),
                    [ce["x"], ce["v"]], h, 1, lambda y: 1 - y[0] - y[1] ** 2 / 2) < 0


# --- each side condition is needed ----------------------------------------------------------------
def test_without_the_curvature_term_the_curving_push_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    real = sampled_safety.band_bounds
    monkeypatch.setattr(sampled_safety, "band_bounds", lambda *args: (real(*args)[0], 0.0))
    monkeypatch.setattr(sampled_safety.SampledTreeSafety, "_refute", lambda *args: None)
    result = next(c for c in check(_spec(CURVE.format(h=0.1), tmp_path)).checks if c.key == "tree-safety").result
    assert result.verdict is Verdict.PROVED


ONNX_WALL = NETWORK_WALL.replace('controller pusher = mlp "push.npz" inputs [x]',
                                 'controller pusher = onnx "{onnx}" inputs [x, 0] outputs {{ u = {out} }}')


@pytest.mark.parametrize("out, safe", [
    ("clip(f0, -1/5, 1/5)", True),            # any held push is at most 1/5: from x <= 19/20, x + t/5 < 1
    ("min(max(f0, -1/5), 1/5)", True),        # the same map spelled with min and max
    ("f0", False),                            # the input box: a push of 1 from 19/20 crosses within 1/20 s
    ("3*clip(f0, -1/5, 1/5)", False),         # pushes up to 3/5: from 19/20 the wall at 1/12 s
    ("clip(f0 + x, -1/5, 1/5)", False),       # reads the state: its range is not taken
    ("max(f0, 2)", False),                    # above the bounds: it always holds 1, into the wall
    ("min(f0, -2)", True),                    # below them: it always holds -1, away from the wall
    ("clip(f0**2 - 3*f0, -1/5, 1/5)", True),  # whole powers and products: defined for every output
    # undefined for some outputs: the interpreter's NaN takes the else branch, a push of 1
    ("if log(1 - (f0 - 1)**2) <= 1 then 1/5 else 1", False),
])
def test_a_network_whose_output_map_bounds_its_push_may_run_closer(tmp_path: Path, out: str, safe: bool) -> None:
    """A network leaf's held input lies in the range of its output map over every real output.
    The truth, by exact algebra (x' = u held): from x <= a = 19/20 a push u <= p keeps
    x(t) = x + u·t < 1 over a tick of 1/10 s exactly when a + p/10 < 1, i.e. p < 1/2; a network
    that outputs 1 everywhere (the pushing network) reaches p under each map that allows it. A map
    whose range lies beyond the bounds holds the bound it saturates to, for every output: 1 (into
    the wall: unsafe) or -1 (away from it: from x >= -3/2, where the recovery leaf takes over,
    x - t stays above -2 over a tick)."""
    onnx_file = Path(__file__).resolve().parent.parent / "specs" / "arch_comp" / "single_pendulum_controller.onnx"
    spec = _spec(ONNX_WALL.format(a=0.95, h=0.1, onnx=onnx_file, out=out), tmp_path)
    result = safety_checks(spec)["tree-safety"].result
    assert result.passes is safe, result.detail


@pytest.mark.parametrize("out, drift, unsafe", [("max(f0, 2)", "u - 2", "x < -1"), ("min(f0, -3)", "u + 2", "x > 1")])
def test_an_output_map_beyond_the_input_bounds_holds_the_bound_it_saturates_to(tmp_path: Path, out: str,
                                                                               drift: str, unsafe: str) -> None:
    """The map's range lies wholly above (below) the bounds [-1, 1]: the loop holds 1 (-1) at every
    tick, whatever the network outputs, so x' = -1 on B₀ = [-1, 2] (x' = 1 on B₀ = [-2, 1]) and, by
    exact algebra, the state leaves B₀ at once from its end -1 (1). Taking the range as a box cut
    to the bounds would give an empty box, and its margin would prove the loop safe."""
    onnx_file = Path(__file__).resolve().parent.parent / "specs" / "arch_comp" / "single_pendulum_controller.onnx"
    text = (f'btlang 1\nstate x in [-2, 2]\ninput u in [-1, 1]\ndynamics {{\n  x\' = {drift}\n}}\n'
            f'region O = {unsafe}\ncontroller net = onnx "{onnx_file}" inputs [x, x] outputs {{ u = {out} }}\n'
            f'period 0.1\ntree sequence {{\n  action run(net) success false\n}}\n'
            f'guarantees {{\n  unsafe O\n  from = not O\n}}\n')
    result = safety_checks(_spec(text, tmp_path))["tree-safety"].result
    assert result.verdict is Verdict.REFUTED, result.detail


def test_without_the_one_period_margin_the_network_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    _pushing_network(tmp_path / "push.npz")
    real = sampled_safety.band_bounds
    monkeypatch.setattr(sampled_safety, "band_bounds", lambda *args: (0.0, real(*args)[1]))
    spec = _spec(NETWORK_WALL.format(a=0.85, h=0.3), tmp_path)
    result = next(c for c in check(spec).checks if c.key == "tree-safety").result
    assert result.passes


def test_without_the_shell_condition_the_wall_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    from region_checker import Result

    monkeypatch.setattr(sampled_safety.SampledTreeSafety, "_shell",
                        lambda self, where, *args: (Result("mutant", Verdict.PROVED, "mutant"), "", [where]))
    monkeypatch.setattr(sampled_safety.SampledTreeSafety, "_refute", lambda *args: None)
    result = next(c for c in check(_spec(wall(0.95, 0.3), tmp_path)).checks if c.key == "tree-safety").result
    assert result.passes


def test_without_the_apriori_enclosure_a_fast_tick_would_be_bounded_on_the_domain(tmp_path: Path,
                                                                                     monkeypatch) -> None:
    # F on the domain box alone (no Picard widening) misses motion that leaves the box within a
    # tick; with the enclosure the bound covers it. The mutant takes E = D.
    monkeypatch.setattr(sampled_safety, "apriori_box", lambda states, f, inputs, lo, hi, *rest: (lo, hi))
    report = check(_spec(wall(0.5, 0.04, gain="(1 + x**2/4)*"), tmp_path))
    mutant = next(c for c in report.checks if c.key == "tree-safety").result
    monkeypatch.undo()
    honest = next(c for c in check(_spec(wall(0.5, 0.04, gain="(1 + x**2/4)*"), tmp_path)).checks
                  if c.key == "tree-safety").result
    assert mutant.passes and honest.passes
    assert float(mutant.detail.split("|ḣ| ≤ ")[1].split(",")[0]) < float(honest.detail.split("|ḣ| ≤ ")[1].split(",")[0])


# --- the other claims are about the continuous-time loop --------------------------------------------
def test_continuous_time_claims_do_not_pass_for_a_sampled_spec(tmp_path: Path) -> None:
    # With a rate, the dock's contract is not counted in ticks, so its proof is continuous-time.
    text = (Path(__file__).parent.parent / "specs" / "robot_dock.bt").read_text()
    assert "\nperiod 0.05 " in text
    with_rate = text.replace("decrease = 1/10,\n          safeguarding", "rate = 2/5,\n          safeguarding")
    assert with_rate != text
    sampled = _spec(with_rate, tmp_path, "dock.bt")
    report = check(sampled, samples=20)
    readings = {c.key: c.reading for c in report.checks}
    assert readings["tree-safety"] == "sampled" and readings["fts:to_door"] == "sampled"
    assert readings["fts:dock"] == "continuous-time"
    continuous = [c for c in report.checks if c.reading == "continuous-time"]
    assert continuous and all(not c.result.passes for c in continuous)
    dock = next(c for c in continuous if c.key == "fts:dock")
    assert dock.verdict is Verdict.PROVED and [a.kind for a in dock.result.assumptions] == ["reading"]
    assert not report.holds


@pytest.mark.slow  # a whole check of the door robot; the reading labels are the test above's
def test_without_its_period_a_spec_is_read_in_continuous_time_throughout(tmp_path: Path) -> None:
    # The door robot's reading at its period is tests/test_sampled_graph.py's.
    door = (Path(__file__).parent.parent / "specs" / "robot_door.bt").read_text()
    continuous = check(_spec(without_period(door), tmp_path, "door_ct.bt"), samples=20)
    assert continuous.holds and {c.reading for c in continuous.checks} == {"any", "continuous-time"}


def test_the_btcpp_export_records_the_period(tmp_path: Path) -> None:
    from xml.etree import ElementTree

    from btlang.interop.btcpp_xml import to_btcpp_xml

    xml = to_btcpp_xml(_spec(wall(0.5, 0.05), tmp_path))
    assert "<!-- btlang period: 0.05 s (tick the tree every 0.05 s" in xml
    ElementTree.fromstring(xml)  # still one well-formed document
    assert "btlang period" not in to_btcpp_xml(_spec(wall(0.5, 0.05).replace("period 0.05", ""), tmp_path))


def test_the_sweep_reads_a_shipped_spec_at_a_period() -> None:
    import importlib.util

    path = Path(__file__).parent.parent / "benchmarks" / "sampled_sweep.py"
    module_spec = importlib.util.spec_from_file_location("sampled_sweep", path)
    sweep = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(sweep)
    door = Path(__file__).parent.parent / "specs" / "robot_door.bt"
    assert sweep.with_period(door, 0.05).period == pytest.approx(0.05)
    verdict, _, evidence = sweep.sampled_safety(door, 0.05)
    assert verdict == "proved", evidence


# --- angles: one point of the circle ----------------------------------------------------------------
ANGLE_WALL = """btlang 1
state th angle
input u in [-1, 1]
dynamics {
  th' = u
}
region O = th < -3
controller push = 1
period 0.1
tree sequence {
  action pushing(push) success false
}
guarantees {
  unsafe O
}
"""

ANGLE_DRIFT = """btlang 1
state x in [-2, 1]
state th angle
input w in [0, 1]
dynamics {
  x' = th**2/16 - 1 + 2*w
  th' = 1
}
region O = x >= 1
region low = x < -1
controller lift = 1
controller coast = 0
period 0.1
tree fallback {
  sequence {
    condition islow success low
    action lifting(lift) success false
  }
  action coasting(coast) success false
}
guarantees {
  unsafe O
  from = x >= -2 and x < 1
}
"""


def test_a_constraint_that_jumps_where_the_angle_wraps_is_not_proved(tmp_path: Path) -> None:
    # From th = 3.1 under u = 1 the angle reaches π at t = π − 3.1 ≈ 0.042 s < h and wraps to −π < −3.
    assert math.pi - 3.1 < 0.1 and -math.pi < -3
    report = check(_spec(ANGLE_WALL, tmp_path))
    checks = {c.key: c for c in report.checks}
    assert not checks["tree-safety"].result.passes and "2π-periodic" in checks["tree-safety"].result.evidence()
    assert not checks["angles-periodic"].result.passes and not report.holds


def test_dynamics_that_are_not_periodic_in_an_angle_are_not_proved(tmp_path: Path) -> None:
    # The simulator does not wrap: th = t, and once th > 4, x' > 0 under either leaf. Our own
    # sample-and-hold loop from (0, 0) leaves B₀ (x reaches 1) before t = 8 s.
    margin = held_run(lambda y, u: np.array([y[1] ** 2 / 16 - 1 + 2 * u[0], 1.0]),
                      lambda y: np.array([1.0 if y[0] < -1 else 0.0]), [0.0, 0.0], 0.1, 80, lambda y: 1 - y[0])
    assert margin < 0
    report = check(_spec(ANGLE_DRIFT, tmp_path))
    checks = {c.key: c for c in report.checks}
    assert not checks["tree-safety"].result.passes
    assert not checks["angles-periodic"].result.passes and "dynamics of x" in checks["angles-periodic"].result.evidence()


def test_periodic_expressions_of_an_angle_pass_the_angle_check(tmp_path: Path) -> None:
    text = ANGLE_DRIFT.replace("th**2/16", "sin(th)**2/2").replace("x >= -2 and x < 1", "x >= -2 and x < 1")
    checks = {c.key: c for c in check(_spec(text, tmp_path)).checks}
    assert checks["angles-periodic"].result.passes


def test_without_the_periodicity_checks_the_angle_wall_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    # The sampled rule's own check, and the scope every proof gets (provided th stays in [−π, π]):
    # either one keeps the wall from passing; without both it would.
    import region_checker.scope as scope

    monkeypatch.setattr(sampled_safety, "not_periodic", lambda exprs, D: None)
    result = next(c for c in check(_spec(ANGLE_WALL, tmp_path)).checks if c.key == "tree-safety").result
    assert not result.passes and "th stays in [−π, π]" in result.evidence()
    monkeypatch.setattr(scope, "_periodic", lambda e, s: True)
    result = next(c for c in check(_spec(ANGLE_WALL, tmp_path)).checks if c.key == "tree-safety").result
    assert result.passes


# --- the one-tick enclosure ------------------------------------------------------------------------
def test_the_enclosure_of_a_point_whose_slow_coordinate_is_pushed_by_the_others_holds_its_flow() -> None:
    """ẇ₃ = u₃ + 2 w₁ w₂ at a state where ẇ₃ ≈ 0 while w₁, w₂ move: a widening proportional to each
    coordinate's own width never covers w₃'s spread, so the first guess fails on the point box and
    its neighbours; the second (the last image, widened by a tenth) closes. Each box must hold the
    exact flow from its corners and centre under its held input (solve_ivp, 101 looks), and the
    boxes of states that move fast still close as they did."""
    import itertools

    import sympy as sp

    from region_checker.sampled_data import apriori_boxes

    w1, w2, w3, u1, u2, u3 = sp.symbols("w1 w2 w3 u1 u2 u3")
    field = [sp.Rational(1, 4) * (u1 + w2 * w3), sp.Rational(1, 2) * (u2 - 3 * w1 * w3), u3 + 2 * w1 * w2]
    x = np.array([-0.457825, -0.372221, -0.0846486])
    u = np.array([0.82004847, 0.70567884, -0.30964304])
    widths = np.array([0.0, 1e-6, 1e-3, 0.05, 0.3])
    lo, hi = x - widths[:, None] / 2, x + widths[:, None] / 2
    E_lo, E_hi, closed = apriori_boxes([w1, w2, w3], field, [u1, u2, u3], lo, hi, u, u, 0.1)
    assert closed.all()

    def rhs(_t: float, w: np.ndarray) -> list[float]:
        return [0.25 * (u[0] + w[1] * w[2]), 0.5 * (u[1] - 3 * w[0] * w[2]), u[2] + 2 * w[0] * w[1]]

    for k in range(len(widths)):
        for start in [*itertools.product(*zip(lo[k], hi[k])), x]:
            sol = solve_ivp(rhs, (0, 0.1), np.array(start, float), rtol=1e-11, atol=1e-13, dense_output=True)
            path = sol.sol(np.linspace(0, 0.1, 101)).T
            assert (path >= E_lo[k] - 1e-12).all() and (path <= E_hi[k] + 1e-12).all(), widths[k]


# --- the one-tick bounds, against the flow they bound ---------------------------------------------------
def _tick_bounds(field: str, h: float, u_bounds=(-1.0, 1.0), closed: bool = False):
    """The bounds of the rule for h = 1 − x under ẋ = field(x, u), from the rule's own pieces
    (for the closed set 1 − x ≥ 0 when ``closed``, else the open 1 − x > 0)."""
    import sympy as sp

    from btlang.check.sampled_safety import TickBounds, band_bounds
    from region_checker.sampled_data import apriori_box
    from region_checker.vector_field import lie_derivative

    x, u = sp.symbols("x u", real=True)
    f = sp.sympify(field, locals={"x": x, "u": u})  # test-side text, not spec text
    hj = 1 - x
    E = apriori_box([x], [f], [u], np.array([-1.0]), np.array([1.0]), np.array([u_bounds[0]]),
                    np.array([u_bounds[1]]), h)
    assert E is not None
    g1 = lie_derivative(hj, {x: f})
    g2 = lie_derivative(g1, {x: f})
    lo, hi = np.array([E[0][0], u_bounds[0]]), np.array([E[1][0], u_bounds[1]])
    F, M = band_bounds(hj, g1, g2, [x, u], lo, hi, h)
    bounds = TickBounds(hj, g1, g2, {x: f}, [x, u], lo, hi, h, [u],
                         [(sp.Rational(u_bounds[0]), sp.Rational(u_bounds[1]))], M, closed)
    return x, u, f, hj, bounds


@pytest.mark.parametrize("field, law, h", [("x**2 + u", "-x**2 + 1/50 - x/10", 0.2),
                                           ("x**2 + u", "-x**2 + 1/2", 0.2),        # pushes on: Euler undershoots
                                           ("x**3/3 + u", "-x**3/3 + (1 - x)/2", 0.15),
                                           ("sin(3*x) + u", "-sin(3*x) + (1 - x)", 0.4)])
@pytest.mark.parametrize("closed", [False, True])
def test_every_one_tick_bound_keeps_the_constraint_along_the_real_flow(field: str, law: str, h: float,
                                                                      closed: bool) -> None:
    """Wherever one of the rule's predicates holds at a tick state of the set, the exact flow under
    the held input keeps 1 − x > 0 (1 − x ≥ 0 for the closed set) over the whole tick (an adaptive
    integration, 200 checkpoints)."""
    import sympy as sp

    x, u, f, hj, bounds = _tick_bounds(field, h, closed=closed)
    k = sp.sympify(law, locals={"x": x})
    held = sp.Min(sp.Max(k, -1), 1)
    rate = lie_derivative_of(hj, f.xreplace({u: held}), x)
    predicates = {"margin": bounds.margin(), "exact": bounds.exact(rate), "third": bounds.third_order(rate, [held])}
    rhs = sp.lambdify((x, u), f)
    u_of = sp.lambdify(x, held)
    # Dense tick states, and for the margin (which holds for any held input) the input box's ends.
    starts = np.concatenate([np.linspace(-1, 1, 801), 1 - np.geomspace(1e-6, 0.3, 200)])
    checked = 0
    for name, p in predicates.items():
        assert p is not None, name
        truth = sp.lambdify(x, p)
        x0s = starts[np.array([bool(truth(x0)) for x0 in starts]) & (starts <= 1)]
        if name == "margin":  # any held input of the box: both of its ends
            x0s, uks = np.concatenate([x0s, x0s]), np.concatenate([np.full(len(x0s), -1.0), np.full(len(x0s), 1.0)])
        else:
            uks = np.array([float(u_of(x0)) for x0 in x0s])
        if len(x0s) == 0:
            continue
        # Every start at once: the components are independent, so one stacked system with the
        # tolerance of each row's own solve.
        sol = solve_ivp(lambda _t, y: np.broadcast_to(rhs(y, uks), y.shape), (0, h), x0s, rtol=1e-11,
                        atol=1e-13, dense_output=True)
        xs = sol.sol(np.linspace(0, h, 201))
        worst = np.argmin(np.min(1 - xs, axis=1))
        if closed:
            assert np.all(1 - xs >= -1e-9), (name, x0s[worst], uks[worst], float(np.min(1 - xs)))
        else:
            assert np.all(1 - xs > 0), (name, x0s[worst], uks[worst], float(np.min(1 - xs)))
        checked += len(x0s)
    assert checked > 100


def lie_derivative_of(hj, f, x):
    return hj.diff(x) * f


def test_the_third_order_bound_looks_inside_the_tick_not_only_at_its_end() -> None:
    """x' = v, v' = u: h = 1 − x is exactly h₀ − v·t − u·t²/2 under a held u (no third-order
    term), so a state moving toward the wall while braking hard dips below 0 inside the tick and
    comes back by its end. The bound must see the dip (its vertex), for every such tick state."""
    import sympy as sp

    from btlang.check.sampled_safety import TickBounds

    x, v, u = sp.symbols("x v u", real=True)
    field = {x: v, v: u}
    hj = 1 - x
    g1 = -v
    g2 = -u
    lo, hi = np.array([-2.0, -2.0, -1.0]), np.array([1.5, 2.0, 1.0])
    h = 0.5
    for closed in (False, True):
        bounds = TickBounds(hj, g1, g2, field, [x, v, u], lo, hi, h, [u], [(sp.Integer(-1), sp.Integer(1))], 1.0,
                             closed)
        held = [sp.Integer(-1)]                         # full braking at every tick
        third = bounds.third_order(-v, held)
        truth = sp.lambdify((x, v), third)
        dips = 0
        for x0 in np.linspace(0.5, 1.0, 101):
            for v0 in np.linspace(0.0, 1.0, 101):
                t = np.linspace(0, h, 501)
                path = 1 - (x0 + v0 * t - t ** 2 / 2)
                if bool(truth(x0, v0)):
                    # (closed: a tick whose lowest point is exactly 0, such as x0 = 0.955, v0 = 0.3, is accepted;
                    # the float path may round it to −2e-16)
                    assert np.all(path[1:] >= -1e-12 if closed else path[1:] > 0), (x0, v0, float(path.min()))
                dips += bool(path.min() < 0 < path[-1])
        assert dips > 50  # states whose tick dips out and back in exist, and none is accepted


# --- found by a fresh adversary: the exact period, and coordinates only the bounds read ------------------
KNIFE = """btlang 1
state x in [-2, 1]
input u in [-1, 1]
param a = -17/10
dynamics {
  x' = u
}
region O = x <= -2
region near = x < a
controller brake = 1
controller pusher = -1
period 0.3
tree sequence {
  action braking(brake) success not near
  action pushing(pusher) success false
}
guarantees {
  unsafe O
  from = x > -2 and x <= 1
}
"""

DRIFT = """btlang 1
state x in [-1, 30]
state th angle
state z in [0, 1/10]
input u in [-11, 11]
dynamics {
  x' = u - 10*sin(th)
  th' = z
  z' = 1
}
region O = x < 0 or x > 20
region low = x < 10
controller up = 10*sin(th) + 1/2
controller down = 10*sin(th) - 1/2
period 0.1
tree fallback {
  sequence {
    condition islow success low
    action lifting(up) success false
  }
  action lowering(down) success false
}
guarantees {
  unsafe O
  from = x >= 0 and x <= 20
}
"""


def test_the_period_is_the_exact_number_the_spec_writes(tmp_path: Path) -> None:
    # 0.3 is 3/10; float(0.3) is below it. From x = -17/10 (in B₀) pushing at u = -1 for 3/10 s
    # ends at x = -2, in O: exact algebra, no integration.
    from fractions import Fraction

    assert Fraction(-17, 10) - Fraction(3, 10) == -2 and Fraction(0.3) < Fraction(3, 10)
    spec = _spec(KNIFE, tmp_path)
    import sympy as sp

    assert spec.period_exact == sp.Rational(3, 10)
    result = next(c for c in check(spec).checks if c.key == "tree-safety").result
    assert not result.passes


def test_a_coordinate_the_bounds_read_is_an_assumption_unless_b0_keeps_it(tmp_path: Path) -> None:
    # z' = 1 leaves z's domain [0, 1/10], and the curvature bound of the rule was taken with z in it.
    # From (x, th, z) = (0.4, -π/2, 60) in B₀, our own loop (lifting: u = 10 sin th + 1/2 = -9.5
    # held) crosses x = 0 within the first tick.
    margin = held_run(lambda y, u: np.array([u[0] - 10 * np.sin(y[1]), y[2], 1.0]),
                      lambda y: np.array([np.clip(10 * np.sin(y[1]) + (0.5 if y[0] < 10 else -0.5), -11, 11)]),
                      [0.4, -math.pi / 2, 60.0], 0.1, 1, lambda y: y[0])
    assert margin < 0
    result = next(c for c in check(_spec(DRIFT, tmp_path)).checks if c.key == "tree-safety").result
    assert not result.passes
    assert any("z stays in" in a.text for a in result.assumptions)


# --- found by a fresh adversary: the input box is the exact one -----------------------------------------
THIRD_BOUND = """btlang 1
state x in [-2, 2]
input u in [-1, 1/3]
dynamics {
  x' = u
}
region O = x >= 1
region near = x > 11/12
controller brake = -1/10
controller pusher = 1
period 1/4
tree sequence {
  action braking(brake) success not near
  action pushing(pusher) success false
}
guarantees {
  unsafe O
  from = x >= -2 and x < 1
}
"""


def test_the_input_box_is_the_exact_one_not_its_floats(tmp_path: Path) -> None:
    # From x = 11/12 (in B₀, not near) the push saturates to 1/3 exactly and reaches
    # 11/12 + (1/3)(1/4) = 1, in O, at the next tick: exact algebra. float(1/3) < 1/3 must not hide it.
    from fractions import Fraction

    assert Fraction(11, 12) + Fraction(1, 3) * Fraction(1, 4) == 1 and Fraction(1 / 3) < Fraction(1, 3)
    result = next(c for c in check(_spec(THIRD_BOUND, tmp_path)).checks if c.key == "tree-safety").result
    assert not result.passes


# --- closed and open sets: a law that lands exactly on the boundary at the tick's end ---------------
def _lands(unsafe: str) -> str:
    """x' = u with u = −2x held for h = 1/2: every tick from x ∈ [0, 2] ends exactly at x = 0."""
    return f"""btlang 1
state x in [-2, 2]
input u in [-4, 4]
dynamics {{
  x' = u
}}
region O = {unsafe}
controller land = -2*x
period 1/2
tree fallback {{
  action landing(land)
}}
guarantees {{
  unsafe O
  from = x >= 0
}}
"""


def test_a_tick_that_ends_on_the_boundary_keeps_a_closed_set_and_leaves_an_open_one(tmp_path: Path) -> None:
    # Exact: x(t) = x0·(1 − 2t) on the first tick, so x(1/2) = 0 and x stays 0 afterwards. The
    # closed set {x ≥ 0} (O = x < 0) is kept; the open set {x > 0} (O = x <= 0) is left at t = 1/2.
    for x0 in (Fraction(k, 8) for k in range(1, 17)):
        assert x0 * (1 - 2 * Fraction(1, 2)) == 0
    closed = safety_checks(_spec(_lands("x < 0"), tmp_path), samples=None)["tree-safety"]
    assert closed.result.verdict is Verdict.PROVED, closed.result.detail
    opened = safety_checks(_spec(_lands("x <= 0").replace("from = x >= 0", "from = x > 0"), tmp_path),
                           samples=None)["tree-safety"]
    assert not opened.result.passes, opened.result.detail


def test_only_a_closed_set_may_be_met_at_the_tick_s_end(tmp_path: Path, monkeypatch) -> None:
    # The rule with every set taken as closed proves the open one: the strictness is what refuses it.
    monkeypatch.setattr(sampled_safety, "is_closed", lambda B0: True)
    opened = safety_checks(_spec(_lands("x <= 0").replace("from = x >= 0", "from = x > 0"), tmp_path),
                           samples=None)["tree-safety"]
    assert opened.result.verdict is Verdict.PROVED


CORRIDOR = """btlang 1
state px in [-2, 3]
input u in [-1, 1]
dynamics {
  px' = u
}
region O = px > 2 or px < -1
controller stop_at_end = sat(2 - px, 1)
period 0.05
tree fallback {
  action along(stop_at_end)
}
guarantees {
  unsafe O
}
"""


def test_a_law_that_stops_exactly_at_the_boundary_is_proved_by_cases(tmp_path: Path, monkeypatch) -> None:
    # Exact: px ← px + h·(2 − px) near the end (unsaturated), so 2 − px shrinks by the factor 1 − h
    # and never turns negative; from px ≥ −1 the law only pushes right. The bound h_j + h·ḣ_j is
    # (2 − px)(1 − h) ≥ 0 there, tight at px = 2, which intervals alone cannot see through the sat.
    x = np.linspace(-1, 2, 3001)
    for _ in range(400):
        x = x + 0.05 * np.clip(2 - x, -1, 1)
        assert np.all((x >= -1) & (x <= 2))
    result = safety_checks(_spec(CORRIDOR, tmp_path), samples=None)["tree-safety"].result
    assert result.passes, result.detail
    # Without the case analysis of the exact bound, the same law is not proved.
    monkeypatch.setattr(sampled_safety, "BudgetedCases", lambda *args: lambda lo, hi: np.zeros(len(lo), bool))
    result = safety_checks(_spec(CORRIDOR, tmp_path), samples=None)["tree-safety"].result
    assert not result.passes


PUSH_RIGHT = """btlang 1
state x in [1, 3]
input u in [-1, 1]
dynamics {
  x' = u
}
period 1/2
region O = x > 2
controller k = sat(exp(1000*x) - exp(1000*x - 1/1000), 1)
tree sequence {
  action go(k) success false
}
guarantees {
  unsafe O
  from = x >= 1 and x <= 2
}
"""


def test_a_case_sympy_cannot_factor_is_left_undecided_not_a_crash(tmp_path: Path) -> None:
    # The law is positive everywhere, so the state does cross x = 2; the exact bound's case analysis
    # meets exp(1000x), which sympy cannot factor: that box is undecided, never a traceback.
    import io

    from btlang.cli import main

    path = tmp_path / "push.bt"
    path.write_text(PUSH_RIGHT)
    import warnings

    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["check", str(path), "--format", "json"], out, err) == 1, err.getvalue()
    assert "Traceback" not in err.getvalue()
    # exp(1000x) overflows where the refuter samples it: an inf there, not numpy's warning on stderr.
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in caught]
    import json

    safety = next(c for c in json.loads(out.getvalue())["checks"] if c["key"] == "tree-safety")
    assert safety["verdict"] != "proved"


# --- refutations the random starts alone would miss ------------------------------------------------
def test_a_condition_that_ends_the_tick_is_refuted_by_the_input_it_holds(tmp_path: Path) -> None:
    """Where ``ok`` fails the tick ends and holds sat(0) = 1/2 (the input box is [1/2, 1]): from
    near the wall that push crosses it within the tick."""
    text = """btlang 1
state x in [-2, 2]
input u in [1/2, 1]
dynamics {
  x' = u
}
region O = x >= 1
controller k = 1/2
period 1/10
tree sequence {
  condition ok success x < 1/2
  action go(k) success false
}
guarantees {
  unsafe O
  from = x >= -2 and x < 1
}
"""
    result = next(c for c in check(_spec(text, tmp_path)).checks if c.key == "tree-safety").result
    assert result.verdict is Verdict.REFUTED, result.evidence()
    x0 = result.counterexample["x"]
    assert 1 / 2 <= x0 < 1   # where the condition fails, so sat(0) is held
    assert held_run(lambda y, u: np.array([u[0]]), lambda y: np.array([0.5]), [x0], 0.1, 1,
                    lambda y: 1 - y[0]) < 0


def test_a_law_that_pushes_out_at_one_point_is_refuted_from_that_point(tmp_path: Path) -> None:
    """sat(−x, 1) everywhere but x = 7/8, where u = 1: no random start finds the point, the shell
    search's own witness does."""
    text = """btlang 1
state x in [-2, 2]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = x > 1 or x < -1
controller k = if x < 7/8 or x > 7/8 then sat(-x, 1) else 1
period 1/4
tree sequence {
  action go(k) success false
}
guarantees {
  unsafe O
  from = x >= -1 and x <= 1
}
"""
    result = next(c for c in check(_spec(text, tmp_path)).checks if c.key == "tree-safety").result
    assert result.verdict is Verdict.REFUTED, result.evidence()
    assert result.counterexample["x"] == 0.875
    assert held_run(lambda y, u: np.array([u[0]]), lambda y: np.array([1.0]), [0.875], 0.25, 1,
                    lambda y: 1 - y[0]) < 0
