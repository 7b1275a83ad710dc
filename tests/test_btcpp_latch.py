"""The exported tree latching its own memory bits in BehaviorTree.CPP (``--latch tree``), and its
ports wired to blackboard entries (``--ports``).

Truth is btlang's dispatcher (the latch rule of docs/semantics.md, vectorised); BT.CPP runs the
XML with its own RunOnce, Fallback, Script and ScriptCondition nodes, and every leaf reads the bit
BT.CPP latched from the blackboard, so the two agree only if the XML latches as btlang does.
"""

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
from helpers import spec_from_data

bt = pytest.importorskip("behaviortreepy")
from btlang.interop.runtime.btcpp import BtcppTree  # noqa: E402
from btlang.interop.runtime.common import closed_loop  # noqa: E402


def _disagreements(spec, tree: BtcppTree, X: np.ndarray, previous: np.ndarray) -> int:  # type: ignore[no-untyped-def]
    """Tick BT.CPP once per state, its bit set to ``previous`` beforehand; count the states whose
    latched bit or active leaf differs from btlang's."""
    sim = Simulator(compile_tree(spec))
    M = sim.dispatcher.update_memory(X, previous)
    expected = sim.dispatcher.active(X, M)
    board = tree.tree.root_blackboard()
    tree.tick(X[0], M[0])   # the first tick sets the start value (RunOnce); from here the board's bit is read
    wrong = 0
    for k in range(len(X)):
        board.set_bool("safety_bit", bool(previous[k, 0]))
        active = tree.tick(X[k], M[k])
        wrong += int(active != expected[k] or bool(tree.bits()[0]) != bool(M[k, 0]))
    return wrong


def _states_near_the_switching_sets(spec, n: int, seed: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    from btlang.check import Checker

    checker = Checker(spec, compile_tree(spec))
    X = np.vstack([checker.sample(spec.regions[name], n, seed + k) for k, name in enumerate(["S1_in", "S1_out"])]
                  + [checker.sample(~spec.regions["O"], n, seed + 2)])
    cost = [j for j, st in enumerate(spec.states.values()) if st.cost]
    X[:, cost] = np.random.default_rng(seed).uniform(0, 60, (len(X), len(cost)))
    return X


def test_the_tree_latches_the_bit_as_btlang_does_on_sampled_states_and_both_previous_bits() -> None:
    spec = load_spec(SPECS / "pendulum.yaml")
    X = _states_near_the_switching_sets(spec, 150, 3)
    tree = BtcppTree(spec, latch="tree")
    for bit in (False, True):
        previous = np.full((len(X), 1), bit)
        assert _disagreements(spec, tree, X, previous) == 0
    sim = Simulator(compile_tree(spec))
    latched = [sim.dispatcher.update_memory(X, np.full((len(X), 1), b))[:, 0] for b in (False, True)]
    # the states cover all three cases of the rule: set, cleared, kept
    assert latched[0].any() and (~latched[1]).any() and (latched[1] & ~latched[0]).any()


def test_a_latch_without_its_hysteresis_is_caught() -> None:
    """The comparison can fail: drop the branch that keeps a set bit inside S'' and BT.CPP's
    bits and leaves part from btlang's."""
    spec = load_spec(SPECS / "pendulum.yaml")
    xml = to_btcpp_xml(spec, latch="tree")
    keep = '<Sequence><ScriptCondition code="safety_bit"/><safety_outer/><Script code="safety_next := true"/></Sequence>'
    assert keep in xml
    tree = BtcppTree(spec, latch="tree", xml=xml.replace(keep, ""))
    X = _states_near_the_switching_sets(spec, 60, 4)
    assert _disagreements(spec, tree, X, np.ones((len(X), 1), dtype=bool)) > 0


def test_the_closed_loop_with_the_tree_latching_reproduces_simulate() -> None:
    spec = load_spec(SPECS / "pendulum.yaml")
    x0 = np.array([0.3, 0.0, 0.2, 0.0, 0.0])   # starts in S1'' (bit set), leaves it (bit cleared)
    tree = BtcppTree(spec, latch="tree")
    bits: list[bool] = []

    def tick(x: np.ndarray, M: np.ndarray) -> int:
        active = tree.tick(x, M)
        assert np.array_equal(tree.bits(), M)
        bits.append(bool(M[0]))
        return active

    run = closed_loop(spec, tick, x0, 20.0)
    reference = Simulator(compile_tree(spec)).run(x0[None], 20.0, 0.01, record=True)
    assert np.array_equal(run.leaf, reference.trace["leaf"][:, 0])
    assert np.abs(run.x - reference.trace["x"][:, 0, :]).max() <= 1e-9
    assert True in bits and False in bits


@pytest.mark.parametrize("initial", ["inner", "outer", "auto"])
def test_the_start_value_of_the_bit_is_the_spec_s(initial: str) -> None:
    import yaml

    data = yaml.safe_load((SPECS / "double_integrator.yaml").read_text())
    data["tree"]["sequence"][0]["success"]["switching"]["initial"] = initial
    spec = spec_from_data(data)
    sim = Simulator(compile_tree(spec))
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-3, 3, 40), rng.uniform(-3, 3, 40), rng.uniform(0, 40, 40)])
    X[:10, :2] *= 0.01   # some starts in S'
    M = sim.dispatcher.update_memory(X, sim.dispatcher.initial_memory(X))
    for k in range(len(X)):
        tree = BtcppTree(spec, latch="tree")
        tree.tick(X[k], M[k])
        assert bool(tree.bits()[0]) == bool(M[k, 0]), (initial, X[k])


