"""The leaf graph (btlang.check.leaf_graph) with clocks, switching bits and several activities per
leaf: the four-action docking tree is proved end to end and its τ₀ holds in simulation; a learned
leaf without contract or clock leaves convergence unknown; the paper's template is composed by
the same engine, and without the model-based turn its Theorem 3 gap is reported."""

from __future__ import annotations

import runpy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from btlang.check import (Assumption3, Checker, Contracts, LeafGraph, TemplateMetadata, TemplateShape, TreeSafety,
                          check)
from btlang.check.activity import Bits
from btlang.check.clocks import clocks
from btlang.check.closure import closure_superset
from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec
from region_checker import Verdict
from region_checker.regularity import box_evaluator, discontinuity
from region_checker.propositional import propositionally_unsatisfiable

from conftest import SPECS
from helpers import assert_reaches_goal_within, without_period


def _checks(spec, samples: int = 20) -> dict:
    return {c.key: c for c in check(spec, samples=samples).checks}


def test_four_action_docking_tree_is_proved_and_docks_within_tau0_from_300_starts() -> None:
    # The continuous-time reading; tests/test_sampled_graph.py checks the loop that ticks.
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    spec = resolve(load_text(without_period((SPECS / "robot_dock.bt").read_text()), "dock.bt", "bt", None))
    checks = _checks(spec)
    assert all(c.verdict is Verdict.PROVED for c in checks.values()), \
        {k: c.result.evidence() for k, c in checks.items() if c.verdict is not Verdict.PROVED}
    actions = ["to_door", "through_door", "to_charger", "dock"]
    assert all(f"fts:{a}" in checks for a in actions)
    convergence = checks["tree-convergence"].result
    assert convergence.extra["path"] == actions
    tau0 = convergence.extra["tau0"]
    assert tau0 == pytest.approx(sum(checks[f"fts:{a}"].result.extra["tau"] for a in actions))
    assert_reaches_goal_within(spec, tau0, np.random.default_rng(5).uniform(-10, 10, (300, 2)), dt=0.02)


def test_learned_leaf_without_contract_or_clock_is_safe_and_convergence_unknown() -> None:
    spec = load_spec(SPECS / "learned_leaf.yaml")
    checks = _checks(spec)
    assert checks["tree-safety"].verdict is Verdict.PROVED
    assert "learned_leaf never active in O" in checks["tree-safety"].result.detail
    convergence = checks["tree-convergence"].result
    assert convergence.verdict is Verdict.UNKNOWN
    assert "learned_leaf has no contract and no clock bounds its operating region" in convergence.detail
    # In practice it settles (tested, not proved): from both ends of the core and beyond.
    run = Simulator(compile_tree(spec)).run(np.array([[9.5], [-9.5], [3.0]]), 30.0, 0.01)
    assert np.isfinite(run.time_to_goal).all() and not run.entered_unsafe.any()


def test_learned_weights_are_regenerated_by_their_script() -> None:
    script = runpy.run_path(str(SPECS / "learned" / "train_mlp.py"))
    mlp, provenance = script["build"]()
    assert script["reproduces"](mlp, provenance)
    assert provenance["fresh_states_mse"] < 1e-4  # on states from a seed the training never saw


def test_the_paper_template_is_composed_by_the_leaf_graph_with_the_clock() -> None:
    # The double integrator without its certificates (with them, every check is proved:
    # test_check.py): the composition rests on simulated reach claims, and says so.
    spec = _without_contracts(SPECS / "double_integrator.yaml")
    convergence = _checks(spec)["tree-convergence"]
    assert convergence.verdict is Verdict.TESTED
    assert "data_driven (while J < 20) never run" in convergence.result.detail
    assert convergence.result.extra["T"] == pytest.approx(20.0) and convergence.result.extra["T"] >= 20.0
    assert "MB-turn" in convergence.result.detail and "safety-FTS" in convergence.result.detail


