"""region_checker: soundness (proved ⇒ no counterexample; counterexamples are real) and the
pendulum claims."""

from __future__ import annotations

import mpmath
import numpy as np
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from region_checker import (Domain, Verdict, covers, disjoint, equal, exp_stable, invariant, is_empty,
                            lyapunov_decrease, nonempty, subset)
from region_checker.cases import Atom, prove_nonnegative
from region_checker.evaluate import exact_truth, float_function, interval_value
from region_checker.stability import negative_definite_hull
from region_checker.vector_field import lie_derivative

x, y = sp.symbols("x y", real=True)
R = sp.Rational

# --- interval enclosures ------------------------------------------------------------------------
_leaf = st.sampled_from([x, y, sp.Integer(2), R(1, 3), sp.pi, R(-5, 2)])


def _build(draw_tree):  # helper for readability
    return draw_tree


_unary = [sp.sin, sp.cos, sp.atan, sp.Abs, sp.sign, sp.exp, lambda a: sp.atan2(sp.sin(a), sp.cos(a)),
          lambda a: sp.tan(a), lambda a: sp.sqrt(sp.Abs(a)), lambda a: sp.log(1 + sp.Abs(a))]
_binary = [lambda a, b: a + b, lambda a, b: a - b, lambda a, b: a * b, lambda a, b: a / (2 + sp.Abs(b)),
           lambda a, b: sp.Min(a, b), lambda a, b: sp.Max(a, b), lambda a, b: sp.atan2(a, b),
           lambda a, b: sp.Piecewise((a, b > 0), (b, True)), lambda a, b: a**2 - b**3]
expressions = st.recursive(
    _leaf,
    lambda inner: st.one_of(
        st.tuples(st.sampled_from(_unary), inner).map(lambda t: t[0](t[1])),
        st.tuples(st.sampled_from(_binary), inner, inner).map(lambda t: t[0](t[1], t[2])),
    ),
    max_leaves=6,
)
boxes = st.tuples(st.floats(-6, 6), st.floats(0, 4), st.floats(-6, 6), st.floats(0, 4))


def _mp(e, px, py):
    try:
        with mpmath.workdps(40):
            return sp.N(e.xreplace({x: sp.Rational(px), y: sp.Rational(py)}), 40)
    except (TypeError, ValueError):
        return sp.nan  # undefined at this point (atan2(0, 0) inside min, say)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(expressions, boxes, st.integers(0, 2**31))
def test_interval_enclosure_contains_exact_values(e, box, seed) -> None:
    # A constant subtree can be undefined (atan2(0, 0) → nan): there is no value to enclose, and
    # the evaluator refuses such an expression (UnsupportedExpression) instead of enclosing it.
    assume(not e.has(sp.nan, sp.zoo, sp.oo, -sp.oo))
    x0, wx, y0, wy = box
    lo = np.array([[x0, y0]])
    hi = np.array([[x0 + wx, y0 + wy]])
    elo, ehi = interval_value(e, (x, y), lo, hi)
    rng = np.random.default_rng(seed)
    for px, py in zip(rng.uniform(x0, x0 + wx, 6), rng.uniform(y0, y0 + wy, 6)):
        value = _mp(e, float(px), float(py))
        if value is sp.nan or not (value.is_real and value.is_finite):
            continue
        assert elo[0] <= float(value) <= ehi[0] or abs(float(value)) < 1e-300, (e, px, py, value, elo, ehi)


# --- soundness of claims ------------------------------------------------------------------------
# Constant subtrees can evaluate to nan or zoo (atan2(0, 0), tan(pi/2)): no relation exists then.
_comparable = expressions.filter(lambda e: not e.has(sp.nan, sp.zoo, sp.oo, -sp.oo))
relations = st.tuples(_comparable, st.sampled_from([sp.Lt, sp.Le, sp.Gt, sp.Ge]), st.sampled_from(
    [sp.Integer(0), R(1, 2), sp.Integer(-1), sp.Integer(3)])).map(lambda t: t[1](t[0], t[2]))
predicates = st.recursive(relations, lambda inner: st.one_of(
    st.tuples(inner, inner).map(lambda t: sp.And(*t)), st.tuples(inner, inner).map(lambda t: sp.Or(*t)),
    inner.map(sp.Not)), max_leaves=3)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(predicates, boxes)
