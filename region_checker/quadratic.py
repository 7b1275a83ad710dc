"""Lyapunov decrease for a quadratic V by a parameter-dependent quadratic certificate.

For V = xᵀPx and a field that is linear up to *sector* nonlinearities, the claim
V̇ ≤ −εV on {V ≤ c} is reduced to finitely many exact matrix inequalities:

1. **Bounding box.** {V ≤ c} lies in |x_i| ≤ sqrt(c·(P⁻¹)_ii) (exact rational P⁻¹). Branches of
   the field (wrap, Piecewise, Min/Max) that are decided on that box are resolved.
2. **Sectors.** On the box, every nonlinearity becomes a bounded parameter times a state:
   sin(x_j) = σ·x_j with σ = sin(x_j)/x_j ∈ [sin(w)/w, 1] (|x_j| ≤ w < π); cos(x_j) = κ with
   κ ∈ [cos w, 1]; a saturation Min(Max(z, −a), b) = ρ·z with ρ ∈ [min(1, a/|z|max, b/|z|max), 1]
   for z linear (|z|max from the ellipsoid exactly). The field is then ẋ = A(p)·x.
3. **Matrix inequality.** V̇ + εV = xᵀ M(p) x with M(p) = A(p)ᵀP + PA(p) + εP. When M is
   affine in each parameter separately (multi-affine), M(p) at any p of a parameter box is a
   convex combination of M at the box's vertices, so M ≺ 0 at every vertex proves M(p) ≺ 0 on
   the box. Each vertex is decided by an exact rational LDLᵀ.
4. **Slices with an S-procedure.** Sector bounds are loose far from the equilibrium, so the range
   of a trig argument x_j is cut into slices a ≤ |x_j| ≤ b. On a slice, V ≤ c and x_j² ≥ a²
   imply x_j² ≥ (a²/c)·V, a cone; M(p) + τ·(e_j e_jᵀ − (a²/c)·P) ≺ 0 with τ ≥ 0 then proves
   xᵀM(p)x < 0 on the cone (τ is found numerically and checked exactly). Slices that fail are
   bisected.

The verdict is *proved* only when every slice is certified; otherwise the caller falls back.
"""

from __future__ import annotations

import itertools
import math
import time
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from scipy.optimize import minimize_scalar

from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, is_wrap, positive_definite, sqrt_upper
from region_checker.smooth import branch_options, kinks

Field = dict[sp.Symbol, Any]


class NotApplicable(Exception):
    """The claim is not of the form this method handles."""


def _frac(x: Any) -> Fraction:
    r = sp.Rational(x)
    return Fraction(int(r.p), int(r.q))


def _up(x: float) -> float:
    return float(np.nextafter(x, np.inf))


def _down(x: float) -> float:
    return float(np.nextafter(x, -np.inf))


def quadratic_matrix(V: Any, xs: list[sp.Symbol]) -> sp.Matrix:
    """P with V = xᵀPx (rational), or NotApplicable."""
    try:
        poly = sp.Poly(sp.expand(V), *xs)
    except sp.PolynomialError as err:
        raise NotApplicable(f"V is not a polynomial in the states ({err})") from err
    P = sp.zeros(len(xs), len(xs))
    for monom, coeff in poly.terms():
        if sum(monom) != 2 or not coeff.is_Rational:
            raise NotApplicable("V is not a quadratic form with rational coefficients")
        idx = [i for i, e in enumerate(monom) for _ in range(e)]
        i, j = idx
        if i == j:
            P[i, i] += coeff
        else:
            P[i, j] += coeff / 2
            P[j, i] += coeff / 2
    return P


def _resolve(e: Any, ev: IntervalEvaluator) -> Any:
    """Replace every branch node decided on the (single) box by its branch."""
    for _ in range(50):
        mapping = {}
        for node in kinks(e):
            opts = branch_options(node, ev, 0)
            if opts is not None and len(opts) == 1:
                mapping[node] = opts[0]
        if not mapping:
            return e
        e = e.xreplace(mapping)
    return e


