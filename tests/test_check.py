"""`btlang check`: verdicts on the shipped specs, and mutants of the repaired spec."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from btlang.check import check
from btlang.cli import main
from btlang.lang.loader import load_text
from btlang.lang.spec import load_spec, resolve
from region_checker import Verdict

from conftest import ROOT, SPECS
from helpers import assert_shows

SAMPLES = 40  # simulations per tested check in the default run (the CLI uses the spec's 200)


def verdicts(report) -> dict[str, Verdict]:
    return {c.key: c.verdict for c in report.checks}


@pytest.fixture(scope="module")
def repaired():
    return check(load_spec(SPECS / "pendulum.yaml"), samples=SAMPLES)


@pytest.fixture(scope="module")
def literal():
    # At the spec's own sample count, as `btlang check` runs it: docs/pendulum.md shows that output.
    return check(load_spec(SPECS / "pendulum_paper.yaml"))


def test_double_integrator_passes_every_check() -> None:
    out, err = io.StringIO(), io.StringIO()
    code = main(["check", str(SPECS / "double_integrator.yaml"), "--samples", "60", "--format", "json"],
                stdout=out, stderr=err)
    assert code == 0, out.getvalue()
    report = json.loads(out.getvalue())
    checks = {c["key"]: c for c in report["checks"]}
    # Every check proved: the two finite-time claims by the certificates the spec carries (polynomial
    # ranking functions from `btlang certify`), the tree's convergence by the leaf graph over them.
    assert {c["verdict"] for c in checks.values()} == {"proved"}, \
        {k: c["evidence"] for k, c in checks.items() if c["verdict"] != "proved"}
    assert "fts contract" in checks["safety-FTS"]["method"] and "fts contract" in checks["MB-turn"]["method"]
    assert checks["fts:safety"]["method"].startswith("exponential ranking certificate")
    assert "B invariant" not in checks["fts:model_based"]["method"]  # the exits contract
    bounds = report["bounds"]
    assert 0 < bounds["tau_model_based"] < bounds["tau_safety"] < 400
    assert bounds["tau0"] >= bounds["T"] + bounds["tau_safety"] + bounds["tau_model_based"]
    assert "model_based [fts contract] → safety" in checks["tree-convergence"]["evidence"]


def test_repaired_pendulum_passes_every_check(repaired) -> None:
    bad = {c.key: (c.verdict, c.result.evidence()) for c in repaired.checks if not c.verdict.passes}
    assert not bad
    assert repaired.exit_code == 0
    v = verdicts(repaired)
    for key in ("assumption1", "F1=O", "S3=C", "C⊂Oc", "G⊂Oc", "C∩G", "MB-exp", "lemma1", "partition",
                "B1-invariant", "G-invariant"):
        assert v[key] is Verdict.PROVED, key
    # The certified decay rate on G sits just below the sampled one (0.169).
    g_inv = next(c for c in repaired.checks if c.key == "G-invariant")
    assert 0.15 <= g_inv.result.extra["decay_rate"] < 0.169
    # Only the finite-time claims rest on simulation.
    assert {k for k, verdict in v.items() if verdict is Verdict.TESTED} == {"safety-FTS", "MB-FTS", "MB-turn",
                                                                          "tree-convergence"}
    # τ₀ from the leaf graph: the clock T, then the model-based turn that Theorem 3's proof leaves
    # out (taking over from the learned leaf anywhere in S1''), the safety leaf, and the
    # model-based leaf from S1'.
    b = repaired.bounds
    assert b["tau0"] == pytest.approx(b["T"] + b["tau5_turn"] + b["tau1"] + b["tau5"])
    path = next(c for c in repaired.checks if c.key == "tree-convergence").result.extra["path"]
    assert path == ["model_based", "safety", "model_based"]


def test_literal_paper_example_fails_where_the_errata_say(literal) -> None:
    v = verdicts(literal)
    assert literal.exit_code == 1
    # Erratum 4: S1' is a point and the PD safety law leaves the pendulum undamped.
    assert v["lemma1"] is Verdict.REFUTED
    # Erratum 5: the (y, v) box is not invariant under the paper's safety law.
    assert v["B1-invariant"] is Verdict.REFUTED
    # Erratum 7: C = {J >= T} reaches into O.
    assert v["C⊂Oc"] is Verdict.REFUTED
    for key in ("assumption1", "F1=O", "S3=C", "G⊂Oc"):
        assert v[key] is Verdict.PROVED


def test_the_paper_example_prints_what_the_docs_show(literal) -> None:
    """docs/pendulum.md's block for `btlang check specs/pendulum_paper.yaml`, against this report
    rendered as the command renders it (the block's own run is in the slow docs tests)."""
    from btlang.cli.check import check_text

    page = (ROOT / "docs" / "pendulum.md").read_text()
    command = "$ btlang check specs/pendulum_paper.yaml"
    start = page.index("```console\n" + command) + len("```console\n")
    block = page[start:page.index("```", start)]
    first, _, shown = block.partition("\n")
    assert "exit code 1" in first and literal.exit_code == 1
    assert_shows(shown, check_text(literal))


def test_counterexamples_are_real(literal) -> None:
    from region_checker.evaluate import exact_truth

    spec = literal.spec
    c = next(c for c in literal.checks if c.key == "C⊂Oc")
    point = [c.result.counterexample[s] for s in spec.states]
    pred = spec.regions["C"] & spec.regions["O"]
    assert exact_truth(pred, spec.state_symbols, point) is True


PUSHED_OUT = """btlang: 1
system:
  states: {x: {bounds: [-2, 2]}}
  inputs: {u: {bounds: [-1, 1]}}
  dynamics: {x: u}
regions: {O: abs(x) > 1, G: abs(x) <= 0.1}
controllers: {away: "sat(x + 0.5, 1)"}
tree: {sequence: [{action: a, controller: away, success: G}]}
guarantees: {unsafe: O}
"""


def test_check_json_and_exit_codes(tmp_path: Path) -> None:
    # A leaf that pushes the state out through x = 1: tree safety is refuted with a counterexample.
    spec = tmp_path / "pushed_out.yaml"
    spec.write_text(PUSHED_OUT)
    out = io.StringIO()
    code = main(["check", str(spec), "--format", "json", "--samples", "20"], stdout=out, stderr=io.StringIO())
    assert code == 1
    data = json.loads(out.getvalue())
    assert data["holds"] is False
    assert {"key", "verdict", "evidence", "counterexample"} <= set(data["checks"][0])
    refuted = next(c for c in data["checks"] if c["key"] == "tree-safety")
    assert refuted["verdict"] == "refuted" and 0.9 < refuted["counterexample"]["x"] <= 1
    assert main(["check", str(tmp_path / "missing.yaml")], stdout=io.StringIO(), stderr=io.StringIO()) == 2


# --- mutants of the repaired spec --------------------------------------------------------------
REPAIRED = (SPECS / "pendulum.yaml").read_text()


def mutate(old: str, new: str, count: int = 1) -> str:
    assert REPAIRED.count(old) >= 1, old
    return REPAIRED.replace(old, new, count)


MUTANTS = {
    # name: (text, the check that must catch it, the verdict it must get)
    "swap safety and model-based": (
        mutate("      controller: u_S\n", "      controller: u_MB\n"), "lemma1", Verdict.REFUTED),
    "data-driven leaf can fail": (
        mutate("          controller: u_DD\n          success: G", "          controller: u_DD\n          success: G\n          failure: abs(y) > 40"),
        "F4 = ∅", Verdict.REFUTED),
    "C overlaps O": (mutate("  C: J >= T and K", "  C: J >= T"), "C⊂Oc", Verdict.REFUTED),
    "G leaves the safe set": (mutate("  G: V <= 1 ", "  G: V <= 1 or abs(y) >= 55 "), "G⊂Oc", Verdict.REFUTED),
    "S1' not inside S1''": (mutate("  S1_in: abs(y) <= 0.5", "  S1_in: abs(y) <= 40"), "S1'⊂S1''", Verdict.REFUTED),
    "safety law does not brake": (
        mutate("  u_S: sat(clip(u_nom, u_lo, u_hi), u_m)", "  u_S: sat(u_nom + 0.5*v, u_m)"),
        "B1-invariant", Verdict.REFUTED),
    "u_m too small for the braking set": (mutate("    u_m: 2\n", "    u_m: 2\n    u_b: 0.5\n").replace(
        "    u: {bounds: [-u_m, u_m]}", "    u: {bounds: [-u_b, u_b]}"), "B1-invariant", Verdict.REFUTED),
    "running cost can be 0": (mutate("    alpha: 1 ", "    alpha: 0 "), "L>=c", Verdict.REFUTED),
    "sign error in u_MB": (mutate("sat(y + 4.0729*v + 8.7943*th_up + 8.2668*omega, u_m)",
                                  "sat(-y - 4.0729*v - 8.7943*th_up - 8.2668*omega, u_m)"), "MB-exp", Verdict.REFUTED),
    "fallback turned into a sequence": (mutate("    - fallback:\n", "    - sequence:\n"), "assumption1", Verdict.REFUTED),
    "high-cost leaf tests the wrong region": (
        mutate("        - condition: high_cost\n          success: C", "        - condition: high_cost\n          success: G"),
        "S3=C", Verdict.REFUTED),
    "safety fails outside O only partly": (
        mutate("      failure: O\n", "      failure: abs(y) > y_m\n"), "F1=O", Verdict.REFUTED),
    "goal region leaves S1''": (mutate("  S1_out: >-\n    K and ", "  S1_out: >-\n    K and abs(y) >= 0.5 and "),
                                "G⊂S1''", Verdict.REFUTED),
}


def _check_text(text: str):
    loaded = load_text(text, str(SPECS / "pendulum.yaml"), "yaml", SPECS / "pendulum.yaml")
    return check(resolve(loaded), samples=SAMPLES)


# The default run keeps one mutant, the safety law that does not brake (it must break the tree's
# safety and the safety leaf's own claims); the others run under -m slow.
SLOW_MUTANTS = {"u_m too small for the braking set", "sign error in u_MB", "safety fails outside O only partly",
                "S1' not inside S1''", "C overlaps O", "fallback turned into a sequence", "swap safety and model-based",
                "running cost can be 0", "high-cost leaf tests the wrong region",
                "G leaves the safe set", "data-driven leaf can fail", "goal region leaves S1''"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_MUTANTS else n
                                  for n in MUTANTS])
