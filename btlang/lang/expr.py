"""The expression language: text → lark tree → sympy, from a whitelist, never through ``eval``.

YAML expression strings and the expressions inside a .bt file both come here. Every name is looked
up through a resolver supplied by the caller (so the spec can track dependencies and reject
cycles), every function through :data:`FUNCTIONS`, and every result is typed as a number-valued
expression or a predicate so a predicate where an expression belongs is a clear error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import sympy as sp
from lark import Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from btlang.errors import Location, SpecSyntaxError, SpecValidationError, did_you_mean
from btlang.lang.grammar import parser

MAX_EXPRESSION_CHARS = 20_000
MAX_TREE_DEPTH = 200
MAX_EXPONENT = 1000
MAX_LITERAL_EXPONENT = 300
MAX_CONSTANT_DIGITS = 300


@dataclass(frozen=True)
class Typed:
    """A built sub-expression: its sympy value and whether it is a predicate."""

    value: Any
    is_predicate: bool


Resolver = Callable[[str, Location], Typed]


def _sat(args: list[sp.Expr]) -> sp.Expr:
    if len(args) == 2:
        x, m = args
        return sp.Min(sp.Max(x, -m), m)
    x, lo, hi = args
    return sp.Min(sp.Max(x, lo), hi)


def _wrap(args: list[sp.Expr]) -> sp.Expr:
    (x,) = args
    return sp.atan2(sp.sin(x), sp.cos(x))


# name → (allowed argument counts (None: two or more), builder). The whole whitelist.
FUNCTIONS: dict[str, tuple[tuple[int, ...] | None, Callable[[list[sp.Expr]], sp.Expr]]] = {
    "sin": ((1,), lambda a: sp.sin(a[0])),
    "cos": ((1,), lambda a: sp.cos(a[0])),
    "tan": ((1,), lambda a: sp.tan(a[0])),
    "atan": ((1,), lambda a: sp.atan(a[0])),
    "atan2": ((2,), lambda a: sp.atan2(a[0], a[1])),
    "exp": ((1,), lambda a: sp.exp(a[0])),
    "log": ((1,), lambda a: sp.log(a[0])),
    "sqrt": ((1,), lambda a: sp.sqrt(a[0])),
    "abs": ((1,), lambda a: sp.Abs(a[0])),
    "sign": ((1,), lambda a: sp.sign(a[0])),
    "min": (None, lambda a: sp.Min(*a)),
    "max": (None, lambda a: sp.Max(*a)),
    "sat": ((2, 3), _sat),
    "clip": ((3,), _sat),
    "wrap": ((1,), _wrap),
}

CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi}

RESERVED = set(FUNCTIONS) | set(CONSTANTS) | {
    "if", "then", "else", "and", "or", "not", "in", "true", "false",
}


def check_text_limits(text: str, where: Location, limit: int = MAX_EXPRESSION_CHARS) -> None:
    """Reject texts that are too long or carry control characters before any parsing."""
    if len(text) > limit:
        raise SpecSyntaxError(
            f"expression is {len(text)} characters long (limit {limit})",
            where,
            "split it into named definitions",
        )
    for i, ch in enumerate(text):
        if ch == "\x00" or (ord(ch) < 32 and ch not in "\t\n\r"):
            raise SpecSyntaxError(
                f"control character {ch!r} in expression", where.shifted(text, i),
                "remove the character; specs are plain text",
            )


def tree_depth(tree: Tree) -> int:
    """Depth of a parse tree, computed without recursion."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        if isinstance(node, Tree):
            stack.extend((child, depth + 1) for child in node.children)
    return deepest


def too_deep_at(tree: Tree, limit: int) -> tuple[int, int] | None:
    """(line, column) of the first token nested deeper than ``limit`` in a parse tree (None if
    nothing is), found without recursion: where a "nested too deeply" error points."""
    stack: list[tuple[Any, int]] = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > limit:
            while isinstance(node, Tree) and node.children:
                node = node.children[0]
            line, column = getattr(node, "line", None), getattr(node, "column", None)
            if line is not None and column is not None:
                return int(line), int(column)
            continue
        if isinstance(node, Tree):
            stack.extend((child, depth + 1) for child in reversed(node.children))
    return None


