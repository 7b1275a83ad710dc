"""The .bt front end: text in btlang's grammar → the same plain data a YAML file gives, with positions."""

from __future__ import annotations

from typing import Any

from lark import Token, v_args
from lark.exceptions import UnexpectedInput, VisitError
from lark.visitors import Transformer

from btlang.errors import BtlangError, Location, SpecSyntaxError, SpecValidationError
from btlang.lang.expr import MAX_TREE_DEPTH, syntax_error_from_lark, too_deep_at, tree_depth
from btlang.lang.grammar import parser
from btlang.lang.source import DataPath, SourceMap, checked_lines, source_line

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
        return Location(self.file, line, col, source_line(self.lines, line))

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

    def _file_controller(self, key: str, meta: Any, children: list[Any]) -> dict[str, Any]:
        """``mlp "w.npz" ...`` or ``onnx "n.onnx" ...``: the file (located) and its options, once each."""
        path, *opts = children
        out: dict[str, Any] = {key: _Located(str(path)[1:-1], self._loc(path.start_pos + 1))}
        for option, value in opts:
            if option in out:
                raise SpecValidationError(f"`{option}` given twice", self._loc(meta.start_pos))
            out[option] = value
        return out

    def ctrl_mlp(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        return self._file_controller("mlp", meta, children)

    def ctrl_onnx(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        return self._file_controller("onnx", meta, children)

    def _outputs(self, children: list[Any]) -> dict[str, Any]:
        outputs: dict[str, Any] = {}
        for name, value in children:
            self._dup(outputs, name, "output")
            outputs[name] = value
        return outputs

    def onnx_outputs(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("outputs", self._outputs(children))

    def output_eq(self, meta: Any, children: list[Any]) -> tuple[_Located, Any]:
        return (self._tok(children[0]), children[1])

    def ctrl_outputs(self, meta: Any, children: list[Any]) -> dict[str, Any]:
        return {"outputs": self._outputs(children)}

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

    def period_decl(self, meta: Any, children: list[Any]) -> tuple[str, Any]:
        return ("period", children[0])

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
            elif kind in ("tree", "guarantees", "period"):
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
    lines = checked_lines(text, file)
    smap = SourceMap(file, lines)
    try:
        tree = parser().parse(text, start="spec")
    except UnexpectedInput as err:
        raise syntax_error_from_lark(err, text, Location(file, 1, 1, source_line(lines, 1))) from None
    depth = tree_depth(tree)

    def too_deep(limit: int) -> SpecSyntaxError:
        line, column = too_deep_at(tree, limit) or (1, 1)
        return SpecSyntaxError("the spec is nested too deeply here (blocks inside blocks)",
                               Location(file, line, column, source_line(lines, line)),
                               "flatten it: a sequence inside a sequence is one sequence with all their children")

    if depth > 4 * MAX_TREE_DEPTH:
        raise too_deep(4 * MAX_TREE_DEPTH)
    try:
        data = _BtToData(text, file, lines).transform(tree)
        smap.values[()] = Location(file, 1, 1, source_line(lines, 1))
        version = tree.children[0]  # the INT after `btlang`: where a wrong version is shown
        if getattr(version, "line", None) is not None:
            smap.values[("btlang",)] = Location(file, version.line, version.column, source_line(lines, version.line))
        return _strip_locations(data, (), smap), smap
    except VisitError as err:  # unwrap: the user's mistake, not our traceback
        if isinstance(err.orig_exc, BtlangError):
            raise err.orig_exc from None
        if isinstance(err.orig_exc, RecursionError):
            raise too_deep(depth - 1) from None
        raise
    except RecursionError:  # the conversion recurses per block: point at the innermost one
        raise too_deep(depth - 1) from None


