"""Safety of any tree (btlang.check.tree_safety): the safe set invariant under the switched system.

The robot example is proved safe though it is not the paper's tree; a leaf that drives into a wall
is refuted with a certified exit and stops `btlang simulate`; random trees where the engine
claims safety are simulated, and none may enter O.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from btlang.check import Checker, Contracts, TreeSafety, check
from btlang.cli import main
from btlang.lang.loader import load_text
from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec, resolve
from region_checker import Verdict
from region_checker.evaluate import exact_truth

from conftest import SPECS
from helpers import assert_reaches_goal_within, safety_checks, spec_from_data

ROBOT = SPECS / "robot_door.bt"


def _spec(text: str, name: str = "random.bt"):
    return resolve(load_text(text, name, "bt", None))


def _checks(spec) -> dict:
    return {c.key: c for c in check(spec, samples=20).checks}


@pytest.fixture(scope="module")
def robot():  # type: ignore[no-untyped-def]
    """The door robot, its checker and its checks by key: one run for the tests that read them."""
    spec = load_spec(ROBOT)
    checker = Checker(spec, samples=20)
    return spec, checker, {c.key: c for c in checker.run().checks}


def test_robot_tree_is_proved_safe_and_not_refuted_for_its_shape(robot) -> None:
    _, _, checks = robot
    assert checks["tree-safety"].verdict is Verdict.PROVED
    assert checks["fts:to_door"].verdict is checks["fts:to_goal"].verdict is Verdict.PROVED
    assert checks["tree-safety"].safety
    # Not the paper's shape: that is not a refutation, the template does not apply (a note).
    assert "assumption1" not in checks
    assert not any(c.verdict is Verdict.REFUTED for c in checks.values())
    # Convergence composed from the two contracts: to_door → to_goal → at_goal, no cycle.
    convergence = checks["tree-convergence"].result
    assert convergence.verdict is Verdict.PROVED and convergence.extra["path"] == ["to_door", "to_goal"]
    assert convergence.extra["tau0"] == pytest.approx(checks["fts:to_door"].result.extra["tau"]
                                                      + checks["fts:to_goal"].result.extra["tau"])


def test_simulate_runs_any_tree_whose_safety_is_not_refuted() -> None:
    out, err = io.StringIO(), io.StringIO()
    code = main(["simulate", str(ROBOT), "--x0", "px=-8,py=-6"], stdout=out, stderr=err)
    assert code == 0, err.getvalue()
    text = out.getvalue()
    assert "GUARANTEES" not in text and "reached G: yes" in text and "entered O: no" in text


def test_a_leaf_that_drives_into_a_wall_is_refuted_and_blocks_simulation(tmp_path) -> None:
    text = ROBOT.read_text().replace("ux = sat(goal_x - px, 1)", "ux = 1")
    safety = safety_checks(_spec(text))["tree-safety"]
    assert safety.verdict is Verdict.REFUTED and "to_goal" in safety.result.detail
    spec = _spec(text)
    state = safety.result.counterexample
    inside = exact_truth(~spec.regions["O"], spec.state_symbols, [state["px"], state["py"]])
    assert inside is True  # the exit starts inside the safe set
    path = tmp_path / "wall.bt"
    path.write_text(text)
    out, err = io.StringIO(), io.StringIO()
    assert main(["simulate", str(path), "--x0", "px=2,py=0"], stdout=out, stderr=err) == 1
    assert "safety check(s) refuted" in err.getvalue()


def _random_tree(rng: np.random.Generator) -> str:
    """A 1-D single-integrator tree: 2–4 actions (constant or proportional laws towards random
    targets, some of them outside the walls), random box success regions, random composites."""
    leaves = []
    for k in range(int(rng.integers(2, 5))):
        target = float(rng.choice([-15, -6, -2, 0, 3, 7, 15]))
        law = f"sat({target} - x, 1)" if rng.random() < 0.7 else f"{float(rng.choice([-1, -0.5, 0.5, 1]))}"
        lo = float(rng.integers(-9, 8))
        leaves.append((f"a{k}", f"c{k}", law, f"x >= {lo} and x <= {lo + float(rng.integers(1, 4))}"))
    lines = ["btlang 1", "state x in [-12, 12]", "input u in [-1, 1]", "dynamics {", "  x' = u", "}",
             "region O = abs(x) > 10"]
    for _, c, law, _ in leaves:
        lines.append(f"controller {c} = {law}")

    def node(items: list) -> str:
        if len(items) == 1:
            a, c, _, success = items[0]
            return f"action {a}({c}) success {success}"
        kind = "fallback" if rng.random() < 0.5 else "sequence"
        cut = int(rng.integers(1, len(items)))
        return f"{kind} {{\n{node(items[:cut])}\n{node(items[cut:])}\n}}"

    lines += ["tree " + node(leaves), "guarantees {", "  unsafe O", "}"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("seed", range(2))
def test_random_trees_claimed_safe_never_enter_the_unsafe_region(seed: int) -> None:
    """A small version of the slow two hundred trees below."""
    rng = np.random.default_rng(seed)
    claimed = 0
    for _ in range(10):
        spec = _spec(_random_tree(rng))
        verdict = safety_checks(spec)["tree-safety"].verdict
        if verdict is not Verdict.PROVED:
            continue
        claimed += 1
        sim = Simulator(compile_tree(spec))
        X0 = rng.uniform(-10, 10, (300, 1))
        X0[:2, 0] = [-10.0, 10.0]  # the walls themselves
        result = sim.run(X0, 30.0, 0.01)
        assert not result.entered_unsafe.any()
    assert claimed > 0  # the probe must actually test some proofs


@pytest.mark.slow
def test_two_hundred_random_trees_claimed_safe_never_enter_the_unsafe_region() -> None:
    rng = np.random.default_rng(2026)
    claimed = 0
    for _ in range(200):
        spec = _spec(_random_tree(rng))
        if safety_checks(spec)["tree-safety"].verdict is not Verdict.PROVED:
            continue
        claimed += 1
        X0 = rng.uniform(-10, 10, (500, 1))
        assert not Simulator(compile_tree(spec)).run(X0, 30.0, 0.01).entered_unsafe.any()
    assert claimed >= 20


# --- leaf contracts -----------------------------------------------------------------------------------
def test_robot_contracts_are_proved_and_their_bounds_hold_in_simulation(robot) -> None:
    spec, checker, checks = robot
    rng = np.random.default_rng(0)
    for leaf in ("to_door", "to_goal"):
        result = checks[f"fts:{leaf}"].result
        assert result.verdict is Verdict.PROVED, result.evidence()
        tau = result.extra["tau"]
        node = spec.node(leaf)
        starts = checker.sample(node.fts.start.predicate, 500, int(rng.integers(1 << 30)))
        assert len(starts) >= 400
        simulated = Contracts(checker)._reach(starts, node.controller, node.success.predicate, tau, f"{leaf} reaches S")
        # Every sampled start arrives within the proved bound, under the leaf alone.
        assert simulated.verdict is Verdict.TESTED and simulated.extra["worst_time"] <= tau


@pytest.mark.parametrize("change, part", [   # the contract as shipped is proved: the test above
    ("fts(from = not O, certificate = px, decrease = 1/2)", "V̇ ≤ −ε"),            # V increases
    ("fts(from = not O and px <= 0, certificate = -px, decrease = 1/2)", "B invariant"),  # B is left
])
def test_bad_contracts_and_certificates_are_caught_at_a_verified_state(change: str, part: str) -> None:
    text = ROBOT.read_text().replace("fts(from = not O, certificate = -px, decrease = 1/2)", change)
    result = _checks(_spec(text))["fts:to_door"].result
    # A leaf that leaves B refutes the contract; a certificate that increases refutes only the
    # proof (the leaf may still reach S): unknown, with the verified state as evidence.
    expected = Verdict.REFUTED if part == "B invariant" else Verdict.UNKNOWN
    assert result.verdict is expected and result.method.startswith(part), result.evidence()
    spec = _spec(text)
    point = result.counterexample
    assert exact_truth(~spec.regions["O"], spec.state_symbols, [point["px"], point["py"]]) is True


# --- the leaf graph: convergence of any tree ----------------------------------------------------------
def test_robot_reaches_the_charger_within_tau0_from_500_starts(robot) -> None:
    spec, _, checks = robot
    tau0 = checks["tree-convergence"].result.extra["tau0"]
    assert_reaches_goal_within(spec, tau0, np.random.default_rng(5).uniform(-10, 10, (500, 2)))


def test_leaves_that_undo_each_other_are_reported_as_a_cycle() -> None:
    spec = load_spec(SPECS / "undo_cycle.yaml")
    checks = _checks(spec)
    assert checks["tree-safety"].verdict is Verdict.PROVED
    assert checks["fts:right"].verdict is Verdict.PROVED and checks["fts:left"].verdict is Verdict.PROVED
    convergence = checks["tree-convergence"].result
    assert convergence.verdict is Verdict.UNKNOWN and convergence.extra["cycle"][0] == convergence.extra["cycle"][-1]
    assert "right → left" in convergence.detail and "left → right" in convergence.detail
    # The simulation shows the cycling the graph predicts: the leaves keep handing over.
    result = Simulator(compile_tree(spec)).run(np.array([[-6.0]]), 20.0, 0.01)
    assert result.switches[0] > 100


def test_a_learned_leaf_without_contract_is_safe_but_convergence_is_unknown() -> None:
    # The learned leaf (the shipped MLP, fed the cart position) runs only well inside the track,
    # the paper's pattern: safety is proved, convergence is not, and the report says which leaf
    # stops it. No clock bounds its time either.
    text = """btlang 1