def syntax_error_from_lark(err: UnexpectedInput, text: str, base: Location) -> SpecSyntaxError:
    """Turn a lark error into a located diagnostic that says what was expected."""
    pos = getattr(err, "pos_in_stream", None)
    if pos is None:
        pos = len(text)
    location = base.shifted(text, min(pos, len(text)))
    if isinstance(err, UnexpectedCharacters):
        ch = text[pos] if pos < len(text) else ""
        message = f"unexpected character {ch!r}"
        hint = _expected_hint(err.allowed)
    elif isinstance(err, UnexpectedEOF):
        message = "unexpected end of input"
        hint = _expected_hint(err.expected)
    elif isinstance(err, UnexpectedToken):
        tok = err.token
        if tok.type == "$END":
            message = "unexpected end of input"
        else:
            message = f"unexpected {tok.value!r}"
        hint = _expected_hint(err.expected)
    else:  # pragma: no cover - lark has no other kinds
        message, hint = str(err), None
    return SpecSyntaxError(message, location, hint)


_TERMINAL_TEXT = {
    "NAME": "a name", "NUMBER": "a number", "INT": "an integer", "STRING": 'a "string"',
    "LPAR": "'('", "RPAR": "')'", "LSQB": "'['", "RSQB": "']'", "LBRACE": "'{'", "RBRACE": "'}'",
    "COMMA": "','", "EQUAL": "'='", "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'", "SLASH": "'/'",
    "COMP_OP": "a comparison", "POW_OP": "'**'", "QUOTE": "\"'\"",
}


def _expected_hint(expected: Any) -> str | None:
    if not expected:
        return None
    names = []
    for term in sorted(expected):
        if term.startswith("__ANON") or term == "$END":
            continue
        text = _TERMINAL_TEXT.get(term, term.lower() if term.isupper() else term)
        names.append(text)
    if not names:
        return None
    if len(names) > 8:
        names = names[:8] + ["..."]
    return "expected " + ", ".join(names)


@lru_cache(maxsize=4096)
def _parsed(text: str) -> Tree:
    """The parse tree of one expression text, shared by every place that writes the same text (a
    big tree's leaves repeat their predicates). Token positions are relative to the text, so the
    same tree serves any location; the builders only read it. Failures are not cached."""
    return parser().parse(text, start="expression")


def parse_expression_tree(text: str, base: Location) -> Tree:
    """Parse one expression string into a lark tree (no sympy yet)."""
    check_text_limits(text, base)
    if not text.strip():
        raise SpecSyntaxError("empty expression", base, "write an expression such as `y <= 1`")
    try:
        tree = _parsed(text)
    except UnexpectedInput as err:
        raise syntax_error_from_lark(err, text, base) from None
    depth = tree_depth(tree)
    if depth > MAX_TREE_DEPTH:
        raise SpecSyntaxError(
            f"expression nested too deeply (depth {depth}, limit {MAX_TREE_DEPTH})",
            base, "split it into named definitions",
        )
    return tree


