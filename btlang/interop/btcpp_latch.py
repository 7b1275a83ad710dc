"""Reading back the memory-bit latch that ``btlang export --latch tree`` writes into a tree.

Such a file's tree is a ReactiveSequence ``btlang_tick`` whose children latch each switching
leaf's bit (RunOnce, Fallback, Script and ScriptCondition nodes) and whose last child is the tree.
Those nodes are blackboard scripts, which the importer otherwise refuses; here they are accepted
only when they are exactly the latch btlang writes (compared node by node with
:func:`btlang.interop.btcpp_xml.latch_lines`), so that what they do is btlang's switching rule and
the imported leaf's switching region says it. Anything else under ``btlang_tick`` is refused at the
first node that differs.
"""

from __future__ import annotations

import re
from typing import Any

from btlang.interop.btcpp_parse import parse_xml, printable
from btlang.interop.btcpp_xml import bit_key, latch_conditions, latch_lines

LATCH_ROOT = "btlang_tick"
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _initial(start: Any, leaf: str) -> str:
    """The start value a ``<leaf>_start`` RunOnce sets (the comparison then checks all of it)."""
    body = start.children[0] if len(start.children) == 1 else None
    if body is not None and body.tag == "Script":
        return "outer" if body.attrs.get("code") == f"{bit_key(leaf)} := true" else "inner"
    return "auto" if body is not None and body.tag == "Fallback" else "inner"


def _self_wired_port(key: str, value: str) -> bool:
    """A port wired to the entry of its own name (``y="{y}"``); never a special attribute (``_skipIf``,
    ``_while``, ...: BT.CPP reads those as scripts) or the node's name."""
    return value == "{" + key + "}" and not key.startswith("_") and key not in ("name", "ID")


def _first_difference(got: Any, want: Any, conditions: set[str]) -> Any | None:
    """The first element of ``got`` that is not as in ``want`` (None if the two agree). A latch
    condition may carry its ports wired to the entries of their own names, as ``--ports`` writes."""
    if got.tag != want.tag:
        return got
    attrs = dict(got.attrs)
    if got.tag in conditions:
        attrs = {k: v for k, v in attrs.items() if not _self_wired_port(k, v)}
    if attrs != want.attrs or len(got.children) != len(want.children):
        return got
    for g, w in zip(got.children, want.children):
        differs = _first_difference(g, w, conditions)
        if differs is not None:
            return differs
    return None


def read_latch(importer: Any, root: Any) -> tuple[Any, dict[str, str]] | None:
    """For btlang's tick wrapper, the tree it runs and, per latched leaf, its bit's start value
    (``inner``, ``outer`` or ``auto``); None for any other root. A wrapper that is not btlang's latch
    exactly raises the importer's located error at the node that differs."""
    if root.tag != "ReactiveSequence" or root.attrs.get("name") != LATCH_ROOT:
        return None
    hint = "export the spec again, or let the host latch the bits (the export's default)"
    if root.attrs != {"name": LATCH_ROOT}:
        extra = next(k for k in root.attrs if k != "name")
        raise importer._error(root, f"<ReactiveSequence name=\"{LATCH_ROOT}\"> carries {extra}: btlang's latch has "
                                    "only its name (a pre- or post-condition there would change every tick)", hint)
    latched = []
    for child in root.children[:-1]:
        name = child.attrs.get("name", "")
        if child.tag == "RunOnce" and name.endswith("_start"):
            leaf = name[: -len("_start")]
            if not _IDENTIFIER.fullmatch(leaf):
                raise importer._error(child, f"<RunOnce name=\"{name[:80]}\"> is not a latch btlang writes: "
                                             "its leaf name is not an identifier", hint)
            latched.append((leaf, _initial(child, leaf)))
    if not latched:
        raise importer._error(root, f"<ReactiveSequence name=\"{LATCH_ROOT}\"> latches no memory bit: btlang writes "
                                    "it only around a tree with switching leaves", hint)
    expected = parse_xml("<latch>" + "".join(latch_lines(latched, 0)) + "</latch>", "<btlang latch>").children
    conditions = {node for leaf, _ in latched for node in latch_conditions(leaf)}
    why = (f"it is under {LATCH_ROOT}, where btlang's export latches memory bits, but it is not that latch: "
           "a script over the blackboard btlang does not translate")
    for got, want in zip(root.children[:-1], expected):
        differs = _first_difference(got, want, conditions)
        if differs is not None:
            raise importer._error(differs, f"<{differs.tag}> is not translated: {why}", hint)
    if len(root.children) != len(expected) + 1:
        at = root.children[len(expected)] if len(root.children) > len(expected) + 1 else root
        raise importer._error(at, f"<{at.tag}> is not translated: {why}", hint)
    return root.children[-1], dict(latched)


def ports_read_their_own_entries(importer: Any, e: Any, node_id: str, ports: dict[str, str]) -> None:
    """A port named like one of the sidecar's states or inputs (or the memory bit) must be wired to
    the entry of that name: wired elsewhere, BT.CPP's node reads another value than the leaf's regions."""
    system = importer.sidecar.get("system") or {}
    own = {str(n): "{" + str(n) + "}" for key in ("states", "inputs")
           for n in (system.get(key) if isinstance(system.get(key), dict) else {})}
    own["memory"] = "{" + f"{node_id}_bit" + "}"
    for port, value in ports.items():
        if port in own and value != own[port]:
            raise importer._error(e, f"<{node_id}> wires its port {printable(port)} to {printable(value)}: BT.CPP's "
                                     f"node would read that where the imported leaf reads {own[port][1:-1]}",
                                  f"write {port}=\"{own[port]}\", or leave the port out (its default is that entry)")


def latched_leaf(importer: Any, e: Any, name: str, node_id: str, given: dict[str, Any],
                 path: tuple[str, ...]) -> str | None:
    """The start value of the leaf's bit if the tree latches it (None if not); refuses what the latch
    and this leaf cannot both mean."""
    if not importer.latch_initial:
        return None
    conditions = {c for leaf in importer.latch_initial for c in latch_conditions(leaf)}
    if name in conditions or node_id in conditions:
        raise importer._error(e, f"<{node_id}> is named like a condition the tree's latch reads", "rename the leaf")
    success = given.get("success")
    switching = success.get("switching") if isinstance(success, dict) else None
    if node_id not in importer.latch_initial:
        if switching is not None:
            raise importer._error(e, f"the tree latches memory bits, but not {node_id}'s, whose sidecar region "
                                     "switches: its bit would never be set in BT.CPP", "export the spec again")
        return None
    if len(path) > 1:   # the latch writes the root blackboard; a SubTree has a blackboard of its own
        raise importer._error(e, f"<{node_id}> is inside SubTree {path[-1]}, whose blackboard does not hold the bit "
                                 "the tree latches", "export the spec again")
    importer.latched.pop(node_id, None)
    initial = importer.latch_initial[node_id]
    first = importer.latch_regions.setdefault(node_id, (name, success))
    if first[1] != success:   # one latch, one bit per node type: every instance must switch the same way
        raise importer._error(e, f"<{node_id}> appears as {first[0]} and as {name} with different success regions, "
                                 f"but the tree latches one bit for {node_id}", "give both instances one region")
    if "success" in given and (not isinstance(switching, dict) or switching.get("initial", "inner") != initial):
        raise importer._error(e, f"the tree latches {node_id}'s memory bit starting {initial}, but the sidecar "
                                 "does not give it a switching success with that initial value: BT.CPP and the "
                                 "imported spec would switch differently",
                              f"success: {{switching: {{inner: ..., outer: ..., initial: {initial}}}}}")
    return initial