def test_proved_empty_has_no_dense_counterexample(p, box) -> None:
    x0, wx, y0, wy = box
    D = Domain.of({x: (R(x0), R(x0 + wx)), y: (R(y0), R(y0 + wy))})
    result = is_empty(p, D, max_boxes=20_000, falsify_samples=512)
    if result.verdict is Verdict.PROVED:
        rng = np.random.default_rng(1)
        pts = np.column_stack([rng.uniform(x0, x0 + wx, 100_000), rng.uniform(y0, y0 + wy, 100_000)])
        with np.errstate(all="ignore"):
            hits = np.broadcast_to(np.asarray(float_function((x, y), p)(pts[:, 0], pts[:, 1]), bool), (len(pts),))
        for k in np.flatnonzero(hits)[:5]:
            # a float hit must be float noise at a boundary, never a real point of p
            assert exact_truth(p, (x, y), [float(pts[k, 0]), float(pts[k, 1])]) is not True, (p, pts[k])
    elif result.verdict is Verdict.REFUTED:
        point = [result.counterexample["x"], result.counterexample["y"]]
        assert exact_truth(p, (x, y), point) is True


def test_trigonometric_truths_are_proved_and_near_misses_refuted() -> None:
    t = sp.Symbol("t", real=True)
    for lo, hi in [(-1, 1), (-1000, 1000), (3, 3.5), (R(1, 10**6), R(2, 10**6))]:
        D = Domain.of({t: (R(lo), R(hi))})
        assert subset(sp.true, sp.sin(t) ** 2 + sp.cos(t) ** 2 <= 1 + R(1, 10**9), D).verdict is Verdict.PROVED
        assert subset(sp.true, sp.cos(t) <= 1, D).verdict is Verdict.PROVED
    D = Domain.of({t: (-4, 4)})
    miss = subset(sp.true, sp.sin(t) ** 2 + sp.cos(t) ** 2 <= 1 - R(1, 10**9), D)
    assert miss.verdict is Verdict.REFUTED
    assert subset(sp.true, sp.sin(t) <= R(999, 1000), D).verdict is Verdict.REFUTED
    assert subset(sp.true, sp.sin(t) <= R(1001, 1000), D).verdict is Verdict.PROVED


def test_sets_with_empty_interior_are_handled_soundly() -> None:
    t = sp.Symbol("t", real=True)
    D = Domain.of({t: (-10, 10), x: (-2, 2)})
    point = sp.And(sp.Eq(sp.cos(t), -1), sp.Eq(x, 0))
    found = nonempty(point, D)
    assert found.verdict is Verdict.PROVED
    assert exact_truth(point, (t, x), [found.witness["t"], found.witness["x"]]) is True
    assert subset(point, sp.And(sp.Abs(x) <= 1, sp.cos(t) < 0), D).verdict is Verdict.PROVED
    assert subset(point, sp.sin(t) > 0, D).verdict is Verdict.REFUTED
    assert nonempty(sp.And(sp.Eq(x, 3), sp.true), D).verdict is Verdict.REFUTED  # outside D: proved empty


def test_other_set_claims() -> None:
    D = Domain.of({x: (-2, 2), y: (-2, 2)})
    assert disjoint(x > 1, x < 0, D).verdict is Verdict.PROVED
    assert disjoint(x > 1, x < 2, D).verdict is Verdict.REFUTED
    assert covers([x >= 0, x <= R(1, 10)], D).verdict is Verdict.PROVED
    assert covers([x >= 1, x <= 0], D).verdict is Verdict.REFUTED
    assert equal(sp.And(x >= 0, x <= 1), sp.Abs(x - R(1, 2)) <= R(1, 2), D).verdict is not Verdict.REFUTED


def test_negative_definite_hull_is_exact() -> None:
    A = -np.eye(3)
    assert negative_definite_hull(A - 0.1, A + 0.1)
    assert not negative_definite_hull(A - 0.1, A + 0.6)
    assert not negative_definite_hull(np.zeros((2, 2)), np.zeros((2, 2)))


# --- the pendulum claims ----------------------------------------------------------------------------
yy, v, th, om, J = sp.symbols("y v theta omega J", real=True)
U_M = 2
Y_M = sp.pi**2 * (sp.pi + U_M)
V_O = sp.sqrt(U_M * Y_M)
WRAP = sp.atan2(sp.sin(th), sp.cos(th))
P = [[R("4.0729"), R("7.7943"), R("8.2668"), R("8.7943")], [R("7.7943"), R("23.4787"), R("24.8756"), R("27.5516")],
     [R("8.2668"), R("24.8756"), R("36.8822"), R("33.6699")], [R("8.7943"), R("27.5516"), R("33.6699"), R("35.8184")]]