state x in [-12, 12]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = abs(x) > 10
region core = abs(x) <= 8
region settled = abs(x) <= 1/2
controller to_core_law = sat(-x, 1)
controller learned = mlp "pendulum/mlp.npz" inputs [x, 0, 0, 1, 0] scale 1
tree sequence {
  fallback {
    condition in_core success core
    action to_core(to_core_law) success core fts(from = not O, certificate = x**2, decrease = 1)
  }
  action learned_leaf(learned) success settled
}
guarantees {
  unsafe O
  goal settled
}
"""
    path = SPECS / "_learned.bt"
    spec = resolve(load_text(text, str(path), "bt", path))
    checks = _checks(spec)
    assert checks["tree-safety"].verdict is Verdict.PROVED
    assert "learned_leaf never active in O" in checks["tree-safety"].result.detail
    assert checks["fts:to_core"].verdict is Verdict.PROVED
    convergence = checks["tree-convergence"].result
    assert convergence.verdict is Verdict.UNKNOWN
    assert "learned_leaf has no contract and no clock bounds its operating region" in convergence.detail


def _random_contract_tree(rng: np.random.Generator) -> str:
    """A 1-D tree of 2–4 saturated laws towards random targets, each with its true contract,
    in a random composition; the goal is any leaf's success region, or one leaf's (then a leaf
    that succeeds elsewhere hands over outside the goal, and cycles through it occur)."""
    leaves = []
    for k in range(int(rng.integers(2, 5))):
        t = int(rng.choice([-7, -4, 0, 3, 6]))
        leaves.append((f"a{k}", f"c{k}", t))
    goals = leaves if rng.random() < 0.5 else [leaves[int(rng.integers(len(leaves)))]]
    lines = ["btlang 1", "state x in [-12, 12]", "input u in [-1, 1]", "dynamics {", "  x' = u", "}",
             "region O = abs(x) > 10",
             "region goal = " + " or ".join(f"abs(x - {t}) <= 1" for _, _, t in goals)]
    lines += [f"controller {c} = sat({t} - x, 1)" for _, c, t in leaves]

    def node(items: list) -> str:
        if len(items) == 1:
            a, c, t = items[0]
            return (f"action {a}({c}) success abs(x - {t}) <= 1 "
                    f"fts(from = not O, certificate = (x - {t})**2, decrease = 1)")
        kind = "fallback" if rng.random() < 0.5 else "sequence"
        cut = int(rng.integers(1, len(items)))
        return f"{kind} {{\n{node(items[:cut])}\n{node(items[cut:])}\n}}"

    lines += ["tree " + node(leaves), "guarantees {", "  unsafe O", "  goal goal", "}"]
    return "\n".join(lines) + "\n"


def _probe_convergence(seed: int, trees: int, starts: int) -> tuple[int, int]:
    rng = np.random.default_rng(seed)
    claimed = cycles = 0
    for _ in range(trees):
        spec = _spec(_random_contract_tree(rng))
        result = _checks(spec)["tree-convergence"].result
        if result.verdict is not Verdict.PROVED:
            cycles += "cycle" in result.extra
            continue
        claimed += 1
        tau0 = result.extra["tau0"]
        X0 = rng.uniform(-10, 10, (starts, 1))
        run = Simulator(compile_tree(spec)).run(X0, tau0 + 0.02, 0.01)
        assert not run.entered_unsafe.any()
        assert np.isfinite(run.time_to_goal).all() and run.time_to_goal.max() <= tau0 + 0.02
    return claimed, cycles


def test_random_trees_claimed_convergent_reach_the_goal_within_tau0() -> None:
    claimed, cycles = _probe_convergence(seed=16, trees=3, starts=200)
    assert claimed > 0 and cycles > 0  # both outcomes occur, so the probe tests real claims


@pytest.mark.slow
def test_two_hundred_random_trees_claimed_convergent_reach_the_goal_within_tau0() -> None:
    claimed, _ = _probe_convergence(seed=2026, trees=200, starts=500)
    assert claimed >= 20


def test_a_contract_whose_start_set_meets_the_failure_region_is_refuted() -> None:
    # B must lie in R ∪ S: here the leaf fails near the north wall, which B contains.
    text = ROBOT.read_text().replace("action to_door(to_door_law) success past_door",
                                     "action to_door(to_door_law) success past_door failure py > 9")
    spec = _spec(text)
    result = _checks(spec)["fts:to_door"].result
    assert result.verdict is Verdict.REFUTED and result.method.startswith("B ∩ F = ∅")
    point = result.counterexample
    assert exact_truth(spec.node("to_door").failure.predicate, spec.state_symbols,
                       [point["px"], point["py"]]) is True


# --- a start set B₀ other than Oᶜ ---------------------------------------------------------------------
def _with_start(start: str) -> str:
    return ROBOT.read_text().replace("  unsafe O\n", f"  unsafe O\n  from = {start}\n")


def test_a_start_set_inside_the_room_is_proved_invariant_and_convergent() -> None:
    checks = _checks(_spec(_with_start("abs(px) <= 9 and abs(py) <= 9")))
    assert checks["B0⊂Oc"].verdict is Verdict.PROVED
    assert checks["tree-safety"].verdict is Verdict.PROVED and checks["tree-safety"].title.startswith("B₀")
    assert checks["tree-convergence"].verdict is Verdict.PROVED


def test_a_start_set_that_meets_the_unsafe_region_is_refuted_and_blocks_simulation(tmp_path) -> None:
    text = _with_start("abs(px) <= 11 and abs(py) <= 5")
    spec = _spec(text)
    check_ = safety_checks(spec)["B0⊂Oc"]
    assert check_.verdict is Verdict.REFUTED and check_.safety
    point = check_.result.counterexample
    assert exact_truth(spec.regions["O"], spec.state_symbols, [point["px"], point["py"]]) is True
    path = tmp_path / "start.bt"
    path.write_text(text)
    assert main(["simulate", str(path), "--x0", "px=2,py=0"], stdout=io.StringIO(), stderr=io.StringIO()) == 1


def test_the_start_set_survives_the_round_trip(tmp_path) -> None:
    source = tmp_path / "start.bt"
    source.write_text(_with_start("abs(px) <= 9 and abs(py) <= 9"))
    as_yaml, back = tmp_path / "start.yaml", tmp_path / "back.bt"
    assert main(["fmt", str(source), "--to", "yaml", "-o", str(as_yaml)], stdout=io.StringIO(),
                stderr=io.StringIO()) == 0
    assert "from: abs(px) <= 9 and abs(py) <= 9" in as_yaml.read_text()
    assert main(["fmt", str(as_yaml), "--to", "bt", "-o", str(back)], stdout=io.StringIO(),
                stderr=io.StringIO()) == 0
    assert load_spec(back).guarantees.start == load_spec(source).guarantees.start


# --- rest points: reach claims refuted exactly where sampling cannot look ------------------------------
def test_a_rest_point_in_B_outside_S_refutes_an_uncertified_contract_exactly() -> None:
    """to_door's law stops at px = -1 (inside B, not past the door): "reaches S from B" is false
    there, on a set of measure zero that no sampled start hits. The counterexample re-evaluates
    exactly: the field is 0 at it, it is in B and not in S."""
    text = (ROBOT.read_text()
            .replace("ux = sat(door_x - px, 1)  uy = sat(-py, 1)", "ux = sat(-1 - px, 1)  uy = sat(-py, 1)")
            .replace("fts(from = not O, certificate = -px, decrease = 1/2)", "fts(from = not O)"))
    spec = _spec(text)
    result = _checks(spec)["fts:to_door"].result
    assert result.verdict is Verdict.REFUTED and "rest point" in result.method, result.evidence()
    point = result.counterexample
    assert point == {"px": -1.0, "py": 0.0}
    symbols = spec.state_symbols
    exact = [-1, 0]
    assert exact_truth(~spec.regions["O"], symbols, exact) is True
    assert exact_truth(spec.regions["past_door"], symbols, exact) is False
    law = spec.controllers["to_door_law"].outputs
    assert all(law[name].subs(dict(zip(symbols, exact))) == 0 for name in ("ux", "uy"))


def test_a_law_without_rest_points_in_B_minus_S_stays_tested() -> None:
    text = ROBOT.read_text().replace("fts(from = not O, certificate = -px, decrease = 1/2)", "fts(from = not O)")
    result = _checks(_spec(text))["fts:to_door"].result
    assert result.verdict is Verdict.TESTED, result.evidence()


ESCAPING = """btlang 1

