"""An angle read other than 2π-periodically is a coordinate the proof bounds: the checks take it in
[−π, π], the loop does not wrap it. Each spec here is false beyond that period, which our own
integration (solve_ivp, the tree's choice written out by hand) or exact algebra shows; btlang must
not print a plain pass for it."""

from __future__ import annotations

import math

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from btlang.check import check
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from region_checker import Verdict

PUSHED_BEYOND_THE_PERIOD = """btlang 1
state x in [-2, 1]
state th angle
input u in [-1, 1]
dynamics {
  x' = u
  th' = 1
}
region O = x > 0.95 or x < -1
region bad = cos(th/2) < -1/2
controller brake = sat(-x, 1)
controller push = 1
tree sequence {
  action pushing(push) success not bad
  action braking(brake) success false
}
guarantees {
  unsafe O
}
"""

# The braking law's branch on th >= -4 is decided over [-π, π] (always the first branch there).
BRANCH_BEYOND_THE_PERIOD = """btlang 1
state x in [-2, 1]
state th angle
input u in [-1, 1]
dynamics {
  x' = u
  th' = -1
}
region O = x > 0.95 or x < -1
region near = x > 0.5
controller brake = if th >= -4 then -1/10 else 1
controller push = sat(-x, 1)
tree sequence {
  action braking(brake) success not near
  action pushing(push) success false
}
guarantees {
  unsafe O
}
"""

START_BEYOND_THE_PERIOD = """btlang 1
state x in [-2, 2]
state th angle
input u in [-1, 1]
dynamics {
  x' = u
  th' = 0
}
region O = x > 0.95 or x < -1
controller brake = sat(-x, 1)
tree action braking(brake) success false
guarantees {
  unsafe O
  from = (x <= 0.9 or th > 4) and x >= -1
}
"""


def _checks(text: str) -> dict:
    return {c.key: c for c in check(resolve(load_text(text, "angle.bt", "bt", None)), samples=10).checks}


def _first_time_in_O(rate, x0: list[float], t_max: float) -> float | None:
    """Our own integration of the continuous-time loop: the first time x > 0.95 (an event)."""
    event = lambda t, z: z[0] - 0.95  # noqa: E731
    event.terminal, event.direction = True, 1
    run = solve_ivp(rate, (0.0, t_max), x0, events=event, rtol=1e-10, atol=1e-12, max_step=0.01)
    return float(run.t_events[0][0]) if len(run.t_events[0]) else None


def test_a_leaf_skipped_because_its_region_is_empty_on_one_period_is_not_a_proof() -> None:
    def rate(t: float, z: np.ndarray) -> list[float]:
        x, th = z
        pushing = math.cos(th / 2) < -0.5  # not succeeded: the sequence runs it
        return [1.0 if pushing else max(-1.0, min(1.0, -x)), 1.0]

    # From x = 0, th = 0: braking holds x at 0 until th = 4π/3, then the push reaches 0.95 in 0.95 s.
    hit = _first_time_in_O(rate, [0.0, 0.0], 8.0)
    assert hit is not None and abs(hit - (4 * math.pi / 3 + 0.95)) < 1e-6
    safety = _checks(PUSHED_BEYOND_THE_PERIOD)["tree-safety"]
    assert not safety.result.passes, safety.result.evidence()
    assert any("th stays in [−π, π]" in a.text for a in safety.result.assumptions), safety.result.evidence()