XT = [yy, v, WRAP, om]
V = sum(P[i][j] * XT[i] * XT[j] for i in range(4) for j in range(4))
G = V <= 1
O = sp.Or(sp.Abs(yy) > Y_M, sp.Abs(v) > V_O)
C = J >= 30
DOMAIN5 = Domain.of({yy: (-60, 60), v: (-25, 25), th: (-sp.pi, sp.pi), om: (-10, 10), J: (0, 200)})
LQR = sp.Min(sp.Max(yy + R("4.0729") * v + R("8.7943") * WRAP + R("8.2668") * om, -U_M), U_M)


def _cart_pole(u):
    return {yy: v, v: u, th: om, om: sp.sin(th) - u * sp.cos(th)}


def test_pendulum_O_and_G_are_disjoint() -> None:
    result = disjoint(O, G, DOMAIN5)
    assert result.verdict is Verdict.PROVED


def test_pendulum_C_meets_G_with_a_witness() -> None:
    result = nonempty(sp.And(C, G), DOMAIN5)
    assert result.verdict is Verdict.PROVED
    w = result.witness
    assert exact_truth(sp.And(C, G), DOMAIN5.symbols, [w[s.name] for s in DOMAIN5.symbols]) is True


def test_pendulum_track_box_is_not_invariant() -> None:
    D = Domain.of({yy: (-Y_M, Y_M), v: (-21, 21), th: (-sp.pi, sp.pi), om: (-10, 10)})
    box = [Y_M - yy, Y_M + yy, V_O - v, V_O + v]
    result = invariant(box, _cart_pole(-U_M * sp.sign(yy)), D)
    assert result.verdict is Verdict.REFUTED
    state = result.counterexample
    assert abs(abs(state["y"]) - float(Y_M)) < 1e-6 and result.extra["outward_rate"] > 0


def _filtered_safety_law():
    # The repaired safety law: damping towards downright rest, then the braking filter.
    E = om**2 / 2 + sp.cos(th) - 1
    s = yy + v * sp.Abs(v) / (2 * U_M)
    u_nom = -R(1, 10) * yy - R(6, 10) * v + R(1, 4) * sp.sin(th) + (1 + (E + 2)) * om * sp.cos(th)
    v_eps = R(1, 100)
    u_hi = U_M * ((Y_M - s) / sp.Max(v, v_eps) - 1)
    u_lo = -U_M * ((Y_M + s) / sp.Max(-v, v_eps) - 1)
    return sp.Min(sp.Max(sp.Min(sp.Max(u_nom, u_lo), u_hi), -U_M), U_M), s


def test_braking_feasible_set_K_is_invariant_under_the_filtered_safety_law() -> None:
    u, s = _filtered_safety_law()
    K = [Y_M - yy, Y_M + yy, Y_M - s, Y_M + s]
    D = Domain.of({yy: (-60, 60), v: (-21, 21), th: (-sp.pi, sp.pi), om: (-10, 10)}, {th})
    result = invariant(K, _cart_pole(u), D)
    assert result.verdict is Verdict.PROVED, result
    # The braking constraints are established first; |y| <= y_m then follows from them.
    order = result.detail.split("order ")[1]
    assert order.index("Abs") < order.index("-y + pi**2*(2 + pi) >= 0")
    # K is inside the domain in y and v; ω enters the law and K does not bound it: stated.
    assert result.extra["assumed_bounds"] == ["omega"] and "omega stays in [-10, 10]" in result.detail


def test_K_without_the_filter_is_not_proved_invariant() -> None:
    u, s = _filtered_safety_law()
    E = om**2 / 2 + sp.cos(th) - 1
    u_nom = -R(1, 10) * yy - R(6, 10) * v + R(1, 4) * sp.sin(th) + (1 + (E + 2)) * om * sp.cos(th)
    unfiltered = sp.Min(sp.Max(u_nom, -U_M), U_M)  # the pendulum terms can push towards the wall
    K = [Y_M - yy, Y_M + yy, Y_M - s, Y_M + s]
    D = Domain.of({yy: (-60, 60), v: (-21, 21), th: (-sp.pi, sp.pi), om: (-10, 10)}, {th})
    result = invariant(K, _cart_pole(unfiltered), D, deadline=5.0)
    assert result.verdict is not Verdict.PROVED


