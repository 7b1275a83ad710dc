"""Soundness of region_checker under attack: no false "proved", no false "refuted".

Three layers:
* the nine classes of false verdicts found in review, each with its original example and a
  verdict that must be right (or unknown where the truth is out of reach);
* an adversarial suite of claims whose truth is known by construction
  (``soundness_claims.py``): every public claim function, awkward constants, disguised zeros,
  huge magnitudes, kinks, wraps, jumps. Every verdict is judged against the known answer, every
  point re-evaluated by an independent oracle, every proved emptiness attacked by sampling;
* the same through ``btlang check`` on specs.

The default run uses a stratified part of the suite; ``-m slow`` runs more than 10⁴ claims.
"""

from __future__ import annotations

import collections
from pathlib import Path

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from btlang.check import Checker, WellFormedness, check
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from region_checker import (Domain, Verdict, exp_stable, invariant, is_empty, lyapunov_decrease, nonempty,
                            subset)
from region_checker.exact import float_enclosure, sign
from region_checker.interval import FLOAT_MAX, ipow, exp as iv_exp

import numpy as np
import soundness_claims as sc
from conftest import SPECS

R = sp.Rational
pi = sp.pi
x, y, t, z = sp.symbols("x y t z", real=True)
Z = sc.Z


# --- the nine classes, with the examples that found them ---------------------------------------------
def test_1_witnesses_must_lie_in_the_exact_domain() -> None:
    # float(π) > π: not a counterexample to |t| ≤ π on [−π, π]; the claim is in fact true.
    assert subset(sp.true, sp.Abs(t) <= pi, Domain.of({t: (-pi, pi)})).verdict is Verdict.PROVED
    # float(1/3) < 1/3 lies outside [1/3, 1]: x < 1/3 has no point there.
    assert nonempty(x < R(1, 3), Domain.of({x: (R(1, 3), 1)})).verdict is Verdict.REFUTED
    box = Domain.of({x: (-R(121, 10), R(121, 10)), y: (-10, 10)})
    assert nonempty(sp.And(x > R(121, 10), sp.Abs(y) <= 6), box).verdict is Verdict.REFUTED
    # float(0.1) > 1/10 is no counterexample to |v| ≤ 1/10 on [−1/10, 1/10].
    assert subset(sp.true, sp.Abs(y) <= R(1, 10), Domain.of({y: (-R(1, 10), R(1, 10))})).verdict is Verdict.PROVED


def test_2_overflow_never_proves() -> None:
    big = Domain.of({x: (1e200, 1e201), y: (1e200, 1e201)})
    result = is_empty(x**2 > y**2, big)
    assert result.verdict is Verdict.REFUTED  # x = 5.5e200 > y = 1e200
    assert is_empty(sp.exp(x) > sp.exp(y), Domain.of({x: (800, 900), y: (800, 900)})).verdict is Verdict.REFUTED
    assert is_empty((10**300 * x) ** 2 < (10**300 * y) ** 2, Domain.of({x: (1, 2), y: (1, 2)})).verdict \
        is Verdict.REFUTED
    # The interval itself: a lower bound that overflows stays a finite, sound lower bound.
    lo, hi = ipow((np.array([1e200]), np.array([1e201])), 2)
    assert lo[0] == FLOAT_MAX and hi[0] == np.inf
    lo, hi = iv_exp((np.array([800.0]), np.array([900.0])))
    assert lo[0] == FLOAT_MAX
    assert float_enclosure(sp.Integer(10) ** 400) == (FLOAT_MAX, np.inf)


