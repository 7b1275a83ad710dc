"""Real BehaviorTree.CPP files (BT.CPP's examples, tests and fuzz corpus, Nav2's navigators; see
tests/data/btcpp/corpus/SOURCES.md): each is imported with the same tick-by-tick behaviour as in
BT.CPP itself, or refused at a located node with the reason it cannot be translated.

The behaviour is compared on the tree as BT.CPP loads it from the original XML: every leaf's status
at a tick is drawn at random (the same for both), BT.CPP ticks its own composites, btlang's tick
walker ticks the imported spec, and the root status and the leaf the tick ended at must agree.
"""

from __future__ import annotations

import io
import re
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pytest
import yaml

from btlang.cli import main
from btlang.errors import BtlangError
from btlang.interop.btcpp_import import Element, import_btcpp
from btlang.interop.btlog import read_btlog
from helpers import spec_from_data
from btlang.regions.semantics import Status, TickWalker

CORPUS = Path(__file__).parent / "data" / "btcpp" / "corpus"
FILES = sorted(p for p in CORPUS.glob("*/*.xml") if p.name != "nav2_tree_nodes.xml")
# Why a node cannot be translated: memory, timing, retries, history, scripts, files, or a leaf
# whose kind the file does not say (BT.CPP takes it from the C++ class).
REASONS = re.compile(r"remembers|memory|retries|rate|timing|history|decorator|script|blackboard|<include>|"
                     r"not followed|TreeNodesModel|pre/post-condition|no <BehaviorTree>|main_tree_to_execute")


def _nav2_kinds() -> Path:
    """A sidecar with the kind of every Nav2 node, from Nav2's own node model file."""
    import xml.etree.ElementTree as ET

    root = ET.parse(CORPUS / "nav2" / "nav2_tree_nodes.xml").getroot()
    kinds = {e.attrib["ID"]: e.tag.lower() for e in root.iter() if e.tag in ("Action", "Condition") and "ID" in e.attrib}
    path = Path(tempfile.mkdtemp()) / "nav2_kinds.yaml"
    path.write_text(yaml.safe_dump({"leaves": {k: {"kind": v} for k, v in kinds.items()}}))
    return path


def test_the_corpus_is_the_vendored_real_files() -> None:
    assert len(FILES) >= 30
    sources = (CORPUS / "SOURCES.md").read_text()
    assert all(f"`{p.parent.name}/{p.name}`" in sources for p in FILES)


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_real_file_is_imported_or_refused_at_a_located_node(path: Path, tmp_path: Path) -> None:
    out, err = io.StringIO(), io.StringIO()
    code = main(["import", str(path), "-o", str(tmp_path / "spec.yaml")], out, err)
    message = err.getvalue()
    assert "Traceback" not in message
    if code == 0:
        assert (tmp_path / "spec.yaml").is_file()
        return
    assert code == 2 and not (tmp_path / "spec.yaml").exists()
    located = re.match(rf"{re.escape(str(path))}:(\d+):(\d+): ", message)
    assert located, message
    line = path.read_text().splitlines()[int(located.group(1)) - 1]
    tag = re.search(r"<(\w+)>", message.splitlines()[0])
    assert tag is None or f"<{tag.group(1)}" in line, (message, line)  # the node named is the node there
    assert REASONS.search(message.splitlines()[0]), message


# --- the same ticks in BT.CPP and btlang ----------------------------------------------------------
def _xml(e: Element) -> str:
    """The element as BT.CPP XML, without ports: the leaves' statuses come from the test, and
    BT.CPP refuses ports that a node registered without them declares."""
    keep = {k: v for k, v in e.attrs.items() if k in ("name", "ID")}
    attrs = "".join(f" {k}={quoteattr(v)}" for k, v in keep.items())
    if not e.children:
        return f"<{e.tag}{attrs}/>"
    return f"<{e.tag}{attrs}>" + "".join(_xml(c) for c in e.children) + f"</{e.tag}>"


def _leaf_ids(e: Element) -> list[str]:
    if not e.children:
        return [e.attrs["ID"] if e.tag in ("Action", "Condition") else e.tag]
    return [i for c in e.children for i in _leaf_ids(c)]


def _boolean_spec(data: dict) -> tuple:  # type: ignore[type-arg]
    """The imported tree with each leaf's regions replaced by boolean states: s_k > 1/2 its
    success, f_k > 1/2 an action's failure. Returns the spec and its leaves in tree order."""
    states, order = {}, []

    def rewrite(node: dict) -> None:  # type: ignore[type-arg]
        for kind in ("sequence", "fallback"):
            if kind in node:
                for child in node[kind]:
                    rewrite(child)
                return
        k = len(order)
        order.append(node.get("action") or node.get("condition"))
        states[f"s{k}"] = {"bounds": [0, 1]}
        if node.get("success") not in ("true", "false"):
            node["success"] = f"s{k} > 1/2"
        if "action" in node:
            states[f"f{k}"] = {"bounds": [0, 1]}
            node["failure"] = f"f{k} > 1/2"
            node["controller"] = "hold"

    tree = yaml.safe_load(yaml.safe_dump(data["tree"]))
    rewrite(tree)
    spec_data = {"btlang": 1, "system": {"states": states, "inputs": {"u": {"bounds": [-1, 1]}},
                                         "dynamics": {n: "0" for n in states}},
                 "controllers": {"hold": "0"}, "tree": tree}
    return spec_from_data(spec_data), order


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_the_imported_part_ticks_as_bt_cpp_ticks_the_original(path: Path) -> None:
    pytest.importorskip("behaviortreepy", reason="BehaviorTree.CPP's bindings (the btcpp extra)")
    try:
        imported = import_btcpp(path, _nav2_kinds() if path.parent.name == "nav2" else None, partial=True)
    except BtlangError:
        return  # refused whole: the test above checks the refusal
    _same_ticks(imported, path.name)