def test_mutant_is_caught(name: str, repaired) -> None:
    text, key, expected = MUTANTS[name]
    report = _check_text(text)
    got = verdicts(report)
    assert got.get(key) is expected, (name, got.get(key), [c.result.evidence() for c in report.checks if c.key == key])
    assert report.exit_code == 1
    # Every other check keeps its verdict class (pass stays pass), except the ones the mutation
    # necessarily touches.
    base = verdicts(repaired)
    touched = {key} | AFFECTED.get(name, set()) | COMPOSED
    changed = {k for k, v in got.items() if k in base and k not in touched and v.passes != base[k].passes}
    assert not changed, (name, changed)
    # The composed claim never passes over a part that fails.
    parts = ("tree-safety", "B1-invariant", "safety-FTS", "MB-FTS", "MB-turn", "L>=c")
    if got.get("tree-convergence") is not None and got["tree-convergence"].passes:
        assert all(got[k].passes for k in parts if k in got), (name, {k: got[k] for k in parts if k in got})


# Checks composed from the others (or tested from the model-based leaf's whole region, which the
# mutations of its law or of S1'' move): any mutation may change them.
COMPOSED = {"tree-convergence", "MB-turn"}


AFFECTED = {
    "swap safety and model-based": {"B1-invariant", "safety-FTS", "S1⊂B1:S1_in", "S1⊂B1:S1_out", "tree-safety"},
    "data-driven leaf can fail": {"disjoint:data_driven:G", "partition", "nonempty:K"},
    "C overlaps O": {"C∩G"},
    "G leaves the safe set": {"G-invariant", "MB-FTS", "G⊂S1''", "C∩G", "MB-exp", "S1'⊂S1''", "S1⊂B1:S1_out"},
    "S1' not inside S1''": {"safety-FTS", "MB-FTS", "lemma1", "S1⊂B1:S1_in"},
    "safety law does not brake": {"safety-FTS", "lemma1", "tree-safety"},
    "u_m too small for the braking set": {"safety-FTS", "MB-FTS", "lemma1", "G-invariant", "MB-exp", "tree-safety"},
    "running cost can be 0": {"C∩G"},
    "sign error in u_MB": {"MB-FTS", "G-invariant"},
    "fallback turned into a sequence": set(),
    "high-cost leaf tests the wrong region": {"partition"},
    "safety fails outside O only partly": {"disjoint:safety:S1_in", "disjoint:safety:S1_out", "partition"},
    "goal region leaves S1''": {"MB-FTS", "S1⊂B1:S1_out", "S1'⊂S1''"},
}


