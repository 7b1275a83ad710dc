"""A btlang tree as a BehaviorTree.CPP v4 XML file (``btlang export SPEC --to btcpp``).

btlang's memoryless ``sequence``/``fallback`` are BT.CPP's ReactiveSequence/ReactiveFallback (they
restart from child 0 on every tick and halt the others when one runs). Each leaf becomes a node
type of its own, in BT.CPP's compact form ``<name name="name"/>``, because its status comes from its
own regions. The ``TreeNodesModel`` that Groot2 needs declares, for each leaf, an input port per
state it reads, an output port per input it writes (actions), and, for a switching success
region, the input port of its memory bit; the regions and the controller are in its
``MetadataFields``. Every port's default is the blackboard entry of its own name (``{y}``,
``{u}``), so a C++ node that declares its ports as the model does (``InputPort<double>("y",
"{y}", "state y")``) reads the state from the blackboard with ``getInput("y")`` and no attribute.
With ``ports=True`` the tree's nodes also carry the wiring as attributes (``y="{y}"``); BT.CPP
checks every attribute against the ports the node was registered with, so that file loads only in
a host that declares them (behaviortreepy's simple registration declares none).

A switching success region's memory bit is a blackboard entry ``{<leaf>_bit}``, latched before
each tick exactly as btlang does (set in S', cleared outside S'', kept otherwise), so the leaf's
condition is S'' when it is set and S' otherwise. With ``latch="host"`` the loop that ticks the
tree latches it (the file's header says how); with ``latch="tree"`` the tree latches it itself:
a ReactiveSequence ``btlang_tick`` first sets each bit's start value once (RunOnce), then, per
bit, a Fallback of two condition nodes ``<leaf>_inner`` and ``<leaf>_outer`` (the regions S' and
S'') and Scripts writes the new value to ``{<leaf>_next}``, one Script commits all of them (so
every latch reads the bits of the previous tick, as btlang's does), and the tree runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal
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


def bit_key(leaf: TreeNode | str) -> str:
    """The blackboard entry that carries a switching leaf's memory bit."""
    return f"{_name(leaf)}_bit"


def _name(leaf: TreeNode | str) -> str:
    return leaf if isinstance(leaf, str) else leaf.name


def next_key(leaf: TreeNode | str) -> str:
    """The blackboard entry a tree-latched bit's new value goes to before all bits commit."""
    return f"{_name(leaf)}_next"


def latch_conditions(leaf: TreeNode | str) -> tuple[str, str]:
    """The condition nodes a tree-latched bit reads: the switching region's inner and outer sets."""
    return f"{_name(leaf)}_inner", f"{_name(leaf)}_outer"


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
    return _states_in(spec, free)


def _states_in(spec: Spec, free: set[Any]) -> list[str]:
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


def _switching(spec: Spec) -> list[TreeNode]:
    return [leaf for leaf in spec.leaves if isinstance(leaf.success, SwitchingRegion)]


def latch_lines(latched: list[tuple[str, str]], depth: int, wiring: Callable[[str], str] = lambda _: "") -> list[str]:
    """The nodes that latch every switching bit inside the tree (``latch="tree"``), for the
    leaves ``latched`` as (name, initial value); ``wiring`` gives a latch condition's port
    attributes. The importer reads a file's latch back by comparing it with these lines."""
    pad = "  " * depth
    lines = []
    for name, initial in latched:
        bit, new = bit_key(name), next_key(name)
        inner, outer = (f"{node}{wiring(node)}" for node in latch_conditions(name))
        if initial == "auto":   # the bit starts set where the state starts in the outer set
            start = [f"{pad}  <Fallback>", f"{pad}    <Sequence><{outer}/><Script code=\"{bit} := true\"/></Sequence>",
                     f"{pad}    <Script code=\"{bit} := false\"/>", f"{pad}  </Fallback>"]
        else:
            start = [f"{pad}  <Script code=\"{bit} := {'true' if initial == 'outer' else 'false'}\"/>"]
        lines += [f'{pad}<RunOnce name="{name}_start" then_skip="true">', *start, f"{pad}</RunOnce>",
                  f'{pad}<Fallback name="{name}_latch">',
                  f'{pad}  <Sequence><{inner}/><Script code="{new} := true"/></Sequence>',
                  f'{pad}  <Sequence><ScriptCondition code="{bit}"/><{outer}/><Script code="{new} := true"/></Sequence>',
                  f'{pad}  <Script code="{new} := false"/>',
                  f"{pad}</Fallback>"]
    commit = "; ".join(f"{bit_key(name)} := {next_key(name)}" for name, _ in latched)
    lines.append(f'{pad}<Script name="btlang_commit" code="{commit}"/>')
    return lines