def test_case_analysis_uses_envelopes_branches_and_atoms() -> None:
    a = sp.Symbol("a", real=True)
    box = (np.array([[-1.0, -1.0]]), np.array([[1.0, 1.0]]))
    syms = (x, y)
    # x ≥ 0 is an atom; g decreases in the Min, and Min ≤ its argument 1
    # gives g ≥ x·(1 - 1) = 0.
    g = x - x * sp.Min(1, y + R(1, 2))
    assert prove_nonnegative(g, [Atom(x)], syms, *box).all()
    assert not prove_nonnegative(g, [], syms, *box).any()  # x < 0 possible: false without the atom
    # Exactly tight: h·(1 - v/ε) ≥ 0 from the atoms h ≥ 0 and ε − v ≥ 0.
    assert prove_nonnegative(y * (1 - 10 * x), [Atom(y), Atom(R(1, 10) - x)], syms, *box).all()
    # Vacuous: y > x and x - y - a² ≥ 0 contradict (eliminating x leaves -a² > 0).
    box3 = (np.array([[-1.0, -1.0, -1.0]]), np.array([[1.0, 1.0, 1.0]]))
    assert prove_nonnegative(-sp.Integer(1), [Atom(y - x, True), Atom(x - y - a**2)], (x, y, a), *box3).all()
    assert not prove_nonnegative(-sp.Integer(1), [Atom(y - x, True), Atom(x - y + a**2)], (x, y, a), *box3).any()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(-0.3, 2), st.floats(-0.3, 2), st.floats(-2, 2), st.floats(-0.6, 0.6), st.floats(0.3, 1.5))
def test_proved_invariance_survives_simulation(d1: float, d2: float, w: float, e: float, r: float) -> None:
    # A disc under a random damped rotation with a saturated second row (invariant in roughly
    # half the draws): whenever invariance is proved, trajectories from its boundary stay inside.
    q = lambda t: R(t).limit_denominator(100)  # noqa: E731
    A = [[-q(d1), q(w) + q(e)], [-q(w), -q(d2)]]
    f = {x: A[0][0] * x + A[0][1] * y, y: sp.Min(sp.Max(A[1][0] * x + A[1][1] * y, -1), 1)}
    rr = R(r).limit_denominator(100)
    result = invariant([rr**2 - x**2 - y**2], f, Domain.of({x: (-2, 2), y: (-2, 2)}), deadline=3.0)
    if result.verdict is not Verdict.PROVED:
        return
    fx, fy = (sp.lambdify((x, y), f[c], "numpy") for c in (x, y))

    def F(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.array([np.broadcast_to(fx(a, b), a.shape), np.broadcast_to(fy(a, b), a.shape)])

    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    X = np.column_stack([float(rr) * np.cos(angles), float(rr) * np.sin(angles)]) * (1 - 1e-9)
    dt = 1e-3
    for _ in range(2000):
        k1 = np.array(F(*X.T)).T
        k2 = np.array(F(*(X + dt / 2 * k1).T)).T
        k3 = np.array(F(*(X + dt / 2 * k2).T)).T
        k4 = np.array(F(*(X + dt * k3).T)).T
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.all(np.hypot(X[:, 0], X[:, 1]) <= float(rr) * (1 + 1e-6))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(-0.2, 2), st.floats(-0.2, 2), st.floats(-2, 2), st.floats(0.2, 3), st.floats(0.01, 0.8))
def test_proved_lyapunov_decrease_holds_on_dense_samples(d1: float, d2: float, w: float, k: float,
                                                          eps: float) -> None:
    # A damped rotation whose second row passes through sin and a saturation: every proof of
    # V̇ ≤ -εV on {V ≤ 1} must survive 20 000 samples of the disc.
    q = lambda t: R(t).limit_denominator(50)  # noqa: E731
    z = q(w) * x - q(d2) * y
    f = {x: -q(d1) * x + q(w) * y, y: sp.Min(sp.Max(z, -q(k)), q(k)) - sp.sin(x) / 4}
    V2 = x**2 + y**2
    result = lyapunov_decrease(V2, f, 1, q(eps), Domain.of({x: (-2, 2), y: (-2, 2)}), {x: 0, y: 0},
                               max_boxes=2000)
    if result.verdict is not Verdict.PROVED:
        return
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (20_000, 2))
    X = X[(X**2).sum(axis=1) <= 1]
    g = sp.lambdify((x, y), lie_derivative(V2, f) + q(eps) * V2, "numpy")
    assert np.all(g(X[:, 0], X[:, 1]) <= 1e-12)


