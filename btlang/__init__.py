"""btlang: continuous-time behavior trees with guarantees (Sprague & Ögren).

The library in four calls (:mod:`btlang.api`)::

    import btlang
    spec = btlang.load("specs/pendulum.yaml")     # .bt or YAML, resolved and typed
    tree = btlang.regions_of(spec)                # influence regions, pathways, operating regions
    report = btlang.verify(spec)                  # every guarantee, verdict by verdict
    run = btlang.simulate(spec, samples=200)      # trajectories as numpy arrays

The stages, one subpackage each: :mod:`btlang.lang` (text → spec), :mod:`btlang.regions` (the
compiler), :mod:`btlang.check` (the guarantees), :mod:`btlang.sim` (the closed loop, campaigns),
:mod:`btlang.learn` (training), :mod:`btlang.interop` (BehaviorTree.CPP, py_trees),
:mod:`btlang.cli` (the commands). ``import btlang`` itself loads none of them: the API is imported
on first use.
"""

from __future__ import annotations

from typing import Any

from btlang.version import __version__

__all__ = ["Run", "__version__", "load", "regions_of", "simulate", "verify", "verify_safety"]


def __getattr__(name: str) -> Any:
    # PEP 562: the API (and sympy, numpy, lark behind it) only when a program asks for it.
    if name in ("Run", "load", "regions_of", "simulate", "verify", "verify_safety"):
        from btlang import api

        return getattr(api, name)
    raise AttributeError(f"module 'btlang' has no attribute {name!r}")
