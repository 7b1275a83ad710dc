"""A BehaviorTree.CPP v4 XML file as a btlang spec skeleton (``btlang import tree.xml``).

The structure and the names come from the XML; the regions, controllers and the system from a
sidecar YAML file (``--regions``), or are left as ``TODO`` for the user, which ``btlang check``
then reports at their line. Only what btlang's semantics has is translated: ReactiveSequence and
ReactiveFallback (memoryless), leaves, and SubTree references (inlined). Every node with memory
or timing — Sequence, Fallback (they remember the running child), SequenceWithMemory, Parallel,
RecoveryNode, PipelineSequence, RoundRobin, RateController, decorators, blackboard and clock nodes
(Script, SetBlackboard, Sleep, Nav2's history conditions), pre/post-conditions (``_skipIf``, …)
and SubTree port remapping — is refused with a located error that says why; it is never
mistranslated. The one blackboard construct read is btlang's own switching-bit latch
(``btlang export --latch tree``), and only when it is exactly that (:mod:`btlang.interop.btcpp_latch`).
Text from the XML reaches the written spec's comments only printable.

Parsing is :mod:`btlang.interop.btcpp_parse`'s.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from btlang.errors import Location, SpecSyntaxError, SpecValidationError
from btlang.interop.btcpp_latch import latched_leaf, ports_read_their_own_entries, read_latch
from btlang.interop.btcpp_parse import MAX_DEPTH, MAX_XML_BYTES, Element, location, parse_xml, printable

MAX_NODES = 20_000
IGNORED = ("_uid", "_fullpath")   # what BT.CPP writes into a saved tree for Groot2, and ignores reading one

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
    "WhileDoElse": "its status is the chosen branch's, so a failing branch does not fall through to the other "
                   "as a fallback would: btlang's sequence and fallback cannot express it",
    "AsyncSequence": "it remembers the running child and yields between children; btlang's sequence is "
                     "memoryless: write ReactiveSequence if that is what you mean",
    "AsyncFallback": "it remembers the running child and yields between children; btlang's fallback is "
                     "memoryless: write ReactiveFallback if that is what you mean",
    "TryCatch": "it runs its catch branch after a failure and remembers doing so",
    **{f"Switch{n}": "it picks a branch by a blackboard variable's value, not by the state" for n in range(2, 7)},
}
# Nodes with a blackboard, a clock or a history: what they do is not a function of the state.
WHY.update({
    "Sleep": "it waits a time: a clock btlang's semantics does not have",
    "Script": "it writes the blackboard: memory btlang does not have",
    "ScriptCondition": "it reads the blackboard's scripted variables, not the state",
    "SetBlackboard": "it writes the blackboard: memory btlang does not have",
    "UnsetBlackboard": "it writes the blackboard: memory btlang does not have",
    "WasEntryUpdated": "it remembers whether a blackboard entry changed since the last tick",
    "SubTreePlus": "a v3 SubTree with port remapping: remapping has no meaning in btlang (leaves read the state)",
    "GoalUpdated": "it remembers the previous goal (Nav2): a history, not a function of the state",
    "GlobalUpdatedGoal": "it remembers the previous goal (Nav2): a history, not a function of the state",
    "TimeExpired": "it measures time since it started (Nav2): a clock btlang's semantics does not have",
    "DistanceTraveled": "it measures distance since it started (Nav2): a history, not a function of the state",
    "IsStuck": "it judges progress over a window of past states (Nav2): a history",
})
# BT.CPP v4's pre- and post-conditions: scripts over the blackboard run before or after a node.
PRE_POST = ("_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure", "_onHalted", "_post")
DECORATOR_WHY = ("a decorator changes its child's status or timing; a btlang leaf's status is fixed by its "
                 "regions (write the condition into the leaf's regions instead)")
DECORATORS = {"Inverter", "RetryUntilSuccessful", "KeepRunningUntilFailure", "Repeat", "Timeout", "Delay",
              "ForceSuccess", "ForceFailure", "RunOnce", "Precondition", "SkipUnlessUpdated", "WaitValueUpdate",
              "LoopInt", "LoopBool", "LoopDouble", "LoopString", "DistanceController", "SpeedController",
              "GoalUpdater", "SingleTrigger", "PathLongerOnApproach", "GoalUpdatedController"}
MODEL_KINDS = {"Action": "action", "Condition": "condition", "Control": "control", "Decorator": "decorator",
               "SubTree": "subtree"}


def _identifier(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_]", "_", text)[:64] or "node"
    return name if not name[0].isdigit() else f"n_{name}"[:64]


@dataclass
class Imported:
    """The spec skeleton as data (YAML-ready) and the leaves that still need regions."""

    data: dict[str, Any]
    todo: list[str]
    cut: list[str] = field(default_factory=list)  # with --partial: what was left out, located, and why
    part: Element | None = None  # with --partial: the XML element the tree translates
    ports: list[str] = field(default_factory=list)  # leaves' port attributes, which btlang does not wire


class _Importer:
    def __init__(self, root: Element, file: str, text: str, sidecar: dict[str, Any], main_tree: str | None = None):
        self.file, self.lines = file, text.splitlines()
        self.sidecar = sidecar
        self.leaf_specs: dict[str, Any] = sidecar.get("leaves") or {}  # checked by _leaf_specs
        self.trees: dict[str, Element] = {}
        self.kinds: dict[str, str] = {}
        self.names: set[str] = set()
        self.next_suffix: dict[str, int] = {}
        self.todo: list[str] = []
        self.latch_initial: dict[str, str] = {}   # leaves whose memory bit the tree latches: their start values
        self.latched: dict[str, str] = {}   # those not met yet in the tree
        self.kind_of_id: dict[str, tuple[str, str]] = {}   # node ID -> (first instance, its kind)
        self.latch_regions: dict[str, tuple[str, Any]] = {}   # per latched node type: its first instance's success
        self.node_ids: set[str] = set(_node_ids(root))   # every node type the file names, in any tree or model
        self.ports: list[str] = []
        self.entries: dict[tuple[str, tuple[tuple[str, str], ...]], tuple[str, Any]] = {}  # (ID, ports) -> entry
        self.count = 0
        if root.tag != "root":
            raise self._error(root, f"the document element is <{root.tag}>; a BT.CPP file starts with <root>")
        fmt = root.attrs.get("BTCPP_format")
        if fmt is not None and fmt != "4":
            raise self._error(root, f"BTCPP_format=\"{fmt}\": only version 4 files are read")
        for child in root.children:
            if child.tag == "BehaviorTree":
                if "ID" not in child.attrs and len(root.children) > 1:
                    raise self._error(child, "a <BehaviorTree> without an ID, in a file with other elements: BT.CPP "
                                             "refuses it", "give it ID=\"MainTree\"")
                tree_id = child.attrs.get("ID", "MainTree")
                self.trees[tree_id] = child
            elif child.tag == "TreeNodesModel":
                for model in child.children:
                    if model.tag in MODEL_KINDS and "ID" in model.attrs:
                        node_kind = MODEL_KINDS[model.tag]
                        if self.kinds.setdefault(model.attrs["ID"], node_kind) != node_kind:
                            raise self._error(model, f"the TreeNodesModel declares {model.attrs['ID']} twice, as "
                                                     f"{self.kinds[model.attrs['ID']]} and as {node_kind}",
                                              "keep one entry")
            elif child.tag == "include":
                raise self._error(child, "<include> is not followed: import each file, or put the trees in one file")
        if not self.trees:
            raise self._error(root, "no <BehaviorTree> in the file")
        named = main_tree or root.attrs.get("main_tree_to_execute")
        if len(self.trees) > 1 and not named:
            # BT.CPP builds such a file only when the program names the tree to run.
            raise self._error(root, f"the file has {len(self.trees)} trees ({', '.join(list(self.trees)[:5])}) and no "
                                    "main_tree_to_execute: which one runs is not in the file",
                              "pass --tree ID, or add main_tree_to_execute=\"ID\" to <root>")
        main = named or next(iter(self.trees))
        if main not in self.trees:
            given = f"--tree {main}" if main_tree else f"main_tree_to_execute=\"{main}\""
            raise self._error(root, f"{given} names no BehaviorTree in the file (it has "
                                    f"{', '.join(list(self.trees)[:5])})")
        self.main_id, self.main = main, self.trees[main]

    def _error(self, e: Element, message: str, hint: str | None = None) -> SpecValidationError:
        return SpecValidationError(message, location(self.file, self.lines, e.line, e.col), hint)

    def _name(self, e: Element, base: str) -> str:
        name = _identifier(e.attrs.get("name") or base)
        unique, k = name, self.next_suffix.get(name, 2)
        while unique in self.names:  # linear in the duplicates: each name remembers its next suffix
            unique, k = f"{name}_{k}", k + 1
        self.next_suffix[name] = k
        self.names.add(unique)
        return unique

    def convert(self, e: Element, path: tuple[str, ...] = ()) -> dict[str, Any]:
        conditions = [a for a in e.attrs if a in PRE_POST]
        if conditions:
            raise self._error(e, f"<{e.tag}> has the pre/post-condition {conditions[0]}=\"{printable(e.attrs[conditions[0]])}\", "
                                 "which BT.CPP runs as a script over its blackboard: btlang has no blackboard, so it "
                                 "would import a tree that does something else", "remove it, or write the condition "
                                 "into the leaves' regions (a condition leaf before it)")
        self.count += 1
        if self.count > MAX_NODES:
            raise self._error(e, f"more than {MAX_NODES} nodes")
        if len(path) > MAX_DEPTH:
            raise self._error(e, f"the tree is nested more than {MAX_DEPTH} deep")
        tag = e.tag
        kind_hint: str | None
        if tag in ("Action", "Condition", "Control", "Decorator", "SubTree") and "ID" in e.attrs:
            kind_hint, tag = MODEL_KINDS[tag], e.attrs["ID"]
            modelled = self.kinds.get(tag)
            if tag != "SubTree" and modelled is not None and modelled != kind_hint:
                # BT.CPP takes a node's kind from its registration (the model), never from the tag.
                raise self._error(e, f"<{e.tag} ID=\"{tag}\"> but the TreeNodesModel makes {tag} "
                                     f"{'an' if modelled == 'action' else 'a'} {modelled}: "
                                     "BT.CPP would run it as the model says", f"write <{tag}/> or make the two agree")
        else:
            kind_hint = self.kinds.get(tag)
        if kind_hint == "subtree" or e.tag == "SubTree":
            tree_id = e.attrs.get("ID", "")
            if tree_id not in self.trees:
                raise self._error(e, f"SubTree ID=\"{tree_id}\" names no BehaviorTree in the file")
            if tree_id in path:
                raise self._error(e, f"SubTree {tree_id} includes itself: " + " → ".join(path + (tree_id,)))
            # _fullpath and _uid are what BT.CPP itself writes into a saved tree for Groot2; reading
            # a file, it ignores them.
            remapped = [a for a in e.attrs if a not in ("ID", "name", "_autoremap", "_fullpath", "_uid")]
            if remapped:
                raise self._error(e, f"SubTree {tree_id} remaps the port {remapped[0]}: remapping wires blackboard "
                                     "entries, which btlang's leaves do not read (they read the state)",
                                  "drop the remapping, or import the subtree's file on its own")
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
        return self._leaf(e, tag, kind_hint, path)

    def _same_class_same_entry(self, e: Element, node_id: str, ports: dict[str, str], entry: str) -> None:
        """BT.CPP runs one registered class per node ID: instances of it with the same ports behave
        alike, so the sidecar may not give them different regions; and an instance named like another
        node type would take that type's sidecar entry."""
        instance = e.attrs.get("name")
        clash = sorted({instance, _identifier(instance)} & (self.node_ids - {node_id})) if instance is not None else []
        if clash:
            raise self._error(e, f"<{node_id} name=\"{printable(instance)}\"> is named like the node type "
                                 f"{printable(clash[0])}: the sidecar's entry for that name would describe another "
                                 "class", "rename the instance")
        key = (node_id, tuple(sorted((k, v) for k, v in ports.items() if k not in IGNORED)))
        seen = self.entries.setdefault(key, (entry, self.leaf_specs.get(entry)))
        if seen[1] is not self.leaf_specs.get(entry):
            raise self._error(e, f"<{node_id}> appears as {seen[0]} and as {entry}, with the same ports but different "
                                 "sidecar entries: BT.CPP runs the same class for both", "give both one entry, under "
                                 f"{node_id}")

    def _leaf(self, e: Element, node_id: str, kind_hint: str | None, path: tuple[str, ...] = ()) -> dict[str, Any]:
        name = self._name(e, node_id)
        entry = name if name in self.leaf_specs else node_id
        given = self.leaf_specs.get(entry) or {}
        declared = given.get("kind") or ("action" if "controller" in given else None)
        if kind_hint is None and declared is None:
            # BT.CPP learns a leaf's kind from its registered C++ class; the file alone does not
            # say it, and a condition read as an action would run a controller and return RUNNING.
            raise self._error(e, f"<{node_id}> has no <TreeNodesModel> entry, so whether it is a Condition or an "
                                 "Action is not in the file", f"add <Condition ID=\"{node_id}\"/> or <Action "
                                 f"ID=\"{node_id}\"/> to the TreeNodesModel, or give it `kind: condition` (or a "
                                 "controller) under leaves: in the sidecar")
        if kind_hint is not None and declared is not None and declared != kind_hint:
            raise self._error(e, f"<{node_id}> is a{'n' if kind_hint == 'action' else ''} {kind_hint} in the "
                                 f"TreeNodesModel but the sidecar makes it a{'n' if declared == 'action' else ''} "
                                 f"{declared}", "make the two agree")
        kind = kind_hint or declared
        first = self.kind_of_id.setdefault(node_id, (name, kind))
        if first[1] != kind:   # BT.CPP registers one class per ID: it is a condition or an action, not both
            raise self._error(e, f"<{node_id}> is {'an' if kind == 'action' else 'a'} {kind} here but "
                                 f"{'an' if first[1] == 'action' else 'a'} {first[1]} as {first[0]}: BT.CPP "
                                 "registers one class per node ID", "make the two agree")
        out: dict[str, Any] = {kind: name}
        ports = {k: v for k, v in e.attrs.items() if k not in ("name", "ID")}
        self._same_class_same_entry(e, node_id, ports, entry)
        ports_read_their_own_entries(self, e, node_id, ports)
        if kind == "action":
            out["controller"] = given.get("controller", f"TODO_{name}_controller")
        out["success"] = given.get("success", "TODO")
        if kind == "action" and given.get("failure") is not None:
            out["failure"] = given["failure"]
        notes = [f"ports: {', '.join(f'{k}={v}' for k, v in ports.items())}"] if ports else []
        if ports:
            self.ports.append(f"{name}: {notes[0]}")
        initial = latched_leaf(self, e, name, node_id, given, path)
        if initial is not None:
            notes.append(f"switching success, initial {initial}: the tree latches its bit")
        if "success" not in given:
            self.todo.append(name + (f" ({'; '.join(notes)})" if notes else ""))
        return out


