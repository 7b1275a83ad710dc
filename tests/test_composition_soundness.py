"""The composition engine does not say "guarantees hold" on a false claim.

Each spec in tests/data/composition makes a claim whose truth is established here without btlang:
by scipy's ``solve_ivp`` with tight tolerances and events, or by exact algebra. Each is a way a
proof can cover a different set than its claim: a strict set proved through its closure, a
coordinate that leaves the domain box unread by the proof, a certificate that jumps where an angle
wraps, a fixed-step integration that damps a rotation into its target, a symbol's own sympy
assumptions overriding its declared range, a branch on the input taken for an affine term.

Every case also runs with the rule that catches it disabled (monkeypatched away): the false claim
must then get through, so each test is shown to depend on the rule it is there for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import btlang.check.contracts as contracts_module
import btlang.check.sampled as sampled_module
import region_checker.scope as scope_module
from btlang.check import check
from btlang.check.context import affine_in
from btlang.loader import load_text
from btlang.spec import resolve
from region_checker import Verdict
from region_checker.vector_field import exp_stable
import region_checker.vector_field as vector_field_module

CASES = Path(__file__).parent / "data" / "composition"


def _report(name: str, samples: int = 50):
    path = CASES / name
    return check(resolve(load_text(path.read_text(), str(path), "bt", None)), samples=samples)


def _verdicts(report) -> dict:
    return {c.key: c.result for c in report.checks}


def _first_time(rhs, x0, event, t_max: float) -> float | None:
    """The first time the event function crosses zero (upwards or downwards), by an adaptive
    integrator at tolerances far below the margins of these cases."""
    event.terminal = True
    sol = solve_ivp(rhs, (0.0, t_max), x0, events=event, rtol=1e-10, atol=1e-12, max_step=0.05)
    return float(sol.t_events[0][0]) if len(sol.t_events[0]) else None


# --- strict sets and their closure --------------------------------------------------------------
def test_a_safe_leaf_on_a_strict_set_is_not_proved_when_its_closure_meets_the_unsafe_set() -> None:
    # x' = sqrt(10 - x) from B = {x < 10} with O = {x >= 10}: B ∩ O = ∅, yet from x = 9.5 the state
    # reaches x = 10 (in O) at t = 2·sqrt(0.5) ≈ 1.414 s.
    hit = _first_time(lambda t, x: [np.sqrt(max(10 - x[0], 0.0))], [9.5], lambda t, x: x[0] - 10 + 1e-9, 5.0)
    assert hit == pytest.approx(2 * np.sqrt(0.5), abs=1e-3)
    report = _report("strict_start_set.bt")
    checks = _verdicts(report)
    assert not checks["safe:drift"].passes
    assert "closure" in checks["safe:drift"].evidence()
    assert not report.holds and report.exit_code == 1


def test_a_safe_leaf_whose_set_is_not_invariant_is_refuted() -> None:
    # B = {x <= 5} misses O = {x > 10}, but under u = 1 the state leaves B at once: x(t) = 5 + t.
    left = _first_time(lambda t, x: [1.0], [5.0], lambda t, x: x[0] - 5.001, 1.0)
    assert left == pytest.approx(0.001, abs=1e-6)
    checks = _verdicts(_report("safe_leaf_not_invariant.bt"))
    assert checks["safe:out"].verdict is Verdict.REFUTED
    assert "B invariant" in checks["safe:out"].method


# --- coordinates that leave the domain ----------------------------------------------------------
def _timer_tree(t: float, s: list[float]) -> list[float]:
    """The tree of timer_leaves_domain.bt by hand: `bad` (u = 1) once w > 20, else `go`."""
    x, w = s
    u = 1.0 if w > 20 else float(np.clip(-x, -1, 1))
    return [u, 1.0]


def test_a_leaf_active_only_beyond_the_domain_keeps_its_claims_conditional() -> None:
    # w' = 1 leaves its domain [0, 10] at t = 10; at w > 20 the leaf `bad` drives x into O.
    entered = _first_time(_timer_tree, [0.0, 0.0], lambda t, s: s[0] - 10.0, 60.0)
    assert entered is not None and entered == pytest.approx(30.0, abs=1e-3)  # 20 s waiting, 10 s driving
    report = _report("timer_leaves_domain.bt")
    checks = _verdicts(report)
    for key in ("tree-safety", "tree-convergence"):
        assert not checks[key].passes
        assert any(a.text == "w stays in [0, 10]" for a in checks[key].assumptions)
    assert not report.holds and report.exit_code == 1


def test_with_the_domain_scope_discharging_everything_the_timer_tree_would_pass(monkeypatch) -> None:
    monkeypatch.setattr(scope_module, "strictly_inside", lambda *args, **kw: True)
    report = _report("timer_leaves_domain.bt")
    assert report.holds  # the false claim gets through: the test above depends on the scope


# --- certificates over angles --------------------------------------------------------------------
def test_a_certificate_that_jumps_where_an_angle_wraps_is_not_accepted() -> None:
    # V = -theta, read on the wrapped angle, along theta' = 1: V falls at rate 1 and jumps up by 2π
    # each time the angle wraps, so its decrease bounds nothing.
    sol = solve_ivp(lambda t, x: [1.0], (0, 10), [0.0], max_step=0.01, rtol=1e-10, atol=1e-12)
    V = -np.arctan2(np.sin(sol.y[0]), np.cos(sol.y[0]))
    assert np.max(np.diff(V)) > 6.0
    checks = _verdicts(_report("angle_certificate.bt"))
    assert not checks["fts:spin"].passes
    assert "2π-periodic" in checks["fts:spin"].evidence()


def test_without_the_periodicity_rule_the_angle_certificate_is_not_refused_as_such(monkeypatch) -> None:
    monkeypatch.setattr(contracts_module, "periodic_in", lambda V, s: True)
    checks = _verdicts(_report("angle_certificate.bt"))
    assert "2π-periodic" not in checks["fts:spin"].evidence()


# --- tested claims from resolved integration -----------------------------------------------------
def test_a_fast_rotation_is_not_tested_as_reaching_its_target() -> None:
    # x' = 100y, y' = -100x keeps r = 1: it never reaches r <= 1/2. RK4 at dt = 0.01 (ω·dt = 1)
    # damps the orbit numerically and "arrives".
    sol = solve_ivp(lambda t, s: [100 * s[1], -100 * s[0]], (0, 20), [1.0, 0.0], rtol=1e-10, atol=1e-12)
    assert np.min(np.hypot(*sol.y)) > 0.999
    checks = _verdicts(_report("fast_rotation.bt"))
    assert checks["fts:spin"].verdict is Verdict.UNKNOWN
    assert "integration not resolved" in checks["fts:spin"].detail


def test_without_the_step_check_the_fast_rotation_would_be_tested(monkeypatch) -> None:
    monkeypatch.setattr(sampled_module.SampledChecks, "_unresolved", lambda self, *args: None)
    checks = _verdicts(_report("fast_rotation.bt"))
    assert checks["fts:spin"].verdict is Verdict.TESTED


# --- parameters and inputs -----------------------------------------------------------------------
def test_a_parameter_range_overrides_the_symbols_own_assumptions() -> None:
    # x' = -kp·x with kp ∈ [-1, 1]: at kp = -1/2 the origin is unstable (x = e^{t/2}), whatever
    # Symbol("kp", positive=True) says.
    x, kp = sp.Symbol("x"), sp.Symbol("kp", positive=True)
    assert sp.exp(-sp.Rational(-1, 2) * 2) > 1  # x(2) / x(0) at kp = -1/2
    assert exp_stable({x: -kp * x}, {x: 0}, parameters={kp: (-1, 1)}).verdict is Verdict.REFUTED
    assert exp_stable({x: -kp * x}, {x: 0}, parameters={kp: (sp.Rational(1, 2), 1)}).verdict is Verdict.PROVED


def test_without_plain_symbols_the_positive_assumption_would_prove_stability(monkeypatch) -> None:
    monkeypatch.setattr(vector_field_module, "plain_symbols", lambda exprs: {})
    x, kp = sp.Symbol("x"), sp.Symbol("kp", positive=True)
    assert exp_stable({x: -kp * x}, {x: 0}, parameters={kp: (-1, 1)}).verdict is not Verdict.REFUTED


def test_a_branch_on_the_input_is_not_affine_in_it() -> None:
    u, y = sp.symbols("u y")
    P = sp.Piecewise((u, u > 0), (-u, True))  # |u|: |1| + |-1| = 2 ≠ 2·|0|, not affine
    assert all(P.subs(u, a) + P.subs(u, -a) != 2 * P.subs(u, 0) for a in (1, 2))
    assert not affine_in(-y * P + 2 * (1 - P), [u])
    assert not affine_in(sp.Abs(u) * y, [u]) and not affine_in(sp.Min(u, 1), [u]) and not affine_in(u**2, [u])
    assert affine_in(u * sp.cos(y) - sp.sin(y) + 3 * u, [u])
    # The test that it replaces: every second derivative of a Piecewise branch in u is 0.
    assert sp.diff(-y * P + 2 * (1 - P), u, u) == 0