def test_wired_ports_are_the_model_s_defaults() -> None:
    spec = load_spec(SPECS / "pendulum.yaml")
    root = ET.fromstring(to_btcpp_xml(spec, latch="tree", ports=True))
    models = {e.get("ID"): e for e in root.find("TreeNodesModel")}
    instances = [e for e in root.find("BehaviorTree").iter() if e.tag in models]
    assert {e.tag for e in instances} == set(models)   # every leaf and both latch conditions
    for node in instances:
        declared = {p.get("name"): p.get("default") for p in models[node.tag] if p.tag.endswith("_port")}
        wired = {k: v for k, v in node.attrib.items() if k != "name"}
        assert wired == declared and all(v == "{" + k + "}" for k, v in wired.items() if k != "memory")
    assert models["safety"].find("input_port[@name='memory']").get("default") == "{safety_bit}"


def test_btcpp_refuses_wired_ports_a_host_does_not_declare() -> None:
    """Why wiring is opt-in: BT.CPP checks each attribute against the registered node's ports."""
    spec = load_spec(SPECS / "robot_door.bt")
    factory = bt.BehaviorTreeFactory()
    for leaf in spec.leaves:
        factory.register_simple_condition(leaf.name, lambda _node: bt.NodeStatus.SUCCESS)
    with pytest.raises(Exception, match="providedPorts"):
        factory.create_tree_from_text(to_btcpp_xml(spec, ports=True))
    factory.create_tree_from_text(to_btcpp_xml(spec))   # unwired, the same registration loads


def test_export_command_latches_in_the_tree_and_wires_ports(tmp_path: Path) -> None:
    target = tmp_path / "tree.xml"
    out, err = io.StringIO(), io.StringIO()
    assert main(["export", str(SPECS / "pendulum.yaml"), "--to", "btcpp", "--latch", "tree", "--ports",
                 "-o", str(target)], out, err) == 0
    text = target.read_text()
    assert 'name="safety_latch"' in text and 'memory="{safety_bit}"' in text
    assert main(["export", str(SPECS / "pendulum.yaml"), "--to", "btcpp"], out, err) == 0
    assert "the host latches {safety_bit} before every tick" in out.getvalue()


def test_a_leaf_named_like_a_latch_condition_is_refused() -> None:
    import yaml

    data = yaml.safe_load((SPECS / "double_integrator.yaml").read_text())
    data["tree"]["sequence"][1]["fallback"][0]["condition"] = "safety_inner"
    next(g for g in data.values() if isinstance(g, dict) and "roles" in g)["roles"]["high_cost"] = "safety_inner"
    spec = spec_from_data(data)
    to_btcpp_xml(spec)   # the host latching needs no such node
    with pytest.raises(Exception, match="safety_inner has the name of a latch condition"):
        to_btcpp_xml(spec, latch="tree")


