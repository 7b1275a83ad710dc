"""Case analysis: prove g ≥ 0 on a box where some constraints ("atoms") hold.

Interval arithmetic alone cannot prove claims that are *exactly tight*, such as a barrier
condition that a safety filter enforces with equality (ḣ + γh = 0 on the filter's branch), or
ḣ = −v on a set where v ≤ 0 follows from two constraints together. This module proves them per
box by reasoning about branches and signs, every step sound:

* **Branches.** Each Min/Max/Abs/sign node still undecided on the box is split into its branches,
  each carrying its condition as a new atom (Min(a, b) = a where b − a ≥ 0), in the claim and in
  the atoms alike, so the cases stay consistent.
* **Monotone envelopes.** When g is nonincreasing in a Min node (checked with intervals on
  ∂g/∂node), g ≥ g with the node replaced by any one of its arguments, with no condition, since
  Min ≤ each argument (and mirrored for Max). This is the "affine in u" argument for a filtered
  control law: u = sat(clip(u_nom, u_lo, u_hi)) ≤ sat(u_hi), so a claim that decreases in u
  holds if it holds for u = sat(u_hi).
* **Exact algebra on a case.** The case's expression is simplified and factored by sympy; a
  factor's sign comes from sympy's assumptions (squares), from intervals, or from an atom it is
  a constant multiple of.
* **Vacuous cases.** A case whose atoms contradict — an atom certainly false on the box, or two
  atoms linear in one symbol whose positive combination eliminates it and is certainly negative —
  holds trivially.

The entry point :func:`prove_nonnegative` returns, for each box, whether g ≥ 0 was proved on
box ∩ {atoms}. It never proves anything false: every rule above is a sound implication.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.polyerrors import BasePolynomialError
from numpy.typing import NDArray

from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, UnsupportedExpression

MAX_CASES = 256  # per box: an undecided box beyond this stays undecided (never a wrong answer)


@dataclass(frozen=True)
class Atom:
    """The constraint expr ≥ 0 (or expr > 0 when strict)."""

    expr: Any
    strict: bool = False

    def replace(self, mapping: dict[Any, Any]) -> "Atom":
        return Atom(self.expr.xreplace(mapping), self.strict)


_KINDS = (sp.Min, sp.Max, sp.Abs, sp.sign)


class Abstraction:
    """Kink nodes replaced by opaque symbols, so that no Min/Max is ever rebuilt by sympy (whose
    constructors compare their arguments symbolically and are very slow on large arguments)."""

    def __init__(self) -> None:
        self.defs: dict[sp.Symbol, tuple[type, tuple[Any, ...]]] = {}
        self._keys: dict[tuple[type, tuple[Any, ...]], sp.Symbol] = {}

    def of(self, e: Any) -> Any:
        if not isinstance(e, sp.Basic) or e.is_Atom:
            return e
        args = tuple(self.of(a) for a in e.args)
        if isinstance(e, _KINDS):
            key = (type(e), args)
            if key not in self._keys:
                d = sp.Dummy(f"k{len(self.defs)}", real=True)
                self._keys[key] = d
                self.defs[d] = key
            return self._keys[key]
        if isinstance(e, sp.Piecewise):
            raise UnsupportedExpression("Piecewise in a case analysis")
        return e.func(*args) if args != e.args else e


@functools.lru_cache(maxsize=65536)
def _free(e: Any) -> frozenset[sp.Symbol]:
    """e.free_symbols, cached (sympy recomputes it on every access)."""
    return frozenset(e.free_symbols)


def _kinks(e: Any, defs: dict[sp.Symbol, Any]) -> list[Any]:
    """The kink symbols in e, in a stable order."""
    return sorted((s for s in _free(e) if s in defs), key=lambda s: s.name)


def _branches(node: Any, defs: dict[sp.Symbol, Any]) -> list[tuple[Any, list["Atom"]]]:
    """Every branch of a kink node with the condition under which the node equals it."""
    kind, args = defs[node]
    if kind is sp.Abs:
        a = args[0]
        return [(a, [Atom(a)]), (-a, [Atom(-a)])]
    if kind is sp.sign:
        a = args[0]
        return [(sp.Integer(1), [Atom(a, True)]), (sp.Integer(-1), [Atom(-a, True)]),
                (sp.Integer(0), [Atom(a), Atom(-a)])]
    out = []
    for i, a in enumerate(args):
        if kind is sp.Min:
            conds = [Atom(b - a) for j, b in enumerate(args) if j != i]
        else:
            conds = [Atom(a - b) for j, b in enumerate(args) if j != i]
        out.append((a, conds))
    return out


@functools.lru_cache(maxsize=4096)
def _factored(g: Any) -> tuple[Any, tuple[tuple[Any, int], ...]]:
    """g = c · Π fᵢ^eᵢ (numerator and denominator factors, denominators with negative eᵢ)."""
    num, den = sp.fraction(sp.cancel(sp.together(g)))
    c_num, f_num = sp.factor_list(sp.expand(num))
    c_den, f_den = sp.factor_list(sp.expand(den))
    factors = tuple((f, int(e)) for f, e in f_num) + tuple((f, -int(e)) for f, e in f_den)
    return sp.Rational(c_num) / sp.Rational(c_den) if c_num.is_Rational and c_den.is_Rational else c_num / c_den, factors


@functools.lru_cache(maxsize=16384)
def _ratio(f: Any, a: Any) -> Any:
    """f / a when it is a nonzero number, else None."""
    if a == 0 or f.free_symbols != a.free_symbols:  # cheap necessary condition
        return None
    r = sp.cancel(f / a)
    return r if r.is_number and r != 0 and r.is_real else None


class _BoxProver:
    def __init__(self, abstraction: Abstraction, symbols: tuple[sp.Symbol, ...], lo: NDArray[np.float64],
                 hi: NDArray[np.float64]):
        boxes = {s: (lo[j:j + 1].copy(), hi[j:j + 1].copy()) for j, s in enumerate(symbols)}
        self.ev = IntervalEvaluator(boxes, 1)
        self.defs = abstraction.defs
        # Enclose every kink symbol by its definition (sound whatever branch a case assumes);
        # definitions only refer to earlier symbols.
        for d, (kind, args) in self.defs.items():
            vals = [self.ev.value(a) for a in args]
            if kind is sp.Min:
                out = (np.min([v[0] for v in vals], axis=0), np.min([v[1] for v in vals], axis=0))
            elif kind is sp.Max:
                out = (np.max([v[0] for v in vals], axis=0), np.max([v[1] for v in vals], axis=0))
            elif kind is sp.Abs:
                out = iv.iabs(vals[0])
            else:
                out = (np.sign(vals[0][0]), np.sign(vals[0][1]))
            boxes[d] = out
        self.cases = 0

    def bounds(self, e: Any) -> tuple[float, float]:
        lo, hi = self.ev.value(e)
        return float(lo[0]), float(hi[0])

    # --- signs -----------------------------------------------------------------------------------
    def sign_of(self, f: Any, atoms: list[Atom]) -> int | None:
        """+1 if f ≥ 0, −1 if f ≤ 0 is certain on box ∩ atoms (0 if both), else None."""
        if f.is_zero:
            return 0
        lo, hi = self.bounds(f)
        nonneg = bool(f.is_nonnegative) or lo >= 0
        nonpos = bool(f.is_nonpositive) or hi <= 0
        for atom in atoms:
            if nonneg and nonpos:
                break
            if _free(atom.expr) & self.defs.keys():
                continue
            r = _ratio(f, atom.expr)
            if r is not None:
                nonneg, nonpos = (True, nonpos) if r > 0 else (nonneg, True)
        if nonneg and nonpos:
            return 0
        return 1 if nonneg else -1 if nonpos else None

    def vacuous(self, atoms: list[Atom]) -> bool:
        """Do the atoms contradict each other on the box?"""
        for atom in atoms:
            if atom.expr.is_number:
                if atom.expr < 0 or (atom.strict and atom.expr <= 0):
                    return True
                continue
            _, hi = self.bounds(atom.expr)
            if hi < 0 or (atom.strict and hi <= 0):
                return True
        # Positive combinations of two atoms that eliminate a symbol appearing linearly in both.
        plain = tuple(a for a in atoms if not (_free(a.expr) & self.defs.keys()))
        contradiction, combinations = _combinations(plain)
        if contradiction:
            return True
        for r, strict in combinations:
            _, hi = self.bounds(r)
            if hi < 0 or (strict and hi <= 0):
                return True
        return False

    # --- the claim on one case -------------------------------------------------------------------
    def smooth(self, g: Any, atoms: list[Atom]) -> bool:
        lo, _ = self.bounds(g)
        if lo >= 0:
            return True
        if sp.count_ops(g) > 400:
            return False
        c, factors = _factored(g)
        if c == 0:
            return True
        sign = 1 if c > 0 else -1
        for f, e in factors:
            if e % 2 == 0:
                continue
            s = self.sign_of(f, atoms)
            if s is None:
                return False
            if s == 0:
                return e > 0  # a zero numerator factor makes g = 0
            sign *= s
        return sign > 0

    def prove(self, g: Any, atoms: list[Atom]) -> bool:
        self.cases += 1
        if self.cases > MAX_CASES:
            return False
        defs = self.defs
        # Decided branches first: the interval values of the arguments pick one on the whole box.
        while True:
            mapping = {}
            for node in set(_kinks(g, defs)) | {k for a in atoms for k in _kinks(a.expr, defs)}:
                choice = self.decided(node)
                if choice is not None:
                    mapping[node] = choice
            if not mapping:
                break
            g = g.xreplace(mapping)
            atoms = [a.replace(mapping) for a in atoms]
        if self.vacuous(atoms):
            return True
        in_g = _kinks(g, defs)
        in_atoms = {k for a in atoms for k in _kinks(a.expr, defs)}
        if not in_g and not in_atoms:
            return self.smooth(g, atoms)
        # Monotone envelopes: a Min that g decreases in (a Max it increases in) may be replaced
        # by any one of its arguments, a lower bound of g with no condition.
        # Atoms that mention the node are dropped for this (fewer hypotheses: still sound).
        for node in in_g:
            kind, args = defs[node]
            if kind not in (sp.Min, sp.Max):
                continue
            slope = self.slope(g, node, atoms)
            if slope is None or (kind is sp.Min and slope > 0) or (kind is sp.Max and slope < 0):
                continue
            kept = [a for a in atoms if node not in _free(a.expr)]
            for arg in sorted(args, key=lambda a: (len(_kinks(a, defs)), sp.count_ops(a))):
                if self.prove(g.xreplace({node: arg}), kept):
                    return True
            break
        # Otherwise split a node into its branches: every case must hold.
        node = (in_g or sorted(in_atoms, key=lambda s: s.name))[0]
        for value, conds in _branches(node, defs):
            mapping = {node: value}
            if not self.prove(g.xreplace(mapping), [a.replace(mapping) for a in atoms] + conds):
                return False
        return True

    def decided(self, node: Any) -> Any:
        kind, args = self.defs[node]
        if kind in (sp.Abs, sp.sign):
            lo, hi = self.bounds(args[0])
            if lo >= 0 and (kind is sp.Abs or lo > 0):
                return args[0] if kind is sp.Abs else sp.Integer(1)
            if hi <= 0 and (kind is sp.Abs or hi < 0):
                return -args[0] if kind is sp.Abs else sp.Integer(-1)
            return None
        vals = [self.bounds(a) for a in args]
        for i, (lo_i, hi_i) in enumerate(vals):
            others = [v for j, v in enumerate(vals) if j != i]
            if kind is sp.Min and all(hi_i <= lo_j for lo_j, _ in others):
                return args[i]
            if kind is sp.Max and all(lo_i >= hi_j for _, hi_j in others):
                return args[i]
        return None

    def slope(self, g: Any, node: Any, atoms: list[Atom]) -> int | None:
        """The sign of ∂g/∂node on box ∩ atoms (+1 nondecreasing, −1 nonincreasing, 0 constant)."""
        d = _derivative(g, node)
        if d.has(node):
            return None  # nonlinear in the node: the envelope argument would need more care
        if _free(d) & self.defs.keys():
            lo, hi = self.bounds(d)
            return 0 if lo >= 0 and hi <= 0 else 1 if lo >= 0 else -1 if hi <= 0 else None
        return self.sign_of(d, atoms)


@functools.lru_cache(maxsize=4096)
def _derivative(g: Any, node: Any) -> Any:
    return sp.diff(g, node)


@functools.lru_cache(maxsize=4096)
def _combinations(atoms: tuple[Atom, ...]) -> tuple[bool, tuple[tuple[Any, bool], ...]]:
    """Eliminations of one symbol between two atoms: (symbolically contradictory, the others)."""
    out = []
    for i, p in enumerate(atoms):
        for q in atoms[i + 1:]:
            if not (p.strict or q.strict):
                continue  # the contradictions this finds come from a strict atom (h < 0 in a shell)
            for x in sorted(p.expr.free_symbols & q.expr.free_symbols, key=str):
                r = _eliminate(p.expr, q.expr, x)
                if r is None:
                    continue
                strict = p.strict or q.strict
                if r.is_number:
                    if r < 0 or (strict and r <= 0):
                        return True, ()
                    continue
                if strict and _surely_nonpositive(r):  # e.g. -v²/4 > 0
                    return True, ()
                out.append((r, strict))
    return False, tuple(out)


def _surely_nonpositive(r: Any) -> bool:
    """Every term of r is a negative number times even powers: r ≤ 0 (a cheap structural test)."""
    for term in sp.Add.make_args(r):
        c, rest = term.as_coeff_Mul()
        if not (c.is_number and c < 0):
            return False
        for factor in sp.Mul.make_args(rest):
            if factor == 1:
                continue
            if not (isinstance(factor, sp.Pow) and factor.exp.is_Integer and factor.exp % 2 == 0
                    and factor.base.is_real):
                return False
    return True


@functools.lru_cache(maxsize=16384)
def _eliminate(p: Any, q: Any, x: sp.Symbol) -> Any:
    """|b|·p + |a|·q when p = a·x + …, q = b·x + … with constant a, b of opposite signs."""
    a, b = sp.diff(p, x), sp.diff(q, x)
    if not (a.is_number and b.is_number) or a == 0 or b == 0 or (a > 0) == (b > 0):
        return None
    return sp.expand(abs(b) * p + abs(a) * q)


def prove_nonnegative(g: Any, atoms: list[Atom], symbols: tuple[sp.Symbol, ...], lo: NDArray[np.float64],
                      hi: NDArray[np.float64]) -> NDArray[np.bool_]:
    """For each box, is g ≥ 0 proved at every point of the box where all atoms hold?"""
    done = np.zeros(len(lo), dtype=bool)
    abstraction = Abstraction()
    try:
        g_a = abstraction.of(g)
        atoms_a = [Atom(abstraction.of(a.expr), a.strict) for a in atoms]
    except UnsupportedExpression:
        return done
    for k in range(len(lo)):
        try:
            prover = _BoxProver(abstraction, symbols, lo[k], hi[k])
            done[k] = prover.prove(g_a, atoms_a)
        except (UnsupportedExpression, TypeError, ZeroDivisionError, BasePolynomialError):
            done[k] = False  # sympy could not take this case apart (factor of exp(1000x) …): undecided
    return done


class BudgetedCases:
    """:func:`prove_nonnegative` of g on box ∩ atoms as a search's discharger, for at most
    ``budget`` boxes in all: past that a box is left undecided (never a wrong answer), so a set
    the analysis cannot decide costs a bounded amount of work, the same on every machine."""

    def __init__(self, g: Any, atoms: list[Atom], symbols: tuple[sp.Symbol, ...], budget: int):
        self.g, self.atoms, self.symbols, self.left = g, atoms, symbols, budget

    def __call__(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.bool_]:
        done = np.zeros(len(lo), dtype=bool)
        k = min(len(lo), self.left)
        self.left -= k
        if k:
            done[:k] = prove_nonnegative(self.g, self.atoms, self.symbols, lo[:k], hi[:k])
        return done