def _port_lines(spec: Spec, leaf: TreeNode) -> list[tuple[str, str, str, str]]:
    """A leaf's ports: (direction, name, type, blackboard entry), in the model's order."""
    ports = [("input_port", state, "double", state) for state in _reads(spec, leaf)]
    if isinstance(leaf.success, SwitchingRegion):
        ports.append(("input_port", "memory", "bool", bit_key(leaf)))
    if leaf.kind == "action":
        ports += [("output_port", name, "double", name) for name in spec.inputs]
    return ports


def _port_text(kind: str, name: str) -> str:
    if name == "memory":
        return "memory bit of the switching success region, latched before each tick"
    return f"{'state' if kind == 'input_port' else 'input'} {name}"


def _comment(text: str, pad: str = "  ") -> str:
    """An XML comment; "--" may not appear inside one (a file name could hold it)."""
    return f"{pad}<!-- {text.replace('--', '- -')} -->"


def _header(spec: Spec, latch: str) -> list[str]:
    lines = [_comment(f"generated by btlang from {spec.source.source_map.file}: regions and controllers are in the "
                      "TreeNodesModel's MetadataFields; sequence/fallback are memoryless (Reactive*); every port "
                      "reads or writes the blackboard entry of its own name")]
    if spec.period is not None:
        # BT.CPP has no field for the tick rate: the loop that runs the tree sets it. The
        # guarantees are about this one.
        lines.append(_comment(f"btlang period: {spec.period!r} s (tick the tree every {spec.period:g} s, holding "
                              "each output until the next tick: the loop btlang check proves safe)"))
    for leaf in _switching(spec):
        sw = leaf.success
        assert isinstance(sw, SwitchingRegion)
        bit = bit_key(leaf)
        if latch == "tree":
            lines.append(_comment(f"{{{bit}}} is latched by the tree itself ({leaf.name}_start, {leaf.name}_latch): "
                                  f"register the conditions {' and '.join(latch_conditions(leaf))}"))
        else:
            start = {"inner": "false", "outer": "true", "auto": "true where the state starts in the outer set"}
            lines.append(_comment(f"the host latches {{{bit}}} before every tick: set it where the state is in "
                                  f"{leaf.name}'s inner set, clear it outside its outer set, keep it otherwise; it "
                                  f"starts {start[sw.initial]} (an export with the tree latching, btlang export's "
                                  "latch option, does it in the XML)"))
    return lines