def test_upright_exponentially_stable_under_lqr() -> None:
    result = exp_stable(_cart_pole(LQR), {yy: 0, v: 0, th: 0, om: 0})
    assert result.verdict is Verdict.PROVED
    assert max(re for re, _ in result.extra["eigenvalues"]) < -0.4


def test_downright_not_exponentially_stable_under_paper_pd_law() -> None:
    u = -yy - 2 * v
    result = exp_stable(_cart_pole(u), {yy: 0, v: 0, th: sp.pi, om: 0})
    assert result.verdict is Verdict.REFUTED
    assert min(abs(re) for re, _ in result.extra["eigenvalues"]) < 1e-9  # eigenvalues on the imaginary axis


def test_downright_exponentially_stable_under_damping_safety_law() -> None:
    E = om**2 / 2 + sp.cos(th) - 1
    u = sp.Min(sp.Max(-R(1, 10) * yy - R(6, 10) * v + R(1, 4) * sp.sin(th) + (1 + (E + 2)) * om * sp.cos(th), -2), 2)
    result = exp_stable(_cart_pole(u), {yy: 0, v: 0, th: sp.pi, om: 0})
    assert result.verdict is Verdict.PROVED


def test_lyapunov_decrease_on_G_under_saturated_lqr_is_proved() -> None:
    # V̇ ≤ -0.15 V on G = {V ≤ 1} (the slowest decay is about 0.169): a sector certificate with
    # θ-slices and an S-procedure, each vertex checked by exact LDLᵀ.
    D = Domain.of({yy: (-60, 60), v: (-21, 21), th: (-sp.pi, sp.pi), om: (-10, 10)}, {th})
    result = lyapunov_decrease(V, _cart_pole(LQR), 1, R(15, 100), D, {yy: 0, v: 0, th: 0, om: 0})
    assert result.verdict is Verdict.PROVED, result
    assert "quadratic certificate" in result.method
    # Dense samples of G agree (a proof that sampling could contradict would be a bug).
    rng = np.random.default_rng(0)
    X = rng.uniform([-0.85, -0.82, -0.47, -0.82], [0.85, 0.82, 0.47, 0.82], (200_000, 4))
    g = sp.lambdify((yy, v, th, om), lie_derivative(V, _cart_pole(LQR)) + R(15, 100) * V, "numpy")
    Vf = sp.lambdify((yy, v, th, om), V, "numpy")
    inside = Vf(*X.T) <= 1
    assert inside.sum() > 1000 and np.all(g(*X[inside].T) <= 1e-12)


def test_sector_certificate_declines_when_other_windings_are_in_the_domain() -> None:
    # With θ ∈ [-10, 10], {V <= 1} (V in wrap θ) also contains θ near ±2π, where sin θ/θ is not
    # in the sector of the box around 0: the certificate must not apply.
    D = Domain.of({yy: (-60, 60), v: (-21, 21), th: (-10, 10), om: (-10, 10)})
    result = lyapunov_decrease(V, _cart_pole(LQR), 1, R(15, 100), D, {yy: 0, v: 0, th: 0, om: 0}, max_boxes=2000)
    assert "quadratic certificate" not in result.method


def test_lyapunov_claim_is_never_falsely_decided() -> None:
    # Beyond what the loop achieves (decay 0.5), the certificate fails and the branch-and-bound
    # finds a verified state where V̇ > -0.5 V.
    D = Domain.of({yy: (R("-0.85"), R("0.85")), v: (R("-0.82"), R("0.82")), th: (R("-0.47"), R("0.47")),
                   om: (R("-0.82"), R("0.82"))})
    wrong = lyapunov_decrease(V, _cart_pole(LQR), 1, R(1, 2), D, {yy: 0, v: 0, th: 0, om: 0}, max_boxes=20_000)
    assert wrong.verdict is Verdict.REFUTED  # decay rate 0.5 is more than the loop achieves
    assert lyapunov_decrease(V, _cart_pole(LQR), 1, R(17, 100), D, {yy: 0, v: 0, th: 0, om: 0},
                             max_boxes=20_000).verdict is not Verdict.PROVED  # 0.17 > 0.169: not provable


