"""A BehaviorTree.CPP v4 XML file as a btlang spec skeleton (``btlang import tree.xml``).

The structure and the names come from the XML; the regions, controllers and the system from a
sidecar YAML file (``--regions``), or are left as ``TODO`` for the user, which ``btlang check``
then reports at their line. Only what btlang's semantics has is translated: ReactiveSequence and
ReactiveFallback (memoryless), leaves, and SubTree references (inlined). Every node with memory
or timing — Sequence, Fallback (they remember the running child), SequenceWithMemory, Parallel,
RecoveryNode, PipelineSequence, RoundRobin, RateController, decorators — is refused with a located
error that says why; it is never mistranslated.

Parsing is expat with no DTD (so no entity expansion), a size limit and a nesting limit.
"""

from __future__ import annotations

import re
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from btlang.errors import Location, SpecSyntaxError, SpecValidationError

MAX_XML_BYTES = 1_000_000
MAX_DEPTH = 200
MAX_NODES = 20_000

REACTIVE = {"ReactiveSequence": "sequence", "ReactiveFallback": "fallback"}
WHY = {
    "Sequence": "BT.CPP's Sequence remembers the running child and does not re-tick the children before it; "
                "btlang's sequence is memoryless: write ReactiveSequence if that is what you mean",
    "Fallback": "BT.CPP's Fallback remembers the running child; btlang's fallback is memoryless: write "
                "ReactiveFallback if that is what you mean",
    "SequenceWithMemory": "it remembers its progress across ticks; btlang's composites are memoryless",
    "SequenceStar": "it remembers its progress across ticks; btlang's composites are memoryless",
    "Parallel": "it ticks several children at once; one leaf drives the plant in btlang",
    "ParallelAll": "it ticks several children at once; one leaf drives the plant in btlang",
    "RecoveryNode": "it retries a child a number of times: a counter btlang's semantics does not have",
    "PipelineSequence": "it keeps earlier children running (Nav2's pipeline): memory btlang does not have",
    "RoundRobin": "it remembers which child ran last",
    "RateController": "it ticks its child at its own rate: timing btlang's semantics does not have",
    "IfThenElse": "its branch choice has memory while a branch runs",
    "WhileDoElse": "its branch choice has memory while a branch runs",
}
DECORATOR_WHY = ("a decorator changes its child's status or timing; a btlang leaf's status is fixed by its "
                 "regions (write the condition into the leaf's regions instead)")
DECORATORS = {"Inverter", "RetryUntilSuccessful", "KeepRunningUntilFailure", "Repeat", "Timeout", "Delay",
              "ForceSuccess", "ForceFailure", "RunOnce", "Precondition", "SkipUnlessUpdated", "WaitValueUpdate",
              "LoopInt", "LoopBool", "LoopDouble", "LoopString", "DistanceController", "SpeedController",
              "GoalUpdater", "SingleTrigger", "PathLongerOnApproach", "GoalUpdatedController"}
MODEL_KINDS = {"Action": "action", "Condition": "condition", "Control": "control", "Decorator": "decorator",
               "SubTree": "subtree"}


@dataclass
class Element:
    tag: str
    attrs: dict[str, str]
    line: int
    col: int
    children: list["Element"] = field(default_factory=list)


def _location(file: str, lines: list[str], line: int, col: int) -> Location:
    text = lines[line - 1] if 0 < line <= len(lines) else ""
    return Location(file, line, col, text)


def parse_xml(text: str, file: str) -> Element:
    """A light element tree with 1-based line:column positions; located errors on bad XML."""
    lines = text.splitlines()
    if len(text.encode("utf-8", "replace")) > MAX_XML_BYTES:
        raise SpecSyntaxError(f"the XML file is larger than {MAX_XML_BYTES // 1000} kB", Location(file, 1, 1, ""))
    parser = xml.parsers.expat.ParserCreate()
    stack: list[Element] = []
    root: list[Element] = []

    def doctype(*_: Any) -> None:
        raise SpecSyntaxError("DOCTYPE declarations (and so entities) are not read", _location(
            file, lines, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1))

    def start(tag: str, attrs: dict[str, str]) -> None:
        e = Element(tag, attrs, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        if len(stack) >= MAX_DEPTH:
            raise SpecSyntaxError(f"the XML is nested more than {MAX_DEPTH} deep",
                                  _location(file, lines, e.line, e.col))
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
                              _location(file, lines, err.lineno, err.offset + 1)) from None
    assert root
    return root[0]


