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
3. the quadratic with a linear decrease;
4. a polynomial W of degree 4, then 6, in the scaled offsets from x*, fitted by a linear program
   (scipy's HiGHS, no extra dependency): Ẇ + λW ≤ −η|z|² and W ≥ δ|z|² at sampled states of
   B ∖ S, η maximized. Both constraints are linear in W's coefficients because the closed-loop
   field is evaluated at the samples. The coefficients are rounded to exact rationals, and the
   candidate is verified; when the proof refutes it at a state, that state and a cloud of its
   neighbours join the samples and the LP is solved again (counterexample-guided, a few rounds).
   This is what the saturated and braking-filtered laws need: no quadratic proves them far from x*.

A candidate that fails is reported with the verified state where it fails (counterexample-guided:
the next candidate, or a smaller rate, is tried).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
import sympy as sp

from btlang.check import Checker
from btlang.check.contracts import Contracts
from btlang.errors import BtlangError
from btlang.lang.printer import to_source
from btlang.lang.spec import FtsSpec, Region, Spec, SwitchingRegion, TreeNode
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
    exits: bool = False
    hopeless: str | None = None  # the contract's own claim that failed, whatever the certificate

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
            return f"fts(from = {self.start_text}, certificate = {V}, {best.form} = {value}{', exits' * self.exits})"
        return (f"fts: {{from: {self.start_text}, certificate: {V}, {best.form}: {value}"
                f"{', exits: true' * self.exits}}}")


def certify(spec: Spec, leaf_name: str, seed: int = 0, deadline: float = 180.0, start: str | None = None,
            exits: bool = False, progress: Callable[[str], None] | None = None) -> Certified:
    """Certificates for ``leaf_name`` from B = the region named ``start``, else its contract's B,
    else the tree's start set B₀; each candidate verified by the contract proof of `check`. With
    ``exits``, the contract is the weaker "reaches S or leaves B" (no invariance of B).
    ``progress`` is told what is being done: the search, then each candidate as its proof starts."""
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
    if progress is not None:
        progress("the leaf's equilibrium")
    states = [st for st in spec.states.values() if not st.cost]
    symbols = [st.symbol for st in states]
    x_star = _equilibrium(checker, field_all, symbols, target, seed)
    out = Certified(leaf_name, start_text, {st.name: float(v) for st, v in zip(states, x_star)}, exits=exits)
    angles = [st.angle for st in states]

    contracts = Contracts(checker)

    def verify(form: str, certificate: Any, value: Any) -> Result:
        if progress is not None:
            progress(f"proving candidate {len(out.attempts) + 1} ({form} = {sp.sstr(value)[:12]})")
        contract = FtsSpec(Region(B), certificate, value if form == "decrease" else None,
                           rate=value if form == "rate" else None, exits=exits)
        result = contracts.prove(node, contract)  # the very proof `check` runs
        out.attempts.append(Attempt(form, certificate, value, result))
        if result.verdict is Verdict.REFUTED and not result.method.startswith("V"):
            # B meets the failure region or is not invariant: no certificate can help.
            out.hopeless = result.method.split(":")[0]
        return result

    V = _quadratic(field_all, symbols, x_star, angles)
    for form, certificate in (("rate", V), ("decrease", sp.sqrt(V)), ("decrease", V)):
        if time.perf_counter() - start_clock > deadline or out.hopeless:
            break  # (a proved form does not stop the others: the shortest proved τ is kept)
        for value in _values(checker, field_all, certificate, form, B, target, seed):
            result = verify(form, certificate, value)
            if result.verdict is Verdict.PROVED or time.perf_counter() - start_clock > deadline or out.hopeless:
                break
    if out.best is None and not out.hopeless:
        polynomial = PolynomialFit(checker, node, symbols, x_star, angles, B, target, seed)
        for degree in (4, 6):
            if out.best is not None or time.perf_counter() - start_clock > deadline:
                break
            polynomial.search(degree, verify, start_clock + deadline)
    out.seconds = time.perf_counter() - start_clock
    return out


CEGIS_ROUNDS = 8          # LP solves per degree and rate
POOL_SAMPLES = 100_000    # states where each LP solution is tried in floats before a proof
MAX_VIOLATIONS = 2000     # of those, the worst that join the LP's samples
FIT_SAMPLES = 6000        # sampled states of B ∖ S the first LP sees
NEIGHBOURS = 400          # states added around each refuting state
COEFFICIENT_BOUND = 100.0  # |c_m| ≤ this: keeps the LP bounded and the rounded W tame


class PolynomialFit:
    """A polynomial ranking certificate W(z) = Σ_m c_m z^m, 2 ≤ |m| ≤ degree, z the offsets from x*
    scaled by the domain's half-widths (angles wrapped), fitted by a linear program on sampled
    states of B ∖ S and refined on the states where its proof fails. Floats and guesses live here
    only; the proof is `check`'s."""

    def __init__(self, checker: Checker, node: TreeNode, symbols: list[Any], x_star: np.ndarray,
                 angles: list[bool], B: Any, target: Any, seed: int):
        from btlang.regions.dispatch import vectorize_predicate

        assert checker.domain is not None
        self.checker, self.node, self.seed = checker, node, seed
        names = list(checker.domain.symbols)
        self.columns = [names.index(s) for s in symbols]
        self.angles = angles
        lo, hi = checker.domain.float_box
        half = [(hi[k] - lo[k]) / 2 for k in self.columns]
        # Exact scales (3 significant digits) so that the certificate is a plain polynomial in the spec.
        self.scale = [sp.Rational(f"{h:.3g}") if np.isfinite(h) and h > 0 else sp.Integer(1) for h in half]
        self.centre = [sp.Rational(f"{v:.6g}") if abs(v) > 1e-12 else sp.Integer(0) for v in x_star]
        self.outside = sp.And(B, sp.Not(target))
        self.inside_fn = vectorize_predicate(names, self.outside)
        self.lo, self.hi = lo, hi
        sim = checker.simulator()
        controller = node.controller

        def field(X: np.ndarray) -> np.ndarray:
            return sim.plant(X, sim.inputs(X, np.full(len(X), -1), only=controller))

        self.field = field
        self.X = checker.sample(self.outside, FIT_SAMPLES, seed + 21)
        # A denser pool to look for violations between LP rounds: the decrease is worst on the
        # controller's kinks (a saturation switching on), thin sets the LP's samples straddle.
        self.pool = checker.sample(self.outside, POOL_SAMPLES, seed + 22)
        self.margin = 0.0
        self.f = checker.field_under(controller, with_cost=True)
        self.names = names
        d = [sp.atan2(sp.sin(s - c), sp.cos(s - c)) if a else s - c for s, c, a in zip(symbols, self.centre, angles)]
        self.z = [di / h for di, h in zip(d, self.scale)]

    def _scaled(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """z at the states and ż = (dz/dx) f: the wrapped angle's derivative is the angle's."""
        centre = np.array([float(c) for c in self.centre])
        scale = np.array([float(h) for h in self.scale])
        D = X[:, self.columns] - centre
        for k, a in enumerate(self.angles):
            if a:
                D[:, k] = np.arctan2(np.sin(D[:, k]), np.cos(D[:, k]))
        with np.errstate(all="ignore"):
            F = self.field(X)[:, self.columns]
        return D / scale, F / scale

    def _fit(self, monomials: list[tuple[int, ...]], rate: float) -> np.ndarray | None:
        """Coefficients with Ẇ + λW + η|z|² ≤ 0 and W ≥ |z|²/100 at the samples, η maximized (≤ 1)."""
        Z, Zdot = self._scaled(self.X)
        ok = np.all(np.isfinite(Z), axis=1) & np.all(np.isfinite(Zdot), axis=1)
        Z, Zdot = Z[ok], Zdot[ok]
        if len(Z) == 0:
            return None
        powers = np.array(monomials)  # (m, n)
        Phi = np.prod(Z[:, None, :] ** powers[None, :, :], axis=2)
        dPhi = np.zeros_like(Phi)
        for k in range(Z.shape[1]):
            lowered = powers.copy()
            lowered[:, k] = np.maximum(lowered[:, k] - 1, 0)
            dPhi += powers[None, :, k] * np.prod(Z[:, None, :] ** lowered[None, :, :], axis=2) * Zdot[:, k:k + 1]
        r2 = np.sum(Z ** 2, axis=1)
        # Rows scaled to unit size: states far from x* would otherwise dominate the LP's tolerances.
        w = 1.0 / np.maximum(np.abs(dPhi + rate * Phi).max(axis=1), 1e-12)
        A_decrease = np.hstack([(dPhi + rate * Phi) * w[:, None], (r2 * w)[:, None]])
        v = 1.0 / np.maximum(np.abs(Phi).max(axis=1), 1e-12)
        A_positive = np.hstack([-Phi * v[:, None], np.zeros((len(Z), 1))])
        A = np.vstack([A_decrease, A_positive])
        b = np.concatenate([np.zeros(len(Z)), -0.01 * r2 * v])
        cost = np.zeros(len(monomials) + 1)
        cost[-1] = -1.0
        bounds = [(-COEFFICIENT_BOUND, COEFFICIENT_BOUND)] * len(monomials) + [(None, 1.0)]
        res = scipy.optimize.linprog(cost, A_ub=A, b_ub=b, bounds=bounds, method="highs")
        if res.status != 0 or -res.fun <= 0:
            return None  # no W of this degree decreases at every sample with a margin
        self.margin = float(-res.fun)
        return np.asarray(res.x[:-1])

    def _expression(self, monomials: list[tuple[int, ...]], c: np.ndarray) -> Any:
        """W with coefficients rounded to 6 significant digits (exact rationals): 3 digits can break a
        margin of 1 % of the largest coefficient."""
        top = float(np.max(np.abs(c))) or 1.0
        terms = []
        for m, cm in zip(monomials, c):
            if abs(cm) > 1e-6 * top:
                terms.append(sp.Rational(f"{cm:.6g}") * sp.Mul(*[zk ** e for zk, e in zip(self.z, m)]))
        return sp.Add(*terms)

    def _add_neighbours(self, point: dict[str, Any]) -> None:
        """The refuting state and a cloud around it (2 % of the domain's widths), kept in B ∖ S."""
        assert self.checker.domain is not None
        x0 = np.array([float(point.get(s.name, 0.0)) for s in self.checker.domain.symbols])
        width = np.where(np.isfinite(self.hi - self.lo), self.hi - self.lo, 1.0)
        rng = np.random.default_rng(self.seed + len(self.X))
        cloud = np.clip(x0 + rng.normal(0.0, 0.02, (NEIGHBOURS, len(x0))) * width, self.lo, self.hi)
        cloud = np.vstack([x0[None, :], cloud])
        for j, st in enumerate(self.checker.spec.states.values()):
            if st.cost:
                cloud[:, j] = x0[j]
        with np.errstate(all="ignore"):
            keep = np.broadcast_to(np.asarray(self.inside_fn(*cloud.T), dtype=bool), (len(cloud),))
        self.X = np.vstack([self.X, cloud[keep]])

    def _violations(self, W: Any, rate: Any) -> np.ndarray:
        """States of the pool where Ẇ + λW ≥ 0 in floats, worst first (a guess: only steers the LP)."""
        from region_checker.vector_field import lie_derivative

        fn = sp.lambdify(self.names, lie_derivative(W, self.f) + rate * W, modules="numpy", cse=True)
        with np.errstate(all="ignore"):
            values = np.broadcast_to(np.asarray(fn(*self.pool.T), dtype=float), (len(self.pool),))
        bad = np.flatnonzero(~(values < 0))
        return self.pool[bad[np.argsort(-np.nan_to_num(values[bad], nan=np.inf))][:MAX_VIOLATIONS]]

    def search(self, degree: int, verify: Any, deadline: float) -> None:
        """Per rate: LP, then violations in a dense pool join the samples until there are none,
        then the proof; a refuting state joins them too."""
        n = len(self.columns)
        monomials = [m for m in _exponents(n, degree) if sum(m) >= 2]
        for rate in (0.2, 0.1, 0.05):
            value = sp.Rational(f"{rate:.3g}") * sp.Rational(9, 10)  # the LP's rate, less a margin
            for _ in range(CEGIS_ROUNDS):
                if time.perf_counter() > deadline:
                    return
                c = self._fit(monomials, rate)
                if c is None:
                    break
                W = self._expression(monomials, c)
                bad = self._violations(W, value)
                if len(bad):
                    self.X = np.vstack([self.X, bad])
                    continue
                result = verify("rate", W, value)
                if result.verdict is Verdict.PROVED:
                    return
                if result.verdict is not Verdict.REFUTED or not result.counterexample:
                    break
                self._add_neighbours(result.counterexample)


def _exponents(n: int, degree: int) -> list[tuple[int, ...]]:
    """Every exponent tuple of n variables with total degree ≤ degree."""
    if n == 0:
        return [()]
    return [(k,) + rest for k in range(degree + 1) for rest in _exponents(n - 1, degree - k)]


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
    from btlang.regions.dispatch import vectorize_predicate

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
