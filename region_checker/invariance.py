"""Positive invariance of A = {h_i ≥ 0} under ẋ = f(x), or under a switched field (modes).

:func:`invariant` — A is positively invariant if, for each i, ḣ_i ≥ 0 on the exterior shell
−δ ≤ h_i < 0 where the other constraints (nearly) hold: then no constraint can be the first to
turn negative (see the function for the argument). Tight shells — a safety filter that enforces
its barrier with equality, full braking that keeps the braking point fixed — are decided by the
case analysis of :mod:`region_checker.cases`. Refutations: a boundary state where the field
points out of A, *certified* with intervals: on a box B around x0, ḣ_i ≤ −c and |f| ≤ M, so the
state leaves A before it can leave B.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker.cases import Atom, prove_nonnegative
from region_checker.domain import Domain
from region_checker.evaluate import (UnsupportedExpression, constant_interval, float_function, interval_truth,
                                     interval_value)
from region_checker.exact import exact_value, rationalized, sign
from region_checker.regularity import box_evaluator, irregularity, periodic_in
from region_checker.scope import domain_scope
from region_checker.search import find_point
from region_checker.vector_field import Field, exact_field, lie_derivative
from region_checker.verdict import Result, Verdict
from region_checker.witness import verify_point


# --- positive invariance ------------------------------------------------------------------------------
def certify_exit(h: list[Any], i: int, hdot: Any, f: Field, domain: Domain, x0: NDArray[np.float64],
                  active: Any = sp.true) -> dict[str, Any] | None:
    """Prove with intervals that the trajectory from x0 ∈ A leaves A through {h_i = 0} (under a
    mode of a switched system: ``active`` must hold on the whole box, so the mode stays active)."""
    symbols = domain.symbols
    inside = verify_point(sp.And(*[hj >= 0 for hj in h]), domain, x0)  # x0 ∈ A ∩ D, exactly
    if inside is None:
        return None
    point = {s: exact_value(inside[s.name]) for s in symbols}
    try:
        h0 = constant_interval(h[i].xreplace(point))[1]  # an upper bound of h_i(x0) ≥ 0
    except UnsupportedExpression:
        return None
    x0 = np.array([constant_interval(point[s])[0] for s in symbols])
    fs = [f.get(s, sp.Integer(0)) for s in symbols]
    for radius in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        r = radius * (1 + np.abs(x0))
        lo, hi = (x0 - r)[None, :], (x0 + r)[None, :]
        # ḣ_i is the derivative of t ↦ h_i(x(t)) only where h_i is C¹.
        if irregularity(h[i], box_evaluator({s: (lo[0, j], hi[0, j]) for j, s in enumerate(symbols)}),
                        allow_abs_products=True) is not None:
            return None
        if active is not sp.true:
            try:
                surely_active, _ = interval_truth(active, symbols, lo, hi)
            except UnsupportedExpression:
                return None
            if not surely_active[0]:
                continue
        try:
            dlo, dhi = interval_value(hdot, symbols, lo, hi)
            speeds = [interval_value(fx, symbols, lo, hi) for fx in fs]
        except UnsupportedExpression:
            return None
        c = -dhi[0]
        if not c > 0:
            continue
        M = np.array([max(abs(a[0][0]), abs(a[1][0])) for a in speeds])
        with np.errstate(divide="ignore"):
            t_box = float(np.min(np.where(M > 0, r / M, np.inf)))
        # A margin of 1 % absorbs the rounding of r / M and c · t (both far coarser than an ulp).
        if h0 < 0.99 * c * t_box:
            return {"state": inside,
                    "h": h0, "outward_rate": -float(dhi[0]), "exit_within_s": h0 / c}
    return None


def project_to_boundary(h: Any, symbols: tuple[sp.Symbol, ...], x: NDArray[np.float64],
                        inward: float = 1e-9) -> NDArray[np.float64]:
    """Newton steps along ∇h onto {h = 0}, then a step of ``inward`` (relative) back into h > 0."""
    hf = float_function(symbols, h)
    grad = [float_function(symbols, sp.diff(h, s)) for s in symbols]
    X = np.array(x, dtype=float)[None, :]
    with np.errstate(all="ignore"):
        for _ in range(12):
            value = float(np.asarray(hf(*X.T)).ravel()[0])
            G = np.array([float(np.asarray(g(*X.T)).ravel()[0]) for g in grad])
            X = X - (value / max(float(G @ G), 1e-300)) * G[None, :]
        G = np.array([float(np.asarray(g(*X.T)).ravel()[0]) for g in grad])
        X = X + inward * (1 + np.abs(X).max()) * G[None, :] / max(float(np.sqrt(G @ G)), 1e-300)
    return X[0]


def _exit_candidates(h: list[Any], i: int, hdot: Any, domain: Domain, n: int, seed: int,
                     active: Any = sp.true) -> NDArray[np.float64]:
    """Points on {h_i = 0} (Newton projection) inside the other constraints, most outward first."""
    lo, hi = domain.float_box
    rng = np.random.default_rng(seed)
    X = lo + rng.random((n, len(lo))) * (hi - lo)
    symbols = domain.symbols
    hf = float_function(symbols, h[i])
    grad = [float_function(symbols, sp.diff(h[i], s)) for s in symbols]
    with np.errstate(all="ignore"):
        for _ in range(8):
            value = np.broadcast_to(np.asarray(hf(*X.T), dtype=float), (n,))
            G = np.column_stack([np.broadcast_to(np.asarray(g(*X.T), dtype=float), (n,)) for g in grad])
            norm2 = np.maximum((G * G).sum(axis=1), 1e-300)
            X = X - (value / norm2)[:, None] * G
        value = np.broadcast_to(np.asarray(hf(*X.T), dtype=float), (n,))
        G = np.column_stack([np.broadcast_to(np.asarray(g(*X.T), dtype=float), (n,)) for g in grad])
        # Step just inside A along the gradient of h_i so the start state is in A.
        X = X + (1e-9 * (1 + np.abs(X).max(axis=1)) / np.sqrt(np.maximum((G * G).sum(axis=1), 1e-300)))[:, None] * G
        ok = np.all((X >= lo) & (X <= hi), axis=1) & np.isfinite(X).all(axis=1)
        for j, hj in enumerate(h):
            hv = np.broadcast_to(np.asarray(float_function(symbols, hj)(*X.T), dtype=float), (n,))
            ok &= hv >= 0
        rate = np.broadcast_to(np.asarray(float_function(symbols, hdot)(*X.T), dtype=float), (n,))
        if active is not sp.true:
            ok &= np.broadcast_to(np.asarray(float_function(symbols, active)(*X.T), dtype=bool), (n,))
    ok &= rate < 0
    order = np.argsort(rate[ok])
    return X[ok][order]


SHELL_DEPTH = sp.Rational(1, 1000)


def shell_hull(h: list[Any]) -> Any:
    """{h ≥ −δ}: the set {h ≥ 0} with the exterior shells the invariance search examines."""
    return sp.And(*[hi_ + SHELL_DEPTH >= 0 for hi_ in h])


def _shell_condition(h: list[Any], i: int, hdot: Any, established: list[int], domain: Domain, seed: int,
                     region: Any = sp.true, **budget: Any) -> Any:
    """Search for a state of the exterior shell of h_i where ḣ_i < 0 (empty: the face holds)."""
    delta = SHELL_DEPTH
    atoms = [Atom(h[i] + delta), Atom(-h[i], strict=True)]
    atoms += [Atom(h[j]) if j in established else Atom(h[j] + delta) for j in range(len(h)) if j != i]
    shell = sp.And(*[a.expr > 0 if a.strict else a.expr >= 0 for a in atoms])
    symbols = domain.symbols
    # Split the coordinates of the constraint first: the case analysis usually needs only
    # those narrow (the control law's other inputs drop out of its envelopes).
    weights = {s: 1.0 if s in h[i].free_symbols else 0.02 for s in symbols}
    # No up-front random sampling: the shell is thin, samples of D almost never land in it.
    budget.setdefault("falsify_samples", 0)
    return find_point(sp.And(shell, region, hdot < 0), domain, seed=seed, split_weights=weights,
                      discharge=lambda lo, hi: prove_nonnegative(hdot, atoms, symbols, lo, hi), **budget)


def split_constraints(h: list[Any]) -> list[Any]:
    """Equivalent constraints without a kink at the top: Min(a, b) ≥ 0 is a ≥ 0 and b ≥ 0, and
    r − k·|a| ≥ 0 (k > 0) is r − k·a ≥ 0 and r + k·a ≥ 0."""
    out: list[Any] = []
    pending = list(h)
    while pending:
        e = pending.pop(0)
        if isinstance(e, sp.Min):
            pending[:0] = list(e.args)
            continue
        terms = sp.Add.make_args(e)
        split = next(((t, ka) for t in terms if (ka := _negative_abs(t)) is not None), None)
        if split is not None:
            term, (k, a) = split
            rest = e - term
            pending[:0] = [rest - k * a, rest + k * a]
            continue
        out.append(e)
    return out


def _negative_abs(t: Any) -> tuple[Any, Any] | None:
    """(k, a) when the term is −k·|a| with a number k > 0."""
    coeff, rest = t.as_coeff_Mul()
    if isinstance(rest, sp.Abs) and coeff.is_number and sign(coeff) == -1:
        return -coeff, rest.args[0]
    return None


def _fieldless_on_shell(h: list[Any], modes: list[Mode], domain: Domain, seed: int) -> str | None:
    """Why a mode without a field is a problem: it may be active within δ outside A (None: not)."""
    near = sp.And(*[hi_ + SHELL_DEPTH >= 0 for hi_ in h], sp.Or(*[hi_ < 0 for hi_ in h]))
    for m in modes:
        outcome = find_point(sp.And(near, m.region), domain, seed=seed, max_boxes=50_000, deadline=10.0)
        if outcome.status != "empty":
            return f"{m.name} has no controller and may be active at the boundary"
    return None


def _barrier_irregularity(h: list[Any], domain: Domain) -> str | None:
    """Why the shell criterion does not apply (None: it does). It needs every h_i C¹ on D, and
    2π-periodic in every angle it depends on (else h_i jumps where the angle wraps)."""
    lo, hi = domain.float_box
    ev = box_evaluator({s: (a, b) for s, a, b in zip(domain.symbols, lo, hi)})
    for hi_ in h:
        reason = irregularity(hi_, ev, allow_abs_products=True)
        if reason is not None:
            return f"the constraint {sp.sstr(hi_)} >= 0 is not proved C¹ on the domain ({reason})"
        for j, s in enumerate(domain.symbols):
            if domain.periodic and domain.periodic[j] and not periodic_in(hi_, s):
                return (f"the constraint {sp.sstr(hi_)} >= 0 is not 2π-periodic in the angle {s.name}: it jumps where "
                        f"{s.name} wraps, and the set is left there")
    return None


@dataclass(frozen=True)
class Mode:
    """One leaf of a switched system: its field, a superset of where it can be active (its
    obligations hold there), and a subset of where it certainly is active (for exit certificates)."""

    name: str
    field: Field | None  # None: no field (nothing may be claimed where this mode meets the shell)
    region: Any = sp.true
    active: Any = sp.true


def invariant(h: list[Any], f: Field | None, domain: Domain, claim: str = "A positively invariant",
              seed: int = 0, modes: list[Mode] | None = None, reads: tuple[Any, ...] = (), **budget: Any) -> Result:
    """Positive invariance of A = {h_i ≥ 0 for all i} on D under ẋ = f(x).

    Proof (an exterior-shell form of Nagumo's condition, sound for continuous f and C¹ h_i, with
    no regularity or uniqueness assumption): for each i, ḣ_i ≥ 0 wherever −δ ≤ h_i < 0 and the
    other constraints hold — exactly (h_j ≥ 0) for those already established, up to δ for the
    rest. Then no constraint can be the first to turn negative: just after the first exit time
    every h_j ≥ −δ, the established ones stay ≥ 0 by induction, and a violated h_i would have to
    decrease somewhere on its shell. Established constraints are fixed in order, which lets a
    constraint rely on the others (|y| ≤ y_m on the braking constraint |s| ≤ y_m).

    Refutation: a boundary state where the field points out of A, certified with intervals. A few
    candidates are tried first (cheap); if a shell then fails, a wider search runs before the
    verdict is left unknown.

    Scope (:mod:`region_checker.scope`): the proof reads h, every ḣ_i, the modes' regions and the
    caller's ``reads`` (what else its argument rests on, such as the regions of modes it removed
    as never active there); a coordinate among them that A does not keep inside D, and that is not
    read only through thresholds inside its bounds, becomes an assumption of the result.
    """
    start = time.perf_counter()
    h = split_constraints([rationalized(hi_) for hi_ in h])
    modes = modes if modes is not None else [Mode("", f)]
    reason = _barrier_irregularity(h, domain)
    if reason is None and any(m.field is None for m in modes):
        # A mode without a field may be active only where it cannot reach the shell.
        reason = _fieldless_on_shell(h, [m for m in modes if m.field is None], domain, seed)
    if reason is not None:
        return Result(claim, Verdict.UNKNOWN, "exterior-shell condition (not applicable)", detail=reason,
                      seconds=time.perf_counter() - start)
    modes = [Mode(m.name, exact_field(m.field), m.region, m.active) for m in modes if m.field is not None]
    fields = [m.field for m in modes if m.field is not None]
    hdots_of = [[lie_derivative(hi_, field) for hi_ in h] for field in fields]
    hdots = [sp.Tuple(*[d[i] for d in hdots_of]) for i in range(len(h))]  # for the domain note only
    named = len(modes) > 1 or bool(modes and modes[0].name)

    def refuted(samples: int, tries: int, boxes: int) -> Result | None:
        for m, mdots in zip(modes, hdots_of):
            assert m.field is not None
            for i, hi_ in enumerate(h):
                for x0 in _exit_candidates(h, i, mdots[i], domain, samples, seed, m.active)[:tries]:
                    exit_ = certify_exit(h, i, mdots[i], m.field, domain, x0, m.active)
                    if exit_ is not None:
                        under = f" under {m.name}" if named else ""
                        return Result(claim, Verdict.REFUTED, "boundary state with outward velocity, certified by intervals",
                                      detail=(f"at the boundary of {sp.sstr(hi_)} >= 0 the state leaves{under} at rate "
                                              f"{exit_['outward_rate']:.4g} (within {exit_['exit_within_s']:.2g} s)"),
                                      counterexample=exit_["state"], boxes=boxes, seconds=time.perf_counter() - start,
                                      extra={"outward_rate": exit_["outward_rate"], "constraint": sp.sstr(hi_),
                                             "mode": m.name})
        return None

    # A certified exit refutes at once, and is cheap to look for: try the most outward few first.
    quick = refuted(1000, 4, 0)
    if quick is not None:
        return quick
    budget.setdefault("deadline", 30.0)
    boxes = 0
    established: list[int] = []
    outcomes: dict[int, Any] = {}
    # Try the most complex constraints first: simple bounds tend to follow from them (|y| <= y_m
    # from the braking constraints), rarely the other way round. Any order is sound.
    order = sorted(range(len(h)), key=lambda k: -sp.count_ops(h[k]))
    progress = True
    while progress and len(established) < len(h):
        progress = False
        for i in order:
            if i in established:
                continue
            # Every mode that can be active on the shell must keep h_i from decreasing there.
            for m, mdots in zip(modes, hdots_of):
                outcome = _shell_condition(h, i, mdots[i], established, domain, seed, region=m.region, **budget)
                boxes += outcome.boxes
                outcomes[i] = outcome
                if outcome.status != "empty":
                    break
            else:
                established.append(i)
                progress = True
    if len(established) == len(h):
        sequence = ", ".join(f"{sp.sstr(h[i])} >= 0" for i in established)
        # The shells searched lie just outside A, within A widened by δ: only where that widened set
        # stays inside the domain did the search, made over the domain, see the whole shell. So it
        # is the widened set that must keep a coordinate inside (A itself would be circular: a
        # constraint on the domain's bound has its shell entirely outside the domain).
        A = shell_hull(h)
        assumed, discharged = domain_scope([*h, *hdots, *(m.region for m in modes), *reads], A, domain, seed)
        scope = ("every coordinate the proof reads is kept inside the domain or read only through thresholds "
                 "inside it, so it holds for all time" if not assumed else
                 "holds while " + ", ".join(a.text for a in assumed) + " (A does not keep it inside the domain)")
        return Result(claim, Verdict.PROVED,
                      "exterior-shell condition dh_i/dt >= 0 where -δ <= h_i < 0 (interval branch-and-bound with "
                      "case analysis)",
                      detail=f"δ = {SHELL_DEPTH}; constraints established in the order {sequence}; for every "
                             f"absolutely continuous solution; {scope}",
                      boxes=boxes, seconds=time.perf_counter() - start, assumptions=assumed, discharged=discharged,
                      extra={"assumed_bounds": [a.key.split(":")[1] for a in assumed]})
    # A face failed or stayed undecided: a wider search for a certified exit before "unknown".
    thorough = refuted(4000, 20, boxes)
    if thorough is not None:
        return thorough
    i = next(k for k in order if k not in established)
    outcome = outcomes[i]
    if outcome.status == "witness":
        detail = (f"d/dt({sp.sstr(h[i])}) < 0 at a verified state just outside {sp.sstr(h[i])} >= 0, and no "
                  f"exit through the boundary was certified")
    else:
        detail = f"the shell condition for {sp.sstr(h[i])} >= 0 is undecided (volume {outcome.undecided_fraction:.2e})"
    return Result(claim, Verdict.UNKNOWN, "exterior-shell condition (interval branch-and-bound)", detail=detail,
                  counterexample=outcome.witness, boxes=boxes, undecided_fraction=outcome.undecided_fraction,
                  seconds=time.perf_counter() - start)