class _Sectors:
    """Replaces nonlinearities by parameters; collects the parameters' ranges."""

    def __init__(self, xs: list[sp.Symbol], half: dict[sp.Symbol, Fraction], Pinv: sp.Matrix, level: Any):
        self.xs, self.half, self.Pinv, self.level = xs, half, Pinv, level
        self.params: dict[sp.Symbol, tuple[str, Any, Any]] = {}  # symbol → (kind, argument, extra)

    def new(self, kind: str, arg: Any, extra: Any = None) -> sp.Symbol:
        for p, (k, a, x) in self.params.items():
            if k == kind and a == arg and x == extra:
                return p
        p = sp.Symbol(f"_{kind}{len(self.params)}", real=True)
        self.params[p] = (kind, arg, extra)
        return p

    def linear_max(self, z: Any) -> Fraction:
        """max |z| over the ellipsoid for z linear in the states: sqrt(c · zᵀP⁻¹z)."""
        coeffs = sp.Matrix([sp.diff(z, x) for x in self.xs])
        if any(not c.is_Rational for c in coeffs) or sp.expand(z - (coeffs.T * sp.Matrix(self.xs))[0]) != 0:
            raise NotApplicable(f"saturated signal {z} is not linear in the states")
        return sqrt_upper(_frac(self.level * (coeffs.T * self.Pinv * coeffs)[0]))

    def rewrite(self, e: Any) -> Any:
        if e.is_Atom:
            return e
        if isinstance(e, sp.sin | sp.cos):
            x = e.args[0]
            # The sector bounds use that sin(t)/t and cos t decrease on [0, π).
            if x not in self.half or float(self.half[x]) >= math.pi:
                raise NotApplicable(f"{type(e).__name__} of {x} beyond |{x}| < pi")
            return self.new("sinc", x) * x if isinstance(e, sp.sin) else self.new("cos", x)
        if isinstance(e, sp.Min | sp.Max) and len(e.args) == 2:
            inner = next((a for a in e.args if isinstance(a, sp.Max | sp.Min) and type(a) is not type(e)), None)
            bound = next((a for a in e.args if a.is_number), None)
            if inner is not None and bound is not None and len(inner.args) == 2:
                low = next((a for a in inner.args if a.is_number), None)
                z = next((a for a in inner.args if not a.is_number), None)
                if low is not None and z is not None:
                    lo_b, hi_b = (low, bound) if isinstance(e, sp.Min) else (bound, low)
                    if lo_b < 0 < hi_b:
                        z = self.rewrite(z)
                        zmax = self.linear_max(z)
                        ratio = min(Fraction(1), _frac(hi_b) / zmax, _frac(-lo_b) / zmax)
                        return self.new("sat", z, ratio) * z
            raise NotApplicable(f"branch {e} is not a saturation")
        if isinstance(e, sp.Pow) and e.exp.is_Integer and e.exp > 0:
            return self.rewrite(e.base) ** e.exp
        if isinstance(e, sp.Add | sp.Mul):
            return e.func(*[self.rewrite(a) for a in e.args])
        raise NotApplicable(f"{type(e).__name__} in the field")


def _param_range(kind: str, arg: Any, extra: Any, lo: float, hi: float) -> tuple[Fraction, Fraction]:
    """[lower, upper] of a parameter when its argument ranges over |x| ∈ [lo, hi] (lo ≥ 0, hi < π)."""
    if kind == "sat":
        return Fraction(extra), Fraction(1)
    box_hi = np.array([_up(hi)])
    box_lo = np.array([_down(lo)]) if lo > 0 else np.array([0.0])
    if kind == "cos":  # decreasing on [0, π)
        c_hi = iv.cos((np.maximum(box_lo, 0.0), np.maximum(box_lo, 0.0)))[1][0] if lo > 0 else 1.0
        c_lo = iv.cos((box_hi, box_hi))[0][0]
        return Fraction(float(c_lo)), Fraction(float(min(c_hi, 1.0)))
    # sinc: sin(t)/t is even and decreasing on (0, π)
    s = iv.sin((box_hi, box_hi))[0][0]
    s_lo = _down(float(s) / float(box_hi[0])) if s > 0 else 0.0
    if lo > 0:
        t = box_lo
        s_up = iv.sin((t, t))[1][0]
        s_hi = min(1.0, _up(float(s_up) / float(t[0])))
    else:
        s_hi = 1.0
    return Fraction(s_lo), Fraction(s_hi)


