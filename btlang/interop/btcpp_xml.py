"""A btlang tree as a BehaviorTree.CPP v4 XML file (``btlang export SPEC --to btcpp``).

btlang's memoryless ``sequence``/``fallback`` are BT.CPP's ReactiveSequence/ReactiveFallback (they
restart from child 0 on every tick and halt the others when one runs). Each leaf becomes a node
type of its own, in BT.CPP's compact form ``<name name="name"/>``, because its status comes from its
own regions. The ``TreeNodesModel`` that Groot2 needs declares, for each leaf, an input port per
state it reads, an output port per input it writes (actions), and, for a switching success
region, the input port of its memory bit; the regions and the controller are in its
``MetadataFields``. The tree's nodes carry no port attributes: the runtime adapters
(:mod:`btlang.interop.runtime.btcpp`) read the state from btlang, and BT.CPP checks every attribute
against the registered ports.

A switching success region's memory bit is a blackboard entry ``{<leaf>_bit}``: latched before
each tick exactly as btlang does (set in S', cleared outside S'', kept otherwise), so the leaf's
condition is S'' when it is set and S' otherwise.
"""

from __future__ import annotations

from typing import Any
from xml.sax.saxutils import quoteattr

import sympy as sp

from btlang.errors import BtlangError
from btlang.lang.spec import Spec, SwitchingRegion, TreeNode

TREE_ID = "btlang"
# Node IDs BT.CPP v4 registers itself; a leaf of the same name could not be registered.
BTCPP_BUILTINS = frozenset({
    "Sequence", "ReactiveSequence", "SequenceWithMemory", "Fallback", "ReactiveFallback", "Parallel",
    "ParallelAll", "IfThenElse", "WhileDoElse", "Switch2", "Switch3", "Switch4", "Switch5", "Switch6",
    "Inverter", "RetryUntilSuccessful", "KeepRunningUntilFailure", "Repeat", "Timeout", "Delay",
    "ForceSuccess", "ForceFailure", "RunOnce", "Precondition", "SubTree", "AlwaysSuccess", "AlwaysFailure",
    "SetBlackboard", "Sleep", "ScriptCondition", "Script", "UnsetBlackboard", "WasEntryUpdated",
    "SkipUnlessUpdated", "WaitValueUpdate", "LoopInt", "LoopBool", "LoopDouble", "LoopString", "EntryUpdated",
    "AsyncSequence", "AsyncFallback", "TryCatch",
    # the model's element names and the file's own elements: a node of that ID is not a node
    "Action", "Condition", "Control", "Decorator", "root", "BehaviorTree", "TreeNodesModel", "include"})


def bit_key(leaf: TreeNode) -> str:
    """The blackboard entry that carries a switching leaf's memory bit."""
    return f"{leaf.name}_bit"


def _text(e: object) -> str:
    return sp.sstr(e) if e is not None else "false"


def _reads(spec: Spec, leaf: TreeNode) -> list[str]:
    """The states the leaf's regions and controller depend on, in declaration order."""
    free: set[sp.Symbol] = set()
    for region in (leaf.success, leaf.failure):
        if isinstance(region, SwitchingRegion):
            free |= region.inner.predicate.free_symbols | region.outer.predicate.free_symbols
        elif region is not None:
            free |= region.predicate.free_symbols
    ctrl = spec.controllers.get(leaf.controller) if leaf.controller else None
    for out in getattr(ctrl, "outputs", {}).values():
        free |= out.free_symbols
    for expr in getattr(ctrl, "inputs", ()):   # an mlp's input features, already sympy
        free |= getattr(expr, "free_symbols", set())
    return [name for name, st in spec.states.items() if st.symbol in free]


def _region_text(spec: Spec, region: Any) -> str:
    """A region as the spec wrote it: its name and text when it is named, else the predicate."""
    if region.name is not None and region.name in spec.document.regions:
        return f"{region.name}: {spec.document.regions[region.name]}"
    return _text(region.predicate)


