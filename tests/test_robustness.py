"""What a fuzzer and a hostile user found: no traceback, nothing written half-way, no file
clobbered that the user did not name, and limits that are enforced with a clear error."""

from __future__ import annotations

import contextlib
import io
import re
import os
import stat
from pathlib import Path

import numpy as np
import pytest

import btlang.mlp as mlp_module
from btlang.cli import main
from btlang.errors import SpecValidationError
from btlang.mlp import MlpFormatError, load_mlp
from btlang.lang.spec import load_spec

from conftest import SPECS

ROBOT = SPECS / "robot_door.bt"


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), stdout=out, stderr=err)
    return code, out.getvalue(), err.getvalue()


# --- command-line values ------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["--dt", "0"], ["--dt", "nan"], ["--dt", "1e-300"], ["--dt", "-1"], ["--dt", "inf"],
    ["--t-max", "nan"], ["--t-max", "inf"], ["--t-max", "-1"], ["--t-max", "1e300"], ["--t-max", "0"],
    ["--samples", "-5"], ["--samples", "0"], ["--samples", "1000000000"], ["--samples", "x"],
    ["--integrator", "events", "--t-max", "-1"], ["--check-samples", "0"],
])
def test_odd_simulate_values_are_usage_errors(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run("simulate", str(ROBOT), *argv)
    assert code == 2
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--x0", "px=1>0"], "must be a finite real number"),
    (["--x0", "px=sqrt(-1)"], "not real"),
    (["--x0", "px"], "--x0"),
    (["--samples", "5", "--starts", "Q"], "--starts Q: no region of that name"),
    (["--plot", "p.xyz"], "--plot p.xyz: give a file ending in .png"),
    (["--plot", "p"], "--plot p: give a file ending in .png"),
    (["--trace", "t.txt"], "--trace t.txt: give a file ending in .csv"),
    (["--samples", "5", "--trace", "t.csv"], "--trace and --plot record one run"),
])
def test_bad_simulate_arguments_say_what_to_write(argv: list[str], message: str, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run("simulate", str(ROBOT), *argv)
    assert code == 2 and message in err, err
    assert list(tmp_path.iterdir()) == []   # nothing written


def test_a_failing_plot_leaves_no_trace_file(tmp_path: Path) -> None:
    trace = tmp_path / "t.csv"
    code, _, err = run("simulate", str(ROBOT), "--trace", str(trace), "--plot", str(tmp_path / "no" / "p.png"))
    assert code == 2 and "does not exist" in err
    assert not trace.exists()


# --- outputs: never replace what is not a regular file; the umask decides the mode --------------------
def test_output_onto_a_symlink_is_refused_and_the_link_survives(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = tmp_path / "link.yaml"
    link.symlink_to(victim)
    code, _, err = run("fmt", str(SPECS / "pendulum_paper.bt"), "--to", "yaml", "-o", str(link))
    assert code == 2 and "not a regular file" in err
    assert link.is_symlink() and victim.read_text() == "keep me"


def test_output_onto_a_fifo_or_folder_is_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for target in (fifo, tmp_path):
        code, _, err = run("fmt", str(SPECS / "pendulum_paper.bt"), "--to", "yaml", "-o", str(target))
        assert code == 2 and "not a regular file" in err and str(target) in err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_outputs_follow_the_umask_and_errors_name_the_users_path(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        target = tmp_path / "out.yaml"
        assert run("fmt", str(SPECS / "pendulum_paper.bt"), "--to", "yaml", "-o", str(target))[0] == 0
        assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    finally:
        os.umask(old)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):   # root writes anyway
            pytest.skip("running as root")
        code, _, err = run("fmt", str(SPECS / "pendulum_paper.bt"), "--to", "yaml", "-o", str(locked / "x.yaml"))
        assert code == 2 and str(locked / "x.yaml") in err and ".btlang-" not in err
    finally:
        locked.chmod(0o700)


def test_train_never_writes_outside_the_specs_folder_unless_told(tmp_path: Path) -> None:
    folder = tmp_path / "sent"
    folder.mkdir()
    text = (SPECS / "pendulum_paper.yaml").read_text()
    spec_path = folder / "evil.yaml"
    spec_path.write_text(text.replace("pendulum/mlp.npz", "../clobbered.npz"))
    code, _, err = run("train", str(spec_path), "--quick", "--quiet")
    assert code == 2 and "points outside the spec's folder" in err and "--out" in err
    assert not (tmp_path / "clobbered.npz").exists()


# --- weights files -------------------------------------------------------------------------------------
def _weights(tmp_path: Path, **overrides: np.ndarray) -> Path:
    arrays = {"W0": np.ones((5, 3)), "b0": np.zeros(3), "W1": np.ones((3, 1)), "b1": np.zeros(1),
              "input_mean": np.zeros(5), "input_std": np.ones(5)}
    arrays.update(overrides)
    path = tmp_path / "w.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("bad", [{"input_mean": np.full(5, np.nan)}, {"input_std": np.full(5, np.inf)},
                                 {"input_std": np.zeros(5)}, {"b1": np.array([np.nan])}])
