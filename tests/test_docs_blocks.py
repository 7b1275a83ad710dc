"""Every fenced block of docs/*.md is run or checked as its info string says (README.md: test_readme.py).

The info strings, and how each kind of block is tested:

- ``sh``: commands a user runs, one ``btlang ...`` command per line (a ``# comment`` may follow). The
  lines run in order, as ``python -m btlang ...``, in a temporary copy of specs/ (the working folder is
  the copy's parent, so ``specs/...`` paths resolve, nothing is written into the checkout, and a file one
  line writes is there for the next). Each must exit 0, or N where its comment says ``exit code N``. A
  block whose command needs an optional extra is skipped, naming the extra, when it is not installed.
- ``sh-manual``: commands a test cannot run (a Dask cluster on several hosts, an editor, npm, pip, a
  real-time Groot2 server). Every ``btlang ...`` command in them must be accepted by the command line's
  argument parser; a ``pip install`` must name extras pyproject.toml declares, a ``cd`` a folder of the
  repository, an ``npm install`` a folder with a package.json.
- ``console``: ``$ btlang ...`` on the first line, then what it prints on standard output. The command
  runs as in ``sh``, and its output must match the rest of the block: a line ``...`` stands for any number
  of lines, ``...`` inside a line for any text within that line; trailing spaces and the run time at the
  end of the ``summary:`` line are not compared; everything else is, exactly.
- ``diagnostic``: an error message ``btlang check`` prints, ``FILE:LINE:COL: message`` first. The spec it
  implies (``DIAGNOSTIC_SPECS``: the message's subject at that line and column) is written to FILE in the
  specs/ copy and checked: exit code 2, and standard error matches the block as in ``console``.
- ``bt`` / ``yaml``: a spec. A complete one (first line ``btlang 1`` / ``btlang: 1``) is written into the
  specs/ copy, so the files it names resolve against the shipped ones, and must load (``btlang.load``). A
  fragment's first line names the shipped spec it is part of (``# from specs/NAME``), and each of its other
  lines with code must be a line of that file, indentation and ``#`` comments aside.
- ``python``: runs in a subprocess in the copy's parent, as a doctest when it has ``>>>`` prompts (the
  outputs shown are compared), else as a script; exit code 0. Every example also compiles in the default
  run, for when the run itself is slow.
- ``text``: a diagram; not run, and it may hold no command.

A block whose run checks a pendulum spec in full (20-30 s each) is marked slow: the ``console`` block of the
paper's pendulum is still compared by default (tests/test_check.py, from the report it computes), and the
``python`` block still compiles.
"""

from __future__ import annotations

import doctest
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from btlang.cli.arguments import EXIT_INVALID

from helpers import assert_shows

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
KINDS = {"sh", "sh-manual", "console", "diagnostic", "bt", "yaml", "python", "text"}
TIMEOUT = 600

# Blocks whose run costs more than the default run's budget: the full checks of the two pendulum specs.
# The paper's is compared with its block in the default run too, by tests/test_check.py, from the report
# that file computes anyway (the same checks, rendered by the same function the command prints with).
SLOW_MARKERS = ("btlang check specs/pendulum.yaml", 'btlang.load("specs/pendulum.yaml")',
                "btlang check specs/pendulum_paper.yaml")

# What a block's commands need that btlang does not depend on: (text in the block, module, why it is needed).
EXTRAS = [("--btlog", "behaviortreepy", "the btcpp extra: pip install '.[btcpp]'"),
          ("--groot2", "behaviortreepy", "the btcpp extra: pip install '.[btcpp]'"),
          (".onnx", "onnx", "the onnx extra: pip install '.[onnx]'"),
          ("import matplotlib", "matplotlib", "the plot extra: pip install '.[plot]'")]


@dataclass(frozen=True)
class Block:
    page: str
    line: int          # the opening fence's line, counted from 1
    info: str
    text: str

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}:{self.info or 'none'}"


def _blocks() -> list[Block]:
    out = []
    for path in sorted(DOCS.glob("*.md")):
        opened, body = None, []
        for number, line in enumerate(path.read_text().splitlines(keepends=True), 1):
            if line.lstrip().startswith("```"):
                # An indented fence would be a block this reader misses or misreads.
                assert line.startswith("```"), f"{path.name}:{number}: indented fence"
                if opened is None:
                    opened, body = (number, line[3:].strip()), []
                else:
                    out.append(Block(path.name, opened[0], opened[1], "".join(body)))
                    opened = None
            elif opened is not None:
                body.append(line)
        assert opened is None, f"{path.name}:{opened[0]}: a block is never closed"
    return out


BLOCKS = _blocks()