def _random_tree(rng: np.random.Generator, depth: int, counter: list[int]) -> str:
    if depth == 0 or rng.random() < 0.3:
        counter[0] += 1
        kind = "Cond" if rng.random() < 0.5 else "Act"
        return f"<{kind}{rng.integers(0, 4)}/>"
    tag = "ReactiveSequence" if rng.random() < 0.5 else "ReactiveFallback"
    children = "".join(_random_tree(rng, depth - 1, counter) for _ in range(int(rng.integers(1, 4))))
    return f"<{tag}>{children}</{tag}>"


def test_random_reactive_trees_import_with_bt_cpp_s_ticks(tmp_path: Path) -> None:
    pytest.importorskip("behaviortreepy", reason="BehaviorTree.CPP's bindings (the btcpp extra)")
    rng = np.random.default_rng(11)
    model = "".join(f'<Condition ID="Cond{k}"/><Action ID="Act{k}"/>' for k in range(4))
    for case in range(40):
        body = _random_tree(rng, 4, [0])
        path = tmp_path / f"t{case}.xml"
        path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">{body}'
                        f"</BehaviorTree><TreeNodesModel>{model}</TreeNodesModel></root>")
        _same_ticks(import_btcpp(path), body)


def _same_ticks(imported, what: str) -> None:  # type: ignore[no-untyped-def]
    import behaviortreepy as bt

    assert imported.part is not None
    spec, order = _boolean_spec(imported.data)
    walker = TickWalker(spec)
    leaves = {leaf.name: leaf for leaf in spec.leaves}
    ids = _leaf_ids(imported.part)
    assert len(ids) == len(order)
    # BT.CPP: the original part, every leaf ID registered with the status the same draw gives.
    kinds = {n: ("condition" if leaves[n].kind == "condition" else "action") for n in order}
    by_uid: dict[int, str] = {}
    current: dict[str, object] = {}
    statuses = {Status.RUNNING: bt.NodeStatus.RUNNING, Status.SUCCESS: bt.NodeStatus.SUCCESS,
                Status.FAILURE: bt.NodeStatus.FAILURE}
    factory = bt.BehaviorTreeFactory()
    registered = set()
    for node_id, name in zip(ids, order):
        if node_id in registered or node_id in ("AlwaysSuccess", "AlwaysFailure"):
            continue
        registered.add(node_id)

        def status(node, _id=node_id):  # type: ignore[no-untyped-def]
            leaf = leaves[by_uid[int(node.uid())]]
            current["last"] = leaf.name
            return statuses[walker.leaf_status(leaf, current["args"])]

        if kinds[name] == "condition":
            factory.register_simple_condition(node_id, status)
        else:
            factory.register_simple_stateful_action(node_id, status, status, lambda _node: None)
    model = "".join(f"<{'Condition' if kinds[n] == 'condition' else 'Action'} ID={quoteattr(i)}/>"
                    for i, n in dict(zip(ids, order)).items() if i not in ("AlwaysSuccess", "AlwaysFailure"))
    text = (f'<root BTCPP_format="4" main_tree_to_execute="Part"><BehaviorTree ID="Part">{_xml(imported.part)}'
            f"</BehaviorTree><TreeNodesModel>{model}</TreeNodesModel></root>")
    tree = factory.create_tree_from_text(text)
    # BT.CPP's uids for the leaves, in tree order, from the tree it built (its log's XML).
    with tempfile.TemporaryDirectory() as folder:
        log = bt.FileLogger(tree, str(Path(folder) / "uids.btlog"))
        log.flush()
        del log
        xml = read_btlog(Path(folder) / "uids.btlog").xml
    uids = [int(u) for u in re.findall(r'<\w+ [^>]*_uid="(\d+)"[^>]*/>', xml)]
    assert len(uids) == len(order), xml
    by_uid.update(zip(uids, order))
    symbols = [s.name for s in spec.state_symbols]
    rng = np.random.default_rng(len(order))
    compared = 0
    for _ in range(300):
        x = rng.random(len(symbols))
        current["args"] = [float(v) for v in x]
        current["last"] = None
        got = tree.tick_once()
        status, active = walker.tick(x, {})[:2]
        assert str(got).split(".")[-1] == status.name, (what, dict(zip(symbols, x)))
        builtin = ids[order.index(active.name)] in ("AlwaysSuccess", "AlwaysFailure")
        if not builtin:  # BT.CPP's own AlwaysSuccess/Failure report no tick to the test
            assert current["last"] == active.name, (what, dict(zip(symbols, x)))
        compared += 1
    assert compared == 300
