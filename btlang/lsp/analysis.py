"""What the language server knows about one document, computed without any LSP machinery:
its located errors (the same ones ``btlang regions`` reports), the names it declares and where,
every place a name is used, the tree as an outline, and each node's operating region.

Positions are 0-based (line, character), as the protocol counts; btlang's own locations count
from 1.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import sympy as sp

from btlang.errors import BtlangError
from btlang.lang.expr import FUNCTIONS

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
KEYWORDS = ("action", "angle", "btlang", "certificate", "condition", "controller", "cost", "decrease", "define",
            "dynamics", "else", "equilibrium", "exits", "failure", "fallback", "false", "from", "fts", "goal",
            "guarantees", "horizon", "if", "in", "initial", "inner", "input", "inputs", "mlp", "not", "onnx",
            "or", "outer", "outputs", "param", "period", "rate", "region", "safe", "safeguarding", "samples",
            "scale", "sequence", "state", "success", "switching", "then", "theorem", "tree", "true", "unsafe",
            "and")
# A declared name's data path in the document, by kind.
SECTIONS = (("state", ("system", "states")), ("input", ("system", "inputs")), ("param", ("system", "params")),
            ("definition", ("system", "definitions")), ("region", ("regions",)), ("controller", ("controllers",)))


@dataclass(frozen=True)
class Position:
    line: int
    character: int


@dataclass(frozen=True)
class Problem:
    """A located error, as the command line reports it."""

    start: Position
    end: Position
    message: str
    hint: str | None = None

    @property
    def text(self) -> str:
        return self.message + (f"\nhint: {self.hint}" if self.hint else "")


@dataclass
class Declaration:
    name: str
    kind: str          # state, input, param, definition, region, controller, action, condition, sequence, fallback
    start: Position    # the name where it is declared
    detail: str = ""   # what it is: a region's predicate, a controller's law, a node's controller


@dataclass
class OutlineNode:
    name: str
    kind: str
    start: Position
    end: Position      # the node's last line (its children's, for a composite)
    children: list["OutlineNode"] = field(default_factory=list)


@dataclass
class Analysis:
    text: str
    path: str
    problems: list[Problem] = field(default_factory=list)
    declarations: dict[str, Declaration] = field(default_factory=dict)
    outline: list[OutlineNode] = field(default_factory=list)
    spec: Any = None
    compiled: Any = None  # the compiled regions: each node's Ω is printed when it is hovered

    # --- names under the cursor ---------------------------------------------------------------
    def word_at(self, pos: Position) -> str | None:
        lines = self.text.splitlines()
        if not 0 <= pos.line < len(lines):
            return None
        for m in IDENTIFIER.finditer(_code(lines[pos.line], self.path)):
            if m.start() <= pos.character <= m.end():
                return m.group()
        return None

    def references(self, name: str) -> list[tuple[Position, Position]]:
        """Every use of ``name`` as a word outside comments, the declaration included."""
        out = []
        for k, line in enumerate(self.text.splitlines()):
            for m in IDENTIFIER.finditer(_code(line, self.path)):
                if m.group() == name:
                    out.append((Position(k, m.start()), Position(k, m.end())))
        return out

    def hover(self, name: str) -> str | None:
        d = self.declarations.get(name)
        if d is None:
            return None
        parts = [f"**{d.kind}** `{name}`" + (f": `{d.detail}`" if d.detail else "")]
        omega = self.operating_region(name)
        if omega:
            parts.append(f"as a tree node, its operating region Ω (abstract): `{omega['abstract']}`")
            parts.append(f"Ω (concrete): `{omega['concrete']}`")
        return "\n\n".join(parts)

    def operating_region(self, name: str) -> dict[str, str] | None:
        """The tree node ``name``'s Ω, abstract and concrete (the concrete form written out only
        when it is small: in a large tree it can run to megabytes; `btlang regions` shares its
        subexpressions)."""
        if self.compiled is None:
            return None
        from btlang.regions.render import to_source

        node = next((r for r in self.compiled.nodes if r.node.name == name), None)
        if node is None:
            return None
        concrete = self.compiled.concrete(node.omega) if _size(node.omega) <= MAX_HOVER_NODES else None
        return {"abstract": to_source(node.omega),
                "concrete": to_source(concrete) if concrete is not None and _size(concrete) <= MAX_HOVER_NODES
                else "too large to show here: btlang regions --concrete"}

    def completions(self) -> list[tuple[str, str]]:
        """(label, kind) for every declared name, keyword and function."""
        names = [(n, d.kind) for n, d in self.declarations.items()]
        return names + [(k, "keyword") for k in KEYWORDS] + [(f, "function") for f in sorted(FUNCTIONS)]


MAX_HOVER_NODES = 400  # the largest region a hover writes out


def _size(e: Any, limit: int = MAX_HOVER_NODES) -> int:
    """The expression's node count, counted up to just past ``limit``."""
    n = 0
    for _ in sp.preorder_traversal(e):
        n += 1
        if n > limit:
            break
    return n