def test_sin_cos_and_tan_keep_their_peaks_and_poles_at_large_arguments() -> None:
    """Around an exact peak or trough of sin and cos (π/2 + kπ, 2kπ, in mpmath) and an exact pole
    of tan, at arguments from 10³ to 10¹², the enclosure of the floats on either side holds the
    value there (±1, or both infinities): a quotient (x − offset)/period rounded without a margin
    that grows with it skips the point above 10⁸ or so."""
    import mpmath

    from region_checker import interval as iv

    mpmath.mp.prec = 200
    rng = np.random.default_rng(4)
    for magnitude in (1e3, 1e6, 1e8, 3e8, 1e9, 6e9, 1e12):
        for k in rng.integers(int(magnitude / 7), int(magnitude / 6), 40):
            for fn, offset, period, want in ((iv.sin, mpmath.pi / 2, 2 * mpmath.pi, 1.0),
                                             (iv.sin, -mpmath.pi / 2, 2 * mpmath.pi, -1.0),
                                             (iv.cos, 0, 2 * mpmath.pi, 1.0), (iv.cos, mpmath.pi, 2 * mpmath.pi, -1.0),
                                             (iv.tan, mpmath.pi / 2, mpmath.pi, np.inf)):
                point = offset + int(k) * period
                x = float(point)
                lo = np.array([np.nextafter(x, -np.inf) if x >= point else x])
                hi = np.array([np.nextafter(x, np.inf) if x <= point else x])
                assert mpmath.mpf(lo[0]) <= point <= mpmath.mpf(hi[0])
                rlo, rhi = fn((lo, hi))
                if want == np.inf:
                    assert rlo[0] == -np.inf and rhi[0] == np.inf, (magnitude, k)
                else:
                    assert rlo[0] <= want <= rhi[0], (fn.__name__, magnitude, k)


def test_an_if_then_else_on_a_condition_undefined_somewhere_is_never_decided() -> None:
    """log(1/4 − x²) is NaN for |x| > 1/2, where the interpreter's comparison is false and takes the
    else branch (3 > 2 holds at x = 0.6); intervals enclose the log only where it is defined
    (≤ log(1/4) < 0), so deciding the condition on them would make the region empty. Neither
    the interval hull nor a branch decision may do so."""
    from btlang.check.branches import decided_on
    from region_checker.evaluate import float_function

    x = sp.Symbol("x", real=True)
    value = sp.Piecewise((1, sp.log(sp.Rational(1, 4) - x**2) <= 0), (3, True))
    region = value > 2
    with np.errstate(invalid="ignore"):   # the log of a negative number: NaN, as in the interpreter
        assert bool(float_function([x], region)(0.6))   # the interpreter's truth at a state of the box
    D = Domain.of({x: (sp.Rational(2, 5), sp.Rational(3, 5))})
    assert is_empty(region, D).verdict is not Verdict.PROVED
    assert decided_on(value, x >= sp.Rational(2, 5), D, seed=0)[0] == value   # left undecided


def test_products_and_widening_are_the_definitions_bit_for_bit_on_special_values() -> None:
    """The interval product and the outward widening skip their NaN/infinity masking when no bound
    needs it: on arrays full of signed zeros, subnormals, huge values, infinities and NaNs, both
    must give exactly the bounds of their definitions, written out here independently."""
    from region_checker import interval as iv

    rng = np.random.default_rng(11)
    special = np.array([0.0, -0.0, 5e-324, -5e-324, 1e308, -1e308, np.inf, -np.inf, np.nan, 1.0, -2.5])
    n = 50_000

    def draw() -> np.ndarray:
        return np.where(rng.random(n) < 0.5, rng.choice(special, n), rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n))

    def bounds(nan_share: float) -> tuple[np.ndarray, np.ndarray]:
        x, y = draw(), draw()
        lo, hi = np.fmin(x, y), np.fmax(x, y)   # NaN only where both are; then some more NaN bounds
        return np.where(rng.random(n) < nan_share, np.nan, lo), np.where(rng.random(n) < nan_share, np.nan, hi)

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b)))

    for nan_share in (0.0, 0.001):
        a, b = bounds(nan_share), bounds(nan_share)
        with np.errstate(invalid="ignore", over="ignore"):
            products = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
        unknown = np.isnan(a[0]) | np.isnan(a[1]) | np.isnan(b[0]) | np.isnan(b[1])
        products = np.where(np.isnan(products), 0.0, products)   # 0·∞ = 0 for intervals
        lo = np.where(unknown, -np.inf, np.nextafter(products.min(axis=0), -np.inf))
        hi = np.where(unknown, np.inf, np.nextafter(products.max(axis=0), np.inf))
        lo = np.where(np.isnan(lo), -np.inf, np.minimum(lo, FLOAT_MAX))
        hi = np.where(np.isnan(hi), np.inf, np.maximum(hi, -FLOAT_MAX))
        got = iv.mul(a, b)
        assert same(got[0], lo) and same(got[1], hi)
        finite = np.isfinite(a[0]) & np.isfinite(a[1]) & np.isfinite(b[0]) & np.isfinite(b[1])
        got = iv.mul((a[0][finite], a[1][finite]), (b[0][finite], b[1][finite]))   # the fast path
        assert same(got[0], lo[finite]) and same(got[1], hi[finite])
        for part in (finite, slice(None)):
            x, y = a[0][part], a[1][part]
            tiny = np.float64(5e-324)
            with np.errstate(invalid="ignore"):
                wlo = x - np.where(np.isfinite(x), 4 * np.abs(np.spacing(x)) + tiny, 0.0)
                whi = y + np.where(np.isfinite(y), 4 * np.abs(np.spacing(y)) + tiny, 0.0)
            wlo = np.where(np.isnan(wlo), -np.inf, np.minimum(wlo, FLOAT_MAX))
            whi = np.where(np.isnan(whi), np.inf, np.maximum(whi, -FLOAT_MAX))
            got = iv.widen(x, y, 4)
            assert same(got[0], wlo) and same(got[1], whi)


