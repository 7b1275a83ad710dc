"""Deciding whether a predicate has a point in a box domain: falsify first, then prove.

:func:`find_point` returns a verified witness, a proof of emptiness (every box of a finite
cover certainly violates the predicate, by outward-rounded interval arithmetic), or the
undecided remainder. A witness is reported only after it re-evaluates as true exactly (sympy) or
with mpmath at 50 digits; float evaluation only proposes candidates.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy.stats import qmc
from sympy.core.relational import Relational

from region_checker.evaluate import (UnsupportedExpression, constant_interval, exact_truth,
                                     float_function, interval_truth)
from region_checker.exact import exact_rational, exact_value, is_algebraic, sign


def _number(value: Any) -> Any:
    """Bounds as exact sympy numbers (a float is taken at its exact binary value)."""
    if isinstance(value, sp.Basic) and not isinstance(value, sp.Float):
        if value.free_symbols or value.has(sp.oo, -sp.oo, sp.zoo, sp.nan):
            raise ValueError(f"a domain bound must be a finite real constant, not {value}")
        return value
    return exact_value(value)


@dataclass(frozen=True)
class Domain:
    """A box D = Π [lo_i, hi_i]; ``periodic`` marks angle coordinates (their box is one period)."""

    symbols: tuple[sp.Symbol, ...]
    lower: tuple[Any, ...]
    upper: tuple[Any, ...]
    periodic: tuple[bool, ...] = ()

    @staticmethod
    def of(bounds: dict[sp.Symbol, tuple[Any, Any]], periodic: set[sp.Symbol] | None = None) -> "Domain":
        syms = tuple(bounds)
        per = periodic or set()
        return Domain(syms, tuple(_number(bounds[s][0]) for s in syms),
                      tuple(_number(bounds[s][1]) for s in syms), tuple(s in per for s in syms))

    @property
    def float_box(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Float box enclosing D (outward)."""
        lo = np.array([constant_interval(b)[0] for b in self.lower])
        hi = np.array([constant_interval(b)[1] for b in self.upper])
        return lo, hi

    def float_bounds(self) -> dict[sp.Symbol, tuple[float, float]]:
        """The float box per symbol."""
        lo, hi = self.float_box
        return {s: (float(a), float(b)) for s, a, b in zip(self.symbols, lo, hi)}

    def contains(self, point: Sequence[Any]) -> bool:
        """Is the point certainly in the exact box D (lower ≤ x ≤ upper, decided exactly)?

        Floats are taken at their exact binary values, so float(π) > π is outside [−π, π].
        """
        for v, lo, hi in zip(point, self.lower, self.upper):
            try:
                value = exact_value(v)
            except (TypeError, ValueError):
                return False
            below, above = sign(value - lo), sign(hi - value)
            if below is None or above is None or below < 0 or above < 0:
                return False
        return True

    def names(self) -> list[str]:
        return [s.name for s in self.symbols]

    def restrict(self, symbols: list[sp.Symbol]) -> "Domain":
        idx = [self.symbols.index(s) for s in symbols]
        return Domain(tuple(symbols), tuple(self.lower[i] for i in idx), tuple(self.upper[i] for i in idx),
                      tuple(self.periodic[i] for i in idx) if self.periodic else ())


@dataclass
class SearchOutcome:
    status: Literal["empty", "witness", "unknown"]
    witness: dict[str, Any] | None = None
    boxes: int = 0
    depth: int = 0
    undecided_fraction: float = 0.0
    samples: int = 0
    method: str = ""
    seconds: float = 0.0
    frontier: tuple[NDArray[np.float64], NDArray[np.float64]] | None = field(default=None, repr=False)


# --- symbolic stage -----------------------------------------------------------------------------
SYMBOLIC_OPS_LIMIT = 60


def _contradictory_bounds(conjuncts: tuple[Any, ...]) -> bool:
    """Do two conjuncts bound the same expression from both sides with an empty gap?"""
    lower: dict[Any, list[tuple[Any, bool]]] = {}
    upper: dict[Any, list[tuple[Any, bool]]] = {}
    for c in conjuncts:
        if not isinstance(c, Relational) or isinstance(c, sp.Eq | sp.Ne):
            continue
        for expr, bound, is_lower in ((c.lhs, c.rhs, isinstance(c, sp.Gt | sp.Ge)),
                                      (c.rhs, c.lhs, isinstance(c, sp.Lt | sp.Le))):
            if bound.is_number and not expr.is_number:
                strict = isinstance(c, sp.Gt | sp.Lt)
                (lower if is_lower else upper).setdefault(expr, []).append((bound, strict))
    for expr, lows in lower.items():
        for lo, lo_strict in lows:
            for hi, hi_strict in upper.get(expr, []):
                gap = sign(hi - lo)
                if gap is not None and (gap < 0 or (gap == 0 and (lo_strict or hi_strict))):
                    return True
    return False


