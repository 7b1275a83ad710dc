"""The shipped LALR tables (grammars/btlang.lalr.json) are current and parse as the built parser.

The parser a command uses comes from the shipped tables when their fingerprint (grammar, options,
lark version) is this installation's, so they must give the same trees, positions and errors as a
parser built from the grammar, on the valid and the invalid texts a user writes."""

from __future__ import annotations

import json
import random
from pathlib import Path

import lark
import pytest
import yaml
from lark import Token, Tree
from lark.exceptions import UnexpectedInput

from btlang.lang import grammar

ROOT = Path(__file__).resolve().parent.parent
STORED = json.loads((ROOT / "grammars" / grammar.TABLES_FILE).read_text(encoding="utf-8"))
SAME_LARK = STORED["lark"] == lark.__version__


def test_the_shipped_tables_are_for_the_grammar_as_it_is() -> None:
    assert STORED["grammar_sha256"] == grammar.grammar_sha256(), (
        "grammars/btlang.lark changed: run `python -m btlang.lang.grammar` to rewrite the shipped tables")


@pytest.mark.skipif(not SAME_LARK, reason=f"tables written with lark {STORED['lark']}, "
                    f"this is {lark.__version__}: the parser is built from the grammar")
def test_the_command_parser_is_the_shipped_one_when_lark_matches() -> None:
    assert STORED["fingerprint"] == grammar.fingerprint()
    assert grammar._shipped_parser() is not None


def test_a_stale_fingerprint_falls_back_to_building(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    stale = dict(STORED, fingerprint="0" * 64)
    (tmp_path / grammar.TABLES_FILE).write_text(json.dumps(stale), encoding="utf-8")
    (tmp_path / "broken.json").write_text("{not json", encoding="utf-8")
    for name in (grammar.TABLES_FILE, "broken.json", "missing.json"):
        monkeypatch.setattr(grammar, "_grammar_file", lambda _name, n=name: tmp_path / n)
        assert grammar._shipped_parser() is None


def _shape(node: Tree | Token) -> object:
    """A parse tree with everything a builder or a diagnostic reads: rule names, token types and
    values, and every position."""
    if isinstance(node, Token):
        return (node.type, node.value, node.start_pos, node.end_pos, node.line, node.column)
    meta = None if node.meta.empty else (node.meta.start_pos, node.meta.end_pos, node.meta.line, node.meta.column)
    return (node.data, meta, [_shape(c) for c in node.children])


def _outcome(parser: lark.Lark, text: str, start: str) -> object:
    try:
        return _shape(parser.parse(text, start=start))
    except UnexpectedInput as err:
        return (type(err).__name__, getattr(err, "pos_in_stream", None), getattr(err, "line", None),
                getattr(err, "column", None), sorted(getattr(err, "expected", None) or ()),
                sorted(getattr(err, "allowed", None) or ()), str(getattr(err, "token", "")))


def _expressions(value: object) -> list[str]:
    if isinstance(value, str):
        return [value]
    if isinstance(value, dict):
        return [s for v in value.values() for s in _expressions(v)]
    if isinstance(value, list):
        return [s for v in value for s in _expressions(v)]
    return []


@pytest.mark.skipif(not SAME_LARK, reason="the shipped tables are not used with this lark version")
def test_shipped_and_built_parsers_agree_on_every_shipped_text_and_its_mutants() -> None:
    shipped, built = grammar._shipped_parser(), grammar.build_parser()
    assert shipped is not None
    specs = [p.read_text(encoding="utf-8") for p in sorted((ROOT / "specs").rglob("*.bt"))]
    exprs = sorted({s for p in sorted((ROOT / "specs").rglob("*.yaml"))
                    for s in _expressions(yaml.safe_load(p.read_text(encoding="utf-8")))})
    assert len(specs) >= 3 and len(exprs) >= 50
    rng = random.Random(0)
    cases = [(t, "spec") for t in specs] + [(t, "expression") for t in exprs]
    for text, start in list(cases):  # mutants: a character dropped, doubled or replaced
        for _ in range(30 if start == "spec" else 3):
            i = rng.randrange(len(text)) if text else 0
            mutant = rng.choice([text[:i] + text[i + 1:], text[:i] + text[i:i + 1] * 2 + text[i + 1:],
                                 text[:i] + rng.choice("()+-*/<>=,{}[]x1 .#\n\"") + text[i + 1:]])
            cases.append((mutant, start))
    failures = 0
    for text, start in cases:
        expected = _outcome(built, text, start)
        assert _outcome(shipped, text, start) == expected, (start, text)
        failures += isinstance(expected, tuple) and isinstance(expected[0], str) and expected[0].startswith("Unexpected")
    assert failures > 50  # the mutants reached the error paths, not only the valid parses