def test_3_disguised_zero_constants() -> None:
    assert sign(Z) == 0 and sign(Z + R(1, 10**40)) == 1
    assert is_empty(x * Z <= 0, Domain.of({x: (1, 2)})).verdict is Verdict.REFUTED
    result = nonempty(x**2 + sp.Abs(Z) <= 0, Domain.of({x: (-1, 1)}))
    assert result.verdict is Verdict.PROVED and result.witness == {"x": 0}


def test_4_float_exponents_are_real_powers() -> None:
    p = sp.And(x**3.0 < -3, x**3.0 > -3 - 1e-9)  # the cube of x ≈ −1.44225 lies in between
    result = is_empty(p, Domain.of({x: (-1.7, -1.2)}))
    assert result.verdict is Verdict.REFUTED
    # A fractional power of a base that may be negative is never decided by intervals.
    assert is_empty(sp.sqrt(x) < -1, Domain.of({x: (-1, 1)})).verdict is not Verdict.REFUTED


def test_5_no_rounding_to_nice_numbers_in_routh_hurwitz() -> None:
    f = {x: y, y: z, z: -3.844231 * x - 2.7182818 * y - 1.41421356 * z}  # roots +1.96e-9 ± 1.649j
    assert exp_stable(f, {x: 0, y: 0, z: 0}).verdict is Verdict.REFUTED
    stable = {x: -x + (1 - R(1, 10**20)) * y, y: x - y}  # roots −1 ± (1 − 10⁻²⁰)^½
    assert exp_stable(stable, {x: 0, y: 0}).verdict is Verdict.PROVED


def test_6_equilibria_decided_by_certified_signs() -> None:
    assert exp_stable({x: -x + Z}, {x: 0}).verdict is Verdict.PROVED
    assert exp_stable({x: -x + Z + R(1, 10**30)}, {x: 0}).verdict is Verdict.REFUTED


def test_7_every_form_of_the_wrap_is_a_kink() -> None:
    wrap = sc.wrap
    assert exp_stable({t: pi - wrap(t - pi)}, {t: 0}).verdict is not Verdict.PROVED
    assert exp_stable({t: -wrap(t - pi)}, {t: pi}).verdict is Verdict.PROVED  # smooth at t = π


def test_8_mean_value_form_only_where_smooth() -> None:
    s = sp.atan2(y, x) / pi
    f = {x: -x * (1 + s), y: -y * (1 + s)}
    D = Domain.of({x: (-1.1, -0.9), y: (-1e-12, 1e-6)})
    result = lyapunov_decrease(x**2 + y**2, f, 2, R(1, 10**6), D, {x: 0, y: 0})
    assert result.verdict is not Verdict.PROVED