def to_btcpp_xml(spec: Spec, latch: Literal["host", "tree"] = "host", ports: bool = False) -> str:
    """The spec's tree as a BT.CPP v4 document with a Groot2 TreeNodesModel; ``latch`` says who
    latches the memory bits, ``ports`` wires every node's ports as attributes (module docstring)."""
    if latch not in ("host", "tree"):
        raise BtlangError(f"latch must be host or tree, not {latch!r}")
    names = {leaf.name for leaf in spec.leaves}
    added = [n for leaf in _switching(spec) for n in latch_conditions(leaf)] if latch == "tree" else []
    taken = [leaf.name for leaf in spec.leaves if leaf.name in BTCPP_BUILTINS]
    if taken:
        raise BtlangError(f"leaf {taken[0]} has the name of a BehaviorTree.CPP built-in node: rename it to export")
    # States and inputs become port names: BT.CPP reads name and ID itself, attributes that start with
    # "_" as pre/post-conditions, and "memory" is a switching leaf's bit port.
    reserved = [n for n in (*spec.states, *spec.inputs) if n in ("name", "ID", "memory") or n.startswith("_")]
    if reserved:
        raise BtlangError(f"state or input {reserved[0]} would be a port named like what BT.CPP or the bit port "
                          "reads (name, ID, memory, or a leading _): rename it to export")
    clash = [n for n in added if n in names]
    if clash:
        raise BtlangError(f"leaf {clash[0]} has the name of a latch condition the tree needs: rename it, or export "
                          "with the host latching the bits")
    lines = [f'<root BTCPP_format="4" main_tree_to_execute="{TREE_ID}">', *_header(spec, latch),
             f'  <BehaviorTree ID="{TREE_ID}">']

    node_ports = {leaf.name: _port_lines(spec, leaf) for leaf in spec.leaves}
    for leaf in _switching(spec):
        sw = leaf.success
        assert isinstance(sw, SwitchingRegion)
        for node_id, region in zip(latch_conditions(leaf), (sw.inner, sw.outer)):
            node_ports[node_id] = [("input_port", state, "double", state)
                                   for state in _states_in(spec, region.predicate.free_symbols)]
    own = [bit_key(leaf) for leaf in _switching(spec)] + ([next_key(leaf) for leaf in _switching(spec)]
                                                          if latch == "tree" else [])
    shared = [key for key in own if key in spec.states or key in spec.inputs]
    if shared:
        raise BtlangError(f"blackboard entry {shared[0]} would be both a state or input and a memory bit's: rename "
                          "one to export")

    def wiring(node_id: str) -> str:
        if not ports:
            return ""
        return "".join(f" {name}={quoteattr('{' + key + '}')}" for _, name, _, key in node_ports[node_id])

    def emit(node: TreeNode, depth: int) -> None:
        pad = "  " * depth
        if node.is_leaf:
            lines.append(f"{pad}<{node.name} name={quoteattr(node.name)}{wiring(node.name)}/>")
            return
        tag = "ReactiveSequence" if node.kind == "sequence" else "ReactiveFallback"
        lines.append(f"{pad}<{tag} name={quoteattr(node.name)}>")
        for child in node.children:
            emit(child, depth + 1)
        lines.append(f"{pad}</{tag}>")

    if added:
        lines.append('    <ReactiveSequence name="btlang_tick">')
        lines += latch_lines([(leaf.name, leaf.success.initial) for leaf in _switching(spec)],  # type: ignore[union-attr]
                             3, wiring)
        emit(spec.root, 3)
        lines.append("    </ReactiveSequence>")
    else:
        emit(spec.root, 2)
    lines += ["  </BehaviorTree>", "  <TreeNodesModel>"]

    def model(kind: str, node_id: str, node_ports: list[tuple[str, str, str, str]], meta: dict[str, str]) -> None:
        lines.append(f"    <{kind} ID={quoteattr(node_id)}>")
        for direction, name, type_, key in node_ports:
            lines.append(f"      <{direction} name={quoteattr(name)} type=\"{type_}\" default={quoteattr('{' + key + '}')}>"
                         f"{_port_text(direction, name)}</{direction}>")
        fields = " ".join(f"{k}={quoteattr(v)}" for k, v in meta.items())
        lines.append(f"      <MetadataFields><Metadata {fields}/></MetadataFields>")
        lines.append(f"    </{kind}>")

    for leaf in spec.leaves:
        model("Condition" if leaf.kind == "condition" else "Action", leaf.name, node_ports[leaf.name],
              _metadata(spec, leaf))
    if latch == "tree":
        for leaf in _switching(spec):
            sw = leaf.success
            assert isinstance(sw, SwitchingRegion)
            for node_id, region in zip(latch_conditions(leaf), (sw.inner, sw.outer)):
                model("Condition", node_id, node_ports[node_id], {"success": _region_text(spec, region)})
    lines += ["  </TreeNodesModel>", "</root>", ""]
    return "\n".join(lines)
