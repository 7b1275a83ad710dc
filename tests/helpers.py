"""Building specs in tests without files."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from btlang.lang.document import Document
from btlang.lang.loader import LoadedDocument, SourceMap
from btlang.lang.spec import Spec, resolve


def spec_from_data(data: dict[str, Any]) -> Spec:
    doc = Document.model_validate(data)
    return resolve(LoadedDocument(doc, SourceMap("<test>", [""]), "yaml", None))


def safety_checks(spec: Spec, samples: int | None = 20) -> dict[str, Any]:
    """The checks of the safety stage alone (well-formedness and tree safety, for the spec's own
    loop), by key: the same checks, with the same verdicts, as a full run's first stage, without
    the contracts and convergence a test about safety does not read."""
    from btlang.check import Checker

    return {c.key: c for c in Checker(spec, samples=samples).run_safety().checks}


def without_period(text: str) -> str:
    """A ``.bt`` spec's text without its ``period`` line: the same tree read in continuous time."""
    lines = [line for line in text.splitlines() if not line.startswith("period ")]
    assert len(lines) == len(text.splitlines()) - 1, "the spec states one period"
    return "\n".join(lines) + "\n"


def system(states: dict[str, Any]) -> dict[str, Any]:
    return {
        "states": states,
        "inputs": {"u": {"bounds": [-1, 1]}},
        "dynamics": {name: "u" for name in states},
    }


def assert_reaches_goal_within(spec: Spec, tau0: float, starts: Any, dt: float = 0.01) -> None:
    """Every start reaches the goal within τ₀ and none enters O: the probe of a proved τ₀."""
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator

    run = Simulator(compile_tree(spec)).run(starts, tau0, dt)
    assert not run.entered_unsafe.any()
    assert np.isfinite(run.time_to_goal).all() and run.time_to_goal.max() <= tau0


def sized_tree(nodes: int, rng: np.random.Generator, shared_regions: tuple[str, ...] = ()) -> dict[str, Any]:
    """A random tree of exactly ``nodes`` nodes (2–5 children per control node, sequences and
    fallbacks alternating), for scaling: each leaf has predicates of its own over (x1, x2), or,
    with ``shared_regions``, names one of those regions as its success (many leaves, few atoms)."""
    counter = [0]

    def leaf() -> dict[str, Any]:
        counter[0] += 1
        k = counter[0]
        if shared_regions:
            return {"action": f"a{k}", "controller": "c", "success": str(rng.choice(list(shared_regions)))}
        return {"action": f"a{k}", "controller": "c",
                "success": f"x1 + {rng.integers(-3, 4)}*x2 > {rng.integers(-2, 3)}",
                "failure": f"x1 - x2 < {rng.integers(-9, -4)}"}

    def node(budget: int, depth: int) -> dict[str, Any]:
        if budget == 1:
            return leaf()
        rest = budget - 1
        kids = int(min(rest, rng.integers(2, 6)))
        cuts = np.sort(rng.choice(np.arange(1, rest), kids - 1, replace=False)) if kids > 1 else np.array([], int)
        sizes = np.diff(np.r_[0, cuts, rest])
        kind = "sequence" if depth % 2 == 0 else "fallback"
        return {kind: [node(int(b), depth + 1) for b in sizes]}

    return node(nodes, 0)


def _normalised(text: str) -> str:
    # The run time is the one figure of check's output that differs from run to run.
    lines = [re.sub(r"^(summary: .*)\(\d+(\.\d+)? s\)$", r"\1(T s)", line.rstrip()) for line in text.splitlines()]
    return "\n".join(lines) + "\n"


def _pattern(shown: str) -> re.Pattern[str]:
    """What a shown output matches: ``...`` alone on a line is any lines, within a line any text."""
    parts = []
    for line in _normalised(shown).splitlines():
        if line.strip() == "...":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            parts.append(re.escape(line).replace(re.escape("..."), r"[^\n]*?") + r"\n")
    return re.compile("".join(parts))


def assert_shows(shown: str, printed: str) -> None:
    """The output a docs block shows matches what btlang printed: a line ``...`` stands for any
    lines, ``...`` within a line for any text; trailing spaces and the run time of the ``summary:``
    line are not compared."""
    assert _pattern(shown).fullmatch(_normalised(printed)), f"the block shows:\n{shown}\nbut btlang printed:\n{printed}"
