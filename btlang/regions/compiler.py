"""The region compiler: composite metadata, influence regions, pathways and operating regions.

Three levels, each a sympy boolean per node (DESIGN.md §1.2–1.3):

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

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from sympy.logic.boolalg import POSform, SOPform

from btlang.regions.connectives import conjunction, disjunction, substitute
from btlang.regions.formula import evaluate_formula
from btlang.lang.spec import Region, Spec, SwitchingRegion, TreeNode

# Boolean minimisation is exponential in the number of atoms: past this, Ω is kept as derived
# (correct, just not minimal), so a large tree never hangs the compiler.
MAX_SIMPLIFY_ATOMS = 6
MAX_CONSTANT_ATOMS = 12
# A region that is not minimised is substituted into its atoms only if its expansion is at most
# this many nodes; a larger one stays in names (linear in the tree).
MAX_DERIVED_NODES = 200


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
    """Everything the compiler derives for one node.

    The ``*_ref`` fields are the regions as compiled: small expressions over the leaves' metadata
    symbols and the names of shared subexpressions (:class:`SharedRegions`), linear in the tree in
    all. ``S``, ``F``, ``R``, ``influence`` and ``omega_metadata`` expand them in full (computed on
    first use; large for big trees, so the dispatcher and the printers use the references)."""

    node: TreeNode
    shared: SharedRegions | None = None
    S_ref: Any = None  # composite metadata, metadata level
    F_ref: Any = None
    R_ref: Any = None
    influence_ref: Any = None
    in_success_pathway: bool = False
    in_failure_pathway: bool = False
    omega_ref: Any = None
    omega: Any = None  # abstract, simplified (or, if not simplified, omega_ref)
    influence_abstract: Any = None
    simplified: bool = True
    # Leaves whose metadata the node's regions depend on (decides what is worth simplifying).
    subtree_leaves: frozenset[int] = frozenset()
    influence_leaves: frozenset[int] = frozenset()

    @property
    def id(self) -> int:
        return self.node.id

    def _full(self, ref: Any) -> Any:
        return self.shared.expand(ref) if self.shared is not None else ref

    @property
    def S(self) -> Any:  # noqa: N802 - the paper's names
        return self._full(self.S_ref)

    @property
    def F(self) -> Any:  # noqa: N802
        return self._full(self.F_ref)

    @property
    def R(self) -> Any:  # noqa: N802
        return self._full(self.R_ref)

    @property
    def influence(self) -> Any:
        return self._full(self.influence_ref)

    @property
    def omega_metadata(self) -> Any:
        return self._full(self.omega_ref)


class SharedRegions:
    """The compiled regions' shared subexpressions, hash-consed: each distinct composite (a
    node's 𝔖/𝔉/ℜ, an influence region, a sequence's prefix "children 1..k succeeded") is built
    once from names and gets a name itself, so the regions of an n-node tree take O(n) symbols
    instead of the O(n²) or more of their expansions. Definitions are kept in definition order:
    each refers only to leaves' metadata symbols and earlier names."""

    def __init__(self, taken: set[str]):
        self.definitions: dict[sp.Symbol, Any] = {}
        self.names: list[sp.Symbol] = []        # in definition order
        self.order: dict[sp.Symbol, int] = {}
        self.sizes: dict[sp.Symbol, int] = {}   # the expanded size of each name (DAG sizes)
        self._by_expression: dict[Any, sp.Symbol] = {}  # hash-consing
        self._expanded: dict[sp.Symbol, Any] = {}
        self._taken = taken

    def share(self, expr: Any, name: str) -> Any:
        """``expr`` itself when it is a literal, else the name of its (unique) definition."""
        if _is_literal(expr):
            return expr
        hit = self._by_expression.get(expr)
        if hit is not None:
            return hit
        sym = sp.Symbol(_unique(name, self._taken))
        self.order[sym] = len(self.definitions)
        self.names.append(sym)
        self.definitions[sym] = expr
        self.sizes[sym] = self.size(expr)
        self._by_expression[expr] = sym
        return sym

    def size(self, expr: Any) -> int:
        """Nodes of the full expansion of ``expr`` (names count as what they stand for)."""
        if isinstance(expr, sp.Symbol):
            return self.sizes.get(expr, 1)
        return 1 + sum(self.size(a) for a in expr.args)

    def names_in(self, exprs: list[Any]) -> list[sp.Symbol]:
        """Every name the expressions use, directly or through other names, in definition order."""
        seen: set[sp.Symbol] = set()
        stack = [s for e in exprs for s in e.free_symbols if s in self.definitions]
        while stack:
            sym = stack.pop()
            if sym in seen:
                continue
            seen.add(sym)
            stack.extend(s for s in self.definitions[sym].free_symbols if s in self.definitions and s not in seen)
        return sorted(seen, key=self.order.__getitem__)

    def expand(self, expr: Any) -> Any:
        """``expr`` with every name replaced by what it stands for (over the leaves' metadata)."""
        names = self.names_in([expr])
        if not names:
            return expr
        for sym in names:  # definition order: what a definition refers to is expanded already
            if sym not in self._expanded:
                self._expanded[sym] = substitute(self.definitions[sym], self._expanded)
        return substitute(expr, {sym: self._expanded[sym] for sym in names})

    def inline(self, expr: Any, limit: int) -> Any:
        """``expr`` with the names whose expansion has at most ``limit`` nodes written out: what a
        person reads. Larger names stay (and are listed with their definitions)."""
        small = {sym: self.expand(sym) for sym in self.direct_names(expr) if self.sizes[sym] <= limit}
        return substitute(expr, small) if small else expr

    def direct_names(self, expr: Any) -> list[sp.Symbol]:
        """The names ``expr`` refers to itself (not through other names), in definition order."""
        return sorted((s for s in expr.free_symbols if s in self.definitions), key=self.order.__getitem__)

    def evaluate(self, exprs: list[Any], leaf_masks: dict[sp.Symbol, Any], n: int) -> list[Any]:
        """Boolean masks of ``exprs`` given masks for the symbols they bottom out in: each name
        evaluated once (linear in the DAG, not in the expansions)."""
        masks = dict(leaf_masks)
        cache: dict[Any, Any] = {}
        for sym in self.names_in(exprs):
            masks[sym] = evaluate_formula(self.definitions[sym], masks, cache, n)
        return [evaluate_formula(e, masks, cache, n) for e in exprs]


