"""Loading a spec: a file or text in either format → a validated
:class:`~btlang.lang.document.Document` with its :class:`~btlang.lang.source.SourceMap`.

Both front ends (:mod:`btlang.lang.yaml_reader`, :mod:`btlang.lang.bt_reader`) give plain data and a
source map; the data goes through the same pydantic validation, so an error in either format is
reported the same way, at the line and column it comes from.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from btlang.errors import InputFileError, Location, SpecSyntaxError, SpecValidationError, did_you_mean
from btlang.lang.bt_reader import parse_bt
from btlang.lang.document import Document
from btlang.lang.source import MAX_SPEC_BYTES, DataPath, LoadedDocument, SourceMap
from btlang.lang.yaml_reader import MAX_TREE_LEVELS, parse_yaml

__all__ = ["DataPath", "LoadedDocument", "MAX_SPEC_BYTES", "MAX_TREE_LEVELS", "SourceMap", "detect_format",
           "load_document", "load_text", "parse_bt", "parse_yaml", "validate_data"]

_KNOWN_KEYS = sorted(
    {"btlang", "system", "regions", "controllers", "tree", "period", "guarantees", "states", "inputs",
     "params", "definitions", "dynamics", "bounds", "angle", "cost", "mlp", "inputs", "scale", "precision",
     "outputs", "switching", "inner", "outer", "initial", "action", "controller", "success",
     "failure", "condition", "sequence", "fallback", "name", "theorem", "unsafe", "goal",
     "high_cost", "roles", "safety", "data_driven", "model_based", "b5", "domain", "fts", "from",
     "certificate", "decrease", "onnx"}
)


# Where each key that has one home belongs: () is the top level. A key written at the wrong level is
# named with its home, not as unknown.
_HOMES: dict[str, tuple[str, ...]] = {
    **{key: () for key in ("btlang", "system", "regions", "controllers", "tree", "period", "guarantees")},
    **{key: ("system",) for key in ("states", "params", "definitions", "dynamics")},
}


_UNION_TAGS = {"expression", "mlp", "onnx", "outputs", "predicate", "switching",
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
        home = _HOMES.get(key)
        parent = path[:-1] if path and path[-1] == key else path
        if home is not None and tuple(parent) != home:
            where = f"under `{home[0]}:`" if home else "at the top level, not indented"
            return SpecValidationError(
                f"'{key}' is not a key here: it belongs {where}", smap.location(path, key=True),
                f"move `{key}:` and what it holds " + (f"into `{home[0]}:` (indented one level)" if home
                                                       else "out to the top level (no indentation)"))
        return SpecValidationError(
            f"unknown key '{key}'", smap.location(path, key=True),
            did_you_mean(key, _KNOWN_KEYS) or "remove it",
        )
    if kind == "literal_error" and path == ("btlang",):
        return SpecValidationError(
            f"this spec says it is btlang version {data.get('btlang')!r}; this btlang reads version 1",
            smap.location(path), "write `btlang: 1` (in a .bt file, `btlang 1`))")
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


def _read_spec_bytes(p: Path) -> bytes:
    """The file's bytes, at most one more than the size limit: a device, a FIFO or a directory is
    refused before anything is read, so ``/dev/zero`` or a pipe named ``x.yaml`` cannot hang or
    exhaust memory."""
    try:
        # O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer (no effect on a file).
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except IsADirectoryError:
        raise InputFileError("it is a directory", Location(str(p)), "give the path of a spec file in it") from None
    except FileNotFoundError:
        raise InputFileError("no such file", Location(str(p)),
                             "check the path; a relative path is read from the current directory") from None
    except OSError as err:
        raise InputFileError((err.strerror or str(err)).lower(), Location(str(p))) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        if stat.S_ISDIR(mode):
            raise InputFileError("it is a directory", Location(str(p)), "give the path of a spec file in it")
        raise InputFileError("not a regular file (a device, a pipe or a socket)", Location(str(p)),
                             "give the path of a spec file")
    with os.fdopen(fd, "rb") as handle:
        try:
            return handle.read(MAX_SPEC_BYTES + 1)
        except OSError as err:
            raise InputFileError((err.strerror or str(err)).lower(), Location(str(p))) from None


def load_document(path: str | Path) -> LoadedDocument:
    """Read and validate a spec file (YAML or .bt) into a Document with its source map."""
    p = Path(path)
    fmt = detect_format(p)
    raw = _read_spec_bytes(p)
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
