"""`btlang simulate` and the interpreter behind it."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from btlang.cli import main
from btlang.errors import SimulationError
from btlang.regions import compile_tree
from btlang.regions.semantics import TickWalker
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec

from conftest import SPECS
from helpers import spec_from_data, system


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    return main(list(argv), stdout=out, stderr=err), out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def repaired_sim():
    return Simulator(compile_tree(load_spec(SPECS / "pendulum.yaml")))


@pytest.mark.slow  # the same swing-up through the library: test_event_located_and_tick_integration_agree_on_the_pendulum
def test_from_downright_rest_the_tree_reaches_the_goal_safely() -> None:
    code, out, err = run("simulate", str(SPECS / "pendulum.yaml"), "--x0", "theta=pi", "--t-max", "150",
                         "--format", "json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["reached_goal"] and not summary["entered_unsafe"]
    assert summary["time_to_goal"] < 150


def test_event_located_and_tick_integration_agree_on_the_pendulum(repaired_sim) -> None:
    from btlang.sim.events import run_events

    x0 = np.array([[0.0, 0.0, np.pi, 0.0, 0.0]])
    tick = repaired_sim.run(x0, 60.0, 0.01)
    events = run_events(repaired_sim, x0, 60.0, 0.01)
    # The switch into G is located exactly, the tick finds it at the next multiple of 0.01 s; the
    # zero-order hold shifts the swing-up by well under a tick here.
    assert abs(events.time_to_goal[0] - tick.time_to_goal[0]) < 0.02
    assert events.switches[0] == tick.switches[0] == 1
    assert events.in_goal_at_end[0] and tick.in_goal_at_end[0]
    assert not events.entered_unsafe[0] and not tick.entered_unsafe[0]
    assert abs(events.max_abs["y"][0] - tick.max_abs["y"][0]) < 0.05
    for name in ("data_driven", "model_based"):
        assert abs(events.leaf_time[name][0] - tick.leaf_time[name][0]) < 0.02


CHATTER = """btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
  dynamics:
    x: u
regions:
  A: x >= 0
  B: x >= 2
controllers:
  up: 1
  down: -1
tree:
  sequence:
    - action: a
      controller: up
      success: A
    - action: b
      controller: down
      success: B
