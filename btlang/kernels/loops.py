"""The closed loop as compiled kernels: a row function, RK4, the tick plan and a whole tick."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.kernels.codegen import (Deferred, KernelPrinter, as_basic, compile_source, kernel_namespace, loop_body,
                                    loop_body_shared)

Array = NDArray[np.float64]


class RowKernel:
    """Expressions of the state (and memory bits) evaluated row by row: ``(X, M, rows) → out``.

    ``out`` has one column per expression (float64, or bool when ``boolean``); ``rows`` selects
    which rows of X to evaluate (all when None), in order, so a controller runs only where its leaf
    is active without first copying those rows out. Compiled on the first call unless ``eager``."""

    def __init__(self, states: Sequence[sp.Symbol], exprs: Sequence[sp.Basic],
                 memory: Sequence[sp.Symbol] = (), boolean: bool = False, name: str = "kernel",
                 eager: bool = False):
        self.n_out = len(exprs)
        self.boolean = boolean
        self.n_memory = len(memory)
        names = {s: sp.Symbol(f"x{j}") for j, s in enumerate(states)}
        names.update({m: sp.Symbol(f"m{k}") for k, m in enumerate(memory)})
        ind = "        "
        lines, results = loop_body(exprs, names, ind)
        src = [f"def {name}(X, M, rows, out):", "    for r in range(rows.shape[0]):", f"{ind}i = rows[r]"]
        src += [f"{ind}x{j} = X[i, {j}]" for j in range(len(states))]
        src += [f"{ind}m{k} = M[i, {k}]" for k in range(len(memory))]
        src += lines
        src += [f"{ind}out[r, {j}] = {value}" for j, value in enumerate(results)]
        self.source = "\n".join(src) + "\n"
        out_type = "boolean" if boolean else "float64"
        signature = f"void(float64[:, ::1], boolean[:, ::1], int64[::1], {out_type}[:, ::1])"
        self._fn = (compile_source if eager else Deferred)(self.source, name, kernel_namespace(), signature)

    def __call__(self, X: Array, M: NDArray[np.bool_] | None = None,
                 rows: NDArray[np.int64] | None = None) -> NDArray[Any]:
        X = np.ascontiguousarray(X, dtype=np.float64)
        if rows is None:
            rows = np.arange(len(X), dtype=np.int64)
        M = _memory(M, len(X), self.n_memory)
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        out = np.empty((len(rows), self.n_out), dtype=bool if self.boolean else np.float64)
        self._fn(X, M, rows, out)
        return out


class Rk4Kernel:
    """One RK4 step of ẋ = f(x, u) with u held, for every row (or the given rows):
    ``(X, U, dt) → (X_next, bad)``.

    ``bad`` is the first row whose next state is not finite (-1 if none), so the simulator can
    name it without a second pass over the batch."""

    def __init__(self, states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol],
                 dynamics: Sequence[sp.Expr], name: str = "rk4"):
        rk4 = _Rk4Source(states, inputs, dynamics, name)
        ind = "        "
        src = [f"def {name}(X, U, dt, rows, out):", "    h = 0.5 * dt", "    sixth = dt / 6.0", "    bad = -1",
               "    for r in range(rows.shape[0]):", f"{ind}i = rows[r]"]
        src += [f"{ind}x{j} = X[i, {j}]" for j in range(rk4.n)]
        src += [f"{ind}u{k} = U[i, {k}]" for k in range(rk4.m)]
        src += rk4.step_lines(ind, "out")
        src += [f"{ind}if bad < 0 and not ({rk4.next_state_finite}):", f"{ind}    bad = i", "    return bad"]
        self.source = rk4.f_source + "\n" + "\n".join(src) + "\n"
        namespace = dict(kernel_namespace())
        namespace[f"{name}_f"] = rk4.compiled_f()
        self._fn = Deferred("\n".join(src) + "\n", name, namespace,
                             "int64(float64[:, ::1], float64[:, ::1], float64, int64[::1], float64[:, ::1])")

    def __call__(self, X: Array, U: Array, dt: float, rows: NDArray[np.int64] | None = None,
                 out: Array | None = None) -> tuple[Array, int]:
        """The next state of every row (or of ``rows``, written into ``out`` at those rows)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        U = np.ascontiguousarray(U, dtype=np.float64)
        if out is None:
            out = np.empty_like(X)
        if rows is None:
            rows = np.arange(len(X), dtype=np.int64)
        bad = int(self._fn(X, U, float(dt), np.ascontiguousarray(rows, dtype=np.int64), out))
        return out, bad


