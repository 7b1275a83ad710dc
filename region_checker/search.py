"""Deciding whether a predicate has a point in a box domain: falsify first, then prove.

:func:`find_point` returns a verified witness, a proof of emptiness (every box of a finite
cover certainly violates the predicate, by outward-rounded interval arithmetic), or the
undecided remainder. A witness is reported only after it re-evaluates as true exactly (sympy) or
with mpmath at 50 digits; float evaluation only proposes candidates.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from sympy.core.relational import Relational

from region_checker.domain import Domain, SearchOutcome
from region_checker.evaluate import UnsupportedExpression, constant_interval, float_function, interval_truth
from region_checker.exact import sign
from region_checker.propositional import DNF_TERMS, dnf_terms, propositionally_unsatisfiable
from region_checker.symbolic import symbolic_stage
from region_checker.witness import falsify, verify_box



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
    small = isinstance(p, sp.And | sp.Or | sp.Not) and sp.count_ops(p) < 400 and dnf_terms(sp.to_nnf(p)) <= DNF_TERMS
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
               prune: Discharger | None = None,
               split_weights: dict[sp.Symbol, float] | None = None) -> SearchOutcome:
    """Is there x ∈ D with p(x)? Proves emptiness, finds a verified witness, or gives up.

    ``discharge`` drops boxes proved to hold no point of p. ``prune`` drops boxes that hold no
    point the caller's claim is about, though they may hold points of p (p is then a sufficient
    condition the caller can afford to relax box by box): it runs before witnesses are sought, so
    a witness is never a point of a pruned box."""
    start = time.perf_counter()
    p = symbolic_stage(p)
    if p is sp.false:
        return SearchOutcome("empty", method="symbolic", seconds=time.perf_counter() - start)
    first = verify_box(p, domain, box_lo, box_hi)  # the box's simplest exact point
    if first is not None and not _pruned_at(prune, domain, first):
        return SearchOutcome("witness", first, method="simplest point of the domain, verified exactly",
                             seconds=time.perf_counter() - start)
    witness, samples = (falsify(p, domain, falsify_samples, seed, box=(box_lo, box_hi)) if falsify_samples
                        else (None, 0))
    if witness is not None and not _pruned_at(prune, domain, witness):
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
        if prune is not None:
            rows = np.flatnonzero(~certainly_false)
            if len(rows):
                pruned = rows[np.asarray(prune(lo[rows], hi[rows]), dtype=bool)]
                certainly_false, certainly_true = certainly_false.copy(), certainly_true.copy()
                certainly_false[pruned], certainly_true[pruned] = True, False

        def witness_among(rows: list[int]) -> SearchOutcome | None:
            nonlocal verified_tries
            for k in rows:
                verified_tries += 1
                w = verify_box(p, domain, lo[k], hi[k])
                if w is not None and not _pruned_at(prune, domain, w):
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


def _pruned_at(prune: Discharger | None, domain: Domain, witness: dict[str, Any]) -> bool:
    """Whether ``prune`` drops the point box of a witness: then it is no point of the claim, and
    its box is split further instead (finer boxes are pruned where the point is)."""
    if prune is None:
        return False
    x = np.array([float(witness[s.name]) for s in domain.symbols])
    return bool(np.asarray(prune(x[None, :], x[None, :]), dtype=bool)[0])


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
