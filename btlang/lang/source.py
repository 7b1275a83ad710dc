"""Spec text and where its pieces came from: the source map both front ends fill.

A front end turns text into plain data (dicts, lists, strings) plus a :class:`SourceMap` from data
paths to file positions, so that every later error — validation, resolution, a check's
counterexample — points at the line and column it comes from.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from btlang.errors import Location, SpecSyntaxError
from btlang.lang.document import Document

MAX_SPEC_BYTES = 1_000_000

DataPath = tuple[str | int, ...]

# PyYAML composes and emits nested collections by recursion, a few frames per level: Python's
# default limit stops at ~250 levels, below a tree of the deepest allowed nesting (a tree level is
# a mapping and a sequence). Pure-Python frames use no C stack in CPython 3.11+, so a higher limit
# while PyYAML works is safe; past it the error is located.
YAML_RECURSION_LIMIT = 8000


@contextmanager
def recursion_limit(limit: int) -> Iterator[None]:
    """Python's recursion limit raised to at least ``limit`` for the block."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, limit))
    try:
        yield
    finally:
        sys.setrecursionlimit(old)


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


def source_line(lines: list[str], line: int) -> str | None:
    return lines[line - 1] if 1 <= line <= len(lines) else None


def checked_lines(text: str, file: str) -> list[str]:
    """The text's lines, once it is known to be within the size limit and free of control characters."""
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


