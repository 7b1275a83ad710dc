"""Inputs that are not what they claim: datasets for `train --data`, controllers that are never
real, and trees nested as deep as the readers allow — each a clear error or a correct result,
never a traceback."""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from btlang.cli import main
from btlang.lang.source import YAML_RECURSION_LIMIT, recursion_limit
from btlang.learn.train import DatasetFormatError, load_dataset, save_dataset

from conftest import SPECS


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out, err)
    return code, out.getvalue(), err.getvalue()


def _dataset(pairs: int = 5, trajectories: int = 2) -> dict[str, object]:
    return {"states": np.zeros((pairs, 4)), "controls": np.zeros(pairs), "costates": np.zeros((pairs, 4)),
            "time_to_go": np.zeros(pairs), "trajectory_index": np.arange(pairs) % trajectories,
            "starts": np.zeros((trajectories, 4)), "trajectories": trajectories, "solves": trajectories,
            "max_residual": 0.0, "max_hamiltonian_spread": 0.0, "seconds": 1.0, "sha256": "0" * 64}


# --- datasets ---------------------------------------------------------------------------------
def test_a_dataset_train_wrote_loads_back_whole(tmp_path: Path) -> None:
    save_dataset(tmp_path / "d.npz", _dataset())
    data = load_dataset(tmp_path / "d.npz")
    assert data["trajectories"] == 2 and data["states"].shape == (5, 4) and data["sha256"] == "0" * 64


def _saved(tmp_path: Path, **change: object) -> Path:
    data = _dataset()
    for key, value in change.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    path = tmp_path / "d.npz"
    np.savez(path, **data)  # type: ignore[arg-type]
    return path


@pytest.mark.parametrize("change, message", [
    ({"states": np.array([{"a": 1}] * 5, dtype=object)}, "holds Python objects, which btlang never unpickles"),
    ({"controls": None}, "no array 'controls'; the file holds costates, max_hamiltonian_spread"),
    ({"controls": np.zeros(4)}, "'controls' has 4 rows where the other arrays have 5"),
    ({"states": np.zeros((5, 3))}, r"'states' has shape \(5, 3\), expected \(N, 4\)"),
    ({"controls": np.array(["a"] * 5)}, "'controls' holds <U1 values, expected floats"),
    ({"trajectory_index": np.zeros(5)}, "'trajectory_index' holds float64 values, expected integers"),
    ({"costates": np.full((5, 4), np.nan)}, "'costates' holds non-finite values"),
    ({"trajectory_index": np.full(5, 7)}, "trajectory_index does not number the 2 trajectories"),
    ({"states": np.zeros((0, 4)), "controls": np.zeros(0), "costates": np.zeros((0, 4)), "time_to_go": np.zeros(0),
      "trajectory_index": np.zeros(0, int)}, "holds no state-control pairs"),
])
def test_a_dataset_that_is_not_one_is_refused_saying_why(change: dict, message: str, tmp_path: Path) -> None:
    with pytest.raises(DatasetFormatError, match=message):
        load_dataset(_saved(tmp_path, **change))


def test_train_on_a_bad_dataset_exits_2_with_the_reason(tmp_path: Path) -> None:
    path = _saved(tmp_path, states=np.array([None] * 5, dtype=object))
    code, _, err = run("train", str(SPECS / "pendulum.yaml"), "--data", str(path), "--quick", "--quiet",
                       "-o", str(tmp_path / "w.npz"))
    assert code == 2 and "Traceback" not in err
    assert f"--data {path}: not a readable dataset (it holds Python objects" in err
    assert not (tmp_path / "w.npz").exists()
    (tmp_path / "text.npz").write_text("not a zip")
    code, _, err = run("train", str(SPECS / "pendulum.yaml"), "--data", str(tmp_path / "text.npz"), "--quick",
                       "--quiet", "-o", str(tmp_path / "w.npz"))
    assert code == 2 and "not an .npz dataset" in err


# --- controllers that are never real ----------------------------------------------------------
@pytest.mark.parametrize("law", ["sqrt(-x**2 - 1)", "(-x**2 - 1)**0.5", "log(-abs(x) - 1)",
                                 "min(sqrt(-x**2 - 1), 1)"])
