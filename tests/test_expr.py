"""The expression language: what it accepts, what it builds, what it refuses."""

from __future__ import annotations

import time

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from btlang.errors import BtlangError, Location, SpecValidationError
from btlang.lang.expr import Typed, build_expression
from btlang.lang.printer import to_source

y, v, th = (sp.Symbol(n, real=True) for n in ("y", "v", "theta"))
NAMES = {"y": y, "v": v, "theta": th}


def resolve(name: str, loc: Location) -> Typed:
    if name in NAMES:
        return Typed(NAMES[name], False)
    raise SpecValidationError(f"unknown name '{name}'", loc)


def build(text: str):
    return build_expression(text, Location("t", 1, 1, text), resolve)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("-2 <= y <= 2", sp.And(sp.Le(-2, y), sp.Le(y, 2))),
        ("y in [-1, 2]", sp.And(sp.Le(-1, y), sp.Le(y, 2))),
        ("y > 0 and not v < 1 or theta == 0", sp.Or(sp.And(y > 0, sp.Not(v < 1)), sp.Eq(th, 0))),
        ("2^3 + y**2", 8 + y**2),
        ("-y**2", -(y**2)),
        ("2**-1", sp.Rational(1, 2)),
        ("0.05*y", sp.Rational(1, 20) * y),
        ("1e-3", sp.Rational(1, 1000)),
        ("sat(v, 2)", sp.Min(sp.Max(v, -2), 2)),
        ("clip(v, -1, 3)", sp.Min(sp.Max(v, -1), 3)),
        ("wrap(theta)", sp.atan2(sp.sin(th), sp.cos(th))),
        ("min(y, v, 1)", sp.Min(y, v, 1)),
        ("if y > 0 then 1 else -1", sp.Piecewise((1, y > 0), (-1, True))),
        ("abs(y) + sign(v) + sqrt(2) + atan2(y, v) + exp(y) + log(2) + tan(y) + atan(y)",
         sp.Abs(y) + sp.sign(v) + sp.sqrt(2) + sp.atan2(y, v) + sp.exp(y) + sp.log(2) + sp.tan(y)
         + sp.atan(y)),
        ("pi/2", sp.pi / 2),
        ("true or y > 0", sp.true),
    ],
)
def test_builds(text: str, expected) -> None:
    assert build(text).value == expected


def test_predicates_and_expressions_are_typed() -> None:
    assert build("y > 0").is_predicate
    assert not build("y + 1").is_predicate
    with pytest.raises(SpecValidationError, match="predicate is used where an expression"):
        build("y + (v > 0)")
    with pytest.raises(SpecValidationError, match="expression is used where a predicate"):
        build("y and v > 0")


def test_error_column_points_at_the_mistake() -> None:
    with pytest.raises(BtlangError) as info:
        build("y + sinh(v)")
    assert info.value.location.column == 5
    assert "did you mean 'sin'" in (info.value.hint or "")


# Payloads in expression position: each must be refused quickly, and nothing may run.
INJECTIONS = [
    "__import__('os').system('touch /tmp/btlang_pwned')",
    "__import__(\"os\").system(\"touch /tmp/btlang_pwned\")",
    "lambda: 0",
    "(lambda x: x)(1)",
    "y.__class__",
    "y.__class__.__mro__[1].__subclasses__()",
    "().__class__",
    "exec('print(1)')",
    "eval(\"1\")",
    "open('/etc/passwd')",
    "f'{y}'",
    "globals()",
    "9**9**9**9",
    "10**10**10",
    "(" * 10_000 + "y" + ")" * 10_000,
    "y" + "+y" * 20_000,
    "1e999999",
    "y\x00",
    "y; import os",
    "y if y > 0 else v",
    "[y for y in range(10)]",
    "x" * 10_000_000,
    "getattr(y, 'a')",
]


