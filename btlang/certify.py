"""`btlang certify`: find a ranking certificate for one leaf, then verify it exactly as `check` does.

Synthesis is a search that may use floating point and guesses; verification is the sound part,
and it is the same code `btlang check` runs on the contract (:mod:`btlang.check.contracts`), so
the spec that carries the certificate needs no optimizer to be checked. Candidates, cheapest
first (each verified, the shortest proved τ kept):

1. the quadratic V = (x − x*)ᵀP(x − x*) from the Lyapunov equation AᵀP + PA = −I of the leaf's
   linearization at an equilibrium x* inside its success region (found by root finding from
   sampled states of S), as an exponential certificate (rate λ, bisected);
2. its square root, a distance-like V, with a linear decrease ε (saturated laws: far from x* the
   field is bounded, so V̇ is bounded away from 0 while V grows linearly);
3. the quadratic with a linear decrease.

A candidate that fails is reported with the verified state where it fails (counterexample-guided:
the next candidate, or a smaller rate, is tried).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
import sympy as sp

from btlang.check import Checker
from btlang.errors import BtlangError
from btlang.printer import to_source
from btlang.spec import FtsSpec, Region, Spec, SwitchingRegion, TreeNode
from region_checker import Result, Verdict


class CertifyError(BtlangError):
    """The leaf cannot be certified as asked (no closed-form controller, no equilibrium, ...)."""

    kind = "btlang certify"


@dataclass
class Attempt:
    form: str  # "rate" or "decrease"
    certificate: Any
    value: Any
    result: Result


@dataclass
class Certified:
    leaf: str
    start_text: str
    equilibrium: dict[str, float]
    attempts: list[Attempt] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def best(self) -> Attempt | None:
        proved = [a for a in self.attempts if a.result.verdict is Verdict.PROVED]
        return min(proved, key=lambda a: a.result.extra["tau"]) if proved else None

    def clause(self, fmt: str) -> str:
        """The contract to add, in the spec's own format."""
        best = self.best
        assert best is not None
        V, value = to_source(best.certificate), to_source(best.value)
        if fmt == "bt":
            return f"fts(from = {self.start_text}, certificate = {V}, {best.form} = {value})"
        return f"fts: {{from: {self.start_text}, certificate: {V}, {best.form}: {value}}}"


def certify(spec: Spec, leaf_name: str, seed: int = 0, deadline: float = 60.0, start: str | None = None) -> Certified:
    """Certificates for ``leaf_name`` from B = the region named ``start``, else its contract's B,
    else the tree's start set B₀; each candidate verified by the contract proof of `check`."""
    start_clock = time.perf_counter()
    try:
        node = spec.node(leaf_name)
    except KeyError:
        raise CertifyError(f"there is no leaf '{leaf_name}'; the actions are: "
                           + ", ".join(n.name for n in spec.leaves if n.kind == "action")) from None
    if node.kind != "action":
        raise CertifyError(f"'{leaf_name}' is a condition: it runs no controller, so it has nothing to certify")
    checker = Checker(spec, seed=seed)
    if checker.domain is None:
        raise CertifyError("give every state a bound (or a guarantees.domain) so that claims can be decided")
    field_all = checker.field_under(node.controller, with_cost=True)
    if not field_all:
        raise CertifyError(f"the controller of '{leaf_name}' has no closed form (a learned leaf): there is no "
                           "field to differentiate")
    if start is not None:
        if start not in spec.regions:
            raise CertifyError(f"--from names no region: '{start}'; the regions are: " + ", ".join(spec.regions))
        B, start_text = spec.regions[start], start
    else:
        B, start_text = _start_set(spec, node, checker)
    target = _target(node)
    states = [st for st in spec.states.values() if not st.cost]
    symbols = [st.symbol for st in states]
    x_star = _equilibrium(checker, field_all, symbols, target, seed)
    out = Certified(leaf_name, start_text, {st.name: float(v) for st, v in zip(states, x_star)})
    V = _quadratic(field_all, symbols, x_star, [st.angle for st in states])
    for form, certificate in (("rate", V), ("decrease", sp.sqrt(V)), ("decrease", V)):
        if time.perf_counter() - start_clock > deadline:
            break
        for value in _values(checker, field_all, certificate, form, B, target, seed):
            contract = FtsSpec(Region(B), certificate, value if form == "decrease" else None,
                               rate=value if form == "rate" else None)
            result = checker._fts(node, contract)  # noqa: SLF001 - the very proof `check` runs
            out.attempts.append(Attempt(form, certificate, value, result))
            if result.verdict is Verdict.PROVED or time.perf_counter() - start_clock > deadline:
                break
    out.seconds = time.perf_counter() - start_clock
    return out


def _start_set(spec: Spec, node: TreeNode, checker: Checker) -> tuple[Any, str]:
    """B: the leaf's current contract's, else the tree's start set B₀."""
    if node.fts is not None:
        doc_node = _document_leaf(spec.source.document.tree, node.name)
        return node.fts.start.predicate, str(doc_node.fts.from_) if doc_node is not None else to_source(
            node.fts.start.predicate)
    g = spec.guarantees
    if g is None or g.unsafe is None:
        raise CertifyError(f"leaf '{node.name}' has no fts contract to take B from, and the spec names no unsafe "
                           "region: give the contract's `from`, or guarantees.unsafe")
    doc_g = spec.source.document.guarantees
    text = str(doc_g.from_) if doc_g is not None and doc_g.from_ is not None else f"not {g.unsafe}"
    return checker.start_set(), text


