"""The interpreter: execute a compiled tree on its plant, for one state or a whole batch.

At every BT tick (the spec's period h, else every step ``dt``): update the switching-metadata bits,
find the active leaf of each trajectory with the compiled dispatcher, evaluate each leaf's
controller only on the rows where it is active, saturate the inputs to their bounds, and advance
the plant to the next tick by RK4 steps with the inputs held (zero-order hold, how BTs run on
robots). NaN or Inf in a controller or the dynamics stops the run with an error naming the leaf
and the state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.errors import SimulationError
from btlang.kernels import BACKENDS, RowKernel, Rk4Kernel, StepKernel
from btlang.lang.spec import ExpressionController, Spec
from btlang.regions import CompiledTree
from btlang.regions.constraints import as_constraints
from btlang.regions.dispatch import Dispatcher, vectorize_predicate
from btlang.sim.controllers import ControllerBank, columns

Array = NDArray[np.float64]

SUBSTEP_TOLERANCE = 1e-9  # a period within this relative distance of n·dt takes n steps of dt
DYNAMICS_NOT_FINITE = "the dynamics became non-finite under leaf '{who}'"


def substeps(period: float | None, dt: float) -> tuple[int, float]:
    """RK4 steps per tick and their length: one step of ``dt`` per tick without a period; with a
    period h, n = ⌈h / dt⌉ steps of h / n (no longer than ``dt``, and n·(h/n) = h exactly)."""
    if period is None:
        return 1, dt
    n = max(1, int(np.ceil(period / dt * (1 - SUBSTEP_TOLERANCE))))
    return n, period / n


class Plant:
    """ẋ = f(x, u), vectorized over rows of X and U."""

    def __init__(self, spec: Spec):
        self.spec = spec
        self.states = list(spec.states)
        self.inputs = list(spec.inputs)
        symbols = spec.state_symbols + [spec.inputs[i].symbol for i in self.inputs]
        self._f = sp.lambdify(symbols, [spec.dynamics[s] for s in self.states], modules="numpy", cse=True)
        lo, hi = [], []
        for name in self.inputs:
            bounds = spec.inputs[name].bounds
            lo.append(float(bounds[0]) if bounds else -np.inf)
            hi.append(float(bounds[1]) if bounds else np.inf)
        self.u_lo, self.u_hi = np.array(lo), np.array(hi)

    def __call__(self, X: Array, U: Array) -> Array:
        return columns(self._f, np.hstack([X, U]), len(X))

    def rk4(self, X: Array, U: Array, dt: float) -> Array:
        """One RK4 step with U held, on contiguous per-state columns (a strided column of an
        (N, n) array is several times slower to compute with, and stacking copies each stage)."""
        xs = [np.ascontiguousarray(X[:, j]) for j in range(X.shape[1])]
        us = [np.ascontiguousarray(U[:, j]) for j in range(U.shape[1])]
        f = self._f
        k1 = f(*xs, *us)
        k2 = f(*[x + (0.5 * dt) * k for x, k in zip(xs, k1)], *us)
        k3 = f(*[x + (0.5 * dt) * k for x, k in zip(xs, k2)], *us)
        k4 = f(*[x + dt * k for x, k in zip(xs, k3)], *us)
        out = np.empty_like(X)
        for j, x in enumerate(xs):  # constant components (ẋ = 1) stay scalars until here
            out[:, j] = x + (dt / 6.0) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j])
        return out

    def saturate(self, U: Array) -> Array:
        return np.clip(U, self.u_lo, self.u_hi)


@dataclass
class BatchResult:
    """Outcome of a batch of trajectories (one row each)."""

    t_max: float
    dt: float
    final: Array
    time_to_goal: Array            # NaN where the goal was never reached
    entered_unsafe: NDArray[np.bool_]
    min_margin: Array              # smallest value of the unsafe region's margin seen (if known)
    switches: NDArray[np.int64]
    max_switches_per_second: NDArray[np.int64]
    leaf_time: dict[str, Array]
    in_goal_at_end: NDArray[np.bool_]
    max_abs: dict[str, Array]
    escape_time: Array             # when the run's state left every float bound (NaN: never); frozen after
    trace: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.final)


class Simulator:
    """Runs trajectories of a compiled tree (or of one controller alone with ``only``).

    ``backend`` chooses how the per-state work is computed: "numpy" (whole-array passes, the
    default, no extra dependency) or "numba" (the optional ``fast`` extra, :mod:`btlang.kernels`:
    each tick — switching bits, predicates, operating regions, the active leaf's expression
    controller, saturation, RK4 — is one compiled loop over rows; MLP leaves' rows leave it for
    batched matmuls; the goal/unsafe/margin monitors are compiled loops too). Both run the same
    algorithm in the same order; they differ only where numpy's and the C library's sin/cos/...
    round differently (and, for a float32 network, by its compiled softplus: below 1e-6)."""

    def __init__(self, compiled: CompiledTree, goal: str | None = None, unsafe: str | None = None,
                 backend: str = "numpy"):
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}: use one of {', '.join(BACKENDS)}")
        spec = compiled.spec
        self.spec, self.compiled, self.backend = spec, compiled, backend
        self.dispatcher = Dispatcher(compiled, backend=backend)
        self.plant = Plant(spec)
        self.controllers = ControllerBank(spec, backend=backend)
        g = spec.guarantees
        goal = goal or (g.goal if g else None)
        unsafe = unsafe or (g.unsafe if g else None)
        symbols = spec.state_symbols
        self._goal = vectorize_predicate(symbols, spec.regions[goal]) if goal else None
        self._unsafe = vectorize_predicate(symbols, spec.regions[unsafe]) if unsafe else None
        # Margin to O: min_i h_i(x) when the safe set is a conjunction {h_i >= 0} (> 0 inside).
        self._margin = None
        constraints: list[sp.Expr] = []
        if unsafe:
            constraints = as_constraints(sp.to_nnf(sp.Not(spec.regions[unsafe]))) or []
            if constraints:
                self._margin = sp.lambdify(symbols, constraints, modules="numpy", cse=True)
        self._rk4_kernel: Rk4Kernel | None = None
        self._step_kernel: StepKernel | None = None
        self._monitor: RowKernel | None = None
        self._margin_kernel: RowKernel | None = None
        self.leaves = {leaf.id: leaf for leaf in spec.leaves}
        self._leaf_ids = np.array(sorted(self.leaves), dtype=np.int64)
        if backend == "numba":
            self._compile_kernels(goal, unsafe, constraints)

    def _compile_kernels(self, goal: str | None, unsafe: str | None, constraints: list[sp.Expr]) -> None:
        """The numba backend's loops: the fused step (tick, expression controllers, saturation,
        RK4), RK4 alone (for MLP rows and `only` runs), and the goal/unsafe/margin monitors."""
        spec, symbols = self.spec, self.spec.state_symbols
        input_symbols = [spec.inputs[i].symbol for i in self.plant.inputs]
        dynamics = [spec.dynamics[s] for s in self.plant.states]
        self._rk4_kernel = Rk4Kernel(symbols, input_symbols, dynamics)
        inline: dict[int, Any] = {}   # leaf id → its controller's outputs (None: a condition, u = 0)
        deferred = []                  # leaves whose controller is an MLP: batched matmuls after the loop
        for leaf_id in self.dispatcher.leaf_ids:
            leaf = self.leaves[int(leaf_id)]
            ctrl = spec.controllers.get(leaf.controller) if leaf.controller else None
            if ctrl is None:
                inline[int(leaf_id)] = None
            elif isinstance(ctrl, ExpressionController):
                inline[int(leaf_id)] = [ctrl.outputs[i] for i in self.plant.inputs]
            else:
                deferred.append(int(leaf_id))
        assert self.dispatcher.plan is not None
        self._step_kernel = StepKernel(self.dispatcher.plan, input_symbols, dynamics, inline, deferred,
                                       list(self.plant.u_lo), list(self.plant.u_hi))
        monitored = [spec.regions[goal] if goal else sp.false, spec.regions[unsafe] if unsafe else sp.false]
        # Every run uses these two: compiled now, not inside the first run.
        self._monitor = RowKernel(symbols, monitored, boolean=True, name="monitor", eager=True)
        if constraints:
            self._margin_kernel = RowKernel(symbols, [sp.Min(*constraints)], name="margin", eager=True)

    def margin(self, X: Array) -> Array:
        """Smallest constraint value of the safe set per row (negative: inside O); NaN if unknown."""
        if self._margin_kernel is not None:
            return self._margin_kernel(X)[:, 0]
        if self._margin is None:
            return np.full(len(X), np.nan)
        return np.min(columns(self._margin, X, len(X)), axis=1)

    def in_goal(self, X: Array) -> NDArray[np.bool_]:
        """Rows of X in the goal region (all False when the tree names none)."""
        return self._mask(self._goal, X)

    def in_unsafe(self, X: Array) -> NDArray[np.bool_]:
        """Rows of X in the unsafe region (all False when the tree names none)."""
        return self._mask(self._unsafe, X)

    def _mask(self, fn: Callable[..., Any] | None, X: Array) -> NDArray[np.bool_]:
        if fn is None:
            return np.zeros(len(X), dtype=bool)
        return np.broadcast_to(np.asarray(fn(*X.T), dtype=bool), (len(X),)).copy()

    def _goal_and_unsafe(self, X: Array) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        if self._monitor is not None:
            both = self._monitor(X)
            return both[:, 0], both[:, 1]
        return self._mask(self._goal, X), self._mask(self._unsafe, X)

    def _present(self, active: NDArray[np.int64]) -> NDArray[np.int64]:
        """The leaf ids that occur in ``active``, ascending (a count, not a sort of the batch)."""
        counts = np.bincount(active, minlength=int(self._leaf_ids[-1]) + 1)
        present: NDArray[np.int64] = np.flatnonzero(counts)
        return present

    def inputs(self, X: Array, active: NDArray[np.int64], only: str | None = None,
               frozen: NDArray[np.bool_] | None = None) -> Array:
        """The saturated inputs of the active leaves (or of ``only``) at the rows of X. A NaN or Inf
        stops with the leaf and the state, except on ``frozen`` rows (runs that escaped: their
        state may be too large for a law to evaluate, and it moves no more)."""
        U = np.zeros((len(X), len(self.plant.inputs)))
        # A controller undefined at a state (log of a negative, 1/0) is stopped just below, naming
        # the leaf and the state: numpy's own RuntimeWarning would only repeat it, without either.
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            if only is not None:
                U = self.controllers.rows(only, X, None)
            else:
                present = self._present(active)
                for leaf_id in present:
                    leaf = self.leaves[int(leaf_id)]
                    if leaf.controller is None:
                        continue  # a condition returned: no controller runs (u = 0)
                    if len(present) == 1:
                        U = self.controllers.rows(leaf.controller, X, None)  # the whole batch: no gather
                    else:
                        rows = np.flatnonzero(active == leaf_id)
                        U[rows] = self.controllers.rows(leaf.controller, X, rows)
        self._require_finite(U, X, active, only, "the controller of leaf '{who}' gave {value}", frozen)
        return self.plant.saturate(U)

    def _require_finite(self, values: Array, X: Array, active: NDArray[np.int64], only: str | None,
                        message: str, frozen: NDArray[np.bool_] | None = None) -> None:
        """Stop with an error naming the leaf and the state where ``values`` is NaN or infinite
        (on a row not ``frozen``)."""
        if np.isfinite(values).all():  # the usual case, in one pass
            return
        bad = ~np.all(np.isfinite(values), axis=1)
        if frozen is not None:
            bad &= ~frozen
        if bad.any():
            self._stop(int(np.flatnonzero(bad)[0]), values, X, active, only, message)

    def _stop(self, k: int, values: Array, X: Array, active: NDArray[np.int64], only: str | None,
              message: str) -> None:
        who = only or self.leaves[int(active[k])].name
        state = dict(zip(self.plant.states, X[k].round(6).tolist()))
        # run() counts such rows instead (the solution ends); the paths that cannot go on say why.
        hint = (": within one step the state left every float bound (an escape in finite time, or a singularity "
                "of the dynamics)") if message == DYNAMICS_NOT_FINITE else ""
        raise SimulationError(message.format(who=who, value=values[k].tolist()) + f" at state {state}{hint}")

    def run(self, X0: Array, t_max: float, dt: float = 0.01, only: str | None = None,
            record: bool = False, stop_in_goal: bool = False,
            progress: Callable[[float], None] | None = None) -> BatchResult:
        """Integrate every row of X0 for ``t_max`` seconds: RK4 with the inputs held between ticks.

        Without a period in the spec the tree ticks at every step ``dt`` (the tick interpreter's
        approximation of the continuous-time loop). With a period h the tree ticks at t = 0, h, 2h,
        …: each tick's input is held for :func:`substeps` RK4 steps of h / n ≤ ``dt``, and the
        monitors (goal, unsafe, margin) look at every step, between ticks too. A run whose step
        leaves every float bound is frozen there (``escape_time``) and the others go on."""
        X = np.array(X0, dtype=float, copy=True)
        n = len(X)
        M = self.dispatcher.initial_memory(X)
        per_tick, dt = substeps(self.spec.period, dt)
        steps = int(round(t_max / dt))
        time_to_goal = np.full(n, np.nan)
        entered = np.zeros(n, dtype=bool)
        switches = np.zeros(n, dtype=np.int64)
        window = max(1, int(round(1.0 / (dt * per_tick))))  # ticks in a second
        # Switches over the last second, kept as a running count: add this tick's, drop the one
        # a window ago (summing the whole window every tick cost more than the RK4 step).
        recent = np.zeros((window, n), dtype=bool)
        rate = np.zeros(n, dtype=np.int64)
        max_rate = np.zeros(n, dtype=np.int64)
        leaf_time = {leaf.name: np.zeros(n) for leaf in self.spec.leaves}
        escape_time = np.full(n, np.nan)
        frozen: NDArray[np.bool_] | None = None  # the rows that escaped, once one has
        max_abs = {s: np.abs(X[:, j]).copy() for j, s in enumerate(self.plant.states)}
        previous = None
        trace_t, trace_x, trace_u, trace_leaf, trace_m = [], [], [], [], []
        done = np.zeros(n, dtype=bool)
        min_margin = self.margin(X)
        report_every = max(1, steps // 20)
        for step in range(steps + 1):
            t = step * dt
            if progress is not None and step % report_every == 0:
                progress(step / max(steps, 1))
            in_goal, in_unsafe = self._goal_and_unsafe(X)
            newly = in_goal & np.isnan(time_to_goal)
            time_to_goal[newly] = t
            entered |= in_unsafe
            if stop_in_goal:
                done |= in_goal
            if step == steps or (stop_in_goal and done.all()):
                break
            tick = step % per_tick == 0
            if tick:
                M, active, U, X_next = self.step(X, M, dt, only, escapes=True, frozen=frozen)
            else:  # between ticks: the leaf and its input are held
                X_next = self._rk4(X, U, dt, active, only, escapes=True)
            if frozen is not None:  # an escaped run moves no more, whatever its new input
                X_next[frozen] = X[frozen]
            if not np.isfinite(X_next).all():
                self._freeze_escapes(X, X_next, t + dt, escape_time)
                frozen = ~np.isnan(escape_time)
            if only is None:
                if previous is not None and tick:
                    changed = active != previous
                    switches += changed
                    slot = recent[(step // per_tick) % window]
                    rate -= slot
                    rate += changed
                    slot[:] = changed
                    np.maximum(max_rate, rate, out=max_rate)
                previous = active
                present = self._present(active)
                for leaf_id in present:
                    times = leaf_time[self.leaves[int(leaf_id)].name]
                    if frozen is not None:  # a frozen run's time belongs to no leaf
                        times[(active == leaf_id) & ~frozen] += dt
                    elif len(present) == 1:
                        times += dt
                    else:
                        times[active == leaf_id] += dt
            if record:
                trace_t.append(t)
                trace_x.append(X.copy())
                trace_u.append(U.copy())
                trace_leaf.append(active.copy())
                trace_m.append(M.copy())
            X = X_next
            np.fmin(min_margin, self.margin(X), out=min_margin)
            for j, s in enumerate(self.plant.states):
                np.maximum(max_abs[s], np.abs(X[:, j]), out=max_abs[s])
        trace = {}
        if record:
            trace = {"t": np.array(trace_t), "x": np.array(trace_x), "u": np.array(trace_u),
                     "leaf": np.array(trace_leaf), "memory": np.array(trace_m)}
        return BatchResult(t_max, dt, X, time_to_goal, entered, min_margin, switches, max_rate,
                           leaf_time, self._goal_and_unsafe(X)[0].copy(), max_abs, escape_time, trace)

    @staticmethod
    def _freeze_escapes(X: Array, X_next: Array, t_end: float, escape_time: Array) -> None:
        """Rows whose step left every float bound: the solution ends within the step, by a finite
        escape time or at a singularity of the dynamics (both end a maximal solution; a float
        cannot tell them apart once the field overflows). Each is frozen at its last finite state,
        its escape time the step's end, and the batch goes on: a Monte Carlo counts such runs
        instead of stopping at the first."""
        rows = np.flatnonzero(~np.all(np.isfinite(X_next), axis=1))
        fresh = rows[np.isnan(escape_time[rows])]
        escape_time[fresh] = t_end
        X_next[rows] = X[rows]

    def step(self, X: Array, M: NDArray[np.bool_], dt: float, only: str | None = None, escapes: bool = False,
             frozen: NDArray[np.bool_] | None = None) -> tuple[NDArray[np.bool_], NDArray[np.int64], Array, Array]:
        """One BT tick for the batch: (memory bits, active leaf ids, saturated inputs, next state).

        ``only`` drives the plant with that controller alone (active ids are -1; the memory bits
        still follow their regions). A NaN or Inf input raises SimulationError, and so does a
        non-finite next state unless ``escapes`` (the caller then handles those rows); ``frozen``
        rows (escaped runs) are exempt from the input check."""
        if only is not None or self._step_kernel is None:
            if only is None:
                M, active = self.dispatcher.step(X, M)
            else:
                M = self.dispatcher.update_memory(X, M)
                active = np.full(len(X), -1)
            U = self.inputs(X, active, only, frozen)
            return M, active, U, self._rk4(X, U, dt, active, only, escapes)
        result = self._step_kernel(X, M, dt)
        active, U, X_next = result.active, result.U, result.X_next
        bad_input, rows = result.bad_input, result.pending
        if len(rows):  # the MLP leaves' rows: their matmuls over the whole group at once
            everyone = len(rows) == len(X)   # (the MLP workload: no gather, no scatter)
            leaves = self._present(active if everyone else active[rows])
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                for leaf_id in leaves:
                    group = rows if len(leaves) == 1 else rows[active[rows] == leaf_id]
                    controller = self.leaves[int(leaf_id)].controller
                    assert controller is not None
                    if everyone and len(leaves) == 1:
                        U = self.controllers.rows(controller, X, None)
                    else:
                        U[group] = self.controllers.rows(controller, X, group)
            mine = U if everyone else U[rows]
            if not np.isfinite(mine).all():
                first = int(rows[np.flatnonzero(~np.all(np.isfinite(mine), axis=1))[0]])
                bad_input = first if bad_input < 0 else min(bad_input, first)
        if bad_input >= 0 and frozen is not None:  # the first bad row may be an escaped run's
            live = np.flatnonzero(~np.all(np.isfinite(U), axis=1) & ~frozen)
            bad_input = int(live[0]) if len(live) else -1
        if bad_input >= 0:
            self._stop(bad_input, U, X, active, None, "the controller of leaf '{who}' gave {value}")
        if len(rows):
            if everyone:
                np.clip(U, self.plant.u_lo, self.plant.u_hi, out=U)
            else:
                U[rows] = self.plant.saturate(U[rows])
            _, bad = self._rk4_kernel(X, U, dt, rows=rows, out=X_next)  # type: ignore[misc]
            if bad >= 0 and (result.bad_state < 0 or bad < result.bad_state):
                result.bad_state = bad
        if result.bad_state >= 0 and not escapes:
            self._stop(result.bad_state, X_next, X, active, None, DYNAMICS_NOT_FINITE)
        return result.memory, active, U, X_next

    def hold(self, X: Array, U: Array, dt: float, active: NDArray[np.int64]) -> Array:
        """The states after ``dt`` under the held inputs U (one RK4 step; ``active`` names the
        leaves in the error if the dynamics become non-finite)."""
        return self._rk4(X, U, dt, active, None)

    def _rk4(self, X: Array, U: Array, dt: float, active: NDArray[np.int64], only: str | None,
             escapes: bool = False) -> Array:
        """One RK4 step; a non-finite result stops, unless ``escapes`` (the caller handles it)."""
        message = DYNAMICS_NOT_FINITE
        if self._rk4_kernel is not None:
            out, bad = self._rk4_kernel(X, U, dt)
            if bad >= 0 and not escapes:
                self._stop(bad, out, X, active, only, message)
            return out
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # checked just below
            out = self.plant.rk4(X, U, dt)
        if not escapes:
            self._require_finite(out, X, active, only, message)
        return out
