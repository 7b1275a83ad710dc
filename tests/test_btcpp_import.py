"""BT.CPP import never changes a tree's meaning: what btlang cannot express is refused, located."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
import yaml

from btlang.errors import SpecSyntaxError, SpecValidationError
from btlang.interop.btcpp_import import import_btcpp, to_yaml


def _xml(tmp_path: Path, body: str, name: str = "t.xml", model: str = '<Action ID="Go"/>') -> Path:
    path = tmp_path / name
    path.write_text(f'<root BTCPP_format="4">\n  <BehaviorTree ID="Main">\n{body}\n  </BehaviorTree>\n'
                    f'  <TreeNodesModel>{model}</TreeNodesModel>\n</root>\n')
    return path


def test_a_leaf_whose_kind_the_file_does_not_say_is_refused_unless_the_sidecar_says_it(tmp_path: Path) -> None:
    path = _xml(tmp_path, "    <ReactiveSequence>\n      <IsDocked/>\n      <Go/>\n    </ReactiveSequence>")
    with pytest.raises(SpecValidationError, match="<IsDocked> has no <TreeNodesModel> entry") as err:
        import_btcpp(path)
    assert (err.value.location.line, err.value.location.column) == (4, 7)
    assert 'add <Condition ID="IsDocked"/>' in err.value.format()
    for leaf, kind in (("{kind: condition}", "condition"), ("{controller: dock}", "action"),
                       ("{kind: action, success: 'x > 0'}", "action")):
        side = tmp_path / "side.yaml"
        side.write_text(f"leaves:\n  IsDocked: {leaf}\n")
        first = import_btcpp(path, side).data["tree"]["sequence"][0]
        assert first[kind] == "IsDocked" and ("controller" in first) == (kind == "action")
    side.write_text("leaves:\n  Go: {kind: condition}\n  IsDocked: {kind: condition}\n")
    with pytest.raises(SpecValidationError, match="<Go> is an action in the TreeNodesModel but the sidecar makes it"):
        import_btcpp(path, side)
    side.write_text("leaves:\n  IsDocked: {kind: condition, controller: dock}\n")
    with pytest.raises(SpecValidationError, match="is a condition with a controller"):
        import_btcpp(path, side)


def test_the_explicit_notation_cannot_change_a_modelled_kind(tmp_path: Path) -> None:
    # BT.CPP takes the kind from the registration the model describes; the tag does not change it.
    path = _xml(tmp_path, '    <ReactiveSequence>\n      <Condition ID="Go"/>\n    </ReactiveSequence>')
    with pytest.raises(SpecValidationError, match='<Condition ID="Go"> but the TreeNodesModel makes Go an action') as err:
        import_btcpp(path)
    assert (err.value.location.line, err.value.location.column) == (4, 7)
    assert import_btcpp(_xml(tmp_path, '    <Action ID="Go"/>', "same.xml")).data["tree"]["action"] == "Go"


def test_several_trees_without_a_main_tree_are_refused_as_bt_cpp_refuses_them(tmp_path: Path) -> None:
    path = tmp_path / "two.xml"
    path.write_text('<root BTCPP_format="4">\n  <BehaviorTree ID="A"><Go/></BehaviorTree>\n'
                    '  <BehaviorTree ID="B"><Go/></BehaviorTree>\n  <TreeNodesModel><Action ID="Go"/></TreeNodesModel>\n'
                    '</root>\n')
    with pytest.raises(SpecValidationError, match=r"the file has 2 trees \(A, B\) and no main_tree_to_execute") as err:
        import_btcpp(path)
    assert err.value.location.line == 1 and "pass --tree ID" in err.value.format()
    assert import_btcpp(path, main_tree="B").data["tree"]["action"] == "Go"
    with pytest.raises(SpecValidationError, match="--tree C names no BehaviorTree in the file \\(it has A, B\\)"):
        import_btcpp(path, main_tree="C")
    path.write_text(path.read_text().replace("<root ", '<root main_tree_to_execute="B" '))
    assert import_btcpp(path).data["tree"]["action"] == "Go"


@pytest.mark.parametrize("attr", ["_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure",
                                  "_onHalted", "_post"])
def test_a_pre_or_post_condition_is_refused_where_it_is_written(tmp_path: Path, attr: str) -> None:
    # BT.CPP's own gtest_skipping tree: <AlwaysSuccess _skipIf="flag"/> returns SKIPPED there.
    path = _xml(tmp_path, f'    <ReactiveSequence>\n      <AlwaysSuccess {attr}="flag"/>\n      <Go/>\n    </ReactiveSequence>')
    with pytest.raises(SpecValidationError, match=f"pre/post-condition {attr}") as err:
        import_btcpp(path)
    assert err.value.location.line == 4


@pytest.mark.parametrize("tag", ["Sleep msec=\"100\"", "Script code=\"A:=5\"", "SetBlackboard value=\"1\" output_key=\"k\"",
                                 "UnsetBlackboard key=\"k\"", "WasEntryUpdated entry=\"k\"", "GoalUpdated",
                                 "TimeExpired seconds=\"1\"", "DistanceTraveled distance=\"1\"", "IsStuck"])
def test_nodes_with_a_blackboard_a_clock_or_a_history_are_refused(tmp_path: Path, tag: str) -> None:
    path = _xml(tmp_path, f"    <ReactiveSequence>\n      <{tag}/>\n      <Go/>\n    </ReactiveSequence>")
    with pytest.raises(SpecValidationError, match="is not translated"):
        import_btcpp(path)


def test_subtree_port_remapping_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "t.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="Main">\n'
                    '  <BehaviorTree ID="Main">\n    <SubTree ID="Inner" goal="{target}"/>\n  </BehaviorTree>\n'
                    '  <BehaviorTree ID="Inner">\n    <Go/>\n  </BehaviorTree>\n</root>\n')
    with pytest.raises(SpecValidationError, match="remaps the port goal"):
        import_btcpp(path)


def test_text_from_the_xml_cannot_break_out_of_a_comment(tmp_path: Path) -> None:
    # BT.CPP's own script_parser_test tree has a newline in a port value; a crafted one could add keys.
    path = _xml(tmp_path, '    <Go target="a&#xA;guarantees: {unsafe: PWNED}"/>')
    text = to_yaml(import_btcpp(path), f"{path}\ninjected: true")
    data = yaml.safe_load(text)
    assert set(data) == {"btlang", "system", "controllers", "tree"}
    assert "\\n" in text


def test_a_large_or_special_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    import os

    big = tmp_path / "big.xml"
    with big.open("wb") as fh:
        fh.truncate(50_000_000)  # 50 MB of nothing: refused from its size, never read
    with pytest.raises(SpecSyntaxError, match="larger than"):
        import_btcpp(big)
    fifo = tmp_path / "fifo.xml"
    os.mkfifo(fifo)
    with pytest.raises(SpecSyntaxError, match="not a regular file"):
        import_btcpp(fifo)
    with pytest.raises(SpecSyntaxError, match="not a regular file"):
        import_btcpp("/dev/zero")


def test_many_leaves_of_one_name_import_in_linear_time(tmp_path: Path) -> None:
    path = _xml(tmp_path, "    <ReactiveSequence>\n" + "      <Go/>\n" * 19_999 + "    </ReactiveSequence>")
    start = time.perf_counter()
    imported = import_btcpp(path)
    assert time.perf_counter() - start < 30   # quadratic renaming took over a minute; linear, about a second
    names = [c["action"] for c in imported.data["tree"]["sequence"]]
    assert len(set(names)) == 19_999 and names[:3] == ["Go", "Go_2", "Go_3"]


@pytest.mark.parametrize("sidecar, message", [
    ("leaves: {Go: 'x > 0'}", "leaf Go must be a mapping"),
    ("leaves: [Go]", "leaves must be a mapping"),
    ("leaves: {Go: {controller: [1]}}", "controller (a name)"),
    ("controllers: [1]", "controllers must be a mapping"),
])
def test_a_sidecar_of_the_wrong_shape_is_a_clear_error(tmp_path: Path, sidecar: str, message: str) -> None:
    path = _xml(tmp_path, "    <Go/>")
    side = tmp_path / "side.yaml"
    side.write_text(sidecar + "\n")
    with pytest.raises(SpecValidationError, match=re.escape(message)) as err:
        import_btcpp(path, side)
    assert err.value.location.file == str(side)


@pytest.mark.parametrize("name", ["AsyncSequence", "AsyncFallback", "TryCatch", "Action", "Condition", "Control",
                                  "Decorator", "Sleep", "ReactiveSequence"])
def test_export_refuses_a_leaf_named_like_a_btcpp_built_in(name: str, tmp_path: Path) -> None:
    import io

    from btlang.cli import main

    text = (Path(__file__).parent.parent / "specs" / "cart_wall.bt").read_text().replace("pushing", name)
    (tmp_path / "s.bt").write_text(text)
    err = io.StringIO()
    assert main(["export", str(tmp_path / "s.bt"), "--to", "btcpp", "-o", str(tmp_path / "t.xml")],
                io.StringIO(), err) == 2
    assert f"leaf {name} has the name of a BehaviorTree.CPP built-in node" in err.getvalue()
    assert not (tmp_path / "t.xml").exists()


# --- what two parsers, or one class and two names, would read differently -----------------------------
def test_an_instance_named_like_another_node_type_is_refused_wherever_the_type_appears(tmp_path: Path) -> None:
    # BT.CPP runs class A for <A name="B"/>; the sidecar's entry B describes class B. Before or after
    # B's own node, and also when the name becomes B's only once made an identifier.
    side = tmp_path / "side.yaml"
    side.write_text(yaml.safe_dump({"leaves": {"A": {"kind": "condition", "success": "true"},
                                               "B": {"kind": "condition", "success": "false"},
                                               "B_x": {"kind": "condition", "success": "false"}}}))
    for body, clash in [('<ReactiveFallback><A name="B"/><B/></ReactiveFallback>', "B"),
                        ('<ReactiveFallback><B/><A name="B"/></ReactiveFallback>', "B"),
                        ('<ReactiveFallback><A name="B.x"/><B_x/></ReactiveFallback>', "B_x")]:
        with pytest.raises(SpecValidationError, match=f"is named like the node type {clash}"):
            import_btcpp(_xml(tmp_path, body, model=""), side)


def test_a_literal_tab_or_line_break_in_an_attribute_value_is_refused(tmp_path: Path) -> None:
    # expat reads it as a space, BT.CPP's tinyxml2 as written: the two would name different trees.
    for value in ("M\tN", "M\nN"):
        path = tmp_path / "t.xml"
        path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="M N">\n  <BehaviorTree ID="{value}">'
                        '<AlwaysSuccess/></BehaviorTree>\n</root>\n')
        with pytest.raises(SpecSyntaxError, match="literal tab or line break") as err:
            import_btcpp(path)
        assert err.value.location.line == 2
    path.write_text('<root BTCPP_format="4">\n  <BehaviorTree ID="M&#9;N"><AlwaysSuccess/></BehaviorTree>\n</root>\n')
    assert import_btcpp(path).data["tree"] == {"condition": "AlwaysSuccess", "success": "true"}


def test_a_sidecar_system_that_is_not_one_is_a_located_error(tmp_path: Path) -> None:
    xml = _xml(tmp_path, "<Go/>")
    for system, message in [("{states: 5}", "system.states: Input should be a valid dictionary"),
                            ("{inputs: true}", "missing key 'states'")]:
        side = tmp_path / "side.yaml"
        side.write_text(f"system: {system}\n")
        with pytest.raises(SpecValidationError, match=re.escape(message)) as err:
            import_btcpp(xml, side)
        assert err.value.location.file == str(side) and err.value.location.line == 1


def test_one_node_id_is_one_class_whatever_groot2_wrote_on_its_instances(tmp_path: Path) -> None:
    # BT.CPP ignores _uid and _fullpath, and registers one class per ID: a condition, or an action.
    side = tmp_path / "side.yaml"
    side.write_text('system:\n  states: {x: {bounds: [-1, 1]}}\n  inputs: {u: {bounds: [-1, 1]}}\n'
                    '  dynamics: {x: "u"}\ncontrollers: {c: "0"}\nleaves:\n'
                    '  Go: {kind: condition, success: "x > 0.5"}\n'
                    '  Go_2: {success: "x > 0.5", failure: "x < -0.5", controller: c}\n')
    for body in ('<ReactiveFallback><Go/><Go _uid="99"/></ReactiveFallback>',
                 '<ReactiveFallback><Go a="1"/><Go a="2"/></ReactiveFallback>'):
        with pytest.raises(SpecValidationError, match="is an action here but a condition as Go"):
            import_btcpp(_xml(tmp_path, body, model=""), side)
    side.write_text("leaves:\n  Go: {kind: condition, success: 'true'}\n  Go_2: {kind: condition, success: 'false'}\n")
    with pytest.raises(SpecValidationError, match="appears as Go and as Go_2"):
        import_btcpp(_xml(tmp_path, '<ReactiveFallback><Go/><Go _fullpath="M/Go"/></ReactiveFallback>', model=""), side)


def test_a_model_that_declares_one_id_twice_with_two_kinds_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SpecValidationError, match="declares Go twice, as condition and as action"):
        import_btcpp(_xml(tmp_path, "<Go/>", model='<Condition ID="Go"/><Action ID="Go"/>'))


def test_partial_on_a_subtree_that_includes_itself_ends_with_a_located_refusal(tmp_path: Path) -> None:
    path = tmp_path / "cycle.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="M">\n  <BehaviorTree ID="M">\n    <Inverter>\n'
                    '      <SubTree ID="M"/>\n    </Inverter>\n  </BehaviorTree>\n'
                    '  <TreeNodesModel><Condition ID="C"/></TreeNodesModel>\n</root>\n')
    with pytest.raises(SpecValidationError) as err:
        import_btcpp(path, partial=True)
    assert err.value.location.line == 3
