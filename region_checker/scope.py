"""What a proof over the domain box covers: the coordinates it assumes stay in the box.

Every claim region_checker proves is about the states of the exact box D. A proof about
solutions (invariance, a decrease along solutions, a composition of such proofs) holds for a
solution only while the solution is in D — unless what the proof reads does not change when a
coordinate leaves D. For each coordinate s that the proof reads, one of three things holds:

1. **bounded**: the proof's invariant set A = {h ≥ 0} has conjuncts that bound s within D's
   bounds (exactly, by their constants, or by linear conjuncts whose other coordinates it bounds
   so), or lies strictly inside them (A ∩ {s ≥ hi} = A ∩ {s ≤ lo} = ∅, proved). A solution that stays in A — which is what the proof shows — never
   leaves s's bounds;
2. **saturated**: every expression the proof reads uses s only through atoms whose value beyond
   a bound is the value at the bound: thresholds s ⋈ c and |s| ⋈ c with lo < ±c < hi (exactly),
   and q ⋈ c with
   {q ≤ c} an ellipsoid whose extent in s lies strictly inside (lo, hi) (the LQR level set of a
   goal region, exact algebra). A state outside D in s then reads exactly what its projection
   onto D reads, and the proof covers it;
3. otherwise the proof holds *provided s stays in [lo, hi]*: an :class:`Assumption` the result
   carries until a proved check discharges it. It is never a pass on its own.

A periodic coordinate (an angle) is one point of the circle only for what reads it 2π-periodically:
such a proof covers every value of it, and it needs nothing. An expression that reads it otherwise
(cos(θ/2), θ > 4, a law's branch on θ ≥ −4) tells θ from θ + 2π, while the box takes θ in
[−π, π] and the loop does not wrap it: the proof then holds *provided θ stays in [−π, π]*, the
same assumption as a bounded coordinate's, discharged the same way.

:func:`widen` is the third tool: in negation normal form a predicate is monotone in its atoms,
so setting every atom that reads s to *true* gives a superset that does not read s at all. A set
claim proved for the widened predicate holds for every value of s, inside D or not.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from typing import Any

import sympy as sp

from region_checker.evaluate import positive_definite
from region_checker.regularity import periodic_in
from region_checker.exact import rationalized, sign
from region_checker.domain import Domain
from region_checker.search import find_point
from region_checker.verdict import Assumption

_RELATIONS = (sp.LessThan, sp.StrictLessThan, sp.GreaterThan, sp.StrictGreaterThan)


def domain_assumption(s: sp.Symbol, domain: Domain) -> Assumption:
    """"s stays in [lo, hi]", keyed by the coordinate and its exact bounds."""
    j = domain.symbols.index(s)
    key = f"domain:{s.name}:{domain.lower[j]}:{domain.upper[j]}"
    if domain.periodic and domain.periodic[j]:
        return Assumption("domain", key, f"{s.name} stays in [−π, π] (an expression the proof reads is not proved "
                                         f"2π-periodic in the angle {s.name})")
    return Assumption("domain", key, f"{s.name} stays in [{_shown(domain.lower[j])}, {_shown(domain.upper[j])}]")


def _shown(bound: Any) -> str:
    """A bound as a short decimal when that is the bound exactly (-2, 0.7), else as the float that
    reads back to it: a slice [−π, π + 10⁻⁹] must not read as [−π, π]."""
    short = f"{float(bound):g}"
    exact = bound if getattr(bound, "is_Rational", False) else sp.nsimplify(bound)
    return short if sp.Rational(short) == exact else repr(float(bound))


@functools.lru_cache(maxsize=1024)
def ellipsoid_extent(q: Any, s: sp.Symbol) -> tuple[Any, Any] | None:
    """Exact bounds [a, b] on s over the whole set {q ≤ 0}, for every value of every other
    coordinate, when q is a quadratic polynomial with a positive definite Hessian in s and its
    other generators (other symbols, or terms such as wrap(θ) that do not contain s, each taken as
    a free real: a superset of what they can be); None when q is not one, or the set is empty.

    q = (z − z₀)ᵀP(z − z₀) + q(z₀) with z₀ = −P⁻¹b/2, so on {q ≤ 0} the s-coordinate lies within
    √(−q(z₀)·(P⁻¹)_ss) of z₀_s: exact rational arithmetic, no rounding."""
    if any(isinstance(n, sp.Piecewise | sp.Abs | sp.Min | sp.Max | sp.sign) and s in n.free_symbols
           for n in sp.preorder_traversal(q)):
        return None
    q = rationalized(sp.expand(q))
    try:
        poly = sp.Poly(q)
    except (sp.PolynomialError, sp.GeneratorsNeeded):
        return None
    gens = list(poly.gens)
    if s not in gens or any(g != s and s in g.free_symbols for g in gens) or poly.total_degree() != 2:
        return None
    if any(not c.is_Rational for c in poly.coeffs()):
        return None
    z = [sp.Dummy() for _ in gens]
    e = poly.as_expr().xreplace(dict(zip(gens, z)))
    P = sp.Matrix(len(z), len(z), lambda i, j: sp.Rational(1, 2) * sp.diff(e, z[i], z[j]))
    if not positive_definite([[P[i, j] for j in range(len(z))] for i in range(len(z))]):
        return None
    b = sp.Matrix([sp.diff(e, zi).xreplace({zk: 0 for zk in z}) for zi in z])
    Pinv = P.inv()
    z0 = -Pinv * b / 2
    depth = -e.xreplace({zk: z0[k] for k, zk in enumerate(z)})
    if depth < 0:
        return None  # {q ≤ 0} is empty: nothing to bound (and nothing gained)
    k = gens.index(s)
    r = sp.sqrt(depth * Pinv[k, k])
    return z0[k] - r, z0[k] + r


def threshold_atom(lhs: Any, rhs: Any, s: sp.Symbol, inside: Callable[[Any], bool]) -> bool:
    """s ⋈ c with c inside the bounds: beyond a bound it has the value it has at the bound."""
    return (lhs == s and inside(rhs)) or (rhs == s and inside(lhs))


def abs_threshold_atom(lhs: Any, rhs: Any, s: sp.Symbol, inside: Callable[[Any], bool]) -> bool:
    """|s| ⋈ c with −c and c inside the bounds: false (or true) at both bounds and beyond them."""
    return (lhs == sp.Abs(s) and inside(rhs) and inside(-rhs)) or (rhs == sp.Abs(s) and inside(lhs) and inside(-lhs))


def ellipsoid_atom(lhs: Any, rhs: Any, s: sp.Symbol, inside: Callable[[Any], bool]) -> bool:
    """The atom's set or its complement is {q ≤ 0}, an ellipsoid whose extent in s lies inside
    the bounds: the atom is constant at and beyond them, whatever the other coordinates are."""
    for q in (lhs - rhs, rhs - lhs):
        extent = ellipsoid_extent(q, s)
        if extent is not None and inside(extent[0]) and inside(extent[1]):
            return True
    return False


# The atoms through which reading a coordinate needs no bound on it (each one a rule a test can
# switch off to show what rests on it).
SATURATING_ATOMS: tuple[Callable[..., bool], ...] = (threshold_atom, abs_threshold_atom, ellipsoid_atom)


def saturated(s: sp.Symbol, exprs: Iterable[Any], lower: Any, upper: Any) -> bool:
    """Does every expression read ``s`` only through atoms whose value beyond a bound is the
    value at the bound (:data:`SATURATING_ATOMS`)? Then a state beyond the bound reads what its
    projection onto the bound reads."""
    def inside(c: Any) -> bool:
        return bool(c.is_number) and sign(c - lower) == 1 and sign(upper - c) == 1

    def saturating(node: Any) -> bool:
        if not isinstance(node, _RELATIONS) or s not in node.free_symbols:
            return False
        return any(rule(node.lhs, node.rhs, s, inside) for rule in SATURATING_ATOMS)

    def read_elsewhere(node: Any) -> bool:
        # A walk of the expression as written: replacing the atoms by true and asking sympy would
        # let it simplify away other occurrences (an Or with a true member, a Piecewise whose first
        # condition became true), so s would seem read only through thresholds when it is not.
        if node == s:
            return True
        if not isinstance(node, sp.Basic) or s not in node.free_symbols or saturating(node):
            return False
        return any(read_elsewhere(a) for a in node.args)

    return not any(isinstance(e, sp.Basic) and read_elsewhere(e) for e in exprs)


def strictly_inside(A: Any, s: sp.Symbol, domain: Domain, seed: int = 0) -> bool:
    """A ∩ {s ≥ hi} and A ∩ {s ≤ lo} proved empty: A keeps s off D's bounds."""
    j = domain.symbols.index(s)
    return all(find_point(sp.And(A, edge), domain, seed=seed, max_boxes=20_000, deadline=2.0,
                          falsify_samples=0).status == "empty"
               for edge in (s >= domain.upper[j], s <= domain.lower[j]))


