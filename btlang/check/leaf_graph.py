"""Convergence of any tree from its leaves' contracts: the leaf graph (docs/checks.md).

Setting: B₀ is proved invariant under the tree (:mod:`.tree_safety`), so the state never leaves
it. The leaves of the partition P that can be active in B₀ are the candidates; their operating
regions are refined by the switching bits in force (:class:`.activity.Bits`).

1. **Clocks** (:mod:`.clocks`): a leaf active only where a clock is below a threshold is never
   active after time T; it drops out of the graph and T is added to τ₀.
2. A **condition** of P runs nothing: where it can be active the tree must have reached its goal.
3. Every other action needs an **activity** (:class:`.activity.Activity`, from a contract proved
   or tested): from its entry set, the leaf's own solution stays in W until it reaches its target
   (or leaves W, for an activity bound), within τ. At the target the leaf is inactive or the goal
   is reached (checked).
4. **Entries are covered**: every state where an action can start its turn lies in the entry set
   of one of its activities (or in the goal): states of its region at t = 0, and the handover
   states from every leaf — the closure of W ∩ Ω_i ∩ Ω_j, with the bit changes a handover can
   carry (a bit latches only in S', drops only outside S' ∪ S'').
5. **Edges** (i, a) → (j, b) where activity a of i can hand over to j and b covers those states:
   Ω_j ∩ W, or a face of W that j's field does not point into (see :func:`_handover_points`), or
   a bit change. A superset of the real successors, so sound.

If the graph of the activities reachable from the entries is acyclic, each is passed at most once
after T, so the goal is reached within τ₀ = T + the longest path's Σ τ. A cycle leaves the verdict
unknown, reported with a witness state for each edge; so does a leaf without an activity. The
verdict is *tested* when a part it rests on is tested. The argument is for solutions with
finitely many switches on bounded intervals (the tick interpreter's, Carathéodory solutions); a
sliding mode along a switching surface is not covered.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import sympy as sp

from btlang.check.activity import Activity, Assignment, Bits
from btlang.check.clocks import ClockBound, clock_bound, clocks
from btlang.check.closure import closure_superset, has_jump
from btlang.check.context import MAX_CHECK_REGION_NODES, CheckContext
from btlang.check.facts import SafetyFacts, Stage
from btlang.check.graph import find_cycle, longest_path, point_text, reachable
from btlang.check.handovers import handover_points
from btlang.check.report import assumed_unknown
from btlang.check.sampled_safety import SampledTreeSafety, leaf_at_tick, period_bounds
from btlang.regions import NodeRegions
from btlang.regions.constraints import as_constraints, relaxed
from region_checker import Result, Verdict, disjoint, inherit, is_empty, nonempty, subset
from region_checker.regularity import irregularity
from region_checker.scope import discharge_kept

GRAPH_BITS = 3  # pairs of bit values per handover grow as 4^n
Node = tuple[str, int]  # (leaf, index of its activity)


@dataclass
class _Edge:
    points: Any  # every state where the handover can happen (closures): what an entry must cover
    narrow: Any  # empty only if there is no handover
    checked: bool = False
    witness: dict[str, Any] | None = None


@dataclass
class _Leaf:
    node: NodeRegions
    regions: dict[Assignment, Any]  # Ω_i ∩ B₀ under each bit value in force, where not proved empty

    @property
    def name(self) -> str:
        return self.node.node.name

    @property
    def anywhere(self) -> Any:
        return sp.Or(*self.regions.values())


class _Stop(Exception):
    """What stops the proof: the result to report."""

    def __init__(self, result: Result):
        self.result = result


class LeafGraph(Stage):
    """The tree reaches its goal from B₀ within τ₀, composed from the leaves' activities: those
    the contracts and the template's Assumption 3 establish, on B₀ proved invariant by the
    tree-safety stage."""

    def __init__(self, ctx: CheckContext, safety: SafetyFacts, activities: Sequence[Activity]) -> None:
        super().__init__(ctx)
        self.safety = safety
        self.activities = tuple(activities)

    def run(self) -> None:
        g = self.ctx.spec.guarantees
        # Convergence is claimed by naming a goal; a spec that names only the unsafe region
        # claims safety alone.
        if g is None or self.ctx.domain is None or g.goal is None:
            return
        title = "the tree reaches its goal from B₀ within τ₀ (leaf graph of the contracts)"
        reference = "sequential composition (docs/checks.md)"
        if g.unsafe is None:
            # A named goal is a claim: left unchecked, it must not let "guarantees hold" through.
            self.ctx.report.add("tree-convergence", title, reference, assumed_unknown(
                "tree convergence", "the leaf graph is built on a start set proved invariant under "
                "the tree, which needs guarantees.unsafe: name the region the tree must avoid"))
            return
        self._sampled = self.ctx.spec.period is not None
        if self._sampled:
            title = (f"the tree ticked every {self.ctx.spec.period:g} s reaches its goal from B₀ within τ₀ (leaf graph "
                     "of the contracts, over ticks)")
        try:
            result = self._converges()
        except _Stop as stop:
            result = stop.result
        self.ctx.report.add("tree-convergence", title, reference, result,
                            reading="sampled" if self._sampled else "any")
        if result.verdict.passes:
            self.ctx.report.bounds["tau0"] = result.extra["tau0"]

    # --- small proofs ------------------------------------------------------------------------
    # Every set claim the graph rests on is proved over the domain box: each predicate is logged
    # in ``_read``, and the verdict is scoped by all of them (a coordinate they read and that B₀
    # does not keep inside the box is an assumption of the verdict).
    def _empty(self, p: Any, max_boxes: int = 20_000, deadline: float = 5.0) -> bool:
        assert self.ctx.domain is not None
        self._read.append(p)
        return is_empty(p, self.ctx.domain, seed=self.ctx.seed, max_boxes=max_boxes, deadline=deadline).verdict \
            is Verdict.PROVED

    def _subset(self, a: Any, b: Any) -> Result:
        assert self.ctx.domain is not None
        self._read += [a, b]
        return subset(a, b, self.ctx.domain, seed=self.ctx.seed, max_boxes=50_000, deadline=10.0)

    def _closure(self, p: Any) -> Any:
        if p not in self._closures:
            self._closures[p] = closure_superset(p, self.ctx.domain_box)
        return self._closures[p]

    # --- the graph ---------------------------------------------------------------------------
    def _converges(self) -> Result:
        g = self.ctx.spec.guarantees
        assert self.ctx.domain is not None and g is not None
        claim = "tree convergence"
        safety = self.safety.tree_safety
        if safety is None or not safety.verdict.passes:
            return assumed_unknown(claim, "needs B₀ proved invariant under the tree (tree-safety)")
        if g.goal is None:
            return assumed_unknown(claim, "name the goal region: guarantees.goal")
        large = [(lf.node.name, size) for lf in self.ctx.compiled.partition if (size := self.ctx.region_too_large(lf))]
        if large:
            name, size = max(large, key=lambda item: item[1])
            return assumed_unknown(claim, f"{len(large)} operating regions are too large to compose ({name}'s has "
                                          f"{size:,} nodes written out, the limit is {MAX_CHECK_REGION_NODES}): "
                                          "split the tree into subtrees checked on their own")
        # Tree safety proves {h ≥ 0} invariant: B₀ with strict inequalities relaxed. The graph is
        # built on that set, so a state on the boundary of a strict B₀ is not lost.
        self._B0 = relaxed(self.ctx.start_set())
        self._goal, self._bits = self.ctx.region(g.goal), Bits(self.ctx.spec)
        self._closures: dict[Any, Any] = {}
        self._read: list[Any] = [self._B0]
        self._tick_kept: dict[tuple[str, Any], list[Any]] = {}
        self._tick_proofs: list[Result] = []  # the one-tick constraints the sampled handovers rest on
        if len(self._bits) > GRAPH_BITS:
            return assumed_unknown(claim, f"more than {GRAPH_BITS} switching bits")
        leaves = self._leaves()
        clock_list = clocks(self.ctx.spec, self.ctx.domain)
        every_region = [self.ctx.compiled.concrete(lf.node.omega) for lf in leaves.values()]
        clocked: dict[str, ClockBound] = {}
        for name, lf in leaves.items():
            if lf.node.node.kind == "action":
                bound = clock_bound(lf.anywhere, every_region, clock_list, self.ctx.domain, self.ctx.seed)
                if bound is not None:
                    clocked[name] = bound
        for lf in leaves.values():
            if lf.node.node.kind == "condition":
                inside = self._subset(lf.anywhere, self._goal)
                if inside.verdict is not Verdict.PROVED:
                    raise _Stop(Result(claim, Verdict.UNKNOWN, "leaf graph", counterexample=inside.counterexample,
                                       detail=f"the condition {lf.name} can end the tick outside the goal "
                                              "(nothing runs there)"))
        actions = {n: lf for n, lf in leaves.items() if lf.node.node.kind == "action" and n not in clocked}
        self._activities = {n: self._usable(lf) for n, lf in actions.items()}
        # Entries: each action's region at t = 0, and handovers from the clocked leaves (before T).
        sources: set[Node] = set()
        for name, lf in actions.items():
            for m, region in lf.regions.items():
                sources |= {(name, k) for k in self._cover(lf, sp.And(region, self._bits.initially(m)),
                                                           "at the start")}
            for other in clocked:
                for points in self._handovers(leaves[other], sp.true, True, lf):
                    sources |= {(name, k) for k in self._cover(lf, points[0], f"from {other}")}
        # Edges are kept until a cycle needs them gone: proving a handover impossible (or inside the
        # goal) costs a search each, so it is spent only on the edges of a cycle, or on an edge whose
        # entry no activity covers.
        edges: dict[Node, dict[Node, _Edge]] = {}
        todo = sorted(sources)
        while todo:
            node = todo.pop()
            if node in edges:
                continue
            edges[node] = {}
            name, k = node
            act = self._activities[name][k]
            for other, lf in actions.items():
                if other == name:
                    continue
                for cover_points, edge_points in self._handovers(leaves[name], act.within, act.exits, lf):
                    edge = _Edge(cover_points, edge_points)
                    try:
                        targets = self._cover(lf, cover_points, f"from {self._label(node)}")
                    except _Stop:
                        if self._no_handover(edge):
                            continue
                        raise
                    for b in targets:
                        edges[node][(other, b)] = edge
                        todo.append((other, b))
        while (cycle := find_cycle(edges)) is not None:
            pairs = list(zip(cycle, cycle[1:]))
            gone = next(((a, b) for a, b in pairs if not edges[a][b].checked and self._no_handover(edges[a][b])),
                        None)
            if gone is None:
                break
            del edges[gone[0]][gone[1]]
        live = reachable(edges, sources)
        edges = {a: {b: e for b, e in out.items() if b in live} for a, out in edges.items() if a in live}
        result = self._verdict(claim, edges, clocked, safety)
        if result.verdict.passes:
            # The graph's set claims are proved over the domain: scoped by the invariant set.
            reads = [*self._read, self._goal, *every_region,
                     *(e for acts in self._activities.values() for a in acts for e in (a.entry, a.within, a.target)),
                     *(self.ctx.spec.dynamics[c.clock.name] for c in clocked.values())]
            result = self.ctx.scoped(result, reads, self._B0)
            # Every turn is a piece of one solution of the tree, which stays in B₀ (tree safety):
            # B₀ discharges the parts' domain assumptions for the coordinates it keeps inside.
            discharge_kept(result, self._B0, self.ctx.domain, self.ctx.seed,
                           "B₀, proved invariant under the tree, keeps it inside")
        return result

    def _no_handover(self, edge: "_Edge") -> bool:
        """Proved: no handover along this edge (none at all, or all of them inside the goal)."""
        assert self.ctx.domain is not None
        edge.checked = True
        self._read.append(edge.narrow)
        found = nonempty(edge.narrow, self.ctx.domain, seed=self.ctx.seed, max_boxes=5_000, deadline=2.0)
        edge.witness = found.witness
        if found.verdict is Verdict.REFUTED:
            return True
        return self._empty(sp.And(edge.points, sp.Not(self._goal)), max_boxes=5_000, deadline=2.0)

    def _leaves(self) -> dict[str, _Leaf]:
        out = {}
        for leaf in self.ctx.compiled.partition:
            omega = self.ctx.compiled.concrete(leaf.omega)
            regions = {}
            for m in self._bits.assignments():
                region = sp.And(self._bits.refined(omega, m), self._B0)
                if not self._empty(region):
                    regions[m] = region
            if regions:
                out[leaf.node.name] = _Leaf(leaf, regions)
        return out

    def _usable(self, lf: _Leaf) -> list[Activity]:
        """The leaf's activities, each checked to end its turn: at its target the leaf is inactive
        or the goal is reached, and an activity bound's W contains every state where it is active."""
        claim = "tree convergence"
        acts = [a for a in self.activities if a.leaf == lf.name]
        if not acts:
            raise _Stop(Result(claim, Verdict.UNKNOWN, "leaf graph", detail=f"leaf {lf.name} has no contract and no "
                               "clock bounds its operating region: nothing bounds how long it stays active"))
        for a in acts:
            if self._sampled and a.loop != "sampled":
                raise _Stop(Result(claim, Verdict.UNKNOWN, "leaf graph over ticks", detail=f"leaf {lf.name}'s "
                                   f"{a.label} is proved for the continuous-time loop only (a rate, no certificate, "
                                   "or the template's activities): nothing counts its turn in ticks"))
            if self._sampled and a.exits:
                raise _Stop(Result(claim, Verdict.UNKNOWN, "leaf graph over ticks", detail=f"leaf {lf.name}'s "
                                   f"{a.label} ends at the first tick outside B, which can lie up to a tick's motion "
                                   "beyond B: the graph does not bound where that hands over"))
            ends = self._subset(sp.And(lf.anywhere, a.target), self._goal)
            if ends.verdict is not Verdict.PROVED:
                raise _Stop(Result(claim, Verdict.UNKNOWN, "leaf graph", counterexample=ends.counterexample,
                                   detail=f"leaf {lf.name} can stay active at its target outside the goal"))
            if a.exits and self._subset(lf.anywhere, a.within).verdict is not Verdict.PROVED:
                raise _Stop(Result(claim, Verdict.UNKNOWN, "leaf graph", detail=f"{lf.name}: its activity bound "
                                   f"({a.label}) ends on leaving a set that does not contain its operating region"))
        return acts

    def _label(self, node: Node) -> str:
        name, k = node
        acts = self._activities[name]
        return name if len(acts) == 1 else f"{name} [{acts[k].label}]"

    def _cover(self, lf: _Leaf, points: Any, where: str) -> list[int]:
        """The activities of ``lf`` whose entry sets cover ``points`` (outside the goal)."""
        outside = sp.And(points, sp.Not(self._goal))
        acts = self._activities[lf.name]
        self._read += [outside, *(a.entry for a in acts)]
        if len(acts) == 1:
            covered = self._subset(outside, acts[0].entry)
            if covered.verdict is Verdict.PROVED:
                return [0]
        else:
            assert self.ctx.domain is not None
            for k, a in enumerate(acts):  # one activity covering all: fewer edges (a small budget each)
                if subset(outside, a.entry, self.ctx.domain, seed=self.ctx.seed, max_boxes=500, deadline=0.3,
                          falsify_samples=256).verdict is Verdict.PROVED:
                    return [k]
            covered = self._subset(outside, sp.Or(*[a.entry for a in acts]))
        if covered.verdict is Verdict.PROVED:
            assert self.ctx.domain is not None
            return [k for k, a in enumerate(acts) if disjoint(outside, a.entry, self.ctx.domain, seed=self.ctx.seed,
                                                               max_boxes=20_000, deadline=5.0).verdict
                    is not Verdict.PROVED]
        # Unknown, not refuted, even with a verified uncovered state: the handover set is a
        # superset of the real handovers, and an uncovered entry is no run that fails to converge.
        if self._empty(outside, max_boxes=2_000, deadline=1.0):  # all in the goal: no turn to cover
            return []
        raise _Stop(Result("tree convergence", Verdict.UNKNOWN, "leaf graph: coverage",
                           counterexample=covered.counterexample,
                           detail=f"leaf {lf.name} can become active {where} outside the start sets of its "
                                  "contracts: nothing is promised from there"))

    def _handovers(self, src: _Leaf, within: Any, exits: bool, dst: _Leaf) -> list[tuple[Any, Any]]:
        """(every state where src can hand over to dst, a smaller set that is empty only if there is
        no handover), one pair per change of the bits that the handover can carry."""
        bits, B0 = self._bits, self._B0
        cl_W = self._closure(within)
        out = []
        for m1, omega_i in src.regions.items():
            for m2, omega_j in dst.regions.items():
                if not self._can_change(within, exits, m1, m2):
                    continue
                if self._sampled:
                    # At a tick: the state is wherever the held input took it within W, in Ω_j,
                    # and need not be near Ω_i; the face argument is replaced by the constraints
                    # of Ω_i that i's held input cannot leave within a tick.
                    # Ω_j itself, not its closure: the dispatch decides Ω_j at the tick state.
                    points = sp.And(B0, cl_W, omega_j, bits.change(m1, m2, self._closure),
                                    *self._kept_over_a_tick(src, omega_i))
                    out.append((points, points))
                    continue
                points = sp.And(B0, cl_W, self._closure(omega_i), self._closure(omega_j),
                                bits.change(m1, m2, self._closure))
                narrow = points
                if m1 == m2 and not exits:
                    narrow = self._face_rule(within, src, dst, omega_j)
                out.append((points, narrow))
        return out

    def _kept_over_a_tick(self, src: _Leaf, omega_i: Any) -> list[Any]:
        """The constraints {c ≥ 0} of Ω_i (a conjunction of inequalities, relaxed) that a tick
        dispatched to i in Ω_i cannot leave: each proved by the one-tick barrier of the sampled
        safety rule with i the only leaf, dispatched where Ω_i holds. A tick state after i's turn
        satisfies all of them, so a handover to j needs Ω_j to meet them."""
        node = src.node.node
        if node.kind != "action":
            return []
        key = (src.name, omega_i)
        if key not in self._tick_kept:
            constraints = as_constraints(sp.to_nnf(omega_i)) or []
            kept = []
            for c in constraints:
                # Not refuted here (surely = false): a failure only means the constraint is not used.
                proof = SampledTreeSafety(self.ctx).invariance(
                    c >= 0, [leaf_at_tick(self.ctx, node, possible=omega_i, surely=sp.false)],
                    f"{sp.sstr(c)} ≥ 0 kept over a tick of {src.name}", "the constraint")
                if proof.verdict is Verdict.PROVED:
                    kept.append(c >= 0)
                    self._tick_proofs.append(proof)
            self._tick_kept[key] = kept
        return self._tick_kept[key]

    def _can_change(self, within: Any, exits: bool, m1: Assignment, m2: Assignment) -> bool:
        """Can a turn that stays in W carry the bits from m1 to m2?"""
        for bit, was, now in zip(self._bits.bits, m1, m2):
            if was == now:
                continue
            if now and self._empty(sp.And(self._closure(within), self._closure(bit.inner))):
                return False  # never reaches S': never latches
            if was and not exits and self._subset(within, sp.Or(bit.inner, bit.outer)).verdict is Verdict.PROVED:
                return False  # never leaves S' ∪ S'': never drops
        return True

    def _face_rule(self, within: Any, src: _Leaf, dst: _Leaf, omega_j: Any) -> Any:
        constraints = as_constraints(sp.to_nnf(within))
        if constraints is not None and any(irregularity(b, self.ctx.domain_box, allow_abs_products=True) is not None
                                           for b in constraints):
            constraints = None  # the face argument differentiates b_k: it must be C¹
        fields = []
        for lf in (src, dst):
            node = lf.node.node
            f = self.ctx.field_under(node.controller, with_cost=True) if node.kind == "action" else None
            fields.append(None if not f or any(has_jump(fx) for fx in f.values()) else f)  # continuous only
        on_faces = constraints is not None and fields[1] is not None and self._misses_interior(constraints, omega_j)
        # W may be open (a template activity's set): a turn in it ends on its closure.
        return handover_points(self._closure(within), omega_j, self._B0, constraints, fields[1], self._closure,
                                f_i=fields[0],
                                meets_interior=not on_faces)

    def _misses_interior(self, constraints: list[Any], omega_j: Any) -> bool:
        """Ω_j ∩ {b > 0} proved empty: every handover into Ω_j from a turn in W is on a face."""
        return self._empty(sp.And(*[b > 0 for b in constraints], omega_j), max_boxes=5_000, deadline=2.0)

    def _verdict(self, claim: str, edges: dict[Node, dict[Node, "_Edge"]], clocked: dict[str, ClockBound],
                 safety: Result) -> Result:
        cycle = find_cycle(edges)
        if cycle is not None:
            witnesses = "; ".join(f"{self._label(a)} → {self._label(b)} at {point_text(edges[a][b].witness)}"
                                  for a, b in zip(cycle, cycle[1:]))
            return Result(claim, Verdict.UNKNOWN, "leaf graph",
                          detail=f"the leaves can hand over in a cycle {' → '.join(self._label(n) for n in cycle)} "
                                 f"({witnesses})", extra={"cycle": [n for n, _ in cycle]})
        acts = [self._activities[n][k] for n, k in edges]
        tau = {node: self._activities[node[0]][node[1]].tau for node in edges}
        longest, path = longest_path(edges, tau)
        T = max((c.time for c in clocked.values()), default=0.0)
        if clocked and self._sampled:  # a clocked leaf dispatched at the last tick before T holds until the next
            T = float(np.nextafter(T + period_bounds(self.ctx.spec)[0], np.inf))
        tested = safety.verdict is Verdict.TESTED or any(a.verdict is Verdict.TESTED for a in acts)
        parts = [f"τ₀ ≤ {T + longest:.4g} s"]
        if clocked:
            names = ", ".join(f"{n} (while {c.clock.name} < {c.threshold})" for n, c in clocked.items())
            parts.append(f"T = {T:.4g} s by the clock, after which {names} never run")
        parts.append(f"then {' → '.join(self._label(n) for n in path) or 'no action'}")
        parts.append("edges " + (", ".join(f"{self._label(a)} → {self._label(b)}" for a in edges for b in edges[a])
                                 or "none"))
        basis = {"tree-safety": safety} | {k: r for a in acts for k, r in a.basis} | \
            {f"tick:{k}": r for k, r in enumerate(self._tick_proofs)}
        if tested:
            parts.append("tested, not proved: " + ", ".join(k for k, r in basis.items() if r.verdict is Verdict.TESTED))
        method = "leaf graph: clocks, coverage, activities, acyclic handovers" + (" (at ticks)" if self._sampled else "")
        result = Result(claim, Verdict.TESTED if tested else Verdict.PROVED, method, detail="; ".join(parts),
                        extra={"tau0": T + longest, "path": [n for n, _ in path], "T": T})
        # The parts' assumptions carry over: the claim holds only under every condition they rest on.
        return inherit(result, *basis.values())