def _params(*kinds: str, runs: bool = True) -> list:
    """The blocks of these kinds; those whose run is costly marked slow, when the test runs them."""
    def slow(block: Block) -> bool:
        return runs and any(marker in block.text for marker in SLOW_MARKERS)

    return [pytest.param(b, id=b.id, marks=[pytest.mark.slow] if slow(b) else []) for b in BLOCKS if b.info in kinds]


def _workdir(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "specs", tmp_path / "specs")
    return tmp_path


def _need_extras(text: str) -> None:
    for marker, module, why in EXTRAS:
        if marker in text:
            pytest.importorskip(module, reason=why)


def _btlang(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "btlang", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=TIMEOUT)


def _command(line: str) -> tuple[list[str], int]:
    """A ``btlang ...`` line as arguments, and the exit code its comment gives (0 when it names none)."""
    expected = re.search(r"#.*\bexit code (\d+)", line)
    words = shlex.split(line, comments=True)
    assert words[0] == "btlang" and not {"&&", "|", ";", "&"} & set(words), f"not one btlang command: {line}"
    return words[1:], int(expected.group(1)) if expected else 0


def _code_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]


def test_every_block_has_a_known_info_string() -> None:
    unknown = [b.id for b in BLOCKS if b.info not in KINDS]
    assert not unknown, f"blocks without an info string of {sorted(KINDS)}: {unknown}"


def test_a_diagram_holds_no_command() -> None:
    for block in BLOCKS:
        if block.info == "text":
            commands = [line for line in block.text.splitlines() if re.match(r"\s*(\$ )?btlang ", line)]
            assert not commands, f"{block.id}: a command in a text block is never run: {commands}"


@pytest.mark.parametrize("block", _params("sh"))
def test_the_commands_run(block: Block, tmp_path: Path) -> None:
    _need_extras(block.text)
    cwd = _workdir(tmp_path)
    for line in _code_lines(block.text):
        args, expected = _command(line)
        done = _btlang(args, cwd)
        assert done.returncode == expected, f"{line}\nexit code {done.returncode}\n{done.stdout}{done.stderr}"


def _check_manual_command(words: list[str]) -> None:
    from btlang.cli import build_parser

    if words[0] == "btlang":
        try:
            build_parser().parse_args(words[1:])
        except SystemExit as exit_:
            pytest.fail(f"the command line refuses {shlex.join(words)} (exit code {exit_.code})")
    elif words[:2] == ["pip", "install"]:
        declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
        for extras in re.findall(r"\[([^\]]*)\]", " ".join(words[2:])):
            assert set(extras.split(",")) <= set(declared), f"{shlex.join(words)}: an extra pyproject.toml lacks"


@pytest.mark.parametrize("block", _params("sh-manual", runs=False))
def test_the_manual_commands_are_well_formed(block: Block) -> None:
    for line in _code_lines(block.text):
        cwd = ROOT
        words = shlex.split(line, comments=True)
        # A line may chain commands (&&) or put one in the background (&); each is checked on its own.
        commands = [[]]
        for word in words:
            if word in ("&&", "&", ";"):
                commands.append([])
            else:
                commands[-1].append(word)
        for command in filter(None, commands):
            if command[0] == "cd":
                cwd = cwd / command[1]
                assert cwd.is_dir(), f"{line}: no folder {command[1]}"
            elif command[:2] == ["npm", "install"]:
                assert (cwd / "package.json").is_file(), f"{line}: no package.json in {cwd}"
            else:
                _check_manual_command(command)


@pytest.mark.parametrize("block", _params("console"))
def test_the_output_shown_is_what_btlang_prints(block: Block, tmp_path: Path) -> None:
    _need_extras(block.text)
    first, _, shown = block.text.partition("\n")
    assert first.startswith("$ ") and "\n$ " not in "\n" + shown, f"{block.id}: one `$ btlang ...` line, first"
    args, expected = _command(first[2:])
    done = _btlang(args, _workdir(tmp_path))
    assert done.returncode == expected, f"{first}\nexit code {done.returncode}\n{done.stderr}"
    assert_shows(shown, done.stdout)


# The specs the diagnostics imply, by a phrase of their message: the line it names holds what the
# message is about, at the column it names; comment lines pad the spec to that line.
SPEC_HEAD = ["btlang 1", "state x in [-1, 1]", "input u in [-1, 1]", "dynamics {", "  x' = u", "}",
             "region G = abs(x) <= 0.1", "region O = abs(x) >= 0.9"]
