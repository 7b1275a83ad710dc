"""The region compiler: composite metadata, influence regions, pathways and operating regions.

Three levels, each a sympy boolean per node (docs/semantics.md):

* **metadata** — in terms of each leaf's own R_i, S_i, F_i (the paper's derivation, before
  anything is known about the leaves);
* **abstract** — R_i, S_i, F_i replaced by what the spec says (a condition has R = ∅, an action
  without failure has F = ∅, named regions become shared atoms such as ``G``), then simplified
  with the leaves' disjointness S_i ∩ F_i = ∅ as don't-cares;
* **concrete** — atoms replaced by their predicates over the state (and memory bits).

For the paper's tree this yields Ω1 = S1ᶜ, Ω4 = S1 ∩ (C ∪ G)ᶜ, Ω5 = S1 ∩ (C ∪ G), Ω3 = ∅.

The compiler never builds the expansions: every composite is made of named, hash-consed
subexpressions (:class:`SharedRegions`), so an n-node tree costs O(n) symbols and time, and each
region is minimised from a truth table evaluated over the names (docs/semantics.md §6).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from btlang.lang.spec import Region, Spec, SwitchingRegion, TreeNode
from btlang.regions.compiled import CompiledTree, LeafAtoms, NodeRegions, SharedRegions, unique_name
from btlang.regions.connectives import conjunction, disjunction
from btlang.regions.formula import evaluate_formula
from btlang.regions.simplify import MAX_CONSTANT_ATOMS, atom_name, minimal_form, simplify_region, truth_table_columns

__all__ = ["CompiledTree", "NodeRegions", "compile_tree", "simplify_region"]

# A region that is not minimised is substituted into its atoms only if its expansion is at most
# this many nodes; a larger one stays in names (linear in the tree).
MAX_DERIVED_NODES = 200

def _leaf_atoms(spec: Spec) -> tuple[dict[int, LeafAtoms], dict[sp.Symbol, Any]]:
    """Metadata symbols per leaf, and the abstract atoms with their concrete predicates."""
    taken = set(spec.regions) | set(spec.states) | set(spec.params) | set(spec.definitions)
    metadata_names: set[str] = set(taken)
    atoms: dict[sp.Symbol, Any] = {}

    def atom_for(region: Region | SwitchingRegion, auto: str) -> Any:
        if isinstance(region, SwitchingRegion):
            sym = sp.Symbol(unique_name(auto, taken))
            atoms[sym] = region.predicate_with(region.memory)
            return sym
        if region.predicate is sp.true or region.predicate is sp.false:
            return region.predicate
        if region.name is not None:
            sym = sp.Symbol(region.name)
            atoms[sym] = region.predicate
            return sym
        sym = sp.Symbol(unique_name(auto, taken))
        atoms[sym] = region.predicate
        return sym

    result = {}
    for leaf in spec.leaves:
        i = leaf.id
        R, S, F = (sp.Symbol(unique_name(f"{k}{i}", metadata_names)) for k in "RSF")
        assert leaf.success is not None and leaf.failure is not None
        success = atom_for(leaf.success, f"S{i}")
        if leaf.kind == "condition":
            failure, running = sp.Not(success), sp.false
        else:
            # Success is tested first (docs/semantics.md §1): F = Q ∖ S, so that a state in both the
            # success and the failure predicate is success here as in the tick walker.
            # The raw predicate gets its own atom (Q_i): F_i is the metadata symbol of Q ∖ S.
            raw = atom_for(leaf.failure, f"Q{i}")
            failure = sp.false if raw is sp.false else conjunction(raw, sp.Not(success))
            running = conjunction(sp.Not(success), sp.Not(failure))
        result[i] = LeafAtoms(R, S, F, success, failure, running)
    return result, atoms


def _composite(node: TreeNode, regions: dict[int, NodeRegions], leafs: dict[int, LeafAtoms],
               shared: SharedRegions) -> None:
    """Bottom-up composite metadata, iteratively over a post-order. Each composite
    is built from its children's *names* and named itself, so its size is the child count."""
    order = list(node.walk())
    for n in reversed(order):
        r = regions[n.id]
        if n.is_leaf:
            la = leafs[n.id]
            r.S_ref, r.F_ref, r.R_ref = la.S, la.F, la.R
            r.subtree_leaves = frozenset({n.id})
            continue
        kids = [regions[c.id] for c in n.children]
        r.subtree_leaves = frozenset().union(*(k.subtree_leaves for k in kids))
        # Sequence: success needs every child's success; the k-th child decides when all before
        # it succeeded. Fallback is the dual with failure. The prefix "all before k passed" is a
        # chain of names (P_k = P_{k-1} ∧ passed_{k-1}), so a wide node stays linear too.
        prefix: Any = sp.true
        decided_R, decided_other = [], []
        for k, kid in enumerate(kids):
            decided_R.append(conjunction(prefix, kid.R_ref))
            passed = kid.S_ref if n.kind == "sequence" else kid.F_ref
            decided_other.append(conjunction(prefix, kid.F_ref if n.kind == "sequence" else kid.S_ref))
            name = f"P{n.id}_{k + 1}" if k < len(kids) - 1 else f"{'S' if n.kind == 'sequence' else 'F'}{n.id}"
            prefix = shared.share(conjunction(prefix, passed), name)
        r.R_ref = shared.share(disjunction(*decided_R), f"R{n.id}")
        other = shared.share(disjunction(*decided_other), f"{'F' if n.kind == 'sequence' else 'S'}{n.id}")
        if n.kind == "sequence":
            r.S_ref, r.F_ref = prefix, other
        else:
            r.F_ref, r.S_ref = prefix, other


