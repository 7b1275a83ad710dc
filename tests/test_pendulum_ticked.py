"""The pendulum tree for the loop that ticks (specs/pendulum_ticked.yaml): its sampled safety, and
the truth of it, established here without the checker.

The cart's part of the plant is exact under a held input: y(t) = y + v·t + u·t²/2, v(t) = v + u·t,
so each braking constraint g(t) is a quadratic in t over the tick, whatever the pendulum does. Its
least value on [0, h] is computed in closed form (in floats over many states, then again at 50
digits for the states closest to the edge).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import mpmath
import numpy as np
import pytest

from btlang.check import Checker
from btlang.check.sampled_safety import SampledTreeSafety
from btlang.lang.loader import load_text
from btlang.lang.spec import load_spec, resolve
from region_checker import Verdict

from conftest import SPECS

PATH = SPECS / "pendulum_ticked.yaml"
# The spec's constants: u_m = 2, u_b = 9/5, c1 = 1, so c2 = 1/(2 u_b) = 5/18, and
# y_b = y_m − c1²/(4 c2) = π²(π + 2) − 9/10; the braking band is 1.
U_M, C1, BAND = 2.0, 1.0, 1.0
C2 = 5 / 18


def _y_b(mp: bool = False):  # type: ignore[no-untyped-def]
    if mp:
        return mpmath.pi ** 2 * (mpmath.pi + 2) - mpmath.mpf(9) / 10
    return math.pi ** 2 * (math.pi + 2) - 0.9


def _g(y, v, y_b, c2=C2):  # type: ignore[no-untyped-def]
    return y_b - y - C1 * v - c2 * v ** 2, y_b + y + C1 * v - c2 * v ** 2


def _law(y, v, theta, omega):  # type: ignore[no-untyped-def]
    """The spec's safety law, written out by hand."""
    gR, gL = _g(y, v, _y_b())
    kR, kL = C1 + 2 * C2 * v, C1 - 2 * C2 * v
    brake = np.where(gR <= gL, np.where(kR > 0, -U_M, U_M), np.where(kL > 0, U_M, -U_M))
    E = 0.5 * omega ** 2 + np.cos(theta) - 1
    nominal = -0.1 * y - 0.6 * v + 0.25 * np.sin(theta) + (1 + (E + 2)) * omega * np.cos(theta)
    return np.where(np.minimum(gR, gL) <= BAND, brake, np.clip(nominal, -U_M, U_M))


def _least_over_tick(g0, rate, curve, h):  # type: ignore[no-untyped-def]
    """min over t in [0, h] of g0 + rate·t + curve·t² (works on arrays and on mpf)."""
    ends = np.minimum(g0, g0 + rate * h + curve * h * h) if isinstance(g0, np.ndarray) else \
        min(g0, g0 + rate * h + curve * h * h)
    if isinstance(g0, np.ndarray):
        t = np.where(curve > 0, -rate / (2 * np.where(curve > 0, curve, 1)), -1.0)
        inside = (t > 0) & (t < h)
        return np.where(inside, np.minimum(ends, g0 + rate * t + curve * t * t), ends)
    if curve > 0:
        t = -rate / (2 * curve)
        if 0 < t < h:
            return min(ends, g0 + rate * t + curve * t * t)
    return ends


def _tick_minima(y, v, u, h, y_b, c2=C2):  # type: ignore[no-untyped-def]
    """The least value of gR and of gL over one tick from (y, v) under the held u."""
    gR, gL = _g(y, v, y_b, c2)
    # gR(t) = gR + t·(−v − c1·u − 2·c2·v·u) + t²·(−u/2 − c2·u²); gL mirrors it.
    mR = _least_over_tick(gR, -v - C1 * u - 2 * c2 * v * u, -u / 2 - c2 * u * u, h)
    mL = _least_over_tick(gL, v + C1 * u - 2 * c2 * v * u, u / 2 - c2 * u * u, h)
    return mR, mL


def _edge_states(n: int, rng: np.random.Generator, width: float):  # type: ignore[no-untyped-def]
    """Tick states of K within ``width`` of one of its two constraints, any θ and ω."""
    y_b = _y_b()
    v = rng.uniform(-14, 14, n)
    g = rng.uniform(0, width, n) * rng.uniform(0, 1, n) ** 2   # denser near the edge
    right = rng.random(n) < 0.5
    y = np.where(right, y_b - C1 * v - C2 * v ** 2 - g, -(y_b - C2 * v ** 2) - C1 * v + g)
    gR, gL = _g(y, v, y_b)
    keep = (gR >= 0) & (gL >= 0)
    return y[keep], v[keep], rng.uniform(-math.pi, math.pi, keep.sum()), rng.uniform(-10, 10, keep.sum())