def _identifier(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_]", "_", text)[:64] or "node"
    return name if not name[0].isdigit() else f"n_{name}"[:64]


@dataclass
class Imported:
    """The spec skeleton as data (YAML-ready) and the leaves that still need regions."""

    data: dict[str, Any]
    todo: list[str]


class _Importer:
    def __init__(self, root: Element, file: str, text: str, sidecar: dict[str, Any]):
        self.file, self.lines = file, text.splitlines()
        self.sidecar = sidecar
        self.leaf_specs: dict[str, Any] = sidecar.get("leaves", {}) or {}
        self.trees: dict[str, Element] = {}
        self.kinds: dict[str, str] = {}
        self.names: set[str] = set()
        self.todo: list[str] = []
        self.count = 0
        if root.tag != "root":
            raise self._error(root, f"the document element is <{root.tag}>; a BT.CPP file starts with <root>")
        fmt = root.attrs.get("BTCPP_format")
        if fmt is not None and fmt != "4":
            raise self._error(root, f"BTCPP_format=\"{fmt}\": only version 4 files are read")
        for child in root.children:
            if child.tag == "BehaviorTree":
                tree_id = child.attrs.get("ID", "MainTree")
                self.trees[tree_id] = child
            elif child.tag == "TreeNodesModel":
                for model in child.children:
                    if model.tag in MODEL_KINDS and "ID" in model.attrs:
                        self.kinds[model.attrs["ID"]] = MODEL_KINDS[model.tag]
            elif child.tag == "include":
                raise self._error(child, "<include> is not followed: import each file, or put the trees in one file")
        if not self.trees:
            raise self._error(root, "no <BehaviorTree> in the file")
        main = root.attrs.get("main_tree_to_execute") or next(iter(self.trees))
        if main not in self.trees:
            raise self._error(root, f"main_tree_to_execute=\"{main}\" names no BehaviorTree in the file")
        self.main_id, self.main = main, self.trees[main]

    def _error(self, e: Element, message: str, hint: str | None = None) -> SpecValidationError:
        return SpecValidationError(message, _location(self.file, self.lines, e.line, e.col), hint)

    def _name(self, e: Element, base: str) -> str:
        name = _identifier(e.attrs.get("name") or base)
        unique, k = name, 2
        while unique in self.names:
            unique, k = f"{name}_{k}", k + 1
        self.names.add(unique)
        return unique

    def convert(self, e: Element, path: tuple[str, ...] = ()) -> dict[str, Any]:
        self.count += 1
        if self.count > MAX_NODES:
            raise self._error(e, f"more than {MAX_NODES} nodes")
        if len(path) > MAX_DEPTH:
            raise self._error(e, f"the tree is nested more than {MAX_DEPTH} deep")
        tag = e.tag
        kind_hint: str | None
        if tag in ("Action", "Condition", "Control", "Decorator", "SubTree") and "ID" in e.attrs:
            kind_hint, tag = MODEL_KINDS[tag], e.attrs["ID"]
        else:
            kind_hint = self.kinds.get(tag)
        if kind_hint == "subtree" or e.tag == "SubTree":
            tree_id = e.attrs.get("ID", "")
            if tree_id not in self.trees:
                raise self._error(e, f"SubTree ID=\"{tree_id}\" names no BehaviorTree in the file")
            if tree_id in path:
                raise self._error(e, f"SubTree {tree_id} includes itself: " + " → ".join(path + (tree_id,)))
            body = self.trees[tree_id].children
            if len(body) != 1:
                raise self._error(self.trees[tree_id], f"BehaviorTree {tree_id} must have exactly one child")
            return self.convert(body[0], path + (tree_id,))
        if tag in REACTIVE:
            if not e.children:
                raise self._error(e, f"<{tag}> has no children")
            kind = REACTIVE[tag]
            return {kind: [self.convert(c, path) for c in e.children], "name": self._name(e, kind)}
        if tag in WHY:
            raise self._error(e, f"<{tag}> is not translated: {WHY[tag]}")
        if tag in DECORATORS or kind_hint == "decorator":
            raise self._error(e, f"<{tag}> is not translated: {DECORATOR_WHY}")
        if e.children or kind_hint == "control":
            raise self._error(e, f"<{tag}> is a control node btlang does not know; only ReactiveSequence and "
                                 "ReactiveFallback are memoryless composites")
        if tag in ("AlwaysSuccess", "AlwaysFailure"):
            name = self._name(e, tag)
            return {"condition": name, "success": "true" if tag == "AlwaysSuccess" else "false"}
        return self._leaf(e, tag, kind_hint)

    def _leaf(self, e: Element, node_id: str, kind_hint: str | None) -> dict[str, Any]:
        name = self._name(e, node_id)
        given = self.leaf_specs.get(name) or self.leaf_specs.get(node_id) or {}
        kind = "condition" if kind_hint == "condition" else "action"
        out: dict[str, Any] = {kind: name}
        ports = {k: v for k, v in e.attrs.items() if k not in ("name", "ID")}
        if kind == "action":
            out["controller"] = given.get("controller", f"TODO_{name}_controller")
        out["success"] = given.get("success", "TODO")
        if kind == "action" and given.get("failure") is not None:
            out["failure"] = given["failure"]
        if "success" not in given:
            self.todo.append(name + (f" (ports: {', '.join(f'{k}={v}' for k, v in ports.items())})" if ports else ""))
        return out