def _without_contracts(path: Path) -> Any:
    """The spec with every `fts:` line removed (the shipped certificates are one line each)."""
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    text = "".join(line for line in path.read_text().splitlines(keepends=True) if not line.lstrip().startswith("fts:"))
    return resolve(load_text(text, str(path), "yaml", path))


def test_theorem_3_gap_is_reported_without_the_model_based_turn() -> None:
    # Without the activity from anywhere, the model-based leaf can take over from the learned
    # leaf when the clock runs out, at states of S1'' outside S1': nothing covers them.
    checker = Checker(_without_contracts(SPECS / "double_integrator.yaml"), samples=20)
    safety = TreeSafety(checker).run()
    contracts = Contracts(checker).run()
    roles = TemplateShape(checker).run()
    assert roles is not None and TemplateMetadata(checker, roles).run()
    template = Assumption3(checker, roles, contracts).run()
    activities = [a for a in contracts.activities + template.activities if a.label != "any entry"]
    LeafGraph(checker, safety, activities).run()
    result = checker.report.checks[-1].result
    assert result.verdict is Verdict.UNKNOWN
    assert "model_based can become active from data_driven outside the start sets" in result.detail


def test_bits_in_force_refine_the_operating_regions() -> None:
    spec = load_spec(SPECS / "pendulum.yaml")
    checker = Checker(spec)
    bits = Bits(spec)
    assert len(bits) == 1
    omega = checker.compiled.concrete(checker.compiled.by_name("safety").omega)
    # With the bit on, the safety leaf's region S1ᶜ meets S1' ∪ S1'' only in S1' ∖ S1'' = ∅.
    on = bits.refined(omega, (True,))
    from region_checker import is_empty
    assert is_empty(on, checker.domain).verdict is Verdict.PROVED
    assert [c.name for c in clocks(spec, checker.domain)] == ["J"]


def test_propositional_skeleton_decides_what_boxes_cannot() -> None:
    x, v, J = sp.symbols("x v J", real=True)
    K = sp.And(sp.Abs(x + v * sp.Abs(v) / 4) <= 10, sp.Abs(x) <= 10)
    assert propositionally_unsatisfiable(sp.And(K, sp.Not(sp.And(J >= 30, K)), J >= 30))
    assert not propositionally_unsatisfiable(sp.And(K, J >= 30))
    # Not for relations that may be undefined: sqrt(x) < 1 and sqrt(x) >= 1 both fail at x < 0.
    assert not propositionally_unsatisfiable(sp.And(sp.sqrt(x) < 1, sp.Not(sp.sqrt(x) < 1)))


def test_closure_keeps_only_relations_proved_continuous() -> None:
    y, t = sp.symbols("y t", real=True)
    box = box_evaluator({y: (-1.0, 1.0), t: (-3.2, 3.2)})
    wrap = sp.atan2(sp.sin(t - sp.pi), sp.cos(t - sp.pi))
    assert discontinuity(sp.Abs(wrap), box) is None and discontinuity(wrap**2, box) is None
    assert discontinuity(y * wrap, box) is not None
    closed = closure_superset(sp.And(sp.Abs(wrap) < sp.Rational(1, 2), y * wrap < 1, y > 0), box)
    assert closed == sp.And(sp.Abs(wrap) <= sp.Rational(1, 2), y >= 0)


def test_a_safe_promise_whose_start_set_meets_O_is_refuted_with_a_verified_state() -> None:
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve
    from region_checker.evaluate import exact_truth

    text = without_period((SPECS / "robot_dock.bt").read_text()).replace("fts(from = not O and past_door,",
                                                                         "fts(from = past_door,")
    spec = resolve(load_text(text, "dock.bt", "bt", None))
    result = _checks(spec)["safe:to_charger"]
    assert result.safety and result.verdict is Verdict.REFUTED
    point = result.result.counterexample
    O = spec.regions["O"]
    assert exact_truth(O, spec.state_symbols, [point["px"], point["py"]]) is True
    assert exact_truth(spec.node("to_charger").fts.start.predicate, spec.state_symbols,
                       [point["px"], point["py"]]) is True


