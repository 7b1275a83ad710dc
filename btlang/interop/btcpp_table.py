"""The page of BehaviorTree.CPP 4.x's built-in nodes and special attributes, each with what ``btlang import``
does with it. Treatments are read from the importer's own tables (``REACTIVE``, ``WHY``, ``DECORATORS``,
``MODEL_KINDS``, ``PRE_POST``) in the order its ``convert`` reads them, so a change to them changes the page."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from btlang.interop.btcpp_import import DECORATOR_WHY, DECORATORS, MODEL_KINDS, PRE_POST, REACTIVE, WHY

COMMAND = "python -m btlang.interop.btcpp_table --write docs/btcpp_nodes.md"

# The IDs BT.CPP's factory registers itself (BehaviorTreeFactory's constructor in src/bt_factory.cpp at 4.8.2,
# the release behaviortreepy wraps, and the three in RELEASE), with their manifest's kind and what each does.
_NODES = """
Sequence                Control    ticks its children in order; the next tick resumes at the running one
AsyncSequence           Control    a Sequence that returns RUNNING after each child that succeeds
SequenceWithMemory      Control    a Sequence that also resumes at a child that failed
SequenceStar            Control    the 3.x name of SequenceWithMemory
Fallback                Control    tries its children in order; the next tick resumes at the running one
AsyncFallback           Control    a Fallback that returns RUNNING after each child that fails
ReactiveSequence        Control    ticks its children from the first on every tick; halts those after one that runs
ReactiveFallback        Control    tries its children from the first on every tick; halts those after one that runs
Parallel                Control    ticks its unfinished children on every tick; succeeds or fails by their counts
ParallelAll             Control    ticks its unfinished children until all finish; fails past max_failures failures
IfThenElse              Control    ticks the first child, then the second or third, keeping that branch while it runs
WhileDoElse             Control    ticks the first child on every tick, then the second or third, halting the other
TryCatch                Control    ticks its children but the last as a Sequence; when one fails, ticks the last
Switch2,Switch3,Switch4,Switch5,Switch6 Control ticks the child whose case_N equals the variable port, else the last
ManualSelector          Control    lets a person pick the child to tick, in a terminal
Inverter                Decorator  swaps its child's SUCCESS and FAILURE
RetryUntilSuccessful    Decorator  ticks a failing child again, up to num_attempts times
KeepRunningUntilFailure Decorator  returns RUNNING while its child succeeds
Repeat                  Decorator  ticks a succeeding child again, num_cycles times
Timeout                 Decorator  halts its child and returns FAILURE once msec have passed
Delay                   Decorator  starts ticking its child after delay_msec
RunOnce                 Decorator  ticks its child to the end once, then skips it (or repeats its status)
ForceSuccess            Decorator  returns SUCCESS when its child finishes
ForceFailure            Decorator  returns FAILURE when its child finishes
Precondition            Decorator  ticks its child if the if script is true, else returns its else status
LoopInt,LoopBool,LoopDouble,LoopString Decorator ticks its child once per value it pops from a queue port
SkipUnlessUpdated       Decorator  ticks its child only when a blackboard entry changed, else returns SKIPPED
WaitValueUpdate         Decorator  returns RUNNING until a blackboard entry changes, then ticks its child
AlwaysSuccess           Action     returns SUCCESS
AlwaysFailure           Action     returns FAILURE
Script                  Action     runs a script over the blackboard and returns SUCCESS
ScriptCondition         Condition  returns SUCCESS when a script over the blackboard is true
SetBlackboard           Action     writes a value into a blackboard entry
UnsetBlackboard         Action     removes a blackboard entry
Sleep                   Action     returns RUNNING for msec, then SUCCESS
WasEntryUpdated         Action     returns SUCCESS when a blackboard entry changed since the last tick
SubTree                 SubTree    runs the BehaviorTree its ID names, on a blackboard of its own
"""
# Not every 4.x build registers these, so the installed BT.CPP may not list them.
RELEASE = {"TryCatch": "from 4.9", "SequenceStar": "if USE_V3_COMPATIBLE_NAMES", "ManualSelector": "to 4.1.0, ncurses"}
# The importer's reasons that are in its messages, not its tables (each row's test finds them there).
UNKNOWN_CONTROL_WHY = "a control node btlang does not know; only ReactiveSequence and ReactiveFallback are memoryless"
PRE_POST_WHY = "btlang has no blackboard, so it would import a tree that does something else"
REMAP_WHY = "remapping wires blackboard entries, which btlang's leaves do not read (they read the state)"
NO_ID_WHY = "a <BehaviorTree> without an ID, in a file with other elements: BT.CPP refuses it"
INCLUDE_WHY = "<include> is not followed: import each file, or put the trees in one file"
LISTED = ("listed in the written spec's comments (next to the leaf's TODO, and under PORTS); a port named like a "
          "state, an input or memory must read the entry of its own name, else it is refused")
PRE_POST_BTCPP = {"_skipIf": "returns SKIPPED, not ticking the node, if a script is true",
                  "_successIf": "returns SUCCESS, not ticking the node, if a script is true",
                  "_failureIf": "returns FAILURE, not ticking the node, if a script is true",
                  "_while": "ticks the node while a script is true; else skips it, or halts it if it runs",
                  "_onSuccess": "runs a script when it succeeds", "_onFailure": "runs a script when it fails",
                  "_onHalted": "runs a script when it is halted", "_post": "runs a script when it ends"}
# Attribute | element | what BT.CPP 4.8.2's XMLParser does with it | the importer's verdict | its detail (or the
# name of a reason above); MODEL_KINDS and PRE_POST stand for the rows made from the importer's tables of that name.
_ATTRS = """
`BTCPP_format="4"` | <root> | the format; a file without it is read as 4, with a warning | read | a file without it too
`BTCPP_format`, another value | <root> | not read: the file is read as 4 | refused | only version 4 files are read
`main_tree_to_execute` | <root> | the tree createTree builds | read | the tree imported
no `main_tree_to_execute`, one tree | <root> | builds the only tree | read | the tree imported
no `main_tree_to_execute`, several trees | <root> | refuses the file, unless the program names the tree | refused | no main_tree_to_execute: which one runs is not in the file
`main_tree_to_execute` naming no tree | <root> | refuses the file | refused | names no BehaviorTree in the file
`<include path="…"/>` | <root> | reads another file's trees (ros_pkg: a ROS package's) | refused | INCLUDE_WHY
`ID` | <BehaviorTree> | the tree's name | read | the tree's name
no `ID`, other elements in the file | <BehaviorTree> | refuses the file (the file's only element gets BehaviorTree_N) | refused | NO_ID_WHY
MODEL_KINDS
`ID` of an entry | <TreeNodesModel> | a node's ports, for Groot2 (a SubTree's: defaults) | read | a leaf's kind
`name` | any node | the instance name (logs, Groot2) | read | the node's name, made an identifier and unique
`_autoremap` | <SubTree> | shares the parent's blackboard entries of the same name | ignored | btlang has no blackboard
`port="{entry}"`, `"{=}"`, `"constant"` | <SubTree> | remaps the subtree's port, or sets it | refused | REMAP_WHY
`_fullpath`, `_uid` | <SubTree> | written into logs and Groot2's copy of a tree; not read | ignored | as BT.CPP does
`_fullpath`, `_uid` | other nodes | written into logs and Groot2's copy of a tree; not read | ignored | LISTED
`port="value"`, `"{entry}"` | a leaf | the port's value, or the entry it reads or writes | read | LISTED
PRE_POST
"""
_ESCAPE = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", "|": "\\|", "_": "\\_", "*": "\\*"})


@dataclass(frozen=True)
class Row:
    """A line of a table: ``detail`` of a refused row is the importer's reason, which its message contains."""
    name: str  # a node ID; an attribute as markdown
    where: str  # a node's BT.CPP kind; the element an attribute is on
    btcpp: str
    verdict: str  # translated, inlined, read, ignored or refused
    detail: str