"""


def test_chattering_is_reported_by_both_integrators(tmp_path: Path) -> None:
    # Below x = 0 leaf a pushes up; at x >= 0 it succeeds and leaf b pushes down: a sliding mode.
    spec = tmp_path / "chatter.yaml"
    spec.write_text(CHATTER)
    code, out, err = run("simulate", str(spec), "--x0", "x=-0.5", "--t-max", "3", "--force")
    assert code == 0, err
    assert "warning: chattering" in out
    code, out, err = run("simulate", str(spec), "--x0", "x=-0.5", "--t-max", "3", "--force",
                         "--integrator", "events")
    assert code == 0, err
    assert "stopped at t = 0.5 s: chattering" in out and "not continued" in out


def test_event_integrator_is_for_single_runs() -> None:
    code, out, err = run("simulate", str(SPECS / "pendulum.yaml"), "--samples", "3", "--integrator", "events")
    assert code == 2 and "--integrator events runs one trajectory" in err and not out


@pytest.mark.parametrize("samples", [100, pytest.param(1000, marks=pytest.mark.slow)])
def test_monte_carlo_starts_all_reach_goal_none_enter_unsafe(samples: int) -> None:
    code, out, err = run("simulate", str(SPECS / "pendulum.yaml"), "--samples", str(samples), "--t-max", "150",
                         "--format", "json", "--seed", "1")
    assert code == 0, err
    tree = json.loads(out)["runs"]["tree"]
    assert tree["entered_unsafe"] == 0
    assert tree["reached_goal"] == samples and tree["in_goal_at_end"] == samples


def test_interpreter_follows_the_tick_walker(repaired_sim) -> None:
    spec = repaired_sim.spec
    walker = TickWalker(spec)
    X0 = np.array([[0.0, 0.0, np.pi, 0.0, 0.0], [3.0, -1.0, 2.0, 0.5, 0.0], [0.1, 0.0, 0.05, 0.0, 0.0]])
    res = repaired_sim.run(X0, 5.0, 0.01, record=True)
    bit = spec.memory_symbols[0]
    for k in range(0, len(res.trace["t"]), 50):
        for i in range(len(X0)):
            x = res.trace["x"][k, i]
            m = bool(res.trace["memory"][k, i, 0])
            assert walker.tick(x, {bit: m})[1].id == res.trace["leaf"][k, i]


def test_trace_outputs(tmp_path: Path) -> None:
    for suffix in (".csv", ".npz", ".json"):
        target = tmp_path / f"trace{suffix}"
        code, out, err = run("simulate", str(SPECS / "double_integrator.yaml"), "--x0", "x=5", "--t-max", "5",
                             "--trace", str(target))
        assert code == 0, err
        assert target.exists() and target.stat().st_size > 100
    header = (tmp_path / "trace.csv").read_text().splitlines()[0]
    assert header == "t,x,v,J,u,leaf,m_safety"


def test_refuted_checks_block_simulation_unless_forced() -> None:
    code, _, err = run("simulate", str(SPECS / "pendulum_paper.yaml"), "--t-max", "1")
    assert code == 1 and "refuted" in err
    code, out, _ = run("simulate", str(SPECS / "pendulum_paper.yaml"), "--t-max", "1", "--force")
    assert code == 0 and out.startswith("GUARANTEES DO NOT HOLD")


def test_simulate_runs_only_the_safety_checks_and_labels_unproved_safety(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from btlang.check.contracts import Contracts
    from btlang.check.leaf_graph import LeafGraph

    def not_run(self):  # type: ignore[no-untyped-def]
        raise AssertionError("simulate ran a check it does not need")

    monkeypatch.setattr(Contracts, "run", not_run)
    monkeypatch.setattr(LeafGraph, "run", not_run)
    code, out, err = run("simulate", str(SPECS / "robot_door.bt"), "--t-max", "2")
    assert code == 0 and out.startswith("simulation of"), err
    # The cart braked at the wall, ticked every 0.2 s: its sampled safety is unknown (neither proved
    # nor refuted, docs/benchmarks/sampled.md), so the run goes ahead, labelled.
    (tmp_path / "s.bt").write_text((SPECS / "cart_wall.bt").read_text().replace("period 0.1", "period 0.2"))
    code, out, err = run("simulate", str(tmp_path / "s.bt"), "--t-max", "1", "--x0", "x=0")
    assert code == 0 and out.startswith("SAFETY NOT PROVED: simulation of"), (out, err)


def test_nan_in_a_controller_stops_with_a_clear_error() -> None:
    spec = spec_from_data({"btlang": 1, "system": system({"x": {"bounds": [-2, 2]}}),
                           "controllers": {"c": "log(x - 1)"},
                           "tree": {"action": "broken", "controller": "c", "success": "x > 5"}})
    sim = Simulator(compile_tree(spec))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the error names the leaf and the state; no raw RuntimeWarning
        with pytest.raises(SimulationError, match="broken"):
            sim.run(np.array([[0.0]]), 1.0, 0.01)


def test_single_run_reports_margin_cost_and_only(tmp_path: Path) -> None:
    code, out, err = run("simulate", str(SPECS / "double_integrator.yaml"), "--x0", "x=7, v=2", "--t-max", "30",
                         "--format", "json")
    assert code == 0, err
    summary = json.loads(out)
    assert 0 < summary["smallest_margin_to_unsafe"] < 10  # approached the wall, never crossed
    assert summary["final_cost"]["J"] == pytest.approx(30.0, abs=0.02)
    code, out, err = run("simulate", str(SPECS / "double_integrator.yaml"), "--x0", "x=7, v=2", "--t-max", "30",
                         "--only", "u_DD")
    assert code == 0 and out.startswith("controller u_DD alone") and "entered O: YES" in out
    assert run("simulate", str(SPECS / "double_integrator.yaml"), "--only", "nope")[0] == 2


def test_plots_states_phase_portrait_and_region_slice(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    target = tmp_path / "fig.png"
    code, out, err = run("simulate", str(SPECS / "pendulum.yaml"), "--x0", "theta=pi", "--t-max", "20",
                         "--plot", str(target))
    assert code == 0, err
    assert target.stat().st_size > 10_000 and (tmp_path / "fig-phase.png").stat().st_size > 10_000


def test_monte_carlo_reports_progress_on_long_campaigns() -> None:
    code, out, err = run("simulate", str(SPECS / "double_integrator.yaml"), "--samples", "2000", "--t-max", "30")
    assert code == 0
    assert "[simulate] tree: 100%" in err and "min margin" in out
    # Not a terminal: whole lines, one per quarter of the run, never frames rewritten in place.
    assert "\r" not in err
    assert [line for line in err.splitlines() if line.startswith("[simulate] tree")] == \
        [f"[simulate] tree: {q}%" for q in (0, 25, 50, 75, 100)]


BLOWUP = """btlang 1

state x in [-2, 2]
input u in [-1, 1]

dynamics {
  x' = x**2
}

region O = x < -3

controller hold = { u = 0 }

tree sequence {
  action drift(hold) success false
}

guarantees {
  unsafe O
}
"""


def test_a_monte_carlo_counts_the_runs_that_escape_and_a_campaign_keeps_them(tmp_path: Path) -> None:
    """ẋ = x² escapes at t = 1/x₀ from x₀ > 0: over 3 s, the starts above 1/3 (and a few just
    below, RK4 leaving the floats a few steps late is never early) escape; the rest end finite.
    The batch goes on past the first, and a campaign's files keep the count for `btlang report`."""
    spec = tmp_path / "blowup.bt"
    spec.write_text(BLOWUP)
    argv = ["simulate", str(spec), "--samples", "200", "--t-max", "3", "--seed", "3", "--workers", "1"]
    code, out, err = run(*argv, "--format", "json")
    assert code == 0, err
    escaped = json.loads(out)["runs"]["tree"]["escaped"]
    # Starts are uniform on [-2, 2]: those in (1/3, 2] escape, a share of 5/12 of them.
    assert 60 <= escaped <= 110, escaped
    folder = tmp_path / "campaign"
    code, text, err = run(*argv, "--campaign", str(folder))
    assert code == 0, err
    line = next(ln for ln in text.splitlines() if ln.startswith("escaped"))
    assert line.endswith(f"tree {escaped}/200") and "finite escape time" in line
    report = io.StringIO()
    assert main(["report", str(folder)], report, io.StringIO()) == 0
    assert line in report.getvalue().splitlines()
    code, single, err = run("simulate", str(spec), "--x0", "x=1", "--t-max", "3")
    assert code == 0, err
    assert "escaped: by t = 1.0" in single  # the exact escape time is 1
