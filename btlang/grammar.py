"""The lark parser for .bt files and expression strings, built once from the shipped grammar."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

from lark import Lark


@lru_cache(maxsize=1)
def grammar_text() -> str:
    """The grammar, read from inside the installed package (``btlang.grammars``). Run from a
    checkout (``python -m btlang`` in its root), ``btlang`` is the source folder, which has no
    ``grammars`` package (pyproject maps the top-level ``grammars/`` there): read that file."""
    try:
        return resources.files("btlang.grammars").joinpath("btlang.lark").read_text(encoding="utf-8")
    except ModuleNotFoundError:
        source = Path(__file__).resolve().parent.parent / "grammars" / "btlang.lark"
        return source.read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def parser() -> Lark:
    """One LALR parser with both start rules; LALR keeps parsing linear-time and non-recursive."""
    return Lark(
        grammar_text(),
        start=["spec", "expression"],
        parser="lalr",
        propagate_positions=True,
        maybe_placeholders=False,
    )