def sector_lyapunov(V: Any, f: Field, level: Any, epsilon: Any, equilibrium: dict[sp.Symbol, Any],
                    domain_bounds: dict[sp.Symbol, tuple[float, float]], max_slices: int = 256
                    ) -> dict[str, Any]:
    """Try to certify V̇ ≤ −εV on {V ≤ c}. Returns {'proved': bool, 'detail': str, 'slices': n}.

    Raises NotApplicable when V, f or the equilibrium are not of the supported form.
    """
    start = time.perf_counter()
    wraps = [n for n in sp.preorder_traversal(V) if is_wrap(n)]
    chart = {w: w.args[0].args[0] for w in wraps}
    Vc = V.xreplace(chart)
    xs = [x for x in f if x in Vc.free_symbols]
    if any(equilibrium.get(x, 0) != 0 for x in xs):
        raise NotApplicable("the equilibrium is not at the origin")
    if not Vc.free_symbols <= set(xs):
        raise NotApplicable("V depends on coordinates without dynamics")
    P = quadratic_matrix(Vc, xs)
    Pq = [[_frac(P[i, j]) for j in range(len(xs))] for i in range(len(xs))]
    if not positive_definite(Pq):
        raise NotApplicable("V is not positive definite")
    Pinv = P.inv()
    half = {x: sqrt_upper(_frac(level * Pinv[i, i])) for i, x in enumerate(xs)}
    for w in wraps:  # the chart wrap(x) = x is valid on the box and on the whole domain
        x = w.args[0].args[0]
        if x not in half or float(half[x]) >= math.pi - 1e-9:
            raise NotApplicable("the sublevel set reaches the wrap of an angle")
        lo_x, hi_x = domain_bounds.get(x, (-np.inf, np.inf))
        if lo_x < -math.pi - 1e-12 or hi_x > math.pi + 1e-12:
            # Beyond [-π, π] other windings of the angle are in {V <= c} too, outside the box.
            raise NotApplicable(f"the domain of the angle {x} is wider than [-pi, pi]")
    box = {x: (max(-float(half[x]), float(domain_bounds.get(x, (-np.inf, np.inf))[0])),
               min(float(half[x]), float(domain_bounds.get(x, (-np.inf, np.inf))[1]))) for x in xs}
    for s, (lo, hi) in domain_bounds.items():
        box.setdefault(s, (lo, hi))
    ev = IntervalEvaluator({s: (np.array([lo]), np.array([hi])) for s, (lo, hi) in box.items()}, 1)
    sectors = _Sectors(xs, {x: half[x] for x in xs}, Pinv, level)
    A_rows = []
    for x in xs:
        fx = _resolve(f[x].xreplace(chart), ev)
        if not fx.free_symbols <= set(xs):
            raise NotApplicable(f"the dynamics of {x} depend on other coordinates")
        g = sp.expand(sectors.rewrite(fx))
        row = [sp.expand(sp.diff(g, xj)) for xj in xs]
        if sp.expand(g - sum(r * xj for r, xj in zip(row, xs))) != 0 or any(r.free_symbols & set(xs) for r in row):
            raise NotApplicable(f"the dynamics of {x} are not linear up to sectors")
        A_rows.append(row)
    A = sp.Matrix(A_rows)
    params = list(sectors.params)
    M = (A.T * P + P * A + epsilon * P).applyfunc(sp.expand)
    for p in params:
        if any(sp.degree(M[i, j], p) > 1 for i in range(len(xs)) for j in range(len(xs)) if M[i, j].has(p)):
            raise NotApplicable("the matrix inequality is not affine in each sector parameter")
    trig_args = sorted({a for k, a, _ in sectors.params.values() if k in ("sinc", "cos")}, key=str)
    if len(trig_args) > 1:
        raise NotApplicable("sector slices along more than one angle")
    M_func = sp.lambdify(params, M, "numpy")
    j = xs.index(trig_args[0]) if trig_args else None
    width = float(half[trig_args[0]]) if trig_args else 0.0

    def vertices(a: float, b: float) -> list[list[Fraction]]:
        ranges = [_param_range(*sectors.params[p], a, b) for p in params]
        return [list(v) for v in itertools.product(*ranges)]

    def certify(a: float, b: float) -> bool:
        verts = vertices(a, b)
        N = sp.zeros(len(xs), len(xs))
        if j is not None and a > 0:
            beta = _frac(sp.Rational(Fraction(_down(a)) ** 2) / level)
            N = -beta * P
            N[j, j] += 1
        Nf = np.array(N.evalf(), dtype=float)
        mats = [np.array(M_func(*[float(p) for p in v]), dtype=float) for v in verts]

        def worst(tau: float) -> float:
            return max(float(np.linalg.eigvalsh(Mv + tau * Nf).max()) for Mv in mats)

        tau = 0.0
        if worst(0.0) >= 0 and j is not None and a > 0:
            res = minimize_scalar(worst, bounds=(0.0, 1e4), method="bounded", options={"xatol": 1e-6})
            tau = float(res.x)
        if worst(tau) >= 0:
            return False
        tau_q = Fraction(tau).limit_denominator(10**6) if tau > 0 else Fraction(0)
        Nq = [[_frac(N[r, c]) for c in range(len(xs))] for r in range(len(xs))]
        for v in verts:
            Mv = M.subs(dict(zip(params, [sp.Rational(p.numerator, p.denominator) for p in v])))
            neg = [[-(_frac(Mv[r, c]) + tau_q * Nq[r][c]) for c in range(len(xs))] for r in range(len(xs))]
            if not positive_definite(neg):
                return False
        return True

    pending = [(0.0, width)]
    done = 0
    while pending:
        a, b = pending.pop()
        if certify(a, b):
            done += 1
            continue
        if j is None or done + len(pending) + 2 > max_slices or b - a < 1e-4:
            return {"proved": False, "slices": done, "seconds": time.perf_counter() - start,
                    "detail": f"slice {a:.4g} <= |{trig_args[0] if trig_args else 'x'}| <= {b:.4g} not certified"}
        mid = (a + b) / 2
        pending += [(mid, b), (a, mid)]
    names = ", ".join(f"{k}({sp.sstr(a)})" for k, a, _ in sectors.params.values())
    return {"proved": True, "slices": done, "seconds": time.perf_counter() - start,
            "detail": (f"sector parameters {names or 'none'}; {done} slice(s) of |{trig_args[0] if trig_args else '-'}| "
                       f"<= {width:.4g} certified by exact LDLᵀ at every parameter vertex")}