@pytest.mark.parametrize("name, summary, code, x0", [
    ("robot_door.bt", "9 proved", 0, "px=-8,py=-6"),
    # The docking tree's check is the slow one; its verdicts are the default run's elsewhere.
    pytest.param("robot_dock.bt", "15 proved", 0, "px=-8,py=-6", marks=pytest.mark.slow),
    ("undo_cycle.yaml", "9 proved, 1 unknown", 1, "x=-6"),
    ("learned_leaf.yaml", "8 proved, 1 unknown", 1, "x=9.5"),
])
def test_cli_checks_and_simulates_the_shipped_trees(name: str, summary: str, code: int, x0: str) -> None:
    import io

    from btlang.cli import main

    out, err = io.StringIO(), io.StringIO()
    assert main(["check", str(SPECS / name)], stdout=out, stderr=err) == code
    assert f"summary: {summary} (" in out.getvalue()
    # Not the paper's shape, and no safety check refuted: simulate runs it without --force.
    out = io.StringIO()
    assert main(["simulate", str(SPECS / name), "--x0", x0, "--t-max", "30"], stdout=out, stderr=err) == 0
    assert "entered O: no" in out.getvalue()


def test_a_contract_without_certificate_is_tested_and_so_is_the_composed_claim() -> None:
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    # A contract without a certificate has a continuous-time proof only: the door robot read so.
    text = without_period((SPECS / "robot_door.bt").read_text()).replace(
        "fts(from = not O and past_door, certificate = sqrt((px - goal_x)**2 + (py - goal_y)**2), decrease = 1/4)",
        "fts(from = not O and past_door)")
    spec = resolve(load_text(text, "door.bt", "bt", None))
    checks = _checks(spec)
    to_goal = checks["fts:to_goal"]
    assert to_goal.verdict is Verdict.TESTED and to_goal.result.samples == 20
    assert "B invariant: proved" in to_goal.result.detail  # the parts that can be proved still are
    convergence = checks["tree-convergence"]
    assert convergence.verdict is Verdict.TESTED and "tested, not proved: fts:to_goal" in convergence.result.detail
    assert convergence.result.extra["tau0"] == pytest.approx(checks["fts:to_door"].result.extra["tau"]
                                                             + to_goal.result.extra["tau"])


def test_exponential_certificate_gives_the_log_bound_and_a_wrong_rate_fails_at_a_verified_state() -> None:
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve
    from region_checker.evaluate import exact_truth

    # The docking robot read in continuous time, its dock contracting at rate 2/5 (the law's 1/2).
    continuous = without_period((SPECS / "robot_dock.bt").read_text()).replace("decrease = 1/10,", "rate = 2/5,")
    assert "rate = 2/5" in continuous
    spec = resolve(load_text(continuous, "dock.bt", "bt", None))
    dock = _checks(spec)["fts:dock"].result
    assert dock.verdict is Verdict.PROVED and dock.method.startswith("exponential ranking certificate")
    assert dock.extra["tau"] < 6.0  # ln(sup V / c)/λ, tighter than the linear bound (15.4 s)
    # The law contracts at rate 1/2, so a claimed rate of 1 is false at a verified state: the
    # certificate fails there (the contract's reach claim is then unknown, not refuted).
    text = continuous.replace("rate = 2/5", "rate = 1")
    wrong = resolve(load_text(text, "dock.bt", "bt", None))
    result = _checks(wrong)["fts:dock"].result
    assert result.verdict is Verdict.UNKNOWN and "V̇ ≤ −λV" in result.method
    point = [result.counterexample["px"], result.counterexample["py"]]
    c = wrong.node("dock").fts
    f = Checker(wrong).field_under("dock_law", with_cost=True)
    from region_checker.vector_field import lie_derivative
    violation = sp.And(c.start.predicate, sp.Not(wrong.node("dock").success.predicate),
                       lie_derivative(c.certificate, f) + c.rate * c.certificate > 0)
    assert exact_truth(violation, wrong.state_symbols, point) is True


