"""The published ARCH-COMP networks in trees that keep them safe for all time (specs/arch_comp)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

ort = pytest.importorskip("onnxruntime")

from btlang.check import check  # noqa: E402
from btlang.lang.spec import load_spec  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.sim.simulate import Simulator  # noqa: E402

ARCH = Path(__file__).resolve().parent.parent / "specs" / "arch_comp"
P = np.array([[1.125, 0.125], [0.125, 0.15625]])  # V = xᵀPx of the spec


def _V(x: np.ndarray) -> np.ndarray:
    return np.einsum("...i,ij,...j->...", x, P, x)


def test_the_single_pendulum_tree_is_proved_safe_for_the_loop_that_ticks() -> None:
    report = check(load_spec(ARCH / "single_pendulum.bt"), samples=20)
    safety = next(c for c in report.checks if c.key == "tree-safety")
    assert safety.reading == "sampled" and safety.result.passes, safety.result.evidence()
    assert report.holds and report.exit_code == 0


def test_our_own_sample_and_hold_loop_with_onnxruntime_never_leaves_the_safe_set() -> None:
    """The truth the proof claims, from the hardest starts (near the edge V = 8), by our own loop:
    onnxruntime computes the network's torque, the tree's rule picks the leaf at each tick, the
    input is held, solve_ivp integrates between ticks."""
    session = ort.InferenceSession(str(ARCH / "single_pendulum_controller.onnx"), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(4)
    angles = rng.uniform(0, 2 * np.pi, 24)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    starts = [d * np.sqrt(7.95 / _V(d)) for d in directions]  # on V = 7.95
    worst = 0.0
    for x in starts:
        for _ in range(60):  # 3 s: every start is back in the network's core well before
            if _V(x) > 3:
                u = -(2 * np.sin(x[0]) + 4 * x[0] + 4 * x[1]) / 8
            else:
                u = float(session.run(None, {"sequential_2_input": x[None, :].astype(np.float32)})[0][0, 0])
            u = float(np.clip(u, -4, 4))
            sol = solve_ivp(lambda _t, y: [y[1], 2 * np.sin(y[0]) + 8 * u], (0, 0.05), x, rtol=1e-10, atol=1e-12,
                            dense_output=True)
            worst = max(worst, float(_V(sol.sol(np.linspace(0, 0.05, 26)).T).max()))
            x = sol.y[:, -1]
    assert worst <= 8


def test_the_network_does_the_work() -> None:
    """From the competition's box the network runs all the time; from anywhere in the safe set,
    nearly all of it."""
    sim = Simulator(compile_tree(load_spec(ARCH / "single_pendulum.bt")))
    rng = np.random.default_rng(2)
    box = np.column_stack([rng.uniform(1.0, 1.2, 200), rng.uniform(0.0, 0.2, 200)])
    run = sim.run(box, 5.0, 0.01)
    assert run.leaf_time["recovering"].max() == 0 and not run.entered_unsafe.any()
    X = rng.uniform([-3, -8], [3, 8], size=(4000, 2))
    X = X[_V(X) < 7.9][:500]
    run = sim.run(X, 10.0, 0.01)
    assert not run.entered_unsafe.any()
    assert run.leaf_time["learned"].sum() > 0.95 * 10.0 * len(X)


# --- spacecraft docking --------------------------------------------------------------------------
N_ORBIT, MASS = 0.001027, 12.0
A_LIM, D_LIM, B_LIM = 0.1375, 4900.0, 4 * 0.001027 * 70
KP, KD, X_BRAKE = 5e-5, 0.08, 200.0
C_BRAKE = (KD - np.sqrt(KD**2 - 4 * KP)) / (2 * KP)


def _limit(q: np.ndarray) -> np.ndarray:
    return A_LIM + B_LIM - B_LIM * D_LIM / (D_LIM + q**2)


def _in_B0(S: np.ndarray, slack: float = 0.0) -> np.ndarray:
    x, y, vx, vy = S[..., 0], S[..., 1], S[..., 2], S[..., 3]
    return ((np.abs(vx) <= _limit(x) + slack) & (np.abs(vy) <= _limit(y) + slack)
            & (np.abs(x + C_BRAKE * vx) <= X_BRAKE + slack) & (np.abs(y + C_BRAKE * vy) <= X_BRAKE + slack))


def _speed_limit_broken(S: np.ndarray) -> np.ndarray:
    return np.hypot(S[..., 2], S[..., 3]) > 0.2 + 2 * N_ORBIT * np.hypot(S[..., 0], S[..., 1])


def _assert_proved_for_the_sampled_loop(name: str) -> None:
    """Tree safety of specs/arch_comp/``name`` proved for the loop that ticks, from a B₀ that is
    proved to lie in Oᶜ, and every guarantee holding."""
    report = check(load_spec(ARCH / name), samples=10)
    by_key = {c.key: c for c in report.checks}
    assert by_key["tree-safety"].reading == "sampled" and by_key["tree-safety"].result.passes
    assert by_key["B0⊂Oc"].result.passes
    assert report.holds and report.exit_code == 0


def test_the_docking_tree_is_proved_safe_for_the_loop_that_ticks_every_second() -> None:
    _assert_proved_for_the_sampled_loop("docking.bt")


def test_docking_B0_holds_the_competitions_box_and_is_over_a_hundred_times_larger() -> None:
    # The limit l grows with |q|, and |x + c·vx| is largest at the far corner: the box's worst
    # states are x = y = 70 with |v| = 0.28, and x = y = 106 with v = 0.28.
    assert _limit(np.array(70.0)) >= 0.28 and 106 + C_BRAKE * 0.28 <= X_BRAKE
    rng = np.random.default_rng(1)
    box = rng.uniform([70, 70, -0.28, -0.28], [106, 106, 0.28, 0.28], (100_000, 4))
    assert _in_B0(box).all()
    lo, hi = np.array([-230, -230, -0.7, -0.7]), np.array([230, 230, 0.7, 0.7])
    P = rng.uniform(lo, hi, (1_000_000, 4))
    volume = _in_B0(P).mean() * np.prod(hi - lo)
    assert volume >= 100 * (36 * 36 * 0.56 * 0.56)
    assert not _speed_limit_broken(P[_in_B0(P)]).any()


def _hold_exactly(h: float, substeps: int):  # type: ignore[no-untyped-def]
    """The Clohessy–Wiltshire plant under a held thrust, solved exactly: x(t) = e^{At}x + Γ(t)u,
    at `substeps` times within the tick (matrix exponential of the augmented system)."""
    from scipy.linalg import expm

    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [3 * N_ORBIT**2, 0, 0, 2 * N_ORBIT], [0, 0, -2 * N_ORBIT, 0]])
    B = np.array([[0, 0], [0, 0], [1 / MASS, 0], [0, 1 / MASS]])
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4:] = A, B
    maps = [expm(aug * h * (k + 1) / substeps)[:4] for k in range(substeps)]  # [e^{At} | Γ(t)]
    return lambda S, U: np.stack([S @ m[:, :4].T + U @ m[:, 4:].T for m in maps])


def test_our_own_exact_sample_and_hold_loop_with_onnxruntime_never_leaves_B0() -> None:
    """The truth the proof claims, from B₀'s edges (each velocity at its limit, braking points
    at ±X), by our own loop: onnxruntime computes the network's thrust, the tree's rule picks the
    leaf at each tick, the thrust is held for the second, and the plant is solved exactly."""
    session = ort.InferenceSession(str(ARCH / "docking_controller.onnx"), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(5)
    P = rng.uniform([-230, -230, -0.7, -0.7], [230, 230, 0.7, 0.7], (400_000, 4))
    edge = P[_in_B0(P) & ~_in_B0(P, -0.01)][:300]  # within 0.01 of B₀'s boundary
    S = edge.copy()
    step = _hold_exactly(1.0, 10)
    network_ticks = 0
    for _ in range(300):
        x, y, vx, vy = S.T
        core = ((np.abs(vx) <= _limit(x) - 0.1) & (np.abs(vy) <= _limit(y) - 0.1)
                & (np.abs(x + C_BRAKE * vx) <= X_BRAKE - 6) & (np.abs(y + C_BRAKE * vy) <= X_BRAKE - 6))
        backup = MASS * np.column_stack([-KP * x - KD * vx - 2 * N_ORBIT * vy - 3 * N_ORBIT**2 * x,
                                         -KP * y - KD * vy + 2 * N_ORBIT * vx])
        learned = session.run(None, {"input_1": S.astype(np.float32)})[0].astype(float)
        U = np.clip(np.where(core[:, None], learned, backup), -1, 1)
        network_ticks += int(core.sum())
        within = step(S, U)
        assert _in_B0(within, 1e-9).all() and not _speed_limit_broken(within).any()
        S = within[-1]
    assert network_ticks > 0.1 * 300 * len(edge)  # from the edges the backup brakes first


# --- adaptive cruise control ---------------------------------------------------------------------
MU = 1e-4


def _acc_parts(S: np.ndarray) -> dict[str, np.ndarray]:
    """acc.bt's quantities, written out again here: S = (p, v_l, γ_l, y, γ_e) along the last axis."""
    p, vl, gl, y, ge = (S[..., k] for k in range(5))
    ve = y + vl - (ge - gl) / 2
    Qg = (y + np.sqrt(y**2 + 1)) ** 2 / (8 * 3.5)
    sF = 7 - y
    QF = (sF + np.sqrt(sF**2 + 1)) ** 2 / (8 * 1.8)
    return {"p": p, "vl": vl, "gl": gl, "y": y, "ge": ge, "ve": ve, "w": ve + ge / 2, "D": p + 10 + 1.4 * ve,
            "hG": p - 0.7 * (ge + 9) - Qg, "hF": 1480 - (p - 0.45 * ge - 0.25 * gl) - QF}


