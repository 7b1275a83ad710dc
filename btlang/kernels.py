"""Compiled per-row kernels for the simulator's ``numba`` backend (the optional ``fast`` extra).

The numpy backend evaluates every expression as a sequence of whole-array passes: the cart-pole's
RK4 step alone is ~40 of them over N rows, each reading and writing memory. Here each group of
expressions becomes one loop over rows whose body is straight-line scalar code, so a state's
values stay in registers: above all :class:`StepKernel`, a whole tick (predicates, switching bits,
operating regions, the active leaf's expression controller, saturation, the four RK4 stages); also
a controller alone, RK4 alone, the goal / unsafe / margin monitors, and a float32 network's softplus
(:class:`FusedMlp`). numba compiles them; nothing of it is imported unless the backend is asked for.

The loop body is *printed from sympy trees* — the ones the project's grammar built from its
whitelist of functions, with every symbol renamed to ``x0, x1, ...`` (states), ``u0, ...``
(inputs), ``m0, ...`` (memory bits) and ``t0, ...`` (common subexpressions) first — never from
spec text, exactly as ``sympy.lambdify`` prints the numpy backend's functions.

Numerics match the numpy backend's operation for operation (the same RK4 sums in the same order,
``min``/``max`` propagating NaN as ``numpy.amin`` does, division by zero giving inf rather than an
exception), except that the scalar ``sin``/``cos``/``exp``/... are the C library's and numpy's may
differ from them in the last bit: trajectories agree to round-off over a step and stay close over
a run (tests/test_kernels.py bounds both). The one deliberate approximation is the float32
softplus, within 1e-6 of the exact one (float32's own rounding of its inputs is larger).
"""

from __future__ import annotations

import io
import math
import re
import tokenize
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from sympy.printing.pycode import PythonCodePrinter

from btlang.errors import BtlangError

Array = NDArray[np.float64]

BACKENDS = ("numpy", "numba")


class BackendUnavailable(BtlangError):
    """The numba backend was asked for but numba is not installed."""


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _numba() -> Any:
    try:
        import numba
    except ImportError:
        raise BackendUnavailable("the numba backend needs numba: pip install 'btlang[fast]'") from None
    return numba


def _basic(value: Any) -> sp.Basic:
    """The sympy tree to print: the compiler's expressions are sympy already (never text)."""
    if isinstance(value, bool):
        return sp.true if value else sp.false
    if not isinstance(value, sp.Basic):
        raise TypeError(f"kernels print sympy expressions, not {type(value).__name__}")
    return value


# Every name generated code may contain: Python keywords and the builtins used, the kernels'
# parameters and locals, numbered variables (x0 states, u0 inputs, m0 bits, t0 / c4_0 common
# subexpressions, p0 predicates, a0 atoms, d0 derived regions, a0..d0 RK4 stages, y0 next state),
# the three helpers and these functions of `math`. Spec names never appear: every symbol is renamed
# before printing, and _checked_source refuses any source with another name.
_KEYWORDS = {"def", "for", "in", "if", "elif", "else", "return", "and", "or", "not", "continue", "True",
             "False", "range", "abs"}
_LOCALS = {"X", "M", "U", "dt", "rows", "out", "M_next", "active", "X_next", "pending", "r", "i", "h", "sixth",
           "bad", "bad_input", "bad_state", "deferred", "leaf", "shape", "_fmin", "_fmax", "_sign", "math"}
_MATH = {"sin", "cos", "tan", "atan", "atan2", "exp", "log", "sqrt", "pi", "e", "isfinite", "asin", "acos",
         "sinh", "cosh", "tanh", "floor", "ceil"}
_NUMBERED = re.compile(r"(?:[xumtpadbcy]\d+|c\d+_\d+)\Z")
_KERNEL_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


def _checked_source(source: str, name: str) -> str:
    """``source`` if every name in it is one generated code may use (see above); else an error.
    What reaches ``exec`` below is therefore the printer's output over renamed symbols only."""
    if not _KERNEL_NAME.match(name):
        raise ValueError(f"bad kernel name {name!r}")
    allowed = _KEYWORDS | _LOCALS | _MATH | {name, f"{name}_f"}
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    for tok in tokens:
        if tok.type == tokenize.NAME and tok.string not in allowed and not _NUMBERED.match(tok.string):
            raise ValueError(f"generated kernel {name} would use the name {tok.string!r}")
        if tok.type == tokenize.STRING:
            raise ValueError(f"generated kernel {name} would contain a string literal")
    return source