def test_a_branch_decided_on_one_period_is_not_a_proof() -> None:
    def rate(t: float, z: np.ndarray) -> list[float]:
        x, th = z
        braking = x > 0.5  # not yet succeeded: the sequence runs it
        u = (-0.1 if th >= -4 else 1.0) if braking else max(-1.0, min(1.0, -x))
        return [u, -1.0]

    # From x = 0.94, th = -π: braking creeps back at 0.1 until th = -4 (t = 4 - π, x = 0.854 > 0.5),
    # then its other branch pushes at 1 and x reaches 0.95 at t = 4 - π + 0.096 + 0.1 (4 - π).
    hit = _first_time_in_O(rate, [0.94, -math.pi], 3.0)
    t_cross = 4 - math.pi
    assert hit is not None and abs(hit - (t_cross + (0.95 - (0.94 - 0.1 * t_cross)))) < 1e-6
    safety = _checks(BRANCH_BEYOND_THE_PERIOD)["tree-safety"]
    assert any("th stays in [−π, π]" in a.text for a in safety.result.assumptions), safety.result.evidence()
    assert not safety.result.passes


def test_a_start_set_that_reads_an_angle_beyond_its_period_is_not_proved_apart_from_O() -> None:
    checks = _checks(START_BEYOND_THE_PERIOD)
    # (x, th) = (0.98, 5) is in B₀ and in O, exactly.
    x, th = sp.symbols("x th")
    B0 = sp.And(sp.Or(x <= sp.Rational(9, 10), th > 4), x >= -1)
    point = {x: sp.Rational(98, 100), th: 5}
    assert bool(B0.subs(point)) and bool((x > sp.Rational(95, 100)).subs(point))
    assert not checks["B0⊂Oc"].result.passes, checks["B0⊂Oc"].result.evidence()
    assert checks["angles-periodic"].verdict is Verdict.UNKNOWN
    assert "guarantees.from" in checks["angles-periodic"].result.evidence()


def test_a_default_start_set_with_no_state_in_the_bounds_is_refuted_as_vacuous() -> None:
    text = """btlang 1
state x in [-2, 2]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = x > -5
controller brake = sat(-x, 1)
tree action braking(brake) success false
guarantees {
  unsafe O
}
"""
    report = check(resolve(load_text(text, "vacuous.bt", "bt", None)), samples=10)
    checks = {c.key: c for c in report.checks}
    assert checks["nonempty:B0"].verdict is Verdict.REFUTED  # every x in [-2, 2] has x > -5
    assert report.exit_code == 1


def test_a_slice_of_an_angle_is_a_bounded_coordinate_not_the_whole_circle() -> None:
    """guarantees.domain th in [0, 1]: the checks see that slice only, so reading th periodically
    does not carry the proof around the circle. From (0, 0), th = t and cos(th) < -1/2 from
    t = 2π/3 on (exact): the unsafe region is entered while th is still below π."""
    text = """btlang 1
state x in [-2, 2]
state th angle
input u in [-1, 1]
dynamics {
  x' = u
  th' = 1
}
region O = abs(x) > 3/2 or cos(th) < -1/2
controller k = sat(-x, 1)
tree sequence {
  action go(k) success false
}
guarantees {
  unsafe O
  domain th in [0, 1]
}
"""
    assert sp.cos(2 * sp.pi / 3) == -sp.Rational(1, 2) and bool(sp.cos(2 * sp.pi / 3 + sp.Rational(1, 100)) < -0.5)
    report = check(resolve(load_text(text, "slice.bt", "bt", None)), samples=10)
    safety = next(c for c in report.checks if c.key == "tree-safety")
    assert not safety.result.passes and "th stays in [0, 1]" in safety.result.evidence()
    assert not report.holds


def test_a_slice_a_hair_wider_than_a_period_reads_as_what_it_is() -> None:
    """[−π, π + 10⁻⁹] is not a period (so it is a bounded coordinate), and its assumption must not
    print as [−π, π]: a bound that no short decimal is shows all the digits that tell it apart."""
    text = PUSHED_BEYOND_THE_PERIOD.replace("  unsafe O\n", "  unsafe O\n  domain th in [-pi, pi + 1/10^9]\n")
    safety = _checks(text)["tree-safety"]
    texts = [a.text for a in safety.result.assumptions]
    assert "th stays in [-3.141592653589793, 3.141592654589793]" in texts, texts