def _acc_in(S: np.ndarray, hG: float, hF: float, w: tuple[float, float], ge: tuple[float, float], gl_hi: float,
            lead: tuple[float, float], y: float, slack: float = 0.0) -> np.ndarray:
    q = _acc_parts(S)
    return ((q["hG"] >= hG - slack) & (q["hF"] >= hF - slack) & (q["w"] >= w[0] - slack) & (q["w"] <= w[1] + slack)
            & (q["ge"] >= ge[0] - slack) & (q["ge"] <= ge[1] + slack) & (q["gl"] >= -5 - slack)
            & (q["gl"] <= gl_hi + slack) & (q["vl"] + q["gl"] >= lead[0] - slack)
            & (q["vl"] + q["gl"] / 2 <= lead[1] + slack) & (np.abs(q["y"]) <= y + slack))


def _acc_B0(S: np.ndarray, slack: float = 0.0) -> np.ndarray:
    return _acc_in(S, 0, 0, (-14, 49), (-6.5, 5), 2, (-3, 34), 15, slack)


def _acc_core(S: np.ndarray) -> np.ndarray:
    return _acc_in(S, 10, 15, (-13, 48), (-4.5, 5), 0.6, (-0.6, 33.5), 14)


def _acc_backup(S: np.ndarray) -> np.ndarray:
    q = _acc_parts(S)

    def clip(v: np.ndarray) -> np.ndarray:
        return np.clip(-6 + 9 * v, -6, 3)

    return np.maximum(np.minimum.reduce([np.maximum(clip(q["hG"] - 100), clip(-12 - q["w"])), clip(47 - q["w"]),
                                         clip(14 - q["y"])]), clip(-13 - q["y"]))