_DECIDED: dict[Any, Any] = {}
_TRIG = (sp.sin, sp.cos, sp.tan)


def _decide_relation(p: Any) -> Any:
    """A relation whose sides differ by a constant, decided; otherwise the relation itself.

    Cheap first (expand), trigonometric identities only where there are trigonometric functions;
    cached, because the same relations recur across claims.
    """
    hit = _DECIDED.get(p)
    if hit is not None:
        return hit
    out = _shift_into_extremum(_without_zero_constants(p))
    difference = out.lhs - out.rhs
    if difference.is_number:
        out = _decided(out, difference)
    elif 0 < sp.count_ops(difference) <= SYMBOLIC_OPS_LIMIT:
        try:
            reduced = sp.expand(difference)
            if not reduced.is_number and reduced.has(*_TRIG) and sp.count_ops(reduced) <= 30:
                reduced = sp.trigsimp(reduced)
        except (TypeError, ValueError):  # sympy rebuilding Min/Max of incomparable constants
            reduced = None
        if reduced is not None:
            out = _decided(out, reduced) if reduced.is_number else _solved_for_symbol(out, reduced)
    _DECIDED[p] = out
    return out


_FLIPPED = {sp.Lt: sp.Gt, sp.Le: sp.Ge, sp.Gt: sp.Lt, sp.Ge: sp.Le}


def _solved_for_symbol(p: Any, difference: Any) -> Any:
    """a·x + b ⋈ 0 (numbers a, b) as x ⋈ −b/a, flipped when a < 0: a bound on x alone, which the
    search intersects with D exactly (10²⁰⁰·x < 10²⁰⁰/3 on [1/3, 1] is then empty)."""
    symbols = difference.free_symbols
    if len(symbols) != 1:
        return p
    (x,) = symbols
    a = sp.diff(difference, x)
    b = difference - a * x
    if not (a.is_number and sp.expand(b).is_number):
        return p
    s = sign(a)
    if not s:
        return p
    relation = type(p) if s > 0 else _FLIPPED[type(p)]
    return relation(x, -b / a)


def _decided(p: Any, difference: Any) -> Any:
    """The relation decided from the certified sign of lhs − rhs (itself when undecided)."""
    s = sign(difference)
    if s is None:
        return p
    holds = {sp.Lt: s < 0, sp.Le: s <= 0, sp.Gt: s > 0, sp.Ge: s >= 0}[type(p)]
    return sp.true if holds else sp.false


def _without_zero_constants(p: Any) -> Any:
    """Constant subterms that are exactly rational in disguise replaced by that rational: Z = cos π/7
    − cos 2π/7 + cos 3π/7 − 1/2 by 0, 1 + Z by 1 (exact algebra, :func:`exact_rational`), so that
    intervals, which can only enclose such constants, need not decide them."""
    mapping: dict[Any, Any] = {}

    def visit(e: Any) -> None:
        if e.is_Atom:
            return
        if e.is_number:
            r = exact_rational(e)
            if r is not None:
                mapping[e] = r
                return
            if isinstance(e, sp.Add):  # π + Z is flattened: its algebraic terms together are 0
                algebraic = [a for a in e.args if is_algebraic(a)]
                if 2 <= len(algebraic) < len(e.args):
                    r = exact_rational(sp.Add(*algebraic))
                    if r is not None:
                        mapping[e] = sp.Add(*[a for a in e.args if a not in algebraic], r)
                        return
        for a in e.args:
            visit(a)

    visit(p.lhs)
    visit(p.rhs)
    if not mapping:
        return p
    return type(p)(p.lhs.xreplace(mapping), p.rhs.xreplace(mapping), evaluate=False)


