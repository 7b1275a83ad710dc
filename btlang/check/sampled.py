"""Tested checks: simulating sampled starts of a set under one controller, for invariance (an exit
refutes only when certified by intervals) and for reaching a target."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.check.facts import Stage
from btlang.check.report import assumed_unknown, timed
from region_checker import Result, Verdict
from region_checker.evaluate import float_function


VALIDATED_BOXES = 256   # start boxes, all rounds together
VALIDATED_ROUNDS = 3     # bisections of the failed boxes
REACH_DT = 0.01          # the tested reach claims' RK4 step (and the BT tick)
WORST_TIME_AGREEMENT = 0.25  # relative: the worst arrival time at dt and at dt/2 (a swing-up can shift by a swing)


def _with(result: Result, note: str) -> Result:
    """The result with a note added to its detail."""
    return dataclasses.replace(result, detail=f"{result.detail}; {note}")


def _bisect(lo: NDArray[np.float64], hi: NDArray[np.float64], domain: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Halve each box along its widest side relative to the domain."""
    from region_checker.search import halve_boxes

    dlo, dhi = domain.float_box
    return halve_boxes(lo, hi, np.argmax((hi - lo) / np.where(dhi > dlo, dhi - dlo, 1.0), axis=1))


def reach_times(sim: Any, symbols: list[Any], starts: NDArray[np.float64], controller: str | None, target: Any,
                stay_in: Any, horizon: float, dt: float = REACH_DT,
                halved: bool = False) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """RK4 under ``controller`` from each start until it is in ``target`` (its time, NaN if never
    within ``horizon``, or if its solution leaves every float bound first) or leaves ``stay_in``
    first (escaped). Each row is integrated on its own terms: the result for a start does not
    depend on the others in the array.

    With ``halved`` every start is also run at step dt/2, in the same array (the cost is per
    iteration, not per row): each iteration advances the first half of the rows by dt and the
    second half by dt/2. The half-step rows exist only to confirm a run in which every start
    arrives: once a start fails at dt (it escapes, or the horizon passes), they are dropped and
    come back NaN. The first half of the rows returned is at dt, the second at dt/2."""
    from btlang.regions.dispatch import vectorize_predicate

    if halved and getattr(sim, "_rk4_kernel", None) is not None:  # a compiled kernel takes one step
        full, half = (reach_times(sim, symbols, starts, controller, target, stay_in, horizon, d) for d in (dt, dt / 2))
        return np.concatenate([full[0], half[0]]), np.concatenate([full[1], half[1]])
    reach = vectorize_predicate(symbols, target)
    stay = vectorize_predicate(symbols, stay_in) if stay_in is not None else None
    m0 = len(starts)
    X = np.concatenate([starts, starts]) if halved else starts.copy()
    n = len(X)
    step = np.full(n, dt)
    if halved:
        step[m0:] = dt / 2
    last = int(horizon / dt)  # the dt rows' last check, at t = last·dt; the dt/2 rows' at 2·last
    t_hit = np.full(n, np.nan)
    escaped = np.zeros(n, dtype=bool)
    alive = np.arange(n)  # the starts still on their way: only these are integrated further
    for k in range((2 if halved else 1) * last + 1):
        if k > last:
            alive = alive[alive >= m0]  # the dt rows are past the horizon
        Xa = X[alive]
        with np.errstate(all="ignore"):
            hit = np.broadcast_to(np.asarray(reach(*Xa.T), dtype=bool), (len(alive),))
            t_hit[alive[hit]] = k * step[alive[hit]]
            if stay is not None:
                inside = np.broadcast_to(np.asarray(stay(*Xa.T), dtype=bool), (len(alive),))
                escaped[alive[~hit & ~inside]] = True
        alive = alive[~hit & ~escaped[alive]]
        if halved and (escaped[:m0].any() or (k >= last and (alive < m0).any())):
            alive = alive[alive < m0]  # a dt start failed: nothing left to confirm
            if k >= last:
                break
        if len(alive) == 0:
            break
        Xa = X[alive]
        m = len(alive)
        U = sim.inputs(Xa, np.full(m, -1), only=controller)
        X_next = sim._rk4(Xa, U, step[alive] if halved else dt, np.full(m, -1), controller, escapes=True)
        # A step that leaves every float bound ends the solution (a finite escape time, or a
        # singularity): that start never arrives, and it is integrated no further.
        ended = ~np.all(np.isfinite(X_next), axis=1)
        X[alive] = X_next
        alive = alive[~ended]
    return t_hit, escaped