@pytest.mark.parametrize("payload", INJECTIONS, ids=range(len(INJECTIONS)))
def test_injection_is_refused_quickly(payload: str, tmp_path) -> None:
    marker = tmp_path / "pwned"
    start = time.perf_counter()
    with pytest.raises(BtlangError) as info:
        build(payload.replace("/tmp/btlang_pwned", str(marker)))
    assert time.perf_counter() - start < 2.0
    assert info.value.message
    assert not marker.exists()


def test_large_constant_power_is_refused() -> None:
    with pytest.raises(SpecValidationError, match="too large"):
        build("9**9**9")


# --- printer round trip: to_source(e) parses back to e --------------------------------------
_atoms = st.sampled_from(["y", "v", "theta", "2", "0.5", "pi", "3/7"])


def _exprs() -> st.SearchStrategy[str]:
    return st.recursive(
        _atoms,
        lambda inner: st.one_of(
            st.tuples(inner, st.sampled_from(["+", "-", "*", "/"]), inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
            st.tuples(inner, st.sampled_from(["2", "3", "-1"])).map(lambda t: f"({t[0]})**{t[1]}"),
            st.tuples(st.sampled_from(["sin", "cos", "abs", "atan", "sign", "exp"]), inner).map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(inner, inner).map(lambda t: f"min({t[0]}, {t[1]})"),
            st.tuples(inner, inner, inner).map(lambda t: f"(if {t[0]} > {t[1]} then {t[2]} else {t[0]})"),
        ),
        max_leaves=8,
    )


def _preds() -> st.SearchStrategy[str]:
    rel = st.tuples(EXPRS, st.sampled_from(["<", "<=", ">", ">=", "==", "!="]), EXPRS).map(
        lambda t: f"{t[0]} {t[1]} {t[2]}")
    return st.recursive(rel, lambda inner: st.one_of(
        st.tuples(inner, inner).map(lambda t: f"({t[0]}) and ({t[1]})"),
        st.tuples(inner, inner).map(lambda t: f"({t[0]}) or ({t[1]})"),
        inner.map(lambda t: f"not ({t})"),
    ), max_leaves=4)


EXPRS = _exprs()


@settings(max_examples=200, deadline=None)
@given(st.one_of(EXPRS, _preds()))
def test_printer_round_trip(text: str) -> None:
    try:
        value = build(text).value
    except BtlangError:
        return  # e.g. division by a constant zero: refused, nothing to print
    back = build(to_source(value)).value
    if back == value:
        return
    # sympy's automatic evaluation is not idempotent (abs(y**2/v) becomes y**2*abs(1/v), which
    # reads back as y**2/abs(v)); then the printed text must still mean the same function.
    import numpy as np

    f = sp.lambdify([y, v, th], value, "numpy")
    g = sp.lambdify([y, v, th], back, "numpy")
    rng = np.random.default_rng(0)
    with np.errstate(all="ignore"):
        for point in rng.uniform(-3, 3, (25, 3)):
            a, b = np.asarray(f(*point), dtype=float), np.asarray(g(*point), dtype=float)
            assert np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True), (text, value, back)


def test_no_spec_text_reaches_eval_sympify_or_parse_expr() -> None:
    """The rule, checked on the source: nothing in the packages calls these."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    pattern = re.compile(r"\b(sympify|parse_expr|eval|exec)\s*\(|\bS\(\s*['\"]")
    offenders = []
    # The one exception: the numba backend execs the code it printed from sympy trees, after
    # _checked_source refused any name not its own (tests/test_kernels.py tries to smuggle one).
    allowed = {("codegen.py", "exec(code, scope)")}
    for package in ("btlang", "region_checker", "grammars"):
        for path in (root / package).rglob("*.py"):
            for number, line in enumerate(path.read_text().splitlines(), 1):
                code = line.split("#")[0]
                if pattern.search(code) and (path.name, code.strip()) not in allowed:
                    offenders.append(f"{path.name}:{number}: {line.strip()}")
    assert not offenders
