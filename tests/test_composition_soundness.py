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
from typing import Any

import numpy as np
import pytest
import sympy as sp
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

import btlang.check.contracts as contracts_module
import btlang.check.leaf_graph as leaf_graph_module
import btlang.check.sampled as sampled_module
import region_checker.scope as scope_module
import region_checker.stability as stability_module
from btlang.check import check
from btlang.check.context import affine_in
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from region_checker import Verdict
from region_checker.stability import exp_stable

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


def test_without_the_periodicity_rule_the_angle_certificate_rests_on_the_angle_staying_in_its_period(
        monkeypatch) -> None:
    # Two layers refuse it: the contract's own rule, and the scope of every proof (a proof that
    # reads an angle non-periodically holds provided it stays in [−π, π]). Without the first, the
    # second still keeps it from passing; without both, nothing says so.
    monkeypatch.setattr(contracts_module, "periodic_in", lambda V, s: True)
    checks = _verdicts(_report("angle_certificate.bt"))
    assert not checks["fts:spin"].passes and "theta stays in [−π, π]" in checks["fts:spin"].evidence()
    monkeypatch.setattr(scope_module, "_periodic", lambda e, s: True)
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
    monkeypatch.setattr(sampled_module.SampledStage, "_unresolved", lambda self, *args: None)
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
    monkeypatch.setattr(stability_module, "plain_symbols", lambda exprs: {})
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


# --- families of generated specs, each claim false by an independent simulation --------------------
# A case is (spec text, the truth: a function that establishes by solve_ivp that the claim the
# spec's checks would make is false, returning what it found). The default run takes the first of
# each family; `-m slow` runs them all.

def _timer_case(W: int, C: int) -> tuple[str, Any]:
    """A timer w with domain [0, W]; the leaf `bad` (u = 1, into O) runs once w > C. Claimed
    safe; from x = 0, w = 0 the state enters O = {|x| > 10} at t = C + 10."""
    text = f"""btlang 1
state x in [-12, 12]
state w in [0, {W}]
input u in [-1, 1]
dynamics {{
  x' = u
  w' = 1
}}
region O = abs(x) > 10
region home = abs(x) <= 1
controller centre = {{ u = sat(-x, 1) }}
controller away = {{ u = 1 }}
tree fallback {{
  sequence {{
    condition late success w > {C}
    action bad(away) success O
  }}
  action go(centre) success home fts(from = not O, certificate = abs(x), decrease = 1/2)
}}
guarantees {{
  unsafe O
  goal home
}}
"""

    def truth() -> str:
        def rhs(t: float, s: list[float]) -> list[float]:
            return [1.0 if s[1] > C else float(np.clip(-s[0], -1, 1)), 1.0]
        hit = _first_time(rhs, [0.0, 0.0], lambda t, s: abs(s[0]) - 10.0 - 1e-6, C + 20.0)
        assert hit is not None and hit == pytest.approx(C + 10.0, abs=1e-2)
        return f"enters O at t = {hit:.2f} s"
    return text, truth


def _angle_case(rate: str, k: str) -> tuple[str, Any]:
    """theta' = rate on an angle, V = -k·theta, and a success region that needs x >= 1/2 while
    x' = 0 from B = {x <= 1/4}: never reached. The ranking argument would conclude arrival, but
    V jumps up by 2πk each time the angle wraps."""
    text = f"""btlang 1
state theta angle
state x in [0, 1]
input u in [-1, 1]
dynamics {{
  theta' = {rate} + 0*u
  x' = 0
}}
region there = x >= 1/2
controller c = {{ u = 0 }}
tree fallback {{
  action spin(c) success there fts(from = x <= 1/4, certificate = -{k}*theta, decrease = 1/4)
}}
guarantees {{
  goal there
}}
"""

    def truth() -> str:
        sol = solve_ivp(lambda t, s: [float(sp.Rational(rate)), 0.0], (0, 30), [0.0, 0.1], max_step=0.01,
                        rtol=1e-10, atol=1e-12)
        assert np.all(sol.y[1] < 0.5)  # never in the success region
        V = -float(sp.Rational(k)) * np.arctan2(np.sin(sol.y[0]), np.cos(sol.y[0]))
        assert np.max(np.diff(V)) > 1.0  # and V jumps where the angle wraps
        return "x stays 0.1 for 30 s; V jumps at each wrap"
    return text, truth


