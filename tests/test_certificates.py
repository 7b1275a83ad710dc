"""Polynomial ranking certificates (LP-fitted by `btlang certify`, verified by `check`) and the
weaker `exits` contract: the double integrator's contracts proved (its full check, every verdict
proved: test_check.py), the proved times never exceeded in simulation, a wrong certificate
refuted at a verified state."""

from __future__ import annotations

import functools
import io
import re

import pytest
import sympy as sp

from btlang.check import Assumption3, Checker, Contracts, TemplateShape
from btlang.cli import main
from btlang.lang.emit import to_bt, to_yaml
from btlang.errors import SpecValidationError
from btlang.lang.loader import load_text
from btlang.lang.spec import load_spec, resolve
from region_checker import Verdict
from region_checker.evaluate import exact_truth
from region_checker.vector_field import lie_derivative

from conftest import SPECS

DI = SPECS / "double_integrator.yaml"


@functools.lru_cache(maxsize=1)
def _di_contracts() -> Checker:
    """The shipped double integrator's contracts, proved once (the full check: test_check.py)."""
    checker = Checker(load_spec(DI), samples=20)
    Contracts(checker).run()
    return checker


def _contract(checker: Checker, leaf: str):
    return next(c for c in checker.report.checks if c.key == f"fts:{leaf}").result


def _spec_with(text: str):
    return resolve(load_text(text, str(DI), "yaml", DI))


def test_the_shipped_certificates_prove_both_contracts() -> None:
    checker = _di_contracts()
    safety, mb = _contract(checker, "safety"), _contract(checker, "model_based")
    assert safety.verdict is Verdict.PROVED and mb.verdict is Verdict.PROVED
    assert safety.method.startswith("exponential ranking certificate") and "B invariant" in safety.method
    assert "B invariant" not in mb.method and "reaches S or leaves B" in mb.detail
    assert 0 < mb.extra["tau"] < safety.extra["tau"] < 400


def _certified_times_hold(n: int) -> None:
    """n starts of each contract's B under the leaf alone: the safety leaf reaches S1' within its
    proved τ without leaving B1; the model-based leaf reaches G or leaves S1'' within its τ."""
    checker = _di_contracts()
    spec = checker.spec
    for leaf in ("safety", "model_based"):
        tau = _contract(checker, leaf).extra["tau"]
        node = spec.node(leaf)
        B = node.fts.start.predicate
        target = node.success.inner.predicate if leaf == "safety" else node.success.predicate
        starts = checker.sample(B, n, seed=99)
        assert len(starts) == n
        if node.fts.exits:
            run = Contracts(checker)._reach(starts, node.controller, sp.Or(target, sp.Not(B)), tau + 0.02, leaf)
        else:
            run = Contracts(checker)._reach(starts, node.controller, target, tau + 0.02, leaf, stay_in=B)
        assert run.verdict is Verdict.TESTED, (leaf, run.detail)
        assert run.extra["worst_time"] <= tau


@pytest.mark.parametrize("n", [1000, pytest.param(10_000, marks=pytest.mark.slow)])
def test_proved_certificate_times_hold_for_simulated_starts(n: int) -> None:
    _certified_times_hold(n)


def test_a_polynomial_certificate_with_a_rate_it_does_not_have_fails_at_a_verified_state() -> None:
    text = DI.read_text()
    line = next(ln for ln in text.splitlines() if ln.lstrip().startswith("fts: {from: not O"))
    wrong = _spec_with(text.replace(line, re.sub(r"rate: [0-9/]+", "rate: 5", line)))
    checker = Checker(wrong, samples=20)
    result = Contracts(checker).prove(wrong.node("safety"), wrong.node("safety").fts)  # the proof `check` runs
    assert result.verdict is Verdict.UNKNOWN and "V̇ ≤ −λV" in result.method  # the proof fails, not the leaf
    assert "the certificate's premise" in result.detail
    c = wrong.node("safety").fts
    f = checker.field_under("u_S", with_cost=True)
    violation = sp.And(c.start.predicate, sp.Not(wrong.node("safety").success.inner.predicate),
                       lie_derivative(c.certificate, f) + c.rate * c.certificate > 0)
    point = [result.counterexample[s.name] for s in wrong.state_symbols]
    assert exact_truth(violation, wrong.state_symbols, point) is True


