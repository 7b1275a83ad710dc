"""Printing sympy back as text: the project's own expression syntax, and set notation.

:func:`to_source` output parses back through :mod:`btlang.lang.expr` to an equal sympy object (tested),
which is what `btlang regions --format json` relies on.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

# Binding strength, loosest first; mirrors the grammar.
_ITE, _OR, _AND, _NOT, _CMP, _SUM, _PROD, _UNARY, _POW, _ATOM = range(10)

_FUNCTION_NAMES = {
    sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.atan: "atan", sp.atan2: "atan2",
    sp.exp: "exp", sp.log: "log", sp.Abs: "abs", sp.sign: "sign", sp.Min: "min", sp.Max: "max",
}

_RELATIONS = {sp.Lt: "<", sp.Le: "<=", sp.Gt: ">", sp.Ge: ">=", sp.Eq: "==", sp.Ne: "!="}


def to_source(expr: Any) -> str:
    """The expression in btlang syntax."""
    if isinstance(expr, bool):
        expr = sp.true if expr else sp.false
    elif isinstance(expr, int):
        expr = sp.Integer(expr)
    text, _ = _src(expr)
    return text


def _wrap(item: tuple[str, int], minimum: int) -> str:
    text, strength = item
    return f"({text})" if strength < minimum else text


def _src(e: Any) -> tuple[str, int]:
    if e is sp.true or e is True:
        return "true", _ATOM
    if e is sp.false or e is False:
        return "false", _ATOM
    if isinstance(e, sp.Symbol):
        return e.name, _ATOM
    if e is sp.pi:
        return "pi", _ATOM
    if e is sp.E:
        return "exp(1)", _ATOM
    if isinstance(e, sp.Integer):
        return (str(e), _ATOM) if e >= 0 else (f"-{-e}", _UNARY)
    if isinstance(e, sp.Rational):
        text = f"{abs(e.p)}/{e.q}"
        return (text, _PROD) if e > 0 else (f"-({text})", _UNARY)
    if isinstance(e, sp.Float):
        return (repr(float(e)), _ATOM) if e >= 0 else (repr(float(e)), _UNARY)
    if isinstance(e, sp.Or):
        return " or ".join(_wrap(_src(a), _AND) for a in _ordered(e.args)), _OR
    if isinstance(e, sp.And):
        return " and ".join(_wrap(_src(a), _NOT) for a in _ordered(e.args)), _AND
    if isinstance(e, sp.Not):
        return "not " + _wrap(_src(e.args[0]), _NOT), _NOT
    for kind, op in _RELATIONS.items():
        if isinstance(e, kind):
            return f"{_wrap(_src(e.lhs), _SUM)} {op} {_wrap(_src(e.rhs), _SUM)}", _CMP
    if isinstance(e, sp.ITE):
        c, a, b = e.args
        return f"if {_src(c)[0]} then {_src(a)[0]} else {_wrap(_src(b), _OR)}", _ITE
    if isinstance(e, sp.Piecewise):
        return _piecewise(list(e.args)), _ITE
    if isinstance(e, sp.Add):
        terms = _ordered(e.args)
        parts = [_wrap(_src(terms[0]), _SUM)]
        for term in terms[1:]:
            coeff, rest = term.as_coeff_Mul()
            if coeff.is_negative:
                parts.append("- " + _wrap(_src(-term), _PROD))
            else:
                parts.append("+ " + _wrap(_src(term), _PROD))
        return " ".join(parts), _SUM
    if isinstance(e, sp.Mul):
        coeff, factors = e.as_coeff_mul()
        if coeff.is_negative:
            return "-" + _wrap(_src(-e), _UNARY), _UNARY
        numer = [f for f in factors if not _is_reciprocal(f)]
        denom = [sp.Pow(f.base, -f.exp) for f in factors if _is_reciprocal(f)]
        parts = ([] if coeff == 1 else [_wrap(_src(coeff), _POW)])
        parts += [_wrap(_src(f), _UNARY) for f in numer]
        text = "*".join(parts) if parts else "1"
        if denom:
            den = "*".join(_wrap(_src(f), _UNARY) for f in denom)
            text = f"{_wrap((text, _PROD), _PROD)}/{den if len(denom) == 1 and _src(denom[0])[1] >= _POW else '(' + den + ')'}"
        return text, _PROD
    if isinstance(e, sp.Pow):
        base, exponent = e.args
        if exponent == sp.Rational(1, 2):
            return f"sqrt({_src(base)[0]})", _ATOM
        if exponent == -1:
            return f"1/{_wrap(_src(base), _UNARY)}", _PROD
        return f"{_wrap(_src(base), _ATOM)}**{_wrap(_src(exponent), _UNARY)}", _POW
    if isinstance(e, sp.Min | sp.Max | sp.Function):
        name = _FUNCTION_NAMES.get(type(e))
        if name is None:
            raise ValueError(f"no btlang syntax for {type(e).__name__}")
        return f"{name}({', '.join(_src(a)[0] for a in e.args)})", _ATOM
    raise ValueError(f"no btlang syntax for {e!r}")


def _is_reciprocal(f: Any) -> bool:
    return isinstance(f, sp.Pow) and f.exp.is_Number and f.exp.is_negative


def _piecewise(pieces: list[Any]) -> str:
    (value, cond), rest = pieces[0], pieces[1:]
    if cond is sp.true or not rest:
        return _wrap(_src(value), _OR)
    return f"if {_src(cond)[0]} then {_src(value)[0]} else {_wrap((_piecewise(rest), _ITE), _OR)}"


def _ordered(args: tuple[Any, ...]) -> list[Any]:
    return sorted(args, key=sp.default_sort_key)


# --- set notation (abstract regions) ----------------------------------------------------------
def to_set_notation(expr: Any, universe: str = "ℝⁿ") -> str:
    """Abstract regions as sets: ∩, ∪, complement ᶜ, ∅ and the universe."""
    return _set(expr, universe)[0]


def _set(e: Any, universe: str) -> tuple[str, int]:
    if e is sp.true:
        return universe, 3
    if e is sp.false:
        return "∅", 3
    if isinstance(e, sp.Symbol):
        return e.name, 3
    if isinstance(e, sp.Not):
        inner, strength = _set(e.args[0], universe)
        return (f"{inner}ᶜ" if strength == 3 else f"({inner})ᶜ"), 3
    if isinstance(e, sp.And):
        # Two or more complemented atoms read better as the complement of their union, the way
        # the paper writes Ω4 = S1 ∩ (C ∪ G)ᶜ.
        negated = [a.args[0] for a in e.args if isinstance(a, sp.Not) and isinstance(a.args[0], sp.Symbol)]
        rest = [a for a in e.args if not (isinstance(a, sp.Not) and isinstance(a.args[0], sp.Symbol))]
        parts = [_paren(_set(a, universe), 2) for a in _ordered(tuple(rest))]
        if len(negated) >= 2:
            parts.append("(" + " ∪ ".join(a.name for a in _ordered(tuple(negated))) + ")ᶜ")
        else:
            parts += [_paren(_set(sp.Not(a), universe), 2) for a in negated]
        return " ∩ ".join(parts), 2
    if isinstance(e, sp.Or):
        return " ∪ ".join(_paren(_set(a, universe), 1) for a in _ordered(e.args)), 1
    return to_source(e), 3


def _paren(item: tuple[str, int], minimum: int) -> str:
    text, strength = item
    return f"({text})" if strength < minimum else text


def to_latex(expr: Any) -> str:
    """Abstract regions in LaTeX set notation."""
    return _latex(expr)[0]


def _latex(e: Any) -> tuple[str, int]:
    if e is sp.true:
        return r"\mathbb{R}^n", 3
    if e is sp.false:
        return r"\emptyset", 3
    if isinstance(e, sp.Symbol):
        name = e.name
        head, _, tail = name.partition("_")
        return (f"{head}_{{{tail}}}" if tail else (f"{name[0]}_{{{name[1:]}}}" if name[1:].isdigit() else name)), 3
    if isinstance(e, sp.Not):
        inner, strength = _latex(e.args[0])
        return (f"{inner}^c" if strength == 3 else rf"\left({inner}\right)^c"), 3
    if isinstance(e, sp.And):
        return r" \cap ".join(_lparen(_latex(a), 2) for a in _ordered(e.args)), 2
    if isinstance(e, sp.Or):
        return r" \cup ".join(_lparen(_latex(a), 1) for a in _ordered(e.args)), 1
    return sp.latex(e), 3


def _lparen(item: tuple[str, int], minimum: int) -> str:
    text, strength = item
    return rf"\left({text}\right)" if strength < minimum else text