def test_a_law_that_is_never_real_is_a_located_error(law: str, tmp_path: Path) -> None:
    text = (SPECS / "cart_wall.bt").read_text().replace("controller push = 1", f"controller push = {law}")
    spec = tmp_path / "s.bt"
    spec.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), 1) if row.startswith("controller push"))
    for command in ("check", "simulate", "regions"):
        code, _, err = run(command, str(spec))
        assert code == 2 and "Traceback" not in err, err
        assert f"s.bt:{line}:" in err and "never real" in err and "^" in err


def test_a_law_undefined_on_part_of_the_domain_is_unknown_not_a_warning(tmp_path: Path) -> None:
    # sqrt(x - 5) is NaN on all of x in [-2, 1]: sympy cannot tell at load, the checks see NaN.
    text = (SPECS / "cart_wall.bt").read_text().replace("controller push = 1", "controller push = min(sqrt(x - 5), 1)")
    spec = tmp_path / "s.bt"
    spec.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would fail the run
        code, out, err = run("check", str(spec))
    assert code == 1 and err == "" and "? unknown  B₀ invariant under the tree ticked" in out
    assert "✗" not in out


# --- as deep as the readers allow --------------------------------------------------------------
def _deep_bt(depth: int) -> str:
    return "\n".join([
        "btlang 1", "state x in [-1, 1]", "input u in [-1, 1]", "dynamics {", "  x' = u", "}",
        "region O = x >= 1", "controller c = -x",
        "tree " + "sequence { " * depth + "action a(c) success false" + " }" * depth,
        "guarantees {", "  unsafe O", "  from = x <= 0", "}", ""])


def test_the_deepest_tree_converts_both_ways_and_one_more_level_is_located(tmp_path: Path) -> None:
    (tmp_path / "deep.bt").write_text(_deep_bt(200))
    yaml_file, bt_file = tmp_path / "deep.yaml", tmp_path / "back.bt"
    assert run("fmt", str(tmp_path / "deep.bt"), "--to", "yaml", "-o", str(yaml_file))[0] == 0
    assert run("fmt", str(yaml_file), "--to", "bt", "-o", str(bt_file))[0] == 0
    code, regions_yaml, _ = run("regions", str(yaml_file))
    assert code == 0 and regions_yaml == run("regions", str(tmp_path / "deep.bt"))[1]
    # One level more, written in YAML: located at the innermost node.
    with recursion_limit(YAML_RECURSION_LIMIT):  # PyYAML recurses per level
        data = yaml.safe_load(yaml_file.read_text())
        data["tree"] = {"sequence": [data["tree"]]}
        (tmp_path / "deeper.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    code, _, err = run("regions", str(tmp_path / "deeper.yaml"))
    assert code == 2 and "Traceback" not in err
    assert err.startswith(f"{tmp_path / 'deeper.yaml'}:") and "nested more than 200 levels" in err, err


def test_exact_constants_of_thousands_of_digits_print_in_every_format(tmp_path: Path) -> None:
    # q has 4 784 digits, past Python's 4 300-digit guard on int-to-text conversion, but within
    # the 10 000 digits a declared value may have.
    text = (SPECS / "cart_wall.bt").read_text().replace(
        "param a = 0.8", "param a = 0.8\nparam p = 10**299\nparam q = p*p*p*p*p*p*p*p*p*p*p*p*p*p*p*p\nparam r = 1/q"
    ).replace("region near = x > a", "region near = x > a + r")
    spec = tmp_path / "s.bt"
    spec.write_text(text)
    code, out, err = run("regions", "--format", "json", str(spec))
    assert code == 0 and err == "" and "0" * 4784 in out
    for argv in (["fmt", "--to", "yaml"], ["regions"], ["check", "--format", "json"]):
        code, out, err = run(*argv, str(spec))
        assert code in (0, 1) and "Traceback" not in err and err == "", (argv, err)


def test_a_dataset_whose_header_claims_more_than_it_holds_is_refused_before_numpy_allocates(tmp_path: Path) -> None:
    import zipfile

    path = tmp_path / "d.npz"
    save_dataset(path, _dataset())
    header = np.lib.format.header_data_from_array_1_0(np.zeros(1))
    header["shape"] = (10**13,)
    import io as _io

    raw = _io.BytesIO()
    np.lib.format.write_array_header_1_0(raw, header)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("extra.npy", raw.getvalue())
    with pytest.raises(DatasetFormatError, match="claims 10,000,000,000,000 numbers"):
        load_dataset(path)
