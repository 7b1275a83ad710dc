"""The namespace of a spec: declared names, and expression text parsed into sympy in it.

Every expression text is parsed here (through :mod:`btlang.lang.expr`, from the grammar's
whitelist), every name looked up in the one namespace a spec's states, inputs, params,
definitions, regions and controllers share; dependencies are followed lazily so a cycle is found
and reported at the reference that closes it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, Literal

import sympy as sp

from btlang.errors import Location, SpecValidationError, did_you_mean
from btlang.lang.expr import RESERVED, Typed, build_expression
from btlang.lang.loader import DataPath, LoadedDocument, SourceMap

NameKind = Literal["state", "input", "param", "definition", "region", "controller"]

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")


def require_identifier(name: str, kind: str, loc: Any) -> None:
    """Names are identifiers, as in the .bt grammar: a YAML key may hold any text, and a quote,
    newline or escape sequence in a name would break out of a DOT or Mermaid label or reach the
    terminal through `regions`."""
    if not isinstance(name, str) or IDENTIFIER.fullmatch(name) is None:
        shown = repr(name)[:40]
        raise SpecValidationError(f"{shown} cannot name a {kind}", loc,
                                  "use letters, digits and _ (not first a digit), at most 64 characters")


MAX_EXPANDED_NODES = 200_000   # a named value's expression tree with every name substituted
MAX_CONSTANT_BITS = 33_220     # about 10 000 decimal digits


def _tree_size(e: Any, memo: dict[Any, int]) -> int:
    """Nodes of the expression tree with shared subexpressions counted each time they occur
    (computed on the DAG, so it costs its number of distinct nodes, not the tree's)."""
    stack = [e]
    while stack:
        node = stack[-1]
        if node in memo:
            stack.pop()
            continue
        pending = [a for a in node.args if a not in memo]
        if pending:
            stack.extend(pending)
            continue
        memo[node] = 1 + sum(memo[a] for a in node.args)
        stack.pop()
    return memo[e]


def _kinds_text(kinds: set[NameKind]) -> str:
    order = ["state", "input", "param", "definition", "region", "controller"]
    names = [k + "s" for k in order if k in kinds]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


PREDICATE_NAMES: set[NameKind] = {"state", "param", "definition", "region"}
CONTROLLER_NAMES: set[NameKind] = {"state", "param", "definition", "region", "controller"}


class Namespace:
    """The one namespace of a document, and the expressions built in it. Names are looked up
    lazily, so definition order does not matter, and a cycle is reported at the reference that
    closes it."""

    def __init__(self, loaded: LoadedDocument, load_weights: bool = True):
        self.loaded = loaded
        self.load_weights = load_weights
        self.doc = loaded.document
        self.smap: SourceMap = loaded.source_map
        self.kinds: dict[str, NameKind] = {}
        self.paths: dict[str, DataPath] = {}
        self.symbols: dict[str, sp.Symbol] = {}
        self.done: dict[str, Typed] = {}
        self.stack: list[str] = []
        self._sizes: dict[Any, int] = {}
        self._declare_names()

    # --- names -------------------------------------------------------------------------------
    def _declare(self, name: str, kind: NameKind, path: DataPath) -> None:
        loc = self.smap.location(path, key=True)
        require_identifier(name, kind, loc)
        if name in RESERVED:
            raise SpecValidationError(
                f"'{name}' is a reserved word and cannot name a {kind}", loc, "choose another name"
            )
        if name in self.kinds:
            first = self.smap.location(self.paths[name], key=True)
            raise SpecValidationError(
                f"'{name}' is already defined as a {self.kinds[name]} (line {first.line})", loc,
                "names of states, inputs, params, definitions, regions and controllers share "
                "one namespace",
            )
        self.kinds[name] = kind
        self.paths[name] = path

    def _declare_names(self) -> None:
        sys = self.doc.system
        for name in sys.states:
            self._declare(name, "state", ("system", "states", name))
            self.symbols[name] = sp.Symbol(name, real=True)
        for name in sys.inputs:
            self._declare(name, "input", ("system", "inputs", name))
            self.symbols[name] = sp.Symbol(name, real=True)
        for name in sys.params:
            self._declare(name, "param", ("system", "params", name))
        for name in sys.definitions:
            self._declare(name, "definition", ("system", "definitions", name))
        for name in self.doc.regions:
            self._declare(name, "region", ("regions", name))
        for name in self.doc.controllers:
            self._declare(name, "controller", ("controllers", name))

    def _resolver(self, allowed: set[NameKind], context: str) -> Callable[[str, Location], Typed]:
        def resolve(name: str, loc: Location) -> Typed:
            kind = self.kinds.get(name)
            if kind is None:
                candidates = [n for n, k in self.kinds.items() if k in allowed] + ["pi"]
                raise SpecValidationError(
                    f"unknown name '{name}'", loc, did_you_mean(name, candidates)
                    or f"{context} may use {_kinds_text(allowed)}",
                )
            if kind not in allowed:
                article = "an" if kind[0] in "aeiou" else "a"
                raise SpecValidationError(
                    f"'{name}' is {article} {kind}, which cannot be used in {context}", loc,
                    f"{context} may use {_kinds_text(allowed)}",
                )
            if kind in ("state", "input"):
                return Typed(self.symbols[name], False)
            return self._named(name, loc)

        return resolve

    def _named(self, name: str, loc: Location) -> Typed:
        if name in self.done:
            return self.done[name]
        if name in self.stack:
            cycle = " -> ".join(self.stack[self.stack.index(name):] + [name])
            raise SpecValidationError(
                f"cyclic definition: {cycle}", loc, "break the cycle; a name cannot depend on itself"
            )
        self.stack.append(name)
        try:
            kind = self.kinds[name]
            if kind == "param":
                value = self.expression(("system", "params", name),
                                        self.doc.system.params[name], {"param"}, "a param")
                if value.free_symbols:  # pragma: no cover - params only see params
                    raise SpecValidationError("params must be constants", self._loc(name))
                self._require_small(value, name, "param")
                typed = Typed(value, False)
            elif kind == "definition":
                typed = Typed(self.expression(("system", "definitions", name),
                                              self.doc.system.definitions[name],
                                              {"state", "param", "definition"}, "a definition"), False)
                self._require_small(typed.value, name, "definition")
            elif kind == "region":
                typed = Typed(self.predicate(("regions", name), self.doc.regions[name], "a region"),
                              True)
            else:
                ctrl = self.doc.controllers[name]
                if not isinstance(ctrl, str):
                    raise SpecValidationError(
                        f"controller '{name}' is not an expression and cannot be used inside one",
                        self.smap.location(self.stack_location()),
                    )
                typed = Typed(self.expression(("controllers", name), ctrl, CONTROLLER_NAMES,
                                              "a controller"), False)
            self.done[name] = typed
            return typed
        finally:
            self.stack.pop()

    def _require_small(self, value: Any, name: str, kind: str) -> None:
        """Refuse, before anything builds on it, a named value that is too large to work with:
        chained definitions double an expression at each step (d_i = sin(d_{i-1}) + cos(d_{i-1})),
        and chained products double a constant's digits (p_i = p_{i-1}**2 from 1e300)."""
        nodes = _tree_size(value, self._sizes)
        if nodes > MAX_EXPANDED_NODES:
            raise SpecValidationError(
                f"{kind} {name} expands to {nodes:,} nodes once the names in it are substituted, more than "
                f"{MAX_EXPANDED_NODES:,}", self._loc(name), "split the computation, or use fewer nested definitions")
        for atom in value.atoms(sp.Rational):
            if max(abs(atom.p).bit_length(), atom.q.bit_length()) > MAX_CONSTANT_BITS:
                raise SpecValidationError(
                    f"{kind} {name} is an exact number of more than {MAX_CONSTANT_BITS * 30103 // 100000:,} digits",
                    self._loc(name), "write it as a float, or keep exact products small")

    def stack_location(self) -> DataPath:
        return self.paths[self.stack[-1]] if self.stack else ()

    def _loc(self, name: str) -> Location:
        return self.smap.location(self.paths[name], key=True)

    # --- expressions -------------------------------------------------------------------------
    def _build(self, path: DataPath, text: str, allowed: set[NameKind], context: str,
               local: dict[str, sp.Symbol] | None = None) -> Typed:
        base = self.smap.expression_base(path)
        original = self.smap.original_text(path, text)
        resolver = self._resolver(allowed, context)
        if local:
            outer = resolver

            def resolver(name: str, loc: Location) -> Typed:
                return Typed(local[name], False) if name in local else outer(name, loc)

        return build_expression(original, base, resolver)

    def expression(self, path: DataPath, text: str, allowed: set[NameKind], context: str,
                   local: dict[str, sp.Symbol] | None = None) -> sp.Expr:
        """The expression at ``path``; ``local`` names symbols only this expression may use
        (a network controller's outputs f0, f1, …)."""
        typed = self._build(path, text, allowed, context, local)
        if typed.is_predicate:
            raise SpecValidationError(
                f"{context} must be an expression, but this is a predicate",
                self.smap.expression_base(path),
                "a predicate (comparison, and/or/not) belongs in regions and success/failure",
            )
        return typed.value

    def predicate(self, path: DataPath, text: str, context: str) -> Any:
        typed = self._build(path, text, PREDICATE_NAMES, context)
        if not typed.is_predicate:
            raise SpecValidationError(
                f"{context} must be a predicate, but this is an expression",
                self.smap.expression_base(path),
                "compare it with something, e.g. `abs(y) <= 1`, or name a region",
            )
        return typed.value

    def constant(self, path: DataPath, text: str, context: str) -> sp.Expr:
        return self.expression(path, text, {"param"}, context)

