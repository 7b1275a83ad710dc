"""The leaf graph over ticks: in a spec with a period, convergence composed from contracts counted
in ticks, handovers at tick states.

Truth is established here without btlang: every plant below is px' = ux (a held input moves the
state by exactly h·u over a tick), so the sampled loop is an exact recursion, run from many
starts. Removing a side condition of the rule makes a test fail.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import btlang.check.leaf_graph as leaf_graph
from btlang.check import check
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve

SPECS = Path(__file__).parent.parent / "specs"


def _spec(text: str, name: str = "case.bt"):  # type: ignore[no-untyped-def]
    return resolve(load_text(text, name, "bt", SPECS / name))


def _checks(text: str) -> dict:  # type: ignore[type-arg]
    return {c.key: c for c in check(_spec(text), samples=20).checks}


def _sat(v: np.ndarray) -> np.ndarray:
    return np.clip(v, -1.0, 1.0)


def test_the_robot_ticked_every_50_ms_reaches_the_charger_within_its_bound_from_every_start() -> None:
    text = (SPECS / "robot_door.bt").read_text()
    assert "\nperiod 0.05 " in text   # the shipped spec's own period
    checks = _checks(text)
    convergence = checks["tree-convergence"]
    assert convergence.reading == "sampled" and convergence.result.passes, convergence.result.detail
    assert checks["tree-safety"].result.passes and checks["tree-safety"].reading == "sampled"
    tau0 = convergence.result.extra["tau0"]
    # Our own loop: at each tick the tree's active leaf (at_goal? past_door? else to_door), its
    # input held for 0.05 s. Exact for px' = ux, py' = uy.
    h = 0.05
    x = np.random.default_rng(3).uniform(-10, 10, (400, 2))
    arrived = np.full(len(x), np.nan)
    for k in range(int(np.ceil(tau0 / h)) + 1):
        goal = (x[:, 0] - 5) ** 2 + (x[:, 1] - 5) ** 2 <= 0.25
        arrived[np.isnan(arrived) & goal] = k * h
        if not np.isnan(arrived).any() or k * h > 120:
            break
        to_door = np.column_stack([_sat(1 - x[:, 0]), _sat(-x[:, 1])])
        to_goal = np.column_stack([_sat(5 - x[:, 0]), _sat(5 - x[:, 1])])
        u = np.where((x[:, 0] >= 0)[:, None], to_goal, to_door)
        u[goal] = 0.0  # a condition ends the tick: nothing acts
        x = x + h * u
        assert np.all(np.abs(x) <= 10)  # the room is convex and the motion straight: kept between ticks
    assert not np.isnan(arrived).any() and arrived.max() <= tau0


@pytest.mark.slow  # the same path as the corridor robot's test above, on a four-leaf tree
def test_the_docking_robot_ticked_every_50_ms_docks_within_its_bound_from_every_start() -> None:
    text = (SPECS / "robot_dock.bt").read_text()
    assert "\nperiod 0.05 " in text
    checks = _checks(text)
    convergence = checks["tree-convergence"]
    assert convergence.reading == "sampled" and convergence.result.passes, convergence.result.detail
    assert all(checks[f"fts:{leaf}"].reading == "sampled" and checks[f"fts:{leaf}"].result.passes
               for leaf in ("to_door", "through_door", "to_charger", "dock"))
    tau0 = convergence.result.extra["tau0"]
    # Our own loop, exact for px' = ux, py' = uy: at each tick the tree's active leaf (docked?
    # nothing; near the charger, dock; past the door, to_charger; in the doorway, through_door;
    # else to_door), its input saturated and held for 0.05 s.
    h = 0.05
    x = np.random.default_rng(5).uniform(-10, 10, (400, 2))
    x[:4] = [[-10, -10], [-10, 10], [0.49, 0.5], [1.999, -0.5]]   # corners of the room and the corridor
    arrived = np.full(len(x), np.nan)
    through_ticks = np.zeros(len(x), dtype=int)
    for k in range(int(np.ceil(tau0 / h)) + 1):
        px, py = x[:, 0], x[:, 1]
        docked = (px - 5) ** 2 + (py - 5.5) ** 2 <= 1 / 16
        arrived[np.isnan(arrived) & docked] = k * h
        if not np.isnan(arrived).any():
            break
        near = (px - 5) ** 2 + (py - 5) ** 2 <= 1
        past = px >= 0.5
        corridor = (px >= -1.5) & (px <= 2) & (np.abs(py) <= 0.5)
        u = np.column_stack([_sat(-1 - px), _sat(-py)])                                   # to_door
        u = np.where((corridor & ~past)[:, None], np.column_stack([_sat(2 - px), _sat(-py)]), u)
        u = np.where((past & ~near)[:, None], np.column_stack([_sat(5 - px), _sat(5 - py)]), u)
        u = np.where((near & ~docked)[:, None], np.column_stack([_sat((5 - px) / 2), _sat((5.5 - py) / 2)]), u)
        u[docked] = 0.0
        through_ticks += corridor & ~past & ~near & ~docked
        x = x + h * u
        assert np.all(np.abs(x) <= 10)  # straight motion inside a convex room
    assert not np.isnan(arrived).any() and arrived.max() <= tau0
    # The corridor's leaf alone: each start's run through it is within its proved tick count.
    assert through_ticks.max() <= checks["fts:through_door"].result.extra["ticks"]


# Two leaves that undo each other across x = 0, and a goal they never reach from x < 5.
UNDO = """btlang 1
state x in [-12, 12]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = abs(x) > 10
region far = x >= 5
region pos = x > 0
controller push_right = sat(3 - x, 1)
controller push_left = sat(-3 - x, 1)
period 0.1
tree fallback {
  condition far success far
  sequence {
    fallback {
      condition pos success pos
      action right(push_right) success pos fts(from = not O, certificate = -x, decrease = 1/2)
    }
    action left(push_left) success not pos fts(from = not O, certificate = x, decrease = 1/2)
  }
}
guarantees {
  unsafe O
  goal far
}
"""


def _undo_truth() -> bool:
    """Does every start of B₀ reach x ≥ 5 at a tick? (exact recursion)"""
    x = np.linspace(-10, 10, 2001)
    for _ in range(5000):
        far = x >= 5
        u = np.where(far, 0.0, np.where(x > 0, _sat(-3 - x), _sat(3 - x)))
        x = x + 0.1 * u
    return bool(np.all(x >= 5))


def test_leaves_that_undo_each_other_over_ticks_are_a_cycle_and_the_tick_kept_constraints_are_proved(
        monkeypatch: pytest.MonkeyPatch) -> None:
    assert not _undo_truth()  # from x < 5 the state oscillates around 0 for ever
    convergence = _checks(UNDO)["tree-convergence"]
    assert convergence.reading == "sampled" and not convergence.result.verdict.passes
    assert "cycle" in convergence.result.detail
    # Without the one-tick proof, right's region x ≤ 0 would be taken as kept over its ticks (it
    # is not: its push takes x past 0), the edge right → left would go, and a false
    # convergence would be proved.
    def unproved(self, src, omega_i):  # type: ignore[no-untyped-def]
        from btlang.regions.constraints import as_constraints
        import sympy as sp

        return [c >= 0 for c in as_constraints(sp.to_nnf(omega_i)) or []] if src.node.node.kind == "action" else []

    monkeypatch.setattr(leaf_graph.LeafGraph, "_kept_over_a_tick", unproved)
    assert _checks(UNDO)["tree-convergence"].result.passes


def test_a_continuous_time_contract_does_not_count_over_ticks(monkeypatch: pytest.MonkeyPatch) -> None:
    # The high-gain pull of the contract tests, with a rate certificate: true in continuous time,
    # false at h = 0.25 s (it overshoots into a two-cycle around S, exact), so the tree never
    # reaches S from most starts.
    text = """btlang 1
