"""Leaf contracts counted in ticks: in a spec with a period, `fts(from = B, certificate = V,
decrease = ε)` promises that the leaf alone, ticked every h with its input held, keeps the state in
B and has a tick state in S within N ticks.

Every verdict is compared with a truth established here without btlang: the closed form of the
held input's motion for x' = u (a tick moves x by exactly h·u), and our own sample-and-hold loop
(``solve_ivp`` between ticks, tight tolerances) for the spiral. Removing a side condition of the
rule (the drift term, the invariance step) makes a test fail.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import btlang.check.sampled_contracts as sampled_contracts
from btlang.check import check
from btlang.check.sampled_safety import SampledTreeSafety
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from region_checker import Result, Verdict


def _spec(text: str):  # type: ignore[no-untyped-def]
    return resolve(load_text(text, "case.bt", "bt", Path("case.bt")))


def _fts(spec, leaf: str = "pulling"):  # type: ignore[no-untyped-def]
    report = check(spec, samples=20)
    return next(c for c in report.checks if c.key == f"fts:{leaf}"), report


# --- the 1-D pull: x' = u, u = sat(−g·x), exact ---------------------------------------------------
def _pull(gain: float, radius: float, period: str, eps: float) -> str:
    return f"""btlang 1
state x in [-2, 2]
input u in [-1, 1]
dynamics {{
  x' = u
}}
region O = x >= 2
region B = abs(x) <= 1
region S = abs(x) <= {radius}
controller pull = -{gain}*x
period {period}
tree fallback {{
  action pulling(pull) success S fts(from = B, certificate = x**2, decrease = {eps})
}}
guarantees {{
  unsafe O
  from = abs(x) <= 1
}}
"""


def _exact_ticks(gain: float, radius: float, h: float, limit: int = 20_000) -> tuple[int | None, bool]:
    """(the most ticks any start of B needs to have a tick state in S, or None if some start never
    does within ``limit``; whether every start stays in B). Between ticks x moves monotonically
    (the input is constant), so staying in B at the ticks is staying in B."""
    x = np.concatenate([np.linspace(-1.0, 1.0, 4001), [-1.0, 1.0, -radius - 1e-9, radius + 1e-9]])
    worst, stays = 0, True
    arrived = np.abs(x) <= radius
    for k in range(1, limit + 1):
        if arrived.all():
            return worst, stays
        x = x + h * np.clip(-gain * x, -1.0, 1.0)
        stays &= bool(np.all(np.abs(x) <= 1.0))
        new = (np.abs(x) <= radius) & ~arrived
        if new.any():
            worst = k
        arrived |= new
    return None, stays


# (gain, radius of S, period): eps is 0.9 × the least decrease 2r·min(g·r, 1) on |x| ≥ r.
PULLS = [(1, 0.5, "0.1"), (1, 0.5, "0.3"), (1, 0.5, "0.5"), (1, 0.5, "0.45"), (4, 0.2, "0.05"), (4, 0.2, "0.1"),
         (4, 0.2, "0.3"), (10, 0.05, "0.01"), (10, 0.05, "0.02"), (10, 0.05, "0.05"), (10, 0.05, "0.25"),
         (10, 0.05, "0.21"), (2, 0.3, "1/7"), (2, 0.3, "0.9")]


@functools.lru_cache(maxsize=None)
def _pull_contract(gain: float, radius: float, period: str):  # type: ignore[no-untyped-def]
    """The contract check of one pull (shared by the tests below, which run in one process)."""
    eps = round(0.9 * 2 * radius * min(gain * radius, 1.0), 6)
    return _fts(_spec(_pull(gain, radius, period, eps)))[0]


@pytest.mark.parametrize("gain, radius, period", PULLS)
def test_a_proved_pull_reaches_s_at_a_tick_within_its_count_and_a_false_one_is_never_proved(
        gain: float, radius: float, period: str) -> None:
    fts = _pull_contract(gain, radius, period)
    h = float(eval(period, {}))  # the test's own constant, not spec text
    worst, stays = _exact_ticks(gain, radius, h)
    assert fts.reading == "sampled"
    if fts.result.passes:
        assert worst is not None and stays, (gain, radius, period)
        assert worst <= fts.result.extra["ticks"]
        assert math.isclose(fts.result.extra["tau"], fts.result.extra["ticks"] * h, rel_tol=1e-12)
    if worst is None:  # truly false: the loop never brings some start into S at a tick
        assert not fts.result.verdict.passes


def test_the_family_has_both_proved_and_false_members() -> None:
    proved, false = [], []
    for gain, radius, period in PULLS:
        fts = _pull_contract(gain, radius, period)
        proved += [period] if fts.result.passes else []
        false += [period] if _exact_ticks(gain, radius, float(eval(period, {})))[0] is None else []
    assert len(proved) >= 6 and len(false) >= 2, (proved, false)


def test_the_drift_term_is_what_keeps_the_overshooting_pull_unproved(monkeypatch: pytest.MonkeyPatch) -> None:
    # g = 10, h = 0.25: the held input overshoots into a two-cycle around S (exact): never in S.
    text = _pull(10, 0.05, "0.25", 0.045)
    assert _exact_ticks(10, 0.05, 0.25)[0] is None
    fts, _ = _fts(_spec(text))
    assert fts.verdict is Verdict.UNKNOWN and "does not outlast the drift" in fts.result.detail
    monkeypatch.setattr(sampled_contracts, "sup_abs", lambda *a, **k: 0.0)  # no drift: K = 0
    fts, _ = _fts(_spec(text))
    assert fts.result.passes  # the rule without its drift term proves a false contract


def test_without_a_period_the_same_contract_is_continuous_time() -> None:
    text = _pull(10, 0.05, "0.25", 0.045).replace("period 0.25\n", "")
    fts, _ = _fts(_spec(text))
    assert fts.result.passes and fts.reading == "continuous-time" and "ticks" not in fts.result.extra


def test_a_rate_contract_in_a_sampled_spec_keeps_the_continuous_time_reading() -> None:
    text = _pull(1, 0.5, "0.1", 0.4).replace("decrease = 0.4", "rate = 1")
    fts, _ = _fts(_spec(text))
    assert fts.reading == "continuous-time" and fts.verdict is Verdict.PROVED and not fts.result.passes
    assert any(a.kind == "reading" for a in fts.result.assumptions)


def test_a_safe_flag_rests_on_the_sampled_invariance() -> None:
    text = _pull(1, 0.5, "0.1", 0.4).replace("decrease = 0.4)", "decrease = 0.4, safe)")
    _, report = _fts(_spec(text))
    safe = next(c for c in report.checks if c.key == "safe:pulling")
    assert safe.reading == "sampled" and safe.result.passes


# --- the spiral: x' = u − 3y, y' = 3x − y, u = −x ---------------------------------------------------
def _spiral(B: str, period: str, extra: str = "") -> str:
    return f"""btlang 1