def test_an_exits_contract_with_a_rate_it_does_not_have_fails_at_a_verified_state() -> None:
    # Dropping the invariance claim must not weaken the decrease proof: rate 5 is false on S1'' ∖ G.
    text = DI.read_text()
    line = next(ln for ln in text.splitlines() if ln.lstrip().startswith("fts: {from: S1_out"))
    wrong = _spec_with(text.replace(line, re.sub(r"rate: [0-9/]+", "rate: 5", line)))
    node = wrong.node("model_based")
    assert node.fts.exits
    checker = Checker(wrong, samples=20)
    result = Contracts(checker).prove(node, node.fts)
    assert result.verdict is Verdict.UNKNOWN and "V̇ ≤ −λV" in result.method  # the proof fails, not the leaf
    assert "the certificate's premise" in result.detail
    f = checker.field_under("u_MB", with_cost=True)
    violation = sp.And(node.fts.start.predicate, sp.Not(node.success.predicate),
                       lie_derivative(node.fts.certificate, f) + node.fts.rate * node.fts.certificate > 0)
    point = [result.counterexample[s.name] for s in wrong.state_symbols]
    assert exact_truth(violation, wrong.state_symbols, point) is True


def test_an_exits_contract_proves_only_claims_that_allow_leaving() -> None:
    checker = Checker(load_spec(DI), samples=20)
    spec = checker.spec
    roles = TemplateShape(checker).run()
    assert roles is not None
    contracts = Contracts(checker).run()
    template = Assumption3(checker, roles, contracts)
    inner, outer = spec.regions["S1_in"], spec.regions["S1_out"]
    # "Reach G staying in S1''" needs an invariant B: the exits contract does not give it ...
    assert template._by_contract("model_based", inner, outer) is None
    # ... but "reach G or leave S1''" it does, and only where B contains the set left.
    proved = template._by_contract("model_based", inner, outer, exits=True)
    assert proved is not None and proved.verdict is Verdict.PROVED
    # A claim proved by the contract rests on everything the contract rests on.
    contract = contracts.fts["model_based"]
    assert contract.discharged and proved.discharged == contract.discharged
    assert set(contract.assumptions) <= set(proved.assumptions)
    assert template._by_contract("model_based", spec.regions["K"], spec.regions["K"], exits=True) is None


def test_certify_fits_an_exits_certificate_that_check_then_proves(tmp_path) -> None:
    text = "".join(ln for ln in DI.read_text().splitlines(keepends=True)
                   if not ln.lstrip().startswith("fts: {from: S1_out"))
    source = tmp_path / "di.yaml"
    source.write_text(text)
    target = tmp_path / "certified.yaml"
    out, err = io.StringIO(), io.StringIO()
    code = main(["certify", str(source), "--leaf", "model_based", "--from", "S1_out", "--exits", "-o", str(target)],
                stdout=out, stderr=err)
    assert code == 0, err.getvalue() + out.getvalue()
    assert "exits: true" in out.getvalue() and "proved for leaf model_based" in out.getvalue()
    spec = load_spec(target)
    node = spec.node("model_based")
    assert node.fts.exits
    assert Contracts(Checker(spec, samples=20)).prove(node, node.fts).verdict is Verdict.PROVED


def test_the_exits_flag_round_trips_and_is_refused_with_safe() -> None:
    doc = load_text(DI.read_text(), str(DI), "yaml", DI).document
    for text, fmt in ((to_bt(doc), "bt"), (to_yaml(doc), "yaml")):
        again = resolve(load_text(text, f"x.{fmt}", fmt, DI))
        assert again.node("model_based").fts.exits and not again.node("safety").fts.exits
    bad = DI.read_text().replace("exits: true}", "exits: true, safe: true}")
    with pytest.raises(SpecValidationError) as err:
        _spec_with(bad)
    assert "both `exits` and `safe`" in str(err.value) and "drop one of them" in str(err.value)
