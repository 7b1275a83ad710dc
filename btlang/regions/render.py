"""Rendering compiled regions for people and machines: text tables, LaTeX, JSON, DOT, Mermaid."""

from __future__ import annotations

import json
from typing import Any

import sympy as sp

from btlang.errors import Location
from btlang.lang.expr import Typed, build_expression
from btlang.lang.printer import to_latex, to_set_notation, to_source
from btlang.regions.compiled import CompiledTree, NodeRegions
from btlang.lang.spec import Region, SwitchingRegion, TreeNode

LEVELS = ("metadata", "abstract", "concrete")
# A shared subexpression whose expansion has at most this many nodes is written out where it is
# used; a larger one is printed by name, once, with its definition: the output stays linear in
# the tree (a 400-node tree's expansions ran to 9 MB).
INLINE_NODES = 40


def _region_of(r: NodeRegions, compiled: CompiledTree, level: str, which: str) -> Any:
    if which == "influence":
        expr = r.influence_ref if level == "metadata" else r.influence_abstract
    else:
        expr = r.omega_ref if level == "metadata" else r.omega
    return _readable(compiled, expr, level)


def _readable(compiled: CompiledTree, expr: Any, level: str) -> Any:
    """Small shared names written out; at the concrete level the atoms' predicates substituted
    (metadata symbols and large names stay, and are listed)."""
    expr = compiled.shared.inline(expr, INLINE_NODES)
    return expr.xreplace(compiled.atoms) if level == "concrete" else expr


def shared_definitions(compiled: CompiledTree, shown: list[Any], level: str) -> dict[str, Any]:
    """The shared names the printed regions use, transitively, each with its definition (small
    names inside written out), in definition order."""
    shared = compiled.shared
    out: dict[str, Any] = {}
    todo = list(shown)
    while todo:  # breadth first through the names each printed expression refers to directly
        expr = todo.pop()
        for name in shared.direct_names(expr):
            if name.name not in out:  # (a Symbol's name: str() would run sympy's printer)
                out[name.name] = _readable(compiled, shared.definitions[name], level)
                todo.append(out[name.name])
    order = {n.name: k for n, k in shared.order.items()}
    return dict(sorted(out.items(), key=lambda item: order[item[0]]))


def atom_descriptions(compiled: CompiledTree) -> dict[str, str]:
    """What each abstract atom stands for, in words."""
    out: dict[str, str] = {}
    for leaf in compiled.spec.leaves:
        la = compiled.leaf_atoms[leaf.id]
        for atom, region, role in ((la.success, leaf.success, "success"),
                                   (la.failure, leaf.failure, "failure")):
            if not isinstance(atom, sp.Symbol) or atom.name in out:
                continue
            if isinstance(region, SwitchingRegion):
                out[atom.name] = (f"{role} region of {leaf.name}: switching between "
                                  f"{_region_name(region.inner)} and {_region_name(region.outer)}")
            elif isinstance(region, Region) and region.name == atom.name:
                out[atom.name] = f"region {atom.name}"
            else:
                out[atom.name] = f"{role} region of {leaf.name}"
    return out


def _region_name(region: Region) -> str:
    return region.name if region.name else to_source(region.predicate)


def _pathway_text(ids: list[int]) -> str:
    return "{" + ", ".join(map(str, ids)) + "}"


