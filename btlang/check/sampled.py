"""Tested checks: simulating sampled starts of a set under one controller, for invariance (an exit
refutes only when certified by intervals) and for reaching a target."""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.check.context import CheckContext
from btlang.check.report import assumed_unknown, timed
from region_checker import Result, Verdict
from region_checker.evaluate import float_function


class SampledChecks(CheckContext):
    @timed
    def _tested_invariance(self, inside: Any, controller: str | None, unknown: Result,
                           constraints: list[Any] | None = None, f: dict[sp.Symbol, Any] | None = None) -> Result:
        """Simulate the controller from sampled states of the set. An exit is reported as refuted
        only when it is certified by intervals from the last state inside; otherwise it stays
        unknown, with the simulation as evidence."""
        from region_checker.vector_field import _certify_exit, lie_derivative, project_to_boundary

        starts = self.sample(inside, self.samples, self.seed + 2)
        if len(starts) == 0:
            return unknown
        sim = self.simulator()
        assert self.domain is not None
        fn = float_function(self.domain.symbols, inside)
        X = starts.copy()
        dt, steps = 0.01, int(20 / 0.01)
        left = np.zeros(len(X), dtype=bool)
        last_inside = X.copy()
        first_outside = X.copy()
        for _ in range(steps):
            U = sim.inputs(X, np.full(len(X), -1), only=controller)
            X_next = sim._rk4(X, U, dt, np.full(len(X), -1), controller)
            with np.errstate(all="ignore"):
                out = ~np.broadcast_to(np.asarray(fn(*X_next.T), dtype=bool), (len(X),))
            newly = out & ~left
            last_inside[newly] = X[newly]
            first_outside[newly] = X_next[newly]
            left |= out
            X = X_next
        if not left.any():
            return Result(unknown.claim, Verdict.TESTED, "simulation (RK4, dt = 0.01 s) after the proof was undecided",
                          detail=f"no proof ({unknown.detail}); 0 of {len(X)} sampled starts left the set within 20 s",
                          samples=len(X))
        rows = np.flatnonzero(left)
        if constraints is not None and f is not None:
            h_fns = [float_function(self.domain.symbols, h) for h in constraints]
            for k in rows[:10]:
                for i, h in enumerate(constraints):
                    # The constraint the trajectory crossed: project onto its boundary, certify there.
                    with np.errstate(all="ignore"):
                        if float(np.asarray(h_fns[i](*first_outside[k])).ravel()[0]) >= 0:
                            continue
                    x0 = project_to_boundary(h, self.domain.symbols, last_inside[k])
                    exit_ = _certify_exit(constraints, i, lie_derivative(h, f), f, self.domain, x0)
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
                      counterexample={s.name: float(v) for s, v in zip(self.domain.symbols, starts[k])})

    @timed
    def _reach(self, starts: NDArray[np.float64], controller: str | None, target: Any, horizon: float,
               claim: str, stay_in: Any = None) -> Result:
        if len(starts) == 0:
            return assumed_unknown(claim, "no sample states found")
        from btlang.dispatch import vectorize_predicate

        sim = self.simulator()
        assert self.domain is not None
        reach = vectorize_predicate(list(self.domain.symbols), target)
        stay = vectorize_predicate(list(self.domain.symbols), stay_in) if stay_in is not None else None
        X = starts.copy()
        n = len(X)
        dt = 0.01
        t_hit = np.full(n, np.nan)
        escaped = np.zeros(n, dtype=bool)
        alive = np.arange(n)  # the starts still on their way: only these are integrated further
        for step in range(int(horizon / dt) + 1):
            Xa = X[alive]
            with np.errstate(all="ignore"):
                hit = np.broadcast_to(np.asarray(reach(*Xa.T), dtype=bool), (len(alive),))
                t_hit[alive[hit]] = step * dt
                if stay is not None:
                    inside = np.broadcast_to(np.asarray(stay(*Xa.T), dtype=bool), (len(alive),))
                    escaped[alive[~hit & ~inside]] = True
            alive = alive[~hit & ~escaped[alive]]
            if len(alive) == 0:
                break
            Xa = X[alive]
            m = len(alive)
            U = sim.inputs(Xa, np.full(m, -1), only=controller)
            X[alive] = sim._rk4(Xa, U, dt, np.full(m, -1), controller)
        missed = np.isnan(t_hit) | escaped
        if missed.any():
            k = int(np.flatnonzero(missed)[0])
            why = "left the region it must stay in" if escaped[k] else f"did not arrive within {horizon:g} s"
            return Result(claim, Verdict.UNKNOWN, "simulation (RK4, dt = 0.01 s)",
                          detail=(f"{int(missed.sum())} of {n} sampled starts failed; this one {why} "
                                  "(evidence against, not a proof)"),
                          counterexample={s.name: float(v) for s, v in zip(self.domain.symbols, starts[k])})
        worst = float(np.nanmax(t_hit))
        return Result(claim, Verdict.TESTED, "simulation of sampled starts (RK4, dt = 0.01 s)",
                      detail=f"all {n} arrived; worst time {worst:.1f} s, mean {float(np.nanmean(t_hit)):.1f} s",
                      samples=n, extra={"worst_time": worst})