@pytest.fixture(scope="module")
def proved():  # type: ignore[no-untyped-def]
    return SampledTreeSafety(Checker(load_spec(PATH), samples=20)).run().tree_safety


def test_the_ticked_pendulum_is_proved_safe_for_the_loop_at_its_period(proved) -> None:  # type: ignore[no-untyped-def]
    spec = load_spec(PATH)
    assert str(spec.period_exact) == "1/100"
    assert proved.verdict is Verdict.PROVED and proved.passes, proved.evidence()
    assert "provided" not in proved.evidence()   # ω's bounds are not an assumption (the braking band's input is read)


def test_a_tick_from_k_s_edge_stays_in_k_exactly() -> None:
    """Near the edge (outside S1'' ⊆ K_in) the safety leaf acts: its held input keeps K over the
    tick. Inside K_in any input does (the other leaves run only there)."""
    rng = np.random.default_rng(7)
    h = 0.01
    y, v, theta, omega = _edge_states(400_000, rng, 3.0)
    u = _law(y, v, theta, omega)
    mR, mL = _tick_minima(y, v, u, h, _y_b())
    worst = np.minimum(mR, mL)
    assert worst.min() > -1e-9, worst.min()
    # The states closest to the edge, again at 50 digits.
    with mpmath.workdps(50):
        y_b = _y_b(mp=True)
        for k in np.argsort(worst)[:60]:
            for m in _tick_minima(mpmath.mpf(y[k]), mpmath.mpf(v[k]), mpmath.mpf(u[k]), mpmath.mpf(1) / 100, y_b,
                                  mpmath.mpf(5) / 18):
                assert m >= 0, (y[k], v[k], u[k], m)
    # K_in: from g ≥ 3 any held input in [-2, 2] keeps K (g is concave in u: the ends are the worst).
    y, v, _, _ = _edge_states(200_000, rng, 6.0)
    gR, gL = _g(y, v, _y_b())
    inner = np.minimum(gR, gL) >= 3
    for u_end in (-U_M, U_M):
        mR, mL = _tick_minima(y[inner], v[inner], np.full(inner.sum(), u_end), h, _y_b())
        assert np.minimum(mR, mL).min() > 0


def _at_period(h: str) -> str:
    return re.sub(r"(?m)^period: .*$", f"period: {h}", PATH.read_text())


def test_at_a_twentieth_of_a_second_the_loop_is_refuted_with_a_real_exit(tmp_path: Path) -> None:
    """One tick's motion outgrows the braking band: a state just outside it runs the nominal law
    for a whole tick and leaves K. The refutation's start is checked in closed form."""
    path = tmp_path / "ticked.yaml"
    path.write_text(_at_period("0.05"))
    (tmp_path / "pendulum").symlink_to(SPECS / "pendulum")
    spec = resolve(load_text(path.read_text(), str(path), "yaml", path))
    result = SampledTreeSafety(Checker(spec, samples=20)).run().tree_safety
    assert result.verdict is Verdict.REFUTED, result.evidence()
    x0 = result.counterexample
    y, v, theta, omega = (np.array([x0[k]]) for k in ("y", "v", "theta", "omega"))
    u = _law(y, v, theta, omega)
    assert min(m[0] for m in _tick_minima(y, v, u, 0.05, _y_b())) < 0
    # At 0.01 s the same start is kept.
    assert min(m[0] for m in _tick_minima(y, v, u, 0.01, _y_b())) >= 0


@pytest.mark.slow
def test_a_band_thinner_than_one_tick_s_motion_is_not_proved_and_is_truly_unsafe(tmp_path: Path) -> None:
    global BAND
    text = PATH.read_text().replace("band: 1 ", "band: 1/10 ")
    assert text != PATH.read_text()
    path = tmp_path / "thin.yaml"
    path.write_text(text)
    (tmp_path / "pendulum").symlink_to(SPECS / "pendulum")
    result = SampledTreeSafety(Checker(resolve(load_text(text, str(path), "yaml", path)), samples=20)).run()
    assert not result.tree_safety.passes
    band, BAND = BAND, 0.1
    try:
        y, v, theta, omega = _edge_states(400_000, np.random.default_rng(3), 1.0)
        mR, mL = _tick_minima(y, v, _law(y, v, theta, omega), 0.01, _y_b())
    finally:
        BAND = band
    assert np.minimum(mR, mL).min() < -1e-6  # a real exit: the claim is false, not only unproved
