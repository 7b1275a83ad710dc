"""The region compiler against the paper's derivation and against ticking, for any tree."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from btlang.regions.dispatch import Dispatcher
from btlang.regions.formula import evaluate_formula
from btlang.regions import compile_tree
from btlang.regions.render import parse_region, regions_json
from btlang.regions.semantics import Status, TickWalker, tick
from btlang.lang.spec import load_spec

from conftest import DATA, SPECS
from helpers import spec_from_data, system

S1, C, G, O = sp.symbols("S1 C G O")
R1, F1, R3, S3, F3, S4, R4, F4 = sp.symbols("R1 F1 R3 S3 F3 S4 R4 F4")


@pytest.fixture(params=["pendulum_paper.yaml", "pendulum_paper.bt"], scope="module")
def paper(request):
    return compile_tree(load_spec(SPECS / request.param))


def test_paper_numbering(paper) -> None:
    assert [(r.id, r.node.name) for r in paper.nodes] == [
        (0, "sequence0"), (1, "safety"), (2, "fallback2"), (3, "high_cost"), (4, "data_driven"),
        (5, "model_based")]


def test_paper_influence_regions(paper) -> None:
    infl = {r.id: r.influence for r in paper.nodes}
    assert infl[0] == sp.true and infl[1] == sp.true
    assert infl[2] == S1 and infl[3] == S1
    assert infl[4] == sp.And(S1, F3)
    assert infl[5] == sp.And(S1, sp.Or(S3, sp.And(F3, S4)))


def test_paper_pathways(paper) -> None:
    assert paper.success_pathway == [0, 5]
    assert paper.failure_pathway == [0, 1, 2, 4, 5]


def test_paper_operating_regions_before_simplification(paper) -> None:
    om = {r.id: r.omega_metadata for r in paper.leaves}
    assert om[1] == sp.Or(R1, F1)
    assert om[3] == sp.And(S1, R3)
    assert om[4] == sp.And(S1, F3, sp.Or(R4, F4))
    assert om[5] == sp.And(S1, sp.Or(S3, sp.And(F3, S4)))


def test_paper_operating_regions_final(paper) -> None:
    om = {r.id: r.omega for r in paper.leaves}
    assert om[1] == sp.Not(S1)                          # Ω1 = S1ᶜ
    assert om[4] == sp.And(S1, sp.Not(C), sp.Not(G))    # Ω4 = S1 ∩ (C ∪ G)ᶜ (De Morgan form)
    assert om[5] == sp.And(S1, sp.Or(C, G))             # Ω5 = S1 ∩ (C ∪ G)
    assert om[3] == sp.false                            # Ω3 = ∅
    assert [r.id for r in paper.partition] == [1, 4, 5]
    assert any("leaf high_cost never executes its controller" in w for w in paper.warnings)


def test_paper_regions_golden(paper) -> None:
    golden = json.loads((DATA / "golden" / "pendulum_paper.regions.json").read_text())
    assert regions_json(paper) == golden


def test_json_regions_parse_back(paper_compiled) -> None:
    data = regions_json(paper_compiled)
    for node in data["nodes"]:
        r = paper_compiled.by_id(node["id"])
        assert parse_region(paper_compiled, node["omega"]["abstract"]) == r.omega
        assert parse_region(paper_compiled, node["omega"]["metadata"]) == r.omega_metadata
        concrete = parse_region(paper_compiled, node["omega"]["concrete"])
        assert concrete == paper_compiled.concrete(r.omega)


# --- any tree: abstract statuses -------------------------------------------------------------
@st.composite
def trees(draw: st.DrawFn, predicates: st.SearchStrategy[str], max_depth: int = 5) -> dict:
    counter = [0]

    def node(depth: int) -> dict:
        counter[0] += 1
        name = f"n{counter[0]}"
        leaf_only = depth >= max_depth or counter[0] > 40
        kind = draw(st.sampled_from(["action", "condition"] if leaf_only else
                                    ["action", "condition", "sequence", "fallback", "sequence", "fallback"]))
        if kind in ("sequence", "fallback"):
            return {kind: [node(depth + 1) for _ in range(draw(st.integers(1, 5)))]}
        if kind == "condition":
            return {"condition": name, "success": draw(predicates)}
        out = {"action": name, "controller": "c", "success": draw(predicates)}
        if draw(st.booleans()):
            out["failure"] = draw(predicates)
        return out

    return node(0)


def _leaf_choices(spec) -> list[tuple]:
    choices = []
    for leaf in spec.leaves:
        if leaf.kind == "condition":
            choices.append((Status.SUCCESS, Status.FAILURE))
        elif leaf.failure.predicate is sp.false:
            choices.append((Status.RUNNING, Status.SUCCESS))
        else:
            choices.append((Status.RUNNING, Status.SUCCESS, Status.FAILURE))
    return choices


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees(st.just("x > 0")), st.integers(0, 2**32 - 1))
def test_ticking_picks_the_unique_leaf_whose_omega_holds(tree: dict, seed: int) -> None:
    _ticking_picks_the_unique_leaf(tree, seed)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees(st.just("x > 0")), st.integers(0, 2**32 - 1))
def test_ticking_picks_the_unique_leaf_on_3000_trees(tree: dict, seed: int) -> None:
    _ticking_picks_the_unique_leaf(tree, seed)


def _ticking_picks_the_unique_leaf(tree: dict, seed: int) -> None:
    # Every leaf predicate is inline, so every leaf has atoms of its own (S_i, Q_i).
    spec = spec_from_data({"btlang": 1, "system": system({"x": {}}), "controllers": {"c": "0"},
                           "tree": tree})
    compiled = compile_tree(spec)
    rng = np.random.default_rng(seed)
    points = 64
    choices = _leaf_choices(spec)
    statuses = [[c[k] for k in rng.integers(0, len(c), points)] for c in choices]
    masks: dict[sp.Symbol, np.ndarray] = {}
    meta: dict[sp.Symbol, np.ndarray] = {}
    for leaf, column in zip(spec.leaves, statuses):
        la = compiled.leaf_atoms[leaf.id]
        col = np.array([s.value for s in column])
        meta[la.R], meta[la.S], meta[la.F] = col == "R", col == "S", col == "F"
        if isinstance(la.success, sp.Symbol):
            masks[la.success] = col == "S"
        # F_i = Q_i ∖ S_i (success first): the raw failure atom Q_i holds where the status is F.
        raw_failure = la.failure.atoms(sp.Symbol) - {la.success}
        if len(raw_failure) == 1:
            masks[next(iter(raw_failure))] = col == "F"
    masks.update(meta)  # large trees keep some regions as derived (metadata symbols, shared names)
    ids = [r.id for r in compiled.nodes]
    omega = dict(zip(ids, compiled.shared.evaluate([r.omega for r in compiled.nodes], masks, points)))
    # The full expansions, evaluated without the shared names: the same regions.
    cache: dict = {}
    omega_meta = {r.id: evaluate_formula(r.omega_metadata, meta, cache, points) for r in compiled.nodes}
    leaf_ids = [leaf.id for leaf in spec.leaves]
    stacked = np.stack([omega[i] for i in leaf_ids], axis=1)
    assert (stacked.sum(axis=1) == 1).all(), "leaf Ω's must be pairwise disjoint and cover"
    for p in range(points):
        by_leaf = {leaf.id: statuses[k][p] for k, leaf in enumerate(spec.leaves)}
        _, active = tick(spec.root, lambda leaf: by_leaf[leaf.id])
        assert omega[active.id][p] and omega_meta[active.id][p]
    for r in compiled.nodes:
        if not r.node.is_leaf:
            union = np.logical_or.reduce([omega[c.id] for c in r.node.children])
            assert (omega[r.id] == union).all()


# --- any tree: concrete predicates over a 2-D state space --------------------------------------
_half_planes = st.tuples(st.integers(-3, 3), st.integers(-3, 3), st.integers(-2, 2)).map(
    lambda t: f"{t[0]}*x1 + {t[1]}*x2 > {t[2]}/2")


@st.composite
def disjoint_trees(draw: st.DrawFn) -> dict:
    tree = draw(trees(_half_planes, max_depth=4))

    def fix(node: dict) -> None:
        # Make each action's failure region disjoint from its success region.
        for kind in ("sequence", "fallback"):
            for child in node.get(kind, []):
                fix(child)
        if "action" in node and "failure" in node:
            node["failure"] = f"not ({node['success']}) and ({node['failure']})"

    fix(tree)
    if draw(st.booleans()):
        tree = {"sequence": [{"action": "guard", "controller": "c", "failure": "x1 > 1.5",
                              "success": {"switching": {"inner": "x1**2 + x2**2 <= 0.25",
                                                        "outer": "x1**2 + x2**2 <= 1"}}}, tree]}
    return tree


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(disjoint_trees(), st.integers(0, 2**32 - 1))
def test_dispatcher_agrees_with_ticking_on_states(tree: dict, seed: int) -> None:
    _dispatcher_agrees_with_ticking(tree, seed)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(disjoint_trees(), st.integers(0, 2**32 - 1))
def test_dispatcher_agrees_with_ticking_on_many_trees(tree: dict, seed: int) -> None:
    _dispatcher_agrees_with_ticking(tree, seed)


def _dispatcher_agrees_with_ticking(tree: dict, seed: int) -> None:
    spec = spec_from_data({"btlang": 1, "system": system({"x1": {"bounds": [-2, 2]}, "x2": {"bounds": [-2, 2]}}),
                           "controllers": {"c": "0"}, "tree": tree})
    compiled = compile_tree(spec)
    dispatcher = Dispatcher(compiled)
    walker = TickWalker(spec)
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (150, 2))
    M = rng.random((150, len(spec.memory_symbols))) < 0.5
    masks = dispatcher.omega_masks(X, M)
    assert (masks.sum(axis=1) == 1).all()
    active = dispatcher.active(X, M)
    for i in range(len(X)):
        memory = {m: bool(M[i, k]) for k, m in enumerate(spec.memory_symbols)}
        assert walker.tick(X[i], memory)[1].id == active[i]


# --- the pendulum: dispatcher = tick walker on 100 000 states ----------------------------------
def _pendulum_states(n: int, rng: np.random.Generator) -> np.ndarray:
    scale = rng.choice([1.0, 0.05, 0.005], size=(n, 1))
    X = np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-25, 25, n), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(-10, 10, n), rng.uniform(0, 60, n)])
    X[:, [0, 1, 3]] *= scale
    X[: n // 50] = [0.0, 0.0, np.pi, 0.0, 0.0]  # exactly downright rest: the point S1'
    X[: n // 100, 4] = 45.0
    return X


@pytest.mark.parametrize("n", [20_000, pytest.param(100_000, marks=pytest.mark.slow)])
def test_dispatcher_agrees_with_walker_on_pendulum(n: int, paper_spec, paper_compiled) -> None:
    rng = np.random.default_rng(20261214)
    X = _pendulum_states(n, rng)
    dispatcher = Dispatcher(paper_compiled)
    walker = TickWalker(paper_spec)
    bit = paper_spec.memory_symbols[0]
    for value in (False, True):
        M = np.full((n, 1), value)
        active = dispatcher.active(X, M)
        expected = np.array([walker.tick(x, {bit: value})[1].id for x in X])
        np.testing.assert_array_equal(active, expected)
        assert set(np.unique(active)) == {1, 4, 5}


def test_memory_latches_and_drops(paper_spec, paper_compiled) -> None:
    d = Dispatcher(paper_compiled)
    walker = TickWalker(paper_spec)
    bit = paper_spec.memory_symbols[0]
    rest = np.array([[0.0, 0.0, np.pi, 0.0, 0.0]])        # in S1' → latch to outer
    far = np.array([[55.0, 0.0, np.pi, 0.0, 0.0]])        # outside S1'' → drop to inner
    middle = np.array([[1.0, 0.0, np.pi, 0.0, 0.0]])      # in S1'' \ S1' → keep
    M = d.initial_memory(rest)
    assert not M[0, 0]
    M = d.update_memory(rest, M)
    assert M[0, 0] and walker.update_memory(rest[0], {bit: False})[bit]
    assert d.update_memory(middle, M)[0, 0] and not d.update_memory(middle, ~M)[0, 0]
    assert not d.update_memory(far, M)[0, 0] and not walker.update_memory(far[0], {bit: True})[bit]


def test_large_tree_compiles_without_simplifying_everything() -> None:
    rng = np.random.default_rng(3)
    counter = [0]

    def node(depth: int) -> dict:
        counter[0] += 1
        if depth >= 4 or counter[0] > 150:
            return {"action": f"a{counter[0]}", "controller": "c", "success": f"x > {rng.integers(-3, 3)}",
                    "failure": f"x < {rng.integers(-9, -4)}"}
        kind = "sequence" if depth % 2 == 0 else "fallback"
        return {kind: [node(depth + 1) for _ in range(4)]}

    spec = spec_from_data({"btlang": 1, "system": system({"x": {}}), "controllers": {"c": "0"},
                           "tree": node(0)})
    compiled = compile_tree(spec)
    assert len(compiled.nodes) > 150
    X = np.linspace(-10, 10, 2001)[:, None]
    masks = Dispatcher(compiled).omega_masks(X)
    assert (masks.sum(axis=1) == 1).all()


def test_fused_step_equals_update_then_dispatch(paper_spec, paper_compiled) -> None:
    rng = np.random.default_rng(5)
    X = _pendulum_states(20_000, rng)
    d = Dispatcher(paper_compiled)
    for value in (False, True):
        M = np.full((len(X), 1), value)
        M_fused, active = d.step(X, M)
        M_ref = d.update_memory(X, M)
        np.testing.assert_array_equal(M_fused, M_ref)
        np.testing.assert_array_equal(active, d.active(X, M_ref))


# --- one semantics where a leaf's success and failure predicates overlap ------------------------------
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees(_half_planes, max_depth=4), st.integers(0, 2**32 - 1))
def test_dispatcher_agrees_with_ticking_when_success_and_failure_overlap(tree: dict, seed: int) -> None:
    """Success is tested first (F = Q ∖ S) by the compiler as by the tick walker, whatever the
    predicates: the failure regions here are not made disjoint from the success regions."""
    _overlapping_regions_tick_alike(tree, seed)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees(_half_planes, max_depth=4), st.integers(0, 2**32 - 1))
def test_dispatcher_agrees_with_ticking_on_many_trees_whose_success_and_failure_overlap(tree: dict,
                                                                                       seed: int) -> None:
    _overlapping_regions_tick_alike(tree, seed)


def _overlapping_regions_tick_alike(tree: dict, seed: int) -> None:
    spec = spec_from_data({"btlang": 1, "system": system({"x1": {"bounds": [-2, 2]}, "x2": {"bounds": [-2, 2]}}),
                           "controllers": {"c": "0"}, "tree": tree})
    dispatcher = Dispatcher(compile_tree(spec))
    walker = TickWalker(spec)
    X = np.random.default_rng(seed).uniform(-2, 2, (150, 2))
    M = np.zeros((150, len(spec.memory_symbols)), dtype=bool)
    assert (dispatcher.omega_masks(X, M).sum(axis=1) == 1).all()
    active = dispatcher.active(X, M)
    for i in range(len(X)):
        assert walker.tick(X[i], {})[1].id == active[i]


def test_the_issue_example_success_wins_in_the_dispatcher_and_in_regions() -> None:
    """Fal[a0 (success g > 1, failure z < -1), a1] at z = -2, g = 2: a0 has succeeded, so the
    fallback returns success with a0 active — not a1."""
    spec = spec_from_data({"btlang": 1, "system": system({"z": {"bounds": [-5, 5]}, "g": {"bounds": [-5, 5]}}),
                           "controllers": {"c": "0"},
                           "tree": {"fallback": [{"action": "a0", "controller": "c", "success": "g > 1",
                                                  "failure": "z < -1"},
                                                 {"action": "a1", "controller": "c", "success": "g > 2"}]}})
    compiled = compile_tree(spec)
    x = np.array([[-2.0, 2.0]])
    active = Dispatcher(compiled).active(x, np.zeros((1, 0), dtype=bool))[0]
    assert active == spec.node("a0").id == TickWalker(spec).tick(x[0], {})[1].id
    a1 = next(r for r in compiled.partition if r.node.name == "a1")
    assert compiled.concrete(a1.omega).subs({spec.states["z"].symbol: -2, spec.states["g"].symbol: 2}) is sp.false


# --- big trees: shared subexpressions, no hang on many leaves naming few regions ----------------------
def _big(nodes: int, shared: tuple[str, ...] = (), seed: int = 1):
    from helpers import sized_tree

    data = {"btlang": 1, "system": system({"x1": {}, "x2": {}}), "controllers": {"c": "0"},
            "tree": sized_tree(nodes, np.random.default_rng(seed), shared)}
    if shared:
        data["regions"] = {"A": "x1 > 0", "B": "x2 > 1"}
    return data, spec_from_data(data)


@pytest.mark.parametrize("shared", [(), ("A", "B")], ids=["own atoms", "two shared regions"])
def test_a_thousand_node_tree_compiles_to_a_linear_dag_and_partitions_the_states(shared) -> None:
    _, spec = _big(1000, shared)
    assert len(spec.nodes) == 1000
    compiled = compile_tree(spec)
    # Hash-consing: a handful of names per node (𝔖, 𝔉, ℜ, I, the prefix chain, Ω), never the
    # expansions; every definition refers to earlier names only.
    shared_regions = compiled.shared
    assert len(shared_regions.definitions) <= 6 * len(spec.nodes)
    assert max(len(d.args) for d in shared_regions.definitions.values()) <= 6
    for name, definition in shared_regions.definitions.items():
        assert all(shared_regions.order[s] < shared_regions.order[name]
                   for s in definition.free_symbols if s in shared_regions.definitions)
    # The leaves' Ω's partition the plane, evaluated through the names at random states.
    X = np.random.default_rng(0).uniform(-10, 10, (2000, 2))
    masks = Dispatcher(compiled).omega_masks(X)
    assert (masks.sum(axis=1) == 1).all()


def test_the_names_stand_for_the_full_expansions() -> None:
    # A tree small enough to expand: each node's Ω through the names equals its expansion, on
    # every assignment of the leaves' metadata.
    _, spec = _big(40)
    compiled = compile_tree(spec)
    assert compiled.shared.definitions, "a 40-node tree shares subexpressions"
    symbols = compiled.leaf_symbols_in([r.omega_ref for r in compiled.nodes])
    rng = np.random.default_rng(3)
    masks = {s: rng.random(256) < 0.5 for s in symbols}
    through_names = compiled.shared.evaluate([r.omega_ref for r in compiled.nodes], masks, 256)
    cache: dict = {}
    for r, value in zip(compiled.nodes, through_names):
        assert (evaluate_formula(r.omega_metadata, masks, cache, 256) == value).all()
        assert not (r.omega_metadata.free_symbols & set(compiled.shared.definitions))


def test_regions_output_is_linear_in_the_tree_and_names_what_it_shares(tmp_path) -> None:
    import re

    import yaml

    from btlang.cli import main

    sizes = {}
    for nodes in (100, 400):
        data, _ = _big(nodes)
        path = tmp_path / f"big{nodes}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        out, err = __import__("io").StringIO(), __import__("io").StringIO()
        assert main(["regions", str(path)], out, err) == 0, err.getvalue()
        text = out.getvalue()
        sizes[nodes] = len(text)
        defined = set(re.findall(r"^  (\w+) = ", text, flags=re.M))
        assert "shared subexpressions" in text and defined
        used = set(re.findall(r"\b((?:[SFRI]|Omega|P)\d+(?:_\d+)?_*)\b", text))
        leaf_symbols = {f"{k}{leaf.id}" for leaf in spec_from_data(data).leaves for k in "SFRQ"}
        assert used - leaf_symbols <= defined, "every name printed is defined once"
    assert sizes[400] / 400 < 1.6 * sizes[100] / 100, sizes


def test_json_regions_of_a_big_tree_carry_the_shared_definitions() -> None:
    _, spec = _big(300)
    data = regions_json(compile_tree(spec))
    assert set(data["shared"]) == {"metadata", "abstract", "concrete"}
    assert data["shared"]["metadata"]
    for node in data["nodes"]:
        for name in re.findall(r"\b(?:Omega|P)\d+\w*|\bI\d+\b", node["omega"]["metadata"]):
            assert name in data["shared"]["metadata"]


def test_json_regions_of_a_big_tree_parse_back_to_the_compiled_regions() -> None:
    from btlang.regions.render import INLINE_NODES

    _, spec = _big(120)
    compiled = compile_tree(spec)
    data = regions_json(compiled)
    for node, r in zip(data["nodes"], compiled.nodes):
        assert parse_region(compiled, node["omega"]["abstract"]) == compiled.shared.inline(r.omega, INLINE_NODES)
        assert parse_region(compiled, node["influence"]["metadata"]) == compiled.shared.inline(r.influence_ref,
                                                                                                INLINE_NODES)
    for name, text in data["shared"]["metadata"].items():
        sym = next(s for s in compiled.shared.definitions if str(s) == name)
        assert parse_region(compiled, text) == compiled.shared.inline(compiled.shared.definitions[sym], INLINE_NODES)
