"""Stability claims about ẋ = f(x).

* :func:`lyapunov_decrease` — V̇ ≤ −ε·V on {V ≤ c} ∩ D: first by a parameter-dependent quadratic
  certificate when V is a quadratic form and f is linear up to sector nonlinearities
  (:mod:`region_checker.quadratic`), else by branch-and-bound with a second-order certificate at
  the equilibrium where intervals alone cannot decide (V̇ + εV vanishes there).
* :func:`exp_stable` — the Jacobian at the equilibrium is Hurwitz (exact Routh–Hurwitz with
  sympy); for C¹ fields this is equivalent to local exponential stability.
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker.domain import Domain
from region_checker.evaluate import (UnsupportedExpression, constant_interval, interval_value, positive_definite,
                                     sqrt_upper)
from region_checker.exact import exact_value, sign
from region_checker.quadratic import NotApplicable, sector_lyapunov
from region_checker.regularity import singular_sets
from region_checker.search import find_point
from region_checker.smooth import prove_nonpositive
from region_checker.vector_field import Field, Undecided, exact_field, lie_derivative, specialize
from region_checker.verdict import Result, Verdict


# --- exact algebra --------------------------------------------------------------------------------
def _fraction(x: float) -> Fraction:
    return Fraction(float(x))


def negative_definite_hull(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> bool:
    """Is every symmetric matrix with entries in [lo, hi] negative definite? Exact rationals.

    With H = C + E (C the midpoint, |E_ij| ≤ R_ij): λ_max(H) ≤ λ_max(C) + ‖R‖_F, so −C − s·I
    positive definite with s ≥ ‖R‖_F suffices; that is decided by an exact LDLᵀ.
    """
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return False
    n = lo.shape[0]
    lo = np.minimum(lo, lo.T)  # symmetrise outward
    hi = np.maximum(hi, hi.T)
    C = [[(_fraction(lo[i, j]) + _fraction(hi[i, j])) / 2 for j in range(n)] for i in range(n)]
    R2 = sum(((_fraction(hi[i, j]) - _fraction(lo[i, j])) / 2) ** 2 for i in range(n) for j in range(n))
    s = sqrt_upper(Fraction(R2))
    return positive_definite([[-C[i][j] - (s if i == j else 0) for j in range(n)] for i in range(n)])


def _positive(m: Any, parameters: Domain | None) -> tuple[bool | None, dict[str, Any] | None]:
    """Is m > 0? (True: for every parameter value; False: m ≤ 0 at the returned parameter point,
    or certainly for a constant; None: undecided.) Certified signs, branch-and-bound over the
    parameter box, never symbol assumptions."""
    if not m.free_symbols:
        s = sign(m)
        return (None if s is None else s > 0), None
    if parameters is None or not m.free_symbols <= set(parameters.symbols):
        return None, None
    outcome = find_point(m <= 0, parameters, max_boxes=50_000, deadline=5.0)
    if outcome.status == "empty":
        return True, None
    if outcome.status == "witness":
        return False, outcome.witness
    return None, None


def hurwitz(poly: sp.Poly, parameters: Domain | None = None
            ) -> tuple[bool | None, list[Any], dict[str, Any] | None]:
    """Routh–Hurwitz: are all roots in the open left half-plane (for every parameter value)?

    Exact coefficients, Hurwitz minors decided by certified signs (or over the parameter box).
    Returns (verdict or None, the minors, a parameter point where a minor is ≤ 0).
    """
    coeffs = poly.all_coeffs()
    lead, _ = _positive(coeffs[0], parameters)
    if lead is None:
        return None, [], None
    if not lead:
        coeffs = [-c for c in coeffs]
    n = len(coeffs) - 1
    a = lambda k: coeffs[k] if 0 <= k <= n else 0  # noqa: E731
    H = sp.Matrix(n, n, lambda i, j: a(2 * j - i + 1))
    minors = [sp.expand(H[:k, :k].det()) for k in range(1, n + 1)]
    undecided = False
    for m in minors:
        positive, witness = _positive(m, parameters)
        if positive is False:
            return False, minors, witness
        undecided |= positive is None
    return (None if undecided else True), minors, None


def plain_symbols(exprs: list[Any]) -> dict[sp.Symbol, sp.Symbol]:
    """For every symbol in ``exprs`` that carries sympy assumptions (positive, real, integer, …),
    a plain symbol of the same name to replace it with."""
    found: set[sp.Symbol] = set()
    for e in exprs:
        found |= {s for s in getattr(e, "free_symbols", set()) if isinstance(s, sp.Symbol)}
    bare = sp.Symbol("_").assumptions0
    return {s: sp.Symbol(s.name) for s in found if s.assumptions0 != bare}


def exp_stable(f: Field, equilibrium: dict[sp.Symbol, Any], claim: str = "equilibrium exponentially stable",
               parameters: dict[sp.Symbol, tuple[Any, Any]] | None = None) -> Result:
    """Local exponential stability of ``equilibrium`` for ẋ = f(x) (the coordinates of ``f``).

    ``parameters`` are other symbols of f with their ranges: the verdict holds for all of them
    (branches must be decided over the whole range, and the Hurwitz minors are decided over the
    range by branch-and-bound). Floats, in f or in the equilibrium, are their exact binary values
    (no rounding to "nice" numbers), and the field must be analytic near the equilibrium.
    """
    start = time.perf_counter()

    def done(verdict: Verdict, method: str, **kw: Any) -> Result:
        return Result(claim, verdict, method, seconds=time.perf_counter() - start, **kw)

    # A parameter's declared range is the only thing known about it: a symbol's own assumptions
    # (Symbol("kp", positive=True) given the range [-1, 1]) would let sympy decide signs the
    # range does not, so every symbol is replaced by a plain one of the same name.
    plain = plain_symbols([*f, *f.values(), *equilibrium, *equilibrium.values(), *(parameters or {})])
    f = {plain.get(x, x): fx.xreplace(plain) for x, fx in f.items()}
    equilibrium = {plain.get(x, x): v.xreplace(plain) if isinstance(v, sp.Basic) else v for x, v in equilibrium.items()}
    if parameters:
        parameters = {plain.get(p, p): r for p, r in parameters.items()}
    f = exact_field(f)
    xs = list(f)
    try:
        at_eq = {x: exact_value(equilibrium[x]) for x in xs}
        param_domain = Domain.of(parameters) if parameters else None
    except (TypeError, ValueError) as err:
        return done(Verdict.UNKNOWN, "linearization", detail=str(err))
    radius = 1e-9
    box = {s: (float(lo), float(hi)) for s, (lo, hi) in (param_domain.float_bounds() if param_domain else {}).items()}
    try:
        for x in xs:
            lo, hi = constant_interval(at_eq[x])
            box[x] = (lo - radius * (1 + abs(lo)), hi + radius * (1 + abs(hi)))
        smooth = {x: specialize(fx, box) for x, fx in f.items()}
    except UnsupportedExpression as err:
        return done(Verdict.UNKNOWN, "linearization", detail=str(err))
    except Undecided as err:
        return done(Verdict.UNKNOWN, "linearization", detail=f"the field is not smooth at the equilibrium ({err})")
    # f(x*) = 0, decided by certified signs (a disguised zero is not "nonzero").
    for x, fx in smooth.items():
        r = fx.xreplace(at_eq)
        if r.free_symbols:  # depends on parameters: zero for all of them, or a value where it is not
            if sp.expand(r) == 0:
                continue
            nonzero = (find_point(sp.Or(r > 0, r < 0), param_domain, max_boxes=50_000, deadline=5.0)
                       if param_domain is not None and r.free_symbols <= set(param_domain.symbols) else None)
            if nonzero is not None and nonzero.status == "empty":
                continue
            if nonzero is not None and nonzero.status == "witness":
                return done(Verdict.REFUTED, "certified evaluation",
                            detail=f"not an equilibrium: d{x.name}/dt = {sp.sstr(r)} ≠ 0 at a parameter value",
                            counterexample={**{k.name: str(v) for k, v in at_eq.items()}, **(nonzero.witness or {})})
            return done(Verdict.UNKNOWN, "certified evaluation",
                        detail=f"cannot decide whether d{x.name}/dt = {sp.sstr(r)} vanishes at the equilibrium")
        s = sign(r)
        if s is None:
            return done(Verdict.UNKNOWN, "certified evaluation",
                        detail=f"cannot decide the sign of d{x.name}/dt = {sp.sstr(r)} at the equilibrium")
        if s != 0:
            return done(Verdict.REFUTED, "certified evaluation",
                        detail=f"not an equilibrium: d{x.name}/dt = {sp.sstr(r)} ≠ 0",
                        counterexample={k.name: str(v) for k, v in at_eq.items()})
    J = sp.Matrix([[sp.diff(fx, x) for x in xs] for fx in smooth.values()]).xreplace(at_eq)
    if J.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
        return done(Verdict.UNKNOWN, "linearization", detail="the Jacobian is not finite at the equilibrium")
    s = sp.Symbol("s")
    poly = sp.Poly(J.charpoly(s).as_expr(), s)
    ok, _, witness = hurwitz(poly, param_domain)
    extra: dict[str, Any] = {}
    if J.free_symbols:  # parameters left in the Jacobian: the exact test decides, no numbers to show
        eig_text = f"depending on {', '.join(sorted(str(p) for p in J.free_symbols))}"
    else:
        eig = np.linalg.eigvals(np.array(J.evalf(30).tolist(), dtype=float))
        eig_text = ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" for e in sorted(eig, key=lambda e: (e.real, e.imag)))
        extra = {"eigenvalues": [[float(e.real), float(e.imag)] for e in eig]}
    method = "exact Routh–Hurwitz on the Jacobian"
    if ok is True:
        return done(Verdict.PROVED, method, detail=f"eigenvalues ≈ {eig_text}", extra=extra)
    if ok is False:
        where = f" at {', '.join(f'{k} = {v}' for k, v in witness.items())}" if witness else ""
        return done(Verdict.REFUTED, method,
                    detail=f"the Jacobian is not Hurwitz{where}: eigenvalues ≈ {eig_text} (a root with Re ≥ 0)",
                    counterexample={"eigenvalues": eig_text, **(witness or {})}, extra=extra)
    return done(Verdict.UNKNOWN, "Routh–Hurwitz",
                detail=f"the sign of a Hurwitz minor is undecided; eigenvalues ≈ {eig_text}", extra=extra)


# --- Lyapunov decrease ----------------------------------------------------------------------------------
def _second_order_discharger(g: Any, symbols: tuple[sp.Symbol, ...], equilibrium: dict[sp.Symbol, Any]):  # type: ignore[no-untyped-def]
    """Boxes around the equilibrium where g ≤ 0 follows from g(x*) = 0, ∇g(x*) = 0 (exact) and an
    interval Hessian that is negative definite on the box (Taylor with the mean-value Hessian)."""
    center = np.array([float(sp.N(equilibrium.get(s, 0), 20)) for s in symbols])

    def discharge(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.bool_]:
        done = prove_nonpositive(g, symbols, lo, hi)
        holds = np.flatnonzero(np.all((lo <= center) & (center <= hi), axis=1) & ~done)
        for k in holds[:8]:
            box = {s: (float(lo[k, j]), float(hi[k, j])) for j, s in enumerate(symbols)}
            try:
                smooth = specialize(g, box)
            except Undecided:
                continue
            at = {s: equilibrium.get(s, 0) for s in symbols}
            if sp.simplify(smooth.subs(at)) != 0:
                continue
            grad = [sp.diff(smooth, s) for s in symbols]
            if any(sp.simplify(gr.subs(at)) != 0 for gr in grad):
                continue
            n = len(symbols)
            Hlo, Hhi = np.zeros((n, n)), np.zeros((n, n))
            try:
                for i in range(n):
                    for j in range(i, n):
                        a, b = interval_value(sp.diff(grad[i], symbols[j]), symbols, lo[k:k + 1], hi[k:k + 1])
                        Hlo[i, j] = Hlo[j, i] = a[0]
                        Hhi[i, j] = Hhi[j, i] = b[0]
            except UnsupportedExpression:
                continue
            done[k] = negative_definite_hull(Hlo, Hhi)
        return done

    return discharge


def lyapunov_decrease(V: Any, f: Field, level: Any, epsilon: Any, domain: Domain,
                      equilibrium: dict[sp.Symbol, Any], claim: str = "V decreases exponentially on {V <= c}",
                      **budget: Any) -> Result:
    """V̇ ≤ −ε·V on {V ≤ c} ∩ D: the sublevel set is positively invariant and V decays at rate ε."""
    start = time.perf_counter()
    bounds = domain.float_bounds()
    try:
        certificate = sector_lyapunov(V, f, level, epsilon, equilibrium, bounds)
    except (NotApplicable, UnsupportedExpression, TypeError, ValueError, ZeroDivisionError) as err:
        certificate = {"proved": False, "detail": str(err)}
    if certificate["proved"]:
        return Result(claim, Verdict.PROVED, "parameter-dependent quadratic certificate (sectors, S-procedure, exact "
                      "LDLᵀ)", detail=certificate["detail"], seconds=time.perf_counter() - start)
    # V̇ = ∇V·f is the derivative of V along solutions only where V is C¹: every point where it
    # may not be (a kink, the cut of a wrap) must lie outside the sublevel set.
    singular = singular_sets(V)
    if singular is None or any(find_point(sp.And(V <= level, S), domain, max_boxes=50_000, deadline=10.0,
                                          falsify_samples=0).status != "empty" for S in singular):
        return Result(claim, Verdict.UNKNOWN, "interval branch-and-bound (not applicable)",
                      detail=f"V is not proved C¹ on {{V <= c}} (no certificate: {certificate['detail']})",
                      seconds=time.perf_counter() - start)
    g = lie_derivative(V, f) + epsilon * V
    outcome = find_point(sp.And(V <= level, g > 0), domain,
                         discharge=_second_order_discharger(g, domain.symbols, equilibrium), **budget)
    base = "interval branch-and-bound + second-order certificate at the equilibrium"
    if outcome.status == "empty":
        return Result(claim, Verdict.PROVED, base, boxes=outcome.boxes, depth=outcome.depth,
                      seconds=time.perf_counter() - start)
    if outcome.status == "witness":
        return Result(claim, Verdict.REFUTED, outcome.method, counterexample=outcome.witness,
                      detail="V̇ + εV > 0 at a verified state of the sublevel set", boxes=outcome.boxes,
                      seconds=time.perf_counter() - start)
    return Result(claim, Verdict.UNKNOWN, base, boxes=outcome.boxes, depth=outcome.depth,
                  undecided_fraction=outcome.undecided_fraction, seconds=time.perf_counter() - start)