def _round_trip(tmp_path: Path, xml: str, sidecar: dict) -> Path:  # type: ignore[type-arg]
    import yaml

    from btlang.interop.btcpp_import import import_btcpp, to_yaml

    xml_path, side = tmp_path / "tree.xml", tmp_path / "side.yaml"
    xml_path.write_text(xml)
    side.write_text(yaml.safe_dump(sidecar, sort_keys=False))
    if not (tmp_path / "pendulum").exists():
        (tmp_path / "pendulum").symlink_to(SPECS / "pendulum")   # the mlp path is relative to the spec
    out = tmp_path / "back.yaml"
    out.write_text(to_yaml(import_btcpp(xml_path, side), str(xml_path)))
    return out


@pytest.mark.parametrize("ports", [False, True])
def test_a_tree_latched_export_imports_back_to_the_same_spec(ports: bool, tmp_path: Path) -> None:
    from test_interop import _sidecar, _structure, sp_equal

    spec = load_spec(SPECS / "pendulum.yaml")
    back = load_spec(_round_trip(tmp_path, to_btcpp_xml(spec, latch="tree", ports=ports), _sidecar(spec)))
    assert _structure(back.root) == _structure(spec.root)
    for a, b in zip(spec.leaves, back.leaves):
        assert (a.controller, a.kind) == (b.controller, b.kind) and sp_equal(a.success, b.success)
    assert back.leaves[0].success.initial == spec.leaves[0].success.initial


def _located_at(err) -> str:
    """The source text from the error's caret on."""
    where = err.location
    return where.source_line[where.column - 1:]


def test_a_latch_whose_start_value_the_sidecar_contradicts_is_refused(tmp_path: Path) -> None:
    from btlang.errors import SpecValidationError
    from test_interop import _sidecar

    spec = load_spec(SPECS / "pendulum.yaml")
    sidecar = _sidecar(spec)
    sidecar["leaves"]["safety"]["success"]["switching"]["initial"] = "outer"
    with pytest.raises(SpecValidationError, match="latches safety's memory bit starting inner") as err:
        _round_trip(tmp_path, to_btcpp_xml(spec, latch="tree"), sidecar)
    assert _located_at(err.value).startswith("<safety ")


@pytest.mark.parametrize("edit, at", [
    ('<ScriptCondition code="safety_bit"/>', "<Sequence>"),                  # no hysteresis
    ('<Script code="safety_next := false"/>', '<Fallback name="safety_latch">'),  # a bit never cleared
    ('then_skip="true"', "<RunOnce"),                                       # a start value set every tick
])
def test_a_latch_that_is_not_btlang_s_is_refused_where_it_differs(edit: str, at: str, tmp_path: Path) -> None:
    from btlang.errors import SpecValidationError
    from test_interop import _sidecar

    spec = load_spec(SPECS / "pendulum.yaml")
    xml = to_btcpp_xml(spec, latch="tree")
    assert edit in xml
    with pytest.raises(SpecValidationError, match="not that latch") as err:
        _round_trip(tmp_path, xml.replace(edit, "", 1), _sidecar(spec))
    assert _located_at(err.value).startswith(at)


def test_a_latch_condition_carrying_a_special_attribute_is_refused(tmp_path: Path) -> None:
    # Port wiring of a latch condition to the entry of its own name is accepted (what --ports writes);
    # a pre-condition such as _skipIf is a script BT.CPP runs, even when it is written like a port.
    from btlang.errors import SpecValidationError
    from test_interop import _sidecar

    spec = load_spec(SPECS / "pendulum.yaml")
    xml = to_btcpp_xml(spec, latch="tree", ports=True)
    assert '<safety_inner y="{y}"' in xml
    with pytest.raises(SpecValidationError, match="not that latch") as err:
        _round_trip(tmp_path, xml.replace('<safety_inner y="{y}"', '<safety_inner _skipIf="{_skipIf}" y="{y}"', 1),
                    _sidecar(spec))
    assert _located_at(err.value).startswith("<safety_inner _skipIf")