state x in [-2, 2]
state y in [-2, 2]
input u in [-2, 2]
dynamics {{
  x' = u - 3*y
  y' = 3*x - y
}}
region O = x >= 2
region B = {B}
region S = x**2 + y**2 <= 0.25
controller pull = -x
period {period}
tree fallback {{
  action pulling(pull) success S fts(from = B, certificate = x**2 + y**2, decrease = 0.45{extra})
}}
guarantees {{
  unsafe O
  from = {B}
}}
"""


def _spiral_run(x0: np.ndarray, h: float, ticks: int, inside) -> tuple[int | None, bool]:  # type: ignore[no-untyped-def]
    """Our own sample-and-hold loop: (the first tick whose state is in S, or None; whether the
    solution stayed in B at every sampled time between ticks)."""
    x, stays = np.array(x0, float), True
    for k in range(ticks + 1):
        if x @ x <= 0.25:
            return k, stays
        u = float(np.clip(-x[0], -2.0, 2.0))
        sol = solve_ivp(lambda _t, z: [u - 3 * z[1], 3 * z[0] - z[1]], (0.0, h), x, rtol=1e-11, atol=1e-13,
                        dense_output=True)
        grid = sol.sol(np.linspace(0.0, h, 41))
        stays &= bool(all(inside(grid[:, j]) for j in range(grid.shape[1])))
        x = sol.y[:, -1]
    return None, stays


def test_the_spiral_from_a_disc_is_proved_and_holds_from_every_start_we_run() -> None:
    fts, _ = _fts(_spec(_spiral("x**2 + y**2 <= 1", "0.02")))
    assert fts.result.passes and fts.reading == "sampled", fts.result.detail
    ticks = fts.result.extra["ticks"]
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    for r in (1.0, 0.75):
        for a in angles:
            k, stays = _spiral_run(np.array([r * np.cos(a), r * np.sin(a)]), 0.02, ticks,
                                   lambda z: z @ z <= 1 + 1e-9)
            assert k is not None and k <= ticks and stays, (r, a)


def test_a_box_the_spiral_leaves_is_never_proved_and_the_invariance_step_is_why(
        monkeypatch: pytest.MonkeyPatch) -> None:
    box = "abs(x) <= 1 and abs(y) <= 1"
    # Truth: from (1, −0.5), x' = −1 + 1.5 > 0: the state leaves the box at once, at any period.
    _, stays = _spiral_run(np.array([1.0, -0.5]), 0.02, 3, lambda z: abs(z[0]) <= 1 and abs(z[1]) <= 1)
    assert not stays
    fts, _ = _fts(_spec(_spiral(box, "0.02")))
    assert not fts.result.verdict.passes
    monkeypatch.setattr(SampledTreeSafety, "invariance",
                        lambda self, *a, **k: Result("B invariant", Verdict.PROVED, "removed"))
    fts, _ = _fts(_spec(_spiral(box, "0.02")))
    assert fts.result.passes  # the rule without its invariance step proves a false contract


# --- jumps that the derivatives do not show ------------------------------------------------------------
JUMPS = Path(__file__).parent / "data" / "sampled" / "hidden_jumps"


def _checks(path: Path) -> dict:  # type: ignore[type-arg]
    spec = resolve(load_text(path.read_text(), str(path), "bt", path))
    return {c.key: c for c in check(spec, samples=20).checks}


@pytest.mark.parametrize("path", sorted(JUMPS.glob("*.bt")), ids=lambda p: p.stem)
def test_a_jump_in_a_set_a_field_or_a_certificate_is_never_differentiated_across(path: Path) -> None:
    # wrap(x) and atan(tan(x)) have derivative 1 and if-then-else derivative 0: the sampled rules
    # must see the jump in the function itself (each file says why its claim is false).
    checks = _checks(path)
    false = [k for k in checks if k.startswith(("fts:", "safe:"))]
    if "set" in path.stem or "gear" in path.stem:
        false.append("tree-safety")
    assert false and all(not checks[k].result.passes for k in false), {k: checks[k].verdict for k in false}


def test_the_smoothness_of_the_functions_themselves_is_a_side_condition(monkeypatch: pytest.MonkeyPatch) -> None:
    import btlang.check.sampled_safety as sampled_safety

    # Truth (exact): x' = 1 from x = 3.05 ∈ B; wrap(x) = x − 2π once x > π, so wrap(x) < 0.5 from
    # t = π − 3.05, before the first tick ends.
    assert math.pi - 3.05 < 0.1 and math.atan2(math.sin(3.05 + 0.1), math.cos(3.05 + 0.1)) < 0.5
    path = JUMPS / "wrap_in_the_set.bt"
    assert not _checks(path)["fts:pushing"].result.passes
    monkeypatch.setattr(sampled_safety, "smooth_on_box", lambda *a, **k: None)
    monkeypatch.setattr(sampled_contracts, "smooth_on_box", lambda *a, **k: None)
    assert _checks(path)["fts:pushing"].result.passes  # without it, a contract the push breaks is proved


# --- starts outside the declared bounds; what a refutation refutes ------------------------------------
def test_a_start_set_with_no_state_within_the_bounds_is_refuted_as_vacuous() -> None:
    # x >= 5 with x in [-1, 1]: no start; every claim about it would hold vacuously.
    text = _pull(1, 0.25, "0.05", 0.12).replace("state x in [-2, 2]", "state x in [-1, 1]").replace(
        "fts(from = B,", "fts(from = x >= 5,").replace("from = abs(x) <= 1", "from = x >= 5")
    fts, report = _fts(_spec(text))
    checks = {c.key: c for c in report.checks}
    assert checks["nonempty:B0"].verdict is Verdict.REFUTED and not report.holds
    assert fts.verdict is Verdict.UNKNOWN and "vacuously" in fts.result.detail


def test_a_refuted_contract_is_refuted_as_titled_staying_in_b_and_never_failing() -> None:
    # Truth (exact): from x = 1 ∈ B the pull gives x_k = 0.9^k, in S at tick 7 — but x = 1 is in
    # the failure region x >= 0.9, so the leaf fails at tick 0: the contract's promise is broken.
    text = _pull(1, 0.5, "0.1", 0.4).replace("success S fts(", "success S failure x >= 0.9 fts(")
    fts, _ = _fts(_spec(text))
    assert fts.verdict is Verdict.REFUTED and "never failing" in fts.title
    assert fts.result.counterexample is not None and fts.result.counterexample["x"] >= 0.9


# --- the held input's range on a box of tick states ------------------------------------------------
def _half_pull(period: str) -> str:
    """Gain 1 on B = |x| ≤ 1/2, S of radius 0.1, ε = 0.018 (V̇ = −2x² ≤ −0.02 outside S)."""
    text = _pull(1, 0.1, period, 0.018).replace("region B = abs(x) <= 1", "region B = abs(x) <= 1/2")
    return text.replace("from = abs(x) <= 1", "from = abs(x) <= 1/2")


@pytest.mark.parametrize("period", ["0.02", "0.05"])
def test_the_held_inputs_range_on_each_box_makes_a_small_decrease_provable(period: str) -> None:
    # Over the whole input box the drift K = sup|2u|·sup|u| = 2 leaves no δ > 0 at these periods
    # (K·h/2 ≥ 0.02 > ε); over the law's own range on B's boxes (|u| = |x| ≤ 1/2) it does. The
    # count is checked against the exact loop x ← x − h·x from every start of a fine grid of B.
    fts, _ = _fts(_spec(_half_pull(period)))
    assert fts.verdict is Verdict.PROVED, fts.result.detail
    h = float(period)
    x = np.concatenate([np.linspace(-0.5, 0.5, 2001), [-0.1 - 1e-9, 0.1 + 1e-9]])
    worst = 0
    for k in range(1, 100_000):
        outside = np.abs(x) > 0.1
        if not outside.any():
            break
        worst = k
        x = np.where(outside, x - h * x, x)
    assert worst <= fts.result.extra["ticks"]


def test_without_the_held_range_the_small_decrease_is_not_proved(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sampled_contracts._Drift, "held_box", lambda self, lo, hi: (self.u_lo, self.u_hi))
    fts, _ = _fts(_spec(_half_pull("0.05")))
    assert fts.verdict is Verdict.UNKNOWN