def _contract_times_hold(n: int) -> None:
    """Each proved contract of the docking tree, read in continuous time: n starts of B under the
    leaf alone all reach its success region within the proved τ, never leaving B. (The contracts
    counted in ticks are checked against the ticking loop in tests/test_sampled_graph.py.)"""
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    spec = resolve(load_text(without_period((SPECS / "robot_dock.bt").read_text()), "dock.bt", "bt", None))
    checker = Checker(spec, samples=n)
    report = checker.run()
    for leaf in ("to_door", "through_door", "to_charger", "dock"):
        proved = next(c for c in report.checks if c.key == f"fts:{leaf}").result
        assert proved.verdict is Verdict.PROVED
        node = spec.node(leaf)
        B = node.fts.start.predicate
        starts = checker.sample(B, n, seed=99)
        run = Contracts(checker)._reach(starts, node.controller, node.success.predicate, proved.extra["tau"] + 0.02,
                             leaf, stay_in=B)
        assert run.verdict is Verdict.TESTED, (leaf, run.detail)
        assert run.extra["worst_time"] <= proved.extra["tau"]


def test_proved_contract_times_hold_for_500_simulated_starts_each() -> None:
    _contract_times_hold(500)


@pytest.mark.slow
def test_proved_contract_times_hold_for_ten_thousand_simulated_starts_each() -> None:
    _contract_times_hold(10_000)


def test_template_reach_claims_are_proved_where_sets_or_contracts_allow() -> None:
    # Double integrator: S1' ⊂ G and G is proved invariant, so τ5 = 0 is proved, not simulated.
    checks = _checks(load_spec(SPECS / "double_integrator.yaml"))
    mb = checks["MB-FTS"].result
    assert mb.verdict is Verdict.PROVED and mb.extra["worst_time"] == 0.0
    # A proved contract of the leaf replaces the simulation when its B covers the start set and
    # lies in the set to stay in; here B = G (the quadratic V as an exponential certificate).
    text = "".join(line for line in (SPECS / "double_integrator.yaml").read_text().splitlines(keepends=True)
                   if not line.lstrip().startswith("fts:")).replace(
        "      controller: u_MB\n      success: G\n",
        "      controller: u_MB\n      success: G\n      fts: {from: G, certificate: V, rate: 1/2}\n")
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    spec = resolve(load_text(text, str(SPECS / "double_integrator.yaml"), "yaml", SPECS / "double_integrator.yaml"))
    checker = Checker(spec, samples=20)
    contracts = Contracts(checker).run()
    assert contracts.fts["model_based"].verdict is Verdict.PROVED
    roles = TemplateShape(checker).run()
    assert roles is not None
    template = Assumption3(checker, roles, contracts)
    G, inner, outer = spec.regions["G"], spec.regions["S1_in"], spec.regions["S1_out"]
    by_contract = template._by_contract("model_based", inner, outer)
    assert by_contract is not None and by_contract.verdict is Verdict.PROVED and "fts contract" in by_contract.method
    assert template._by_contract("model_based", spec.regions["K"], outer) is None  # B does not cover K
    assert template._by_contract("model_based", inner, G) is not None


def test_certify_synthesizes_a_certificate_that_check_then_proves(tmp_path) -> None:
    import io

    from btlang.cli import main

    out, err = io.StringIO(), io.StringIO()
    target = tmp_path / "door.bt"
    code = main(["certify", str(SPECS / "robot_door.bt"), "--leaf", "to_goal", "-o", str(target)],
                stdout=out, stderr=err)
    assert code == 0, err.getvalue()
    assert "proved for leaf to_goal" in out.getvalue() and "fts(from = not O and past_door" in out.getvalue()
    checks = _checks(load_spec(target))
    assert checks["fts:to_goal"].verdict is Verdict.PROVED
    # Tighter than the hand-written certificate (63.9 s), and the whole tree still converges.
    assert checks["fts:to_goal"].result.extra["tau"] < 60.0
    assert checks["tree-convergence"].verdict is Verdict.PROVED


