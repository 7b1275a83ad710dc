"""Event-located integration of one trajectory: the tree as a switched continuous-time system.

Between switches the active leaf's controller acts continuously (no zero-order hold) and the
closed loop ẋ = f(x, sat(u_leaf(x))) is integrated by ``scipy.integrate.solve_ivp`` (DOP853).
Every relation that appears in a region of the spec is an event function; at a crossing the
integration stops, the state is nudged past the boundary along the field, and the dispatcher
(with the switching-memory update) picks the next leaf. Goal entry and O entry are found at the
crossing itself, not at the next tick.

Chattering — 20 or more switches within one second, a sliding mode that a switched system has no
classical solution for — stops the run and is reported; it is never integrated silently.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from btlang.errors import SimulationError

Array = NDArray[np.float64]
NUDGE_S = 1e-9       # step past a boundary (s): far below any tolerance, far above rounding
CHATTER = 20         # switches within one second that count as chattering
MAX_EVENTS = 20_000  # a guard against a run that only crawls from crossing to crossing


def _atoms(spec: Any) -> list[Any]:
    """lhs − rhs of every relation in the spec's regions, without duplicates."""
    out: list[Any] = []
    for predicate in spec.regions.values():
        for rel in predicate.atoms(sp.core.relational.Relational):
            g = sp.expand(rel.lhs - rel.rhs)
            if g.free_symbols and g not in out and -g not in out:
                out.append(g)
    return out


def run_events(sim: Any, x0: Array, t_max: float, dt: float, only: str | None = None,
               rtol: float = 1e-8, atol: float = 1e-10) -> Any:
    """One trajectory from x0 (shape (n,) or (1, n)); returns a BatchResult with n = 1.

    ``dt`` is only the sampling period of the recorded trace.
    """
    from btlang.sim.simulate import BatchResult

    spec = sim.spec
    symbols = spec.state_symbols
    names = list(spec.states)
    crossings: list[Callable[[float, Array], float]] = []
    for g in (sp.lambdify(symbols, g, modules="numpy") for g in _atoms(spec)):
        def crossing(_t: float, state: Array, g: Any = g) -> float:
            return float(g(*state))
        crossing.terminal = True  # type: ignore[attr-defined]
        crossings.append(crossing)
    x = np.array(x0, dtype=float).reshape(-1)
    M = sim.dispatcher.initial_memory(x[None, :])
    t = 0.0
    leaf_time = {leaf.name: np.zeros(1) for leaf in spec.leaves}
    trace_t: list[float] = []
    trace_x: list[Array] = []
    trace_u: list[Array] = []
    trace_leaf: list[int] = []
    trace_m: list[Any] = []
    switch_times: list[float] = []
    time_to_goal = np.full(1, np.nan)
    entered = np.zeros(1, dtype=bool)
    min_margin = sim.margin(x[None, :]).copy()
    max_abs = {s: np.abs(x[j:j + 1]).copy() for j, s in enumerate(names)}
    previous: int | None = None
    events = 0
    chattering = False

    def inputs(X: Array, leaf: int) -> Array:
        active = np.full(len(X), leaf)
        return sim.inputs(X, active, only)  # type: ignore[no-any-return]

    def observe(times: Array, X: Array) -> None:
        """Goal, O, margin and extremes at the states X (one row per time)."""
        in_goal = sim._mask(sim._goal, X)
        if np.isnan(time_to_goal[0]) and in_goal.any():
            time_to_goal[0] = float(times[int(np.argmax(in_goal))])
        entered[0] |= bool(sim._mask(sim._unsafe, X).any())
        np.fmin(min_margin, np.min(sim.margin(X)), out=min_margin)
        for j, s in enumerate(names):
            np.maximum(max_abs[s], np.max(np.abs(X[:, j])), out=max_abs[s])

    observe(np.array([0.0]), x[None, :])
    while t < t_max - 1e-12:
        if only is None:
            M, active = sim.dispatcher.step(x[None, :], M)
            leaf = int(active[0])
        else:
            M = sim.dispatcher.update_memory(x[None, :], M)
            leaf = -1
        if previous is not None and leaf != previous:
            switch_times.append(t)
            recent = [s for s in switch_times if s > t - 1.0]
            if len(recent) >= CHATTER:
                chattering = True
                break
        previous = leaf

        def rhs(_t: float, state: Array, leaf: int = leaf) -> Array:
            X = state[None, :]
            return sim.plant(X, inputs(X, leaf))[0]  # type: ignore[no-any-return]

        sol = solve_ivp(rhs, (t, t_max), x, method="DOP853", events=crossings, rtol=rtol, atol=atol,
                        dense_output=True)
        if not sol.success:
            # Where it stopped, not where the segment began (a blow-up at t = 0.5 s read "t = 0").
            where = float(sol.t[-1]) if len(sol.t) else t
            who = only or (sim.leaves[leaf].name if leaf >= 0 else "the tree")
            raise SimulationError(f"the integrator failed at t = {where:.6g} under "
                                  f"{'controller' if only else 'leaf'} '{who}' (the segment began at "
                                  f"t = {t:.6g}): {sol.message}")
        t_end = float(sol.t[-1])
        # The trace on the global grid k·dt inside this segment.
        grid = np.arange(np.ceil(t / dt - 1e-9), np.floor(t_end / dt + 1e-9) + 1) * dt
        grid = grid[(grid >= t) & (grid <= t_end)]
        if len(grid):
            X = sol.sol(grid).T
            if not np.all(np.isfinite(X)):
                raise SimulationError(f"the dynamics became non-finite under leaf "
                                      f"'{only or sim.leaves[leaf].name}' near t = {t:.6g}")
            U = inputs(X, leaf)
            trace_t.extend(grid.tolist())
            trace_x.extend(X)
            trace_u.extend(U)
            trace_leaf.extend([leaf] * len(grid))
            trace_m.extend([M[0].copy()] * len(grid))
            observe(grid, X)
        if only is None:
            leaf_time[sim.leaves[leaf].name][0] += t_end - t
        x = sol.y[:, -1].copy()
        if sol.status == 1:  # a crossing: step past the boundary with the same field
            events += 1
            if events > MAX_EVENTS:
                raise SimulationError(f"more than {MAX_EVENTS} region crossings by t = {t_end:.6g}")
            x = x + NUDGE_S * rhs(t_end, x)
            t = t_end + NUDGE_S
            observe(np.array([t]), x[None, :])
        else:
            t = t_end
    observe(np.array([t]), x[None, :])
    switches = np.array([len(switch_times)])
    window = np.array(switch_times)
    max_rate = max((int(np.sum((window > s - 1.0) & (window <= s))) for s in switch_times), default=0)
    trace = {"t": np.array(trace_t), "x": np.array(trace_x)[:, None, :], "u": np.array(trace_u)[:, None, :],
             "leaf": np.array(trace_leaf)[:, None], "memory": np.array(trace_m)[:, None, :],
             "events": events, "chattering": chattering, "t_stop": t}
    return BatchResult(t_max, dt, x[None, :], time_to_goal, entered, min_margin, switches, np.array([max_rate]),
                       leaf_time, sim._mask(sim._goal, x[None, :]), max_abs, np.array([np.nan]), trace)
