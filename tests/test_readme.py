"""The README's example works as written: both formats load, mean the same, and check as it says."""

from __future__ import annotations

import re
from pathlib import Path

from btlang.check import check
from btlang.lang.loader import load_text
from btlang.lang.spec import load_spec, resolve
from btlang.regions import compile_tree

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def _blocks(kind: str) -> list[str]:
    """The fenced blocks of the README whose info string is ``kind``, in order."""
    out, current, info = [], None, None
    for line in README.splitlines(keepends=True):
        if line.startswith("```"):
            if current is None:
                current, info = [], line[3:].strip()
            else:
                if info == kind:
                    out.append("".join(current))
                current = None
        elif current is not None:
            current.append(line)
    return out


def test_the_readme_opens_with_the_two_commands() -> None:
    first = _blocks("sh")[0].splitlines()
    assert README.startswith("# btlang\n\n```sh\n")
    assert "btlang check specs/pendulum.yaml" in first[0] and first[1].endswith("pip install '.[test]' && pytest")


def test_the_example_in_both_formats_is_the_shipped_spec(tmp_path: Path) -> None:
    bt = next(b for b in _blocks("") if b.startswith("btlang 1"))
    yaml = _blocks("yaml")[0]
    shipped = load_spec(ROOT / "specs" / "cart_wall.bt")
    specs = [resolve(load_text(bt, str(tmp_path / "a.bt"), "bt", tmp_path / "a.bt")),
             resolve(load_text(yaml, str(tmp_path / "a.yaml"), "yaml", tmp_path / "a.yaml"))]
    for spec in specs:
        assert spec.period_exact == shipped.period_exact
        assert spec.document.model_dump() == shipped.document.model_dump()
        assert [str(n.omega) for n in compile_tree(spec).partition] == \
            [str(n.omega) for n in compile_tree(shipped).partition]


def test_the_example_checks_as_the_readme_says(tmp_path: Path) -> None:
    report = check(load_spec(ROOT / "specs" / "cart_wall.bt"))
    assert report.holds
    safety = next(c for c in report.checks if c.key == "tree-safety")
    assert safety.reading == "sampled" and safety.result.passes
    late = (ROOT / "specs" / "cart_wall.bt").read_text().replace("param a = 0.8", "param a = 0.95")
    path = tmp_path / "late.bt"
    path.write_text(late)
    refuted = next(c for c in check(load_spec(path)).checks if c.key == "tree-safety")
    assert refuted.verdict.value == "refuted" and refuted.result.counterexample is not None


def test_every_page_the_readme_links_exists() -> None:
    for link in re.findall(r"\]\(((?:docs|specs)/[^)#]+)\)", README):
        assert (ROOT / link).exists(), link


def test_the_check_output_the_readme_shows_is_what_check_prints() -> None:
    import io

    from btlang.cli import main

    shown = next(b for b in _blocks("") if "✓ proved" in b)
    out = io.StringIO()
    assert main(["check", str(ROOT / "specs" / "cart_wall.bt")], out, io.StringIO()) == 0
    printed = out.getvalue().splitlines()
    for line in shown.splitlines():
        if line.strip() != "...":
            assert line in printed, line


def test_the_tutorial_commands_run_on_a_clean_copy(tmp_path: Path) -> None:
    """The README's tutorial, command by command, in a folder holding only the shipped specs."""
    import shutil
    import subprocess
    import sys

    import pytest

    pytest.importorskip("matplotlib")  # --plot: the first README command installs the plot extra
    shutil.copytree(ROOT / "specs", tmp_path / "specs")
    tutorial = next(b for b in _blocks("sh") if "btlang regions" in b)
    commands = [line.split("#", 1)[0].split() for line in tutorial.splitlines() if line.startswith("btlang ")]
    assert [c[1] for c in commands] == ["regions", "simulate", "simulate", "export"]
    printed = {}
    for command in commands:
        done = subprocess.run([sys.executable, "-m", "btlang", *command[1:]], cwd=tmp_path, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, (command, done.stderr)
        assert "Traceback" not in done.stderr
        printed[" ".join(command)] = done.stdout
    regions, one, many, _ = printed.values()
    assert "braking" in regions and "pushing" in regions and "operating region" in regions
    assert "sampled loop: the tree ticks every 0.1 s" in one and "entered O: no" in one
    assert (tmp_path / "run.png").stat().st_size > 10_000
    assert "Monte Carlo: 1000 starts" in many
    tree_row = next(line for line in many.splitlines() if line.startswith("tree "))
    assert tree_row.split()[-2] == "0"  # entered O: none of the 1000 runs
    xml = (tmp_path / "cart.xml").read_text()
    assert 'BTCPP_format="4"' in xml and "braking" in xml and "pushing" in xml


def test_the_readme_is_short_and_says_what_btlang_is_first() -> None:
    words = README.split()
    assert len(words) <= 1500, len(words)
    opening = " ".join(words[:160])  # the two commands, what they do, then what btlang is
    assert "btlang is a specification language, checker and interpreter" in opening
