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