def test_non_finite_weights_are_refused_at_load(bad: dict, tmp_path: Path) -> None:
    with pytest.raises(MlpFormatError):
        load_mlp(_weights(tmp_path, **bad))


def test_an_npy_under_an_npz_name_and_a_symlink_loop_are_clear_errors(tmp_path: Path) -> None:
    npy = tmp_path / "w.npz"
    with open(npy, "wb") as fh:
        np.save(fh, np.ones(3))
    with pytest.raises(MlpFormatError, match="not an .npz archive"):
        load_mlp(npy)
    loop = tmp_path / "loop.npz"
    loop.symlink_to(loop)
    with pytest.raises(MlpFormatError):
        load_mlp(loop)


def test_a_decompression_bomb_is_refused_before_it_is_inflated(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "w.npz"
    np.savez_compressed(path, W0=np.zeros((5, 4000)), b0=np.zeros(4000), W1=np.zeros((4000, 1)), b1=np.zeros(1))
    assert path.stat().st_size < 10_000   # zeros compress: the file is small, the arrays are not
    monkeypatch.setattr(mlp_module, "MAX_WEIGHTS_BYTES", 100_000)
    with pytest.raises(MlpFormatError, match="inflates to"):
        load_mlp(path)


# --- spec limits and honest output ---------------------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    ("horizon 60", "horizon 0"), ("horizon 60", "horizon -5"),
])
def test_a_horizon_that_is_not_positive_is_a_located_error(change: str, message: str, tmp_path: Path) -> None:
    path = tmp_path / "r.bt"
    path.write_text(ROBOT.read_text().replace(change, message))
    with pytest.raises(SpecValidationError, match="the horizon must be a number of seconds") as info:
        load_spec(path)
    assert info.value.format().startswith(f"{path}:")


def test_a_huge_sample_count_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "d.yaml"
    path.write_text((SPECS / "double_integrator.yaml").read_text().replace("samples: 200", "samples: 1000000000"))
    code, _, err = run("check", str(path))
    assert code == 2 and "samples" in err and "Traceback" not in err


def test_simulate_without_a_goal_says_so_instead_of_no(tmp_path: Path) -> None:
    path = tmp_path / "r.bt"
    text = ROBOT.read_text()
    start = text.index("guarantees {")
    path.write_text(text[:start])
    code, out, err = run("simulate", str(path), "--x0", "px=-5,py=0", "--t-max", "5")
    assert code == 0, err
    assert "reached G: — (the spec names no guarantees.goal)" in out
    assert "entered O: — (the spec names no guarantees.unsafe)" in out


# --- YAML: the 1.2 core schema, names that are identifiers ---------------------------------------------
@pytest.mark.parametrize("text, value", [("0x1F", "0x1F"), ("017", 17), ("12:30:00", "12:30:00"), ("yes", "yes"),
                                         ("2001-12-14", "2001-12-14"), ("1_000", "1_000"), ("7", 7), ("-2.5", -2.5),
                                         ("true", True), ("~", None)])
def test_plain_yaml_scalars_follow_the_yaml_1_2_core_schema(text: str, value: object) -> None:
    from btlang.lang.loader import parse_yaml

    data, _ = parse_yaml(f"key: {text}\n", "t.yaml")
    assert data["key"] == value and type(data["key"]) is type(value)