def _metadata(spec: Spec, leaf: TreeNode) -> dict[str, str]:
    out: dict[str, str] = {}
    success = leaf.success
    if isinstance(success, SwitchingRegion):
        out["success"] = (f"switching, inner {_region_text(spec, success.inner)}; outer "
                          f"{_region_text(spec, success.outer)}; memory bit {{{bit_key(leaf)}}}")
    elif success is not None:
        out["success"] = _region_text(spec, success)
    if leaf.kind == "action" and leaf.failure is not None and leaf.failure.predicate is not sp.false:
        out["failure"] = f"{_region_text(spec, leaf.failure)} (outside success)"
    if leaf.controller:
        written = spec.document.controllers.get(leaf.controller)
        if isinstance(written, str):
            out["controller"] = f"{leaf.controller}: {written}"
        elif written is not None and getattr(written, "mlp", None):
            out["controller"] = f"{leaf.controller}: mlp {getattr(written, 'mlp')}"
        elif written is not None and getattr(written, "onnx", None):
            out["controller"] = f"{leaf.controller}: onnx {getattr(written, 'onnx')}"
        else:
            ctrl = spec.controllers[leaf.controller]
            outputs = getattr(ctrl, "outputs", {})
            out["controller"] = leaf.controller + ": " + "; ".join(f"{k} = {_text(v)}" for k, v in outputs.items())
    return out


def to_btcpp_xml(spec: Spec) -> str:
    """The spec's tree as a BT.CPP v4 document with a Groot2 TreeNodesModel."""
    taken = [leaf.name for leaf in spec.leaves if leaf.name in BTCPP_BUILTINS]
    if taken:
        raise BtlangError(f"leaf {taken[0]} has the name of a BehaviorTree.CPP built-in node: rename it to export")
    source = spec.source.source_map.file.replace("--", "- -")   # "--" may not appear in an XML comment
    lines = [f'<root BTCPP_format="4" main_tree_to_execute="{TREE_ID}">',
             f'  <!-- generated by btlang from {source}: regions and controllers are in the',
             "       TreeNodesModel's MetadataFields; sequence/fallback are memoryless (Reactive*) -->"]
    if spec.period is not None:
        # BT.CPP has no field for the tick rate: the loop that runs the tree sets it. The
        # guarantees are about this one.
        lines.append(f"  <!-- btlang period: {spec.period!r} s (tick the tree every {spec.period:g} s, holding "
                     "each output until the next tick: the loop btlang check proves safe) -->")
    lines.append(f'  <BehaviorTree ID="{TREE_ID}">')

    def emit(node: TreeNode, depth: int) -> None:
        pad = "  " * depth
        if node.is_leaf:
            lines.append(f"{pad}<{node.name} name={quoteattr(node.name)}/>")
            return
        tag = "ReactiveSequence" if node.kind == "sequence" else "ReactiveFallback"
        lines.append(f"{pad}<{tag} name={quoteattr(node.name)}>")
        for child in node.children:
            emit(child, depth + 1)
        lines.append(f"{pad}</{tag}>")

    emit(spec.root, 2)
    lines += ["  </BehaviorTree>", "  <TreeNodesModel>"]
    for leaf in spec.leaves:
        kind = "Condition" if leaf.kind == "condition" else "Action"
        lines.append(f"    <{kind} ID={quoteattr(leaf.name)}>")
        for state in _reads(spec, leaf):
            lines.append(f'      <input_port name={quoteattr(state)} type="double">state {state}</input_port>')
        if isinstance(leaf.success, SwitchingRegion):
            lines.append(f'      <input_port name="memory" type="bool" default="{{{bit_key(leaf)}}}">memory bit of the '
                         "switching success region, latched before each tick</input_port>")
        if leaf.kind == "action":
            for name in spec.inputs:
                lines.append(f'      <output_port name={quoteattr(name)} type="double">input {name}</output_port>')
        meta = " ".join(f"{k}={quoteattr(v)}" for k, v in _metadata(spec, leaf).items())
        lines.append(f"      <MetadataFields><Metadata {meta}/></MetadataFields>")
        lines.append(f"    </{kind}>")
    lines += ["  </TreeNodesModel>", "</root>", ""]
    return "\n".join(lines)
