"""The compiled tree: every node's regions at three levels, and the shared names they are built from.

Built by :func:`btlang.regions.compiler.compile_tree`; read by the dispatcher, the checker, the
renderers and the exporters.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from btlang.lang.spec import Spec, TreeNode
from btlang.regions.connectives import substitute
from btlang.regions.formula import evaluate_formula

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
        sym = sp.Symbol(unique_name(name, self._taken))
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


def unique_name(name: str, taken: set[str]) -> str:
    """``name``, or with ``_`` appended until it is not in ``taken``; then taken."""
    while name in taken:
        name += "_"
    taken.add(name)
    return name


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