def import_btcpp(path: str | Path, sidecar_path: str | Path | None = None) -> Imported:
    """Read a BT.CPP v4 file (and the sidecar with the system, regions and controllers)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise SpecSyntaxError(f"cannot read {p} ({err})", Location(str(p), None, None, None)) from None
    sidecar: dict[str, Any] = {}
    if sidecar_path is not None:
        from btlang.lang.loader import parse_yaml

        sp_ = Path(sidecar_path)
        try:
            loaded, _ = parse_yaml(sp_.read_text(encoding="utf-8"), str(sp_))
        except (OSError, UnicodeDecodeError) as err:
            raise SpecSyntaxError(f"cannot read {sp_} ({err})", Location(str(sp_), None, None, None)) from None
        if not isinstance(loaded, dict):
            raise SpecValidationError("the sidecar must be a mapping (system, regions, controllers, leaves, "
                                      "guarantees)", Location(str(sp_), 1, 1, ""))
        sidecar = loaded
    importer = _Importer(parse_xml(text, str(p)), str(p), text, sidecar)
    body = importer.main.children
    if len(body) != 1:
        raise importer._error(importer.main, "a BehaviorTree must have exactly one child")
    tree = importer.convert(body[0], (importer.main_id,))
    data: dict[str, Any] = {"btlang": 1}
    data["system"] = sidecar.get("system") or {
        "states": {"x": {"bounds": [-1, 1]}}, "inputs": {"u": {"bounds": [-1, 1]}}, "dynamics": {"x": "TODO"}}
    if sidecar.get("regions"):
        data["regions"] = sidecar["regions"]
    controllers = dict(sidecar.get("controllers") or {})
    for name in _controllers_used(tree):
        controllers.setdefault(name, "TODO")
    if controllers:
        data["controllers"] = controllers
    data["tree"] = tree
    if sidecar.get("guarantees"):
        data["guarantees"] = sidecar["guarantees"]
    return Imported(data, importer.todo)


def _controllers_used(node: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for kind in ("sequence", "fallback"):
        for child in node.get(kind, []):
            out += [c for c in _controllers_used(child) if c not in out]
    if "controller" in node and node["controller"] not in out:
        out.append(node["controller"])
    return out


def to_yaml(imported: Imported, source: str) -> str:
    header = [f"# imported by btlang from {source}"]
    if imported.todo:
        header.append("# TODO: give these leaves their regions and controllers (btlang check reports each TODO):")
        header += [f"#   {t}" for t in imported.todo]
    body = yaml.safe_dump(imported.data, sort_keys=False, allow_unicode=True, width=100)
    return "\n".join(header) + "\n" + body