def _name(symbol: sp.Symbol) -> str:
    """A symbol's name, the order atoms are listed in (``str`` gives the same, through sympy's printer)."""
    return str(symbol.name)


def _is_literal(expr: Any) -> bool:
    return (isinstance(expr, sp.Symbol) or expr is sp.true or expr is sp.false
            or (isinstance(expr, sp.Not) and isinstance(expr.args[0], sp.Symbol)))


@dataclass
class CompiledTree:
    """The compiled regions of a spec's tree."""

    spec: Spec
    nodes: list[NodeRegions]
    atoms: dict[sp.Symbol, Any]  # abstract atom → concrete predicate (may contain memory bits)
    leaf_atoms: dict[int, LeafAtoms]
    shared: SharedRegions = field(default_factory=lambda: SharedRegions(set()))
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
        """Metadata level (names of shared subexpressions allowed) → abstract level."""
        return self.shared.expand(expr).xreplace(self.metadata_map)

    def concrete(self, expr: Any) -> Any:
        """Abstract level → predicates over the state (and memory bits). A region that stayed as
        derived (metadata symbols, shared names) is expanded first."""
        if any(s in self.shared.definitions or s in self.metadata_map for s in expr.free_symbols):
            expr = self.to_abstract(expr)
        return expr.xreplace(self.atoms)

    @functools.cached_property
    def metadata_map(self) -> dict[sp.Symbol, Any]:
        out: dict[sp.Symbol, Any] = {}
        for la in self.leaf_atoms.values():
            out[la.R], out[la.S], out[la.F] = la.running, la.success, la.failure
        return out

    def _closure(self, exprs: list[Any]) -> tuple[list[sp.Symbol], set[sp.Symbol]]:
        """The shared names the expressions use (in definition order) and every other symbol they
        or those names' definitions mention: one walk for the methods below."""
        names = self.shared.names_in(exprs)
        symbols = {s for e in exprs for s in e.free_symbols}
        for name in names:
            symbols |= self.shared.definitions[name].free_symbols
        return names, symbols - set(self.shared.definitions)

    def leaf_symbols_in(self, exprs: list[Any]) -> list[sp.Symbol]:
        """The leaves' metadata symbols (R_i, S_i, F_i) the expressions use, through names too."""
        _, symbols = self._closure(exprs)
        return sorted((s for s in symbols if s in self.metadata_map), key=str)

    def evaluate(self, exprs: list[Any], atom_masks: dict[sp.Symbol, Any], n: int) -> list[Any]:
        """Masks of abstract or as-derived regions from the abstract atoms' masks: the metadata
        symbols and the shared names they use are each evaluated once."""
        return self.evaluator(exprs)(atom_masks, n)

    def evaluation_steps(self, exprs: list[Any]) -> list[tuple[sp.Symbol, Any]]:
        """What ``exprs`` need besides the abstract atoms, in an order that defines each before its
        use: the leaves' metadata symbols, then the shared names (a formula over atoms and earlier
        symbols each; the numba backend prints them as one assignment each)."""
        metadata = self.metadata_map
        names, symbols = self._closure(exprs)
        steps = [(s, metadata[s]) for s in sorted((s for s in symbols if s in metadata), key=str)]
        steps += [(name, self.shared.definitions[name]) for name in names]
        return steps

    def evaluator(self, exprs: list[Any]) -> Callable[[dict[sp.Symbol, Any], int], list[Any]]:
        """:meth:`evaluate` with the order of evaluation worked out once (the dispatcher runs it
        every tick): the leaves' metadata symbols, then the shared names, then ``exprs``."""
        steps = self.evaluation_steps(exprs)

        def run(atom_masks: dict[sp.Symbol, Any], n: int) -> list[Any]:
            masks = dict(atom_masks)
            cache: dict[Any, Any] = {}
            for sym, expr in steps:
                masks[sym] = evaluate_formula(expr, masks, cache, n)
            return [evaluate_formula(e, masks, cache, n) for e in exprs]

        return run

    def abstract_atoms_in(self, exprs: list[Any]) -> set[sp.Symbol]:
        """The abstract atoms the regions depend on (through metadata symbols and names too)."""
        _, symbols = self._closure(exprs)
        out = {s for s in symbols if s in self.atoms}
        for sym in symbols:
            if sym in self.metadata_map:
                out |= self.metadata_map[sym].atoms(sp.Symbol) & set(self.atoms)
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
            failure = sp.false if raw is sp.false else conjunction(raw, sp.Not(success))
            running = conjunction(sp.Not(success), sp.Not(failure))
        result[i] = LeafAtoms(R, S, F, success, failure, running)
    return result, atoms


