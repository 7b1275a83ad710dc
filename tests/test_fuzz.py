"""A small fuzzer (#18): seeded mutants of the shipped specs (bytes, tokens, lines) through `fmt`
and `regions`. Every mutant must give exit 0, 1 or 2, never a traceback, within a time limit."""

from __future__ import annotations

import io
import random
import signal
from pathlib import Path

import pytest

from btlang.cli import main

from conftest import SPECS

SOURCES = sorted(p for p in SPECS.iterdir() if p.suffix in (".yaml", ".bt"))
TOKENS = ["(", ")", "[", "]", "{", "}", ":", ",", "-", "*", "**", "/", "wrap(", "sat(", "if", "then", "else",
          "and", "or", "not", "<=", ">", "1e308", "0", "-1", "pi", "\n", "  ", "\t", "\"", "'", "#", "&", "*a",
          "!!str", "\u00e9", "\x00", "switching", "fts(", "sequence", "fallback", "action", "condition"]


def mutate(text: str, rng: random.Random) -> str:
    lines = text.split("\n")
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(5)
        if kind == 0 and text:                      # flip a byte
            k = rng.randrange(len(text))
            text = text[:k] + chr(rng.randrange(32, 127)) + text[k + 1:]
        elif kind == 1:                             # insert a token
            k = rng.randrange(len(text) + 1)
            text = text[:k] + rng.choice(TOKENS) + text[k:]
        elif kind == 2 and text:                    # delete a span
            k = rng.randrange(len(text))
            text = text[:k] + text[k + rng.randint(1, 20):]
        elif kind == 3 and len(lines) > 2:          # swap or duplicate lines
            lines = text.split("\n")
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
            if rng.random() < 0.5:
                lines.insert(i, lines[j])
            text = "\n".join(lines)
        else:                                       # repeat a slice (bigger, deeper)
            k = rng.randrange(len(text) + 1)
            text = text[:k] + text[k:k + rng.randint(1, 200)] * rng.randint(2, 5) + text[k:]
    return text


class _Timeout(Exception):
    pass


def _run_with_limit(argv: list[str], seconds: int) -> tuple[int, str]:
    def alarm(_signum: int, _frame: object) -> None:
        raise _Timeout

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        err = io.StringIO()
        code = main(argv, stdout=io.StringIO(), stderr=err)
        return code, err.getvalue()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _fuzz(count: int, seed: int, tmp_path: Path) -> None:
    rng = random.Random(seed)
    for n in range(count):
        source = rng.choice(SOURCES)
        path = tmp_path / f"m{n}{source.suffix}"
        path.write_text(mutate(source.read_text(), rng), encoding="utf-8", errors="surrogatepass")
        for command in (["fmt", str(path), "--to", "yaml" if source.suffix == ".bt" else "bt"],
                        ["regions", str(path)]):
            try:
                code, err = _run_with_limit(command, 30)
            except _Timeout:
                pytest.fail(f"{command[0]} hung on mutant {n} of {source.name} (seed {seed}): {path.read_text()[:2000]}")
            except Exception as exc:  # noqa: BLE001 - any escape is the failure this test looks for
                pytest.fail(f"{command[0]} raised {exc!r} on mutant {n} of {source.name} (seed {seed})")
            assert code in (0, 1, 2), (command, code)
            assert "Traceback" not in err, err


def test_eighty_mutants_of_the_shipped_specs(tmp_path: Path) -> None:
    _fuzz(80, 0, tmp_path)


@pytest.mark.slow
def test_two_thousand_mutants_of_the_shipped_specs(tmp_path: Path) -> None:
    _fuzz(2000, 1, tmp_path)