def test_K_invariance_needs_no_bound_on_omega(repaired) -> None:
    # The braking filter caps the cart acceleration by terms in y and v alone: with the input at
    # the corners of that range, the shell conditions never read ω, so no bound on it is assumed.
    for key in ("tree-safety", "B1-invariant"):
        detail = next(c for c in repaired.checks if c.key == key).result.detail
        assert "holds for all time" in detail and "no bound on the others is needed" in detail, key
        assert "omega stays in" not in detail


def test_the_input_corners_bound_the_safety_law_at_any_omega() -> None:
    import numpy as np
    import sympy as sp

    from btlang.check import Checker
    from btlang.check.context import _cap_range

    spec = load_spec(SPECS / "pendulum.yaml")
    checker = Checker(spec)
    u_sym = spec.inputs["u"].symbol
    law = checker.field_under("u_S", with_cost=True)[spec.states["v"].symbol]  # v' = u, saturated
    y, v = spec.states["y"].symbol, spec.states["v"].symbol
    low, high = _cap_range(law, {y, v})
    assert low is not None and high is not None and low.free_symbols <= {y, v} and high.free_symbols <= {y, v}
    names = list(checker.domain.symbols)
    f_u, f_lo, f_hi = (sp.lambdify(names, e, modules="numpy") for e in (law, low, high))
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-60, 60, 20_000), rng.uniform(-21, 21, 20_000),
                         rng.uniform(-np.pi, np.pi, 20_000), rng.uniform(-200, 200, 20_000),
                         rng.uniform(0, 200, 20_000)])
    u, lo, hi = (np.broadcast_to(np.asarray(f(*X.T), dtype=float), (len(X),)) for f in (f_u, f_lo, f_hi))
    assert np.all(lo <= u + 1e-12) and np.all(u <= hi + 1e-12)
    assert u_sym not in law.free_symbols


@pytest.mark.parametrize("line, missing", [("  goal: G\n", "goal"), ("  unsafe: O\n", "unsafe")])
def test_template_without_a_named_region_says_which_to_name(line: str, missing: str) -> None:
    text = (SPECS / "pendulum.yaml").read_text().replace(line, "", 1)
    report = _check_text(text)
    named = next(c for c in report.checks if c.key == "assumption2")
    assert named.verdict is Verdict.UNKNOWN and f"name guarantees.{missing}" in named.result.detail
    assert report.exit_code == 1
    assert not any(c.key in ("C∩G", "MB-FTS", "theorem3") for c in report.checks)  # nothing built on it
