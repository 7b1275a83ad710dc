"""The language server on a large spec: from an edit to its diagnostics.

    python benchmarks/bench_lsp.py            # writes docs/benchmarks/lsp.md

A generated 1 000-node tree (tests/helpers.py's sized_tree) written as a `.bt` file is opened in
`btlang lsp` through a real LSP client (pytest-lsp's, over stdio). Each round changes one leaf's
success region — alternately into an unknown name (one diagnostic) and back (none) — and
measures the wall time from sending the change to receiving its diagnostics, the server's
debounce included (goal: within 2 s). Also: the first diagnostics after opening, and
``btlang regions`` on the same file as a fresh process, for comparison.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from helpers import sized_tree  # noqa: E402
from machine import describe  # noqa: E402

from btlang.lang.emit import to_bt  # noqa: E402
from btlang.lsp.server import DEBOUNCE_SECONDS  # noqa: E402
from btlang.lang.loader import validate_data  # noqa: E402
from btlang.lang.source import SourceMap  # noqa: E402
from btlang.output import write_output  # noqa: E402

REPORT = ROOT / "docs" / "benchmarks" / "lsp.md"
NODES = 1000
ROUNDS = 10


def big_spec(path: Path) -> str:
    data = {"btlang": 1, "system": {"states": {"x1": {"bounds": [-10, 10]}, "x2": {"bounds": [-10, 10]}},
                                    "inputs": {"u": {"bounds": [-1, 1]}}, "dynamics": {"x1": "u", "x2": "-u"}},
            "controllers": {"c": "0"}, "tree": sized_tree(NODES, np.random.default_rng(1))}
    text = to_bt(validate_data(data, SourceMap(str(path), [])))
    path.write_text(text)
    return text


async def measure(path: Path, text: str) -> tuple[float, list[float]]:
    from lsprotocol import types as t
    from pytest_lsp import make_test_lsp_client

    client = make_test_lsp_client()
    await client.start_io(sys.executable, "-m", "btlang", "lsp")
    await client.initialize_session(t.InitializeParams(capabilities=t.ClientCapabilities()))
    uri = path.as_uri()
    start = time.perf_counter()
    client.text_document_did_open(t.DidOpenTextDocumentParams(text_document=t.TextDocumentItem(
        uri=uri, language_id="btlang", version=1, text=text)))
    await client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    first = time.perf_counter() - start
    line = next(k for k, row in enumerate(text.splitlines()) if "success" in row)
    rows = text.splitlines()
    times = []
    for k in range(ROUNDS):
        changed = list(rows)
        if k % 2 == 0:
            changed[line] = changed[line].replace("success ", "success no_such_region or ", 1)
        new = "\n".join(changed) + "\n"
        start = time.perf_counter()
        client.text_document_did_change(t.DidChangeTextDocumentParams(
            text_document=t.VersionedTextDocumentIdentifier(uri=uri, version=k + 2),
            content_changes=[t.TextDocumentContentChangeWholeDocument(text=new)]))
        await client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        times.append(time.perf_counter() - start)
        assert (len(client.diagnostics[uri]) == 1) == (k % 2 == 0), client.diagnostics[uri]
    await client.shutdown_session()
    return first, times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--out", default=str(REPORT))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "big.bt"
        text = big_spec(path)
        first, times = asyncio.run(measure(path, text))
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "btlang", "regions", str(path)], check=True, capture_output=True)
        regions = time.perf_counter() - start
    lines = ["# The language server on a 1 000-node spec", "",
             "Written by `python benchmarks/bench_lsp.py`: a generated 1 000-node tree as a `.bt` file, opened in "
             "`btlang lsp` through pytest-lsp's client over stdio; each change alternately breaks and repairs one "
             "leaf's region, and the time is from sending the change to receiving its diagnostics (the server's "
             f"{DEBOUNCE_SECONDS:g} s debounce included). Goal: within 2 s.", "", f"Machine: {describe()}.", "",
             "| measure | seconds |", "|---|---:|",
             f"| first diagnostics after opening | {first:.2f} |",
             f"| a change to its diagnostics, median of {ROUNDS} | {statistics.median(times):.2f} |",
             f"| a change to its diagnostics, slowest of {ROUNDS} | {max(times):.2f} |",
             f"| `btlang regions` on the same file, a fresh process | {regions:.2f} |", ""]
    write_output("\n".join(lines), args.out, sys.stdout)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