class ExpressionBuilder:
    """Builds sympy from an expression parse tree. One instance per expression."""

    def __init__(self, text: str, base: Location, resolve: Resolver):
        self.text = text
        self.base = base
        self.resolve = resolve

    def at(self, node: Tree | Token) -> Location:
        if isinstance(node, Token):
            pos = node.start_pos
        else:
            pos = node.meta.start_pos if not node.meta.empty else 0
        return self.base.shifted(self.text, pos or 0)

    def build(self, node: Tree | Token) -> Typed:
        if isinstance(node, Token):  # pragma: no cover - the grammar wraps every token
            raise SpecSyntaxError(f"unexpected {node.value!r}", self.at(node))
        handler = getattr(self, "_" + node.data.rstrip("_"), None)
        if handler is None:  # pragma: no cover - every alias has a handler (tested)
            raise SpecSyntaxError(f"unsupported construct {node.data}", self.at(node))
        result: Typed = handler(node)
        return result

    # --- helpers -------------------------------------------------------------------------------
    def number(self, node: Tree) -> sp.Expr:
        typed = self.build(node)
        if typed.is_predicate:
            raise SpecValidationError(
                "a predicate is used where an expression is expected", self.at(node),
                "use `if <predicate> then <a> else <b>` to turn a condition into a value",
            )
        return typed.value

    def predicate(self, node: Tree) -> Any:
        typed = self.build(node)
        if not typed.is_predicate:
            raise SpecValidationError(
                "an expression is used where a predicate is expected", self.at(node),
                "compare it with something, e.g. `... >= 0`",
            )
        return typed.value

    def checked(self, value: Any, node: Tree) -> Typed:
        if isinstance(value, sp.Basic) and value.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I):
            raise SpecValidationError(
                "expression is undefined or not real (division by zero, log or sqrt of a "
                "negative constant)", self.at(node),
            )
        return Typed(value, False)

    def require_real(self, value: sp.Expr, node: Tree) -> None:
        """Refuse a root or logarithm that sympy can show is never real for real states
        (``sqrt(-x**2 - 1)``): no controller or field can use it, and sympy's Min and Max would
        fail on it later, far from the text."""
        if value.free_symbols and value.is_extended_real is False:  # constants: checked() says it
            raise SpecValidationError(
                "expression is never real for real states (a root or logarithm of a negative "
                "quantity)", self.at(node),
                "keep sqrt and log arguments non-negative on the states' range",
            )

    # --- handlers, one per grammar alias -------------------------------------------------------
    def _expression(self, node: Tree) -> Typed:
        return self.build(node.children[0])

    def _paren(self, node: Tree) -> Typed:
        return self.build(node.children[0])

    def _number(self, node: Tree) -> Typed:
        token = node.children[0]
        text = str(token)
        mantissa, _, exponent = text.lower().partition("e")
        if exponent and abs(int(exponent)) > MAX_LITERAL_EXPONENT:
            raise SpecValidationError(
                f"number {text} is out of range (exponent limit {MAX_LITERAL_EXPONENT})",
                self.at(node),
            )
        digits = len(mantissa.replace(".", "").lstrip("0"))
        if digits > MAX_CONSTANT_DIGITS:
            raise SpecValidationError(f"number has {digits} digits", self.at(node))
        # Exact rationals: 0.05 is 1/20, so interval proofs enclose the value the user wrote.
        return Typed(sp.Rational(text), False)

    def _true(self, node: Tree) -> Typed:
        return Typed(sp.true, True)

    def _false(self, node: Tree) -> Typed:
        return Typed(sp.false, True)

    def _name(self, node: Tree) -> Typed:
        token = node.children[0]
        name = str(token)
        if name in CONSTANTS:
            return Typed(CONSTANTS[name], False)
        if name in FUNCTIONS:
            raise SpecValidationError(
                f"'{name}' is a function", self.at(token), f"call it: `{name}(...)`"
            )
        return self.resolve(name, self.at(token))

    def _call(self, node: Tree) -> Typed:
        token, *arg_nodes = node.children
        name = str(token)
        if name not in FUNCTIONS:
            raise SpecValidationError(
                f"unknown function '{name}'", self.at(token),
                did_you_mean(name, FUNCTIONS) or "allowed: " + ", ".join(sorted(FUNCTIONS)),
            )
        arities, make = FUNCTIONS[name]
        count = len(arg_nodes)
        if (arities is None and count < 2) or (arities is not None and count not in arities):
            wanted = "two or more" if arities is None else " or ".join(map(str, arities))
            raise SpecValidationError(
                f"{name}() takes {wanted} arguments, got {count}", self.at(token)
            )
        args = [self.number(a) for a in arg_nodes]
        try:
            value = make(args)
        except ValueError:
            # sympy's Min/Max refuse an argument they can tell is not real
            raise SpecValidationError(
                f"an argument of {name}() is never real", self.at(node),
                "keep sqrt and log arguments non-negative on the states' range",
            ) from None
        if name in ("sqrt", "log"):
            self.require_real(value, node)
        return self.checked(value, node)

    def _neg(self, node: Tree) -> Typed:
        return self.checked(-self.number(node.children[0]), node)

    def _pos(self, node: Tree) -> Typed:
        return Typed(self.number(node.children[0]), False)

    def _add(self, node: Tree) -> Typed:
        a, b = node.children
        return self.checked(self.number(a) + self.number(b), node)

    def _sub(self, node: Tree) -> Typed:
        a, b = node.children
        return self.checked(self.number(a) - self.number(b), node)

    def _mul(self, node: Tree) -> Typed:
        a, b = node.children
        return self.checked(self.number(a) * self.number(b), node)

    def _div(self, node: Tree) -> Typed:
        a, b = node.children
        denominator = self.number(b)
        if denominator == 0:
            raise SpecValidationError("division by zero", self.at(b))
        return self.checked(self.number(a) / denominator, node)

    def _pow(self, node: Tree) -> Typed:
        a, _op, b = node.children
        base, exponent = self.number(a), self.number(b)
        if exponent.is_Number:
            if abs(float(exponent)) > MAX_EXPONENT:
                raise SpecValidationError(
                    f"exponent {exponent} is too large (limit {MAX_EXPONENT})", self.at(b)
                )
            if base.is_Number and base != 0:
                magnitude = abs(float(exponent)) * abs(math.log10(abs(float(base))))
                if magnitude > MAX_CONSTANT_DIGITS:
                    raise SpecValidationError(
                        f"constant {base}**{exponent} is too large", self.at(node)
                    )
        elif exponent.is_constant() and base.is_constant():
            value = float(sp.N(exponent, 15)) * math.log10(max(abs(float(sp.N(base, 15))), 1e-300))
            if abs(value) > MAX_CONSTANT_DIGITS:
                raise SpecValidationError("constant power is too large", self.at(node))
        if base == 0 and exponent.is_Number and exponent < 0:
            raise SpecValidationError("division by zero (0 to a negative power)", self.at(node))
        value = sp.Pow(base, exponent)
        if not (exponent.is_integer or base.is_constant()):
            self.require_real(value, node)
        return self.checked(value, node)

    def _compare(self, node: Tree) -> Typed:
        children = node.children
        operands = [self.number(c) for c in children[0::2]]
        ops = [str(t) for t in children[1::2]]
        relations = [_relation(op, lhs, rhs) for op, lhs, rhs in zip(ops, operands, operands[1:])]
        return Typed(sp.And(*relations), True)

    def _in_interval(self, node: Tree) -> Typed:
        x, lo, hi = (self.number(c) for c in node.children)
        return Typed(sp.And(sp.Le(lo, x), sp.Le(x, hi)), True)

    def _and(self, node: Tree) -> Typed:
        a, b = node.children
        return Typed(sp.And(self.predicate(a), self.predicate(b)), True)

    def _or(self, node: Tree) -> Typed:
        a, b = node.children
        return Typed(sp.Or(self.predicate(a), self.predicate(b)), True)

    def _not(self, node: Tree) -> Typed:
        return Typed(sp.Not(self.predicate(node.children[0])), True)

    def _ite(self, node: Tree) -> Typed:
        cond_node, then_node, else_node = node.children
        cond = self.predicate(cond_node)
        then_t, else_t = self.build(then_node), self.build(else_node)
        if then_t.is_predicate != else_t.is_predicate:
            raise SpecValidationError(
                "the two branches of `if` must both be expressions or both predicates",
                self.at(else_node),
            )
        if then_t.is_predicate:
            return Typed(sp.ITE(cond, then_t.value, else_t.value), True)
        # Unevaluated: sympy would fold nested conditionals into ITE conditions the user never
        # wrote, and the printed form would no longer parse back to the same object.
        return self.checked(
            sp.Piecewise((then_t.value, cond), (else_t.value, True), evaluate=False), node
        )


def _relation(op: str, lhs: sp.Expr, rhs: sp.Expr) -> Any:
    return {
        "<": sp.Lt, "<=": sp.Le, ">": sp.Gt, ">=": sp.Ge, "==": sp.Eq, "!=": sp.Ne,
    }[op](lhs, rhs)


def build_expression(text: str, base: Location, resolve: Resolver) -> Typed:
    """Parse and build one expression string."""
    tree = parse_expression_tree(text, base)
    return ExpressionBuilder(text, base, resolve).build(tree)