def _acc_rhs(S: np.ndarray, a: np.ndarray) -> np.ndarray:
    q = _acc_parts(S)
    brake = q["vl"] / np.sqrt(q["vl"] ** 2 + 16)
    return np.stack([q["vl"] - q["ve"] - 1.4 * q["ge"], q["gl"], -2 * q["gl"] - 4 * brake - MU * q["vl"] ** 2,
                     a + 2 * brake + MU * (q["vl"] ** 2 - q["ve"] ** 2) / 2, -2 * q["ge"] + 2 * a - MU * q["ve"] ** 2],
                    axis=-1)


def _acc_box(rng: np.random.Generator, n: int) -> np.ndarray:
    D, vl, ve = rng.uniform(79, 100, n), rng.uniform(32, 32.2, n), rng.uniform(30, 30.2, n)
    return np.column_stack([D - 10 - 1.4 * ve, vl, np.zeros(n), ve - vl, np.zeros(n)])


def _acc_loop(S: np.ndarray, ticks: int, tree: bool) -> tuple[bool, float, float]:
    """Our own sample-and-hold loop: the ONNX reference evaluator computes the network's command
    from the file, the tree's rule picks the leaf at each tick, the command is held for 0.1 s and
    solve_ivp integrates all starts at once. Returns whether every start stayed in B₀ and the least
    gap margin p (both at 11 points of every tick), and the network's share of the ticks."""
    import onnx
    from onnx.reference import ReferenceEvaluator

    model = onnx.load(str(ARCH / "acc_controller_5_20.onnx"))
    reference = ReferenceEvaluator(model)
    constants = {t.name for t in model.graph.initializer}
    name = next(i.name for i in model.graph.input if i.name not in constants)
    n = len(S)
    stayed, least_p, network_ticks = True, np.inf, 0
    for _ in range(ticks):
        q = _acc_parts(S)
        features = np.column_stack([np.full(n, 30.0), np.full(n, 1.4), q["ve"], q["D"], q["vl"] - q["ve"]])
        learned = np.array([reference.run(None, {name: f.reshape(1, 1, 1, 5).astype(np.float32)})[0].item()
                            for f in features])
        core = _acc_core(S) if tree else np.ones(n, bool)
        a = np.clip(np.where(core, learned, _acc_backup(S)), -6, 3)
        network_ticks += int(core.sum())
        sol = solve_ivp(lambda _t, z: _acc_rhs(z.reshape(n, 5), a).ravel(), (0, 0.1), S.ravel(), rtol=1e-10,
                        atol=1e-10, dense_output=True)
        within = sol.sol(np.linspace(0, 0.1, 11)).T.reshape(11, n, 5)
        stayed &= bool(_acc_B0(within).all())
        least_p = min(least_p, float(within[..., 0].min()))
        S = within[-1]
    return stayed, least_p, network_ticks / (ticks * n)


