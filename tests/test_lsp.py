"""`btlang lsp` end to end: a real LSP client (pytest-lsp) talks to the server over stdio.

Diagnostics equal the command line's located errors on every shipped spec and every file of the
bad-spec corpus; hover, definition, references, symbols and completion work on the shipped
specs; the server survives the fuzz corpus of mutated specs.
"""

from __future__ import annotations

import io
import random
import re
import sys
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the lsp extra: pip install 'btlang[lsp]'")
pytest_lsp = pytest.importorskip("pytest_lsp", reason="pytest-lsp, the test's LSP client")
from lsprotocol import types as t  # noqa: E402
from pytest_lsp import ClientServerConfig, LanguageClient  # noqa: E402

from btlang.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "specs").glob("*.bt")) + sorted((ROOT / "specs").glob("*.yaml"))
BAD = sorted((ROOT / "tests" / "data" / "bad").glob("*"))


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[sys.executable, "-m", "btlang", "lsp"]))
async def client(lsp_client: LanguageClient):  # type: ignore[no-untyped-def]
    await lsp_client.initialize_session(t.InitializeParams(capabilities=t.ClientCapabilities(),
                                                           root_uri=ROOT.as_uri()))
    yield
    await lsp_client.shutdown_session()


async def _open(client: LanguageClient, path: Path, text: str | None = None) -> list[t.Diagnostic]:
    uri = path.as_uri()
    client.text_document_did_open(t.DidOpenTextDocumentParams(text_document=t.TextDocumentItem(
        uri=uri, language_id="btlang", version=1, text=path.read_text() if text is None else text)))
    await client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    return list(client.diagnostics.get(uri, []))


def _cli_error(path: Path) -> tuple[int, int, str] | None:
    """(line, column, message) of `btlang regions`' located error, 1-based; None when it has none."""
    err = io.StringIO()
    if main(["regions", str(path)], io.StringIO(), err) == 0:
        return None
    first = err.getvalue().splitlines()[0]
    m = re.match(rf"{re.escape(str(path))}:(\d+):(\d+): [a-z ]+: (.*)$", first)
    assert m, first
    return int(m.group(1)), int(m.group(2)), m.group(3)


@pytest.mark.asyncio
async def test_diagnostics_equal_the_command_line_s_located_errors(client: LanguageClient) -> None:
    compared = 0
    for path in SHIPPED + [p for p in BAD if p.suffix in (".bt", ".yaml")]:
        try:
            path.read_text()
        except UnicodeDecodeError:
            continue  # not text: the editor never sends it
        diagnostics = await _open(client, path)
        expected = _cli_error(path)
        if expected is None:
            assert diagnostics == [], (path.name, diagnostics)
            continue
        line, column, message = expected
        assert len(diagnostics) == 1, (path.name, diagnostics)
        d = diagnostics[0]
        assert (d.range.start.line + 1, d.range.start.character + 1) == (line, column), (path.name, d, expected)
        assert d.message.splitlines()[0] == message, (path.name, d.message, message)
        compared += 1
    assert compared >= 40


@pytest.mark.asyncio
async def test_hover_definition_references_symbols_and_completion(client: LanguageClient) -> None:
    path = ROOT / "specs" / "robot_door.bt"
    assert await _open(client, path) == []
    uri = path.as_uri()
    lines = path.read_text().splitlines()
    use = next(k for k, line in enumerate(lines) if "success past_door" in line)
    at = t.Position(line=use, character=lines[use].index("success past_door") + len("success ") + 2)
    hover = await client.text_document_hover_async(t.HoverParams(text_document=t.TextDocumentIdentifier(uri=uri), position=at))
    assert hover is not None and "region" in hover.contents.value and "px >= 0" in hover.contents.value
    found = await client.text_document_definition_async(t.DefinitionParams(text_document=t.TextDocumentIdentifier(uri=uri), position=at))
    declared = next(k for k, line in enumerate(lines) if line.startswith("region past_door"))
    assert found.range.start.line == declared and lines[declared][found.range.start.character:].startswith("past_door")
    refs = await client.text_document_references_async(t.ReferenceParams(
        text_document=t.TextDocumentIdentifier(uri=uri), position=at, context=t.ReferenceContext(include_declaration=True)))
    written = sum(len(re.findall(r"\bpast_door\b", line.split("#")[0])) for line in lines)
    assert len(refs) == written >= 3
    # A leaf: its operating region.
    leaf = next(k for k, line in enumerate(lines) if "action to_goal(" in line)
    hover = await client.text_document_hover_async(t.HoverParams(
        text_document=t.TextDocumentIdentifier(uri=uri), position=t.Position(line=leaf, character=lines[leaf].index("to_goal") + 1)))
    assert hover is not None and "operating region" in hover.contents.value
    symbols = await client.text_document_document_symbol_async(t.DocumentSymbolParams(text_document=t.TextDocumentIdentifier(uri=uri)))
    names = {s.name for s in symbols}
    assert {"px", "O", "past_door", "to_door_law", "fallback0"} <= names

    def leaves(s: t.DocumentSymbol) -> list[str]:
        return [s.name] if not s.children else [n for c in s.children for n in leaves(c)]

    tree = next(s for s in symbols if s.name == "fallback0")
    assert leaves(tree) == ["at_goal", "past_door", "to_door", "to_goal"]
    items = await client.text_document_completion_async(t.CompletionParams(text_document=t.TextDocumentIdentifier(uri=uri),
                                                                           position=t.Position(line=use, character=0)))
    labels = {i.label for i in items.items}
    assert {"past_door", "to_goal_law", "px", "sat", "fallback", "success"} <= labels