def test_certify_reports_where_a_candidate_fails_and_refuses_a_learned_leaf() -> None:
    import io

    from btlang.cli import main

    out, err = io.StringIO(), io.StringIO()
    # The model-based law alone does not keep the cart braking-feasible: B = K is not invariant, and
    # certify says so at once (no certificate can help) and points to the weaker contract.
    code = main(["certify", str(SPECS / "double_integrator.yaml"), "--leaf", "model_based", "--from", "K"],
                stdout=out, stderr=err)
    assert code == 1 and "refuted" in out.getvalue() and "fails at x=" in out.getvalue()
    assert "B invariant is refuted" in out.getvalue() and "--exits" in out.getvalue()
    assert len(out.getvalue().splitlines()) == 2  # one attempt, then the verdict
    out, err = io.StringIO(), io.StringIO()
    assert main(["certify", str(SPECS / "learned_leaf.yaml"), "--leaf", "learned_leaf"], stdout=out, stderr=err) == 2
    assert "no closed form" in err.getvalue() and "Traceback" not in err.getvalue()


@st.composite
def _capped(draw, depth: int = 0):
    """A random expression of Min/Max caps over x (kept) around terms in x and w (not kept)."""
    x, w = sp.symbols("x w", real=True)
    if depth >= 3 or draw(st.booleans()):
        a, b = draw(st.integers(-3, 3)), draw(st.integers(-3, 3))
        return draw(st.sampled_from([a * x + b, a * w + b * x, w**2 * a + b, sp.sin(w) * a + x * b]))
    kind = draw(st.sampled_from([sp.Min, sp.Max]))
    return kind(draw(_capped(depth + 1)), draw(_capped(depth + 1)))


@given(_capped(), st.integers(0, 2**32 - 1))
@settings(max_examples=150, deadline=None)
def test_cap_ranges_bound_the_expression_everywhere(expr, seed: int) -> None:
    # The corner proof rests on L ≤ e ≤ U at every state, whatever the unkept coordinate w does.
    from btlang.check.context import _cap_range

    x, w = sp.symbols("x w", real=True)
    low, high = _cap_range(expr, {x})
    rng = np.random.default_rng(seed)
    X, W = rng.uniform(-5, 5, 400), rng.uniform(-1e3, 1e3, 400)
    value = np.broadcast_to(np.asarray(sp.lambdify([x, w], expr, "numpy")(X, W), dtype=float), X.shape)
    for end, sign in ((low, 1), (high, -1)):
        if end is None:
            continue
        assert w not in end.free_symbols
        bound = np.broadcast_to(np.asarray(sp.lambdify([x], end, "numpy")(X), dtype=float), X.shape)
        assert np.all(sign * (value - bound) >= -1e-9)


def test_input_corners_refuse_dynamics_that_are_not_affine_in_the_input() -> None:
    # With ẋ = u² a convex combination of the corner fields is not the field: no corners.
    from btlang.lang.loader import load_text
    from btlang.lang.spec import resolve

    text = """btlang 1
state x in [-2, 2]
state w in [-2, 2]
input u in [-1, 1]
dynamics {
  x' = u**2 - 1
  w' = 0
}
region O = abs(x) > 1
controller c = sat(w, 1)
tree sequence {
  action a(c) success x <= 0
}
guarantees {
  unsafe O
}
"""
    spec = resolve(load_text(text, "quad.bt", "bt", None))
    checker = Checker(spec)
    x = spec.states["x"].symbol
    assert checker.input_envelope("c", {x}) is None
    affine = resolve(load_text(text.replace("x' = u**2 - 1", "x' = u - 1"), "lin.bt", "bt", None))
    corners = Checker(affine).input_envelope("c", {x})
    assert corners is not None and len(corners) == 2  # u at -1 and at 1: the caps of sat(w, 1)