# --- files that only look like btlang's latch --------------------------------------------------------
TWO_SWITCHING = """btlang: 1
system:
  states: {x: {bounds: [-10, 10]}, y: {bounds: [-10, 10]}}
  inputs: {u: {bounds: [-1, 1]}}
  dynamics: {x: u, y: "0"}
regions: {A_in: abs(x) <= 1, A_out: abs(x) <= 3, B_in: abs(y) <= 1, B_out: abs(y) <= 3}
controllers: {c1: -x, c2: "0", c3: "1"}
tree:
  sequence:
    - {action: a, controller: c1, success: {switching: {inner: A_in, outer: A_out, initial: inner}}, failure: x > 8}
    - {action: b, controller: c2, success: {switching: {inner: B_in, outer: B_out, initial: auto}}}
    - {action: c, controller: c3, success: x > 100}
"""


def _two_switching(tmp_path: Path, text: str = TWO_SWITCHING):  # type: ignore[no-untyped-def]
    from test_interop import _sidecar

    path = tmp_path / f"two{len(list(tmp_path.glob('two*.yaml')))}.yaml"
    path.write_text(text)
    spec = load_spec(path)
    return spec, _sidecar(spec)


def _in_a_subtree(xml: str) -> str:
    head, rest = xml.split('<Script name="btlang_commit"', 1)
    commit, tree = rest.split("\n", 1)
    tree, tail = tree.split("    </ReactiveSequence>\n  </BehaviorTree>", 1)
    return (f'{head}<Script name="btlang_commit"{commit}\n      <SubTree ID="inner"/>\n    </ReactiveSequence>\n'
            f'  </BehaviorTree>\n  <BehaviorTree ID="inner">\n{tree}  </BehaviorTree>{tail}')


def _no_latch_but_the_wrapper(xml: str) -> str:
    return xml.replace('  <BehaviorTree ID="btlang">\n', '  <BehaviorTree ID="btlang">\n    <ReactiveSequence '
                       'name="btlang_tick"><Script name="btlang_commit" code=""/>\n', 1).replace(
        "  </BehaviorTree>", "    </ReactiveSequence>\n  </BehaviorTree>", 1)


@pytest.mark.parametrize("case, message", [
    ("a pre-condition on the wrapper", "carries _successIf"),
    ("a latch for one of two switching leaves", "but not b's, whose sidecar region switches"),
    ("a wrapper that latches nothing", "latches no memory bit"),
    ("two instances' names swapped", "is named like the node type b"),
    ("one class, two sidecar entries", "appears as a and as guard"),
    ("a latched leaf inside a SubTree", "is inside SubTree inner"),
    ("a leaf named like a latch condition", "is named like a condition the tree's latch reads"),
    ("a start node whose leaf is no identifier", "its leaf name is not an identifier"),
    ("a state's port wired to another state", "wires its port x to {y}"),
    ("the bit port wired to another leaf's bit", "wires its port memory to {b_bit}"),
])
def test_a_file_that_only_looks_like_btlang_s_latch_is_refused(case: str, message: str, tmp_path: Path) -> None:
    """Each of these imported as it stood would run differently in BT.CPP than the imported spec in
    btlang (a root that succeeds without ticking, a bit never set, a class given another's regions, a bit
    a SubTree's blackboard does not hold)."""
    from btlang.errors import SpecValidationError

    spec, sidecar = _two_switching(tmp_path)
    xml = to_btcpp_xml(spec, latch="tree")
    if case == "a pre-condition on the wrapper":
        xml = xml.replace('<ReactiveSequence name="btlang_tick">', '<ReactiveSequence name="btlang_tick" _successIf="true">')
    elif case == "a latch for one of two switching leaves":
        only_a, _ = _two_switching(tmp_path, TWO_SWITCHING.replace("{switching: {inner: B_in, outer: B_out, initial: "
                                                                   "auto}}", "B_in"))
        xml = to_btcpp_xml(only_a, latch="tree")
    elif case == "a wrapper that latches nothing":
        none, _ = _two_switching(tmp_path, TWO_SWITCHING.replace("{switching: {inner: B_in, outer: B_out, initial: "
                                                                 "auto}}", "B_in").replace(
            "{switching: {inner: A_in, outer: A_out, initial: inner}}", "A_in"))
        xml = _no_latch_but_the_wrapper(to_btcpp_xml(none))
    elif case == "two instances' names swapped":
        xml = xml.replace('<a name="a"', '<a name="B"').replace('<b name="b"', '<b name="a"').replace(
            '<a name="B"', '<a name="b"')
    elif case == "one class, two sidecar entries":
        xml = xml.replace('<c name="c"', '<a name="guard"')
        sidecar["leaves"]["guard"] = {"success": "x > 5", "controller": "c3"}
    elif case == "a latched leaf inside a SubTree":
        xml = _in_a_subtree(xml)
    elif case == "a leaf named like a latch condition":
        xml = xml.replace('<c name="c"', '<a_inner name="a_inner"')
        sidecar["leaves"]["a_inner"] = {"kind": "condition", "success": "y >= 4"}
    elif case == "a state's port wired to another state":
        xml = xml.replace('<a name="a"', '<a name="a" x="{y}"')
    elif case == "the bit port wired to another leaf's bit":
        xml = xml.replace('<a name="a"', '<a name="a" memory="{b_bit}"')
    else:
        xml = xml.replace('<RunOnce name="a_start"', '<RunOnce name="a&quot;_start"')
    with pytest.raises(SpecValidationError, match=message):
        _round_trip(tmp_path, xml, sidecar)