@pytest.mark.asyncio
async def test_a_change_is_diagnosed_and_fixed_again(client: LanguageClient) -> None:
    path = ROOT / "specs" / "cart_wall.bt"
    text = path.read_text()
    assert await _open(client, path) == []
    uri = path.as_uri()
    broken = text.replace("action pushing(push)", "action pushing(pusj)")
    client.text_document_did_change(t.DidChangeTextDocumentParams(
        text_document=t.VersionedTextDocumentIdentifier(uri=uri, version=2),
        content_changes=[t.TextDocumentContentChangeWholeDocument(text=broken)]))
    await client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    (d,) = client.diagnostics[uri]
    assert "pusj" in d.message and "push" in d.message  # did you mean
    client.text_document_did_change(t.DidChangeTextDocumentParams(
        text_document=t.VersionedTextDocumentIdentifier(uri=uri, version=3),
        content_changes=[t.TextDocumentContentChangeWholeDocument(text=text)]))
    await client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    assert list(client.diagnostics[uri]) == []


@pytest.mark.asyncio
async def test_the_server_survives_mutated_specs(client: LanguageClient) -> None:
    rng = random.Random(7)
    sources = [p.read_text() for p in SHIPPED]
    for k in range(60):
        text = rng.choice(sources)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(text))
            text = text[:i] + rng.choice(["", "(", ")", "{", "}", "#", "\n", "'", '"', "and", "0", "x"]) + text[i + 1:]
        await _open(client, ROOT / "specs" / f"mutant{k}.bt", text)
    # Still answering.
    assert await _open(client, ROOT / "specs" / "cart_wall.bt") == []


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[sys.executable, "-m", "btlang", "lsp"]))
async def checking_client(lsp_client: LanguageClient):  # type: ignore[no-untyped-def]
    await lsp_client.initialize_session(t.InitializeParams(capabilities=t.ClientCapabilities(),
                                                           initialization_options={"checkOnSave": True}))
    yield
    await lsp_client.shutdown_session()


@pytest.mark.asyncio
async def test_check_on_save_shows_the_verdicts_at_what_they_name(checking_client: LanguageClient,
                                                                  tmp_path: Path) -> None:
    # The cart ticked every 0.5 s: its sampled safety is refuted (docs/benchmarks/sampled.md).
    path = tmp_path / "late.bt"
    path.write_text((ROOT / "specs" / "cart_wall.bt").read_text().replace("period 0.1", "period 0.5"))
    assert await _open(checking_client, path) == []
    checking_client.text_document_did_save(t.DidSaveTextDocumentParams(
        text_document=t.TextDocumentIdentifier(uri=path.as_uri())))
    import asyncio

    for _ in range(4):  # the analysis again, then the check's verdicts (a minute at most)
        await asyncio.wait_for(checking_client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS), 60)
        verdicts = [d for d in checking_client.diagnostics[path.as_uri()] if d.source == "btlang check"]
        if verdicts:
            break
    assert any(d.severity == t.DiagnosticSeverity.Error and d.message.startswith("refuted: B₀ invariant")
               for d in verdicts), verdicts