def bounded_by_itself(A: Any, s: sp.Symbol, domain: Domain) -> bool:
    """Does A, a conjunction, bound s inside D's bounds by its own conjuncts, exactly? Then every
    point of A has s in [lo, hi], inside D or not: a claim about A's points, or about solutions
    that stay in A, never needs s outside the bounds.

    A conjunct bounds s when it is s ≤ c or s ≥ c (any exact a·s + b ⋈ 0), |s| ≤ c, or linear in
    s and in coordinates that A itself bounds that way: a·s + Σ b_k·x_k + c ≥ 0 with each x_k in
    [l_k, u_k] gives a·s ≥ −c − Σ max(b_k·l_k, b_k·u_k), exact rational arithmetic (v_l + γ_l/2 ≤ 34
    with γ_l ≥ −5 bounds v_l by 36.5)."""
    j = domain.symbols.index(s)
    lo, hi = domain.lower[j], domain.upper[j]
    own = _own_bounds(A)
    below, above = own.get(s, (None, None))
    if below is None or above is None:
        for g in _linear_atoms(A):
            a = g.coeff(s, 1) if s in g.free_symbols else 0
            others = g.free_symbols - {s}
            if a == 0 or not others or any(own.get(x, (None, None))[0] is None or own.get(x, (None, None))[1] is None
                                            for x in others):
                continue
            rest = g - a * s   # a·s + rest ≥ 0, rest linear in the others: its largest value bounds a·s
            top = rest.xreplace({x: 0 for x in others}) + sum(
                sp.Max(rest.coeff(x, 1) * own[x][0], rest.coeff(x, 1) * own[x][1]) for x in others)
            bound = -top / a   # a > 0: s ≥ bound; a < 0: s ≤ bound
            if sign(a) == 1:
                below = bound if below is None or sign(bound - below) == 1 else below
            elif sign(a) == -1:
                above = bound if above is None or sign(above - bound) == 1 else above
    return (below is not None and above is not None and sign(below - lo) in (0, 1)
            and sign(hi - above) in (0, 1))