def test_the_two_leaf_latch_itself_imports(tmp_path: Path) -> None:
    spec, sidecar = _two_switching(tmp_path)
    back = load_spec(_round_trip(tmp_path, to_btcpp_xml(spec, latch="tree", ports=True), sidecar))
    assert [leaf.name for leaf in back.leaves] == ["a", "b", "c"]
    assert [getattr(leaf.success, "initial", None) for leaf in back.leaves] == ["inner", "auto", None]


@pytest.mark.parametrize("state", ["memory", "name", "ID", "_skipIf"])
def test_a_state_whose_port_would_be_read_as_something_else_is_refused_at_export(state: str, tmp_path: Path) -> None:
    import re

    from btlang.errors import BtlangError

    spec, _ = _two_switching(tmp_path, re.sub(r"\by\b", state, TWO_SWITCHING))
    with pytest.raises(BtlangError, match=f"state or input {state} would be a port"):
        to_btcpp_xml(spec, latch="tree", ports=True)


def test_partial_on_a_tree_latched_file_is_refused(tmp_path: Path) -> None:
    # btlang's own export never holds a node it refuses; a --partial search inside one could keep a
    # latched leaf away from its bit (in a SubTree whose port remap points elsewhere).
    from btlang.errors import SpecValidationError
    from btlang.interop.btcpp_import import import_btcpp

    spec, _ = _two_switching(tmp_path)
    path = tmp_path / "tree.xml"
    path.write_text(to_btcpp_xml(spec, latch="tree"))
    with pytest.raises(SpecValidationError, match="imports whole or not at all"):
        import_btcpp(path, partial=True)


def test_two_instances_of_a_latched_type_must_switch_alike(tmp_path: Path) -> None:
    # BT.CPP latches one bit per node type, {a_bit}; instances with other ports may get other sidecar
    # entries, but not other switching regions.
    from btlang.errors import SpecValidationError

    spec, sidecar = _two_switching(tmp_path)
    xml = to_btcpp_xml(spec, latch="tree").replace('<c name="c"', '<a name="guard" x="{x}"')
    import copy

    sidecar["leaves"]["guard"] = dict(copy.deepcopy(sidecar["leaves"]["a"]),
                                      success={"switching": {"inner": "A_in", "outer": "B_out"}})
    with pytest.raises(SpecValidationError, match="appears as a and as guard with different success regions"):
        _round_trip(tmp_path, xml, sidecar)
    sidecar["leaves"]["guard"] = copy.deepcopy(sidecar["leaves"]["a"])
    assert [leaf.name for leaf in load_spec(_round_trip(tmp_path, xml, sidecar)).leaves] == ["a", "b", "guard"]