def test_acc_B0_holds_the_competitions_box_implies_the_property_and_is_far_larger() -> None:
    rng = np.random.default_rng(3)
    box = _acc_box(rng, 100_000)
    assert _acc_B0(box).all() and _acc_core(box).all()   # the network runs from every start of the box
    # B₀ ⊆ Oᶜ exactly: hG ≥ 0 and γ_e ≥ −6.5 give p ≥ 0.7·2.5 + Q ≥ 1.75.
    lo, hi = np.array([-1, -5, -5, -15, -6.5]), np.array([1530, 36.5, 2, 15, 5])
    P = rng.uniform(lo, hi, (2_000_000, 5))
    inside = _acc_B0(P)
    assert (P[inside, 0] >= 1.75).all()
    # The volume in the states the box does not fix (γ_l = γ_e = 0): (D_rel, v_l, v_e) ↦ (p, v_l, y)
    # has Jacobian determinant 1, so the box's volume there is 21·0.2·0.2.
    P[:, 2] = P[:, 4] = 0
    volume = _acc_B0(P).mean() * np.prod((hi - lo)[[0, 1, 3]])
    assert volume >= 100 * 21 * 0.2 * 0.2


def test_our_own_sample_and_hold_acc_loop_stays_in_B0_and_the_network_alone_does_not() -> None:
    """The truth the proof claims, from starts near B₀'s boundary and from the competition's box;
    and from the box, the network alone drives into the stopped lead (p < 0)."""
    rng = np.random.default_rng(8)
    P = rng.uniform([-1, -5, -5, -15, -6.5], [1530, 36.5, 2, 15, 5], (2_000_000, 5))
    edge = P[_acc_B0(P) & ~_acc_B0(P, -0.3)][:24]   # within 0.3 of some constraint's boundary
    starts = np.concatenate([edge, _acc_box(rng, 8)])
    stayed, least_p, share = _acc_loop(starts, 150, tree=True)
    assert stayed and least_p > 0 and share > 0.3
    _, alone_p, _ = _acc_loop(_acc_box(rng, 4), 150, tree=False)
    assert alone_p < 0


@pytest.mark.slow
def test_the_acc_tree_is_proved_safe_for_the_loop_that_ticks_every_tenth_of_a_second() -> None:
    _assert_proved_for_the_sampled_loop("acc.bt")


# --- attitude control ----------------------------------------------------------------------------
ATT_D = np.array([-0.2, -0.98, 0.018])           # the cone's axis and two directions across it (attitude.bt)
ATT_A = np.array([-0.98, 0.2, 0.0])
ATT_B = np.array([-0.004, -0.017, -1.0])
ATT_W = np.array([0.5, 0.7, 0.8])                 # B₀'s faces
ATT_CORE_W = np.array([0.4, 0.59, 0.64])
ATT_NETWORK_U = np.array([3.0, 0.8, 0.8])          # the network's torques: its output map clips two
ATT_U = np.array([3.0, 2.5, 1.5])
ATT_BOX_LO = np.array([-0.45, -0.55, 0.65, -0.75, 0.85, -0.65])   # the competition's box: width 0.01
UNSAFE_LO = np.array([-0.2, -0.5, 0.0, -0.7, 0.7, -0.4])
UNSAFE_HI = np.array([0.0, -0.4, 0.2, -0.6, 0.8, -0.2])