def _composite(node: TreeNode, regions: dict[int, NodeRegions], leafs: dict[int, LeafAtoms],
               shared: SharedRegions) -> None:
    """Bottom-up composite metadata (DESIGN §1.2), iteratively over a post-order. Each composite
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


def simplify_region(expr: Any, dontcare: Any) -> tuple[Any, bool]:
    """Minimal form of an abstract region (fewer literals of CNF/DNF), if small enough.

    The truth table is computed with numpy; a region that is constant on every row that can
    occur (Ω = ∅, say) is found for up to MAX_CONSTANT_ATOMS atoms, and minimised forms are
    computed for up to MAX_SIMPLIFY_ATOMS.
    """
    atoms = sorted(expr.atoms(sp.Symbol), key=_name)
    if not atoms:
        return expr, True
    if len(atoms) > MAX_CONSTANT_ATOMS:
        return expr, False
    rows, columns = _truth_table_columns(atoms)
    return _minimal(atoms, evaluate_formula(expr, columns, {}, len(rows)), columns, dontcare, expr)


def _truth_table_columns(atoms: list[Any]) -> tuple[Any, dict[Any, Any]]:
    rows = np.arange(2 ** len(atoms))
    return rows, {a: ((rows >> (len(atoms) - 1 - k)) & 1).astype(bool) for k, a in enumerate(atoms)}


def _minimal(atoms: list[Any], value: Any, columns: dict[Any, Any], dontcare: Any, derived: Any) -> tuple[Any, bool]:
    """The minimal form of the region whose truth table over ``atoms`` is ``value``; ``derived``
    (with False) when there are too many atoms to minimise and the region is not constant."""
    rows = np.arange(len(value))
    relevant = [t for t in _terms(dontcare) if t.atoms(sp.Symbol) <= set(atoms)]
    impossible = evaluate_formula(sp.Or(*relevant), columns, {}, len(rows)) if relevant else np.zeros(len(rows), bool)
    care = ~impossible
    if not value[care].any():
        return sp.false, True
    if value[care].all():
        return sp.true, True
    if len(atoms) > MAX_SIMPLIFY_ATOMS:
        return derived, False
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
    universe = sorted(set(atoms), key=_name)
    table: dict[Any, Any] | None = None
    if len(universe) <= MAX_CONSTANT_ATOMS:
        g_rows, g_columns = _truth_table_columns(universe)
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
        used = sorted(atom_set, key=_name)
        rows, columns = _truth_table_columns(used)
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
        best, minimised = _minimal(used, value, columns, dontcare, None)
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