def regions_text(compiled: CompiledTree, level: str = "abstract") -> str:
    show = (lambda e: to_source(e)) if level == "concrete" else (lambda e: to_set_notation(e))
    rows = [("id", "node", "kind", "𝔖", "𝔉", "influence I", "operating region Ω")]
    printed = []
    for r in compiled.nodes:
        n = r.node
        influence, omega = _region_of(r, compiled, level, "influence"), _region_of(r, compiled, level, "omega")
        printed += [influence, omega]
        rows.append((str(n.id), "  " * _depth(compiled, n) + n.name, n.kind,
                     "✓" if r.in_success_pathway else "·", "✓" if r.in_failure_pathway else "·",
                     show(influence), show(omega)))
    definitions = shared_definitions(compiled, printed, level)
    widths = [max(len(row[i]) for row in rows) for i in range(5)]
    lines = []
    for row in rows:
        head = "  ".join(cell.ljust(w) for cell, w in zip(row[:5], widths))
        if level == "concrete":
            lines.append(head)
            lines.append(f"      I = {row[5]}")
            lines.append(f"      Ω = {row[6]}")
        else:
            lines.append(f"{head}  {row[5]:<28}  {row[6]}")
    if level == "concrete":
        lines = lines[3:]
    if definitions:
        lines.append("")
        lines.append("shared subexpressions (named once, used above):")
        lines += [f"  {name} = {show(expr)}" for name, expr in definitions.items()]
    lines.append("")
    lines.append(f"success pathway 𝔖 = {_pathway_text(compiled.success_pathway)}, "
                 f"failure pathway 𝔉 = {_pathway_text(compiled.failure_pathway)}")
    lines.append("partition P = " + _pathway_text([r.id for r in compiled.partition]) +
                 "  (leaves with a non-empty operating region)")
    atoms = atom_descriptions(compiled)
    if level == "concrete":
        # A region too big to substitute stays in metadata symbols (S1, F2, R3): name each one shown.
        import re

        text = "\n".join([row[5] + " " + row[6] for row in rows[1:]] + [show(e) for e in definitions.values()])
        shown = set(re.findall(r"\b[A-Za-z_][A-Za-z0-9_]*\b", text))
        nodes = {str(r.node.id): r.node.name for r in compiled.nodes}
        words = {"S": "success", "F": "failure", "R": "running"}
        for name in sorted(shown):
            m = re.fullmatch(r"([SFR])(\d+)", name)
            if m and m.group(2) in nodes and name not in atoms:
                atoms[name] = f"{words[m.group(1)]} region of node {m.group(2)} ({nodes[m.group(2)]})"
        atoms = {name: text for name, text in atoms.items() if name in shown}
        if atoms:
            lines.append("metadata symbols left in regions too large to substitute:")
    else:
        lines.append("atoms:")
    for name, text in atoms.items():
        lines.append(f"  {name}: {text}")
    if any(not r.simplified for r in compiled.nodes):
        lines.append("note: some regions have too many atoms to minimise and are shown as derived")
    for w in compiled.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines) + "\n"


def _depth(compiled: CompiledTree, node: TreeNode) -> int:
    return len([p for p in node.path if isinstance(p, int)])


def tree_path(node: TreeNode, compiled: CompiledTree, parents: dict[int, TreeNode] | None = None) -> str:
    """Slash-separated names from the root, e.g. ``/sequence0/fallback2/data_driven``.
    ``parents`` (child id → parent), when given, saves building it per call."""
    names = []
    target = node
    chain = parents if parents is not None else _parents(compiled)
    while True:
        names.append(target.name)
        if target.id not in chain:
            break
        target = chain[target.id]
    return "/" + "/".join(reversed(names))


def _parents(compiled: CompiledTree) -> dict[int, TreeNode]:
    return {c.id: n for n in compiled.spec.nodes for c in n.children}


def regions_latex(compiled: CompiledTree, level: str = "abstract") -> str:
    lines = [r"\begin{array}{rllll}", r"i & \text{node} & I_i & \Omega_i \\ \hline"]
    for r in compiled.nodes:
        infl = _region_of(r, compiled, level, "influence")
        om = _region_of(r, compiled, level, "omega")
        render = sp.latex if level == "concrete" else to_latex
        name = r.node.name.replace("_", r"\_")
        lines.append(rf"{r.id} & \text{{{name}}} & {render(infl)} & {render(om)} \\")
    shown = [e for r in compiled.nodes for e in (_region_of(r, compiled, level, "influence"),
                                                   _region_of(r, compiled, level, "omega"))]
    definitions = shared_definitions(compiled, shown, level)
    if definitions:  # the shared subexpressions, as rows of the same array
        lines.append(r"\hline")
        render = sp.latex if level == "concrete" else to_latex
        lines += [rf" & \mathrm{{{name}}} & = & {render(expr)} \\" for name, expr in definitions.items()]
    lines.append(r"\end{array}")
    lines.append(rf"\mathfrak{{S}} = \{{{', '.join(map(str, compiled.success_pathway))}\}}, \quad "
                 rf"\mathfrak{{F}} = \{{{', '.join(map(str, compiled.failure_pathway))}\}}")
    return "\n".join(lines) + "\n"