def _read_limited(p: Path) -> str:
    """The text of a regular file of at most MAX_XML_BYTES, checked before reading it whole (a 50 MB
    file, /dev/zero or a FIFO never gets read)."""
    where = Location(str(p), None, None, None)
    try:
        if not p.is_file():
            raise SpecSyntaxError(f"{p}: {'not a regular file' if p.exists() else 'no such file'}", where)
        if p.stat().st_size > MAX_XML_BYTES:
            raise SpecSyntaxError(f"the file is larger than {MAX_XML_BYTES // 1000} kB", Location(str(p), 1, 1, ""))
        with p.open("rb") as fh:
            data = fh.read(MAX_XML_BYTES + 1)
        return data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise SpecSyntaxError(f"cannot read {p} ({err})", where) from None


def import_btcpp(path: str | Path, sidecar_path: str | Path | None = None, partial: bool = False,
                 main_tree: str | None = None) -> Imported:
    """Read a BT.CPP v4 file (and the sidecar with the system, regions and controllers); ``main_tree``
    names the tree to import when the file does not (main_tree_to_execute), or overrides it. With
    ``partial``, a tree with nodes btlang cannot translate gives its largest part that it can
    (:func:`btlang.interop.btcpp_partial.largest_translatable`), and ``cut`` says what was left out."""
    p = Path(path)
    text = _read_limited(p)
    sidecar: dict[str, Any] = {}
    if sidecar_path is not None:
        from btlang.lang.loader import parse_yaml, validate_data

        sp_ = Path(sidecar_path)
        try:
            loaded, smap = parse_yaml(_read_limited(sp_), str(sp_))
        except (OSError, UnicodeDecodeError) as err:
            raise SpecSyntaxError(f"cannot read {sp_} ({err})", Location(str(sp_), None, None, None)) from None
        if not isinstance(loaded, dict):
            raise SpecValidationError("the sidecar must be a mapping (system, regions, controllers, leaves, "
                                      "guarantees)", Location(str(sp_), 1, 1, ""))
        for key in ("system", "regions", "controllers", "guarantees"):
            if loaded.get(key) is not None and not isinstance(loaded[key], dict):
                raise SpecValidationError(f"the sidecar's {key} must be a mapping, as in a spec",
                                          Location(str(sp_), None, None, None))
        _leaf_specs(loaded.get("leaves"), str(sp_))
        if loaded.get("system") is not None:   # the spec's own validation, located in the sidecar
            validate_data({"btlang": 1, **{k: loaded[k] for k in ("system", "regions", "controllers", "guarantees")
                                           if loaded.get(k) is not None},
                           "tree": {"condition": "sidecar", "success": "true"}}, smap)
        sidecar = loaded
    importer = _Importer(parse_xml(text, str(p)), str(p), text, sidecar, main_tree)
    body = importer.main.children
    if len(body) != 1:
        raise importer._error(importer.main, "a BehaviorTree must have exactly one child")
    cut: list[str] = []
    part = body[0]
    latch = read_latch(importer, part)
    if latch is not None and partial:
        raise importer._error(part, "--partial on a tree btlang exported with its latch: such a file imports whole "
                                    "or not at all", "import it without --partial")
    if latch is not None:
        part, importer.latched = latch
        importer.latch_initial = dict(importer.latched)
    if partial:
        from btlang.interop.btcpp_partial import largest_translatable

        tree, cut, part = largest_translatable(importer, part, (importer.main_id,))
    else:
        tree = importer.convert(part, (importer.main_id,))
    if importer.latched:   # a latch for a leaf the tree does not have (or that --partial cut)
        leaf = next(iter(importer.latched))
        raise importer._error(body[0], f"the tree latches a memory bit for {leaf}, which is not a leaf of the "
                                       "imported tree", "export the spec again")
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
    return Imported(data, importer.todo, cut, part, importer.ports)