def _code(line: str, path: str) -> str:
    """The line with its comment blanked out (a ``#`` outside a string; in YAML one that starts
    the line or follows a space), so that names in comments are not uses."""
    out, quote = [], None
    yaml = not path.endswith(".bt")
    for k, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'" and (not yaml or ch == '"' or k == 0 or not line[k - 1].isalnum()):
            quote = ch
        elif ch == "#" and (not yaml or k == 0 or line[k - 1].isspace()):
            return "".join(out) + " " * (len(line) - k)
        out.append(ch)
    return "".join(out)


def _at(location: Any) -> Position:
    return Position(max((location.line or 1) - 1, 0), max((location.column or 1) - 1, 0))


def _name_position(lines: list[str], path: str, near: Position, name: str) -> Position:
    """Where ``name`` is written at or after ``near`` (a node's or key's located position)."""
    for k in range(near.line, min(near.line + 3, len(lines))):
        code = _code(lines[k], path)
        for m in IDENTIFIER.finditer(code):
            if m.group() == name and (k > near.line or m.end() > near.character):
                return Position(k, m.start())
    return near


def analyse(text: str, path: str) -> Analysis:
    """The document's errors (as ``btlang regions`` reports them, first one only: btlang stops at
    the first), declarations, outline and operating regions."""
    from btlang.lang.loader import detect_format, load_text
    from btlang.lang.source import MAX_SPEC_BYTES
    from btlang.lang.spec import resolve

    out = Analysis(text, path)
    lines = text.splitlines()
    try:
        if len(text.encode("utf-8")) > MAX_SPEC_BYTES:
            out.problems.append(Problem(Position(0, 0), Position(0, 0), f"spec is larger than "
                                        f"{MAX_SPEC_BYTES / 1e6:.0f} MB"))
            return out
        loaded = load_text(text, path, detect_format(Path(path)), Path(path))
    except BtlangError as err:
        out.problems.append(_problem(err, lines))
        return out
    _declare(out, loaded, lines)
    try:
        spec = resolve(loaded)
        out.spec = spec
        _outline(out, spec, loaded.source_map, lines)
        from btlang.regions import compile_tree

        out.compiled = compile_tree(spec)
    except BtlangError as err:
        out.problems.append(_problem(err, lines))
    return out


def _problem(err: BtlangError, lines: list[str]) -> Problem:
    start = _at(err.location) if err.location.line is not None else Position(0, 0)
    line = lines[start.line] if start.line < len(lines) else ""
    m = IDENTIFIER.match(line, start.character) if start.character < len(line) else None
    end = Position(start.line, m.end() if m else min(start.character + 1, max(len(line), start.character + 1)))
    return Problem(start, end, err.message, getattr(err, "hint", None))


def _declare(out: Analysis, loaded: Any, lines: list[str]) -> None:
    smap, doc = loaded.source_map, loaded.document
    texts = {"region": doc.regions, "controller": doc.controllers,
             "definition": doc.system.definitions, "param": doc.system.params}
    for kind, base in SECTIONS:
        for path, loc in smap.keys.items():
            if len(path) == len(base) + 1 and path[:len(base)] == base and isinstance(path[-1], str):
                name = path[-1]
                detail = texts.get(kind, {}).get(name, "")
                detail = detail if isinstance(detail, str) else ""
                out.declarations[name] = Declaration(name, kind, _name_position(lines, out.path, _at(loc), name)
                                                     if not out.path.endswith(".bt") else _bt_name(lines, _at(loc),
                                                                                                   name), detail)


def _bt_name(lines: list[str], at: Position, name: str) -> Position:
    line = lines[at.line] if at.line < len(lines) else ""
    k = line.find(name, at.character)
    return Position(at.line, k) if k >= 0 else at


def _outline(out: Analysis, spec: Any, smap: Any, lines: list[str]) -> None:
    def build(node: Any) -> OutlineNode:
        near = _at(smap.location(node.path, key=True))
        start = _name_position(lines, out.path, Position(near.line, max(near.character - 1, 0)), node.name) \
            if node.is_leaf else near
        children = [build(c) for c in node.children]
        end_line = max([start.line] + [c.end.line for c in children])
        item = OutlineNode(node.name, node.kind, start, Position(end_line, len(lines[end_line]) if end_line <
                                                                  len(lines) else 0), children)
        if node.is_leaf:
            detail = f"controller {node.controller}" if node.controller else "condition"
            out.declarations.setdefault(node.name, Declaration(node.name, node.kind, start, detail))
        return item

    out.outline = [build(spec.root)]
