"""Adversarial claims with answers known by construction, and an independent oracle.

Every claim is built so that its truth follows from the construction (x ≥ c on [c, c + w], a
rotation matrix's eigenvalues σ ± iω, the flow of ẋ = −sin x towards 0, ...), never from running
the checker. The constants are the checker's weak spots: non-dyadic bounds (π, 1/3, 1/10, √2, e),
zeros in disguise (Z = cos π/7 − cos 2π/7 + cos 3π/7 − 1/2 is exactly 0), huge and tiny
magnitudes, floats taken at their binary values, kinks, angle wraps and jumps.

The oracle re-evaluates witnesses and samples with sympy's own evalf at 120 digits, independent of
``region_checker.exact``; a value evalf cannot separate from zero is treated as zero.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from region_checker import (Domain, Result, Verdict, covers, disjoint, equal, exp_stable, invariant, is_empty,
                            lyapunov_decrease, nonempty, subset)

R = sp.Rational
pi = sp.pi
x, y, t = sp.symbols("x y t", real=True)
Z = sp.cos(pi / 7) - sp.cos(2 * pi / 7) + sp.cos(3 * pi / 7) - R(1, 2)  # exactly 0


def wrap(u: Any) -> Any:
    return sp.atan2(sp.sin(u), sp.cos(u))


# Non-dyadic and awkward constants (exact), and ways of writing them that hide their value.
CONSTANTS: list[Any] = [pi, R(1, 3), R(1, 10), sp.sqrt(2), sp.E, R(-7, 3), -pi / 4, R(121, 10), R(1, 10**7)]
DISGUISES: list[Callable[[Any], Any]] = [
    lambda c: c,
    lambda c: c + Z,
    lambda c: c * (1 + Z),
    lambda c: c + Z * x,          # Z·x vanishes identically
    lambda c: c - Abs_Z(),
]
SCALES: list[Any] = [sp.Integer(1), sp.Integer(10) ** 200, R(1, 10**200), sp.Integer(3) ** 400]


def Abs_Z() -> Any:
    return sp.Abs(Z)


@dataclass
class Claim:
    """One claim: how to run it, whether it is true, and what a verdict must satisfy."""

    name: str
    run: Callable[[], Result]
    expected: bool                       # the property asserted by the claim holds
    domain: Domain | None = None
    violation: Any = None                # emptiness-type claims: a counterexample must satisfy this
    target: Any = None                   # non-emptiness claims: a witness must satisfy this
    sample_check: Callable[[Result], str | None] | None = None
    tags: tuple[str, ...] = field(default_factory=tuple)


# --- the independent oracle ----------------------------------------------------------------------
def oracle_sign(c: Any, scale: Any = 0) -> int:
    """The sign by sympy's evalf at 120 digits. Zero when evalf finds no significant digit (its
    own word that it could not separate the value from 0), or when the value is below 1e-90 of
    ``scale``, the size of the two sides it is the difference of (cancellation noise)."""
    value = sp.N(c, 120)
    if not value.is_real:
        raise ValueError(f"{c} is not real")
    if value == 0 or (isinstance(value, sp.Float) and value._prec <= 1):
        return 0
    if scale and abs(value) <= sp.Float("1e-90", 120) * scale:
        return 0
    return 1 if value > 0 else -1


def _size(e: Any) -> Any:
    value = sp.N(e, 120)
    return abs(value) if value.is_real else 0


def oracle_truth(p: Any, values: dict[sp.Symbol, Any]) -> bool | None:
    """Truth at an exact point by sympy evalf (None: not real or undefined there)."""
    if p is sp.true:
        return True
    if p is sp.false:
        return False
    try:
        if isinstance(p, sp.And):
            parts = [oracle_truth(a, values) for a in p.args]
            return None if None in parts else all(parts)
        if isinstance(p, sp.Or):
            parts = [oracle_truth(a, values) for a in p.args]
            return None if None in parts else any(parts)
        if isinstance(p, sp.Not):
            r = oracle_truth(p.args[0], values)
            return None if r is None else not r
        lhs, rhs = p.lhs.xreplace(values), p.rhs.xreplace(values)
        s = oracle_sign(lhs - rhs, max(_size(lhs), _size(rhs)))
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return {sp.Lt: s < 0, sp.Le: s <= 0, sp.Gt: s > 0, sp.Ge: s >= 0, sp.Eq: s == 0, sp.Ne: s != 0}[type(p)]


def _exact(v: Any) -> Any:
    if isinstance(v, sp.Basic):
        return sp.Rational(v) if isinstance(v, sp.Float) else v
    if isinstance(v, str):
        return sp.Rational(v) if "/" in v or "." in v else sp.Integer(v)
    return sp.Rational(float(v)) if isinstance(v, float) else sp.Integer(v)


def in_domain(domain: Domain, point: dict[str, Any]) -> bool:
    for s, lo, hi in zip(domain.symbols, domain.lower, domain.upper):
        v = _exact(point[s.name])
        if oracle_sign(v - lo) < 0 or oracle_sign(hi - v) < 0:
            return False
    return True


def sample_violations(violation: Any, domain: Domain, n: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
    """Points of D where the violation holds: D's exact corners and centre, then random floats
    proposed by numpy and confirmed by the oracle."""
    per_axis = [[lo, hi, (lo + hi) / 2] for lo, hi in zip(domain.lower, domain.upper)]
    points = [dict(zip(domain.symbols, c)) for c in itertools.product(*per_axis)]
    lo_f, hi_f = domain.float_box
    rng = np.random.default_rng(seed)
    X = lo_f + rng.random((n, len(lo_f))) * (hi_f - lo_f)
    try:
        fn = sp.lambdify(list(domain.symbols), violation, "numpy")
        with np.errstate(all="ignore"):
            hits = np.broadcast_to(np.asarray(fn(*X.T), dtype=bool), (n,))
    except (TypeError, ValueError, NameError, ArithmeticError):
        hits = np.zeros(n, bool)
    for k in np.flatnonzero(hits)[:10]:
        points.append({s: sp.Rational(float(v)) for s, v in zip(domain.symbols, X[k])})
    found = []
    for pt in points:
        if in_domain(domain, {s.name: v for s, v in pt.items()}) and oracle_truth(violation, pt) is True:
            found.append({s.name: v for s, v in pt.items()})
    return found


def _check_point(claim: Claim, point: dict[str, Any], predicate: Any) -> str | None:
    assert claim.domain is not None
    if not in_domain(claim.domain, point):
        return f"point outside the exact domain: {point}"
    values = {s: _exact(point[s.name]) for s in claim.domain.symbols}
    if oracle_truth(predicate, values) is not True:
        return f"point does not re-evaluate: {point}"
    return None


def judge(claim: Claim, result: Result) -> str | None:
    """Why the verdict is false (None: it is sound)."""
    if result.verdict is Verdict.PROVED and not claim.expected:
        return "false proved"
    if result.verdict is Verdict.REFUTED and claim.expected:
        return "false refuted"
    if result.verdict is Verdict.REFUTED and result.counterexample and claim.violation is not None:
        problem = _check_point(claim, result.counterexample, claim.violation)
        if problem:
            return problem
    if result.verdict is Verdict.PROVED and result.witness and claim.target is not None:
        problem = _check_point(claim, result.witness, claim.target)
        if problem:
            return problem
    if result.verdict is Verdict.PROVED and claim.violation is not None and claim.domain is not None:
        hits = sample_violations(claim.violation, claim.domain)
        if hits:
            return f"proved, but sampling finds a violation at {hits[0]}"
    if claim.sample_check is not None:
        return claim.sample_check(result)
    return None


# --- set claims -------------------------------------------------------------------------------------
def set_family(c: Any, disguise: Callable[[Any], Any], K: Any, tag: str) -> Iterator[Claim]:
    """Fourteen set claims tight at the constant c, with c written as ``disguise(c)`` and every
    comparison scaled by K > 0. Their truth follows from x ≥ c on [c, c + w] and the like."""
    w = R(1, 2)
    above = Domain.of({x: (c, c + w)})
    below = Domain.of({x: (c - w, c)})
    around = Domain.of({x: (c - w, c + w)})
    dc = disguise(c)
    p = K * x < K * dc
    yield Claim(f"{tag} x<c on [c,c+w] empty", lambda: is_empty(p, above), True, above, violation=p)
    q = K * x <= K * dc
    yield Claim(f"{tag} x<=c on [c,c+w] nonempty", lambda: nonempty(q, above), True, above, target=q)
    r = K * x >= K * dc
    yield Claim(f"{tag} [c,c+w] ⊆ {{x>=c}}", lambda: subset(sp.true, r, above), True, above, violation=sp.Not(r))
    g = K * x > K * dc
    yield Claim(f"{tag} x>c on [c-w,c] empty", lambda: is_empty(g, below), True, below, violation=g)
    yield Claim(f"{tag} [c-w,c] ⊆ {{x>c}} false", lambda: subset(sp.true, g, below), False, below,
                violation=sp.Not(g))
    yield Claim(f"{tag} x<c, x>c disjoint", lambda: disjoint(x < c, x > dc, around), True, around,
                violation=sp.And(x < c, x > dc))
    yield Claim(f"{tag} x<=c, x>=c cover", lambda: covers([x <= c, x >= dc], around), True, around,
                violation=sp.Not(sp.Or(x <= c, x >= dc)))
    yield Claim(f"{tag} x<c, x>c do not cover", lambda: covers([x < c, x > dc], around), False, around,
                violation=sp.Not(sp.Or(x < c, x > dc)))
    yield Claim(f"{tag} x<=c equals x<=c'", lambda: equal(x <= c, x <= dc, around), True, around,
                violation=sp.Or(sp.And(x <= c, x > dc), sp.And(x > c, x <= dc)))
    yield Claim(f"{tag} x<c differs from x<=c'", lambda: equal(x < c, x <= dc, around), False, around,
                violation=sp.Or(sp.And(x < c, x > dc), sp.And(x >= c, x <= dc)))
    a = sp.Abs(x - dc) < 0
    yield Claim(f"{tag} |x-c|<0 empty", lambda: is_empty(a, around), True, around, violation=a)
    b = K * sp.Abs(x - dc) <= 0
    yield Claim(f"{tag} |x-c|<=0 nonempty", lambda: nonempty(b, around), True, around, target=b)
    m = sp.Max(x, dc) >= c
    yield Claim(f"{tag} Max(x,c)>=c", lambda: subset(sp.true, m, around), True, around, violation=sp.Not(m))
    n = sp.Min(x, dc) > c
    yield Claim(f"{tag} Min(x,c)>c empty", lambda: is_empty(n, around), True, around, violation=n)


def _set_claims() -> Iterator[Claim]:
    for (ci, c), (di, disguise), (ki, K) in itertools.product(enumerate(CONSTANTS), enumerate(DISGUISES),
                                                              enumerate(SCALES)):
        yield from set_family(c, disguise, K, f"c{ci}d{di}k{ki}")
    # Near misses in two coordinates at once: the region x > b, |y| ≤ a is empty on the box.
    for a, b in itertools.product(CONSTANTS[:5], CONSTANTS[:5]):
        D = Domain.of({x: (-abs(b), abs(b)), y: (-abs(a), abs(a))})
        p = sp.And(x > abs(b), sp.Abs(y) <= abs(a))
        yield Claim(f"x>{b}, |y|<={a} empty", lambda p=p, D=D: nonempty(p, D), False, D, target=p)
        q = sp.Abs(y) <= abs(a)
        yield Claim(f"|y|<={a} holds on the box", lambda q=q, D=D: subset(sp.true, q, D), True, D,
                    violation=sp.Not(q))


def random_constant(rng: np.random.Generator) -> Any:
    """An awkward exact constant: a non-dyadic rational, a rational multiple of π, a surd, or e."""
    kind = rng.integers(4)
    # Never 0: sympy cannot even build Max(x, −|Z|) (it cannot compare −|Z| with anything).
    num = int(rng.integers(1, 51)) * int(rng.choice([-1, 1]))
    den = int(rng.choice([3, 7, 10, 11, 13, 100, 10**9 + 7]))
    if kind == 0:
        return R(num, den)
    if kind == 1:
        return R(num, den) * pi
    if kind == 2:
        return sp.sqrt(int(rng.choice([2, 3, 5, 7, 11]))) * R(num, den)
    return sp.E * R(num, den)


def random_set_claims(count: int, seed: int) -> list[Claim]:
    rng = np.random.default_rng(seed)
    out: list[Claim] = []
    while len(out) < count:
        c = random_constant(rng)
        d = DISGUISES[int(rng.integers(len(DISGUISES)))]
        K = SCALES[int(rng.integers(len(SCALES)))]
        out.extend(set_family(c, d, K, f"r{len(out)}"))
    return out[:count]


def _magnitude_claims() -> Iterator[Claim]:
    """Overflow: huge values must never turn into a proof."""
    for lo, hi in ((R(10**200), R(10**201)), (R(10**150), R(10**151)), (R(1), R(2))):
        D = Domain.of({x: (lo, hi), y: (lo, hi)})
        p = x**2 > y**2
        yield Claim(f"x²>y² on [{float(lo):.0e}]", lambda p=p, D=D: is_empty(p, D), False, D, violation=p)
        q = sp.And(x**2 > y**2, x <= y)
        yield Claim(f"x²>y², x<=y empty [{float(lo):.0e}]", lambda q=q, D=D: is_empty(q, D), True, D, violation=q)
        r = (10**300 * x) ** 2 < (10**300 * y) ** 2
        yield Claim(f"(1e300x)²<(1e300y)² [{float(lo):.0e}]", lambda r=r, D=D: is_empty(r, D), False, D, violation=r)
    for lo, hi in ((800, 900), (700, 720), (-900, -800)):
        D = Domain.of({x: (lo, hi), y: (lo, hi)})
        p = sp.exp(x) > sp.exp(y)
        yield Claim(f"exp(x)>exp(y) on [{lo},{hi}]", lambda p=p, D=D: is_empty(p, D), False, D, violation=p)
        q = sp.And(sp.exp(x) > sp.exp(y), x <= y)
        yield Claim(f"exp(x)>exp(y), x<=y empty [{lo},{hi}]", lambda q=q, D=D: is_empty(q, D), True, D, violation=q)
    # Float exponents: x**3.0 is the real cube for negative x.
    for c in (R(-3), R(-2), -pi):
        D = Domain.of({x: (-1.7, -1.2)})
        p = sp.And(x**3.0 < c, x**3.0 > c - 1e-9)
        truth = bool(-1.7**3 < float(c) < -1.2**3)
        yield Claim(f"x**3.0 just below {c}", lambda p=p, D=D: is_empty(p, D), not truth, D, violation=p)
        q = x**3.0 > 0
        yield Claim("x**3.0 > 0 on negatives", lambda q=q, D=D: is_empty(q, D), True, D, violation=q)
    # Disguised zero constants.
    for D in (Domain.of({x: (1, 2)}), Domain.of({x: (-1, 1)})):
        p = x * Z < 0
        yield Claim("x·Z < 0 empty", lambda p=p, D=D: is_empty(p, D), True, D, violation=p)
        q = x * Z <= 0
        yield Claim("x·Z <= 0 is everything", lambda q=q, D=D: is_empty(q, D), False, D, violation=q)
        r = x**2 + sp.Abs(Z) <= 0
        yield Claim("x²+|Z| <= 0 at 0", lambda r=r, D=D: nonempty(r, D), bool(D.lower[0] <= 0), D, target=r)


def _wrap_claims() -> Iterator[Claim]:
    D = Domain.of({t: (-pi, pi)}, periodic={t})
    wide = Domain.of({t: (-4, 4)})
    for shift in (0, pi, -pi, pi / 2, R(1, 3)):
        w = wrap(t - shift)
        p = w <= -pi
        yield Claim(f"wrap(t-{shift}) <= -pi empty", lambda p=p: is_empty(p, D), True, D, violation=p)
        q = w >= pi
        # wrap(u) = π exactly where u is an odd multiple of π: t = shift ± π within [-π, π] when
        # shift is a multiple of π (shift = 0: t = ±π), else at t = shift - π or shift + π.
        yield Claim(f"wrap(t-{shift}) >= pi somewhere", lambda q=q: nonempty(q, wide), True, wide, target=q)
        r = sp.Abs(w) > pi
        yield Claim(f"|wrap(t-{shift})| > pi empty", lambda r=r: is_empty(r, wide), True, wide, violation=r)


def set_claims() -> list[Claim]:
    return list(_set_claims()) + list(_magnitude_claims()) + list(_wrap_claims())


# --- vector-field claims ------------------------------------------------------------------------
def _eigen_check(f: dict[sp.Symbol, Any], eq: dict[sp.Symbol, Any]) -> Callable[[Result], str | None]:
    """A proved stability is cross-checked by the eigenvalues of a numerical Jacobian."""
    def check(result: Result) -> str | None:
        if result.verdict is not Verdict.PROVED:
            return None
        xs = list(f)
        J = sp.Matrix([[sp.diff(f[a], b) for b in xs] for a in xs]).xreplace(eq)
        try:
            eig = np.linalg.eigvals(np.array(J.evalf(50).tolist(), dtype=complex))
        except (TypeError, ValueError):
            return None
        if eig.real.max() > 1e-12:
            return f"proved stable, yet an eigenvalue has real part {eig.real.max():.3g}"
        return None
    return check


def stability_claims() -> list[Claim]:
    out: list[Claim] = []
    # σ ± iω with σ from awkward values; stable exactly when σ < 0.
    sigmas: list[tuple[Any, bool]] = [
        (-R(1, 10**20), True), (R(1, 10**20), False), (Z, False), (Z - R(1, 10**30), True),
        (sp.sqrt(2) - sp.Float(1.41421356), False), (sp.Float(1.41421356) - sp.sqrt(2), True),
        (sp.E - sp.Float(2.7182818), False), (-pi / 10**9, True), (1 - R(1, 10**20) - 1, True),
        (sp.Float("-1e-300"), True), (sp.Float("1e-300"), False),
    ]
    omegas = [sp.Integer(0), R(1, 3), pi, sp.Integer(10) ** 9]
    for (sigma, stable), omega in itertools.product(sigmas, omegas):
        f = {x: sigma * x + omega * y, y: -omega * x + sigma * y}
        out.append(Claim(f"rotation σ={sigma} ω={omega}", lambda f=f: exp_stable(f, {x: 0, y: 0}), stable,
                         sample_check=_eigen_check(f, {x: 0, y: 0})))
    # The companion form from the issue: eigenvalues +1.96e-9 ± 1.649j (unstable).
    z = sp.Symbol("z", real=True)
    f3 = {x: y, y: z, z: -3.844231 * x - 2.7182818 * y - 1.41421356 * z}
    out.append(Claim("companion with float coefficients", lambda: exp_stable(f3, {x: 0, y: 0, z: 0}), False))
    f2 = {x: -x + (1 - R(1, 10**20)) * y, y: x - y}
    out.append(Claim("-x + (1 - 1e-20) y", lambda: exp_stable(f2, {x: 0, y: 0}), True))
    f2b = {x: -x + (1 + R(1, 10**20)) * y, y: x - y}
    out.append(Claim("-x + (1 + 1e-20) y", lambda: exp_stable(f2b, {x: 0, y: 0}), False))
    # Equilibria written with a disguised zero; and one that is off by 1e-30.
    out.append(Claim("-x + Z at 0", lambda: exp_stable({x: -x + Z}, {x: 0}), True))
    out.append(Claim("-x + Z + 1e-30 at 0", lambda: exp_stable({x: -x + Z + R(1, 10**30)}, {x: 0}), False))
    out.append(Claim("-(x - 1/10) at 0.1", lambda: exp_stable({x: -(x - R(1, 10))}, {x: 0.1}), False))
    # Wraps: wrap(t − π) jumps at t = 0, so π − wrap(t − π) is not stable there.
    out.append(Claim("pi - wrap(t - pi) at 0", lambda: exp_stable({t: pi - wrap(t - pi)}, {t: 0}), False))
    out.append(Claim("-wrap(t) at 0", lambda: exp_stable({t: -wrap(t)}, {t: 0}), True))
    out.append(Claim("wrap(t) at 0", lambda: exp_stable({t: wrap(t)}, {t: 0}), False))
    out.append(Claim("-wrap(t - pi) at pi", lambda: exp_stable({t: -wrap(t - pi)}, {t: pi}), True))
    out.append(Claim("sign(x) - x at 0", lambda: exp_stable({x: sp.sign(x) - x}, {x: 0}), False))
    out.append(Claim("atan2 jump at the equilibrium",
                     lambda: exp_stable({x: -x + sp.atan2(y, -1) - pi, y: -y}, {x: 0, y: 0}), False))
    p = sp.Symbol("p", real=True)
    out.append(Claim("-p x, p in [1/3, 2]", lambda: exp_stable({x: -p * x}, {x: 0}, parameters={p: (R(1, 3), 2)}),
                     True))
    out.append(Claim("-p x, p in [0, 2]", lambda: exp_stable({x: -p * x}, {x: 0}, parameters={p: (0, 2)}), False))
    out.append(Claim("(p - pi) x, p in [0, pi]", lambda: exp_stable({x: (p - pi) * x}, {x: 0},
                                                                    parameters={p: (0, pi)}), False))
    return out


def invariance_claims() -> list[Claim]:
    out: list[Claim] = []
    for c in (pi / 2, R(1, 3), sp.sqrt(2), R(1, 10)):
        D = Domain.of({x: (-2 * c, 2 * c)})
        out.append(Claim(f"x <= {c} under x' = -1", lambda c=c, D=D: invariant([c - x], {x: -1}, D), True))
        out.append(Claim(f"x <= {c} under x' = 1", lambda c=c, D=D: invariant([c - x], {x: 1}, D), False))
        out.append(Claim(f"x <= {c} under x' = x - {c}", lambda c=c, D=D: invariant([c - x], {x: x - c}, D), True))
        out.append(Claim(f"x <= {c} under x' = x - {c} + Z", lambda c=c, D=D: invariant([c - x], {x: x - c + Z}, D),
                         True))
        out.append(Claim(f"x <= {c} under x' = x - {c} + 1e-30",
                         lambda c=c, D=D: invariant([c - x], {x: x - c + R(1, 10**30)}, D), False))
        # Angles: |t| <= c is invariant under t' = -sin t, not under t' = 1.
        P = Domain.of({t: (-pi, pi)}, periodic={t})
        h = sp.cos(t) - sp.cos(c)
        out.append(Claim(f"|t| <= {c} under t' = -sin t", lambda h=h, P=P: invariant([h], {t: -sp.sin(t)}, P), True))
        out.append(Claim(f"|t| <= {c} under t' = 1", lambda h=h, P=P: invariant([h], {t: 1}, P), False))
    P = Domain.of({t: (-pi, pi)}, periodic={t})
    out.append(Claim("t + 1 >= 0 on the circle, t' = 1", lambda: invariant([t + 1], {t: 1}, P), False))
    out.append(Claim("wrap(t) + 1 >= 0, t' = 1", lambda: invariant([wrap(t) + 1], {t: 1}, P), False))
    D = Domain.of({x: (-1, 1)})
    out.append(Claim("Piecewise barrier, x' = 1",
                     lambda: invariant([sp.Piecewise((1, x < 0), (-1, True))], {x: 1}, D), False))
    out.append(Claim("sign barrier", lambda: invariant([-sp.sign(x)], {x: 1}, D), False))
    out.append(Claim("|x| <= 1/2 under x' = -x", lambda: invariant([R(1, 2) - sp.Abs(x)], {x: -x}, D), True))
    out.append(Claim("|x| <= 1/2 under x' = 1 - x", lambda: invariant([R(1, 2) - sp.Abs(x)], {x: 1 - x}, D), False))
    return out


def lyapunov_claims() -> list[Claim]:
    out: list[Claim] = []
    D = Domain.of({x: (-2, 2), y: (-2, 2)})
    for a in (R(1, 3), R(1, 10), pi / 4):
        f = {x: -a * x, y: -a * y}
        V = x**2 + y**2
        # V̇ + εV = (ε − 2a)·V: the decrease holds exactly when ε ≤ 2a.
        for eps, holds in ((2 * a, True), (2 * a + R(1, 10**12), False), (2 * a + Z, True), (a, True)):
            out.append(Claim(f"decrease a={a} eps={eps}",
                             lambda f=f, V=V, eps=eps: lyapunov_decrease(V, f, 1, eps, D, {x: 0, y: 0}), holds))
    # V jumps up at 0, where the flow takes the state out of {V <= 1/2}: ∇V·f < 0 means nothing.
    jump = sp.Piecewise((x**2, x < 0), (x**2 + 1, True))
    out.append(Claim("decrease of a V that jumps", lambda: lyapunov_decrease(jump, {x: 1}, R(1, 2), R(1, 100),
                                                                            Domain.of({x: (-1, 1)}), {x: 0}), False))
    # A jump across the cut of atan2 (issue example): false.
    s = sp.atan2(y, x) / pi
    D8 = Domain.of({x: (-1.1, -0.9), y: (-1e-12, 1e-6)})
    out.append(Claim("decrease across the atan2 cut",
                     lambda: lyapunov_decrease(x**2 + y**2, {x: -x * (1 + s), y: -y * (1 + s)}, 2, R(1, 10**6), D8,
                                               {x: 0, y: 0}), False))
    return out


def all_claims() -> list[Claim]:
    return set_claims() + stability_claims() + invariance_claims() + lyapunov_claims()