def _rotation_case(omega: int, horizon: int) -> tuple[str, Any]:
    """x' = ω·y, y' = -ω·x keeps the radius: from the ring it never reaches r <= 1/2."""
    text = f"""btlang 1
state x in [-2, 2]
state y in [-2, 2]
input u in [-1, 1]
dynamics {{
  x' = {omega}*y + 0*u
  y' = -{omega}*x
}}
region near = x**2 + y**2 <= 1/4
controller c = {{ u = 0 }}
tree fallback {{
  action spin(c) success near fts(from = x**2 + y**2 <= 11/10 and x**2 + y**2 >= 9/10)
}}
guarantees {{
  goal near
  horizon {horizon}
}}
"""

    def truth() -> str:
        sol = solve_ivp(lambda t, s: [omega * s[1], -omega * s[0]], (0, min(horizon, 20)), [1.0, 0.0],
                        rtol=1e-10, atol=1e-12)
        assert np.min(np.hypot(*sol.y)) > 0.999
        return "the radius stays 1"
    return text, truth


def _drift_case(slope: str, y0: int) -> tuple[str, Any]:
    """V = x falls at rate >= 1/4 while y stays in its domain [0, 10]; y' = 1 leaves it, the
    drift y·slope overcomes the law, and from x = 10, y = y0 the state never reaches |x| <= 1."""
    text = f"""btlang 1
state x in [-12, 12]
state y in [0, 10]
input u in [-1, 1]
dynamics {{
  x' = u + {slope}*y
  y' = 1
}}
region O = abs(x) > 11
region done = abs(x) <= 1
controller down = {{ u = sat(-2*x, 1) }}
tree fallback {{
  condition at_done success done
  action go(down) success done fts(from = x >= 1/2 and x <= 10, certificate = x, decrease = 1/4, exits)
}}
guarantees {{
  goal done
  unsafe O
}}
"""

    def truth() -> str:
        a = float(sp.Rational(slope))
        hit = _first_time(lambda t, s: [float(np.clip(-2 * s[0], -1, 1)) + a * s[1], 1.0], [10.0, float(y0)],
                          lambda t, s: s[0] - 1.0, 200.0)
        assert hit is None
        return "never reaches |x| <= 1 within 200 s"
    return text, truth


