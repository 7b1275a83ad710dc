"""The sampled safety rule reads, on each shell, the branch of an if-then-else the shell takes.

Truth here is exact: x' = u with the input held over a tick moves x by h·u, so a tick from x ends
at x + h·sat(u(x)) and passes through every point in between.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest
import sympy as sp

import btlang.check.sampled_safety as sampled_safety
from btlang.check import Checker
from btlang.check.branches import decided_on
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from region_checker import Verdict
from region_checker.domain import Domain

# Brakes within 1/2 of either end; in between it follows w, which the set does not bound (w' = 1
# leaves any bound in time). True: the one-tick motion h·|u| ≤ 1/10 is less than the band.
BRAKING = """btlang 1
state x in [-2, 1]
state w in [-1, 1]
input u in [-1, 1]
dynamics {
  x' = u
  w' = 1
}
period 1/10
region O = x > 1 or x < -2
controller k = if x > 1/2 then -1 else (if x < -3/2 then 1 else w)
tree sequence {
  action go(k) success false
}
guarantees {
  unsafe O
  from = x >= -2 and x <= 1
}
"""


def _tree_safety(text: str, tmp_path: Path):  # type: ignore[no-untyped-def]
    path = tmp_path / "case.bt"
    path.write_text(text)
    spec = resolve(load_text(text, str(path), "bt", path))
    return sampled_safety.SampledTreeSafety(Checker(spec, samples=20)).run().tree_safety


def _exits(law, h: Fraction, lo: Fraction, hi: Fraction, w_values: list[Fraction]) -> bool:  # type: ignore[no-untyped-def]
    """Some tick from a state of [lo, hi] (w any of w_values) ends outside it: exact."""
    n = 2000
    for i in range(n + 1):
        x = lo + (hi - lo) * Fraction(i, n)
        for w in w_values:
            u = max(Fraction(-1), min(Fraction(1), law(x, w)))
            if not lo <= x + h * u <= hi:
                return True
    return False


def test_a_braking_band_is_proved_without_an_assumption_on_what_the_interior_law_reads(tmp_path: Path) -> None:
    def law(x: Fraction, w: Fraction) -> Fraction:
        return Fraction(-1) if x > Fraction(1, 2) else (Fraction(1) if x < Fraction(-3, 2) else w)

    # Truth, for every w (also far outside its declared bounds): no tick leaves [-2, 1].
    assert not _exits(law, Fraction(1, 10), Fraction(-2), Fraction(1), [Fraction(k, 2) for k in range(-20, 21)])
    result = _tree_safety(BRAKING, tmp_path)
    assert result.verdict is Verdict.PROVED and result.passes, result.evidence()
    assert "provided" not in result.evidence()  # w's bounds are not an assumption: only the band's branch is read


def test_without_the_branch_decision_the_interior_law_s_coordinate_is_an_assumption(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sampled_safety, "branches_on", lambda where, field, held, *args, **kwargs: (field, held, []))
    result = _tree_safety(BRAKING, tmp_path)
    assert not result.passes and "w stays in [-1, 1]" in result.evidence()


# The first branch holds x near -1, but near x = 1 the law takes the second and pushes out.
PUSHING = BRAKING.replace("if x > 1/2 then -1 else (if x < -3/2 then 1 else w)",
                          "if x < 1/2 then sat(-10*(x + 1), 1) else 1")


def test_a_branch_the_shell_does_not_take_is_never_used(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def law(x: Fraction, w: Fraction) -> Fraction:
        return max(Fraction(-1), min(Fraction(1), -10 * (x + 1))) if x < Fraction(1, 2) else Fraction(1)

    assert _exits(law, Fraction(1, 10), Fraction(-2), Fraction(1), [Fraction(0)])  # x = 0.95 → 1.05: out
    result = _tree_safety(PUSHING, tmp_path)
    assert result.verdict is Verdict.REFUTED, result.evidence()
    # Mutation: take every if-then-else's first branch without proving its condition on the shell.
    def first_branches(where, field, held, *args, **kwargs):  # type: ignore[no-untyped-def]
        first = lambda e: e.replace(lambda p: isinstance(p, sp.Piecewise), lambda p: p.args[0][0])  # noqa: E731
        return {s: first(e) for s, e in field.items()}, [first(e) for e in held], []

    monkeypatch.setattr(sampled_safety, "branches_on", first_branches)
    assert _tree_safety(PUSHING, tmp_path).verdict is Verdict.PROVED  # the false proof the decision prevents


def test_decided_on_replaces_only_what_it_proves() -> None:
    x, w = sp.symbols("x w")
    D = Domain.of({x: (-2, 1), w: (-1, 1)})
    law = sp.Piecewise((-1, x > sp.Rational(1, 2)), (sp.Piecewise((1, x < -1), (w, True)), True))
    shell = sp.And(x >= sp.Rational(9, 10), x <= 1)
    assert decided_on(law, shell, D, seed=0)[0] == -1
    left = sp.And(x >= -2, x <= sp.Rational(-19, 10))
    assert decided_on(law, left, D, seed=0)[0] == 1   # outer condition false everywhere, inner true
    middle = sp.And(x >= 0, x <= sp.Rational(6, 10))  # straddles x = 1/2; the inner x < -1 is false there
    assert decided_on(law, middle, D, seed=0)[0] == sp.Piecewise((-1, x > sp.Rational(1, 2)), (w, True))
    edge = sp.And(x >= sp.Rational(1, 2), x <= 1)  # x = 1/2 itself takes the else branch: kept
    assert decided_on(law, edge, D, seed=0)[0] == sp.Piecewise((-1, x > sp.Rational(1, 2)), (w, True))
    assert decided_on(law, sp.And(x > sp.Rational(1, 2), x <= 1), D, seed=0)[0] == -1


# A branch decided by a condition on a coordinate only the condition reads: over the domain box the
# guard always holds, but w' = 1 (a clock) carries w out of its bounds and the other branch pushes
# x into the wall. The condition is read by the proof, so w's bounds are an assumption, never a pass.
CLOCK = """btlang 1
state x in [-2, 1]
state w in [-1, 1]
input u in [-1, 1]
dynamics {
  x' = u
  w' = 1
}
region O = x >= 1
controller k = if GUARD then sat(-x, 1) else 1
period 1/10
tree sequence {
  action go(k) success false
}
guarantees {
  unsafe O
  from = x >= -2 and x < 1
}
"""


def _clock_exit(limit: Fraction) -> Fraction | None:
    """Our own exact loop from x = 0, w = 0: the time x reaches 1, if it does within 10 s."""
    x, w, h = Fraction(0), Fraction(0), Fraction(1, 10)
    for k in range(100):
        u = max(Fraction(-1), min(Fraction(1), -x)) if abs(w) <= limit else Fraction(1)
        if x + h * u >= 1:
            return k * h + (1 - x) / u
        x, w = x + h * u, w + h
    return None


@pytest.mark.parametrize("guard", ["abs(w) <= 2", "w <= 1"])
def test_a_condition_that_decides_a_branch_is_read_by_the_proof(tmp_path: Path, guard: str,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    limit = Fraction(2) if guard.startswith("abs") else Fraction(1)
    assert _clock_exit(limit) is not None  # the sampled loop reaches the wall: the claim is false
    text = CLOCK.replace("GUARD", guard)
    result = _tree_safety(text, tmp_path)
    assert not result.passes and "w stays in [-1, 1]" in result.evidence(), result.evidence()
    # Mutation: the decision's conditions left out of what the proof reads.
    real = sampled_safety.branches_on
    monkeypatch.setattr(sampled_safety, "branches_on", lambda *a, **k: (*real(*a, **k)[:2], []))
    assert _tree_safety(text, tmp_path).passes  # the false proof that reading the condition prevents


def test_an_angle_condition_that_decides_a_branch_must_be_periodic(tmp_path: Path) -> None:
    text = CLOCK.replace("state w in [-1, 1]", "state w angle").replace("GUARD", "w <= pi")
    result = _tree_safety(text, tmp_path)
    assert not result.passes and "2π-periodic" in result.evidence(), result.evidence()


def test_a_coordinate_is_read_only_through_thresholds_only_when_every_occurrence_is_one() -> None:
    from region_checker.scope import saturated

    x, w = sp.symbols("x w")
    half = sp.Rational(1, 2)
    # w is also read by the else branch, or by the Or's other member: not only through w ≤ 1/2.
    assert not saturated(w, [sp.Piecewise((-x, w <= half), (w - x, True))], -1, 1)
    assert not saturated(w, [sp.Or(w <= half, w ** 2 < 4)], -1, 1)
    assert not saturated(w, [sp.Piecewise((w - x, w > half), (-x, True))], -1, 1)
    assert saturated(w, [sp.Piecewise((-x, w <= half), (x, True))], -1, 1)
    assert not saturated(w, [sp.Piecewise((-x, w <= 1), (x, True))], -1, 1)  # at the bound: not inside


@pytest.mark.parametrize("law", ["if w <= 1/2 then sat(-x, 1) else sat(w - 1/2 - x, 1)",
                                 "if w <= 1/2 or w**2 <= 9/4 then sat(-x, 1) else 1"])
def test_a_law_that_reads_the_clock_beyond_a_threshold_keeps_its_bound_an_assumption(tmp_path: Path,
                                                                                     law: str) -> None:
    # Inside the domain box both laws hold x off the wall; once the clock w passes its bound they
    # push x into it. Our own exact loop from (0, 0) reaches x = 1.
    def u(x: Fraction, w: Fraction) -> Fraction:
        sat = lambda a: max(Fraction(-1), min(Fraction(1), a))  # noqa: E731
        if law.startswith("if w <= 1/2 then"):
            return sat(-x) if w <= Fraction(1, 2) else sat(w - Fraction(1, 2) - x)
        return sat(-x) if (w <= Fraction(1, 2) or w * w <= Fraction(9, 4)) else Fraction(1)

    x, w, h, hit = Fraction(0), Fraction(0), Fraction(1, 10), False
    for _ in range(100):
        x, w = x + h * u(x, w), w + h
        hit = hit or x >= 1
    assert hit
    result = _tree_safety(CLOCK.replace("if GUARD then sat(-x, 1) else 1", law), tmp_path)
    assert not result.passes and "w stays in [-1, 1]" in result.evidence(), result.evidence()