def _shift_into_extremum(p: Any) -> Any:
    """Max(a, b) ⋈ c as Max(a − c, b − c) ⋈ 0 for a constant c (likewise Min): an interval then
    sees that Max(x, c) ≥ c, which evaluating the two sides apart cannot."""
    for lhs, rhs, flip in ((p.lhs, p.rhs, False), (p.rhs, p.lhs, True)):
        if isinstance(lhs, sp.Min | sp.Max) and rhs.is_number and rhs != 0:
            shifted = lhs.func(*[a - rhs for a in lhs.args], evaluate=False)
            return type(p)(sp.Integer(0), shifted, evaluate=False) if flip else \
                type(p)(shifted, sp.Integer(0), evaluate=False)
    return p


def symbolic_stage(p: Any) -> Any:
    """Decide relations whose two sides differ by a constant (sin²+cos² ≤ 1 + ε, say), and
    conjunctions that bound one expression from both sides with nothing in between."""
    if isinstance(p, sp.And):
        args = [symbolic_stage(a) for a in p.args]
        out = sp.And(*args)
        if isinstance(out, sp.And) and _contradictory_bounds(out.args):
            return sp.false
        return out
    if isinstance(p, sp.Or | sp.Not):
        return type(p)(*[symbolic_stage(a) for a in p.args])
    if isinstance(p, Relational) and not isinstance(p, sp.Eq | sp.Ne):
        return _decide_relation(p)
    return p


# --- witnesses ----------------------------------------------------------------------------------
def _exact_near(value: float) -> list[Any]:
    """Exact numbers near a float, most structured first: 0, multiples of π/4, small rationals."""
    out: list[Any] = []
    if abs(value) < 1e-7:
        out.append(sp.Integer(0))
    quarter = round(value / (math.pi / 4))
    if quarter != 0 and abs(value - quarter * math.pi / 4) < 1e-6 * (1 + abs(value)):
        out.append(sp.Rational(quarter, 4) * sp.pi)
    frac = Fraction(value).limit_denominator(1000)
    if abs(float(frac) - value) < 1e-9 * (1 + abs(value)):
        out.append(sp.Rational(frac.numerator, frac.denominator))
    return out


def _clamped(domain: Domain, floats: list[float]) -> list[Any]:
    """The point with every coordinate outside D, or within a hair of its bound, set to the exact
    bound: the float box around D is rounded outward, and thin sets touch D's faces."""
    lo, hi = domain.float_box
    out: list[Any] = []
    for v, a, b, lower, upper in zip(floats, lo, hi, domain.lower, domain.upper):
        hair = 1e-12 * (1.0 + abs(v))
        out.append(lower if v <= a + hair else upper if v >= b - hair else v)
    return out


@functools.lru_cache(maxsize=1024)
def _constants_of(p: Any) -> tuple[tuple[float, Any], ...]:
    """The irrational constants of a predicate (and their negatives) with their float values:
    thin sets such as x = √2 are hit only by snapping to them."""
    found: dict[Any, float] = {}
    for node in sp.preorder_traversal(p):
        if isinstance(node, sp.Basic) and node.is_number and not node.is_Rational and len(found) < 64:
            for c in (node, -node):
                try:
                    found.setdefault(c, sum(constant_interval(c)) / 2)
                except UnsupportedExpression:
                    pass
    return tuple((v, c) for c, v in found.items())


def _nearest_constant(v: float, constants: tuple[tuple[float, Any], ...]) -> Any:
    for value, c in constants:
        if abs(v - value) <= 1e-9 * (1 + abs(v)):
            return c
    return v


def verify_point(p: Any, domain: Domain, x: NDArray[np.float64]) -> dict[str, Any] | None:
    """A verified point of ``p`` in the exact domain near ``x`` (exact snapped values and the
    domain's exact bounds tried too), or None. Both memberships are decided exactly."""
    symbols = domain.symbols
    floats = [float(v) for v in x]
    if not all(math.isfinite(v) for v in floats):
        return None
    near = [_exact_near(v) for v in floats]
    constants = _constants_of(p)
    candidates = [
        floats,
        [opts[0] if opts else v for opts, v in zip(near, floats)],
        [opts[-1] if opts else v for opts, v in zip(near, floats)],
        _clamped(domain, floats),
        [_nearest_constant(v, constants) for v in floats],
    ]
    seen = set()
    for cand in candidates:
        key = tuple(map(str, cand))
        if key in seen:
            continue
        seen.add(key)
        if domain.contains(cand) and exact_truth(p, symbols, cand) is True:
            return {s.name: v for s, v in zip(symbols, cand)}
    return None