@dataclass(frozen=True)
class TickPlan:
    """What the dispatcher computes in one tick, as sympy: the input of the generated tick code."""

    states: Sequence[sp.Symbol]
    memory: Sequence[sp.Symbol]
    switching: Sequence[tuple[int, sp.Basic, sp.Basic]]   # (memory bit, inner, outer)
    switch_atoms: dict[sp.Symbol, int]                     # atom → index into switching
    plain_atoms: dict[sp.Symbol, sp.Basic]                 # atom → its predicate
    steps: Sequence[tuple[sp.Symbol, sp.Basic]]            # CompiledTree.evaluation_steps
    omegas: Sequence[sp.Basic]
    leaf_ids: Sequence[int]


def _tick_lines(plan: TickPlan, ind: str) -> tuple[list[str], dict[sp.Basic, sp.Symbol]]:
    """Loop-body lines that leave the updated bits in ``m0, ...`` (also written to M_next) and the
    active leaf's id in ``leaf``; and the common subexpressions they computed (value over the
    state → its name), for later code in the body to reuse (sin θ in a controller, say)."""
    names = {s: sp.Symbol(f"x{j}") for j, s in enumerate(plan.states)}
    names.update({m: sp.Symbol(f"m{k}") for k, m in enumerate(plan.memory)})
    predicates = [p for _, inner, outer in plan.switching for p in (inner, outer)] + list(plan.plain_atoms.values())
    lines, values, shared = loop_body_shared(predicates, names, ind)
    src = [f"{ind}x{j} = X[i, {j}]" for j in range(len(plan.states))]
    src += [f"{ind}m{k} = M[i, {k}]" for k in range(len(plan.memory))]
    src += lines
    src += [f"{ind}p{j} = {v}" for j, v in enumerate(values)]
    for k, (bit, _inner, _outer) in enumerate(plan.switching):
        src.append(f"{ind}m{bit} = True if p{2 * k} else (m{bit} if p{2 * k + 1} else False)")
    src += [f"{ind}M_next[i, {k}] = m{k}" for k in range(len(plan.memory))]
    symbol_of: dict[sp.Symbol, sp.Symbol] = {}
    for j, (atom, k) in enumerate(plan.switch_atoms.items()):
        bit = plan.switching[k][0]
        symbol_of[atom] = sp.Symbol(f"a{j}")
        src.append(f"{ind}a{j} = p{2 * k + 1} if m{bit} else p{2 * k}")
    offset = 2 * len(plan.switching)
    for j, atom in enumerate(plan.plain_atoms, start=len(plan.switch_atoms)):
        symbol_of[atom] = sp.Symbol(f"a{j}")
        src.append(f"{ind}a{j} = p{offset + j - len(plan.switch_atoms)}")
    printer = KernelPrinter()
    for j, (sym, formula) in enumerate(plan.steps):
        src.append(f"{ind}d{j} = {printer.doprint(as_basic(formula).xreplace(symbol_of))}")
        symbol_of[sym] = sp.Symbol(f"d{j}")
    for j, (omega, leaf) in enumerate(zip(plan.omegas, plan.leaf_ids)):
        keyword = "if" if j == 0 else "elif"
        src += [f"{ind}{keyword} {printer.doprint(as_basic(omega).xreplace(symbol_of))}:",
                f"{ind}    leaf = {int(leaf)}"]
    src += [f"{ind}else:", f"{ind}    leaf = {int(plan.leaf_ids[0])}"]
    return src, shared