def node_treatment(node_id: str, kind: str) -> tuple[str, str]:
    """(verdict, detail) for a node of this ID and BT.CPP kind, with children to match it."""
    if MODEL_KINDS.get(node_id) == "subtree":
        return "inlined", "the BehaviorTree its ID names takes its place"
    if node_id in REACTIVE:
        return "translated", f"to a memoryless {REACTIVE[node_id]}"
    if node_id in WHY or node_id in DECORATORS:
        return "refused", WHY.get(node_id, DECORATOR_WHY)
    if kind in ("Control", "Decorator"):
        return "refused", UNKNOWN_CONTROL_WHY
    if node_id in ("AlwaysSuccess", "AlwaysFailure"):
        return "translated", f"to a condition whose success region is {str(node_id == 'AlwaysSuccess').lower()}"
    return "translated", f"to a leaf ({MODEL_KINDS[kind]}), its regions from the sidecar"


def node_rows() -> list[Row]:
    """One row per BT.CPP built-in node."""
    lines = [line.split(None, 2) for line in _NODES.strip().splitlines()]
    return [Row(i, kind, does + (f" ({RELEASE[i]})" if i in RELEASE else ""), *node_treatment(i, kind))
            for ids, kind, does in lines for i in ids.split(",")]


def _explicit(tag: str, kind: str) -> Row:  # the ID of the explicit notation: <Action ID="Go"/> for <Go/>
    if kind == "subtree":
        return Row("`ID`", f"<{tag}>", "the BehaviorTree it runs", *node_treatment(tag, tag))
    leaf = f"; the tag gives a leaf its kind ({kind})" if kind in ("action", "condition") else ""
    return Row("`ID`", f"<{tag}>", "the node's ID; its kind is the ID's, not the tag's", "read", f"as <ID>{leaf}")