def test_9_barriers_must_be_smooth_and_periodic() -> None:
    jump = invariant([sp.Piecewise((1, x < 0), (-1, True))], {x: 1}, Domain.of({x: (-1, 1)}))
    assert jump.verdict is Verdict.UNKNOWN and "C¹" in jump.detail
    circle = Domain.of({t: (-pi, pi)}, periodic={t})
    wrapping = invariant([t + 1], {t: 1}, circle)
    assert wrapping.verdict is Verdict.UNKNOWN and "periodic" in wrapping.detail
    # A periodic, smooth barrier on the circle is fine.
    assert invariant([sp.cos(t) - sp.cos(1)], {t: -sp.sin(t)}, circle).verdict is Verdict.PROVED
    # A kink at the top is split into smooth constraints: |x| ≤ 1/2 under ẋ = −x.
    assert invariant([R(1, 2) - sp.Abs(x)], {x: -x}, Domain.of({x: (-1, 1)})).verdict is Verdict.PROVED
    # Parameter ranges decide the Hurwitz test, not symbol assumptions.
    p = sp.Symbol("p", real=True)
    assert exp_stable({x: -p * x}, {x: 0}, parameters={p: (-1, 1)}).verdict is Verdict.REFUTED


# --- the adversarial suite -------------------------------------------------------------------------------
def _run(claims: list[sc.Claim]) -> tuple[list[str], collections.Counter[str]]:
    failures, counts = [], collections.Counter()
    for claim in claims:
        result = claim.run()
        counts[result.verdict.value] += 1
        why = sc.judge(claim, result)
        if why is not None:
            failures.append(f"{claim.name}: {why} ({result.verdict.value}; {result.evidence()[:120]})")
    return failures, counts


def _assert_sound(claims: list[sc.Claim], decided_at_least: float) -> None:
    failures, counts = _run(claims)
    assert not failures, "\n".join(failures[:20])
    decided = (counts["proved"] + counts["refuted"]) / max(sum(counts.values()), 1)
    # A checker that answers "unknown" to everything is sound and useless: the suite also
    # guards how much it decides.
    assert decided >= decided_at_least, counts


def test_adversarial_set_claims_have_no_false_verdict() -> None:
    claims = sc.set_claims()
    _assert_sound(claims[::16] + claims[-60:], decided_at_least=0.9)


def test_adversarial_vector_field_claims_have_no_false_verdict() -> None:
    _assert_sound(sc.stability_claims() + sc.invariance_claims() + sc.lyapunov_claims(), decided_at_least=0.6)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1))
def test_random_awkward_constants_have_no_false_verdict(seed: int) -> None:
    failures, _ = _run(sc.random_set_claims(14, seed))
    assert not failures, failures


@pytest.mark.slow
def test_adversarial_suite_ten_thousand_claims() -> None:
    claims = sc.all_claims() + sc.random_set_claims(8_000, seed=2026)
    assert len(claims) >= 10_000
    _assert_sound(claims, decided_at_least=0.9)


# --- the same through `btlang check` --------------------------------------------------------------------
def _check(text: str):
    path = SPECS / "double_integrator.yaml"
    return {c.key: c for c in check(resolve(load_text(text, str(path), "yaml", path)), samples=20).checks}


def test_check_does_not_prove_a_region_that_only_floats_reach() -> None:
    text = (SPECS / "double_integrator.yaml").read_text()
    text = text.replace("x: {bounds: [-12, 12]}", "x: {bounds: [-12.1, 12.1]}")
    text = text.replace("  O: not K\n", "  O: not K\n  Q: x > 12.1 and abs(v) <= 6\n")
    path = SPECS / "double_integrator.yaml"
    # The claim is well-formedness's; the stage runs alone (a whole check adds nothing it reads).
    checker = Checker(resolve(load_text(text, str(path), "yaml", path)), samples=20)
    WellFormedness(checker).run()
    checks = {c.key: c for c in checker.report.checks}
    assert checks["nonempty:Q"].verdict is Verdict.REFUTED  # Q ∩ D is empty: x ≤ 12.1 there


@pytest.mark.parametrize("damping, expected", [("sqrt(2) - 1.41421356", Verdict.PROVED),
                                               ("1.41421356 - sqrt(2)", Verdict.REFUTED)])
def test_check_decides_stability_without_rounding(damping: str, expected: Verdict) -> None:
    text = Path(SPECS / "double_integrator.yaml").read_text()
    text = text.replace("u_MB: sat(-x - v, u_m)", f"u_MB: sat(-x - ({damping})*v, u_m)")
    checks = _check(text)
    assert checks["MB-exp"].verdict is expected, checks["MB-exp"].result.evidence()