def _attitude_rhs(S: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The competition's attitude dynamics for rows of states S under rows of torques U (one row
    each: a state and its torque)."""
    w1, w2, w3, p1, p2, p3 = np.asarray(S, float).T
    U = np.asarray(U, float).reshape(-1, 3)
    n = p1 * p1 + p2 * p2 + p3 * p3
    return np.stack([0.25 * (U[:, 0] + w2 * w3), 0.5 * (U[:, 1] - 3 * w1 * w3), U[:, 2] + 2 * w1 * w2,
                     0.5 * (w2 * (n - p3) + w3 * (n + p2) + w1 * (n + 1)),
                     0.5 * (w1 * (n + p3) + w3 * (n - p1) + w2 * (n + 1)),
                     0.5 * (w1 * (n - p2) + w2 * (n + p1) + w3 * (n + 1))], axis=-1)


def _att_cone(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """hc (the cone constraint, > 0 outside the cone) and (qa² + qb²)/pS² at angular velocities W."""
    qa, qb = W @ ATT_A, W @ ATT_B
    pS = np.sqrt(qa**2 + qb**2 + 0.26**2)
    return 0.32 + 0.76 * (pS - 0.26) - W @ ATT_D, (qa**2 + qb**2) / pS**2


def _att_margin(W: np.ndarray) -> np.ndarray:
    """The least of B₀'s constraints at angular velocities W (≥ 0 exactly on B₀)."""
    return np.minimum(_att_cone(W)[0], (ATT_W - np.abs(W)).min(axis=-1))


def _att_core(W: np.ndarray) -> np.ndarray:
    """The network's region of attitude.bt: its bound of the cone's rate under any torque it can
    hold, twice over, and the faces' margins."""
    qa, qb = W @ ATT_A, W @ ATT_B
    pS = np.sqrt(qa**2 + qb**2 + 0.26**2)
    slope = np.abs(0.76 * (qa[:, None] * ATT_A + qb[:, None] * ATT_B) / pS[:, None] - ATT_D)
    a = np.abs(W) + np.array([0.09, 0.1, 0.15])
    fastest = np.column_stack([0.25 * (3 + a[:, 1] * a[:, 2]), 0.5 * (0.8 + 3 * a[:, 0] * a[:, 2]),
                               0.8 + 2 * a[:, 0] * a[:, 1]])
    return ((_att_cone(W)[0] >= 0.2 * (slope * fastest).sum(axis=1))
            & (np.abs(W) <= ATT_CORE_W).all(axis=-1))


def _att_backup(W: np.ndarray) -> np.ndarray:
    beta = 0.2 * np.clip(1 - _att_cone(W)[0] / 0.3, 0, 1)
    a = -0.9 * W - beta[:, None] * ATT_D[None, :]
    w1, w2, w3 = W.T
    return np.clip(np.column_stack([4 * a[:, 0] - w2 * w3, 2 * a[:, 1] + 3 * w1 * w3, a[:, 2] - 2 * w1 * w2]),
                   -ATT_U, ATT_U)


def _att_ticks(S: np.ndarray, U: np.ndarray, looks: int = 21) -> np.ndarray:
    """Our own sample-and-hold step for many states at once: one solve_ivp over the stacked system
    with each row's torque held for 0.1 s; the states at ``looks`` times within the tick."""
    n = len(S)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        return _attitude_rhs(y.reshape(n, 6), U).reshape(-1)

    sol = solve_ivp(rhs, (0, 0.1), S.reshape(-1), rtol=1e-10, atol=1e-12, dense_output=True)
    return np.stack([sol.sol(t).reshape(n, 6) for t in np.linspace(0, 0.1, looks)])


@pytest.mark.slow
def test_the_attitude_tree_is_proved_safe_for_the_loop_that_ticks_every_tenth_of_a_second() -> None:
    _assert_proved_for_the_sampled_loop("attitude.bt")


