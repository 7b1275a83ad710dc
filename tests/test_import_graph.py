"""The import graph of btlang and region_checker: no cycles, no private names across modules, no
import against the layers, and region_checker standalone.

Every import statement counts, the ones inside functions too (a lazy import is still a
dependency, only a later one). ``from pkg import sub`` where ``sub`` is a module is an edge to
that module; ``from pkg import name`` is an edge to the package's ``__init__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("btlang", "region_checker")


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _owner(name: str, modules: dict[str, Path]) -> str | None:
    """The module ``name`` lives in (a dotted name may go past a module into its attributes)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _graph() -> tuple[dict[str, set[str]], list[str]]:
    modules = _modules()
    edges: dict[str, set[str]] = {m: set() for m in modules}
    private = []
    for module, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [_owner(a.name, modules) for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = []
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    if full in modules:
                        targets.append(full)
                        continue
                    targets.append(_owner(node.module, modules))
                    if a.name.startswith("_") and not a.name.startswith("__") and _owner(node.module, modules):
                        private.append(f"{module} imports {node.module}.{a.name}")
            else:
                continue
            edges[module] |= {t for t in targets if t is not None and t != module}
    return edges, private


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph, as a path that returns to its start, or None (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        path.append(v)
        for w in sorted(edges[v]):
            if state.get(w) == 1:
                return path[path.index(w):] + [w]
            if w not in state and (found := visit(w)) is not None:
                return found
        path.pop()
        state[v] = 2
        return None

    for v in sorted(edges):
        if v not in state and (found := visit(v)) is not None:
            return found
    return None


def test_no_module_imports_in_a_cycle() -> None:
    edges, _ = _graph()
    assert _cycle(edges) is None, " → ".join(_cycle(edges) or [])


def test_no_module_imports_another_modules_private_names() -> None:
    _, private = _graph()
    assert not private, private


def test_region_checker_imports_nothing_of_btlang() -> None:
    edges, _ = _graph()
    upward = sorted(f"{m} → {t}" for m, ts in edges.items() if m.startswith("region_checker")
                    for t in ts if t.startswith("btlang"))
    assert not upward, upward


def test_the_cycle_finder_finds_a_cycle() -> None:
    # The check above is only as good as this: a graph with a cycle through three nodes.
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


# The layers a spec goes through, lowest first; a module may import its own layer and those below.
# The checker and the simulator are one layer: tested claims simulate, campaigns sample start sets.
LAYERS = (("btlang.version", "btlang.errors", "btlang.mlp", "btlang.network", "btlang.onnx_import", "btlang.onnx_export",
           "btlang.output",
           "btlang.kernels"), ("btlang.lang",), ("btlang.regions",),
          ("btlang.check", "btlang.sim"), ("btlang.learn", "btlang.interop", "btlang.lsp"), ("btlang.api", "btlang.cli"),
          ("btlang", "btlang.__main__"))


def _layer(module: str) -> int | None:
    """The module's layer; ``btlang`` itself (the package's ``__init__``: the API) is the highest."""
    for rank, prefixes in enumerate(LAYERS):
        if any(module == p or (p != "btlang" and module.startswith(p + ".")) for p in prefixes):
            return rank
    return None


def test_every_btlang_module_has_a_layer() -> None:
    edges, _ = _graph()
    assert not [m for m in edges if m.startswith("btlang") and _layer(m) is None]


def _upward(edges: dict[str, set[str]]) -> list[str]:
    return sorted(f"{m} → {t}" for m, ts in edges.items() if m.startswith("btlang")
                  for t in ts if t.startswith("btlang") and (_layer(t) or 0) > (_layer(m) or 0))


def test_no_module_imports_a_layer_above_its_own() -> None:
    edges, _ = _graph()
    assert not _upward(edges), _upward(edges)


def test_the_layer_rule_finds_an_upward_import() -> None:
    assert _upward({"btlang.lang.spec": {"btlang.sim.simulate"}, "btlang.cli.app": {"btlang.lang.spec"}}) == \
        ["btlang.lang.spec → btlang.sim.simulate"]


# A module is one responsibility; past this many lines it is time to split it by one.
MAX_MODULE_LINES = 450


def test_no_module_is_longer_than_the_limit() -> None:
    long = {name: n for name, path in _modules().items() if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, long


def test_every_package_folder_is_installed() -> None:
    """A subpackage missing from pyproject's package list works from the checkout and is absent
    from a real install."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {".".join(p.parent.relative_to(ROOT).parts) for package in PACKAGES
               for p in (ROOT / package).rglob("__init__.py")}
    assert folders <= listed, sorted(folders - listed)
