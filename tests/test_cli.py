"""End-to-end: the `btlang` command on the shipped specs."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from btlang.cli import main
from btlang.lang.document import Document
from btlang.lang.loader import load_document, load_text

from conftest import SPECS


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), stdout=out, stderr=err)
    return code, out.getvalue(), err.getvalue()


def test_fmt_from_another_directory_uses_the_packaged_grammar(tmp_path: Path) -> None:
    spec = SPECS / "pendulum_paper.bt"
    result = subprocess.run([sys.executable, "-m", "btlang", "fmt", str(spec), "--to", "yaml"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    doc = load_text(result.stdout, "out.yaml", "yaml", spec).document
    assert doc == load_document(spec).document


def test_the_program_entry_point_keeps_main_s_exit_codes_and_streams(tmp_path: Path) -> None:
    """`btlang` and `python -m btlang` run cli.run (collector tuned, heap frozen at exit): the
    exit code, stdout and stderr are still main's, for a success, a failed input and a usage error."""
    from importlib.metadata import entry_points

    assert entry_points(group="console_scripts")["btlang"].value == "btlang.cli:run"
    bad = tmp_path / "bad.yaml"
    bad.write_text("btlang: 1\ntree: {action: a, controller: c, success: 'x >'}\n")
    for argv, code in ((["regions", str(SPECS / "pendulum_paper.yaml")], 0), (["regions", str(bad)], 2),
                       (["regions"], 2)):
        result = subprocess.run([sys.executable, "-m", "btlang", *argv], cwd=tmp_path, capture_output=True,
                                text=True, timeout=120)
        assert result.returncode == code, result.stderr
        assert "Traceback" not in result.stderr
        if code == 0:
            assert result.stdout == run(*argv)[1] and result.stderr == ""
        else:
            assert result.stdout == "" and result.stderr.strip()


def test_fmt_to_bt_writes_a_file(tmp_path: Path) -> None:
    target = tmp_path / "paper.bt"
    code, out, err = run("fmt", str(SPECS / "pendulum_paper.yaml"), "--to", "bt", "-o", str(target))
    assert code == 0 and out == "" and err == ""
    assert target.read_text().startswith("btlang 1")


def test_schema_validates_the_shipped_yaml() -> None:
    code, out, _ = run("schema")
    assert code == 0
    schema = json.loads(out)
    assert schema["title"] == "btlang spec (YAML)"
    assert set(schema["required"]) == {"btlang", "system", "tree"}
    assert schema == json.loads(json.dumps(Document.model_json_schema() | {
        "$schema": schema["$schema"], "title": schema["title"]}))
    jsonschema = pytest.importorskip("jsonschema")
    data = yaml.safe_load((SPECS / "pendulum_paper.yaml").read_text())
    jsonschema.validate(data, schema)


def test_regions_text_shows_the_paper_result() -> None:
    code, out, _ = run("regions", str(SPECS / "pendulum_paper.yaml"))
    assert code == 0
    assert "S1 ∩ (C ∪ G)ᶜ" in out and "S1 ∩ (C ∪ G)" in out and "S1ᶜ" in out
    assert "𝔖 = {0, 5}" in out and "𝔉 = {0, 1, 2, 4, 5}" in out
    assert "leaf high_cost never executes its controller" in out


@pytest.mark.parametrize("fmt", ["latex", "json"])
def test_regions_other_formats(fmt: str) -> None:
    code, out, _ = run("regions", str(SPECS / "pendulum_paper.bt"), "--format", fmt)
    assert code == 0 and out
    if fmt == "json":
        assert json.loads(out)["partition"] == [1, 4, 5]


@pytest.mark.parametrize("level", ["--concrete", "--metadata", "--abstract"])
def test_regions_levels(level: str) -> None:
    code, out, _ = run("regions", str(SPECS / "pendulum_paper.yaml"), level)
    assert code == 0
    if level == "--concrete":
        assert "abs(y) <=" in out and "m_safety" in out