state x in [-2, 2]
input u in [-1, 1]

dynamics {
  x' = x**2 + 1 + u
}

region O = x < -3
region G = abs(x) < 0.1

controller pull = { u = 0 }

tree sequence {
  action drift(pull) success G
    fts(from = not O)
}

guarantees {
  unsafe O
  goal G
}
"""


def test_a_tested_reach_claim_whose_starts_escape_is_evidence_against_not_a_crash() -> None:
    """ẋ = x² + 1 has no rest point, so the claim goes to simulation. From x₀ > 0.1 the exact
    solution tan(t + atan x₀) rises without bound (it escapes at t = π/2 − atan x₀) and never enters
    G = {|x| < 0.1}; from x₀ < −0.1 it crosses G at speed ≥ 1. The check says the claim is not
    tested, with a start that escapes, instead of stopping at the first overflow."""
    result = _checks(_spec(ESCAPING))["fts:drift"].result
    assert result.verdict is Verdict.UNKNOWN and "did not arrive" in result.detail, result.evidence()
    x0 = result.counterexample["x"]
    assert x0 > 0.1 and np.pi / 2 - np.arctan(x0) < 120  # escapes within the horizon, never in G
    failed, n = (int(w) for w in result.detail.split(" sampled starts")[0].split()[-3::2])
    assert 0 < failed < n  # the starts below −0.1 arrive, those above 0.1 do not


def test_the_swing_up_alone_is_at_rest_at_downright_rest_and_check_says_so() -> None:
    """The shipped model-based law before its repair: 5·E·ω·cos θ − 0.05 y − 0.3 v is 0 at downright
    rest, inside S1' and outside G, so "reaches G from S1'" is refuted at θ = π exactly."""

    text = (SPECS / "pendulum.yaml").read_text().replace(
        "- (1 - w_rest)*0.05*y - 0.3*v + 0.5*w_rest", "- 0.05*y - 0.3*v")
    path = SPECS / "_swing_up.yaml"
    spec = resolve(load_text(text, str(path), "yaml", path))
    checker = Checker(spec)
    inner = spec.node("safety").success.inner.predicate
    starts = checker.sample(inner, 20, 0)
    result = Contracts(checker)._rest_point("u_MB", inner, spec.regions["G"], starts, "MB reaches G from S1'")
    assert result is not None and result.verdict is Verdict.REFUTED
    assert result.counterexample["theta"] == pytest.approx(np.pi) and result.counterexample["omega"] == 0
    assert "theta = pi" in result.detail
    # The repaired law (the shipped spec) has no rest point there.
    shipped = Checker(load_spec(SPECS / "pendulum.yaml"))
    assert Contracts(shipped)._rest_point("u_MB", inner, spec.regions["G"], starts, "MB reaches G from S1'") is None


