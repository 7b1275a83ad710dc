"""The repository speaks of the product only.

Code, docs, tests and shipped data describe what btlang does. How it was built does not belong in
them: work sessions, the build machine's speed or load, CI-run timings, tracker issue numbers, what
an issue asked for, and before/after history ("as before", "earlier versions"). Measured figures
belong in the pages the benchmark scripts write, which record the machine they ran on.

Files vendored from other projects (tests/data/btcpp, with their origin in its SOURCES file) are
quoted as they are and not scanned; binary files are skipped.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

TALK = {
    "a work session": r"\b(this|that|the|a|previous|last|earlier|next|one|each|every) (work )?session\b",
    "the build machine's mood": r"\b(the|this|our) VM\b|\bmachine was (slower|faster|busy|loaded)\b|\bidle-ish\b"
                                r"|\bwith other work running\b",
    "a tracker issue number": r"\bissues? ?#?[0-9]+\b|(?<![\w&/#])#[0-9]{1,3}(?![\w-])",
    "what an issue asked": r"\bthe issue (asks|asked|said|says|wants|wanted|requires|required)\b",
    "a CI-run timing": r"\bCI(['’]s)? (run|runs|took|takes|job)\b[^.\n]{0,60}\b[0-9]+(\.[0-9]+)? ?(s|min|minutes|seconds)\b",
    "build history": r"\bearlier versions?\b|\bprevious versions?\b|\bas before\b|\bthan before\b"
                     r"|\bwas at [0-9.]+ ?% before\b|\bnow compiles\b|\b(before|after) the fix\b"
                     r"|\bused to (be|take|run|print|give)\b",
}
PATTERN = re.compile("|".join(f"(?P<g{i}>{p})" for i, p in enumerate(TALK.values())), re.IGNORECASE)
NAMES = list(TALK)
VENDORED = ("tests/data/btcpp/",)
THIS = Path(__file__).resolve().relative_to(ROOT).as_posix()


def _tracked() -> list[str]:
    try:
        done = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    return done.stdout.splitlines()


def talk_in(text: str) -> list[tuple[int, str, str]]:
    """(line, kind, the line) for each phrase of development-process talk in ``text``."""
    found = []
    for match in PATTERN.finditer(text):
        kind = NAMES[int(next(k for k, v in match.groupdict().items() if v is not None)[1:])]
        line = text.count("\n", 0, match.start()) + 1
        found.append((line, kind, text.splitlines()[line - 1].strip()))
    return found


def test_the_patterns_catch_process_talk_and_leave_product_text_alone() -> None:
    # The detector's own fixtures, joined at run time so this file holds no such sentence itself.
    caught = [" ".join(words) for words in (
        ("as measured in this", "ses" + "sion"), ("slower than the", "V" + "M's usual speed"), ("fixed in", "#" + "14"),
        ("see", "issue", "30"), ("the", "issue", "asked for it"), ("CI's run", "took 428 s"),
        ("Dask was at 73 %", "before"), ("earlier", "versions drew these starts"),
        ("it ran for 200 s before,", "now compiles"))]
    for text in caught:
        assert talk_in(text), text
    product = ["@pytest.fixture(scope=\"session\")", "ort.InferenceSession(path)", "colour #1f77b4",
               "the state no longer lies in S", "dispatched before the tick", "x = y  # 1 tick", "&#" + "10;"]
    for text in product:
        assert not talk_in(text), text


def test_the_repository_speaks_of_the_product_only() -> None:
    found = []
    for name in _tracked():
        if name.startswith(VENDORED) or name == THIS:
            continue
        data = (ROOT / name).read_bytes() if (ROOT / name).is_file() else b""
        if b"\0" in data:
            continue  # binary: weights, networks, images
        text = data.decode("utf-8", errors="replace")
        found += [f"{name}:{line}: {kind}: {shown[:120]}" for line, kind, shown in talk_in(text)]
    assert not found, "development-process talk:\n" + "\n".join(found)