def test_attitude_B0_holds_the_competitions_box_and_lies_outside_the_unsafe_box() -> None:
    """hc is convex (a norm of an affine map, minus a linear term): on O's velocity box it is
    largest at a corner, and all eight are inside the cone; on the competition's box its least
    value, found by a convex minimisation, is positive, and the box is within B₀'s faces."""
    import itertools

    from scipy.optimize import minimize

    corners = np.array(list(itertools.product(*zip(UNSAFE_LO[:3], UNSAFE_HI[:3]))))
    assert (_att_cone(corners)[0] < 0).all()
    box = [(lo, lo + 0.01) for lo in ATT_BOX_LO[:3]]
    least = minimize(lambda w: float(_att_cone(w[None, :])[0][0]), ATT_BOX_LO[:3] + 0.005, bounds=box)
    assert least.success and least.fun > 0.05
    assert (np.abs(ATT_BOX_LO[:3]) + 0.01 <= ATT_W).all()
    spec = load_spec(ARCH / "attitude.bt")
    assert not any(s.name.startswith("p") for s in spec.guarantees.start.free_symbols)  # B₀ bounds ω only


def test_our_own_sample_and_hold_attitude_loop_never_leaves_B0_from_its_boundary() -> None:
    """The truth the proof claims, at the states where it is tight: starts on the cone and on
    B₀'s faces (attitudes anywhere in [−1, 1]³), one tick of our own loop under the leaf the tree
    picks there (the backup: the network's region lies inside), and from states of the network's
    region nearest the boundary under every corner of the input box, as the proof allows any
    torque of it (the input box, the two torques its output map clips within 0.8). The flow is
    looked at 21 times within each tick."""
    import itertools

    rng = np.random.default_rng(11)
    W = rng.uniform(-ATT_W, ATT_W, (4000, 3))
    W = W[_att_margin(W) >= 0][:120]
    lo, hi = np.zeros(len(W)), np.full(len(W), 3.0)
    for _ in range(60):   # along the axis onto the cone
        mid = (lo + hi) / 2
        out = _att_cone(W + mid[:, None] * ATT_D)[0] >= 0
        lo, hi = np.where(out, mid, lo), np.where(out, hi, mid)
    cone = W + lo[:, None] * ATT_D
    face = rng.uniform(-ATT_W, ATT_W, (120, 3))
    axis = rng.integers(0, 3, 120)
    face[np.arange(120), axis] = rng.choice([-1.0, 1.0], 120) * ATT_W[axis]
    edge = np.vstack([cone[_att_margin(cone) >= -1e-12], face[_att_cone(face)[0] >= 0]])
    assert len(edge) > 150 and not _att_core(edge).any()
    S = np.column_stack([edge, rng.uniform(-1, 1, (len(edge), 3))])
    assert _att_margin(_att_ticks(S, _att_backup(edge))[..., :3]).min() >= -1e-9
    inner = rng.uniform(-ATT_W, ATT_W, (20_000, 3))
    inner = inner[_att_core(inner)]
    inner = inner[np.argsort(_att_margin(inner))[:15]]   # the network's states nearest B₀'s boundary
    S = np.column_stack([inner, rng.uniform(-1, 1, (len(inner), 3))])
    for corner in itertools.product((-1.0, 1.0), repeat=3):
        U = np.tile(np.array(corner) * ATT_NETWORK_U, (len(S), 1))
        assert _att_margin(_att_ticks(S, U)[..., :3]).min() >= -1e-9, corner


def test_the_attitude_tree_lets_the_network_fly_from_the_competitions_box() -> None:
    """Our own loop of the tree from the competition's box (onnxruntime for the network): it
    never comes near the unsafe box, the network is the active leaf for most ticks, and the
    attitude ends closer to the origin than it starts."""
    session = _session("attitude_control_3_64.onnx")
    S = np.random.default_rng(2).uniform(ATT_BOX_LO, ATT_BOX_LO + 0.01, (6, 6))
    network_ticks, ticks = 0, 100   # 10 s
    for _ in range(ticks):
        core = _att_core(S[:, :3])
        learned = np.array([session.run(None, {"x": x[None, :].astype(np.float32)})[0][0] for x in S], float)
        U = np.where(core[:, None], np.clip(learned, -ATT_NETWORK_U, ATT_NETWORK_U), _att_backup(S[:, :3]))
        network_ticks += int(core.sum())
        within = _att_ticks(S, U, looks=5)
        assert (np.maximum(UNSAFE_LO - within, within - UNSAFE_HI).max(axis=-1) > 0).all()
        assert _att_margin(within[..., :3]).min() >= -1e-9
        S = within[-1]
    assert network_ticks > 0.75 * ticks * len(S)
    assert (np.linalg.norm(S[:, 3:], axis=1) < 0.5 * np.linalg.norm(ATT_BOX_LO[3:])).all()