state x in [-2, 2]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = abs(x) > 1.5
region S = abs(x) <= 0.05
controller pull = -10*x
period 0.25
tree fallback {
  condition done success S
  action pulling(pull) success S fts(from = abs(x) <= 1, certificate = x**2, rate = 1)
}
guarantees {
  unsafe O
  from = abs(x) <= 1
  goal S
}
"""
    x = np.linspace(-1, 1, 201)
    for _ in range(2000):
        x = np.where(np.abs(x) <= 0.05, x, x + 0.25 * _sat(-10 * x))
    assert not np.all(np.abs(x) <= 0.05)
    checks = _checks(text)
    assert checks["fts:pulling"].reading == "continuous-time"
    convergence = checks["tree-convergence"]
    assert convergence.verdict.value == "unknown" and "continuous-time loop only" in convergence.result.detail
    # Accepting the continuous-time activity would prove what the loop does not do.
    original = leaf_graph.LeafGraph._usable

    def any_loop(self, lf):  # type: ignore[no-untyped-def]
        from dataclasses import replace

        self.activities = tuple(replace(a, loop="sampled") for a in self.activities)
        return original(self, lf)

    monkeypatch.setattr(leaf_graph.LeafGraph, "_usable", any_loop)
    # (It would still carry the contract's "controllers act at every instant" assumption: the
    # loop check says why it is unknown, the assumption is a second line.)
    assert _checks(text)["tree-convergence"].verdict.value == "proved"
