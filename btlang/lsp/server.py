"""``btlang lsp``: a Language Server Protocol server over stdio for `.bt` and btlang YAML specs
(the ``lsp`` extra: pygls, lsprotocol).

* Diagnostics on open, change (debounced) and save: the located error ``btlang regions`` would
  report, computed off the editor's thread; a newer edit makes an older result stale, never shown.
* With the initialization option ``{"checkOnSave": true}``, ``btlang check`` runs on each save in a
  child process (a newer save kills it): a refuted check becomes an error at the leaf or region it
  names, an unknown one information, a pass resting on an assumption a warning.
* Hover (a name's kind and definition; a tree node's operating region, abstract and concrete),
  go to definition, find references, the tree as document symbols, completion of names, keywords
  and functions, and formatting through ``btlang fmt`` — refused with a message when the document
  has comments, which fmt does not keep.
"""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from lsprotocol import types as t
from pygls.lsp.server import LanguageServer

from btlang.lsp.analysis import Analysis, OutlineNode, Position, analyse
from btlang.version import __version__

DEBOUNCE_SECONDS = 0.25
SYMBOL_KINDS = {"state": t.SymbolKind.Variable, "input": t.SymbolKind.Variable, "param": t.SymbolKind.Constant,
                "definition": t.SymbolKind.Constant, "region": t.SymbolKind.Interface,
                "controller": t.SymbolKind.Function, "action": t.SymbolKind.Method,
                "condition": t.SymbolKind.Boolean, "sequence": t.SymbolKind.Namespace,
                "fallback": t.SymbolKind.Namespace}
COMPLETION_KINDS = {"keyword": t.CompletionItemKind.Keyword, "function": t.CompletionItemKind.Function,
                    "region": t.CompletionItemKind.Interface, "controller": t.CompletionItemKind.Function,
                    "state": t.CompletionItemKind.Variable, "input": t.CompletionItemKind.Variable,
                    "param": t.CompletionItemKind.Constant, "definition": t.CompletionItemKind.Constant,
                    "action": t.CompletionItemKind.Method, "condition": t.CompletionItemKind.Value}


def _pos(p: Position) -> t.Position:
    return t.Position(line=p.line, character=p.character)


def _range(start: Position, end: Position) -> t.Range:
    return t.Range(start=_pos(start), end=_pos(end))


def _path(uri: str) -> str:
    parsed = urlparse(uri)
    return unquote(parsed.path) if parsed.scheme == "file" else uri


class BtlangServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__("btlang", __version__, text_document_sync_kind=t.TextDocumentSyncKind.Full)
        self.analyses: dict[str, Analysis] = {}
        self.generation: dict[str, int] = {}
        self.verdicts: dict[str, list[t.Diagnostic]] = {}
        self.checks: dict[str, asyncio.subprocess.Process] = {}
        self.check_on_save = False

    async def refresh(self, uri: str, delay: float = 0.0) -> None:
        """Analyse the document's current text off the editor's thread and publish, unless a newer
        edit came in meanwhile."""
        generation = self.generation[uri] = self.generation.get(uri, 0) + 1
        if delay:
            await asyncio.sleep(delay)
            if self.generation[uri] != generation:
                return
        text = self.workspace.get_text_document(uri).source
        loop = asyncio.get_running_loop()
        try:
            analysis = await loop.run_in_executor(None, analyse, text, _path(uri))
        except Exception as err:  # noqa: BLE001 - a bug in the analysis must not take the editor down
            self.window_log_message(t.LogMessageParams(type=t.MessageType.Error, message=f"btlang: analysis failed: {err!r}"))
            return
        if self.generation[uri] != generation:
            return
        self.analyses[uri] = analysis
        self.publish(uri)

    def publish(self, uri: str) -> None:
        analysis = self.analyses.get(uri)
        problems = [] if analysis is None else [
            t.Diagnostic(range=_range(p.start, p.end), message=p.text, severity=t.DiagnosticSeverity.Error,
                         source="btlang") for p in analysis.problems]
        self.text_document_publish_diagnostics(t.PublishDiagnosticsParams(uri=uri, diagnostics=problems
                                                                          + self.verdicts.get(uri, [])))

    async def check(self, uri: str) -> None:
        """``btlang check`` on the saved file, in a child process that a newer save kills."""
        old = self.checks.pop(uri, None)
        if old is not None and old.returncode is None:
            old.kill()
        process = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "btlang", "check", "--format", "json", _path(uri),
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
        self.checks[uri] = process
        out, _ = await process.communicate()
        if self.checks.get(uri) is not process or process.returncode not in (0, 1):
            return  # superseded, killed, or the spec is invalid (the diagnostics already say so)
        self.verdicts[uri] = _verdict_diagnostics(json.loads(out), self.analyses.get(uri))
        self.publish(uri)


