"""Interop: the exported BT.CPP v4 XML, and the tree run by BehaviorTree.CPP itself
(behaviortreepy) and by py_trees, against btlang's own simulator and dispatcher."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from btlang.cli import main
from btlang.interop.btcpp_xml import to_btcpp_xml
from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator
from btlang.lang.spec import load_spec

from conftest import SPECS

SHIPPED = ["pendulum.yaml", "double_integrator.yaml", "robot_door.bt", "robot_dock.bt", "undo_cycle.yaml"]


@pytest.mark.parametrize("name", SHIPPED)
def test_the_export_is_btcpp_v4_with_reactive_composites_and_a_groot2_model(name: str) -> None:
    spec = load_spec(SPECS / name)
    root = ET.fromstring(to_btcpp_xml(spec))
    assert root.tag == "root" and root.get("BTCPP_format") == "4"
    tree = root.find("BehaviorTree")
    assert tree is not None and tree.get("ID") == root.get("main_tree_to_execute")
    tags = {e.tag for e in tree.iter()} - {"BehaviorTree"}
    assert not tags & {"Sequence", "Fallback"}   # memoryless composites only
    model = root.find("TreeNodesModel")
    assert model is not None
    models = {e.get("ID"): e for e in model}
    assert set(models) == {leaf.name for leaf in spec.leaves}
    for leaf in spec.leaves:
        entry = models[leaf.name]
        assert entry.tag == ("Condition" if leaf.kind == "condition" else "Action")
        outputs = {p.get("name") for p in entry.findall("output_port")}
        assert outputs == (set(spec.inputs) if leaf.kind == "action" else set())
        assert entry.find("MetadataFields/Metadata").get("success")
    bits = [leaf for leaf in spec.leaves if getattr(leaf.success, "memory", None) is not None]
    for leaf in bits:
        ports = {p.get("name"): p for p in models[leaf.name].findall("input_port")}
        assert ports["memory"].get("default") == f"{{{leaf.name}_bit}}"


def test_export_command_writes_the_file(tmp_path: Path) -> None:
    target = tmp_path / "tree.xml"
    out, err = io.StringIO(), io.StringIO()
    assert main(["export", str(SPECS / "robot_door.bt"), "--to", "btcpp", "-o", str(target)], out, err) == 0
    assert ET.parse(target).getroot().get("BTCPP_format") == "4"


def _reference(spec, x0: np.ndarray, t_max: float):  # type: ignore[no-untyped-def]
    """simulate's trajectory at the runtime's samples: every step, or with a period every tick."""
    from btlang.sim.simulate import substeps

    res = Simulator(compile_tree(spec)).run(x0[None], t_max, 0.01, record=True)
    every = substeps(spec.period, 0.01)[0]
    return res.trace["x"][::every, 0, :], res.trace["leaf"][::every, 0]


RUNTIMES = ["btcpp", "py_trees"]


def _runtime(name: str):  # type: ignore[no-untyped-def]
    if name == "btcpp":
        pytest.importorskip("behaviortreepy")
        from btlang.interop.runtime import btcpp as module
    else:
        pytest.importorskip("py_trees")
        from btlang.interop.runtime import py_trees as module
    return module


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("name, x0, t_max", [
    ("pendulum.yaml", [0.3, 0.0, np.pi, 0.0, 0.0], 40.0),   # swing-up: safety, data_driven, model_based
    ("robot_door.bt", [-5.0, 3.0], 20.0),
])
def test_the_closed_loop_through_the_runtime_reproduces_simulate(runtime: str, name: str, x0: list, t_max: float) -> None:
    module = _runtime(runtime)
    spec = load_spec(SPECS / name)
    x0_ = np.array(x0)
    X, leaves = _reference(spec, x0_, t_max)
    run = module.run(spec, x0_, t_max)
    assert np.array_equal(run.leaf, leaves)
    assert np.abs(run.x - X).max() <= 1e-9
    assert len(set(leaves.tolist())) >= 2   # the run switches leaves: the test is not trivial


def _active_leaf_agrees(runtime: str, name: str, n: int, seed: int) -> None:
    module = _runtime(runtime)
    spec = load_spec(SPECS / name)
    compiled = compile_tree(spec)
    sim = Simulator(compiled)
    tree = module.BtcppTree(spec) if runtime == "btcpp" else module.PyTreesTree(spec)
    from btlang.check import Checker

    rng = np.random.default_rng(seed)
    checker = Checker(spec, compiled)
    # Starts where each leaf runs: anywhere safe, in S1'' (the learned and model-based leaves), in S1'.
    X = np.vstack([checker.sample(region, n // 3, seed + k) for k, region in
                   enumerate([~spec.regions["O"], spec.regions["S1_out"], spec.regions["S1_in"]])])
    X[:, [j for j, st in enumerate(spec.states.values()) if st.cost]] = rng.uniform(0, 60, (len(X), 1))
    seen: set[int] = set()
    for bit_value in (False, True):   # both values of every switching bit
        M = np.full((len(X), len(spec.memory_symbols)), bit_value)
        expected = sim.dispatcher.active(X, M)
        got = np.array([tree.tick(X[k], M[k]) for k in range(len(X))])
        assert (got == expected).all(), f"{int((got != expected).sum())} states differ (bits {bit_value})"
        seen |= set(expected.tolist())
    assert len(seen) == 3   # safety, data_driven, model_based (high_cost never runs)


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_the_active_leaf_matches_the_dispatcher_on_sampled_states(runtime: str) -> None:
    _active_leaf_agrees(runtime, "pendulum.yaml", 3000, 0)


@pytest.mark.slow
@pytest.mark.parametrize("runtime", RUNTIMES)
def test_the_active_leaf_matches_the_dispatcher_on_a_hundred_thousand_states(runtime: str) -> None:
    _active_leaf_agrees(runtime, "pendulum.yaml", 100_000, 1)   # 10⁵ states, each with both bit values


def test_the_memory_bit_is_carried_on_the_btcpp_blackboard() -> None:
    module = _runtime("btcpp")
    spec = load_spec(SPECS / "pendulum.yaml")
    tree = module.BtcppTree(spec)
    x = np.array([0.0, 0.0, np.pi, 0.0, 0.0])
    for bit in (True, False):
        tree.tick(x, np.array([bit]))
        assert tree.tree.root_blackboard().get_bool("safety_bit") is bit


def test_py_trees_renders_the_tree() -> None:
    pt = pytest.importorskip("py_trees")
    from btlang.interop.runtime.py_trees import build

    spec = load_spec(SPECS / "pendulum.yaml")
    root = build(spec)
    text = pt.display.unicode_tree(root)
    assert all(leaf.name in text for leaf in spec.leaves)
    composites = [b for b in root.iterate() if isinstance(b, pt.composites.Composite)]
    assert composites and all(c.memory is False for c in composites)


# --- import ----------------------------------------------------------------------------------------------
XML = SPECS.parent / "tests" / "data" / "btcpp"


def _import(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(["import", *argv], out, err)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name, line, col, message", [
    ("nav2_bounds_check.xml", 5, 5, "<Sequence> is not translated: BT.CPP's Sequence remembers the running child"),
    ("nav2_replanning.xml", 5, 5, "<RecoveryNode> is not translated: it retries a child"),
    ("fuzz_seed.xml", 1, 52, "<Sequence> is not translated"),
    ("subtree_cycle.xml", 11, 7, "SubTree A includes itself: A → B → A"),
    ("malformed.xml", 5, 5, "malformed XML: mismatched tag"),
])
def test_what_btlang_does_not_have_is_refused_with_a_located_reason(name: str, line: int, col: int,
                                                                   message: str, tmp_path: Path) -> None:
    target = tmp_path / "spec.yaml"
    code, out, err = _import(str(XML / name), "-o", str(target))
    assert code == 2 and "Traceback" not in err
    assert err.startswith(f"{XML / name}:{line}:{col}: "), err
    assert message in err.splitlines()[0], err
    assert not target.exists()


@pytest.mark.parametrize("depth, message", [(100_000, "larger than 1000 kB"), (20_000, "nested more than 200 deep")])
def test_deep_nesting_is_refused_quickly(depth: int, message: str, tmp_path: Path) -> None:
    path = tmp_path / "deep.xml"
    path.write_text('<root BTCPP_format="4"><BehaviorTree ID="M">' + "<ReactiveSequence>" * depth + "<Go/>"
                    + "</ReactiveSequence>" * depth + "</BehaviorTree></root>")
    code, _, err = _import(str(path))
    assert code == 2 and message in err and err.startswith(f"{path}:1:")


def test_the_reactive_part_of_a_nav2_tree_imports_with_located_todos(tmp_path: Path) -> None:
    target = tmp_path / "spec.yaml"
    code, _, err = _import(str(XML / "nav2_track_path.xml"), "-o", str(target))
    assert code == 0 and "2 leaves need their regions" in err
    text = target.read_text()
    assert "condition: IsWithinPathTrackingBounds" in text and "action: FollowPath" in text
    assert "ports: path={path}, controller_id=FollowPath" in text
    code, _, err = (lambda o, e: (main(["check", str(target)], o, e), o.getvalue(), e.getvalue()))(
        io.StringIO(), io.StringIO())
    assert code == 2 and f"{target}:" in err and "TODO" in err   # check points at the first TODO


def test_subtrees_are_inlined() -> None:
    from btlang.interop.btcpp_import import import_btcpp

    tree = import_btcpp(XML / "subtree_ok.xml").data["tree"]
    assert tree["fallback"][0] == {"condition": "AtGoal", "success": "TODO"}
    assert [c.get("condition") or c.get("action") for c in tree["fallback"][1]["sequence"]] == ["PathClear", "Drive"]


def _structure(node) -> tuple:  # type: ignore[no-untyped-def]
    if node.is_leaf:
        return (node.kind, node.name)
    return (node.kind, node.name, tuple(_structure(c) for c in node.children))


def _sidecar(spec) -> dict:  # type: ignore[no-untyped-def]
    """What a user would keep next to the XML: the spec without its tree, and each leaf's regions."""
    import yaml as _yaml

    doc = _yaml.safe_load(spec.source.source_map.file and Path(spec.source.source_map.file).read_text()) \
        if spec.source.source_map.file.endswith(".yaml") else None
    assert doc is not None
    leaves = {}

    def walk(node: dict) -> None:
        for kind in ("sequence", "fallback"):
            for child in node.get(kind, []):
                walk(child)
        name = node.get("action") or node.get("condition")
        if name:
            leaves[name] = {k: node[k] for k in ("success", "failure", "controller") if k in node}

    walk(doc["tree"])
    return {k: v for k, v in doc.items() if k not in ("tree", "btlang")} | {"leaves": leaves}


