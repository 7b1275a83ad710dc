"""YAML ⇄ .bt: every construct has both forms, and converting loses nothing."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from btlang.lang.document import Document
from btlang.lang.emit import to_bt, to_yaml
from btlang.lang.loader import load_document, load_text
from btlang.lang.spec import resolve

from conftest import SPECS

SPEC_FILES = sorted(p for p in SPECS.glob("*") if p.suffix in (".yaml", ".bt"))


@pytest.mark.parametrize("path", SPEC_FILES, ids=lambda p: p.name)
def test_shipped_spec_round_trips(path: Path) -> None:
    loaded = load_document(path)
    doc = loaded.document
    as_bt = load_text(to_bt(doc), "x.bt", "bt", path).document
    as_yaml = load_text(to_yaml(doc), "x.yaml", "yaml", path).document
    assert as_bt == doc
    assert as_yaml == doc
    assert load_text(to_yaml(as_bt), "y.yaml", "yaml", path).document == doc
    assert load_text(to_bt(as_yaml), "y.bt", "bt", path).document == doc
    resolve(loaded)


def test_yaml_and_bt_paper_specs_are_the_same_model() -> None:
    a = load_document(SPECS / "pendulum_paper.yaml")
    b = load_document(SPECS / "pendulum_paper.bt")
    assert a.document == b.document
    sa, sb = resolve(a), resolve(b)
    assert sa.regions == sb.regions
    assert sa.dynamics == sb.dynamics
    assert [n.name for n in sa.nodes] == [n.name for n in sb.nodes]


# --- random well-formed documents -------------------------------------------------------------
_names = st.sampled_from(["a", "b", "c", "d", "e"])
_exprs = st.sampled_from(["x", "-x", "k*x", "sin(x) + 1", "sat(x, 2)", "if x > 0 then 1 else -1",
                          "abs(x)/2", "x**2 - 3"])
_preds = st.sampled_from(["x > 0", "abs(x) <= 1", "x in [-1, 2] and not x == 0", "G", "not G",
                          "G or x < -3", "true", "false"])


@st.composite
def _node(draw: st.DrawFn, depth: int, counter: list[int]) -> dict:
    counter[0] += 1
    name = f"n{counter[0]}"
    kind = draw(st.sampled_from(["action", "condition"] + (["sequence", "fallback"] if depth < 3 else [])))
    if kind in ("sequence", "fallback"):
        kids = [draw(_node(depth + 1, counter)) for _ in range(draw(st.integers(1, 3)))]
        node: dict = {kind: kids}
        if draw(st.booleans()):
            node["name"] = name
        return node
    if kind == "condition":
        return {"condition": name, "success": draw(_preds)}
    node = {"action": name, "controller": draw(st.sampled_from(["c1", "c2"]))}
    if draw(st.booleans()):
        node["success"] = draw(st.one_of(_preds, st.just({"switching": {"inner": "G", "outer": "abs(x) <= 3",
                                                                        "initial": "auto"}})))
    if draw(st.booleans()):
        node["failure"] = draw(_preds)
    return node


@st.composite
def documents(draw: st.DrawFn) -> Document:
    data = {
        "btlang": 1,
        "system": {
            "states": {"x": {"bounds": [-5, 5]}, "th": {"angle": True}, "J": {"bounds": [0, 9], "cost": True}},
            "inputs": {"u": {"bounds": ["-k", "k"]}},
            "params": {"k": draw(st.sampled_from(["2", "pi/3", "0.5"]))},
            "dynamics": {"x": "u", "th": draw(_exprs), "J": "1"},
        },
        "regions": {"G": draw(_preds.filter(lambda p: "G" not in p))},
        "controllers": {"c1": draw(_exprs), "c2": "-k*x"},
        "tree": draw(_node(0, [0])),
    }
    if draw(st.booleans()):
        data["guarantees"] = {"theorem": draw(st.sampled_from(["constant", "switching"])), "goal": "G",
                              "domain": {"x": [-1, 1]}}
    return Document.model_validate(data)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_random_documents_round_trip(doc: Document) -> None:
    bt = load_text(to_bt(doc), "r.bt", "bt").document
    yml = load_text(to_yaml(doc), "r.yaml", "yaml").document
    assert bt == doc and yml == doc
    assert load_text(to_bt(yml), "r2.bt", "bt").document == doc