def _verdict_diagnostics(report: dict[str, Any], analysis: Analysis | None) -> list[t.Diagnostic]:
    out = []
    for c in report.get("checks", []):
        if c["passes"]:
            continue
        severity = (t.DiagnosticSeverity.Error if c["verdict"] == "refuted" else
                    t.DiagnosticSeverity.Warning if c["verdict"] in ("proved", "tested") else
                    t.DiagnosticSeverity.Information)
        name = c["key"].split(":", 1)[1] if ":" in c["key"] else None
        where = analysis.declarations.get(name) if analysis is not None and name else None
        start = where.start if where is not None else Position(0, 0)
        text = f"{c['verdict']}: {c['title']}" + (f" — {c['evidence']}" if c.get("evidence") else "")
        out.append(t.Diagnostic(range=_range(start, Position(start.line, start.character + (len(name or "") or 1))),
                                message=text, severity=severity, source="btlang check"))
    return out


def _symbol(node: OutlineNode) -> t.DocumentSymbol:
    whole = _range(node.start, node.end)
    name = _range(node.start, Position(node.start.line, node.start.character + len(node.name)))
    return t.DocumentSymbol(name=node.name, kind=SYMBOL_KINDS.get(node.kind, t.SymbolKind.Object), range=whole,
                            selection_range=name, detail=node.kind, children=[_symbol(c) for c in node.children])


server = BtlangServer()


@server.feature(t.INITIALIZE)
def initialize(ls: BtlangServer, params: t.InitializeParams) -> None:
    options = params.initialization_options or {}
    ls.check_on_save = bool(options.get("checkOnSave")) if isinstance(options, dict) else False


@server.feature(t.TEXT_DOCUMENT_DID_OPEN)
async def did_open(ls: BtlangServer, params: t.DidOpenTextDocumentParams) -> None:
    await ls.refresh(params.text_document.uri)


@server.feature(t.TEXT_DOCUMENT_DID_CHANGE)
async def did_change(ls: BtlangServer, params: t.DidChangeTextDocumentParams) -> None:
    await ls.refresh(params.text_document.uri, DEBOUNCE_SECONDS)


@server.feature(t.TEXT_DOCUMENT_DID_SAVE)
async def did_save(ls: BtlangServer, params: t.DidSaveTextDocumentParams) -> None:
    uri = params.text_document.uri
    await ls.refresh(uri)
    analysis = ls.analyses.get(uri)
    if ls.check_on_save and analysis is not None and not analysis.problems:
        asyncio.ensure_future(ls.check(uri))


@server.feature(t.TEXT_DOCUMENT_DID_CLOSE)
def did_close(ls: BtlangServer, params: t.DidCloseTextDocumentParams) -> None:
    uri = params.text_document.uri
    for table in (ls.analyses, ls.verdicts):
        table.pop(uri, None)
    ls.text_document_publish_diagnostics(t.PublishDiagnosticsParams(uri=uri, diagnostics=[]))


