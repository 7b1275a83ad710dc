"""Convergence of any tree from its leaves' contracts: the leaf graph (COMPOSITION.md §4).

Setting: B₀ = Oᶜ is proved invariant under the tree (:mod:`.tree_safety`), so the state never
leaves it. The nodes are the leaves of the partition P that can be active in B₀. For an action i
with a proved FTS contract (B_i, τ_i):

* **coverage**: Ω_i ∩ B₀ ⊆ B_i, so whenever i becomes active its contract applies;
* while i is active the state stays in B_i (invariant under f_i) and is in S_i within τ_i, so i
  stops being active by then, unless Ω_i ∩ S_i ∩ B₀ ≠ ∅, where the root succeeds: those states
  must lie in the goal;
* **edges** i → j wherever i can hand over to j: Ω_j ∩ B_i, or a face b = 0 of B_i on the
  closure of Ω_j where j's field does not point into B_i (see :func:`_handover_points`); a
  superset of the real successors, so sound.

A condition leaf of P does nothing: it must lie in the goal (the tree has succeeded), else the
tree can stop short of it. If the graph is acyclic, each leaf is active at most once along a
solution, so the goal is reached within τ₀ = the longest path's Σ τ_i. A cycle leaves the verdict
unknown, reported with a witness state for each of its edges; a leaf without a proved contract,
too. The argument is for solutions with finitely many switches on bounded intervals (the tick
interpreter's, and Carathéodory solutions); a sliding mode along a switching surface is not
covered.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from btlang.check.context import CheckContext
from btlang.check.report import assumed_unknown
from btlang.check.tree_safety import closure_superset, has_jump
from btlang.constraints import as_constraints
from btlang.regions import NodeRegions
from btlang.spec import SwitchingRegion
from region_checker import Result, Verdict, is_empty, nonempty, subset
from region_checker.regularity import box_evaluator, irregularity
from region_checker.vector_field import lie_derivative


class LeafGraph(CheckContext):
    def leaf_graph(self) -> None:
        """The tree reaches its goal from B₀ within τ₀, composed from the leaves' contracts."""
        g = self.spec.guarantees
        if g is None or self.domain is None or g.unsafe is None:
            return
        title = "the tree reaches its goal from B₀ within τ₀ (leaf graph of the contracts)"
        reference = "sequential composition (COMPOSITION §4; docs/checks.md)"
        result = self._converges()
        self.report.add("tree-convergence", title, reference, result)
        if result.verdict is Verdict.PROVED:
            self.report.bounds["tau0"] = result.extra["tau0"]

    def _handover(self, B: Any, leaf_j: NodeRegions, omega_j: Any, B0: Any) -> Any:
        constraints = as_constraints(sp.to_nnf(B))
        if constraints is not None and any(irregularity(b, self._box, allow_abs_products=True) is not None
                                           for b in constraints):
            constraints = None  # the face argument differentiates b_k: it must be C¹
        node = leaf_j.node
        f_j = self.field_under(node.controller, with_cost=True) if node.kind == "action" else None
        if f_j and any(has_jump(fx) for fx in f_j.values()):
            f_j = None  # the face argument needs j's field continuous near the face
        return _handover_points(B, omega_j, B0, constraints, f_j)

    @property
    def _box(self) -> Any:
        assert self.domain is not None
        lo, hi = self.domain.float_box
        return box_evaluator({s: (a, b) for s, a, b in zip(self.domain.symbols, lo, hi)})

    def _converges(self) -> Result:
        D = self.domain
        g = self.spec.guarantees
        assert D is not None and g is not None
        claim = "tree convergence"
        safety = next((c for c in self.report.checks if c.key == "tree-safety"), None)
        if safety is None or safety.verdict is not Verdict.PROVED:
            return assumed_unknown(claim, "needs B₀ proved invariant under the tree (tree-safety)")
        if g.goal is None:
            return assumed_unknown(claim, "name the goal region: guarantees.goal")
        B0, goal = self.start_set(), self.region(g.goal)
        contracts = {c.key[4:]: c for c in self.report.checks if c.key.startswith("fts:")}
        nodes: dict[str, Any] = {}
        for leaf in self.compiled.partition:
            regions = self.operating_region(leaf)
            if regions is None:
                return assumed_unknown(claim, f"{leaf.node.name}: too many switching bits to enumerate")
            omega = sp.And(regions[0], B0)
            if has_jump(omega):
                return assumed_unknown(claim, f"the operating region of {leaf.node.name} is defined with a jump "
                                       "(sign, Piecewise, a wrap): its closure, where handovers happen, is not bounded")
            if is_empty(omega, D, seed=self.seed, max_boxes=20_000, deadline=5.0).verdict is Verdict.PROVED:
                continue  # never active in B₀
            nodes[leaf.node.name] = (leaf, omega)
        tau: dict[str, float] = {}
        edges: dict[str, dict[str, Any]] = {}
        for name, (leaf, omega) in nodes.items():
            node = leaf.node
            if node.kind == "condition":
                inside = subset(omega, goal, D, seed=self.seed, max_boxes=50_000, deadline=10.0)
                if inside.verdict is not Verdict.PROVED:
                    return Result(claim, Verdict.UNKNOWN, "leaf graph",
                                  detail=f"the condition {name} can end the tick outside the goal (nothing runs there)",
                                  counterexample=inside.counterexample)
                continue
            contract = contracts.get(name)
            if contract is None or contract.verdict is not Verdict.PROVED:
                why = "has no fts contract" if contract is None else f"its fts contract is {contract.verdict.value}"
                return Result(claim, Verdict.UNKNOWN, "leaf graph", detail=f"leaf {name} {why}: nothing bounds "
                              "how long it stays active")
            assert node.fts is not None and node.success is not None
            B = node.fts.start.predicate
            covered = subset(omega, B, D, seed=self.seed, max_boxes=50_000, deadline=10.0)
            if covered.verdict is not Verdict.PROVED:
                return Result(claim, Verdict.REFUTED if covered.verdict is Verdict.REFUTED else Verdict.UNKNOWN,
                              "leaf graph: coverage", counterexample=covered.counterexample,
                              detail=f"leaf {name} can be active outside its contract's B (Ω ∩ B₀ ⊄ B)")
            success = node.success
            S = (sp.Or(success.inner.predicate, success.outer.predicate) if isinstance(success, SwitchingRegion)
                 else success.predicate)
            ends = subset(sp.And(omega, S), goal, D, seed=self.seed, max_boxes=50_000, deadline=10.0)
            if ends.verdict is not Verdict.PROVED:
                return Result(claim, Verdict.UNKNOWN, "leaf graph",
                              detail=f"leaf {name} can succeed, ending the tree, outside the goal")
            tau[name] = contract.result.extra["tau"]
            edges[name] = {}
            for other, (leaf_j, omega_j) in nodes.items():
                if other == name:
                    continue
                found = nonempty(self._handover(B, leaf_j, omega_j, B0), D, seed=self.seed, max_boxes=20_000,
                                 deadline=5.0)
                if found.verdict is not Verdict.REFUTED:  # not proved empty: an edge
                    edges[name][other] = found.witness
        cycle = _cycle(edges)
        if cycle is not None:
            witnesses = "; ".join(f"{a} → {b} at {_point(edges[a][b])}" for a, b in zip(cycle, cycle[1:]))
            return Result(claim, Verdict.UNKNOWN, "leaf graph",
                          detail=f"the leaves can hand over in a cycle {' → '.join(cycle)} ({witnesses})",
                          extra={"cycle": cycle})
        tau0, path = _longest_path(edges, tau)
        # The parts' own scope carries over: an invariance that holds while a coordinate stays in
        # the domain makes the whole claim hold under the same condition.
        scopes = sorted({part for c in [safety, *(contracts[n] for n in tau)]
                         for part in c.result.detail.split("; ") if part.startswith("holds while")})
        scope = f"; {'; '.join(scopes)}" if scopes else ""
        return Result(claim, Verdict.PROVED, "leaf graph: coverage, contracts, acyclic handovers",
                      detail=f"τ₀ ≤ {tau0:.4g} s along {' → '.join(path)}; edges "
                             + ", ".join(f"{a} → {b}" for a in edges for b in edges[a]) + scope,
                      extra={"tau0": tau0, "path": path})