def _big_tree_with(controller_of_last_leaf: str, nodes: int = 120):
    from helpers import sized_tree

    tree = sized_tree(nodes, np.random.default_rng(4))
    leaves = []

    def walk(n: dict) -> None:
        if "action" in n:
            leaves.append(n)
        for kind in ("sequence", "fallback"):
            for child in n.get(kind, []):
                walk(child)

    walk(tree)
    leaves[-1]["controller"] = controller_of_last_leaf
    data = {"btlang": 1, "system": {"states": {"x1": {"bounds": [-3, 3]}, "x2": {"bounds": [-3, 3]}},
                                    "inputs": {"u": {"bounds": [-1, 1]}}, "dynamics": {"x1": "u", "x2": "0"}},
            "regions": {"O": "abs(x1) > 5/2"}, "controllers": {"c": "sat(-x1, 1)", "push": "1"},
            "tree": tree, "guarantees": {"unsafe": "O"}}
    return spec_from_data(data), leaves[-1]["action"]


@pytest.mark.parametrize("nodes, limit", [pytest.param(120, None, marks=pytest.mark.slow), (40, 80)])
def test_a_leaf_whose_region_is_too_large_to_use_is_taken_as_active_anywhere_never_proved_safe(
        nodes: int, limit: int | None, monkeypatch) -> None:
    # Nodes with atoms of their own: the last leaf's Ω written out runs past the checker's limit
    # (~900 nodes for 120 against the shipped limit; the default run lowers the limit for a tree
    # of 40, whose Ω has ~100), so tree safety assumes it may run anywhere. With u = 1 (pushing through the wall at
    # x1 = 5/2) that must not be proved; with the same inward law as the others it is.
    from btlang.check import context

    if limit is not None:
        monkeypatch.setattr(context, "MAX_CHECK_REGION_NODES", limit)
    spec, name = _big_tree_with("push", nodes)
    compiled = compile_tree(spec)
    assert compiled.shared.size(compiled.by_name(name).omega) > context.MAX_CHECK_REGION_NODES
    assert _tree_safety(spec, compiled).verdict is not Verdict.PROVED
    spec, _ = _big_tree_with("c", nodes)
    result = _tree_safety(spec, compile_tree(spec))
    assert result.verdict is Verdict.PROVED, result.detail


