"""Shared paths and helpers for the test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def paper_spec():
    from btlang.lang.spec import load_spec

    return load_spec(SPECS / "pendulum_paper.yaml")


@pytest.fixture(scope="session")
def paper_compiled(paper_spec):
    from btlang.regions import compile_tree

    return compile_tree(paper_spec)