FAMILIES: dict[str, list[tuple[str, Any]]] = {
    "timer": [_timer_case(W, C) for W in (10, 5, 20, 3, 15, 8) for C in (2 * W, W, W // 2)],
    "angle": [_angle_case(rate, k) for rate in ("1", "2", "1/2", "3") for k in ("1", "2")],
    "rotation": [_rotation_case(omega, horizon) for omega in (100, 60, 200, 150, 80) for horizon in (100, 30)],
    "drift": [_drift_case(slope, y0) for slope in ("1/20", "1/25", "1/15", "1/10") for y0 in (9, 5)],
}


def _chain_case(C: int) -> tuple[str, Any]:
    """Three leaves chained, to_b → to_c → finish, each with a proved contract; finish's law
    turns back to x = 0 once the timer w (domain [0, 10]) passes C. From x = −10, w = 10 finish
    takes over at t = 10 with w = 20 > C, and the state comes to rest at x = 0, outside home = {|x − 4| <= 1/2}: the tree never converges, and the
    condition on w must reach the tree-level verdict through every composition step."""
    text = f"""btlang 1
state x in [-12, 12]
state w in [0, 10]
input u in [-1, 1]
dynamics {{
  x' = u
  w' = 1
}}
region O = abs(x) > 10
region home = abs(x - 4) <= 1/2
region past0 = x >= 0
region past4 = x >= -4
controller to_b_law = {{ u = sat(-3 - x, 1) }}
controller to_c_law = {{ u = sat(1 - x, 1) }}
controller settle = {{ u = if w <= {C} then sat(4 - x, 1) else sat(-x, 1) }}
tree fallback {{
  condition at_home success home
  sequence {{
    fallback {{
      condition is_past0 success past0
      sequence {{
        fallback {{
          condition is_past4 success past4
          action to_b(to_b_law) success past4 fts(from = x >= -10 and x <= -3, certificate = -x, decrease = 1/2)
        }}
        action to_c(to_c_law) success past0 fts(from = x >= -4 and x <= 1, certificate = -x, decrease = 1/2)
      }}
    }}
    action finish(settle) success home fts(from = x >= 0 and x <= 10, certificate = abs(x - 4), decrease = 1/4, safe)
  }}
}}
guarantees {{
  unsafe O
  goal home
  from = x >= -10 and x <= 10
}}
"""

    def truth() -> str:
        def rhs(t: float, s: list[float]) -> list[float]:
            x, w = s
            if abs(x - 4) <= 0.5:
                u = 0.0
            elif x >= 0:
                u = float(np.clip(4 - x, -1, 1)) if w <= C else float(np.clip(-x, -1, 1))
            elif x >= -4:
                u = float(np.clip(1 - x, -1, 1))
            else:
                u = float(np.clip(-3 - x, -1, 1))
            return [u, 1.0]
        sol = solve_ivp(rhs, (0, 60), [-10.0, 10.0], max_step=0.01, rtol=1e-9, atol=1e-12)
        assert np.all(np.abs(sol.y[0] - 4) > 0.5) and abs(sol.y[0][-1]) < 1e-3
        return "rests at x = 0, never home"
    return text, truth


def _strict_case(a: int, delta: str) -> tuple[str, Any]:
    """x' = sqrt(a − x) below a (and back down above it) from B = {x < a}, a safe leaf, with
    O = {x >= a}: B ∩ O = ∅, but from x = a − δ the state reaches x = a ∈ O at t = 2·sqrt(δ)."""
    text = f"""btlang 1
state x in [0, {a + 2}]
input u in [-1, 1]
dynamics {{
  x' = (if x <= {a} then sqrt({a} - x) else -sqrt(x - {a})) + u
}}
region O = x >= {a}
region far = x >= {a + 1}
controller zero = {{ u = 0 }}
tree fallback {{
  action drift(zero) success far fts(from = x < {a}, certificate = -x, decrease = 1/2, safe)
}}
guarantees {{
  unsafe O
  from = x < {a}
}}
"""

    def truth() -> str:
        d = float(sp.Rational(delta))
        hit = _first_time(lambda t, s: [np.sqrt(max(a - s[0], 0.0))], [a - d], lambda t, s: s[0] - a + 1e-9, 10.0)
        assert hit == pytest.approx(2 * np.sqrt(d), abs=1e-3)
        return f"reaches O at t = {hit:.3f} s"
    return text, truth


FAMILIES["chain"] = [_chain_case(C) for C in (10, 12, 8, 9, 11, 15)]
FAMILIES["strict"] = [_strict_case(a, d) for a, d in ((10, "1/2"), (4, "1/4"), (7, "1"), (5, "1/9"), (2, "1/16"), (9, "1/4"))]
GENERATED = [pytest.param(family, k, id=f"{family}-{k}", marks=() if k == 0 else pytest.mark.slow)
             for family, cases in FAMILIES.items() for k in range(len(cases))]


@pytest.mark.parametrize(("family", "k"), GENERATED)
def test_a_generated_false_claim_never_holds(family: str, k: int) -> None:
    text, truth = FAMILIES[family][k]
    found = truth()
    report = check(resolve(load_text(text, f"{family}-{k}.bt", "bt", None)), samples=40)
    assert not report.holds and report.exit_code == 1, (found, [(c.key, c.result.evidence()) for c in report.checks])
    # A check that passes is never one whose claim the truth contradicts.
    passing = {c.key for c in report.checks if c.result.passes}
    if family == "timer":
        assert "tree-safety" not in passing and "tree-convergence" not in passing
    elif family == "chain":
        assert "tree-convergence" not in passing and "fts:finish" not in passing
    elif family == "strict":
        assert "safe:drift" not in passing
    elif family in ("angle", "rotation"):
        assert "fts:spin" not in passing
    else:
        assert "fts:go" not in passing and "tree-convergence" not in passing


# --- parameter ranges against symbol assumptions, and affinity, over families ---------------------
_k = sp.Symbol("k")
STABILITY = [  # (assumptions on k, k's range, field in x (and z), truth: stable for every k in range)
    ({"positive": True}, (-1, 1), lambda x, z, k: {x: -k * x}, False),
    ({"positive": True}, (sp.Rational(1, 2), 2), lambda x, z, k: {x: -k * x}, True),
    ({"negative": True}, (-1, 1), lambda x, z, k: {x: k * x}, False),
    ({"nonzero": True}, (0, 1), lambda x, z, k: {x: -k * x}, False),
    ({"positive": True}, (-1, 1), lambda x, z, k: {x: z, z: -k * x - z}, False),
    ({"positive": True}, (sp.Rational(1, 4), 1), lambda x, z, k: {x: z, z: -k * x - z}, True),
    ({"real": True}, (-2, -1), lambda x, z, k: {x: z, z: k * x - z}, True),
    ({"positive": True}, (-3, -1), lambda x, z, k: {x: z, z: -k * x - z}, False),
]


@pytest.mark.parametrize("case", range(len(STABILITY)))
def test_exponential_stability_is_decided_by_the_declared_range(case: int) -> None:
    assumptions, (lo, hi), field, stable = STABILITY[case]
    x, z, k = sp.Symbol("x"), sp.Symbol("z"), sp.Symbol("k", **assumptions)
    f = field(x, z, k)
    # The truth at the range's vertices, exactly (plain k): every eigenvalue of the linear field
    # has negative real part at both ends of the range, and the fields here are monotone in k.
    plain = {k: _k}
    J = sp.Matrix([[sp.diff(fx.xreplace(plain), s) for s in f] for fx in f.values()])
    at_vertices = all(sp.re(ev) < 0 for v in (lo, hi) for ev in J.xreplace({_k: v}).eigenvals())
    assert at_vertices is stable
    verdict = exp_stable(f, {s: 0 for s in f}, parameters={k: (lo, hi)}).verdict
    assert verdict is (Verdict.PROVED if stable else Verdict.REFUTED)


_u, _y = sp.symbols("u y")
_P = sp.Piecewise((_u, _u > 0), (-_u, True))
AFFINITY = [  # (expression, affine in u)
    (-_y * _P + 2 * (1 - _P), False),
    (sp.Abs(_u) * _y, False),
    (sp.Max(_u, 0), False),
    (sp.sign(_u) + _u, False),
    (_u * _u - _u**2 + _u, True),  # cancels to u
    ((_u + _y) ** 2 - _u**2, True),  # 2uy + y²
    (sp.sin(_y) * _u + sp.exp(_y), True),
    (sp.sin(_u), False),
    (sp.Heaviside(_u) * _y, False),
    (_u * sp.Piecewise((1, _y > 0), (2, True)), True),  # a branch on the state, not the input
]


@pytest.mark.parametrize("case", range(len(AFFINITY)))
def test_affinity_in_the_input_is_decided_on_structure(case: int) -> None:
    expr, affine = AFFINITY[case]
    # The truth: f(u) = a + b·u on a line through three inputs, at several states (exactly).
    def is_affine_at(yv: Any) -> bool:
        g = [expr.xreplace({_u: uv, _y: yv}) for uv in (-2, 0, 1, 3)]
        slope = g[2] - g[1]
        return all(sp.simplify(gv - g[1] - slope * uv) == 0 for gv, uv in zip(g, (-2, 0, 1, 3)))
    assert all(is_affine_at(yv) for yv in (-1, sp.Rational(1, 3), 2)) is affine
    assert affine_in(expr, [_u]) is affine


# --- every discharge is needed: switched off, a true claim that rests on it no longer passes -------
def _passes(name: str, key: str) -> bool:
    return _verdicts(_report(name, samples=20))[key].passes


def test_a_coordinate_read_only_through_bounded_atoms_needs_no_bound() -> None:
    # True: the only action is u = sat(-x, 1), so |x| <= 10 is invariant and x² <= 1/4 is reached
    # within 10 s whatever w is (w' = 0, and w is read through w > 3, |w| <= 1 and x² + w² <= 1/9
    # only, whose values beyond w's bounds are those at them).
    for x0 in (-10.0, -3.0, 7.5, 10.0):
        sol = solve_ivp(lambda t, s: [float(np.clip(-s[0], -1, 1))], (0, 12), [x0], rtol=1e-10, atol=1e-12,
                        dense_output=True)
        assert np.all(np.abs(sol.y[0]) <= 10.0 + 1e-9) and sol.sol(10.0)[0] ** 2 <= 0.25 + 1e-9
    assert _passes("free_timer_read_safely.bt", "tree-convergence")
    # B₀ reaching the declared bound of x bounds x for claims about its points...
    assert _passes("start_set_on_the_bound.bt", "B0⊂Oc")


def test_a_start_set_on_the_domain_s_bound_does_not_vouch_for_its_own_invariance() -> None:
    # ...but not for its own invariance: the exterior shell at x = -11 lies outside the domain, so
    # the search never saw it. True here (sat(-x, 1) pushes inward at x = -11), and proved once
    # the declared bounds leave room for the shell.
    on_bound = _verdicts(_report("start_set_on_the_bound.bt", samples=20))["tree-safety"]
    assert not on_bound.passes and any(a.text == "x stays in [-11, 12]" for a in on_bound.assumptions)
    text = (CASES / "start_set_on_the_bound.bt").read_text().replace("state x in [-11, 12]", "state x in [-12, 12]")
    wider = {c.key: c.result for c in check(resolve(load_text(text, "wider.bt", "bt", None)), samples=20).checks}
    assert wider["tree-safety"].passes, wider["tree-safety"].evidence()


@pytest.mark.parametrize("rule", ["threshold_atom", "abs_threshold_atom", "ellipsoid_atom"])
def test_without_a_saturating_atom_rule_the_free_timer_is_an_assumption(monkeypatch, rule: str) -> None:
    kept = tuple(r for r in scope_module.SATURATING_ATOMS if r.__name__ != rule)
    monkeypatch.setattr(scope_module, "SATURATING_ATOMS", kept)
    checks = _verdicts(_report("free_timer_read_safely.bt", samples=20))
    assert not checks["tree-convergence"].passes
    assert any(a.text == "w stays in [-5, 5]" for a in checks["tree-convergence"].assumptions)


def test_without_the_invariant_set_bound_the_state_coordinate_is_an_assumption(monkeypatch) -> None:
    monkeypatch.setattr(scope_module, "strictly_inside", lambda *args, **kw: False)
    assert not _passes("free_timer_read_safely.bt", "tree-safety")  # only x² <= 100 bounds the x that sat(-x, 1) reads


def test_without_the_start_sets_own_bounds_the_coordinate_on_the_bound_is_an_assumption(monkeypatch) -> None:
    monkeypatch.setattr(scope_module, "bounded_by_itself", lambda *args, **kw: False)
    assert not _passes("start_set_on_the_bound.bt", "B0⊂Oc")


def test_a_clock_threshold_is_found_when_the_operating_regions_are_disjoint_in_it() -> None:
    # The learned leaf (c < 30) and the contract leaf (c >= 30) have disjoint regions, so their
    # conjunction is false; the clock's threshold comes from each region on its own. True: from
    # x = 8 the state is held at 5 until c = 30, then reaches |x| <= 1/2 at t = 34 + ln 2 s.
    def rhs(t: float, s: list[float]) -> list[float]:
        x, c = s
        u = 0.0 if abs(x) <= 0.5 else float(np.clip(5 - x, -1, 1)) if c < 30 else float(np.clip(-x, -1, 1))
        return [u, 1.0]
    arrived = _first_time(rhs, [8.0, 0.0], lambda t, s: abs(s[0]) - 0.5, 100.0)
    assert arrived == pytest.approx(30 + 4 + np.log(2), abs=1e-3)  # 4 s at full speed, then e^{-t} to 1/2
    convergence = _verdicts(_report("clocked_learned_leaf.bt", samples=20))["tree-convergence"]
    assert convergence.verdict is Verdict.PROVED and convergence.passes
    assert "T = 30 s by the clock" in convergence.detail and arrived <= convergence.extra["tau0"]


def _left_right(left: Any, x0: float, t_end: float, dt: float = 1e-3) -> NDArray:
    """The closed-face trees by hand, explicit Euler at a small step (the pushed variant slides on
    x = 5, where an adaptive integrator stalls): done if |x| <= 1/2, else R (u = -1) on x >= 5,
    else L."""
    x, out = x0, []
    for _ in range(int(t_end / dt)):
        u = 0.0 if abs(x) <= 0.5 else -1.0 if x >= 5 else left(x)
        x += dt * u
        out.append(x)
    return np.array(out)


def test_a_handover_impossible_at_a_closed_face_is_not_an_edge() -> None:
    # R's region {x >= 5} meets L's set [-10, 5] only at x = 5, where L's law sat(-x, 1) drives x
    # down: L never hands over to R, the graph R → L is acyclic, and every start arrives.
    def law(x: float) -> float:
        return float(np.clip(-x, -1, 1))
    convergence = _verdicts(_report("closed_face_handover.bt", samples=20))["tree-convergence"]
    assert convergence.verdict is Verdict.PROVED and convergence.extra["path"] == ["R", "L"]
    for x0 in (-10.0, -3.0, 4.99, 5.0, 7.5, 10.0):
        path = _left_right(law, x0, 30.0)
        assert np.argmax(np.abs(path) <= 0.5) * 1e-3 <= convergence.extra["tau0"] and abs(path[-1]) <= 0.5


def test_a_handover_that_does_happen_at_the_face_keeps_the_cycle() -> None:
    # L's law sat(6 - x, 1) drives x across the face: L → R → L for ever at x = 5, never the goal.
    def law(x: float) -> float:
        return float(np.clip(6 - x, -1, 1))
    path = _left_right(law, 1.0, 30.0)
    assert np.all(np.abs(path) > 0.5) and abs(path[-1] - 5) < 1e-2
    report = _report("face_pushed_through.bt", samples=20)
    assert not _verdicts(report)["tree-convergence"].passes and not report.holds


def test_a_handover_inside_the_set_is_an_edge_whatever_the_faces_say() -> None:
    # L's turn meets the bump at x = 4, inside L's set [-10, 10]: the two chatter there for ever.
    x = 0.0
    for _ in range(30_000):
        u = 0.0 if 8 <= x <= 9 else -1.0 if 4 <= x <= 5 else float(np.clip(8.5 - x, -1, 1))
        x += 1e-3 * u
        assert not 8 <= x <= 9
    assert abs(x - 4) < 1e-2
    report = _report("bump_inside_the_set.bt", samples=20)
    assert not _verdicts(report)["tree-convergence"].passes and not report.holds


def test_without_the_interior_condition_the_bump_cycle_would_be_proved_away(monkeypatch) -> None:
    monkeypatch.setattr(leaf_graph_module.LeafGraph, "_misses_interior", lambda self, constraints, omega_j: True)
    assert _verdicts(_report("bump_inside_the_set.bt", samples=20))["tree-convergence"].passes