def _handover_points(B: Any, omega_j: Any, B0: Any, constraints: list[Any] | None, f_j: dict[Any, Any] | None
                     ) -> Any:
    """Where leaf i (confined to B) can hand over to j.

    At a handover at x*, x* ∈ B (closed, invariant under i) and x* ∈ cl(Ω_j). Either Ω_j meets B,
    or x* lies on a face b_k = 0 of B and the solution enters Ω_j ⊆ Bᶜ from there under j's field,
    which needs ∇b_k · f_j ≤ 0 at x* (were it > 0 the state would move into B, away from Ω_j).
    Without constraints or a field, every point of B ∩ cl(Ω_j) counts.
    """
    closure = closure_superset(omega_j)
    if constraints is None or not f_j:
        return sp.And(B, closure, B0)
    faces = [sp.And(sp.Eq(b, 0), lie_derivative(b, f_j) <= 0) for b in constraints]
    return sp.And(B0, sp.Or(sp.And(B, omega_j), sp.And(B, closure, sp.Or(*faces))))


def _point(witness: dict[str, Any] | None) -> str:
    if not witness:
        return "a state not proved absent"
    return ", ".join(f"{k}={float(v):.4g}" for k, v in witness.items())


def _cycle(edges: dict[str, dict[str, Any]]) -> list[str] | None:
    """A cycle among the action leaves (conditions are sinks), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(a: str) -> list[str] | None:
        state[a] = 1
        stack.append(a)
        for b in edges.get(a, {}):
            if b not in edges:
                continue
            if state.get(b) == 1:
                return stack[stack.index(b):] + [b]
            if b not in state:
                found = visit(b)
                if found:
                    return found
        stack.pop()
        state[a] = 2
        return None

    for a in edges:
        if a not in state:
            found = visit(a)
            if found:
                return found
    return None


def _longest_path(edges: dict[str, dict[str, Any]], tau: dict[str, float]) -> tuple[float, list[str]]:
    best: dict[str, tuple[float, list[str]]] = {}

    def longest(a: str) -> tuple[float, list[str]]:
        if a not in best:
            tails = [longest(b) for b in edges[a] if b in edges]
            tail = max(tails, key=lambda t: t[0]) if tails else (0.0, [])
            best[a] = (tau[a] + tail[0], [a] + tail[1])
        return best[a]

    return max((longest(a) for a in edges), key=lambda t: t[0], default=(0.0, []))