def attribute_rows() -> list[Row]:
    """One row per attribute BT.CPP gives a meaning to, and per case of it the importer tells apart."""
    rows: list[Row] = []
    for line in _ATTRS.strip().splitlines():
        if line == "MODEL_KINDS":
            rows += [_explicit(tag, kind) for tag, kind in MODEL_KINDS.items()]
        elif line == "PRE_POST":
            rows += [Row(f"`{a}`", "any node", PRE_POST_BTCPP[a], "refused", PRE_POST_WHY) for a in PRE_POST]
        else:
            *cells, detail = line.split(" | ")
            rows.append(Row(*cells, globals().get(detail, detail)))
    return rows


def _table(head: tuple[str, ...], rows: list[Row]) -> list[str]:
    """The rows as a markdown table: the last column is the treatment; a two-column table leaves out the middle."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        treatment = (" " if r.detail.startswith(("to ", "as ")) else ": ") + r.detail  # translated to …; refused: …
        cells = [r.name if "`" in r.name else f"`{r.name}`", f"`{r.where}`" if r.where[:1] == "<" else r.where,
                 r.btcpp.translate(_ESCAPE), f"**{r.verdict}**{treatment.translate(_ESCAPE)}"]
        lines.append("| " + " | ".join(cells[:len(head) - 1] + cells[-1:]) + " |")
    return lines


def render() -> str:
    """The page, as markdown."""
    nodes = node_rows()
    others = [Row(n, "", "", *node_treatment(n, "")) for n in sorted((set(WHY) | DECORATORS) - {r.name for r in nodes})]
    refused = sum(r.verdict == "refused" for r in nodes)
    return "\n".join([
        f"*Generated by `{COMMAND}` from btlang's importer: edit the importer, not this page.*", "",
        "# BehaviorTree.CPP nodes and attributes in `btlang import`", "",
        f"What `btlang import FILE.xml` does with each of the {len(nodes)} nodes BehaviorTree.CPP 4.x registers itself "
        f"({len(nodes) - refused} translated or inlined, {refused} refused) and each attribute it gives a meaning to. "
        "A refusal is a located error with the reason shown (see [Interop](interop.md)). One exception: the "
        "switching-bit latch that `btlang export --latch tree` writes under the root `btlang_tick` (RunOnce, Script, "
        "ScriptCondition, Fallback, Sequence) is read back when it is exactly btlang's, and refused otherwise.", "",
        "## Built-in nodes", "",
        *_table(("Node ID", "Kind", "What BT.CPP does", "btlang import"), nodes), "", "## Attributes", "",
        *_table(("Attribute", "On", "What BT.CPP does", "btlang import"), attribute_rows()), "",
        "## Other nodes refused by name", "", "Not BT.CPP built-ins (Nav2's, BT.CPP 3.x's), but the importer knows "
        "them:", "", *_table(("Node ID", "btlang import"), others)]) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the page, or write it with ``--write PATH`` by a rename, never through a symlink (else exit status 1)."""
    parser = argparse.ArgumentParser(prog="python -m btlang.interop.btcpp_table", description=__doc__)
    parser.add_argument("--write", type=Path, metavar="PATH", help="write the page there (else print it)")
    path, page = parser.parse_args(argv).write, render()
    if path is None:
        sys.stdout.write(page)
        return 0
    if path.is_symlink():
        raise SystemExit(f"error: {path} is a symlink: not written through")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:  # mkstemp's file is private: give it the page's mode
            os.fchmod(fh.fileno(), path.stat().st_mode & 0o777 if path.exists() else 0o644)
            fh.write(page)
        os.replace(tmp, path)
    except OSError as err:
        os.unlink(tmp)
        raise SystemExit(f"error: cannot write {path} ({err})") from None
    return 0


if __name__ == "__main__":
    sys.exit(main())