def _document_leaf(node: Any, name: str) -> Any:
    for attr in ("sequence", "fallback"):
        for child in getattr(node, attr, ()):
            found = _document_leaf(child, name)
            if found is not None:
                return found
    return node if getattr(node, "action", None) == name else None


def _target(node: TreeNode) -> Any:
    success = node.success
    return success.inner.predicate if isinstance(success, SwitchingRegion) else success.predicate  # type: ignore[union-attr]


def _equilibrium(checker: Checker, f: dict[Any, Any], symbols: list[Any], target: Any, seed: int) -> np.ndarray:
    """A root of the leaf's field inside its success region, from sampled states of it."""
    assert checker.domain is not None
    from btlang.dispatch import vectorize_predicate

    names = list(checker.domain.symbols)
    residual = sp.lambdify(names, [f[s] for s in symbols], modules="numpy")
    inside = vectorize_predicate(names, target)
    index = [names.index(s) for s in symbols]
    starts = checker.sample(target, 16, seed)
    for x0 in starts:
        def fun(z: np.ndarray, x0: np.ndarray = x0) -> np.ndarray:
            x = x0.copy()
            x[index] = z
            return np.asarray(residual(*x), dtype=float)

        sol = scipy.optimize.root(fun, x0[index])
        if sol.success and np.all(np.isfinite(sol.x)):
            x = x0.copy()
            x[index] = sol.x
            if bool(np.asarray(inside(*x))) and float(np.max(np.abs(fun(sol.x)))) < 1e-9:
                return np.asarray(sol.x, dtype=float)
    raise CertifyError("no equilibrium of the leaf's field found inside its success region: a ranking "
                       "certificate from its linearization needs one (write the certificate by hand)")


def _quadratic(f: dict[Any, Any], symbols: list[Any], x_star: np.ndarray, angles: list[bool]) -> Any:
    """dᵀPd from AᵀP + PA = −I at x*, P rounded to 4 significant digits (exact rationals)."""
    at = {s: float(v) for s, v in zip(symbols, x_star)}
    A = np.array([[float(sp.diff(f[si], sj).subs(at)) for sj in symbols] for si in symbols])
    if not np.all(np.linalg.eigvals(A).real < 0):
        raise CertifyError("the leaf's linearization at its equilibrium is not Hurwitz: no quadratic certificate")
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(len(symbols)))
    L = np.linalg.cholesky((P + P.T) / 2)  # P = LLᵀ: V = Σ_k (column k of L · d)², a sum of squares
    n = len(symbols)
    centre = [sp.Rational(f"{v:.6g}") if abs(v) > 1e-12 else sp.Integer(0) for v in x_star]
    d = [sp.atan2(sp.sin(s - c), sp.cos(s - c)) if angle else s - c for s, c, angle in zip(symbols, centre, angles)]
    # Rounded to 4 significant digits, exact rationals: still a sum of squares, so V ≥ 0 by its form
    # (and intervals see it), positive definite while the rounded L stays nonsingular.
    L_exact = [[sp.Rational(f"{L[i, k]:.4g}") if abs(L[i, k]) > 1e-12 else sp.Integer(0) for k in range(n)]
               for i in range(n)]
    if sp.Matrix(L_exact).det() == 0:
        raise CertifyError("the rounded Lyapunov factor is singular")
    return sp.Add(*[sp.Add(*[L_exact[i][k] * d[i] for i in range(n)]) ** 2 for k in range(n)])


def _values(checker: Checker, f: dict[Any, Any], V: Any, form: str, start: Any, target: Any, seed: int) -> list[Any]:
    """Rates or decreases to try, largest first, estimated from sampled states of B ∖ S (a guess,
    halved on each failure; the proof decides)."""
    from region_checker.vector_field import lie_derivative

    assert checker.domain is not None
    names = list(checker.domain.symbols)
    X = checker.sample(sp.And(start, sp.Not(target)), 2000, seed + 1)
    if len(X) == 0:
        return [sp.Rational(1, 2)]
    Vdot = sp.lambdify(names, lie_derivative(V, f), modules="numpy")
    Vf = sp.lambdify(names, V, modules="numpy")
    with np.errstate(all="ignore"):
        vd = np.broadcast_to(np.asarray(Vdot(*X.T), dtype=float), (len(X),))
        vv = np.broadcast_to(np.asarray(Vf(*X.T), dtype=float), (len(X),))
        ratio = -vd / vv if form == "rate" else -vd
    ratio = ratio[np.isfinite(ratio)]
    if len(ratio) == 0 or np.min(ratio) <= 0:
        # V does not decrease at a sampled state: one attempt with a tiny value, so that the proof
        # reports the failure at a state it has verified.
        return [sp.Rational(1, 1000)]
    guess = float(np.min(ratio))
    return [sp.Rational(f"{guess * k:.2g}") for k in (0.9, 0.5, 0.25, 0.1)]
