"""Building specs in tests without files."""

from __future__ import annotations

from typing import Any

import numpy as np

from btlang.document import Document
from btlang.loader import LoadedDocument, SourceMap
from btlang.spec import Spec, resolve


def spec_from_data(data: dict[str, Any]) -> Spec:
    doc = Document.model_validate(data)
    return resolve(LoadedDocument(doc, SourceMap("<test>", [""]), "yaml", None))


def system(states: dict[str, Any]) -> dict[str, Any]:
    return {
        "states": states,
        "inputs": {"u": {"bounds": [-1, 1]}},
        "dynamics": {name: "u" for name in states},
    }


def assert_reaches_goal_within(spec: Spec, tau0: float, starts: Any, dt: float = 0.01) -> None:
    """Every start reaches the goal within τ₀ and none enters O: the probe of a proved τ₀."""
    from btlang.regions import compile_tree
    from btlang.simulate import Simulator

    run = Simulator(compile_tree(spec)).run(starts, tau0, dt)
    assert not run.entered_unsafe.any()
    assert np.isfinite(run.time_to_goal).all() and run.time_to_goal.max() <= tau0