class TickKernel:
    """The dispatcher's whole tick for every row: ``(X, M) → (M_next, active leaf id)``.

    One loop computes, per state: the switching regions' inner and outer predicates and the other
    atoms (common subexpressions shared across all of them), the memory bits (latch to outer in
    inner, drop outside outer), each switching atom as outer or inner by its bit, the metadata
    symbols and shared names in :meth:`CompiledTree.evaluation_steps` order, then the first
    operating region that holds — what :meth:`Dispatcher.step` does with whole-array passes,
    in the same order (no region holding gives the first leaf, as ``argmax`` does)."""

    def __init__(self, plan: TickPlan, name: str = "tick"):
        ind = "        "
        lines, _ = _tick_lines(plan, ind)
        src = [f"def {name}(X, M, M_next, active):", "    for i in range(X.shape[0]):"] + lines
        src.append(f"{ind}active[i] = leaf")
        self.n_memory = len(plan.memory)
        self.source = "\n".join(src) + "\n"
        self._fn = compile_source(self.source, name, kernel_namespace(),
                         "void(float64[:, ::1], boolean[:, ::1], boolean[:, ::1], int64[::1])")

    def __call__(self, X: Array, M: NDArray[np.bool_]) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
        X = np.ascontiguousarray(X, dtype=np.float64)
        M = _memory(M, len(X), self.n_memory)
        M_next = np.empty_like(M)
        active = np.empty(len(X), dtype=np.int64)
        self._fn(X, M, M_next, active)
        return M_next[:, :self.n_memory], active


def _memory(M: NDArray[np.bool_] | None, n: int, bits: int) -> NDArray[np.bool_]:
    """Memory bits as the kernels take them: contiguous, at least one column."""
    if M is None or bits == 0:
        return np.zeros((n, max(bits, 1)), dtype=bool)
    return np.ascontiguousarray(M, dtype=bool)


@dataclass
class StepResult:
    """One fused tick for a batch; ``pending`` rows (an MLP leaf's) still need U and X_next."""

    memory: NDArray[np.bool_]
    active: NDArray[np.int64]
    U: Array
    X_next: Array
    pending: NDArray[np.int64]
    bad_input: int      # first row whose controller gave NaN/inf (-1: none)
    bad_state: int      # first row whose next state is not finite (-1: none)


class StepKernel:
    """A whole tick for every row whose active leaf runs an expression controller (or none):
    the dispatcher's tick (:class:`TickKernel`), that leaf's controller (reusing the tick's
    common subexpressions: sin θ is computed once), saturation to the input bounds, and the RK4
    step (:class:`Rk4Kernel`'s code) — the state never leaves registers. Rows of leaves in
    ``deferred`` (MLP controllers, whose matmuls want the batch) come back as ``pending``.

    Same order of work as the numpy backend: an input is checked for NaN/inf before it is
    saturated, the next state after the step."""

    def __init__(self, plan: TickPlan, inputs: Sequence[sp.Symbol], dynamics: Sequence[sp.Expr],
                 controllers: dict[int, Sequence[sp.Expr] | None], deferred: Sequence[int],
                 lower: Sequence[float], upper: Sequence[float], name: str = "step"):
        ind = "        "
        m = len(inputs)
        tick, shared = _tick_lines(plan, ind)
        rk4 = _Rk4Source(plan.states, inputs, dynamics, name)
        src = [f"def {name}(X, M, dt, M_next, active, U, X_next, pending):",
               "    h = 0.5 * dt", "    sixth = dt / 6.0", "    bad_input = -1", "    bad_state = -1",
               "    deferred = 0", "    for i in range(X.shape[0]):"]
        src += tick
        src.append(f"{ind}active[i] = leaf")
        names = {s: sp.Symbol(f"x{j}") for j, s in enumerate(plan.states)}
        first = True
        for leaf, outputs in controllers.items():
            src.append(f"{ind}{'if' if first else 'elif'} leaf == {int(leaf)}:")
            first = False
            if outputs is None:  # a condition returned: no controller runs (u = 0)
                src += [f"{ind}    u{k} = 0.0" for k in range(m)]
                continue
            exprs = [as_basic(e).xreplace(names).xreplace(shared) for e in outputs]
            lines, values = loop_body(exprs, {}, ind + "    ", temp_prefix=f"c{int(leaf)}_")
            src += lines + [f"{ind}    u{k} = {v}" for k, v in enumerate(values)]
        src += [f"{ind}{'if' if first else 'elif'} {' or '.join(f'leaf == {int(d)}' for d in deferred) or 'False'}:",
                f"{ind}    pending[deferred] = i", f"{ind}    deferred += 1", f"{ind}    continue"]
        if not first:
            src += [f"{ind}else:"]
            src += [f"{ind}    u{k} = 0.0" for k in range(m)]
        finite_u = " and ".join(f"math.isfinite(u{k})" for k in range(m)) or "True"
        # A NaN/inf input stops the run (the simulator names the first such row): keep its raw value.
        src += [f"{ind}if not ({finite_u}):", f"{ind}    if bad_input < 0:", f"{ind}        bad_input = i"]
        src += [f"{ind}    U[i, {k}] = u{k}" for k in range(m)] + [f"{ind}    continue"]
        for k in range(m):  # np.clip(u, lo, hi) = min(max(u, lo), hi); an unbounded side is skipped
            if math.isfinite(lower[k]):
                src.append(f"{ind}u{k} = _fmax(u{k}, {float(lower[k])!r})")
            if math.isfinite(upper[k]):
                src.append(f"{ind}u{k} = _fmin(u{k}, {float(upper[k])!r})")
            src.append(f"{ind}U[i, {k}] = u{k}")
        src += rk4.step_lines(ind, "X_next")
        src += [f"{ind}if bad_state < 0 and not ({rk4.next_state_finite}):", f"{ind}    bad_state = i",
                "    return deferred, bad_input, bad_state"]
        self.n_memory = len(plan.memory)
        self.n_inputs = m
        self.source = rk4.f_source + "\n" + "\n".join(src) + "\n"
        namespace = dict(kernel_namespace())
        namespace[f"{name}_f"] = rk4.compiled_f()
        self._fn = compile_source("\n".join(src) + "\n", name, namespace,
                         "UniTuple(int64, 3)(float64[:, ::1], boolean[:, ::1], float64, boolean[:, ::1], "
                         "int64[::1], float64[:, ::1], float64[:, ::1], int64[::1])")

    def __call__(self, X: Array, M: NDArray[np.bool_] | None, dt: float) -> StepResult:
        X = np.ascontiguousarray(X, dtype=np.float64)
        M = _memory(M, len(X), self.n_memory)
        M_next = np.empty_like(M)
        active = np.empty(len(X), dtype=np.int64)
        U = np.zeros((len(X), self.n_inputs))
        X_next = np.empty_like(X)
        pending = np.empty(len(X), dtype=np.int64)
        deferred, bad_input, bad_state = self._fn(X, M, float(dt), M_next, active, U, X_next, pending)
        return StepResult(M_next[:, :self.n_memory], active, U, X_next, pending[:deferred],
                          int(bad_input), int(bad_state))


