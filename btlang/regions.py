"""The region compiler: composite metadata, influence regions, pathways and operating regions.

Three levels, each a sympy boolean per node (DESIGN.md §1.2–1.3):

* **metadata** — in terms of each leaf's own R_i, S_i, F_i (the paper's derivation, before
  anything is known about the leaves);
* **abstract** — R_i, S_i, F_i replaced by what the spec says (a condition has R = ∅, an action
  without failure has F = ∅, named regions become shared atoms such as ``G``), then simplified
  with the leaves' disjointness S_i ∩ F_i = ∅ as don't-cares;
* **concrete** — atoms replaced by their predicates over the state (and memory bits).

For the paper's tree this yields Ω1 = S1ᶜ, Ω4 = S1 ∩ (C ∪ G)ᶜ, Ω5 = S1 ∩ (C ∪ G), Ω3 = ∅.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from sympy.logic.boolalg import POSform, SOPform

from btlang.formula import evaluate_formula
from btlang.spec import Region, Spec, SwitchingRegion, TreeNode

# Boolean minimisation is exponential in the number of atoms: past this, Ω is kept as derived
# (correct, just not minimal), so a large tree never hangs the compiler.
MAX_SIMPLIFY_ATOMS = 6
MAX_CONSTANT_ATOMS = 12


@dataclass(frozen=True)
class LeafAtoms:
    """A leaf's metadata symbols and what they stand for in the spec."""

    R: sp.Symbol
    S: sp.Symbol
    F: sp.Symbol
    success: Any  # abstract boolean: an atom, true or false
    failure: Any
    running: Any


@dataclass
class NodeRegions:
    """Everything the compiler derives for one node."""

    node: TreeNode
    S: Any = None  # composite metadata, metadata level
    F: Any = None
    R: Any = None
    influence: Any = None
    in_success_pathway: bool = False
    in_failure_pathway: bool = False
    omega_metadata: Any = None
    omega: Any = None  # abstract, simplified
    influence_abstract: Any = None
    simplified: bool = True
    # Leaves whose metadata the node's regions depend on (decides what is worth simplifying).
    subtree_leaves: frozenset[int] = frozenset()
    influence_leaves: frozenset[int] = frozenset()

    @property
    def id(self) -> int:
        return self.node.id


@dataclass
class CompiledTree:
    """The compiled regions of a spec's tree."""

    spec: Spec
    nodes: list[NodeRegions]
    atoms: dict[sp.Symbol, Any]  # abstract atom → concrete predicate (may contain memory bits)
    leaf_atoms: dict[int, LeafAtoms]
    warnings: list[str] = field(default_factory=list)

    def by_id(self, node_id: int) -> NodeRegions:
        return self.nodes[node_id]

    def by_name(self, name: str) -> NodeRegions:
        for n in self.nodes:
            if n.node.name == name:
                return n
        raise KeyError(name)

    @property
    def leaves(self) -> list[NodeRegions]:
        return [n for n in self.nodes if n.node.is_leaf]

    @property
    def partition(self) -> list[NodeRegions]:
        """The leaves whose operating region is not (abstractly) empty: the set P."""
        return [n for n in self.leaves if n.omega is not sp.false]

    @property
    def success_pathway(self) -> list[int]:
        return [n.id for n in self.nodes if n.in_success_pathway]

    @property
    def failure_pathway(self) -> list[int]:
        return [n.id for n in self.nodes if n.in_failure_pathway]

    def to_abstract(self, expr: Any) -> Any:
        """Metadata level → abstract level (substitute R_i, S_i, F_i)."""
        return expr.xreplace(self.metadata_map)

    def concrete(self, expr: Any) -> Any:
        """Abstract level → predicates over the state (and memory bits)."""
        return expr.xreplace(self.atoms)

    @property
    def metadata_map(self) -> dict[sp.Symbol, Any]:
        out: dict[sp.Symbol, Any] = {}
        for la in self.leaf_atoms.values():
            out[la.R], out[la.S], out[la.F] = la.running, la.success, la.failure
        return out


def _unique(name: str, taken: set[str]) -> str:
    while name in taken:
        name += "_"
    taken.add(name)
    return name


