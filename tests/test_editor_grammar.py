"""The VS Code extension's TextMate grammar (editors/vscode) tokenizes every shipped `.bt` spec as
VS Code would (vscode-textmate with vscode-oniguruma, under node), ending each file with no
region left open, and an unbalanced file is caught."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EDITOR = ROOT / "editors" / "vscode"
CACHE = Path.home() / ".cache" / "btlang-tests" / "textmate"
PACKAGES = ["vscode-textmate@9", "vscode-oniguruma@2"]


@pytest.fixture(scope="module")
def node_modules() -> Path:
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node and npm are needed to run VS Code's TextMate tokenizer")
    modules = CACHE / "node_modules"
    if not all((modules / p.split("@")[0]).is_dir() for p in PACKAGES):
        CACHE.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(["npm", "install", "--no-save", "--silent", "--prefix", str(CACHE), *PACKAGES],
                              capture_output=True, text=True, timeout=300)
        if done.returncode != 0:
            pytest.skip(f"npm could not install {', '.join(PACKAGES)}: {done.stderr.strip()[:200]}")
    return modules


def _tokenize(modules: Path, files: list[Path]) -> list[dict]:  # type: ignore[type-arg]
    done = subprocess.run(["node", str(EDITOR / "tokenize.js"), str(modules),
                           str(EDITOR / "syntaxes" / "btlang.tmLanguage.json"), *map(str, files)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_every_shipped_spec_tokenizes_with_no_region_left_open(node_modules: Path) -> None:
    files = sorted(ROOT.glob("specs/**/*.bt"))
    assert len(files) >= 5
    for result in _tokenize(node_modules, files):
        assert result["open"] == 0, result["file"]
        assert result["tokens"] > 50
        scopes = set(result["scopes"])
        assert {"comment.line.number-sign.btlang", "keyword.control.tree.btlang",
                "constant.numeric.btlang", "keyword.other.declaration.btlang"} <= scopes, result["file"]


def test_an_unbalanced_block_is_left_open(node_modules: Path, tmp_path: Path) -> None:
    text = (ROOT / "specs" / "cart_wall.bt").read_text().replace("tree sequence {", "tree sequence { {")
    (tmp_path / "open.bt").write_text(text)
    (result,) = _tokenize(node_modules, [tmp_path / "open.bt"])
    assert result["open"] >= 1


def test_the_extension_declares_the_language_the_grammar_and_the_server() -> None:
    manifest = json.loads((EDITOR / "package.json").read_text())
    (language,) = manifest["contributes"]["languages"]
    assert language["extensions"] == [".bt"]
    (grammar,) = manifest["contributes"]["grammars"]
    assert (EDITOR / grammar["path"]).is_file() and grammar["scopeName"] == "source.btlang"
    assert manifest["contributes"]["configuration"]["properties"]["btlang.server.command"]["default"] == ["btlang",
                                                                                                        "lsp"]
    assert "vscode-languageclient" in manifest["dependencies"] and (EDITOR / manifest["main"]).is_file()