def test_attitudes_can_escape_in_finite_time_under_the_backup_and_the_tree_not_the_network() -> None:
    """docs/networks.md: B₀ does not bound the attitude, and the competition's kinematics let it grow
    without bound in finite time while the body turns. From B₀'s angular velocities with attitudes in
    [−1, 1]³, 10 s of our own loop (RK4, 10 substeps per tick; the network as btlang imports it,
    which the ONNX tests hold to onnxruntime, its torques clipped as in the tree): a few runs of the
    tree escape, many more of the backup alone, which damps the spin and never steers the attitude;
    every run of the tree keeps B₀ while it exists."""
    from btlang.onnx_import import load_onnx

    network = load_onnx(ARCH / "attitude_control_3_64.onnx")
    rng = np.random.default_rng(3)
    W = rng.uniform(-ATT_W, ATT_W, (4000, 3))
    W = W[_att_margin(W) >= 0][:600]
    start = np.column_stack([W, rng.uniform(-1, 1, (len(W), 3))])

    escaped = {}
    for who in ("tree", "backup", "network"):
        S, gone = start.copy(), np.zeros(len(start), bool)
        for _ in range(100):
            live = ~gone
            X = S[live]
            learned = np.clip(np.asarray(network(X), float), -ATT_NETWORK_U, ATT_NETWORK_U)
            core = _att_core(X[:, :3]) if who == "tree" else np.full(len(X), who == "network")
            U = np.where(core[:, None], learned, _att_backup(X[:, :3]))
            with np.errstate(all="ignore"):
                for _ in range(10):
                    k1 = _attitude_rhs(X, U)
                    k2 = _attitude_rhs(X + 0.005 * k1, U)
                    k3 = _attitude_rhs(X + 0.005 * k2, U)
                    k4 = _attitude_rhs(X + 0.01 * k3, U)
                    X = X + 0.01 / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                    if who == "tree":
                        finite = np.isfinite(X).all(axis=1) & (np.abs(X[:, 3:]).max(axis=1) < 1e3)
                        assert (_att_margin(X[finite, :3]) >= -1e-9).all()
            S[live] = X
            gone |= ~(np.isfinite(S).all(axis=1) & (np.abs(S[:, 3:]).max(axis=1) < 1e3))
        escaped[who] = gone.mean()
    assert 0 < escaped["tree"] and 5 * max(escaped["tree"], escaped["network"]) < escaped["backup"], escaped


# --- no tree yet: the TORA and attitude networks alone -------------------------------------------------
def _session(name: str):  # type: ignore[no-untyped-def]
    options = ort.SessionOptions()
    options.log_severity_level = 3   # the attitude file's initializers listed as inputs: a warning only
    return ort.InferenceSession(str(ARCH / name), options, providers=["CPUExecutionProvider"])


def _tora_alone(session, x0: np.ndarray, ticks: int) -> float:  # type: ignore[no-untyped-def]
    """Our own loop of the TORA network alone (onnxruntime, u = f − 10 held for 1 s, solve_ivp
    between ticks): the largest |state| over the run, looked at densely within each tick."""
    x, worst = np.array(x0, float), float(np.abs(x0).max())
    for _ in range(ticks):
        u = float(session.run(None, {"input": x.reshape(1, 1, 1, 4).astype(np.float32)})[0].reshape(-1)[0]) - 10
        sol = solve_ivp(lambda _t, y: [y[1], -y[0] + 0.1 * np.sin(y[2]), y[3], u], (0, 1), x, rtol=1e-10,
                        atol=1e-12, dense_output=True)
        worst = max(worst, float(np.abs(sol.sol(np.linspace(0, 1, 101))).max()))
        x = sol.y[:, -1]
    return worst


def test_the_networks_without_a_tree_are_not_claimed_safe() -> None:
    for name in ("tora_network.bt", "attitude_network.bt"):
        report = check(load_spec(ARCH / name), samples=20)
        safety = next(c for c in report.checks if c.key == "tree-safety")
        assert not safety.result.passes and not report.holds, name


