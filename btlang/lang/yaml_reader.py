"""The YAML front end: YAML 1.2 text → plain data and its source map.

Safe YAML only: no anchors, aliases or explicit tags; plain scalars are numbers, booleans or null
only where YAML 1.2's core schema says so; nesting past the tree limit is a located error.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

from btlang.errors import Location, SpecSyntaxError, SpecValidationError
from btlang.lang.source import YAML_RECURSION_LIMIT, DataPath, SourceMap, checked_lines, recursion_limit, source_line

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
    hint = None
    first = next((ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")), "")
    if re.match(r"btlang\s+\d+$", first):
        hint = "this is a .bt spec (it starts with `btlang 1`): name the file *.bt, or write YAML (`btlang: 1`)"
    return SpecSyntaxError(f"YAML: {problem}", Location(file, line, col, source_line(lines, line)), hint)


def _yaml_to_data(node: yaml.Node, path: DataPath, smap: SourceMap) -> Any:
    mark = node.start_mark
    line, col = mark.line + 1, mark.column + 1
    if isinstance(node, yaml.ScalarNode):
        offset = 1 if node.style in ("'", '"') else 0
        smap.values[path] = Location(smap.file, line, col + offset, source_line(smap.lines, line))
        if node.style in ("|", ">"):
            smap.values[path] = Location(smap.file, line + 1, col, source_line(smap.lines, line + 1))
        # YAML's resolver gives plain scalars their types (numbers, booleans, null).
        value = _core_value(node)
        if isinstance(value, str) and node.style not in ("|", ">") and "\n" not in value:
            smap.texts[path] = value
        return value
    smap.values[path] = Location(smap.file, line, col, source_line(smap.lines, line))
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
    return Location(smap.file, line, col, source_line(smap.lines, line))


_CONSTRUCTOR = yaml.SafeLoader("")


MAX_TREE_LEVELS = 200   # control nodes inside control nodes (as deep as expressions may nest)


def parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    lines = checked_lines(text, file)
    smap = SourceMap(file, lines)
    try:
        loader = _NoAliasLoader(text)
        try:
            with recursion_limit(YAML_RECURSION_LIMIT):
                root = loader.get_single_node()
        except RecursionError:  # PyYAML composes nested collections recursively
            mark = loader.get_mark()
            raise SpecSyntaxError("the YAML is nested too deeply here (collections inside collections)",
                                  Location(file, mark.line + 1, mark.column + 1, source_line(lines, mark.line + 1)),
                                  "flatten it: a sequence inside a sequence is one sequence with all their "
                                  "children") from None
        finally:
            loader.dispose()
    except yaml.YAMLError as err:
        raise _yaml_error(err, file, lines) from None
    if root is None:
        raise SpecValidationError("the spec is empty", Location(file, 1, 1, source_line(lines, 1)),
                                  "start with `btlang: 1`")
    try:
        with recursion_limit(YAML_RECURSION_LIMIT):
            data = _yaml_to_data(root, (), smap)
    except yaml.YAMLError as err:
        raise _yaml_error(err, file, lines) from None
    if not isinstance(data, dict):
        raise SpecValidationError(
            "a YAML spec must be a mapping", smap.location(()), "start with `btlang: 1`"
        )
    return data, smap