def _influence_and_pathways(root: TreeNode, regions: dict[int, NodeRegions], shared: SharedRegions) -> None:
    regions[root.id].influence_ref = sp.true
    regions[root.id].in_success_pathway = True
    regions[root.id].in_failure_pathway = True
    for n in root.walk():
        if n.is_leaf:
            continue
        parent = regions[n.id]
        influence: Any = parent.influence_ref
        depends = set(parent.influence_leaves)
        last = len(n.children) - 1
        for k, child in enumerate(n.children):
            c = regions[child.id]
            # I_child = I_parent ∧ (every earlier sibling passed): one name per child, chained.
            c.influence_ref = shared.share(influence, f"I{child.id}")
            c.influence_leaves = frozenset(depends)
            depends |= c.subtree_leaves
            influence = conjunction(c.influence_ref, c.S_ref if n.kind == "sequence" else c.F_ref)
            if n.kind == "sequence":
                c.in_success_pathway = parent.in_success_pathway and k == last
                c.in_failure_pathway = parent.in_failure_pathway
            else:
                c.in_success_pathway = parent.in_success_pathway
                c.in_failure_pathway = parent.in_failure_pathway and k == last


def _leaf_omega(r: NodeRegions) -> Any:
    pieces = [r.R_ref]
    if r.in_success_pathway:
        pieces.append(r.S_ref)
    if r.in_failure_pathway:
        pieces.append(r.F_ref)
    if len(pieces) == 3:  # R ∪ S ∪ F covers the state space
        return r.influence_ref
    return conjunction(r.influence_ref, disjunction(*pieces))