def test_the_tora_network_alone_leaves_the_safe_box_from_starts_btlang_finds() -> None:
    """btlang's simulation of the network alone finds starts in [−2, 2]⁴ from which it breaks the
    property; our own loop confirms one. From the competition's box it does not (what the
    competition's tools prove for 20 s)."""
    spec = load_spec(ARCH / "tora_network.bt")
    sim = Simulator(compile_tree(spec), unsafe="O")
    rng = np.random.default_rng(3)
    X0 = rng.uniform(-2, 2, (200, 4))
    run = sim.run(X0, 20.0, 0.05, only="network")
    assert 0.05 < run.entered_unsafe.mean() < 0.95
    session = _session("tora_controller.onnx")
    assert _tora_alone(session, X0[np.flatnonzero(run.entered_unsafe)[0]], 20) > 2
    box = rng.uniform([0.6, -0.7, -0.4, 0.5], [0.7, -0.6, -0.3, 0.6], (6, 4))
    assert max(_tora_alone(session, x, 20) for x in box) < 2
    assert not sim.run(box, 20.0, 0.05, only="network").entered_unsafe.any()


def test_the_attitude_network_alone_keeps_out_of_the_unsafe_box_from_the_competitions_box() -> None:
    session = _session("attitude_control_3_64.onnx")
    lo = np.array([-0.45, -0.55, 0.65, -0.75, 0.85, -0.65])
    unsafe_lo = np.array([-0.2, -0.5, 0.0, -0.7, 0.7, -0.4])
    unsafe_hi = np.array([0.0, -0.4, 0.2, -0.6, 0.8, -0.2])
    least = np.inf
    for x in np.random.default_rng(5).uniform(lo, lo + 0.01, (6, 6)):
        for _ in range(30):   # 3 s
            u = session.run(None, {"x": x[None, :].astype(np.float32)})[0][0].astype(float)
            sol = solve_ivp(lambda _t, y: _attitude_rhs(y[None, :], u)[0], (0, 0.1), x, rtol=1e-10, atol=1e-12,
                            dense_output=True)
            S = sol.sol(np.linspace(0, 0.1, 11)).T
            least = min(least, float(np.maximum(unsafe_lo - S, S - unsafe_hi).max(axis=1).min()))
            x = sol.y[:, -1]
    assert least > 0   # some coordinate is outside the unsafe box's range at every instant looked at


def test_no_plane_in_psi_separates_the_unsafe_box_from_the_attitude_networks_path() -> None:
    """docs/networks.md: the network's path in ψ and the straight line to the origin pass the
    unsafe box on opposite sides, so no plane in ψ alone has the box on one side and the start box,
    the origin and the path (6 s of our own loop) on the other; in ω alone one exists."""
    import itertools

    from scipy.optimize import linprog

    session = _session("attitude_control_3_64.onnx")
    lo = np.array([-0.45, -0.55, 0.65, -0.75, 0.85, -0.65])
    points = [np.zeros(6), *(np.array(c) for c in itertools.product(*zip(lo, lo + 0.01)))]
    x = lo + 0.005
    for _ in range(60):
        u = session.run(None, {"x": x[None, :].astype(np.float32)})[0][0].astype(float)
        sol = solve_ivp(lambda _t, y: _attitude_rhs(y[None, :], u)[0], (0, 0.1), x, rtol=1e-10, atol=1e-12,
                        dense_output=True)
        points += list(sol.sol(np.linspace(0, 0.1, 5)).T)
        x = sol.y[:, -1]
    path = np.array(points)
    box = np.array(list(itertools.product((-0.2, 0.0), (-0.5, -0.4), (0.0, 0.2), (-0.7, -0.6), (0.7, 0.8),
                                          (-0.4, -0.2))))

    def separable(coords: list[int]) -> bool:
        # a·p ≤ c on the path, a·b ≥ c + 1 on the box's corners (the box is their hull): (a, c) free.
        k = len(coords)
        A = np.vstack([np.hstack([path[:, coords], -np.ones((len(path), 1))]),
                       np.hstack([-box[:, coords], np.ones((len(box), 1))])])
        b = np.concatenate([np.zeros(len(path)), -np.ones(len(box))])
        return linprog(np.zeros(k + 1), A_ub=A, b_ub=b, bounds=[(None, None)] * (k + 1)).status == 0

    assert not separable([3, 4, 5]) and separable([0, 1, 2]) and separable(list(range(6)))