def regions_json(compiled: CompiledTree) -> dict[str, Any]:
    nodes = []
    printed: dict[str, list[Any]] = {lvl: [] for lvl in LEVELS}
    parents = _parents(compiled)
    for r in compiled.nodes:
        n = r.node
        for lvl in LEVELS:
            printed[lvl] += [_region_of(r, compiled, lvl, "influence"), _region_of(r, compiled, lvl, "omega")]
        composite = {k: compiled.shared.inline(getattr(r, f"{k}_ref"), INLINE_NODES) for k in ("R", "S", "F")}
        printed["metadata"] += list(composite.values())
        nodes.append({
            "id": n.id, "name": n.name, "kind": n.kind, "path": tree_path(n, compiled, parents),
            "in_success_pathway": r.in_success_pathway, "in_failure_pathway": r.in_failure_pathway,
            "influence": {lvl: to_source(_region_of(r, compiled, lvl, "influence")) for lvl in LEVELS},
            "omega": {lvl: to_source(_region_of(r, compiled, lvl, "omega")) for lvl in LEVELS},
            "composite": {k: to_source(v) for k, v in composite.items()},
            "controller": n.controller,
        })
    return {
        "schema": "btlang.regions/1",
        "nodes": nodes,
        "success_pathway": compiled.success_pathway,
        "failure_pathway": compiled.failure_pathway,
        "partition": [r.id for r in compiled.partition],
        "atoms": {str(a): to_source(p) for a, p in compiled.atoms.items()},
        "memory_bits": [str(m) for m in compiled.spec.memory_symbols],
        # Shared subexpressions by level: names too large to write out where they are used.
        "shared": {lvl: {name: to_source(e) for name, e in shared_definitions(compiled, printed[lvl], lvl).items()}
                   for lvl in LEVELS},
        "warnings": compiled.warnings,
    }


def parse_region(compiled: CompiledTree, text: str) -> Any:
    """Parse a region string printed by :func:`regions_json` back into sympy.

    Names are the spec's states, the abstract atoms, the leaves' metadata symbols, the memory
    bits and the shared subexpressions' names; params and definitions are already substituted in
    printed regions.
    """
    spec = compiled.spec
    known: dict[str, Typed] = {s.name: Typed(s.symbol, False) for s in spec.states.values()}
    for atom in compiled.atoms:
        known[str(atom)] = Typed(atom, True)
    for la in compiled.leaf_atoms.values():
        for sym in (la.R, la.S, la.F):
            known[str(sym)] = Typed(sym, True)
    for m in spec.memory_symbols:
        known[str(m)] = Typed(m, True)
    for name in compiled.shared.definitions:  # a big tree's regions refer to shared names
        known[str(name)] = Typed(name, True)

    def resolve(name: str, loc: Location) -> Typed:
        from btlang.errors import SpecValidationError, did_you_mean

        if name not in known:
            raise SpecValidationError(f"unknown name '{name}'", loc, did_you_mean(name, known))
        return known[name]

    return build_expression(text, Location("<region>", 1, 1, text), resolve).value


def _label_region(r: NodeRegions) -> str:
    return to_set_notation(r.omega)


def graph_dot(compiled: CompiledTree) -> str:
    lines = ["digraph btlang {", '  node [fontname="Helvetica"];']
    for r in compiled.nodes:
        n = r.node
        if n.kind == "sequence":
            label, shape = f"{n.id}: →\\n{n.name}", "box"
        elif n.kind == "fallback":
            label, shape = f"{n.id}: ?\\n{n.name}", "box"
        elif n.kind == "action":
            label, shape = f"{n.id}: {n.name}\\nu = {n.controller}\\nΩ = {_label_region(r)}", "box"
        else:
            label, shape = f"{n.id}: {n.name}\\nΩ = {_label_region(r)}", "ellipse"
        style = ', style="rounded"' if n.kind == "action" else ""
        style += ', color="gray"' if n.is_leaf and r.omega is sp.false else ""
        lines.append(f'  n{n.id} [label="{label}", shape={shape}{style}];')
    for n in compiled.spec.nodes:
        for c in n.children:
            lines.append(f"  n{n.id} -> n{c.id};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def graph_mermaid(compiled: CompiledTree) -> str:
    lines = ["flowchart TD"]
    for r in compiled.nodes:
        n = r.node
        if n.kind in ("sequence", "fallback"):
            sym = "→" if n.kind == "sequence" else "?"
            lines.append(f'  n{n.id}["{n.id}: {sym} {n.name}"]')
        elif n.kind == "action":
            lines.append(f'  n{n.id}("{n.id}: {n.name}<br/>u = {n.controller}<br/>Ω = {_label_region(r)}")')
        else:
            lines.append(f'  n{n.id}(["{n.id}: {n.name}<br/>Ω = {_label_region(r)}"])')
    for n in compiled.spec.nodes:
        for c in n.children:
            lines.append(f"  n{n.id} --> n{c.id}")
    return "\n".join(lines) + "\n"


def dumps(data: Any) -> str:
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"
