"""BT.CPP XML as a light element tree with 1-based line:column positions, for the importer.

Parsing is expat with no DTD (so no entity expansion), a size limit and a nesting limit.
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass, field
from typing import Any

from btlang.errors import Location, SpecSyntaxError

MAX_XML_BYTES = 1_000_000
MAX_DEPTH = 200


@dataclass
class Element:
    tag: str
    attrs: dict[str, str]
    line: int
    col: int
    children: list["Element"] = field(default_factory=list)


def location(file: str, lines: list[str], line: int, col: int) -> Location:
    text = lines[line - 1] if 0 < line <= len(lines) else ""
    return Location(file, line, col, text)


def _literal_space_in_a_value(raw: bytes, at: int) -> bool:
    """Whether the start tag at byte ``at`` has a tab, CR or LF inside a quoted attribute value."""
    quote = 0
    for byte in raw[at:]:
        if quote:
            if byte == quote:
                quote = 0
            elif byte in b"\t\r\n":
                return True
        elif byte in b"\"'":
            quote = byte
        elif byte == ord(">"):
            return False
    return False


def parse_xml(text: str, file: str) -> Element:
    """A light element tree with 1-based line:column positions; located errors on bad XML."""
    lines = text.splitlines()
    if len(text.encode("utf-8", "replace")) > MAX_XML_BYTES:
        raise SpecSyntaxError(f"the XML file is larger than {MAX_XML_BYTES // 1000} kB", Location(file, 1, 1, ""))
    parser = xml.parsers.expat.ParserCreate()
    stack: list[Element] = []
    root: list[Element] = []

    def doctype(*_: Any) -> None:
        raise SpecSyntaxError("DOCTYPE declarations (and so entities) are not read", location(
            file, lines, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1))

    raw = text.encode("utf-8")

    def start(tag: str, attrs: dict[str, str]) -> None:
        e = Element(tag, attrs, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        if attrs and _literal_space_in_a_value(raw, parser.CurrentByteIndex):
            raise SpecSyntaxError(f"<{tag}> has an attribute value with a literal tab or line break, which XML "
                                  "parsers read differently (expat as a space, BT.CPP's as written): write &#9; or "
                                  "&#10; instead", location(file, lines, e.line, e.col))
        if len(stack) >= MAX_DEPTH:
            raise SpecSyntaxError(f"the XML is nested more than {MAX_DEPTH} deep",
                                  location(file, lines, e.line, e.col))
        (stack[-1].children if stack else root).append(e)
        stack.append(e)

    def end(_tag: str) -> None:
        stack.pop()

    parser.StartDoctypeDeclHandler = doctype
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as err:
        raise SpecSyntaxError(f"malformed XML: {xml.parsers.expat.ErrorString(err.code)}",
                              location(file, lines, err.lineno, err.offset + 1)) from None
    assert root
    return root[0]


def printable(text: str, limit: int = 120) -> str:
    """Text from the XML for a one-line comment or message: control characters (a newline would end
    the comment and start YAML of the file author's choice) shown escaped, and cut short."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text)[:limit])