def reach_piece(spec_path: str, controller: str | None, target: Any, stay_in: Any, starts: NDArray[np.float64],
                horizon: float, halved: bool = False) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`reach_times` for one piece of a tested check's starts, on a campaign worker: the
    spec loaded (once per worker process) from ``spec_path``."""
    from btlang.sim.workers import worker_allocator

    symbols, sim = _worker_simulator(spec_path)
    with worker_allocator():
        return reach_times(sim, symbols, starts, controller, target, stay_in, horizon, halved=halved)


@functools.lru_cache(maxsize=4)
def _worker_simulator(spec_path: str) -> tuple[list[Any], Any]:
    """The state symbols, in the domain's order, and a simulator of the spec at ``spec_path``:
    once per worker process."""
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator
    from btlang.lang.spec import load_spec

    spec = load_spec(spec_path)
    return [st.symbol for st in spec.states.values()], Simulator(compile_tree(spec))


class SampledStage(Stage):
    """A stage with tested claims: reach times and invariance from simulated starts."""

    def _reach_times(self, starts: NDArray[np.float64], controller: str | None, target: Any, stay_in: Any,
                     horizon: float, halved: bool = False) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """:func:`reach_times` over pieces of ``chunk_size`` starts (fixed by the sample count, never
        by the workers: the verdict and its numbers are the same on 1 or N workers), on the
        context's executor when it has one (the campaign seam: a process pool or Dask)."""
        assert self.ctx.domain is not None
        pieces = [starts[k:k + self.ctx.chunk_size] for k in range(0, len(starts), self.ctx.chunk_size)]
        if self.ctx.executor is None or len(pieces) == 1:
            sim, symbols = self.ctx.simulator(), list(self.ctx.domain.symbols)
            parts = [reach_times(sim, symbols, piece, controller, target, stay_in, horizon, halved=halved)
                     for piece in pieces]
        else:
            from btlang.sim.workers import run_tasks

            if self.ctx.spec_path is None:
                raise ValueError("a Checker with an executor needs spec_path (the workers load the spec)")
            tasks = [(self.ctx.spec_path, controller, target, stay_in, piece, horizon, halved) for piece in pieces]
            parts = run_tasks(self.ctx.executor, reach_piece, tasks,
                              lambda k: f"tested check: starts {k * self.ctx.chunk_size}–"
                                        f"{k * self.ctx.chunk_size + len(pieces[k]) - 1} of seed {self.ctx.seed}")
        if halved:  # each piece is [its starts at dt; at dt/2]: all at dt first, then all at dt/2
            parts = [(t[: len(t) // 2], e[: len(e) // 2]) for t, e in parts] + \
                    [(t[len(t) // 2:], e[len(e) // 2:]) for t, e in parts]
        return np.concatenate([t for t, _ in parts]), np.concatenate([e for _, e in parts])

    @timed
    def _tested_invariance(self, inside: Any, controller: str | None, unknown: Result,
                           constraints: list[Any] | None = None, f: dict[sp.Symbol, Any] | None = None) -> Result:
        """Simulate the controller from sampled states of the set. An exit is reported as refuted
        only when it is certified by intervals from the last state inside; otherwise it stays
        unknown, with the simulation as evidence."""
        from region_checker.invariance import certify_exit, project_to_boundary
        from region_checker.vector_field import lie_derivative

        starts = self.ctx.sample(inside, self.ctx.samples, self.ctx.seed + 2)
        if len(starts) == 0:
            return unknown
        assert self.ctx.domain is not None
        X = starts
        # A fixed step can step over a thin exit: no exit counts only when half the step sees none
        # either (and an exit seen at half the step is evidence like any other).
        left, last_inside, first_outside = self._exits(starts, controller, inside, REACH_DT)
        if not left.any():
            left, last_inside, first_outside = self._exits(starts, controller, inside, REACH_DT / 2)
        if not left.any():
            return Result(unknown.claim, Verdict.TESTED,
                          f"simulation (RK4, dt = {REACH_DT:g} s and {REACH_DT / 2:g} s) after the proof was undecided",
                          detail=f"no proof ({unknown.detail}); 0 of {len(X)} sampled starts left the set within 20 s",
                          samples=len(X))
        rows = np.flatnonzero(left)
        if constraints is not None and f is not None:
            h_fns = [float_function(self.ctx.domain.symbols, h) for h in constraints]
            for k in rows[:10]:
                for i, h in enumerate(constraints):
                    # The constraint the trajectory crossed: project onto its boundary, certify there.
                    with np.errstate(all="ignore"):
                        if float(np.asarray(h_fns[i](*first_outside[k])).ravel()[0]) >= 0:
                            continue
                    x0 = project_to_boundary(h, self.ctx.domain.symbols, last_inside[k])
                    exit_ = certify_exit(constraints, i, lie_derivative(h, f), f, self.ctx.domain, x0)
                    if exit_ is not None:
                        return Result(unknown.claim, Verdict.REFUTED,
                                      "simulation, then the exit certified by intervals",
                                      detail=(f"{len(rows)} of {len(X)} simulated starts left the set; from this "
                                              f"state the field leaves {sp.sstr(h)} >= 0 at rate "
                                              f"{exit_['outward_rate']:.4g}"),
                                      counterexample=exit_["state"], extra={"outward_rate": exit_["outward_rate"]})
        k = int(rows[0])
        return Result(unknown.claim, Verdict.UNKNOWN, "simulation (RK4, dt = 0.01 s)",
                      detail=(f"{len(rows)} of {len(X)} simulated starts left the set within 20 s (evidence "
                              "against invariance, not certified)"),
                      counterexample={s.name: float(v) for s, v in zip(self.ctx.domain.symbols, starts[k])})

    def _exits(self, starts: NDArray[np.float64], controller: str | None, inside: Any, dt: float,
               horizon: float = 20.0) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
        """RK4 at step ``dt`` from each start for ``horizon`` seconds: which left ``inside``, and
        the last state inside and the first outside of each that did."""
        assert self.ctx.domain is not None
        sim = self.ctx.simulator()
        fn = float_function(self.ctx.domain.symbols, inside)
        X = starts.copy()
        left = np.zeros(len(X), dtype=bool)
        last_inside, first_outside = X.copy(), X.copy()
        for _ in range(int(round(horizon / dt))):
            U = sim.inputs(X, np.full(len(X), -1), only=controller)
            X_next = sim._rk4(X, U, dt, np.full(len(X), -1), controller)
            with np.errstate(all="ignore"):
                out = ~np.broadcast_to(np.asarray(fn(*X_next.T), dtype=bool), (len(X),))
            newly = out & ~left
            last_inside[newly] = X[newly]
            first_outside[newly] = X_next[newly]
            left |= out
            X = X_next
        return left, last_inside, first_outside

    def _rest_point(self, controller: str | None, entry: Any, target: Any, starts: NDArray[np.float64],
                    claim: str) -> Result | None:
        """Refuted exactly when the controller's closed loop has a rest point in the start set and
        outside the target (see :mod:`btlang.check.equilibria`)."""
        from btlang.check.equilibria import rest_point

        assert self.ctx.domain is not None
        field = self.ctx.field_under(controller)
        g = self.ctx.spec.guarantees
        named = []
        for eq in (g.safety_equilibrium, g.goal_equilibrium) if g is not None else ():
            if eq:
                named.append({self.ctx.spec.states[k].symbol: v for k, v in eq.items()})
        lo, hi = self.ctx.domain.float_box
        sim = self.ctx.simulator()

        def numeric(X: NDArray[np.float64]) -> NDArray[np.float64]:
            return sim.plant(X, sim.inputs(X, np.full(len(X), -1), only=controller))

        point = rest_point(list(self.ctx.domain.symbols), field, numeric, entry, target, lo, hi, starts, named)
        if point is None:
            return None
        text = ", ".join(f"{s.name} = {sp.sstr(v)}" for s, v in point.items())
        return Result(claim, Verdict.REFUTED, "exact: a rest point of the leaf's closed loop",
                      detail=(f"f(x*, u(x*)) = 0 exactly at {text}, which lies in the start set and not in the "
                              "target: from there the leaf holds the state forever (sampling cannot see this "
                              "measure-zero set; a float simulation from the rounded point may drift off it "
                              "through round-off)"),
                      counterexample={s.name: float(v) for s, v in point.items()})

    @timed
    def _reach(self, starts: NDArray[np.float64], controller: str | None, target: Any, horizon: float,
               claim: str, stay_in: Any = None, entry: Any = None) -> Result:
        if len(starts) == 0:
            return assumed_unknown(claim, "no sample states found")
        if entry is not None:
            stuck = self._rest_point(controller, entry, target, starts, claim)
            if stuck is not None:
                return stuck
        assert self.ctx.domain is not None
        n = len(starts)
        # Every start at dt and at dt/2 together: the outcome must not depend on the step.
        t_both, escaped_both = self._reach_times(starts, controller, target, stay_in, horizon, halved=True)
        t_hit, escaped, t_half, escaped_half = t_both[:n], escaped_both[:n], t_both[n:], escaped_both[n:]
        missed = np.isnan(t_hit) | escaped
        if missed.any():
            k = int(np.flatnonzero(missed)[0])
            why = "left the region it must stay in" if escaped[k] else f"did not arrive within {horizon:g} s"
            return Result(claim, Verdict.UNKNOWN, "simulation (RK4, dt = 0.01 s)",
                          detail=(f"{int(missed.sum())} of {n} sampled starts failed; this one {why} "
                                  "(evidence against, not a proof)"),
                          counterexample={s.name: float(v) for s, v in zip(self.ctx.domain.symbols, starts[k])})
        unresolved = self._unresolved(starts, t_hit, escaped, t_half, escaped_half, claim)
        if unresolved is not None:
            return unresolved
        worst = float(max(np.nanmax(t_hit), np.nanmax(t_half)))  # the later of the two steps' times
        tested = Result(claim, Verdict.TESTED, f"simulation of sampled starts (RK4, dt = {REACH_DT:g} s, every "
                                               f"outcome reproduced at dt = {REACH_DT / 2:g} s)",
                        detail=f"all {n} arrived; worst time {worst:.1f} s, mean {float(np.nanmean(t_hit)):.1f} s",
                        samples=n, extra={"worst_time": worst})
        if self.ctx.validated and entry is not None:
            return self._validated_reach(tested, controller, entry, target, stay_in, horizon)
        return tested

    def _unresolved(self, starts: NDArray[np.float64], t_hit: NDArray[np.float64], escaped: NDArray[np.bool_],
                    t_half: NDArray[np.float64], escaped_half: NDArray[np.bool_], claim: str) -> Result | None:
        """Unknown when the fixed-step integration does not resolve the tested outcome (else None):
        every start, run at dt and at dt/2, must arrive (or escape, or miss) the same way at both
        steps, and the worst time, the number the verdict reports, must agree within two steps and
        :data:`WORST_TIME_AGREEMENT`. A fixed-step RK4 can damp a fast rotation into the target, or step over
        a thin region, at a step its dynamics do not allow; single arrival times of a switching
        law may move by a swing between the two steps without the outcome changing."""
        assert self.ctx.domain is not None
        arrived, arrived_half = ~np.isnan(t_hit) & ~escaped, ~np.isnan(t_half) & ~escaped_half
        differs = (arrived != arrived_half) | (escaped != escaped_half)

        def outcome(t: float, esc: bool) -> str:
            return "left the region it must stay in" if esc else ("did not arrive" if np.isnan(t) else f"arrived at {t:.2f} s")

        method = f"simulation (RK4 at dt = {REACH_DT:g} s and {REACH_DT / 2:g} s)"
        if differs.any():
            k = int(np.flatnonzero(differs)[0])
            return Result(claim, Verdict.UNKNOWN, method,
                          detail=(f"integration not resolved: for {int(differs.sum())} of {len(starts)} sampled starts "
                                  f"the two steps disagree; this one {outcome(t_hit[k], escaped[k])} at dt = "
                                  f"{REACH_DT:g} s and {outcome(t_half[k], escaped_half[k])} at dt = {REACH_DT / 2:g} s"),
                          witness={s.name: float(v) for s, v in zip(self.ctx.domain.symbols, starts[k])})
        if arrived.any():
            worst, worst_half = float(np.nanmax(t_hit[arrived])), float(np.nanmax(t_half[arrived]))
            if abs(worst - worst_half) > 2 * REACH_DT + WORST_TIME_AGREEMENT * max(worst, worst_half):
                return Result(claim, Verdict.UNKNOWN, method,
                              detail=(f"integration not resolved: the worst arrival time is {worst:.2f} s at dt = "
                                      f"{REACH_DT:g} s and {worst_half:.2f} s at dt = {REACH_DT / 2:g} s"))
        return None

    def _validated_reach(self, tested: Result, controller: str | None, entry: Any, target: Any, stay: Any,
                         horizon: float) -> Result:
        """Validated integration (:mod:`region_checker.flow`) from a box cover of the start set,
        failed boxes bisected for a few rounds: proved when every box is, else the tested result
        with the fraction of the cover's volume proved and where the proof stopped."""
        from region_checker.evaluate import UnsupportedExpression
        from region_checker.flow import SampledLoop, reach_avoid
        from region_checker.search import cover

        assert self.ctx.domain is not None
        spec = self.ctx.spec
        controls = self.ctx.held_inputs(controller)
        if controls is None:
            return _with(tested, "validated integration: not tried (the controller is not an expression)")
        try:
            loop = SampledLoop(self.ctx.domain.symbols, [spec.dynamics[n] for n in spec.states],
                               [i.symbol for i in spec.inputs.values()], controls, 0.01)
        except UnsupportedExpression as err:
            return _with(tested, f"validated integration: not tried ({err})")
        lo, hi = cover(entry, self.ctx.domain, max_boxes=VALIDATED_BOXES // 4)
        total = float(np.prod(hi - lo, axis=1).sum()) or 1.0
        proved_volume, worst, seconds, reasons = 0.0, 0.0, 0.0, []
        for round_ in range(VALIDATED_ROUNDS):
            try:
                result = reach_avoid(loop, lo, hi, target, stay if stay is not None else sp.true, horizon)
            except UnsupportedExpression as err:
                return _with(tested, f"validated integration: not tried ({err})")
            seconds += result.seconds
            volume = np.prod(hi - lo, axis=1)
            proved_volume += float(volume[result.proved].sum())
            if result.proved.any():
                worst = max(worst, float(np.nanmax(result.time)))
            failed = ~result.proved
            reasons = [result.reason[k] for k in np.flatnonzero(failed)]
            if not failed.any() or round_ == VALIDATED_ROUNDS - 1 or 2 * failed.sum() > VALIDATED_BOXES:
                break
            lo, hi = _bisect(lo[failed], hi[failed], self.ctx.domain)
        fraction = proved_volume / total
        if not reasons:
            return Result(tested.claim, Verdict.PROVED,
                          "validated integration (Lohner sets, outward rounding, zero-order hold at dt = 0.01 s)",
                          detail=(f"every box of a cover of the start set reaches the target, the whole flow "
                                  f"staying where it must; worst time {worst:.2f} s ({seconds:.1f} s of "
                                  f"integration); {tested.detail}"),
                          samples=tested.samples, extra={"worst_time": worst})
        common = max(set(r.split(" at t")[0] for r in reasons), key=lambda w: sum(r.startswith(w) for r in reasons))
        first = min(reasons, key=lambda r: float(r.rsplit("= ", 1)[1].split(" s")[0]))
        return _with(tested, f"validated integration proved {100 * fraction:.1f} % of the start set's cover "
                             f"({seconds:.1f} s); the rest stops, mostly: {common}; earliest: {first}")