def _leaf_atoms(spec: Spec) -> tuple[dict[int, LeafAtoms], dict[sp.Symbol, Any]]:
    """Metadata symbols per leaf, and the abstract atoms with their concrete predicates."""
    taken = set(spec.regions) | set(spec.states) | set(spec.params) | set(spec.definitions)
    metadata_names: set[str] = set(taken)
    atoms: dict[sp.Symbol, Any] = {}

    def atom_for(region: Region | SwitchingRegion, auto: str) -> Any:
        if isinstance(region, SwitchingRegion):
            sym = sp.Symbol(_unique(auto, taken))
            atoms[sym] = region.predicate_with(region.memory)
            return sym
        if region.predicate is sp.true or region.predicate is sp.false:
            return region.predicate
        if region.name is not None:
            sym = sp.Symbol(region.name)
            atoms[sym] = region.predicate
            return sym
        sym = sp.Symbol(_unique(auto, taken))
        atoms[sym] = region.predicate
        return sym

    result = {}
    for leaf in spec.leaves:
        i = leaf.id
        R, S, F = (sp.Symbol(_unique(f"{k}{i}", metadata_names)) for k in "RSF")
        assert leaf.success is not None and leaf.failure is not None
        success = atom_for(leaf.success, f"S{i}")
        if leaf.kind == "condition":
            failure, running = sp.Not(success), sp.false
        else:
            # Success is tested first (docs/semantics.md §1): F = Q ∖ S, so that a state in both the
            # success and the failure predicate is success here as in the tick walker.
            # The raw predicate gets its own atom (Q_i): F_i is the metadata symbol of Q ∖ S.
            raw = atom_for(leaf.failure, f"Q{i}")
            failure = sp.false if raw is sp.false else sp.And(raw, sp.Not(success))
            running = sp.And(sp.Not(success), sp.Not(failure))
        result[i] = LeafAtoms(R, S, F, success, failure, running)
    return result, atoms


def _composite(node: TreeNode, regions: dict[int, NodeRegions], leafs: dict[int, LeafAtoms]) -> None:
    """Bottom-up composite metadata (DESIGN §1.2), iteratively over a post-order."""
    order = list(node.walk())
    for n in reversed(order):
        r = regions[n.id]
        if n.is_leaf:
            la = leafs[n.id]
            r.S, r.F, r.R = la.S, la.F, la.R
            r.subtree_leaves = frozenset({n.id})
            continue
        kids = [regions[c.id] for c in n.children]
        r.subtree_leaves = frozenset().union(*(k.subtree_leaves for k in kids))
        # Sequence: success needs every child's success; the k-th child decides when all before
        # it succeeded. Fallback is the dual with failure.
        passed: list[Any] = []
        decided_R, decided_other = [], []
        for kid in kids:
            prefix = sp.And(*passed)
            decided_R.append(sp.And(prefix, kid.R))
            if n.kind == "sequence":
                decided_other.append(sp.And(prefix, kid.F))
                passed.append(kid.S)
            else:
                decided_other.append(sp.And(prefix, kid.S))
                passed.append(kid.F)
        r.R = sp.Or(*decided_R)
        if n.kind == "sequence":
            r.S, r.F = sp.And(*passed), sp.Or(*decided_other)
        else:
            r.F, r.S = sp.And(*passed), sp.Or(*decided_other)


def _influence_and_pathways(root: TreeNode, regions: dict[int, NodeRegions]) -> None:
    regions[root.id].influence = sp.true
    regions[root.id].in_success_pathway = True
    regions[root.id].in_failure_pathway = True
    for n in root.walk():
        if n.is_leaf:
            continue
        parent = regions[n.id]
        passed: list[Any] = [parent.influence]
        depends = set(parent.influence_leaves)
        last = len(n.children) - 1
        for k, child in enumerate(n.children):
            c = regions[child.id]
            c.influence = sp.And(*passed)
            c.influence_leaves = frozenset(depends)
            depends |= c.subtree_leaves
            kid_meta = regions[child.id]
            passed.append(kid_meta.S if n.kind == "sequence" else kid_meta.F)
            if n.kind == "sequence":
                c.in_success_pathway = parent.in_success_pathway and k == last
                c.in_failure_pathway = parent.in_failure_pathway
            else:
                c.in_success_pathway = parent.in_success_pathway
                c.in_failure_pathway = parent.in_failure_pathway and k == last


def _leaf_omega(r: NodeRegions) -> Any:
    pieces = [r.R]
    if r.in_success_pathway:
        pieces.append(r.S)
    if r.in_failure_pathway:
        pieces.append(r.F)
    if len(pieces) == 3:  # R ∪ S ∪ F covers the state space
        return r.influence
    return sp.And(r.influence, sp.Or(*pieces))