@pytest.mark.parametrize("fmt", ["dot", "mermaid"])
def test_graph(fmt: str) -> None:
    code, out, _ = run("graph", str(SPECS / "pendulum_paper.yaml"), "--format", fmt)
    assert code == 0
    assert ("digraph" in out) if fmt == "dot" else out.startswith("flowchart TD")
    assert "model_based" in out and "u_MB" in out


def test_usage_errors_exit_2() -> None:
    assert run("fmt")[0] == 2
    assert run("nonsense")[0] == 2
    code, _, err = run("regions", "missing.yaml")
    assert code == 2 and "missing.yaml: cannot read: no such file" in err and "Traceback" not in err
    code, _, err = run("regions", "spec.txt")
    assert code == 2 and "cannot tell the format" in err


def test_huge_spec_is_refused(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    big.write_text("btlang: 1\nregions:\n  G: \"" + "x" * 10_000_000 + "\"\n")
    code, _, err = run("regions", str(big))
    assert code == 2 and "limit" in err


# --- defaults that could mislead ------------------------------------------------------------------------
ZERO_IN_O = """btlang 1
state x in [-2, 2]
input u in [-1, 1]
dynamics {
  x' = u
}
region O = x < 1
controller c = 1
tree sequence {
  action go(c) success false
}
guarantees {
  unsafe O
}
"""


def test_the_default_start_is_never_a_state_of_the_unsafe_region(tmp_path) -> None:
    import io

    spec = tmp_path / "s.bt"
    spec.write_text(ZERO_IN_O)
    out = io.StringIO()
    assert main(["simulate", str(spec), "--t-max", "1"], out, io.StringIO()) in (0, 1)
    assert "start: a state of the start set B₀" in out.getvalue() and "entered O: no" in out.getvalue()


def test_an_x0_outside_the_declared_bounds_abbreviations_and_a_compare_with_nothing_to_compare_are_errors(tmp_path) -> None:
    import io

    spec = tmp_path / "s.bt"
    spec.write_text(ZERO_IN_O)
    err = io.StringIO()
    assert main(["simulate", str(spec), "--x0", "x=5"], io.StringIO(), err) == 2
    assert "outside the bounds the spec declares" in err.getvalue()
    assert main(["simulate", str(SPECS / "robot_door.bt"), "--samp", "20"], io.StringIO(), io.StringIO()) == 2
    err = io.StringIO()
    assert main(["simulate", str(SPECS / "robot_door.bt"), "--samples", "20", "--compare", "--t-max", "2"],
                io.StringIO(), err) == 2
    assert "has neither role" in err.getvalue()


def test_check_shows_its_stage_on_a_terminal_and_writes_no_frames_into_a_log() -> None:
    import io

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, log = Terminal(), io.StringIO()
    assert main(["check", str(SPECS / "cart_wall.bt")], io.StringIO(), tty) == 0
    shown = tty.getvalue()
    assert "[check] well-formedness" in shown and "[check] the leaf graph" in shown and shown.endswith("\r\x1b[2K")
    assert main(["check", str(SPECS / "cart_wall.bt")], io.StringIO(), log) == 0
    assert log.getvalue() == ""


def test_simulate_and_certify_show_what_they_do_on_a_terminal_and_nothing_in_a_log(tmp_path) -> None:
    import io

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    run = ["simulate", str(SPECS / "robot_door.bt"), "--x0", "px=-8,py=3", "--t-max", "2"]
    tty, log = Terminal(), io.StringIO()
    assert main(run, io.StringIO(), tty) == 0
    shown = tty.getvalue()
    assert "[simulate] sampled-loop safety" in shown and "[simulate] simulating the run" in shown
    assert shown.endswith("\r\x1b[2K")
    assert main(run, io.StringIO(), log) == 0 and log.getvalue() == ""
    assert main([*run, "--quiet"], io.StringIO(), tty := Terminal()) == 0 and tty.getvalue() == ""
    pull = tmp_path / "pull.bt"
    pull.write_text("btlang 1\nstate x in [-2, 2]\ninput u in [-1, 1]\ndynamics {\n  x' = u\n}\n"
                    "region O = abs(x) > 3/2\nregion S = abs(x) <= 1/10\ncontroller k = sat(-x, 1)\n"
                    "tree fallback {\n  action pull(k) success S\n}\nguarantees {\n  unsafe O\n}\n")
    tty = Terminal()
    assert main(["certify", str(pull), "--leaf", "pull"], io.StringIO(), tty) == 0
    assert "[certify] proving candidate 1" in tty.getvalue() and tty.getvalue().endswith("\r\x1b[2K")


def test_bt_text_in_a_yaml_file_and_a_bare_x0_get_messages_that_say_what_to_do(tmp_path) -> None:
    import io
    import shutil

    wrong = tmp_path / "cart.yaml"
    shutil.copy(SPECS / "cart_wall.bt", wrong)
    err = io.StringIO()
    assert main(["check", str(wrong)], io.StringIO(), err) == 2
    assert "this is a .bt spec" in err.getvalue()
    err = io.StringIO()
    assert main(["simulate", str(SPECS / "cart_wall.bt"), "--x0", "T"], io.StringIO(), err) == 2
    assert "is not name=value" in err.getvalue() and "--x0 'x=0.5, v=0'" in err.getvalue()


def test_every_option_has_help_and_the_exit_codes_are_in_the_help() -> None:
    import argparse

    from btlang.cli.app import build_parser
    from btlang.cli.arguments import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK, EXIT_TERMINATED

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    silent = [(name, action.dest) for name, sub in commands.choices.items() for action in sub._actions
              if not action.help]
    assert silent == []
    text = parser.format_help()
    for code in (EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED, EXIT_TERMINATED):
        assert re.search(rf"^  {code} +\S", text, re.M), code
    assert "--version" in text


def test_the_shell_completes_commands_and_options(tmp_path: Path) -> None:
    pytest.importorskip("argcomplete")
    import os

    answers = tmp_path / "completions"
    for line, expected in (("btlang sim", "simulate"), ("btlang check --for", "--format")):
        env = {**os.environ, "_ARGCOMPLETE": "1", "COMP_LINE": line, "COMP_POINT": str(len(line)),
               "_ARGCOMPLETE_STDOUT_FILENAME": str(answers), "_ARGCOMPLETE_IFS": "\n"}
        subprocess.run([sys.executable, "-m", "btlang"], env=env, capture_output=True, timeout=60)
        assert expected in answers.read_text().split(), answers.read_text()


def test_a_spec_path_that_is_not_a_regular_file_is_refused_before_anything_is_read(tmp_path: Path) -> None:
    import os
    import time

    (tmp_path / "folder.yaml").mkdir()
    os.mkfifo(tmp_path / "pipe.yaml")  # opening it for reading would wait for a writer
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")  # reading it would never end
    for name, said in (("folder.yaml", "it is a directory"), ("pipe.yaml", "not a regular file"),
                       ("zero.yaml", "not a regular file")):
        start = time.monotonic()
        code, _, err = run("check", str(tmp_path / name))
        assert code == 2 and f"{name}: cannot read: {said}" in err and "Traceback" not in err, err
        assert time.monotonic() - start < 30, name


def test_a_bad_start_names_the_option_and_what_to_write() -> None:
    door = str(SPECS / "robot_door.bt")
    code, _, err = run("simulate", door, "--x0", "px=1,pz=2")
    assert code == 2 and err.startswith("--x0: invalid argument: 'pz' is not a state of the spec")
    assert "its states: px, py" in err
    code, _, err = run("simulate", door, "--x0", "px=e")
    assert code == 2 and "'e' is not a constant" in err and "such as pi/2" in err
