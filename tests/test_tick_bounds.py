"""The sampled rule's bounds over a box's own motion (btlang.check.tick_bounds), against truths we
establish ourselves: closed-form solutions of the plant under a held input, and our own
sample-and-hold loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from btlang.check import check
from btlang.check import tick_bounds
from btlang.lang.loader import load_text
from btlang.lang.spec import resolve
from btlang.mlp import Mlp
from region_checker import Domain, Verdict
from region_checker.scope import bounded_by_itself

# A cart x' = u·z whose gain z relaxes to 1 (z' = 1 − z, z in [1/2, 10]); a network that pushes
# u = 1 runs where it keeps m·z + 0.01 from the rail's end x = 1 (and 0.11·z + 0.01 from x = −2),
# a backup pushes back elsewhere. Under a held u the tick is solved exactly:
#     z(t) = 1 + (z₀ − 1)e^{−t},  x(t) = x₀ + u·(t + (z₀ − 1)(1 − e^{−t})),
# so one tick of 0.1 s moves x by at most 0.1 + (z₀ − 1)(1 − e^{−0.1}) = 0.00484 + 0.09516·z₀.
# With m = 0.11 that is less than the margin for every z₀ (true claim); with m = 0.06 the push
# from the core's edge leaves the rail within the tick whenever z₀ > 0.15 (false claim).
# The domain's bounds cannot prove the true one: there |ḧ| ≤ 9 (at z = 10) costs h²·9/2 = 0.045
# in every shell, more than the core's margin leaves near z = 1/2.
GAIN = """btlang 1
state x in [-2, 2]
state z in [1/2, 10]
input u in [-1, 1]
dynamics {{
  x' = u*z
  z' = 1 - z
}}
region O = x > 1
region core = 1 - x >= {m}*z + 1/100 and x + 2 >= 11/100*z + 1/100
controller back = {{ u = if x > -1/2 then -1 else 1 }}
controller pusher = mlp "push.npz" inputs [x]
period 1/10
tree sequence {{
  action recovering(back) success core
  action pushing(pusher) success false
}}
guarantees {{
  unsafe O
  from = x <= 1 and x >= -2 and z >= 1/2 and z <= 10
}}
"""
H = 0.1


def _one_tick_reach(z0: float) -> float:
    """The most a held |u| ≤ 1 moves x within one tick from gain z₀ (exact, see above): the motion
    t + (z₀ − 1)(1 − e^{−t}) rises in t (its rate 1 − (1 − z₀)e^{−t} is positive for z₀ > 0)."""
    return H + (z0 - 1) * (1 - math.exp(-H))


def _gain_spec(tmp_path: Path, m: float, backup: str = "if x > -1/2 then -1 else 1"):  # type: ignore[no-untyped-def]
    # A network whose output is 1 (tanh(20) in float64) everywhere: no weight reads the input.
    Mlp((np.zeros((1, 4)), np.zeros((4, 1))), (np.zeros(4), np.array([20.0])), np.zeros(1), np.ones(1)).save(
        tmp_path / "push.npz")
    path = tmp_path / "gain.bt"
    text = GAIN.format(m=m).replace("if x > -1/2 then -1 else 1", backup)
    path.write_text(text)
    return resolve(load_text(text, str(path), "bt", path))


def _tree_safety(spec):  # type: ignore[no-untyped-def]
    return next(c for c in check(spec, samples=10).checks if c.key == "tree-safety").result


def test_a_network_near_the_edge_is_proved_by_its_boxes_own_motion(tmp_path: Path) -> None:
    spec = _gain_spec(tmp_path, 0.11)
    assert spec.controllers["pusher"].mlp(np.linspace(-2, 2, 9)[:, None]).ravel().tolist() == [1.0] * 9
    # The truth, exact: from the core's edge the push never reaches x = 1 within a tick.
    z = np.linspace(0.5, 10, 2001)
    assert (np.array([_one_tick_reach(v) for v in z]) < 0.11 * z + 0.01).all()
    result = _tree_safety(spec)
    assert result.verdict is Verdict.PROVED and result.passes, result.evidence()


def test_without_the_boxes_own_motion_the_same_tree_is_not_proved(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(tick_bounds.TickBounds, "local", lambda *args: None)
    result = _tree_safety(_gain_spec(tmp_path, 0.11))
    assert result.verdict is not Verdict.PROVED


def test_a_network_closer_than_its_motion_is_refuted_with_a_real_exit(tmp_path: Path) -> None:
    result = _tree_safety(_gain_spec(tmp_path, 0.06))
    assert result.verdict is Verdict.REFUTED, result.evidence()
    ce = result.counterexample
    x0, z0 = ce["x"], ce["z"]
    # The start is in the core (the network runs there) and the exact solution crosses x = 1.
    assert 1 - x0 >= 0.06 * z0 + 0.01 - 1e-12
    assert x0 + _one_tick_reach(z0) > 1


def test_without_the_last_slice_of_inputs_the_pushing_network_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    real = tick_bounds._pieces
    monkeypatch.setattr(tick_bounds, "_pieces", lambda lo, hi: real(lo, hi)[:-1])
    monkeypatch.setattr("btlang.check.sampled_safety.SampledTreeSafety._refute", lambda *args: None)
    result = _tree_safety(_gain_spec(tmp_path, 0.06))
    assert result.verdict is Verdict.PROVED


def test_without_the_held_inputs_own_range_the_pushing_backup_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    """The inputs a tick can hold are the leaf's own law over the box: with another input in its
    place (the push back, u = −1), a backup that pushes out would read as safe."""
    spec = _gain_spec(tmp_path, 0.11, backup="1")
    # The truth: at x = 1 the backup's u = 1 leaves the rail at once (x' = z ≥ 1/2).
    assert spec.controllers["back"] is not None
    assert _tree_safety(spec).verdict is Verdict.REFUTED
    real = tick_bounds.LocalTickBounds._decide

    def other_input(self, lo, hi):  # type: ignore[no-untyped-def]
        self.held = [sp.Integer(-1)] if self.held else self.held
        return real(self, lo, hi)

    monkeypatch.setattr(tick_bounds.LocalTickBounds, "_decide", other_input)
    monkeypatch.setattr("btlang.check.sampled_safety.SampledTreeSafety._refute", lambda *args: None)
    assert _tree_safety(spec).verdict is Verdict.PROVED


# --- the scope: linear conjuncts that bound a coordinate -------------------------------------------
V, G = sp.symbols("v g")
BOX = Domain((V, G), (sp.Integer(-5), sp.Integer(-5)), (sp.Rational(73, 2), sp.Integer(2)))


@pytest.mark.parametrize("A, outside", [
    (sp.And(G >= -5, G <= 2, V + G >= -3, V + G / 2 <= 34), None),           # v in [−5, 36.5] exactly
    (sp.And(G >= -5, G <= 2, V + G > -3, V - G / 2 <= 33), None),            # strict, a negative coefficient
    (sp.And(G >= -5, G <= 2, -V - G <= 3, 2 * V + G <= 68), None),           # the same bounds, written otherwise
    (sp.And(G >= -5, G <= 2, V + G >= -3, V + G / 2 <= 34, V * G <= 0), None),  # a non-linear conjunct: ignored
    (sp.And(G >= -5, G <= 2, V + G >= -3, V + G / 2 <= 35), {V: sp.Rational(75, 2), G: -5}),
    (sp.And(G >= -5, V + G >= -3, V + G / 2 <= 34), {V: -6, G: 3}),          # g unbounded above
    (sp.And(G >= -5, G <= 2, V + G >= -3, V + G / 2 <= sp.Rational(340001, 10000)),
     {V: sp.Rational(365001, 10000), G: -5}),
])
def test_linear_conjuncts_bound_a_coordinate_exactly(A, outside) -> None:
    """A bound is claimed exactly when it holds: where none is, a point of A with v outside the
    domain's [−5, 36.5] (checked exactly); where one is, v's least and largest values over the
    linear conjuncts (a linear program) lie inside."""
    from scipy.optimize import linprog

    claimed = bounded_by_itself(A, V, BOX)
    if outside is not None:
        assert not claimed
        assert A.subs(outside) == sp.true and not (-5 <= outside[V] <= sp.Rational(73, 2))
        return
    assert claimed
    rows = []
    for atom in sp.And.make_args(A):
        g = sp.expand((atom.rhs - atom.lhs) if isinstance(atom, sp.LessThan | sp.StrictLessThan)
                      else (atom.lhs - atom.rhs))          # the atom is g ≥ 0 (or > 0)
        if sp.Poly(g, V, G).total_degree() == 1:
            rows.append((-float(g.coeff(V)), -float(g.coeff(G)), float(g.subs({V: 0, G: 0}))))  # −∇g·x ≤ g(0)
    A_ub, b_ub = [r[:2] for r in rows], [r[2] for r in rows]
    for sense in (1, -1):
        lp = linprog([sense, 0], A_ub=A_ub, b_ub=b_ub, bounds=[(None, None), (None, None)])
        assert lp.status == 0 and -5 - 1e-9 <= lp.x[0] <= 36.5 + 1e-9


# A gain that rises within the tick: z' = 2(10 − z), so z(t) = 10 + (z₀ − 10)e^{−2t} and a held
# push u = 1 moves x by ∫₀^h z = h·10 + (z₀ − 10)(1 − e^{−2h})/2 = 0.0937 + 0.0906·z₀ in a tick
# of 0.1 s — more than h·z₀, what the gain at the tick alone would allow. The network keeps
# 0.1·z + c from the wall: c = 0.12 is enough (true), c = 0.05 is not where z₀ < 4.8 (false).
RISING = GAIN.replace("state z in [1/2, 10]", "state z in [0, 11]").replace("z' = 1 - z", "z' = 2*(10 - z)") \
    .replace("z >= 1/2 and z <= 10", "z >= 0 and z <= 11") \
    .replace("region core = 1 - x >= {m}*z + 1/100 and x + 2 >= 11/100*z + 1/100",
             "region core = 1 - x >= z/10 + {m} and x + 2 >= z/10 + 1/5")


def _rising_reach(z0: float) -> float:
    return H * 10 + (z0 - 10) * (1 - math.exp(-2 * H)) / 2


def _rising_spec(tmp_path: Path, c: float):  # type: ignore[no-untyped-def]
    _gain_spec(tmp_path, 0.11)   # writes the pushing network
    path = tmp_path / "rising.bt"
    text = RISING.format(m=c)
    path.write_text(text)
    return resolve(load_text(text, str(path), "bt", path))


@pytest.mark.parametrize("c, safe", [(0.12, True), (0.05, False)])
def test_the_motion_within_the_tick_counts_not_only_the_state_at_it(tmp_path: Path, c: float, safe: bool) -> None:
    z = np.linspace(0, 11, 2201)
    reach = np.array([_rising_reach(v) for v in z])
    assert (reach < z / 10 + c).all() == safe     # the truth, from the closed form
    assert (reach[z < 10] > H * z[z < 10]).all()  # below 10, more than the gain at the tick allows
    result = _tree_safety(_rising_spec(tmp_path, c))
    if safe:
        assert result.verdict is Verdict.PROVED, result.evidence()
    else:
        assert result.verdict is Verdict.REFUTED, result.evidence()
        ce = result.counterexample
        assert 1 - ce["x"] >= ce["z"] / 10 + c - 1e-12 and ce["x"] + _rising_reach(ce["z"]) > 1


def test_without_the_boxes_own_enclosure_the_rising_push_would_be_proved(tmp_path: Path, monkeypatch) -> None:
    """With each box of tick states taken as its own enclosure (no motion within the tick), the
    false claim above passes."""
    monkeypatch.setattr(tick_bounds, "apriori_boxes",
                        lambda states, dynamics, inputs, lo, hi, *rest: (lo, hi, np.ones(len(lo), bool)))
    monkeypatch.setattr("btlang.check.sampled_safety.SampledTreeSafety._refute", lambda *args: None)
    assert _tree_safety(_rising_spec(tmp_path, 0.05)).verdict is Verdict.PROVED
