"""Validated integration of the sampled-data loop (region_checker.flow): the enclosures contain the
trajectories, a proved reach time is never exceeded, and what is not true is not proved."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec
from region_checker.evaluate import IntervalEvaluator, float_function
from region_checker.flow import SampledLoop, box_truth, reach_avoid, track

from conftest import SPECS

TICK = 0.01


def _loop(spec_name: str, controller: str) -> tuple[Any, SampledLoop, Simulator]:
    spec = load_spec(SPECS / spec_name)
    controls = []
    for name, inp in spec.inputs.items():
        u = spec.controllers[controller].outputs[name]
        controls.append(sp.Min(sp.Max(u, inp.bounds[0]), inp.bounds[1]) if inp.bounds is not None else u)
    loop = SampledLoop(spec.state_symbols, [spec.dynamics[n] for n in spec.states],
                       [i.symbol for i in spec.inputs.values()], controls, TICK)
    return spec, loop, Simulator(compile_tree(spec))


CASES = {
    "double integrator, safety law": ("double_integrator.yaml", "u_S"),
    "double integrator, model-based law": ("double_integrator.yaml", "u_MB"),
    "pendulum, model-based law": ("pendulum.yaml", "u_MB"),
    "pendulum, safety law": ("pendulum.yaml", "u_S"),
}
_BUILT: dict[str, Any] = {}


def _case(name: str) -> tuple[Any, SampledLoop, Simulator]:
    if name not in _BUILT:
        _BUILT[name] = _loop(*CASES[name])
    return _BUILT[name]  # type: ignore[no-any-return]


def _fine_trajectories(sim: Simulator, controller: str, X: np.ndarray, ticks: int, substeps: int = 10) -> list:
    """The sampled-data trajectories at each tick: u from the state at the tick, held, RK4 with
    ``substeps`` steps per tick (error ~1e-13, far below any enclosure's width)."""
    out = [X.copy()]
    for _ in range(ticks):
        U = sim.inputs(X, np.full(len(X), -1), only=controller)
        for _ in range(substeps):
            X = sim.plant.rk4(X, U, TICK / substeps)
        out.append(X.copy())
    return out


def _start_box(spec: Any, centre: list[float], width: float) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array(centre, dtype=float) - width / 2
    hi = np.array(centre, dtype=float) + width / 2
    for j, st_ in enumerate(spec.states.values()):
        if st_.cost:
            lo[j] = hi[j] = 0.0
    return lo, hi


@pytest.mark.parametrize("case", list(CASES))
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_enclosures_contain_a_thousand_sampled_trajectories_at_every_tick(case: str, data: Any) -> None:
    spec, loop, sim = _case(case)
    if spec.states.get("theta") is not None:   # pendulum: (y, v, theta, omega, J)
        centre = [data.draw(st.floats(-2, 2)), data.draw(st.floats(-1, 1)), data.draw(st.floats(-3.1, 3.1)),
                  data.draw(st.floats(-1, 1)), 0.0]
    else:                                        # double integrator: (x, v, J)
        centre = [data.draw(st.floats(-8, 8)), data.draw(st.floats(-3, 3)), 0.0]
    width = data.draw(st.sampled_from([1e-3, 1e-2, 5e-2]))
    lo, hi = _start_box(spec, centre, width)
    hulls = track(loop, lo, hi, ticks=40)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    X = lo + (hi - lo) * rng.random((1000, len(lo)))
    X[:2] = [lo, hi]   # two corners among the samples
    controller = CASES[case][1]
    for tick, (X_t, sets) in enumerate(zip(_fine_trajectories(sim, controller, X, len(hulls) - 1), hulls)):
        inside = np.zeros(len(X_t), dtype=bool)
        for set_lo, set_hi in sets:
            inside |= np.any(np.all((X_t[:, None, :] >= set_lo[None] - 1e-9) &
                                    (X_t[:, None, :] <= set_hi[None] + 1e-9), axis=2), axis=1)
        assert inside.all(), f"tick {tick}: {int((~inside).sum())} trajectories outside the enclosure"


def test_a_proved_reach_time_is_never_exceeded_by_ten_thousand_sampled_starts() -> None:
    spec, loop, sim = _case("double integrator, model-based law")
    G = spec.regions["G"]
    lo, hi = np.array([1.0, 0.0, 0.0]), np.array([1.25, 0.25, 0.0])
    result = reach_avoid(loop, lo[None], hi[None], G, sp.true, 20.0)
    assert result.proved.all(), result.reason
    tau = float(result.time[0])
    rng = np.random.default_rng(7)
    X = lo + (hi - lo) * rng.random((10_000, 3))
    reached = np.zeros(len(X), dtype=bool)
    in_G = float_function(spec.state_symbols, G)
    for X_t in _fine_trajectories(sim, "u_MB", X, int(round(tau / TICK)), substeps=2):
        reached |= np.asarray(in_G(*X_t.T), dtype=bool)
    assert reached.all(), f"{int((~reached).sum())} starts had not reached G by the proved τ = {tau}"


def test_what_is_false_is_not_proved() -> None:
    spec, loop, _ = _case("double integrator, model-based law")
    G = spec.regions["G"]
    lo, hi = np.array([[1.0, 0.0, 0.0]]), np.array([[1.25, 0.25, 0.0]])
    # Too short a horizon: G is not reached by then.
    short = reach_avoid(loop, lo, hi, G, sp.true, 0.5)
    assert not short.proved.any() and "horizon" in short.reason[0]
    # A region it must stay in that the trajectories leave (they pass x < 0.9 on the way).
    x = spec.state_symbols[0]
    leaves = reach_avoid(loop, lo, hi, G, x >= 0.9, 20.0)
    assert not leaves.proved.any() and "stay" in leaves.reason[0]


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-3, 3), v=st.floats(-3, 3), w=st.floats(1e-3, 2), seed=st.integers(0, 2**16))
def test_box_truth_true_means_true_at_every_sampled_point(x: float, v: float, w: float, seed: int) -> None:
    """The skeleton enumeration is sound: true on the box ⇒ true at points of the box (and
    false ⇒ false), for the switching region S1'' of the double integrator and its complement."""
    spec, _, _ = _case("double integrator, safety law")
    xs, vs, J = spec.state_symbols
    p = sp.Or(sp.And(sp.Abs(xs) <= 1, J >= 20), sp.And(sp.Abs(vs) <= 2, sp.Not(J >= 20)), xs + vs > 2)
    lo = np.array([[x - w, v - w, 0.0]])
    hi = np.array([[x + w, v + w, 100.0]])
    ev = IntervalEvaluator({s: (lo[:, j], hi[:, j]) for j, s in enumerate(spec.state_symbols)}, 1)
    t, f = box_truth(p, ev)
    rng = np.random.default_rng(seed)
    pts = lo + (hi - lo) * rng.random((400, 3))
    values = np.asarray(float_function(spec.state_symbols, p)(*pts.T), dtype=bool)
    if t[0]:
        assert values.all()
    if f[0]:
        assert not values.any()
