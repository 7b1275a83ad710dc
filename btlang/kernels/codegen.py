"""Printing sympy trees as the straight-line loop bodies numba compiles, and compiling them.

Every symbol is renamed (``x0, ...`` states, ``u0, ...`` inputs, ``m0, ...`` memory bits, ``t0, ...``
common subexpressions) before printing, and the printed source is checked token by token against
the names a kernel may use before it is compiled: a kernel's text comes from the grammar's trees,
never from spec text.
"""

from __future__ import annotations

import io
import math
import re
import tokenize
from collections.abc import Sequence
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


def numba_module() -> Any:
    try:
        import numba
    except ImportError:
        raise BackendUnavailable("the numba backend needs numba: pip install 'btlang[fast]'") from None
    return numba


def as_basic(value: Any) -> sp.Basic:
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


class Deferred:
    """A kernel compiled on its first call: a simulator builds kernels it may never run (a
    controller's own loop serves only `only` runs; RK4 alone only MLP rows), and each costs
    0.1-0.4 s of numba compilation. The source is checked now, so a bad kernel fails at once."""

    def __init__(self, source: str, name: str, namespace: dict[str, Any], signature: str):
        self._args = (_checked_source(source, name), name, namespace, signature)
        self._fn: Any = None

    def __call__(self, *args: Any) -> Any:
        if self._fn is None:
            self._fn = compile_source(*self._args)
        return self._fn(*args)


def compile_source(source: str, name: str, namespace: dict[str, Any], signature: str | None = None) -> Any:
    """Compile generated source with numba (imported here: the core never needs it).

    With a signature the compilation happens now, not inside the first timed or Monte Carlo step."""
    numba = numba_module()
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


class KernelPrinter(PythonCodePrinter):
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


def kernel_namespace() -> dict[str, Any]:
    if _NAMESPACE["_fmin"] is None:
        numba = numba_module()
        _NAMESPACE["_fmin"] = numba.njit("float64(float64, float64)", inline="always")(_fmin)
        _NAMESPACE["_fmax"] = numba.njit("float64(float64, float64)", inline="always")(_fmax)
        _NAMESPACE["_sign"] = numba.njit("float64(float64)", inline="always")(_sign)
    return _NAMESPACE


def loop_body(exprs: Sequence[sp.Basic], names: dict[sp.Symbol, sp.Symbol], indent: str,
          temp_prefix: str = "t") -> tuple[list[str], list[str]]:
    """Assignment lines for the common subexpressions, and the printed results."""
    lines, results, _ = loop_body_shared(exprs, names, indent, temp_prefix)
    return lines, results


def loop_body_shared(exprs: Sequence[sp.Basic], names: dict[sp.Symbol, sp.Symbol], indent: str,
                 temp_prefix: str = "t") -> tuple[list[str], list[str], dict[sp.Basic, sp.Symbol]]:
    """:func:`loop_body`, also returning each common subexpression's value (over the renamed
    symbols, earlier names expanded) → its name."""
    printer = KernelPrinter()
    renamed = [as_basic(e).xreplace(names) for e in exprs]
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