def compile_tree(spec: Spec) -> CompiledTree:
    """Derive I, 𝔖, 𝔉 and Ω for every node of ``spec``'s tree, in time linear in its size: the
    regions are built from shared names (:class:`SharedRegions`), and each is minimised from a
    truth table evaluated over the names rather than from its expansion."""
    leafs, atoms = _leaf_atoms(spec)
    taken = (set(spec.regions) | set(spec.states) | set(spec.params) | set(spec.definitions)
             | {a.name for a in atoms} | {s.name for la in leafs.values() for s in (la.R, la.S, la.F)}
             | {m.name for m in spec.memory_symbols})
    shared = SharedRegions(taken)
    nodes = spec.nodes
    regions = {n.id: NodeRegions(n, shared) for n in nodes}
    _composite(spec.root, regions, leafs, shared)
    _influence_and_pathways(spec.root, regions, shared)
    compiled = CompiledTree(spec, [regions[n.id] for n in nodes], atoms, leafs, shared)
    mapping = compiled.metadata_map
    # Metadata regions of one leaf are disjoint: S ∩ F never happens, so it is a don't-care.
    dontcare = disjunction(*[
        conjunction(la.success, la.failure) for la in leafs.values()
        if isinstance(la.success, sp.Symbol) and isinstance(la.failure, sp.Symbol)
    ])
    subtree_atoms, influence_atoms = _atom_sets(spec.root, leafs)

    # Few atoms in the whole tree (many leaves naming the same regions): one truth table over all
    # of them, every shared name evaluated once, each region read off it — linear in the tree.
    universe = sorted(set(atoms), key=atom_name)
    table: dict[Any, Any] | None = None
    if len(universe) <= MAX_CONSTANT_ATOMS:
        g_rows, g_columns = truth_table_columns(universe)
        cache: dict[Any, Any] = {}
        table = {s: evaluate_formula(e, g_columns, cache, len(g_rows)) for s, e in mapping.items()}
        table_cache = cache
    position = {a: len(universe) - 1 - k for k, a in enumerate(universe)}  # an atom's bit in a table row
    evaluated = [0]  # names [0, evaluated) are in the table; compiling Ω adds names as it goes

    def from_table(ref: Any) -> Any:
        assert table is not None
        for name in shared.names[evaluated[0]:]:
            table[name] = evaluate_formula(shared.definitions[name], table, table_cache, len(g_rows))
        evaluated[0] = len(shared.names)
        return evaluate_formula(ref, table, table_cache, len(g_rows))

    def abstract(ref: Any, leaves: frozenset[int], atom_set: frozenset[sp.Symbol] | None) -> tuple[Any, bool]:
        # Minimising a region over many atoms costs more than it gives: such a region stays as
        # derived (still exact; the dispatcher evaluates it through the shared names).
        if atom_set is None:
            return ref, False
        used = sorted(atom_set, key=atom_name)
        rows, columns = truth_table_columns(used)
        if table is not None:
            # The rows of the global table where the atoms outside the region's are false.
            index = np.zeros(len(rows), dtype=np.int64)
            for k, a in enumerate(used):
                index |= ((rows >> (len(used) - 1 - k)) & 1) << position[a]
            value = from_table(ref)[index]
        else:
            cache: dict[Any, Any] = {}
            masks = {s: evaluate_formula(mapping[s], columns, cache, len(rows)) for s, _ in _leaf_masks(leaves, leafs)}
            value = shared.evaluate([ref], masks, len(rows))[0]
        if not used:
            return (sp.true if value[0] else sp.false), True
        best, minimised = minimal_form(used, value, columns, dontcare, None)
        if best is None:  # not minimised (7–12 atoms): over the atoms when that is short, else as derived
            best = compiled.to_abstract(ref) if shared.size(ref) <= MAX_DERIVED_NODES else ref
        return best, minimised

    for n in reversed(nodes):
        r = regions[n.id]
        if n.is_leaf:
            r.omega_ref = _leaf_omega(r)
        else:
            kids = [regions[c.id] for c in n.children]
            r.omega_ref = shared.share(disjunction(*[k.omega_ref for k in kids]), f"Omega{n.id}")
        both = _capped_union(influence_atoms[n.id], subtree_atoms[n.id])
        r.omega, r.simplified = abstract(r.omega_ref, r.influence_leaves | r.subtree_leaves, both)
        r.influence_abstract, _ = abstract(r.influence_ref, r.influence_leaves, influence_atoms[n.id])
    for r in compiled.leaves:
        if r.omega is sp.false:
            compiled.warnings.append(
                f"leaf {r.node.name} never executes its controller: its operating region is "
                f"empty (Ω{r.id} = ∅), so it is dropped from the partition P"
            )
    return compiled


def _capped_union(a: frozenset[sp.Symbol] | None, b: frozenset[sp.Symbol] | None) -> frozenset[sp.Symbol] | None:
    """a ∪ b, or None ("more than MAX_CONSTANT_ATOMS") — what the compiler needs to know, in
    constant time per node, instead of unions over every leaf below or before it."""
    if a is None or b is None:
        return None
    union = a | b
    return union if len(union) <= MAX_CONSTANT_ATOMS else None


def _atom_sets(root: TreeNode, leafs: dict[int, LeafAtoms]) -> tuple[dict[int, Any], dict[int, Any]]:
    """Per node, the abstract atoms of its subtree's leaves and of the leaves its influence region
    depends on (the earlier siblings of it and of its ancestors), each capped (None: too many)."""
    subtree: dict[int, frozenset[sp.Symbol] | None] = {}
    order = list(root.walk())
    for n in reversed(order):
        if n.is_leaf:
            la = leafs[n.id]
            subtree[n.id] = _capped_union(frozenset(la.success.atoms(sp.Symbol)),
                                          frozenset(la.failure.atoms(sp.Symbol)))
        else:
            acc: frozenset[sp.Symbol] | None = frozenset()
            for c in n.children:
                acc = _capped_union(acc, subtree[c.id])
            subtree[n.id] = acc
    influence: dict[int, frozenset[sp.Symbol] | None] = {root.id: frozenset()}
    for n in order:
        acc = influence[n.id]
        for c in n.children:
            influence[c.id] = acc
            acc = _capped_union(acc, subtree[c.id])
    return subtree, influence


def _leaf_masks(leaves: frozenset[int], leafs: dict[int, LeafAtoms]) -> list[tuple[sp.Symbol, Any]]:
    """The metadata symbols of ``leaves`` with what they stand for (abstract)."""
    out = []
    for i in sorted(leaves):
        la = leafs[i]
        out += [(la.R, la.running), (la.S, la.success), (la.F, la.failure)]
    return out