def _node_ids(root: Element) -> list[str]:
    """The node types a file names: its elements' tags, the IDs of the explicit notation and the model's."""
    out, stack = [], [root]
    while stack:
        e = stack.pop()
        out.append(e.attrs["ID"] if "ID" in e.attrs and e.tag != "BehaviorTree" else e.tag)
        stack += e.children
    return out


def _controllers_used(node: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for kind in ("sequence", "fallback"):
        for child in node.get(kind, []):
            out += [c for c in _controllers_used(child) if c not in out]
    if "controller" in node and node["controller"] not in out:
        out.append(node["controller"])
    return out


def _leaf_specs(leaves: Any, file: str) -> dict[str, dict[str, Any]]:
    """The sidecar's ``leaves``: a mapping from leaf names to mappings of success, failure and
    controller (each a string)."""
    if leaves is None:
        return {}
    where = Location(file, None, None, None)
    if not isinstance(leaves, dict):
        raise SpecValidationError("the sidecar's leaves must be a mapping of leaf names to {success, failure, "
                                  "controller}", where)
    for name, spec in leaves.items():
        if not isinstance(spec, dict):
            raise SpecValidationError(f"the sidecar's leaf {printable(name)} must be a mapping, e.g. "
                                      "{success: 'x > 0', controller: go}", where)
        for key, value in spec.items():
            region = key in ("success", "failure") and isinstance(value, str | int | float | dict)
            kind = key == "kind" and value in ("action", "condition")
            if not (region or kind or (key == "controller" and isinstance(value, str))):
                raise SpecValidationError(f"the sidecar's leaf {printable(name)}: {printable(key)} must be success or "
                                          "failure (a region, as in a spec), controller (a name) or kind (action "
                                          "or condition)", where)
        if spec.get("kind") == "condition" and "controller" in spec:
            raise SpecValidationError(f"the sidecar's leaf {printable(name)} is a condition with a controller: "
                                      "conditions do not act", where)
    return leaves


def to_yaml(imported: Imported, source: str) -> str:
    header = [f"# imported by btlang from {printable(source, 400)}"]
    if imported.cut:
        header.append("# PARTIAL: only the largest part btlang translates exactly; left out (line:column, why):")
        header += [f"#   {printable(c, 400)}" for c in imported.cut]
    if imported.todo:
        header.append("# TODO: give these leaves their regions and controllers (btlang check reports each TODO):")
        header += [f"#   {printable(t, 400)}" for t in imported.todo]
    if imported.ports:
        header.append("# PORTS on the file's leaves (btlang's leaves read the state itself): check that the regions "
                      "agree with what they wire")
        header += [f"#   {printable(t, 400)}" for t in imported.ports]
    body = yaml.safe_dump(imported.data, sort_keys=False, allow_unicode=True, width=100)
    return "\n".join(header) + "\n" + body