class _Deferred:
    """A kernel compiled on its first call: a simulator builds kernels it may never run (a
    controller's own loop serves only `only` runs; RK4 alone only MLP rows), and each costs
    0.1-0.4 s of numba compilation. The source is checked now, so a bad kernel fails at once."""

    def __init__(self, source: str, name: str, namespace: dict[str, Any], signature: str):
        self._args = (_checked_source(source, name), name, namespace, signature)
        self._fn: Any = None

    def __call__(self, *args: Any) -> Any:
        if self._fn is None:
            self._fn = _njit(*self._args)
        return self._fn(*args)


def _njit(source: str, name: str, namespace: dict[str, Any], signature: str | None = None) -> Any:
    """Compile generated source with numba (imported here: the core never needs it).

    With a signature the compilation happens now, not inside the first timed or Monte Carlo step."""
    numba = _numba()
    scope = dict(namespace)
    code = compile(_checked_source(source, name), f"<btlang kernel {name}>", "exec")
    exec(code, scope)  # noqa: S102 - names checked above: printed sympy over renamed symbols only
    # error_model="numpy": 1/0 is inf and 0/0 NaN (caught by the finite checks) instead of raising.
    jit = numba.njit(signature, error_model="numpy", cache=False) if signature else \
        numba.njit(error_model="numpy", cache=False)
    return jit(scope[name])


# NaN-propagating min/max, as numpy.amin/amax (the builtins drop a NaN in their second argument).
def _fmin(a: float, b: float) -> float:
    return a if (a <= b or a != a) else b


def _fmax(a: float, b: float) -> float:
    return a if (a >= b or a != a) else b


def _sign(a: float) -> float:
    """numpy.sign: NaN stays NaN (math.copysign would give ±1), ±0 gives 0."""
    if a != a:
        return a
    return 1.0 if a > 0 else (-1.0 if a < 0 else 0.0)