def test_lyapunov_decrease_proved_on_a_linear_system() -> None:
    f = {x: -x + y / 2, y: -y}
    D = Domain.of({x: (-1, 1), y: (-1, 1)})
    result = lyapunov_decrease(x**2 + y**2, f, 1, R(1, 2), D, {x: 0, y: 0})
    assert result.verdict is Verdict.PROVED
    assert lyapunov_decrease(x**2 + y**2, f, 1, 3, D, {x: 0, y: 0}).verdict is Verdict.REFUTED


def test_barrier_invariance_proved() -> None:
    f = {x: -x, y: x - y}
    D = Domain.of({x: (-2, 2), y: (-2, 2)})
    result = invariant([1 - x**2 - y**2], f, D)
    assert result.verdict is Verdict.PROVED
    assert result.extra["assumed_bounds"] == [] and "holds for all time" in result.detail


def test_exp_stable_over_a_parameter_range_is_sound() -> None:
    p = sp.Symbol("p", real=True)
    # Stable at every p in [0.5, 2]: the Hurwitz minor p is proved positive over the range.
    assert exp_stable({x: -p * x}, {x: 0}, parameters={p: (0.5, 2.0)}).verdict is Verdict.PROVED
    # Not at p <= 0: refuted with the parameter value, never proved from the ends of the range.
    result = exp_stable({x: -p * x}, {x: 0}, parameters={p: (-1.0, 1.0)})
    assert result.verdict is Verdict.REFUTED and float(result.counterexample["p"]) <= 0
    assert exp_stable({x: -x - p * 0}, {x: 0}, parameters={p: (-1.0, 1.0)}).verdict is Verdict.PROVED


# --- the propositional skeleton: truth table against sympy's DPLL ---------------------------------
_letters = sp.symbols("p0:6")
_formulas = st.recursive(st.sampled_from([*_letters, sp.true, sp.false]), lambda inner: st.one_of(
    inner.map(sp.Not), st.lists(inner, min_size=2, max_size=4).map(lambda a: sp.And(*a)),
    st.lists(inner, min_size=2, max_size=4).map(lambda a: sp.Or(*a))), max_leaves=14)


@settings(max_examples=300, deadline=None)
@given(_formulas)
def test_the_skeleton_truth_table_agrees_with_sympys_dpll(formula) -> None:
    from sympy.logic.inference import satisfiable

    from region_checker.propositional import truth_table

    letters = sorted(formula.atoms(sp.Symbol), key=sp.default_sort_key)
    value = truth_table(formula, letters)
    assert value is not None
    assert bool(value.any()) == (satisfiable(formula) is not False)


def test_the_skeleton_decides_complementary_relations_and_stays_sound_past_its_letter_count() -> None:
    from region_checker.propositional import TRUTH_TABLE_LETTERS, propositionally_unsatisfiable

    # x < 1/3 and x >= 1/3 are one letter and its negation (a non-dyadic bound): A ∧ (¬A ∨ B) ∧ (¬A ∨ ¬B)
    # is empty at every point (sympy does not simplify it away by itself).
    a, b = x < R(1, 3), y < -1
    assert propositionally_unsatisfiable(sp.And(a, sp.Or(x >= R(1, 3), b), sp.Or(x >= R(1, 3), y >= -1)))
    # With 1/7 in place of one 1/3 the letters differ: satisfiable (x = 1/5, y = -2), never called empty.
    assert not propositionally_unsatisfiable(sp.And(a, sp.Or(x >= R(1, 3), b), sp.Or(x >= R(1, 7), y >= -1)))
    # More relations than the truth table takes: sympy's DPLL on a small skeleton, the same answers.
    many = [x * y > k for k in range(TRUTH_TABLE_LETTERS + 2)]
    last = many[-1]
    assert propositionally_unsatisfiable(sp.And(*many[:-1], sp.Or(last, a), sp.Or(sp.Not(last), a), sp.Not(a)))
    assert not propositionally_unsatisfiable(sp.And(*many[:-1], sp.Or(last, a), sp.Or(sp.Not(last), a)))
    # A partial function (sqrt of a negative is undefined) keeps it out entirely, whatever the logic.
    # (The same unsatisfiable shape as above; the search must not even be tried on it.)
    partial = sp.And(sp.sqrt(x) < 1, sp.Or(sp.sqrt(x) >= 1, b), sp.Or(sp.sqrt(x) >= 1, y >= -1))
    assert partial is not sp.false and not propositionally_unsatisfiable(partial)
