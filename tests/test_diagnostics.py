"""Malformed specs: each reports the right line, column and kind, exits 2, writes nothing."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest

from btlang.cli import main

from conftest import DATA

BAD = sorted((DATA / "bad").iterdir())
EXPECT = re.compile(r"^# expect: (\d+):(\d+) ([a-z ]+): (.*)$")


def test_corpus_is_large_and_covers_both_formats() -> None:
    assert len(BAD) >= 30
    assert {p.suffix for p in BAD} == {".yaml", ".bt"}


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.name)
def test_bad_spec_diagnostic(path: Path, tmp_path: Path) -> None:
    first = path.read_bytes().split(b"\n", 1)[0].decode()
    m = EXPECT.match(first)
    assert m, f"{path.name} lacks an '# expect:' header"
    line, col, kind, message = int(m[1]), int(m[2]), m[3], m[4]
    out, err = io.StringIO(), io.StringIO()
    target = tmp_path / "out.yaml"
    # `regions` loads everything a spec names (weights included; `fmt` converts without them).
    code = main(["regions", str(path), "-o", str(target)], stdout=out, stderr=err)
    text = err.getvalue()
    assert code == 2
    assert not target.exists(), "nothing may be written for an invalid spec"
    assert "Traceback" not in text
    header = text.splitlines()[0]
    assert header.startswith(f"{path}:{line}:{col}: {kind}: "), header
    assert message in header
    # The source line and a caret under the reported column follow.
    lines = text.splitlines()
    assert len(lines) >= 3 and lines[2].strip() == "^"
    assert lines[2].index("^") - 4 == col - 1