def _analysis(ls: BtlangServer, uri: str) -> Analysis:
    """The document's analysis, computed now if the debounced one has not arrived yet."""
    if uri not in ls.analyses:
        ls.analyses[uri] = analyse(ls.workspace.get_text_document(uri).source, _path(uri))
    return ls.analyses[uri]


@server.feature(t.TEXT_DOCUMENT_HOVER)
def hover(ls: BtlangServer, params: t.HoverParams) -> t.Hover | None:
    a = _analysis(ls, params.text_document.uri)
    word = a.word_at(Position(params.position.line, params.position.character))
    text = a.hover(word) if word else None
    return t.Hover(contents=t.MarkupContent(kind=t.MarkupKind.Markdown, value=text)) if text else None


@server.feature(t.TEXT_DOCUMENT_DEFINITION)
def definition(ls: BtlangServer, params: t.DefinitionParams) -> t.Location | None:
    uri = params.text_document.uri
    a = _analysis(ls, uri)
    word = a.word_at(Position(params.position.line, params.position.character))
    d = a.declarations.get(word) if word else None
    if d is None:
        return None
    return t.Location(uri=uri, range=_range(d.start, Position(d.start.line, d.start.character + len(d.name))))


@server.feature(t.TEXT_DOCUMENT_REFERENCES)
def references(ls: BtlangServer, params: t.ReferenceParams) -> list[t.Location]:
    uri = params.text_document.uri
    a = _analysis(ls, uri)
    word = a.word_at(Position(params.position.line, params.position.character))
    if word is None or word not in a.declarations:
        return []
    return [t.Location(uri=uri, range=_range(s, e)) for s, e in a.references(word)]


@server.feature(t.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
def symbols(ls: BtlangServer, params: t.DocumentSymbolParams) -> list[t.DocumentSymbol]:
    a = _analysis(ls, params.text_document.uri)
    declared = [t.DocumentSymbol(name=d.name, kind=SYMBOL_KINDS[d.kind], detail=d.kind,
                                 range=_range(d.start, Position(d.start.line, d.start.character + len(d.name))),
                                 selection_range=_range(d.start, Position(d.start.line, d.start.character + len(d.name))))
                for d in a.declarations.values() if d.kind in ("state", "input", "param", "definition", "region",
                                                               "controller")]
    return declared + [_symbol(n) for n in a.outline]


@server.feature(t.TEXT_DOCUMENT_COMPLETION, t.CompletionOptions(trigger_characters=["(", " "]))
def completion(ls: BtlangServer, params: t.CompletionParams) -> t.CompletionList:
    a = _analysis(ls, params.text_document.uri)
    items = [t.CompletionItem(label=label, kind=COMPLETION_KINDS.get(kind, t.CompletionItemKind.Text), detail=kind)
             for label, kind in a.completions()]
    return t.CompletionList(is_incomplete=False, items=items)


@server.feature(t.TEXT_DOCUMENT_FORMATTING)
def formatting(ls: BtlangServer, params: t.DocumentFormattingParams) -> list[t.TextEdit] | None:
    uri = params.text_document.uri
    text = ls.workspace.get_text_document(uri).source
    path = _path(uri)
    from btlang.errors import BtlangError
    from btlang.lang.emit import to_bt, to_yaml
    from btlang.lang.loader import detect_format, load_text

    fmt = detect_format(Path(path))
    if any(line.lstrip().startswith("#") or " #" in line for line in text.splitlines()):
        ls.window_show_message(t.ShowMessageParams(type=t.MessageType.Info, message="btlang fmt does not keep comments: "
                                                                                    "the document is left as it is"))
        return None
    try:
        loaded = load_text(text, path, fmt, Path(path))
    except BtlangError:
        return None  # the diagnostics say what is wrong
    formatted = to_bt(loaded.document) if fmt == "bt" else to_yaml(loaded.document)
    lines = text.splitlines()
    return [t.TextEdit(range=_range(Position(0, 0), Position(len(lines), 0)), new_text=formatted)]


def main() -> int:
    server.start_io()
    return 0