def _simplest_in(lo: float, hi: float) -> Any:
    """The simplest exact number in [lo, hi]: 0, then k·π/4 with smallest |k|, then a rational."""
    if lo <= 0 <= hi:
        return sp.Integer(0)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return lo if math.isfinite(lo) else hi
    n_lo, n_hi = math.ceil(lo), math.floor(hi)
    if n_lo <= n_hi:
        return sp.Integer(n_lo if abs(n_lo) <= abs(n_hi) else n_hi)
    step = math.pi / 4
    k_lo, k_hi = math.ceil(lo / step), math.floor(hi / step)
    if k_lo <= k_hi:
        k = k_lo if abs(k_lo) <= abs(k_hi) else k_hi
        if lo < k * step < hi:  # strictly inside, so float error in k·π/4 cannot matter
            return sp.Rational(k, 4) * sp.pi
    mid = Fraction(lo / 2 + hi / 2)
    for denominator in (1, 2, 4, 10, 100, 1000, 10**6):
        frac = mid.limit_denominator(denominator)
        if lo <= frac <= hi:
            return sp.Rational(frac.numerator, frac.denominator)
    return lo / 2 + hi / 2


def verify_box(p: Any, domain: Domain, lo: NDArray[np.float64],
               hi: NDArray[np.float64]) -> dict[str, Any] | None:
    """A verified point of ``p`` in the box and in D: its simplest exact point, or its midpoint."""
    cand = [_simplest_in(float(a), float(b)) for a, b in zip(lo, hi)]
    if domain.contains(cand) and exact_truth(p, domain.symbols, cand) is True:
        return {s.name: v for s, v in zip(domain.symbols, cand)}
    return verify_point(p, domain, (lo + hi) / 2)