def test_graph_output_cannot_be_broken_out_of_by_a_name() -> None:
    code, out, err = run("graph", str(SPECS.parent / "tests" / "data" / "bad" / "y_name_injection.yaml"))
    assert code == 2 and out == "" and "cannot name a node" in err


@pytest.mark.parametrize("path", ['pendulum/m\\"lp.npz', "pendulum/a\\nb.npz", "a\\u0000b.npz", "x" * 300 + ".npz"])
def test_a_weights_path_with_quotes_newlines_nul_or_300_characters_is_a_located_error(path: str,
                                                                                       tmp_path: Path) -> None:
    spec = tmp_path / "p.yaml"
    spec.write_text((SPECS / "pendulum.yaml").read_text().replace("mlp: pendulum/mlp.npz", f'mlp: "{path}"'))
    code, out, err = run("fmt", str(spec), "--to", "bt")
    assert code == 2 and out == "" and "is not a weights path btlang reads" in err
    assert err.startswith(f"{spec}:")


def test_python_m_btlang_runs_from_the_checkout_root() -> None:
    """With a normal (non-editable) install, the checkout's btlang/ folder shadows the installed
    package there; the grammar must still be found (it is not inside btlang/ in the source tree)."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "btlang", "fmt", "specs/robot_door.bt", "--to", "yaml"],
                            cwd=SPECS.parent, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("btlang: 1")


def _fallback_of(leaves: int) -> str:
    head = ["btlang: 1", "system:", "  states:", "    x: {bounds: [-10, 10]}", "  inputs:", "    u: {bounds: [-1, 1]}",
            "  dynamics:", "    x: u", "regions:", "  A: x >= 0", "  B: x <= 1", "controllers:", "  c: -x", "tree:",
            "  fallback:"]
    body = [f"    - action: a{i}\n      controller: c\n      success: {'AB'[i % 2]}\n      failure: {'BA'[i % 2]}"
            for i in range(leaves)]
    return "\n".join(head + body) + "\n"


def test_a_wide_tree_naming_two_regions_compiles_and_a_tree_past_the_limit_is_a_clear_error(tmp_path: Path) -> None:
    from btlang.lang.spec import MAX_TREE_NODES

    wide = tmp_path / "wide.yaml"
    wide.write_text(_fallback_of(2000))  # more than 200 s in `regions` before the compiler shared names
    out, err = io.StringIO(), io.StringIO()
    assert main(["regions", str(wide)], out, err) == 0, err.getvalue()
    text = out.getvalue()
    # A row per node and a warning per leaf that never runs: linear, a few hundred bytes per node.
    assert len(text.splitlines()) < 4100 and len(text) < 300 * 2000, len(text)
    big = tmp_path / "big.yaml"
    big.write_text(_fallback_of(MAX_TREE_NODES + 10))
    out, err = io.StringIO(), io.StringIO()
    assert main(["regions", str(big)], out, err) == 2
    text = err.getvalue()
    assert f"more than {MAX_TREE_NODES} nodes" in text and "split the tree into subtrees" in text
    # Located at the first node past the limit: node N is leaf a(N-1), after 15 header lines and
    # N - 1 leaves of 4 lines each.
    assert f"big.yaml:{16 + 4 * (MAX_TREE_NODES - 1)}:7:" in text.splitlines()[0]
    assert out.getvalue() == "" and "Traceback" not in text
    fits = tmp_path / "fits.yaml"
    fits.write_text(_fallback_of(MAX_TREE_NODES - 1))  # the fallback and its leaves: exactly the limit
    assert len(load_spec(fits).leaves) == MAX_TREE_NODES - 1


def test_non_utf8_bytes_and_a_repeated_guarantee_are_located(tmp_path: Path) -> None:
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"btlang: 1\nsystem:\n  states:\n    x: {bounds: [-1, 1]}\n  dynamics:\n    x: caf\xe9\n")
    err = io.StringIO()
    assert main(["fmt", str(bad), "--to", "bt"], io.StringIO(), err) == 2
    first = err.getvalue().splitlines()[0]
    assert first.startswith(f"{bad}:6:11: syntax error: spec is not UTF-8 text (byte 0xe9")
    assert "save the file as UTF-8" in err.getvalue() and "Traceback" not in err.getvalue()
    text = (SPECS / "robot_door.bt").read_text().replace("guarantees {", "guarantees {\n  samples 20\n  samples 30", 1)
    twice = tmp_path / "twice.bt"
    twice.write_text(text)
    err = io.StringIO()
    assert main(["fmt", str(twice), "--to", "yaml"], io.StringIO(), err) == 2
    line = 1 + text[:text.index("guarantees {")].count("\n")
    assert err.getvalue().startswith(f"{twice}:{line}:1: invalid spec: `samples` given twice in guarantees")


def test_the_events_integrator_names_the_time_it_failed(tmp_path: Path) -> None:
    # ẋ = x² + 1 from x = 2 blows up at t = π/2 − atan 2 ≈ 0.4636 s, not at the segment's start.
    spec = tmp_path / "blow.yaml"
    spec.write_text("btlang: 1\nsystem:\n  states:\n    x: {bounds: [-1e30, 1e30]}\n  inputs:\n"
                    "    u: {bounds: [-1, 1]}\n  dynamics:\n    x: x**2 + u\nregions:\n  G: x >= 1e29\n"
                    "  O: x <= -1e29\ncontrollers:\n  c: 1\ntree:\n  sequence:\n    - action: go\n"
                    "      controller: c\n      success: G\nguarantees:\n  unsafe: O\n  goal: G\n")
    err = io.StringIO()
    code = main(["simulate", str(spec), "--integrator", "events", "--x0", "x=2", "--t-max", "5", "--force"],
                io.StringIO(), err)
    assert code == 2 and "Traceback" not in err.getvalue()
    t = float(err.getvalue().split("failed at t = ")[1].split()[0])
    assert abs(t - (np.pi / 2 - np.arctan(2.0))) < 1e-3 and "under leaf 'go'" in err.getvalue()


def test_concrete_regions_name_the_metadata_symbols_they_keep(tmp_path: Path) -> None:
    # 16 leaves in a sequence: the later influence regions are too large to substitute and keep
    # node metadata symbols (S1, F2, R2, ...); each one printed is explained.
    import re

    head = ["btlang: 1", "system:", "  states:", "    x: {bounds: [-10, 10]}", "  inputs:", "    u: {bounds: [-1, 1]}",
            "  dynamics:", "    x: u", "regions:"] + [f"  A{i}: x >= {i}/10" for i in range(16)]
    body = [f"    - action: a{i}\n      controller: c\n      success: A{i}\n      failure: A{(i + 1) % 16}"
            for i in range(16)]
    spec = tmp_path / "mid.yaml"
    spec.write_text("\n".join(head + ["controllers:", "  c: -x", "tree:", "  sequence:"] + body) + "\n")
    out = io.StringIO()
    assert main(["regions", str(spec), "--concrete"], out, io.StringIO()) == 0
    text = out.getvalue()
    table, legend = text.split("metadata symbols left in regions too large to substitute:\n")
    used = set(re.findall(r"\b[SFR]\d+\b", table))
    explained = set(re.findall(r"^  ([SFR]\d+): ", legend, flags=re.M))
    assert used and used <= explained
    assert "  F1: failure region of node 1 (a0)" in legend


def _nested(levels: int, fmt: str) -> str:
    if fmt == "yaml":
        head = ("btlang: 1\nsystem:\n  states:\n    x: {bounds: [-1, 1]}\n  inputs:\n    u: {bounds: [-1, 1]}\n"
                "  dynamics:\n    x: u\ncontrollers:\n  c: -x\ntree: ")
        return head + "{sequence: [" * levels + "{action: z, controller: c, success: x > 0}" + "]}" * levels + "\n"
    head = "btlang 1\nstate x in [-1, 1]\ninput u in [-1, 1]\ndynamics {\n  x' = u\n}\ncontroller c = { u = -x }\ntree "
    return head + "sequence {\n" * levels + "action z(c) success x > 0\n" + "}\n" * levels


@pytest.mark.parametrize("fmt", ["yaml", "bt"])
@pytest.mark.parametrize("levels", [210, 260, 1000, 3000])
def test_a_tree_nested_too_deeply_is_a_located_error_at_any_depth(tmp_path: Path, fmt: str, levels: int) -> None:
    # Each depth trips a different layer (btlang's level limit, pydantic's validation depth, the
    # converters' recursion, PyYAML's composer): every one is located, none is a traceback.
    spec = tmp_path / f"deep.{fmt}"
    spec.write_text(_nested(levels, fmt))
    out, err = io.StringIO(), io.StringIO()
    assert main(["regions", str(spec)], out, err) == 2
    first = err.getvalue().splitlines()[0]
    assert re.match(rf"{re.escape(str(spec))}:\d+:\d+: ", first), first
    assert "nested" in first and "Traceback" not in err.getvalue() and out.getvalue() == ""
    if levels == 210:
        assert "more than 200 levels" in first


@pytest.mark.parametrize("fmt", ["yaml", "bt"])
def test_a_tree_two_hundred_levels_deep_loads(tmp_path: Path, fmt: str) -> None:
    spec = tmp_path / f"deep.{fmt}"
    spec.write_text(_nested(199, fmt))
    assert len(load_spec(spec).nodes) == 200


@pytest.mark.parametrize("command", ["check", "simulate", "certify", "train"])
def test_a_negative_seed_is_refused_before_any_work(command: str) -> None:
    # Found by the command-line fuzzer: `check --seed -1` reached numpy ("expected non-negative integer").
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main([command, str(SPECS / "robot_door.bt"), "--seed", "-1"], out, err)
    assert code == 2 and "--seed" in err.getvalue() and "from 0 to" in err.getvalue()
    assert "Traceback" not in err.getvalue()


def test_fmt_converts_a_spec_whose_weights_are_not_there_yet(tmp_path: Path) -> None:
    spec = tmp_path / "p.yaml"
    spec.write_text((SPECS / "pendulum.yaml").read_text().replace("pendulum/mlp.npz", "later/w.npz"))
    out, err = io.StringIO(), io.StringIO()
    assert main(["fmt", str(spec), "--to", "bt"], out, err) == 0, err.getvalue()
    assert 'mlp "later/w.npz"' in out.getvalue()
    # ... while commands that run the network still say the file is missing, located.
    assert main(["regions", str(spec)], io.StringIO(), err) == 2 and "later/w.npz" in err.getvalue()


# --- side files are written like outputs: never through a symlink -----------------------------------
def test_weights_and_datasets_are_never_written_through_a_symlink(tmp_path) -> None:
    import numpy as np

    from btlang.errors import BtlangError
    from btlang.learn.train import save_dataset
    from btlang.mlp import Mlp

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    mlp = Mlp((np.ones((1, 2)), np.ones((2, 1))), (np.zeros(2), np.zeros(1)), np.zeros(1), np.ones(1))
    for name, write in (("w.npz", lambda p: mlp.save(p)),
                        ("data.npz", lambda p: save_dataset(p, {"states": np.zeros((2, 4))}))):
        link = tmp_path / name
        link.symlink_to(victim)
        with pytest.raises(BtlangError, match="not a regular file"):
            write(link)
        assert victim.read_text() == "keep me" and link.is_symlink()
    mlp.save(tmp_path / "fresh.npz")  # a new name is written, atomically
    assert (tmp_path / "fresh.npz").is_file() and not list(tmp_path.glob(".btlang-*"))


def test_train_refuses_a_symlinked_side_file_before_any_work(tmp_path, capsys) -> None:
    import shutil

    from btlang.cli import main

    folder = tmp_path / "spec"
    shutil.copytree(Path(__file__).parent.parent / "specs" / "pendulum", folder / "pendulum")
    shutil.copy(Path(__file__).parent.parent / "specs" / "pendulum.yaml", folder / "pendulum.yaml")
    victim = tmp_path / "victim.json"
    victim.write_text("keep me")
    provenance = folder / "pendulum" / "mlp.provenance.json"
    provenance.unlink(missing_ok=True)
    provenance.symlink_to(victim)
    code = main(["train", str(folder / "pendulum.yaml"), "--quick"])
    err = capsys.readouterr().err
    assert code == 2 and "provenance file" in err and "not a regular file" in err and "Traceback" not in err
    assert victim.read_text() == "keep me"


def test_a_weights_file_that_claims_more_than_it_holds_is_refused_before_numpy_allocates(tmp_path) -> None:
    import io
    import zipfile

    import numpy as np

    from btlang.mlp import MlpFormatError, load_mlp

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**7, 10**6)})
    with zipfile.ZipFile(tmp_path / "huge.npz", "w") as z:
        z.writestr("W0.npy", header.getvalue() + b"\0" * 100)
    with pytest.raises(MlpFormatError, match=r"W0.npy claims 10,000,000,000,000 numbers but holds"):
        load_mlp(tmp_path / "huge.npz")
    many = tmp_path / "many.npz"  # 3·10⁷ float16 weights: under the byte cap, over the parameter cap
    np.savez(many, W0=np.zeros((1, 30_000_000), dtype=np.float16), b0=np.zeros(30_000_000, dtype=np.float16))
    with pytest.raises(MlpFormatError, match="more than the 20,000,000 btlang runs"):
        load_mlp(many)


@pytest.mark.parametrize("path", ["/dev/zero", "fifo"])
def test_a_weights_or_network_path_that_is_not_a_file_says_so_and_never_blocks(tmp_path, path) -> None:
    import os

    from btlang.mlp import MlpFormatError, load_mlp
    from btlang.onnx_import import NetworkFormatError, load_onnx

    if path == "fifo":
        path = str(tmp_path / "fifo")
        os.mkfifo(path)
    with pytest.raises(MlpFormatError, match="is not a regular file"):
        load_mlp(path)
    with pytest.raises(NetworkFormatError, match="is not a regular file"):
        load_onnx(path)


def test_fmt_and_certify_never_write_onto_the_spec_they_read(tmp_path, capsys) -> None:
    import shutil

    from btlang.cli import main

    spec = tmp_path / "cart.bt"
    shutil.copy(Path(__file__).parent.parent / "specs" / "cart_wall.bt", spec)
    before = spec.read_text()
    assert main(["fmt", str(spec), "--to", "bt", "-o", str(spec)]) == 2
    assert "is the spec this command reads" in capsys.readouterr().err and spec.read_text() == before
    assert main(["certify", str(spec), "--leaf", "pushing", "-o", str(spec)]) == 2
    assert "is the spec this command reads" in capsys.readouterr().err and spec.read_text() == before
    assert main(["certify", str(spec), "--leaf", "pushing", "-o", str(tmp_path / "copy.yaml")]) == 2
    assert "name the copy with the same suffix (.bt)" in capsys.readouterr().err
    assert not (tmp_path / "copy.yaml").exists()


def test_a_huge_angle_multiple_is_checked_in_bounded_memory(tmp_path: Path) -> None:
    """sympy's trigonometric simplification rewrites sin(n·x) by multiple-angle formulas whose size grows with n;
    the checker keeps it to small multiples, so sin(10¹²·x) gets a verdict, not a MemoryError."""
    import resource
    import subprocess
    import sys

    spec = tmp_path / "angles.yaml"
    spec.write_text("btlang: 1\nsystem:\n  states:\n    x: {bounds: [-1, 1]}\n  inputs:\n    u: {bounds: [-1, 1]}\n"
                    "  dynamics:\n    x: u\nregions:\n  O: abs(x) > 0.9\n  G: abs(x) <= 0.1\n"
                    "controllers:\n  k: sat(sin(10^12*x) - x, 1)\n"
                    "tree:\n  sequence:\n    - action: a\n      controller: k\n      success: G\n"
                    "guarantees:\n  unsafe: O\n")

    def limit_memory() -> None:  # about 10× what the check needs; without the guard it exhausts 4 GB
        resource.setrlimit(resource.RLIMIT_AS, (1536 * 2**20, 1536 * 2**20))

    done = subprocess.run([sys.executable, "-m", "btlang", "check", str(spec)], capture_output=True, text=True,
                          preexec_fn=limit_memory, timeout=300)
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and "unknown" in done.stdout