def simplify_region(expr: Any, dontcare: Any) -> tuple[Any, bool]:
    """Minimal form of an abstract region (fewer literals of CNF/DNF), if small enough.

    The truth table is computed with numpy; a region that is constant on every row that can
    occur (Ω = ∅, say) is found for up to MAX_CONSTANT_ATOMS atoms, and minimised forms are
    computed for up to MAX_SIMPLIFY_ATOMS.
    """
    atoms = sorted(expr.atoms(sp.Symbol), key=str)
    if not atoms:
        return expr, True
    if len(atoms) > MAX_CONSTANT_ATOMS:
        return expr, False
    rows = np.arange(2 ** len(atoms))
    columns = {a: ((rows >> (len(atoms) - 1 - k)) & 1).astype(bool) for k, a in enumerate(atoms)}
    value = evaluate_formula(expr, columns, {}, len(rows))
    relevant = [t for t in _terms(dontcare) if t.atoms(sp.Symbol) <= set(atoms)]
    impossible = evaluate_formula(sp.Or(*relevant), columns, {}, len(rows)) if relevant else np.zeros(len(rows), bool)
    care = ~impossible
    if not value[care].any():
        return sp.false, True
    if value[care].all():
        return sp.true, True
    if len(atoms) > MAX_SIMPLIFY_ATOMS:
        return expr, False
    minterms = [int(r) for r in rows[value & care]]
    dontcares = [int(r) for r in rows[impossible]]
    candidates = [SOPform(atoms, minterms, dontcares), POSform(atoms, minterms, dontcares)]
    best = min(candidates, key=lambda e: (_literal_count(e), sp.count_ops(e), sp.default_sort_key(e)))
    return best, True


def _terms(expr: Any) -> list[Any]:
    return list(expr.args) if isinstance(expr, sp.Or) else ([] if expr is sp.false else [expr])


def _literal_count(expr: Any) -> int:
    if isinstance(expr, sp.Symbol):
        return 1
    if isinstance(expr, sp.Not):
        return 1
    return sum(_literal_count(a) for a in expr.args) if isinstance(expr, sp.And | sp.Or) else 0


def compile_tree(spec: Spec) -> CompiledTree:
    """Derive I, 𝔖, 𝔉 and Ω for every node of ``spec``'s tree."""
    leafs, atoms = _leaf_atoms(spec)
    nodes = spec.nodes
    regions = {n.id: NodeRegions(n) for n in nodes}
    _composite(spec.root, regions, leafs)
    _influence_and_pathways(spec.root, regions)
    compiled = CompiledTree(spec, [regions[n.id] for n in nodes], atoms, leafs)
    mapping = compiled.metadata_map
    # Metadata regions of one leaf are disjoint: S ∩ F never happens, so it is a don't-care.
    dontcare = sp.Or(*[
        sp.And(la.success, la.failure) for la in leafs.values()
        if isinstance(la.success, sp.Symbol) and isinstance(la.failure, sp.Symbol)
    ])
    atoms_of = {i: (la.success.atoms(sp.Symbol) | la.failure.atoms(sp.Symbol)) for i, la in leafs.items()}

    def abstract(expr: Any, leaves: frozenset[int]) -> tuple[Any, bool]:
        # Substituting into and minimising a region over many atoms costs more than it gives:
        # such a region stays at the metadata level (still exact; the dispatcher evaluates it).
        count = len(set().union(*(atoms_of[i] for i in leaves))) if leaves else 0
        if count > MAX_CONSTANT_ATOMS:
            return expr, False
        return simplify_region(expr.xreplace(mapping), dontcare)

    for n in reversed(nodes):
        r = regions[n.id]
        if n.is_leaf:
            r.omega_metadata = _leaf_omega(r)
            r.omega, r.simplified = abstract(r.omega_metadata, r.influence_leaves | {n.id})
        else:
            kids = [regions[c.id] for c in n.children]
            r.omega_metadata = sp.Or(*[k.omega_metadata for k in kids])
            r.omega, r.simplified = abstract(r.omega_metadata, r.influence_leaves | r.subtree_leaves)
        r.influence_abstract, _ = abstract(r.influence, r.influence_leaves)
    for r in compiled.leaves:
        if r.omega is sp.false:
            compiled.warnings.append(
                f"leaf {r.node.name} never executes its controller: its operating region is "
                f"empty (Ω{r.id} = ∅), so it is dropped from the partition P"
            )
    return compiled
