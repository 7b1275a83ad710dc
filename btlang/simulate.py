"""The interpreter: execute a compiled tree on its plant, for one state or a whole batch.

At every BT tick (period ``dt``): update the switching-metadata bits, find the active leaf of each
trajectory with the compiled dispatcher, evaluate each leaf's controller only on the rows where
it is active, saturate the inputs to their bounds, and advance the plant by one RK4 step with the
inputs held (zero-order hold, how BTs run on robots). NaN or Inf in a controller or the dynamics
stops the run with an error naming the leaf and the state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.constraints import as_constraints
from btlang.dispatch import Dispatcher, vectorize_predicate
from btlang.errors import SimulationError
from btlang.regions import CompiledTree
from btlang.spec import ExpressionController, MlpControllerSpec, Spec

Array = NDArray[np.float64]


def _columns(fn: Callable[..., Any], X: Array, n: int) -> Array:
    out = fn(*X.T)
    return np.column_stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in out])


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
        return _columns(self._f, np.hstack([X, U]), len(X))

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


def _expression_controller(fn: Callable[..., Any]) -> Callable[[Array], Array]:
    return lambda X: _columns(fn, X, len(X))


def _mlp_controller(features: Callable[..., Any], mlp: Any) -> Callable[[Array], Array]:
    return lambda X: mlp(_columns(features, X, len(X)))


class ControllerBank:
    """Each controller as a vectorized function of the state."""

    def __init__(self, spec: Spec):
        self.spec = spec
        symbols = spec.state_symbols
        inputs = list(spec.inputs)
        self._fns: dict[str, Callable[[Array], Array]] = {}
        for name, ctrl in spec.controllers.items():
            if isinstance(ctrl, ExpressionController):
                fn = sp.lambdify(symbols, [ctrl.outputs[i] for i in inputs], modules="numpy", cse=True)
                self._fns[name] = _expression_controller(fn)
            else:
                assert isinstance(ctrl, MlpControllerSpec) and ctrl.mlp is not None
                feats = sp.lambdify(symbols, list(ctrl.inputs), modules="numpy", cse=True)
                mlp = ctrl.mlp
                self._fns[name] = _mlp_controller(feats, mlp)

    def __call__(self, name: str, X: Array) -> Array:
        return self._fns[name](X)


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
    trace: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.final)


class Simulator:
    """Runs trajectories of a compiled tree (or of one controller alone with ``only``)."""

    def __init__(self, compiled: CompiledTree, goal: str | None = None, unsafe: str | None = None):
        spec = compiled.spec
        self.spec, self.compiled = spec, compiled
        self.dispatcher = Dispatcher(compiled)
        self.plant = Plant(spec)
        self.controllers = ControllerBank(spec)
        g = spec.guarantees
        goal = goal or (g.goal if g else None)
        unsafe = unsafe or (g.unsafe if g else None)
        symbols = spec.state_symbols
        self._goal = vectorize_predicate(symbols, spec.regions[goal]) if goal else None
        self._unsafe = vectorize_predicate(symbols, spec.regions[unsafe]) if unsafe else None
        # Margin to O: min_i h_i(x) when the safe set is a conjunction {h_i >= 0} (> 0 inside).
        self._margin = None
        if unsafe:
            h = as_constraints(sp.to_nnf(sp.Not(spec.regions[unsafe])))
            if h:
                self._margin = sp.lambdify(symbols, h, modules="numpy", cse=True)
        self.leaves = {leaf.id: leaf for leaf in spec.leaves}

    def margin(self, X: Array) -> Array:
        """Smallest constraint value of the safe set per row (negative: inside O); NaN if unknown."""
        if self._margin is None:
            return np.full(len(X), np.nan)
        return np.min(_columns(self._margin, X, len(X)), axis=1)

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

    def inputs(self, X: Array, active: NDArray[np.int64], only: str | None = None) -> Array:
        U = np.zeros((len(X), len(self.plant.inputs)))
        # A controller undefined at a state (log of a negative, 1/0) is stopped just below, naming
        # the leaf and the state: numpy's own RuntimeWarning would only repeat it, without either.
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            if only is not None:
                U = self.controllers(only, X)
            else:
                for leaf_id in np.unique(active):
                    leaf = self.leaves[int(leaf_id)]
                    rows = active == leaf_id
                    if leaf.controller is None:
                        continue  # a condition returned: no controller runs (u = 0)
                    U[rows] = self.controllers(leaf.controller, X[rows])
        self._require_finite(U, X, active, only, "the controller of leaf '{who}' gave {value}")
        return self.plant.saturate(U)

    def _require_finite(self, values: Array, X: Array, active: NDArray[np.int64], only: str | None,
                        message: str) -> None:
        """Stop with an error naming the leaf and the state where ``values`` is NaN or infinite."""
        bad = ~np.all(np.isfinite(values), axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            who = only or self.leaves[int(active[k])].name
            state = dict(zip(self.plant.states, X[k].round(6).tolist()))
            raise SimulationError(message.format(who=who, value=values[k].tolist()) + f" at state {state}")

    def run(self, X0: Array, t_max: float, dt: float = 0.01, only: str | None = None,
            record: bool = False, stop_in_goal: bool = False,
            progress: Callable[[float], None] | None = None) -> BatchResult:
        """Integrate every row of X0 for ``t_max`` seconds (RK4, zero-order hold at period dt)."""
        X = np.array(X0, dtype=float, copy=True)
        n = len(X)
        M = self.dispatcher.initial_memory(X)
        steps = int(round(t_max / dt))
        time_to_goal = np.full(n, np.nan)
        entered = np.zeros(n, dtype=bool)
        switches = np.zeros(n, dtype=np.int64)
        window = max(1, int(round(1.0 / dt)))
        recent = np.zeros((window, n), dtype=bool)
        max_rate = np.zeros(n, dtype=np.int64)
        leaf_time = {leaf.name: np.zeros(n) for leaf in self.spec.leaves}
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
            in_goal = self._mask(self._goal, X)
            newly = in_goal & np.isnan(time_to_goal)
            time_to_goal[newly] = t
            entered |= self._mask(self._unsafe, X)
            if stop_in_goal:
                done |= in_goal
            if step == steps or (stop_in_goal and done.all()):
                break
            if only is None:
                M, active = self.dispatcher.step(X, M)
            else:
                M = self.dispatcher.update_memory(X, M)
                active = np.full(n, -1)
            if only is None:
                if previous is not None:
                    changed = active != previous
                    switches += changed
                    recent[step % window] = changed
                    max_rate = np.maximum(max_rate, recent.sum(axis=0))
                previous = active
                for leaf_id in np.unique(active):
                    leaf_time[self.leaves[int(leaf_id)].name][active == leaf_id] += dt
            U = self.inputs(X, active, only)
            if record:
                trace_t.append(t)
                trace_x.append(X.copy())
                trace_u.append(U.copy())
                trace_leaf.append(active.copy())
                trace_m.append(M.copy())
            X = self._rk4(X, U, dt, active, only)
            np.fmin(min_margin, self.margin(X), out=min_margin)
            for j, s in enumerate(self.plant.states):
                np.maximum(max_abs[s], np.abs(X[:, j]), out=max_abs[s])
        trace = {}
        if record:
            trace = {"t": np.array(trace_t), "x": np.array(trace_x), "u": np.array(trace_u),
                     "leaf": np.array(trace_leaf), "memory": np.array(trace_m)}
        return BatchResult(t_max, dt, X, time_to_goal, entered, min_margin, switches, max_rate,
                           leaf_time, self._mask(self._goal, X), max_abs, trace)

    def _rk4(self, X: Array, U: Array, dt: float, active: NDArray[np.int64], only: str | None) -> Array:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # checked just below
            out = self.plant.rk4(X, U, dt)
        self._require_finite(out, X, active, only, "the dynamics became non-finite under leaf '{who}'")
        return out