def test_export_then_import_with_a_sidecar_gives_back_the_pendulum_spec(tmp_path: Path) -> None:
    import yaml as _yaml

    from btlang.interop.btcpp_import import import_btcpp, to_yaml

    spec = load_spec(SPECS / "pendulum.yaml")
    xml_path, side = tmp_path / "tree.xml", tmp_path / "side.yaml"
    xml_path.write_text(to_btcpp_xml(spec))
    side.write_text(_yaml.safe_dump(_sidecar(spec), sort_keys=False))
    (tmp_path / "pendulum").symlink_to(SPECS / "pendulum")   # the mlp path is relative to the spec
    out = tmp_path / "back.yaml"
    out.write_text(to_yaml(import_btcpp(xml_path, side), str(xml_path)))
    back = load_spec(out)
    assert _structure(back.root) == _structure(spec.root)
    for a, b in zip(spec.leaves, back.leaves):
        assert (a.controller, a.kind) == (b.controller, b.kind)
        assert sp_equal(a.success, b.success)


def sp_equal(a, b) -> bool:  # type: ignore[no-untyped-def]
    return str(getattr(a, "predicate", a)) == str(getattr(b, "predicate", b)) or repr(a) == repr(b)


from hypothesis import HealthCheck, given, settings  # noqa: E402