class _KernelPrinter(PythonCodePrinter):
    """Python scalar code for numba: math.* functions, NaN-propagating min/max, float literals."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "standard": "python3"})

    def _fold(self, helper: str, expr: sp.Basic) -> str:
        """min/max of any arity as nested two-argument calls of ``helper``."""
        out, *rest = (self._print(a) for a in expr.args)
        for a in rest:
            out = f"{helper}({out}, {a})"
        return out

    def _print_Min(self, expr: sp.Min) -> str:
        return self._fold("_fmin", expr)

    def _print_Max(self, expr: sp.Max) -> str:
        return self._fold("_fmax", expr)

    def _print_Integer(self, expr: sp.Integer) -> str:
        return f"{int(expr)}.0" if abs(int(expr)) < 2**53 else repr(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return f"({int(expr.p)}.0/{int(expr.q)}.0)"

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        # An integer exponent stays an integer literal: x**2 is x*x (numpy's square), not pow().
        base, exp = expr.args
        if exp.is_Integer:
            k = int(exp)
            if k < 0:  # numba raises on 0.0**-1 whatever the error model; 1/0.0 is inf under "numpy"
                return f"(1.0/({self._print(base)})**{-k})"
            return f"({self._print(base)})**{k}"
        return str(super()._print_Pow(expr, rational=rational))

    def _print_sign(self, expr: sp.sign) -> str:
        return f"_sign({self._print(expr.args[0])})"

    def _print_ITE(self, expr: sp.ITE) -> str:
        c, a, b = (self._print(x) for x in expr.args)
        return f"(({a}) if ({c}) else ({b}))"


_NAMESPACE: dict[str, Any] = {"math": math, "_fmin": None, "_fmax": None, "_sign": None}


def _namespace() -> dict[str, Any]:
    if _NAMESPACE["_fmin"] is None:
        numba = _numba()
        _NAMESPACE["_fmin"] = numba.njit("float64(float64, float64)", inline="always")(_fmin)
        _NAMESPACE["_fmax"] = numba.njit("float64(float64, float64)", inline="always")(_fmax)
        _NAMESPACE["_sign"] = numba.njit("float64(float64)", inline="always")(_sign)
    return _NAMESPACE


def _body(exprs: Sequence[sp.Basic], names: dict[sp.Symbol, sp.Symbol], indent: str,
          temp_prefix: str = "t") -> tuple[list[str], list[str]]:
    """Assignment lines for the common subexpressions, and the printed results."""
    lines, results, _ = _body_shared(exprs, names, indent, temp_prefix)
    return lines, results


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
        lines, results = _body(exprs, names, ind)
        src = [f"def {name}(X, M, rows, out):", "    for r in range(rows.shape[0]):", f"{ind}i = rows[r]"]
        src += [f"{ind}x{j} = X[i, {j}]" for j in range(len(states))]
        src += [f"{ind}m{k} = M[i, {k}]" for k in range(len(memory))]
        src += lines
        src += [f"{ind}out[r, {j}] = {value}" for j, value in enumerate(results)]
        self.source = "\n".join(src) + "\n"
        out_type = "boolean" if boolean else "float64"
        signature = f"void(float64[:, ::1], boolean[:, ::1], int64[::1], {out_type}[:, ::1])"
        self._fn = (_njit if eager else _Deferred)(self.source, name, _namespace(), signature)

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
        namespace = dict(_namespace())
        namespace[f"{name}_f"] = rk4.compiled_f()
        self._fn = _Deferred("\n".join(src) + "\n", name, namespace,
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
    lines, values, shared = _body_shared(predicates, names, ind)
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
    printer = _KernelPrinter()
    for j, (sym, formula) in enumerate(plan.steps):
        src.append(f"{ind}d{j} = {printer.doprint(_basic(formula).xreplace(symbol_of))}")
        symbol_of[sym] = sp.Symbol(f"d{j}")
    for j, (omega, leaf) in enumerate(zip(plan.omegas, plan.leaf_ids)):
        keyword = "if" if j == 0 else "elif"
        src += [f"{ind}{keyword} {printer.doprint(_basic(omega).xreplace(symbol_of))}:",
                f"{ind}    leaf = {int(leaf)}"]
    src += [f"{ind}else:", f"{ind}    leaf = {int(plan.leaf_ids[0])}"]
    return src, shared


def _body_shared(exprs: Sequence[sp.Basic], names: dict[sp.Symbol, sp.Symbol], indent: str,
                 temp_prefix: str = "t") -> tuple[list[str], list[str], dict[sp.Basic, sp.Symbol]]:
    """:func:`_body`, also returning each common subexpression's value (over the renamed
    symbols, earlier names expanded) → its name."""
    printer = _KernelPrinter()
    renamed = [_basic(e).xreplace(names) for e in exprs]
    replacements, reduced = sp.cse(renamed, symbols=sp.numbered_symbols(temp_prefix), optimizations=None)
    lines: list[str] = []
    shared: dict[sp.Basic, sp.Symbol] = {}
    expanded: dict[sp.Basic, sp.Basic] = {}
    for sym, value in replacements:
        lines.append(f"{indent}{sym} = {printer.doprint(value)}")
        full = value.xreplace(expanded)
        expanded[sym] = full
        if not isinstance(full, sp.logic.boolalg.Boolean) and not full.is_Number:
            shared[full] = sym
    return lines, [printer.doprint(e) for e in reduced], shared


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
        self._fn = _njit(self.source, name, _namespace(),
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
            exprs = [_basic(e).xreplace(names).xreplace(shared) for e in outputs]
            lines, values = _body(exprs, {}, ind + "    ", temp_prefix=f"c{int(leaf)}_")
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
        namespace = dict(_namespace())
        namespace[f"{name}_f"] = rk4.compiled_f()
        self._fn = _njit("\n".join(src) + "\n", name, namespace,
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
        lines, results = _body(dynamics, names, "    ")
        self.xs = ", ".join(f"x{j}" for j in range(self.n))
        self.us = ", ".join(f"u{k}" for k in range(self.m))
        self.f_source = "\n".join([f"def {name}_f({self.xs}, {self.us}):"] + lines +
                                  [f"    return ({', '.join(results)},)"]) + "\n"

    @property
    def next_state_finite(self) -> str:
        """The condition that every component y0.. of the next state is finite."""
        return " and ".join(f"math.isfinite(y{j})" for j in range(self.n))

    def compiled_f(self) -> Any:
        return _njit(self.f_source, f"{self.name}_f", _namespace())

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


# --- the MLP's hidden layers in float32 ---------------------------------------------------------
# numpy spends more on a softplus layer than on its matmul: eight passes over the activations
# (bias, |z|, clamp, negate, exp, log1p, max, add), each ~0.1-0.6 ns per element in float32. One
# compiled pass does it in ~1 ns, but numba's math.exp/log1p are scalar C calls (~8 ns per element:
# pip's llvmlite has no vector math), so the pass below uses only arithmetic LLVM vectorizes:
#   e = exp(-a) = exp(-a/32)^32 (a degree-7 Taylor polynomial on [-1.25, 0], five squarings),
#   log1p(e) = 2 atanh(e / (2 + e)) (odd series to s^13, s <= 1/3),
# with a = min(|z|, 40) as in btlang.mlp.softplus. Against the float64 softplus its absolute
# error is below 1e-6 on [-50, 50] (tests/test_kernels.py), the size of float32's own rounding
# of the pre-activations; float64 networks keep numpy's exact functions.
f32 = np.float32


def _softplus_f32_loop(z: NDArray[np.float32], b: NDArray[np.float32]) -> None:  # compiled by numba
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            x = z[i, j] + b[j]
            a = min(abs(x), f32(40.0))
            q = a * f32(-1.0 / 32.0)
            p = f32(1.0) + q * (f32(1.0) + q * (f32(0.5) + q * (f32(1.0 / 6.0) + q * (f32(1.0 / 24.0)
                + q * (f32(1.0 / 120.0) + q * (f32(1.0 / 720.0) + q * f32(1.0 / 5040.0)))))))
            p = p * p
            p = p * p
            p = p * p
            p = p * p
            p = p * p
            s = p / (f32(2.0) + p)
            s2 = s * s
            log1p = f32(2.0) * s * (f32(1.0) + s2 * (f32(1.0 / 3.0) + s2 * (f32(1.0 / 5.0) + s2 * (f32(1.0 / 7.0)
                    + s2 * (f32(1.0 / 9.0) + s2 * (f32(1.0 / 11.0) + s2 * f32(1.0 / 13.0)))))))
            z[i, j] = max(x, f32(0.0)) + log1p


_softplus_f32: Any = None


def softplus_f32(z: NDArray[np.float32], b: NDArray[np.float32]) -> NDArray[np.float32]:
    """``softplus(z + b)`` in place, float32, one compiled pass (see above)."""
    global _softplus_f32
    if _softplus_f32 is None:
        # Fast-math without "no NaNs / no infs": a NaN from the matmul stays NaN (the simulator's
        # finite check then names the leaf), +inf stays inf; the rest lets LLVM vectorize freely.
        _softplus_f32 = _numba().njit("void(float32[:, ::1], float32[::1])", error_model="numpy",
                                      fastmath={"nsz", "arcp", "contract", "afn", "reassoc"})(_softplus_f32_loop)
    _softplus_f32(z, b)
    return z


class FusedMlp:
    """A float32 :class:`btlang.mlp.Mlp` with each hidden layer as a BLAS matmul plus one compiled
    bias-and-softplus pass; rows in the same blocks as ``Mlp.__call__``. Inputs are normalized in
    float64 first and outputs returned in float64, as there."""

    def __init__(self, mlp: Any):
        if mlp.precision != "float32":
            raise ValueError("FusedMlp computes in float32: use mlp.with_precision('float32')")
        self.mlp = mlp
        self.biases = tuple(np.ascontiguousarray(b, dtype=np.float32) for b in mlp.biases[:-1])

    def __call__(self, x: NDArray[np.floating]) -> Array:
        from btlang.mlp import BLOCK_ROWS

        rows = np.asarray(x, dtype=np.float64)
        out = np.empty((len(rows), self.mlp.n_outputs))
        for start in range(0, len(rows), BLOCK_ROWS):
            out[start:start + BLOCK_ROWS] = self._forward(rows[start:start + BLOCK_ROWS])
        return out

    def _forward(self, x: Array) -> Array:
        mlp = self.mlp
        h = ((x - mlp.input_mean) / mlp.input_std).astype(np.float32)
        for w, b in zip(mlp.weights[:-1], self.biases):
            h = softplus_f32(np.ascontiguousarray(h @ w), b)
        out = h @ mlp.weights[-1]
        out += mlp.biases[-1]
        np.tanh(out, out=out)
        out *= mlp.scale
        return out.astype(np.float64, copy=False)