def _linear_atoms(A: Any) -> list[Any]:
    """The conjuncts of A that are linear inequalities with exact numbers as coefficients, as g
    (the conjunct is g ≥ 0 or g > 0)."""
    out = []
    for atom in sp.And.make_args(sp.to_nnf(A)):
        if not isinstance(atom, _RELATIONS):
            continue
        small, big = (atom.lhs, atom.rhs) if isinstance(atom, sp.LessThan | sp.StrictLessThan) else (atom.rhs, atom.lhs)
        g = sp.expand(big - small)
        syms = list(g.free_symbols)
        if syms and g.is_polynomial(*syms) and sp.Poly(g, *syms).total_degree() == 1 and all(
                c.is_number and not c.has(sp.Float) for c in sp.Poly(g, *syms).coeffs()):
            out.append(g)
    return out


def _own_bounds(A: Any) -> dict[sp.Symbol, tuple[Any, Any]]:
    """Exact bounds (lower, upper; None where there is none) that A's one-coordinate conjuncts put
    on each coordinate: s ⋈ c with exact numbers, and |s| ≤ c."""
    out: dict[sp.Symbol, tuple[Any, Any]] = {}

    def tighten(x: sp.Symbol, low: Any, up: Any) -> None:
        old_low, old_up = out.get(x, (None, None))
        if low is not None and (old_low is None or sign(low - old_low) == 1):
            old_low = low
        if up is not None and (old_up is None or sign(old_up - up) == 1):
            old_up = up
        out[x] = (old_low, old_up)

    for atom in sp.And.make_args(sp.to_nnf(A)):
        if not isinstance(atom, _RELATIONS):
            continue
        small, big = (atom.lhs, atom.rhs) if isinstance(atom, sp.LessThan | sp.StrictLessThan) else (atom.rhs, atom.lhs)
        if isinstance(small, sp.Abs) and isinstance(small.args[0], sp.Symbol) and big.is_number:
            tighten(small.args[0], -big, big)
    for g in _linear_atoms(A):
        if len(g.free_symbols) == 1:
            (x,) = g.free_symbols
            a, b = g.coeff(x, 1), g.coeff(x, 0)
            tighten(x, -b / a, None) if sign(a) == 1 else tighten(x, None, -b / a)
    return out