from helpers import spec_from_data, system  # noqa: E402
from test_regions import _half_planes, trees  # noqa: E402


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=trees(_half_planes, max_depth=4))
def test_export_then_import_keeps_the_structure_and_names_of_random_trees(tree: dict, tmp_path_factory) -> None:  # type: ignore[no-untyped-def]
    from btlang.interop.btcpp_import import import_btcpp

    spec = spec_from_data({"btlang": 1, "system": system({"x1": {"bounds": [-2, 2]}, "x2": {"bounds": [-2, 2]}}),
                           "controllers": {"c": "0"}, "tree": tree})
    path = tmp_path_factory.mktemp("rt") / "tree.xml"
    path.write_text(to_btcpp_xml(spec))
    data = import_btcpp(path).data
    data["controllers"] = {name: "0" for name in data.get("controllers", {})}
    back = spec_from_data(_fill_todo(data))
    assert _structure(back.root) == _structure(spec.root)


def _fill_todo(data: dict) -> dict:
    """Replace the importer's TODO regions by a constant, so the skeleton resolves."""
    data["system"] = system({"x1": {"bounds": [-2, 2]}, "x2": {"bounds": [-2, 2]}})

    def walk(node: dict) -> None:
        for kind in ("sequence", "fallback"):
            for child in node.get(kind, []):
                walk(child)
        if node.get("success") == "TODO":
            node["success"] = "x1 > 0"

    walk(data["tree"])
    return data


def test_py_trees_own_xml_loader_reads_the_export_and_ticks_like_btlang(tmp_path: Path) -> None:
    pytest.importorskip("py_trees")
    import warnings

    from btlang.interop.runtime.py_trees import PyTreesTree

    spec = load_spec(SPECS / "pendulum.yaml")
    path = tmp_path / "pendulum.xml"
    path.write_text(to_btcpp_xml(spec))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # py_trees' global port registry: re-registration
        tree = PyTreesTree(spec, xml=str(path))
    sim = Simulator(compile_tree(spec))
    from btlang.check import Checker

    X = np.vstack([Checker(spec).sample(spec.regions[r], 300, 1) for r in ("S1_out", "S1_in")])
    for bit in (False, True):
        M = np.full((len(X), 1), bit)
        assert [tree.tick(X[k], M[k]) for k in range(len(X))] == sim.dispatcher.active(X, M).tolist()
