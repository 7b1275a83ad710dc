"""Writers: :class:`~btlang.lang.document.Document` → YAML text or .bt text.

Expression texts are written as the user wrote them, so a round trip keeps their formatting;
both writers emit every field that differs from its default, so reading the output back gives an
equal Document.
"""

from __future__ import annotations

from typing import Any

import yaml

from btlang.lang.document import (
    Action, Condition, Document, Fallback, Guarantees, MlpController, OnnxController, OutputsController, Sequence,
    Switching, TreeNode,
)
from btlang.lang.source import YAML_RECURSION_LIMIT, recursion_limit


# --- YAML -------------------------------------------------------------------------------------
class _Dumper(yaml.SafeDumper):
    pass


def _str_representer(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"' if "\n" in value else None)


_Dumper.add_representer(str, _str_representer)


def _region_data(value: str | Switching) -> Any:
    if isinstance(value, Switching):
        return {"switching": value.switching.model_dump(exclude_defaults=True)}
    return value


def _node_data(node: TreeNode) -> dict[str, Any]:
    if isinstance(node, Sequence | Fallback):
        kind = "sequence" if isinstance(node, Sequence) else "fallback"
        out: dict[str, Any] = {kind: [_node_data(c) for c in getattr(node, kind)]}
        if node.name is not None:
            out["name"] = node.name
        return out
    if isinstance(node, Action):
        out = {"action": node.action, "controller": node.controller}
        if node.success != "false":
            out["success"] = _region_data(node.success)
        if node.failure != "false":
            out["failure"] = _region_data(node.failure)
        if node.fts is not None:
            out["fts"] = node.fts.model_dump(by_alias=True, exclude_defaults=True)
        return out
    return {"condition": node.condition, "success": _region_data(node.success)}


def document_data(doc: Document) -> dict[str, Any]:
    """The Document as plain YAML-shaped data (defaults left out)."""
    data = doc.model_dump(mode="json", exclude_defaults=True, by_alias=True)
    data["btlang"] = doc.btlang
    data["tree"] = _node_data(doc.tree)
    controllers = {}
    for name, ctrl in doc.controllers.items():
        controllers[name] = (
            ctrl if isinstance(ctrl, str) else ctrl.model_dump(mode="json", exclude_defaults=True)
        )
    if controllers:
        data["controllers"] = controllers
    order = ["btlang", "system", "regions", "controllers", "period", "tree", "guarantees"]
    return {key: data[key] for key in order if key in data}


def to_yaml(doc: Document) -> str:
    with recursion_limit(YAML_RECURSION_LIMIT):  # as deep a tree as the readers accept
        return yaml.dump(document_data(doc), Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                         width=100, default_flow_style=None)


# --- .bt --------------------------------------------------------------------------------------

def _declarations(out: list[str], keyword: str, items: dict[str, str]) -> None:
    """``keyword name = text`` lines, one per item, after a blank line when there are any."""
    if items:
        out.append("")
    out += [f"{keyword} {name} = {_one_line(text)}" for name, text in items.items()]

def _one_line(text: str) -> str:
    """Expression text as written; the .bt grammar ignores newlines, so none need escaping."""
    return text


def _bt_region(value: str | Switching) -> str:
    if isinstance(value, Switching):
        sw = value.switching
        initial = "" if sw.initial == "inner" else f", initial = {sw.initial}"
        return f"switching(inner = {_one_line(sw.inner)}, outer = {_one_line(sw.outer)}{initial})"
    return _one_line(value)


def _bt_node(node: TreeNode, indent: str) -> list[str]:
    if isinstance(node, Sequence | Fallback):
        kind = "sequence" if isinstance(node, Sequence) else "fallback"
        head = f"{indent}{kind}" + (f" {node.name}" if node.name else "") + " {"
        lines = [head]
        for child in getattr(node, kind):
            lines.extend(_bt_node(child, indent + "  "))
        lines.append(indent + "}")
        return lines
    if isinstance(node, Action):
        lines = [f"{indent}action {node.action}({node.controller})"]
        if node.success != "false":
            lines.append(f"{indent}  success {_bt_region(node.success)}")
        if node.failure != "false":
            lines.append(f"{indent}  failure {_bt_region(node.failure)}")
        if node.fts is not None:
            c = node.fts
            items = [f"from = {c.from_}"] + [f"{k} = {getattr(c, k)}" for k in ("certificate", "decrease", "rate")
                                             if getattr(c, k) is not None]
            items += [flag for flag in ("safe", "safeguarding", "exits") if getattr(c, flag)]
            lines.append(f"{indent}  fts({', '.join(items)})")
        return lines
    assert isinstance(node, Condition)
    return [f"{indent}condition {node.condition}", f"{indent}  success {_bt_region(node.success)}"]


def _bt_guarantees(g: Guarantees) -> list[str]:
    lines = ["guarantees {"]
    lines.append(f"  theorem {g.theorem}")
    for key in ("unsafe", "goal", "high_cost"):
        value = getattr(g, key)
        if value is not None:
            lines.append(f"  {key} {value}")
    for role, leaf in g.roles.model_dump(exclude_none=True).items():
        lines.append(f"  role {role} = {leaf}")
    if g.b5 is not None:
        lines.append(f"  b5 = {_one_line(g.b5)}")
    if g.from_ is not None:
        lines.append(f"  from = {_one_line(g.from_)}")
    for state, (lo, hi) in g.domain.items():
        lines.append(f"  domain {state} in [{_one_line(lo)}, {_one_line(hi)}]")
    for which in ("safety", "goal"):
        eq = getattr(g, f"{which}_equilibrium")
        if eq is not None:
            body = ", ".join(f"{k} = {_one_line(v)}" for k, v in eq.items())
            lines.append(f"  equilibrium {which}({body})")
    if g.samples != 200:
        lines.append(f"  samples {g.samples}")
    if g.horizon != "120":
        lines.append(f"  horizon {_one_line(g.horizon)}")
    lines.append("}")
    return lines


def to_bt(doc: Document) -> str:
    sys = doc.system
    out = [f"btlang {doc.btlang}", ""]
    for name, st in sys.states.items():
        parts = [f"state {name}"]
        if st.bounds is not None:
            parts.append(f"in [{_one_line(st.bounds[0])}, {_one_line(st.bounds[1])}]")
        if st.angle:
            parts.append("angle")
        if st.cost:
            parts.append("cost")
        out.append(" ".join(parts))
    for name, inp in sys.inputs.items():
        bounds = f" in [{_one_line(inp.bounds[0])}, {_one_line(inp.bounds[1])}]" if inp.bounds else ""
        out.append(f"input {name}{bounds}")
    _declarations(out, "param", sys.params)
    _declarations(out, "define", sys.definitions)
    out += ["", "dynamics {"]
    for name, text in sys.dynamics.items():
        out.append(f"  {name}' = {_one_line(text)}")
    out.append("}")
    _declarations(out, "region", doc.regions)
    if doc.controllers:
        out.append("")
    for name, ctrl in doc.controllers.items():
        if isinstance(ctrl, MlpController):
            scale = "" if ctrl.scale == "1" else f" scale {_one_line(ctrl.scale)}"
            precision = "" if ctrl.precision == "float64" else f" precision {ctrl.precision}"
            out.append(f'controller {name} = mlp "{ctrl.mlp}" inputs [{", ".join(ctrl.inputs)}]{scale}{precision}')
        elif isinstance(ctrl, OnnxController):
            outs = ""
            if ctrl.outputs is not None:
                outs = " outputs { " + " ".join(f"{k} = {_one_line(v)}" for k, v in ctrl.outputs.items()) + " }"
            out.append(f'controller {name} = onnx "{ctrl.onnx}" inputs [{", ".join(ctrl.inputs)}]{outs}')
        elif isinstance(ctrl, OutputsController):
            body = " ".join(f"{k} = {_one_line(v)}" for k, v in ctrl.outputs.items())
            out.append(f"controller {name} = {{ {body} }}")
        else:
            out.append(f"controller {name} = {_one_line(ctrl)}")
    tree_lines = _bt_node(doc.tree, "")
    tree_lines[0] = "tree " + tree_lines[0]
    if doc.period is not None:
        out += ["", f"period {_one_line(doc.period)}"]
    out += [""] + tree_lines
    if doc.guarantees is not None:
        out += [""] + _bt_guarantees(doc.guarantees)
    return "\n".join(out) + "\n"