def _sample_points(lo: NDArray[np.float64], hi: NDArray[np.float64], n: int, seed: int) -> NDArray[np.float64]:
    d = len(lo)
    sobol = qmc.Sobol(d, scramble=True, seed=seed).random(n // 2)
    rand = np.random.default_rng(seed).random((n - n // 2, d))
    unit = np.vstack([sobol, rand])
    finite_lo = np.where(np.isfinite(lo), lo, -1e6)
    finite_hi = np.where(np.isfinite(hi), hi, 1e6)
    return finite_lo + unit * (finite_hi - finite_lo)


def falsify(p: Any, domain: Domain, samples: int = 4096, seed: int = 0, max_verify: int = 20,
            box: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
            ) -> tuple[dict[str, Any] | None, int]:
    """Look for a point of ``p`` by sampling ``box`` (default: D); verify candidates exactly,
    membership of D included. Returns (witness, samples)."""
    lo, hi = box if box is not None else domain.float_box
    points = _sample_points(lo, hi, samples, seed)
    try:
        f = float_function(domain.symbols, p)
        with np.errstate(all="ignore"):
            hits = np.broadcast_to(np.asarray(f(*points.T), dtype=bool), (len(points),))
    except (TypeError, ValueError, NameError, ArithmeticError):
        return None, 0
    for i in np.flatnonzero(hits)[:max_verify]:
        w = verify_point(p, domain, points[i])
        if w is not None:
            return w, samples
    return None, samples


def _apply_discharge(discharge: Discharger, lo: NDArray[np.float64], hi: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    done = np.asarray(discharge(lo, hi), dtype=bool)
    return lo[~done], hi[~done]


# --- branch and bound ---------------------------------------------------------------------------
Discharger = Any  # callable (lo, hi) -> bool mask of boxes proved to hold no point of p


_Side = tuple[Any, bool]  # an exact bound and whether it is strict


def _tighter(old: _Side, new: _Side, lower: bool) -> _Side:
    """The tighter of two exact bounds; the old one when their order cannot be decided."""
    gap = sign(new[0] - old[0])
    if gap is None:
        return old
    if gap == 0:
        return old[0], old[1] or new[1]
    return new if (gap > 0) == lower else old


def _empty(lower: _Side, upper: _Side) -> bool:
    gap = sign(upper[0] - lower[0])
    return gap is not None and (gap < 0 or (gap == 0 and (lower[1] or upper[1])))


def _simple_bounds(p: Any, domain: Domain) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]] | None:
    """Boxes covering D ∩ {the conjunct bounds of p of the form x ⋈ c or |x| ⋈ c} (None: D).

    The bounds are intersected exactly, so a piece such as π < t ≤ π is dropped as empty; each
    remaining piece is then enclosed by a float box, rounded outward.
    """
    Piece = list[tuple[_Side, _Side]]
    pieces: list[Piece] = [[((lo, False), (hi, False)) for lo, hi in zip(domain.lower, domain.upper)]]
    conjuncts = p.args if isinstance(p, sp.And) else (p,)
    changed = False
    for c in conjuncts:
        if not isinstance(c, Relational) or isinstance(c, sp.Eq | sp.Ne):
            continue
        strict = isinstance(c, sp.Gt | sp.Lt)
        lhs, rhs = (c.lhs, c.rhs) if isinstance(c, sp.Gt | sp.Ge) else (c.rhs, c.lhs)  # lhs ≥ rhs
        for term, bound, sense in ((lhs, rhs, 1), (rhs, lhs, -1)):  # term ≥ bound or term ≤ bound
            base = term.args[0] if isinstance(term, sp.Abs) else term
            if not (isinstance(base, sp.Symbol) and base in domain.symbols and bound.is_number
                    and bound.is_finite is not False):
                continue
            j = domain.symbols.index(base)
            # Each constraint on x_j as a list of alternatives, each a (lower, upper) pair.
            if isinstance(term, sp.Abs) and sense == 1:  # |x| ≥ b: x ≥ b or x ≤ -b
                options = [((bound, strict), None), (None, (-bound, strict))]
            elif isinstance(term, sp.Abs):  # |x| ≤ b
                options = [((-bound, strict), (bound, strict))]
            elif sense == 1:
                options = [((bound, strict), None)]
            else:
                options = [(None, (bound, strict))]
            new: list[Piece] = []
            for piece in pieces:
                for low, high in options:
                    lo_j, hi_j = piece[j]
                    lo_j = _tighter(lo_j, low, lower=True) if low is not None else lo_j
                    hi_j = _tighter(hi_j, high, lower=False) if high is not None else hi_j
                    if not _empty(lo_j, hi_j):
                        new.append(piece[:j] + [(lo_j, hi_j)] + piece[j + 1:])
            pieces = new
            changed = True
            break
    if not changed:
        return None
    return [(np.array([constant_interval(lo)[0] for (lo, _), _ in piece]),
             np.array([constant_interval(hi)[1] for _, (hi, _) in piece])) for piece in pieces]


def propositionally_unsatisfiable(p: Any) -> bool:
    """Is p false whatever truth values its relations take (a relation and its negation taken
    as complementary)? Sound where every relation is defined at every point, so only for
    relations between total functions (polynomials, sin, cos, exp, atan, Abs, Min, Max, the
    angle wrap); a DPLL search on the boolean skeleton, which sees K ∧ ¬(J ≥ 30 ∧ K) ∧ J ≥ 30
    empty where boxes straddling the boundary of K never would."""
    from sympy.logic.inference import satisfiable

    relations = p.atoms(Relational)
    if not relations or any(not _total(side) for r in relations for side in r.args):
        return False
    letters: dict[Any, Any] = {}
    subs: dict[Any, Any] = {}
    for rel in sorted(relations, key=sp.default_sort_key):
        canonical, negation = rel.canonical, rel.negated.canonical
        if negation in letters:
            subs[rel] = sp.Not(letters[negation])
        else:
            subs[rel] = letters.setdefault(canonical, sp.Dummy())
    skeleton = p.xreplace(subs)
    letters_used = sorted(skeleton.atoms(sp.Dummy), key=sp.default_sort_key)
    if len(letters_used) <= TRUTH_TABLE_LETTERS:
        # Every assignment at once, on bit columns: linear in the formula (sympy's DPLL converts to
        # CNF first, which blew up on the operating regions of big trees).
        value = _truth_table(skeleton, letters_used)
        if value is not None:
            return not value.any()
    if sp.count_ops(skeleton) > PROPOSITIONAL_OPS:
        return False  # not tried: unknown, never a wrong answer
    return satisfiable(skeleton) is False


def _truth_table(formula: Any, letters: list[Any]) -> np.ndarray | None:
    """The formula's value on every assignment of ``letters`` (None if it is not built from
    And, Or, Not and the letters), each shared subformula evaluated once."""
    rows = np.arange(2 ** len(letters), dtype=np.int64)
    columns = {a: ((rows >> k) & 1).astype(bool) for k, a in enumerate(letters)}
    memo: dict[Any, np.ndarray] = {}
    stack: list[tuple[Any, bool]] = [(formula, False)]
    while stack:  # post-order without recursion: deep formulas do not hit Python's limit
        node, ready = stack.pop()
        if node in memo:
            continue
        if node is sp.true or node is sp.false:
            memo[node] = np.full(len(rows), node is sp.true)
        elif node in columns:
            memo[node] = columns[node]
        elif isinstance(node, sp.Not | sp.And | sp.Or):
            if not ready:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if a not in memo)
                continue
            values = [memo[a] for a in node.args]
            if isinstance(node, sp.Not):
                memo[node] = ~values[0]
            else:
                op = np.logical_and if isinstance(node, sp.And) else np.logical_or
                out = values[0].copy()
                for v in values[1:]:
                    op(out, v, out=out)
                memo[node] = out
        else:
            return None
    return memo[formula]


def _total(e: Any) -> bool:
    """Defined and real at every real point."""
    if not isinstance(e, sp.Basic) or e.is_Atom:
        return not isinstance(e, sp.Basic) or e.is_real is not False
    if e.is_number:
        return bool(e.is_real)
    if isinstance(e, sp.Pow):
        return bool(e.exp.is_Integer and e.exp >= 0) and _total(e.base)
    if isinstance(e, sp.atan2):  # total only as an angle wrap: atan2(0, 0) is undefined
        from region_checker.regularity import wrap_argument

        u = wrap_argument(e)
        return u is not None and _total(u)
    if isinstance(e, sp.Add | sp.Mul | sp.sin | sp.cos | sp.exp | sp.atan | sp.Abs | sp.Min | sp.Max):
        return all(_total(a) for a in e.args)
    return False


DNF_TERMS = 256  # a DNF is built only up to this many terms (counted first)
TRUTH_TABLE_LETTERS = 16   # a skeleton with at most this many relations is decided on its truth table
PROPOSITIONAL_OPS = 400    # past that, sympy's DPLL runs only on formulas this small


def _dnf_terms(p: Any, cap: int = 10_000) -> int:
    """How many conjunctions p's DNF has before simplification (p in NNF), capped."""
    if isinstance(p, sp.Or):
        return min(cap, sum(_dnf_terms(a, cap) for a in p.args))
    if isinstance(p, sp.And):
        out = 1
        for a in p.args:
            out = min(cap, out * _dnf_terms(a, cap))
        return out
    return 1


def find_point(p: Any, domain: Domain, **options: Any) -> SearchOutcome:
    """Is there x ∈ D with p(x)? Proves emptiness, finds a verified witness, or gives up.

    A top-level disjunction is searched branch by branch, and simple bounds in a branch
    (x ≥ c, |x| ≥ c, ...) shrink its starting box.
    """
    start = time.perf_counter()
    p = symbolic_stage(p)
    if isinstance(p, sp.And | sp.Or | sp.Not) and propositionally_unsatisfiable(p):
        return SearchOutcome("empty", method="symbolic (the relations as propositions: unsatisfiable)",
                             seconds=time.perf_counter() - start)
    # Branch by branch only for a few branches: counted first, as the DNF itself can be huge.
    small = isinstance(p, sp.And | sp.Or | sp.Not) and sp.count_ops(p) < 400 and _dnf_terms(sp.to_nnf(p)) <= DNF_TERMS
    dnf = sp.to_dnf(p, simplify=False) if small else p
    if dnf is sp.false:
        return SearchOutcome("empty", method="symbolic (boolean algebra)", seconds=time.perf_counter() - start)
    branches = list(dnf.args) if isinstance(dnf, sp.Or) and len(dnf.args) <= 16 else [dnf if dnf.args else p]
    total = SearchOutcome("empty", method="interval branch-and-bound (outward rounding)")
    undecided = 0.0
    for branch in branches:
        branch = symbolic_stage(branch)
        if branch is sp.false:
            continue
        pieces = _simple_bounds(branch, domain)
        starts = [domain.float_box] if pieces is None else pieces  # []: the bounds are exactly empty
        for lo_k, hi_k in starts:
            outcome = _find_point(branch, domain, lo_k, hi_k, **options)
            total.boxes += outcome.boxes
            total.depth = max(total.depth, outcome.depth)
            total.samples += outcome.samples
            if outcome.status == "witness":
                outcome.boxes, outcome.seconds = total.boxes, time.perf_counter() - start
                return outcome
            if outcome.status == "unknown":
                total.status = "unknown"
                total.method = outcome.method
                dlo, dhi = domain.float_box
                with np.errstate(divide="ignore", invalid="ignore"):  # a point-thin coordinate counts 1
                    share = np.where(dhi > dlo, (hi_k - lo_k) / (dhi - dlo), 1.0)
                undecided += outcome.undecided_fraction * float(np.prod(share))
            elif outcome.method == "symbolic" and total.boxes == 0:
                total.method = "symbolic"
    total.undecided_fraction = min(undecided, 1.0)
    total.seconds = time.perf_counter() - start
    return total


def _find_point(p: Any, domain: Domain, box_lo: NDArray[np.float64], box_hi: NDArray[np.float64], *, max_boxes: int = 400_000, max_depth: int = 60,
               frontier_cap: int = 65_536, falsify_samples: int = 4096, seed: int = 0,
               deadline: float | None = None, discharge: Discharger | None = None,
               split_weights: dict[sp.Symbol, float] | None = None) -> SearchOutcome:
    """Is there x ∈ D with p(x)? Proves emptiness, finds a verified witness, or gives up."""
    start = time.perf_counter()
    p = symbolic_stage(p)
    if p is sp.false:
        return SearchOutcome("empty", method="symbolic", seconds=time.perf_counter() - start)
    first = verify_box(p, domain, box_lo, box_hi)  # the box's simplest exact point
    if first is not None:
        return SearchOutcome("witness", first, method="simplest point of the domain, verified exactly",
                             seconds=time.perf_counter() - start)
    witness, samples = (falsify(p, domain, falsify_samples, seed, box=(box_lo, box_hi)) if falsify_samples
                        else (None, 0))
    if witness is not None:
        return SearchOutcome("witness", witness, samples=samples, method="sampling, verified exactly",
                             seconds=time.perf_counter() - start)
    lo0, hi0 = box_lo, box_hi
    dlo, dhi = domain.float_box
    widths0 = np.where(dhi > dlo, dhi - dlo, 1.0)
    free = p.free_symbols
    used = np.array([s in free for s in domain.symbols]) if free else np.ones(len(domain.symbols), bool)
    # Relative split priority per coordinate (a discharger may only need some of them split).
    weights = np.array([(split_weights or {}).get(s, 1.0) for s in domain.symbols])
    total_volume = float(np.prod(np.where(dhi > dlo, (hi0 - lo0) / widths0, 1.0))) or 1.0
    lo, hi = lo0[None, :].copy(), hi0[None, :].copy()
    explored = 0
    depth = 0
    verified_tries = 0
    while True:
        try:
            certainly_true, certainly_false = interval_truth(p, domain.symbols, lo, hi)
        except UnsupportedExpression as err:
            return SearchOutcome("unknown", boxes=explored, method=f"interval arithmetic: {err}",
                                 undecided_fraction=1.0, seconds=time.perf_counter() - start)
        explored += len(lo)

        def witness_among(rows: list[int]) -> SearchOutcome | None:
            nonlocal verified_tries
            for k in rows:
                verified_tries += 1
                w = verify_box(p, domain, lo[k], hi[k])
                if w is not None:
                    return SearchOutcome("witness", w, boxes=explored, depth=depth, samples=samples,
                                         method="interval branch-and-bound, verified exactly",
                                         seconds=time.perf_counter() - start)
            return None

        if certainly_true.any() and verified_tries < 50:
            found = witness_among(list(np.flatnonzero(certainly_true)[:5]))
            if found is not None:
                return found
        keep = ~certainly_false
        lo, hi = lo[keep], hi[keep]
        if discharge is not None and len(lo):
            lo, hi = _apply_discharge(discharge, lo, hi)
        if len(lo) == 0:
            return SearchOutcome("empty", boxes=explored, depth=depth, samples=samples,
                                 method="interval branch-and-bound (outward rounding)",
                                 seconds=time.perf_counter() - start)
        # Midpoints of undecided boxes are natural candidates (they converge on thin sets).
        if verified_tries < 200 and depth % 4 == 3:
            mids = (lo + hi) / 2
            try:
                f = float_function(domain.symbols, p)
                with np.errstate(all="ignore"):
                    hits = np.broadcast_to(np.asarray(f(*mids.T), dtype=bool), (len(mids),))
            except (TypeError, ValueError, NameError, ArithmeticError):
                hits = np.zeros(len(mids), bool)
            # Thin sets (equalities such as cos θ = -1) never give float hits: try the snapped
            # midpoints of a small frontier directly.
            tries = list(np.flatnonzero(hits)[:3]) + (list(range(min(3, len(mids)))) if len(mids) <= 64 else [])
            found = witness_among(tries)
            if found is not None:
                return found
        out_of_time = deadline is not None and time.perf_counter() - start > deadline
        if depth >= max_depth or explored + 2 * len(lo) > max_boxes or 2 * len(lo) > frontier_cap or out_of_time:
            volume = float(np.prod((hi - lo) / widths0, axis=1).sum()) / total_volume
            return SearchOutcome("unknown", boxes=explored, depth=depth, samples=samples,
                                 undecided_fraction=min(volume, 1.0),
                                 method="interval branch-and-bound (budget exhausted)",
                                 seconds=time.perf_counter() - start, frontier=(lo, hi))
        # Split every undecided box in half along its widest coordinate (relative to D).
        rel = np.where(used[None, :], (hi - lo) / widths0 * weights[None, :], -1.0)
        axis = np.argmax(rel, axis=1)
        rows = np.arange(len(lo))
        mid = (lo[rows, axis] + hi[rows, axis]) / 2
        left_hi = hi.copy()
        left_hi[rows, axis] = mid
        right_lo = lo.copy()
        right_lo[rows, axis] = mid
        lo = np.vstack([lo, right_lo])
        hi = np.vstack([left_hi, hi])
        depth += 1


def cover(p: Any, domain: Domain, max_boxes: int = 4096, max_depth: int = 40) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Boxes whose union contains p ∩ D: split, dropping boxes where p is certainly false.

    For sampling small regions (a goal ellipsoid inside a large domain); not a proof of anything.
    """
    pieces = _simple_bounds(p, domain)
    starts = [domain.float_box] if pieces is None else pieces
    if not starts:
        return np.zeros((0, len(domain.symbols))), np.zeros((0, len(domain.symbols)))
    lo = np.array([s[0] for s in starts])
    hi = np.array([s[1] for s in starts])
    free = p.free_symbols
    used = np.array([s in free for s in domain.symbols])
    dlo, dhi = domain.float_box
    widths0 = np.where(dhi > dlo, dhi - dlo, 1.0)
    for _ in range(max_depth):
        _, certainly_false = interval_truth(p, domain.symbols, lo, hi)
        lo, hi = lo[~certainly_false], hi[~certainly_false]
        if len(lo) == 0 or 2 * len(lo) > max_boxes:
            break
        rel = np.where(used[None, :], (hi - lo) / widths0, -1.0)
        lo, hi = halve_boxes(lo, hi, np.argmax(rel, axis=1))
    return lo, hi


def halve_boxes(lo: NDArray[np.float64], hi: NDArray[np.float64],
                axis: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each box [lo_k, hi_k] cut in two at the midpoint of coordinate axis[k]: all the left halves,
    then all the right halves."""
    rows = np.arange(len(lo))
    mid = (lo[rows, axis] + hi[rows, axis]) / 2
    left_hi, right_lo = hi.copy(), lo.copy()
    left_hi[rows, axis] = mid
    right_lo[rows, axis] = mid
    return np.vstack([lo, right_lo]), np.vstack([left_hi, hi])


def sample_region(p: Any, domain: Domain, n: int, seed: int, attempts: int = 40) -> NDArray[np.float64]:
    """Up to n points of p ∩ D, uniform within a box cover (rejection on the predicate)."""
    lo, hi = cover(p, domain)
    if len(lo) == 0:
        return np.zeros((0, len(domain.symbols)))
    volume = np.prod(np.where(hi > lo, hi - lo, 1e-300), axis=1)
    weights = volume / volume.sum()
    fn = float_function(domain.symbols, p)
    rng = np.random.default_rng(seed)
    found, total = [], 0
    for _ in range(attempts):
        k = rng.choice(len(lo), size=20_000, p=weights)
        X = lo[k] + rng.random((20_000, lo.shape[1])) * (hi[k] - lo[k])
        with np.errstate(all="ignore"):
            ok = np.broadcast_to(np.asarray(fn(*X.T), dtype=bool), (len(X),))
        found.append(X[ok])
        total += int(ok.sum())
        if total >= n:
            break
    return np.concatenate(found)[:n]
