"""Front ends: YAML text and .bt text → :class:`~btlang.lang.document.Document`, with positions.

Both formats become plain data (dicts, lists, strings) plus a :class:`SourceMap` from data paths to
file positions, then go through the same pydantic validation, so an error in either format is
reported the same way, at the line and column it comes from.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from lark import Token, v_args
from lark.exceptions import UnexpectedInput, VisitError
from lark.visitors import Transformer
from pydantic import ValidationError

from btlang.lang.document import Document
from btlang.errors import BtlangError, Location, SpecSyntaxError, SpecValidationError, did_you_mean
from btlang.lang.expr import MAX_TREE_DEPTH, syntax_error_from_lark, too_deep_at, tree_depth
from btlang.lang.grammar import parser

MAX_SPEC_BYTES = 1_000_000

DataPath = tuple[str | int, ...]


@dataclass
class SourceMap:
    """Where each piece of the data came from. ``keys`` locates mapping keys themselves."""

    file: str
    lines: list[str]
    values: dict[DataPath, Location] = field(default_factory=dict)
    keys: dict[DataPath, Location] = field(default_factory=dict)
    texts: dict[DataPath, str] = field(default_factory=dict)

    def location(self, path: DataPath, key: bool = False) -> Location:
        """The location of ``path`` or, failing that, of its nearest located ancestor."""
        table = self.keys if key else self.values
        probe = tuple(path)
        while probe:
            if probe in table:
                return table[probe]
            if probe in self.values:
                return self.values[probe]
            probe = probe[:-1]
        return self.values.get((), Location(self.file, 1, 1, self.lines[0] if self.lines else ""))

    def expression_base(self, path: DataPath) -> Location:
        """The location of the first character of the expression text at ``path``."""
        return self.location(path)

    def original_text(self, path: DataPath, normalized: str) -> str:
        """The text as written (the Document keeps it with normalized spacing)."""
        text = self.texts.get(path)
        return text if text is not None and " ".join(text.split()) == normalized else normalized


@dataclass(frozen=True)
class LoadedDocument:
    document: Document
    source_map: SourceMap
    format: str
    path: Path | None


def _line(lines: list[str], line: int) -> str | None:
    return lines[line - 1] if 1 <= line <= len(lines) else None


def _check_raw_text(text: str, file: str) -> list[str]:
    lines = text.split("\n")
    if len(text.encode("utf-8", "surrogatepass")) > MAX_SPEC_BYTES:
        raise SpecSyntaxError(
            f"spec is {len(text.encode('utf-8', 'surrogatepass')) / 1e6:.1f} MB (limit "
            f"{MAX_SPEC_BYTES / 1e6:.0f} MB)", Location(file, 1, 1, None),
            "large data (weights, tables) belongs in separate files referenced from the spec",
        )
    for number, line in enumerate(lines, start=1):
        for col, ch in enumerate(line, start=1):
            if ch == "\x00" or (ord(ch) < 32 and ch not in "\t\r"):
                raise SpecSyntaxError(
                    f"control character {ch!r} in the spec", Location(file, number, col, line),
                    "specs are plain text; remove the character",
                )
    return lines


# --- YAML -------------------------------------------------------------------------------------
class _NoAliasLoader(yaml.SafeLoader):
    """Safe YAML without anchors/aliases: no "billion laughs", and every node has one position."""

    def compose_node(self, parent: Any, index: Any) -> Any:  # type: ignore[override]
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.MarkedYAMLError(
                None, None, "anchors and aliases (&name, *name) are not supported in specs",
                event.start_mark,
            )
        event = self.peek_event()
        if getattr(event, "anchor", None):
            raise yaml.MarkedYAMLError(
                None, None, "anchors and aliases (&name, *name) are not supported in specs",
                event.start_mark,
            )
        if getattr(event, "tag", None) not in (None, "!"):
            raise yaml.MarkedYAMLError(
                None, None, f"explicit YAML tags ({event.tag}) are not supported in specs: write the value "
                "as plain text", event.start_mark,
            )
        return super().compose_node(parent, index)


# YAML 1.2's core schema: PyYAML resolves YAML 1.1, where 12:30:00 is the integer 45000, 0x1F is
# 31, 017 is 15, yes/no/on/off are booleans and 2001-12-14 is a date. A plain scalar is taken as a
# number, boolean or null only when YAML 1.2 says so; otherwise it stays text (an expression, which
# the grammar then parses or rejects with a located error).
_CORE = {
    "tag:yaml.org,2002:int": re.compile(r"[-+]?[0-9]+"),
    "tag:yaml.org,2002:float": re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?"
                                          r"|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)"),
    "tag:yaml.org,2002:bool": re.compile(r"true|True|TRUE|false|False|FALSE"),
    "tag:yaml.org,2002:null": re.compile(r"~|null|Null|NULL|"),
}


def _core_value(node: yaml.ScalarNode) -> Any:
    """The scalar's value under YAML 1.2's core schema (quoted and block scalars are text)."""
    text = node.value
    if node.style is not None or node.tag == "tag:yaml.org,2002:str":
        return _CONSTRUCTOR.construct_object(node, deep=True)
    for tag, pattern in _CORE.items():
        if pattern.fullmatch(text) is None:
            continue
        if tag.endswith(":int"):
            return int(text, 10)          # 017 is seventeen (YAML 1.1 read it as octal 15)
        if tag.endswith(":float"):
            return float(text.replace(".inf", "inf").replace(".Inf", "inf").replace(".INF", "inf")
                         .replace(".nan", "nan").replace(".NaN", "nan").replace(".NAN", "nan"))
        if tag.endswith(":bool"):
            return text.lower() == "true"
        return None
    return text


def _yaml_error(err: yaml.YAMLError, file: str, lines: list[str]) -> SpecSyntaxError:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    if mark is None:
        return SpecSyntaxError(f"YAML: {problem}", Location(file, None, None, None))
    line, col = mark.line + 1, mark.column + 1
    return SpecSyntaxError(f"YAML: {problem}", Location(file, line, col, _line(lines, line)))


def _yaml_to_data(node: yaml.Node, path: DataPath, smap: SourceMap) -> Any:
    mark = node.start_mark
    line, col = mark.line + 1, mark.column + 1
    if isinstance(node, yaml.ScalarNode):
        offset = 1 if node.style in ("'", '"') else 0
        smap.values[path] = Location(smap.file, line, col + offset, _line(smap.lines, line))
        if node.style in ("|", ">"):
            smap.values[path] = Location(smap.file, line + 1, col, _line(smap.lines, line + 1))
        # YAML's resolver gives plain scalars their types (numbers, booleans, null).
        value = _core_value(node)
        if isinstance(value, str) and node.style not in ("|", ">") and "\n" not in value:
            smap.texts[path] = value
        return value
    smap.values[path] = Location(smap.file, line, col, _line(smap.lines, line))
    if isinstance(node, yaml.SequenceNode):
        return [_yaml_to_data(child, path + (i,), smap) for i, child in enumerate(node.value)]
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise SpecSyntaxError(
                    "mapping keys must be plain names", _node_location(key_node, smap)
                )
            key = str(key_node.value)
            key_loc = _node_location(key_node, smap)
            if key in out:
                first = smap.keys[path + (key,)]
                raise SpecValidationError(
                    f"duplicate key '{key}' (first at line {first.line})", key_loc,
                    "each name may be defined once",
                )
            smap.keys[path + (key,)] = key_loc
            out[key] = _yaml_to_data(value_node, path + (key,), smap)
        return out
    raise SpecSyntaxError("unsupported YAML node", Location(smap.file, line, col))  # pragma: no cover


def _node_location(node: yaml.Node, smap: SourceMap) -> Location:
    line, col = node.start_mark.line + 1, node.start_mark.column + 1
    return Location(smap.file, line, col, _line(smap.lines, line))


_CONSTRUCTOR = yaml.SafeLoader("")


# PyYAML composes nested collections by recursion, a few frames per level: Python's default limit
# stops at ~250 levels, below a tree of MAX_TREE_LEVELS (a tree level is a mapping and a sequence).
# Pure-Python frames use no C stack in CPython 3.11+, so a higher limit while composing is safe;
# past it the error is located.
YAML_RECURSION_LIMIT = 8000
MAX_TREE_LEVELS = 200   # control nodes inside control nodes (as deep as expressions may nest)


@contextmanager
def _recursion_limit(limit: int) -> Iterator[None]:
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, limit))
    try:
        yield
    finally:
        sys.setrecursionlimit(old)


def parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    lines = _check_raw_text(text, file)
    smap = SourceMap(file, lines)
    try:
        loader = _NoAliasLoader(text)
        try:
            with _recursion_limit(YAML_RECURSION_LIMIT):
                root = loader.get_single_node()
        except RecursionError:  # PyYAML composes nested collections recursively
            mark = loader.get_mark()
            raise SpecSyntaxError("the YAML is nested too deeply here (collections inside collections)",
                                  Location(file, mark.line + 1, mark.column + 1, _line(lines, mark.line + 1)),
                                  "flatten it: a sequence inside a sequence is one sequence with all their "
                                  "children") from None
        finally:
            loader.dispose()
    except yaml.YAMLError as err:
        raise _yaml_error(err, file, lines) from None
    if root is None:
        raise SpecValidationError("the spec is empty", Location(file, 1, 1, _line(lines, 1)),
                                  "start with `btlang: 1`")
    try:
        with _recursion_limit(YAML_RECURSION_LIMIT):
            data = _yaml_to_data(root, (), smap)
    except yaml.YAMLError as err:
        raise _yaml_error(err, file, lines) from None
    if not isinstance(data, dict):
        raise SpecValidationError(
            "a YAML spec must be a mapping", smap.location(()), "start with `btlang: 1`"
        )
    return data, smap


# --- .bt --------------------------------------------------------------------------------------
class _Located(str):
    """A string from .bt source that remembers where it was written."""

    location: Location

    def __new__(cls, value: str, location: Location) -> "_Located":
        obj = super().__new__(cls, value)
        obj.location = location
        return obj


@v_args(meta=True)
class _BtToData(Transformer):  # type: ignore[type-arg]
    """.bt parse tree → the same plain data a YAML file gives (names and texts keep positions)."""

    def __init__(self, text: str, file: str, lines: list[str]):
        super().__init__()
        self.text, self.file, self.lines = text, file, lines

    def _loc(self, pos: int) -> Location:
        line = self.text.count("\n", 0, pos) + 1
        col = pos - (self.text.rfind("\n", 0, pos) + 1) + 1
        return Location(self.file, line, col, _line(self.lines, line))

    def _tok(self, token: Token) -> _Located:
        return _Located(str(token), self._loc(token.start_pos or 0))

    def _dup(self, table: dict[str, Any], name: _Located, what: str) -> None:
        if name in table:
            first = next(k for k in table if k == name)
            line = first.location.line if isinstance(first, _Located) else "?"
            raise SpecValidationError(
                f"duplicate {what} '{name}' (first at line {line})", name.location,
                "each name may be defined once",
            )

    def expr_text(self, meta: Any, children: list[Any]) -> _Located:
        return _Located(self.text[meta.start_pos : meta.end_pos], self._loc(meta.start_pos))

    def interval(self, meta: Any, children: list[Any]) -> list[Any]:
        return list(children)

    def opt_bounds(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("bounds", children[0])

    def opt_angle(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("angle", True)

    def opt_cost(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("cost", True)

    def state_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        name, *opts = children
        return ("state", (self._tok(name), dict(opts)))

    def input_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        name, *rest = children
        return ("input", (self._tok(name), {"bounds": rest[0]} if rest else {}))

    def param_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("param", (self._tok(children[0]), children[1]))

    def define_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("definition", (self._tok(children[0]), children[1]))

    def dyn_eq(self, meta: Any, children: list[Any]) -> tuple[_Located, Any]:
        return (self._tok(children[0]), children[1])

    def dynamics_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("dynamics", children)

    def region_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("region", (self._tok(children[0]), children[1]))

    def ctrl_expr(self, meta: Any, children: list[Any]) -> Any:
        return children[0]

    def mlp_inputs(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("inputs", list(children))

    def mlp_scale(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("scale", children[0])

    def mlp_precision(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("precision", self._tok(children[0]))

    def ctrl_mlp(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        path, *opts = children
        out: dict[str, Any] = {"mlp": _Located(str(path)[1:-1], self._loc(path.start_pos + 1))}
        for key, value in opts:
            if key in out:
                raise SpecValidationError(f"`{key}` given twice", self._loc(meta.start_pos))
            out[key] = value
        return out

    def output_eq(self, meta: Any, children: list[Any]) -> tuple[_Located, Any]:
        return (self._tok(children[0]), children[1])

    def ctrl_outputs(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        outputs: dict[str, Any] = {}
        for name, value in children:
            self._dup(outputs, name, "output")
            outputs[name] = value
        return {"outputs": outputs}

    def controller_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("controller", (self._tok(children[0]), children[1]))

    def region_expr(self, meta: Any, children: list[Any]) -> Any:
        return children[0]

    def region_switching(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        inner, outer, *initial = children
        spec: dict[str, Any] = {"inner": inner, "outer": outer}
        if initial:
            spec["initial"] = self._tok(initial[0])
        return {"switching": spec}

    def success(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("success", children[0])

    def failure(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("failure", children[0])

    def fts_item(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return (self._tok(children[0]), children[1])

    def fts_flag(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        flag = self._tok(children[0])
        return (flag, flag)

    def fts(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        contract: dict[str, Any] = {}
        for key, value in children:
            if key in contract:
                raise SpecValidationError(f"`{key}` given twice in fts(...)", value.location,
                                          "give each of from, certificate, decrease (or rate), safe, safeguarding and exits once")
            contract[key] = True if key in ("safe", "safeguarding", "exits") else value
        return ("fts", contract)

    def _leaf(self, kind: str, name: Token, clauses: list[Any], extra: dict[str, Any]) -> Any:
        node: dict[str, Any] = {kind: self._tok(name), **extra}
        for key, value in clauses:
            if key in node:
                raise SpecValidationError(
                    f"leaf '{name}' has two `{key}` clauses", getattr(value, "location", None)
                    or self._loc(name.start_pos or 0),
                )
            node[key] = value
        return node

    def action(self, meta: Any, children: list[Any]) -> Any:
        name, controller, *clauses = children
        return self._leaf("action", name, clauses, {"controller": self._tok(controller)})

    def condition(self, meta: Any, children: list[Any]) -> Any:
        name, *clauses = children
        return self._leaf("condition", name, clauses, {})

    def _composite(self, kind: str, children: list[Any]) -> Any:
        node: dict[str, Any] = {}
        if children and isinstance(children[0], Token):
            node["name"] = self._tok(children[0])
            children = children[1:]
        node[kind] = list(children)
        return {kind: node.pop(kind), **node}

    def sequence(self, meta: Any, children: list[Any]) -> Any:
        return self._composite("sequence", children)

    def fallback(self, meta: Any, children: list[Any]) -> Any:
        return self._composite("fallback", children)

    def tree_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("tree", children[0])

    def g_theorem(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("theorem", self._tok(children[0]))

    def g_unsafe(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("unsafe", self._tok(children[0]))

    def g_goal(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("goal", self._tok(children[0]))

    def g_high_cost(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("high_cost", self._tok(children[0]))

    def g_role(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("role", (self._tok(children[0]), self._tok(children[1])))

    def g_b5(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("b5", children[0])

    def g_from(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("from", children[0])

    def g_domain(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("domain", (self._tok(children[0]), children[1]))

    def g_equilibrium(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        which, *eqs = children
        if str(which) not in ("safety", "goal"):
            raise SpecValidationError(f"unknown equilibrium '{which}'", self._tok(which).location,
                                      "write `equilibrium safety(...)` or `equilibrium goal(...)`")
        values: dict[Any, Any] = {}
        for name, value in eqs:
            self._dup(values, name, "coordinate")
            values[name] = value
        return (f"{which}_equilibrium", values)

    def g_samples(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("samples", int(children[0]))

    def g_horizon(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("horizon", children[0])

    def guarantees_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        out: dict[str, Any] = {}
        roles: dict[str, Any] = {}
        domain: dict[str, Any] = {}
        for key, value in children:
            if key == "role":
                self._dup(roles, value[0], "role")
                roles[value[0]] = value[1]
            elif key == "domain":
                self._dup(domain, value[0], "domain bound for")
                domain[value[0]] = value[1]
            else:
                if key in out:
                    raise SpecValidationError(f"`{key}` given twice in guarantees",
                                              getattr(value, "location", None) or self._loc(meta.start_pos),
                                              f"give `{key}` once")
                out[key] = value
        if roles:
            out["roles"] = roles
        if domain:
            out["domain"] = domain
        return ("guarantees", out)

    def spec(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        version, *items = children
        system: dict[str, Any] = {"states": {}, "inputs": {}, "params": {}, "definitions": {},
                                  "dynamics": {}}
        regions: dict[str, Any] = {}
        controllers: dict[str, Any] = {}
        doc: dict[str, Any] = {"btlang": int(version), "system": system}
        tables = {"state": (system["states"], "state"), "input": (system["inputs"], "input"),
                  "param": (system["params"], "param"),
                  "definition": (system["definitions"], "definition"),
                  "region": (regions, "region"), "controller": (controllers, "controller")}
        for kind, value in items:
            if kind in tables:
                table, what = tables[kind]
                name, body = value
                self._dup(table, name, what)
                table[name] = body
            elif kind == "dynamics":
                for name, body in value:
                    self._dup(system["dynamics"], name, "dynamics equation for")
                    system["dynamics"][name] = body
            elif kind in ("tree", "guarantees"):
                if kind in doc:
                    raise SpecValidationError(f"a spec has one `{kind}`", self._loc(meta.start_pos))
                doc[kind] = value
        for key in ("inputs", "params", "definitions"):
            if not system[key]:
                del system[key]
        if regions:
            doc["regions"] = regions
        if controllers:
            doc["controllers"] = controllers
        return doc


def _strip_locations(data: Any, path: DataPath, smap: SourceMap) -> Any:
    """Move the positions carried by :class:`_Located` strings into the source map; a mapping or
    list is located where its first located element is."""
    if isinstance(data, _Located):
        smap.values[path] = data.location
        smap.texts[path] = str(data)
        return str(data)
    if isinstance(data, dict):
        out = {}
        for key, value in data.items():
            if isinstance(key, _Located):
                smap.keys[path + (str(key),)] = key.location
                smap.values.setdefault(path + (str(key),), key.location)
            out[str(key)] = _strip_locations(value, path + (str(key),), smap)
        children = [path + (str(k),) for k in data]
    elif isinstance(data, list | tuple):
        out = [_strip_locations(v, path + (i,), smap) for i, v in enumerate(data)]  # type: ignore[assignment]
        children = [path + (i,) for i in range(len(data))]
    else:
        return data
    if path not in smap.values:
        located = [smap.values[c] for c in children if c in smap.values]
        if located:
            smap.values[path] = located[0]
    return out


def parse_bt(text: str, file: str) -> tuple[Any, SourceMap]:
    lines = _check_raw_text(text, file)
    smap = SourceMap(file, lines)
    try:
        tree = parser().parse(text, start="spec")
    except UnexpectedInput as err:
        raise syntax_error_from_lark(err, text, Location(file, 1, 1, _line(lines, 1))) from None
    depth = tree_depth(tree)

    def too_deep(limit: int) -> SpecSyntaxError:
        line, column = too_deep_at(tree, limit) or (1, 1)
        return SpecSyntaxError("the spec is nested too deeply here (blocks inside blocks)",
                               Location(file, line, column, _line(lines, line)),
                               "flatten it: a sequence inside a sequence is one sequence with all their children")

    if depth > 4 * MAX_TREE_DEPTH:
        raise too_deep(4 * MAX_TREE_DEPTH)
    try:
        data = _BtToData(text, file, lines).transform(tree)
        smap.values[()] = Location(file, 1, 1, _line(lines, 1))
        return _strip_locations(data, (), smap), smap
    except VisitError as err:  # unwrap: the user's mistake, not our traceback
        if isinstance(err.orig_exc, BtlangError):
            raise err.orig_exc from None
        if isinstance(err.orig_exc, RecursionError):
            raise too_deep(depth - 1) from None
        raise
    except RecursionError:  # the conversion recurses per block: point at the innermost one
        raise too_deep(depth - 1) from None


# --- validation shared by both formats ----------------------------------------------------------
_KNOWN_KEYS = sorted(
    {"btlang", "system", "regions", "controllers", "tree", "guarantees", "states", "inputs",
     "params", "definitions", "dynamics", "bounds", "angle", "cost", "mlp", "inputs", "scale", "precision",
     "outputs", "switching", "inner", "outer", "initial", "action", "controller", "success",
     "failure", "condition", "sequence", "fallback", "name", "theorem", "unsafe", "goal",
     "high_cost", "roles", "safety", "data_driven", "model_based", "b5", "domain", "fts", "from",
     "certificate", "decrease"}
)


_UNION_TAGS = {"expression", "mlp", "outputs", "predicate", "switching",
               "sequence", "fallback", "action", "condition"}


def _data_path(data: Any, loc: tuple[Any, ...]) -> DataPath:
    """Map a pydantic error ``loc`` (which includes union tags) onto a path in the data.

    A tag can also be a real key (``sequence``, ``action``, ``mlp``), so an element is taken as a
    tag when the element after it is what applies to the current mapping.
    """
    path: list[str | int] = []
    current = data
    for i, element in enumerate(loc):
        following = loc[i + 1] if i + 1 < len(loc) else None
        if (element in _UNION_TAGS and isinstance(current, dict) and following is not None
                and (following in current or (
                    i + 1 == len(loc) - 1 and isinstance(following, str)))):
            continue
        if isinstance(current, dict) and element in current:
            path.append(element)
            current = current[element]
        elif isinstance(current, list) and isinstance(element, int) and element < len(current):
            path.append(element)
            current = current[element]
        elif isinstance(current, dict | list) and element not in _UNION_TAGS:
            path.append(element)  # a missing or extra key: located through its parent
            break
    return tuple(path)


def _validation_error(err: ValidationError, data: Any, smap: SourceMap) -> SpecValidationError:
    # An unknown key usually explains the "missing key" next to it (a typo), so report it first.
    errors = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = tuple(first["loc"])
    path = _data_path(data, loc)
    kind = first["type"]
    if kind == "extra_forbidden":
        key = str(loc[-1])
        return SpecValidationError(
            f"unknown key '{key}'", smap.location(path, key=True),
            did_you_mean(key, _KNOWN_KEYS) or "remove it",
        )
    if kind == "missing":
        key = str(loc[-1])
        where = path[:-1] if path and path[-1] == key else path
        return SpecValidationError(f"missing key '{key}'", smap.location(where, key=True),
                                   f"add `{key}:`")
    deep = next((e for e in errors if e["type"] in ("recursion_loop", "recursion_depth_exceeded")), None)
    if deep is not None:  # pydantic's validation depth: the tree is nested too deeply
        path = _data_path(data, tuple(deep["loc"]))
        return SpecValidationError(f"the tree is nested too deeply here (btlang takes at most {MAX_TREE_LEVELS} "
                                   "levels)", smap.location(path),
                                   "flatten it: a sequence inside a sequence is one sequence with all their "
                                   "children")
    message = first["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, "):]
    readable = ".".join(str(p) for p in path) or "spec"
    return SpecValidationError(f"{readable}: {message}", smap.location(path))


def validate_data(data: Any, smap: SourceMap) -> Document:
    try:
        return Document.model_validate(data)
    except ValidationError as err:
        raise _validation_error(err, data, smap) from None


def detect_format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".bt":
        return "bt"
    raise SpecValidationError(
        f"cannot tell the format of '{path.name}'", Location(str(path)),
        "name spec files *.yaml, *.yml or *.bt",
    )


def load_text(text: str, file: str, fmt: str, path: Path | None = None) -> LoadedDocument:
    data, smap = parse_yaml(text, file) if fmt == "yaml" else parse_bt(text, file)
    return LoadedDocument(validate_data(data, smap), smap, fmt, path)


def load_document(path: str | Path) -> LoadedDocument:
    """Read and validate a spec file (YAML or .bt) into a Document with its source map."""
    p = Path(path)
    fmt = detect_format(p)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise SpecValidationError(f"cannot read spec: {err.strerror}", Location(str(p))) from None
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecSyntaxError(
            f"spec is {len(raw) / 1e6:.1f} MB (limit {MAX_SPEC_BYTES / 1e6:.0f} MB)",
            Location(str(p), 1, 1, None),
            "large data (weights, tables) belongs in separate files referenced from the spec",
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        # Located like any other error: the line (decoded as far as it is valid) and a caret under
        # the first bad byte's character position.
        start = raw.rfind(b"\n", 0, err.start) + 1
        end = raw.find(b"\n", err.start)
        before = raw[start:err.start].decode("utf-8", errors="replace")
        shown = raw[start:end if end >= 0 else len(raw)].decode("utf-8", errors="replace")
        line = raw.count(b"\n", 0, err.start) + 1
        raise SpecSyntaxError(f"spec is not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start})",
                              Location(str(p), line, len(before) + 1, shown),
                              "save the file as UTF-8 (btlang reads no other encoding)") from None
    return load_text(text, str(path), fmt, p)
