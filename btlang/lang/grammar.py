"""The lark parser for .bt files and expression strings, built once from the shipped grammar.

Building lark's LALR tables from the grammar takes ~0.1 s, at the start of every command. So the
tables ship with the package too (``grammars/btlang.lalr.json``, written by
``python -m btlang.lang.grammar``), stamped with a fingerprint of what they were built from: the
grammar's text, the parser options and lark's version. The shipped tables are used only when the
fingerprint is this installation's; otherwise (another lark version, an edited grammar) the parser
is built from the grammar text. The file is JSON, read by our own decoder (no pickle, nothing
executed); ``tests/test_grammar_tables.py`` checks it is current and parses as the built parser.
Rewriting it gives equivalent tables, not the same bytes: lark numbers states and terminals in
the order it iterates sets, which varies between processes.
"""

from __future__ import annotations

import hashlib
import json
import sys
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import lark
from lark import Lark

OPTIONS: dict[str, Any] = {
    "start": ["spec", "expression"],
    "parser": "lalr",  # LALR keeps parsing linear-time and non-recursive
    "propagate_positions": True,
    "maybe_placeholders": False,
}
TABLES_FILE = "btlang.lalr.json"


def _grammar_file(name: str) -> Any:
    """A file of the ``btlang.grammars`` package. Run from a checkout (``python -m btlang`` in its
    root), ``btlang`` is the source folder, which has no ``grammars`` package (pyproject maps the
    top-level ``grammars/`` there): that folder's file."""
    try:
        return resources.files("btlang.grammars").joinpath(name)
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "grammars" / name


@lru_cache(maxsize=1)
def grammar_text() -> str:
    """The grammar, read from inside the installed package."""
    text: str = _grammar_file("btlang.lark").read_text(encoding="utf-8")
    return text


def fingerprint() -> str:
    """What the parse tables are a function of: the grammar, the options, lark's version."""
    source = json.dumps([grammar_text(), OPTIONS, lark.__version__], sort_keys=True)
    return hashlib.sha256(source.encode("utf-8")).hexdigest()


def grammar_sha256() -> str:
    """The grammar's own hash: the shipped file records it, so a test can say the grammar changed."""
    return hashlib.sha256(grammar_text().encode("utf-8")).hexdigest()


@lru_cache(maxsize=1)
def parser() -> Lark:
    """One LALR parser with both start rules: the shipped tables when they are current."""
    return _shipped_parser() or build_parser()


def build_parser() -> Lark:
    """The parser built from the grammar (what the shipped tables are checked against)."""
    return Lark(grammar_text(), **OPTIONS)


def _shipped_parser() -> Lark | None:
    try:
        stored = json.loads(_grammar_file(TABLES_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or stored.get("fingerprint") != fingerprint():
        return None
    # Lark.load takes the dictionary Lark.save pickles; lark's standalone parsers load it this way.
    return Lark.load(_decode(stored["tables"]))  # type: ignore[arg-type]


def tables_json() -> str:
    """The shipped file's text: the fingerprint and the serialized tables of a built parser."""
    from lark.grammar import Rule
    from lark.lexer import TerminalDef

    data, memo = build_parser().memo_serialize([TerminalDef, Rule])
    return json.dumps({"fingerprint": fingerprint(), "lark": lark.__version__, "grammar_sha256": grammar_sha256(),
                       "tables": _encode({"data": data, "memo": memo})}, separators=(",", ":")) + "\n"


# lark's serialized tables hold dictionaries with integer keys (parser states) and tuples (actions);
# JSON has neither, so those two are written tagged and read back as what they were.
_TAGS = {"__items__", "__tuple__"}


def _encode(value: Any) -> Any:
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            if _TAGS & value.keys():  # a key that would read back as a tag
                raise ValueError(f"cannot store a dictionary with the keys {sorted(_TAGS & value.keys())}")
            return {k: _encode(v) for k, v in value.items()}
        return {"__items__": [[_encode(k), _encode(v)] for k, v in value.items()]}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    if isinstance(value, list):
        return [_encode(v) for v in value]
    if value is None or isinstance(value, str | int | float | bool):
        return value
    raise TypeError(f"cannot store {type(value).__name__} in the parse tables")


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if "__items__" in value:
            return {_decode(k): _decode(v) for k, v in value["__items__"]}
        if "__tuple__" in value:
            return tuple(_decode(v) for v in value["__tuple__"])
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


if __name__ == "__main__":  # python -m btlang.lang.grammar: rewrite the shipped tables
    target = Path(__file__).resolve().parents[2] / "grammars" / TABLES_FILE
    target.write_text(tables_json(), encoding="utf-8")
    sys.stdout.write(f"wrote {target} ({lark.__version__}, {fingerprint()[:12]})\n")