def _tree_safety(spec, compiled):  # type: ignore[no-untyped-def]

    checker = Checker(spec, compiled)
    result = TreeSafety(checker).run().tree_safety  # that stage alone: the others are not what this test is about
    assert result is not None
    return result


# B₀'s edge x = 1 is the domain's own bound, so the exterior shell the invariance search looks at
# lies entirely outside the domain. x' = 1 leaves B₀ at t = 1 (exact); the proof must not pass.
PUSH_OUT_OF_THE_DOMAIN = """btlang 1
state x in [-2, 1]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = x > 1 or x < -2
controller push = 1
tree sequence {
  action go(push) success false
}
guarantees {
  unsafe O
  from = x >= -2 and x <= 1
}
"""


def test_a_set_whose_edge_is_the_domain_s_bound_does_not_vouch_for_its_own_shell(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import region_checker.invariance as invariance

    result = safety_checks(_spec(PUSH_OUT_OF_THE_DOMAIN))["tree-safety"].result
    assert not result.passes, result.evidence()
    # Mutation: the set itself, not its shells' hull, taken to keep x inside the domain.
    monkeypatch.setattr(invariance, "shell_hull", lambda h: invariance.sp.And(*[hk >= 0 for hk in h]))
    import btlang.check.tree_safety as tree_safety
    monkeypatch.setattr(tree_safety, "shell_hull", invariance.shell_hull)
    assert safety_checks(_spec(PUSH_OUT_OF_THE_DOMAIN))["tree-safety"].result.passes  # the circular proof