SPEC_TAIL = ["guarantees {", "  unsafe O", "  goal G", "}"]
DIAGNOSTIC_SPECS = {
    "unknown name 'G2'": (["controller c = sat(-x, 1)", "tree sequence {"], "  action go(c) success G2",
                          ["}", *SPEC_TAIL]),
    "network 'net.onnx': node 3 (Exp)": ([], 'controller c = onnx "net.onnx" inputs [x]',
                                         ["tree sequence {", "  action go(c) success G", "}", *SPEC_TAIL]),
}


def _write_net_with_exp_at_node_3(path: Path) -> None:
    """A network of one input: a hidden layer and its ReLU, an output layer, then an Exp (node 3)."""
    import numpy as np
    from onnx import TensorProto, helper, numpy_helper, save

    def const(name: str, value: np.ndarray):
        return numpy_helper.from_array(np.asarray(value, dtype=np.float32), name)

    nodes = [helper.make_node("Gemm", ["x", "W0", "b0"], ["h0"], transB=1), helper.make_node("Relu", ["h0"], ["a0"]),
             helper.make_node("Gemm", ["a0", "W1", "b1"], ["h1"], transB=1), helper.make_node("Exp", ["h1"], ["y"])]
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 1])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 1])],
                              [const("W0", np.ones((4, 1))), const("b0", np.zeros(4)),
                               const("W1", np.ones((1, 4))), const("b1", np.zeros(1))])
    save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), str(path))


@pytest.mark.parametrize("block", _params("diagnostic"))
def test_the_diagnostic_shown_is_what_btlang_prints(block: Block, tmp_path: Path) -> None:
    _need_extras(block.text)
    first = block.text.splitlines()[0]
    where = re.match(r"(\S+?):(\d+):(\d+): ", first)
    assert where, f"{block.id}: a diagnostic starts with FILE:LINE:COL:"
    implied = [spec for phrase, spec in DIAGNOSTIC_SPECS.items() if phrase in first]
    assert len(implied) == 1, f"{block.id}: DIAGNOSTIC_SPECS has no spec for {first!r}"
    before, target, after = implied[0]
    padding = int(where.group(2)) - 1 - len(SPEC_HEAD) - len(before)
    assert padding >= 0, f"{block.id}: the implied spec is longer than the line the message names"
    cwd = _workdir(tmp_path)
    spec = cwd / where.group(1)
    spec.write_text("\n".join([*SPEC_HEAD, *["#"] * padding, *before, target, *after]) + "\n")
    if ".onnx" in target:
        _write_net_with_exp_at_node_3(spec.parent / "net.onnx")
    done = _btlang(["check", where.group(1)], cwd)
    assert done.returncode == EXIT_INVALID, done.stdout + done.stderr
    assert_shows(block.text, done.stderr)


def _fragment_problems(text: str) -> list[str]:
    """The lines of a fragment that are not lines of the shipped spec its first line names."""
    named = re.fullmatch(r"#\s*from\s+(specs/\S+)", text.splitlines()[0].strip())
    if named is None:
        return ["a fragment's first line names its spec: # from specs/NAME"]

    def bare(line: str) -> str:
        return line.split("#")[0].strip()

    shipped = {bare(line) for line in (ROOT / named.group(1)).read_text().splitlines()}
    return [line for line in text.splitlines()[1:] if bare(line) and bare(line) not in shipped]


def test_the_fragment_rule_finds_lines_the_spec_lacks() -> None:
    assert _fragment_problems("# from specs/cart_wall.bt\nparam a = 0.8\n") == []
    assert _fragment_problems("# from specs/cart_wall.bt\nparam a = 0.95\n") == ["param a = 0.95"]


@pytest.mark.parametrize("block", _params("bt", "yaml"))
def test_the_spec_loads(block: Block, tmp_path: Path) -> None:
    import btlang

    complete = re.match(r"btlang:? 1\b", block.text)
    if not complete:
        assert _fragment_problems(block.text) == [], block.id
        return
    spec = _workdir(tmp_path) / "specs" / f"block.{block.info}"
    spec.write_text(block.text)
    btlang.load(spec)


@pytest.mark.parametrize("block", _params("python", runs=False))
def test_the_python_compiles(block: Block) -> None:
    examples = doctest.DocTestParser().get_examples(block.text) if ">>>" in block.text else []
    for source in [e.source for e in examples] or [block.text]:
        compile(source, block.id, "single" if examples else "exec")


@pytest.mark.parametrize("block", _params("python"))
def test_the_python_runs(block: Block, tmp_path: Path) -> None:
    _need_extras(block.text)
    cwd = _workdir(tmp_path)
    if ">>>" in block.text:
        (cwd / "block.txt").write_text(block.text)
        args = ["-m", "doctest", "block.txt"]
    else:
        (cwd / "block.py").write_text(block.text)
        args = ["block.py"]
    done = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