def domain_scope(reads: Iterable[Any], invariant_set: Any, domain: Domain, seed: int = 0,
                 bounded: dict[sp.Symbol, bool] | None = None,
                 kept_by: str = "the proved invariant set keeps it inside",
                 ) -> tuple[tuple[Assumption, ...], tuple[tuple[Assumption, str], ...]]:
    """(the assumptions of a proof over D that reads ``reads`` and keeps solutions in
    ``invariant_set``, the ones discharged with the reason). ``invariant_set`` is None when the
    proof proves no invariant set (``kept_by`` says why the solutions stay in it: proved invariant,
    or the claim ends when they leave); ``bounded`` memoizes :func:`strictly_inside` per coordinate."""
    exprs = [e for e in reads if isinstance(e, sp.Basic)]
    read: set[Any] = set().union(*(e.free_symbols for e in exprs)) if exprs else set()
    assumed: list[Assumption] = []
    discharged: list[tuple[Assumption, str]] = []
    memo = bounded if bounded is not None else {}
    for j, s in enumerate(domain.symbols):
        if s not in read:
            continue
        angle = bool(domain.periodic and domain.periodic[j])
        if angle and all(_periodic(e, s) for e in exprs):
            continue
        a = domain_assumption(s, domain)
        if invariant_set is not None:
            if s not in memo:
                memo[s] = bounded_by_itself(invariant_set, s, domain) or strictly_inside(invariant_set, s, domain, seed)
            if memo[s]:
                discharged.append((a, kept_by))
                continue
        if not angle and saturated(s, exprs, domain.lower[j], domain.upper[j]):
            discharged.append((a, "read only through thresholds inside its bounds"))
            continue
        assumed.append(a)
    return tuple(assumed), tuple(discharged)


@functools.lru_cache(maxsize=4096)
def _periodic(e: Any, s: sp.Symbol) -> bool:
    """:func:`periodic_in`, remembered: the same regions and rates are scoped by many claims."""
    return periodic_in(e, s)


def discharge_kept(result: Any, invariant_set: Any, domain: Domain, seed: int = 0,
                   kept_by: str = "the proved invariant set keeps it inside") -> Any:
    """``result`` with the domain assumptions it carries — its parts' included — discharged for
    the coordinates that ``invariant_set`` keeps inside the domain. Only for an invariant set
    proved for the whole loop the result is about (the tree's B₀ for a claim composed from its
    leaves' turns): a set that holds during one leaf's turn discharges nothing for another's."""
    from region_checker.verdict import discharge

    by_name = {s.name: s for s in domain.symbols}
    for a in tuple(result.assumptions):
        if a.kind != "domain":
            continue
        s = by_name.get(a.key.split(":")[1]) if a.key.count(":") >= 3 else None
        if s is not None and (bounded_by_itself(invariant_set, s, domain)
                              or strictly_inside(invariant_set, s, domain, seed)):
            discharge(result, a, kept_by)
    return result


def widen(p: Any, coordinates: Iterable[sp.Symbol]) -> Any:
    """A superset of ``p`` that reads none of ``coordinates``: p in negation normal form with
    every atom that reads one of them set to true (NNF is monotone in its atoms)."""
    coords = set(coordinates)
    if not isinstance(p, sp.Basic) or not (p.free_symbols & coords):
        return p
    nnf = sp.to_nnf(p)

    def walk(node: Any) -> Any:
        if isinstance(node, sp.And | sp.Or):
            return node.func(*[walk(a) for a in node.args])
        return sp.true if node.free_symbols & coords else node  # an atom, or a negated one (NNF)

    return walk(nnf)