class _Rk4Source:
    """The RK4 step's generated code: the derivative function and the loop-body lines."""

    def __init__(self, states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol], dynamics: Sequence[sp.Expr],
                 name: str):
        self.n, self.m, self.name = len(states), len(inputs), name
        names = {s: sp.Symbol(f"x{j}") for j, s in enumerate(states)}
        names.update({u: sp.Symbol(f"u{k}") for k, u in enumerate(inputs)})
        lines, results = loop_body(dynamics, names, "    ")
        self.xs = ", ".join(f"x{j}" for j in range(self.n))
        self.us = ", ".join(f"u{k}" for k in range(self.m))
        self.f_source = "\n".join([f"def {name}_f({self.xs}, {self.us}):"] + lines +
                                  [f"    return ({', '.join(results)},)"]) + "\n"

    @property
    def next_state_finite(self) -> str:
        """The condition that every component y0.. of the next state is finite."""
        return " and ".join(f"math.isfinite(y{j})" for j in range(self.n))

    def compiled_f(self) -> Any:
        return compile_source(self.f_source, f"{self.name}_f", kernel_namespace())

    def step_lines(self, ind: str, out: str) -> list[str]:
        """x0.., u0.. in scope → y0.. (the next state), also written to out[i, j]."""
        n, f = self.n, f"{self.name}_f"

        def stage(k: str, prev: str | None, step: str) -> str:
            args = self.xs if prev is None else ", ".join(f"x{j} + {step} * {prev}{j}" for j in range(n))
            return f"{ind}{', '.join(f'{k}{j}' for j in range(n))}, = {f}({args}, {self.us})"

        src = [stage("a", None, ""), stage("b", "a", "h"), stage("c", "b", "h"), stage("d", "c", "dt")]
        for j in range(n):
            src.append(f"{ind}y{j} = x{j} + sixth * (a{j} + 2.0 * b{j} + 2.0 * c{j} + d{j})")
            src.append(f"{ind}{out}[i, {j}] = y{j}")
        return src


