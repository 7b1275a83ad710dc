"""The public API: its docstring examples run, its arrays agree with the simulator's, and
``import btlang`` stays light."""

from __future__ import annotations

import doctest
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import btlang
import btlang.api
from btlang.errors import BtlangError

ROOT = Path(__file__).resolve().parent.parent


def test_the_api_docstring_examples_run() -> None:
    result = doctest.testmod(btlang.api, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 5 and result.failed == 0


@pytest.mark.slow
def test_the_notebook_example_runs() -> None:
    result = doctest.testfile(str(ROOT / "docs" / "api.md"), module_relative=False)
    assert result.attempted > 5 and result.failed == 0


def test_a_runs_arrays_are_the_simulators_trajectory() -> None:
    spec = btlang.load(ROOT / "specs" / "robot_door.bt")
    run = btlang.simulate(spec, x0=[{"px": -8, "py": -6}, {"px": 5}], t_max=20)
    assert run.states.shape == (2000, 2, 2) and run.inputs.shape == (2000, 2, 2) and run.leaves.shape == (2000, 2)
    assert np.array_equal(run.states[0], [[-8, -6], [5, 0]])
    # The time each leaf was active, from the names at each tick, is the simulator's own account.
    for name, seconds in run.batch.leaf_time.items():
        assert np.allclose((run.leaves == name).sum(axis=0) * 0.01, seconds)
    # The spec ticks every 0.05 s: the state enters the goal between two ticks (the time to the
    # goal, at the simulator's 0.01 s samples), and the tree sees it at the next tick.
    assert spec.period == 0.05
    first = run.times[np.argmax(run.leaves == "at_goal", axis=0)]
    assert np.all(first >= run.time_to_goal - 1e-9) and np.all(first - run.time_to_goal < spec.period + 1e-9)
    assert np.allclose(first / spec.period, np.round(first / spec.period))


def test_bad_arguments_are_located_errors() -> None:
    spec = btlang.load(ROOT / "specs" / "robot_door.bt")
    with pytest.raises(BtlangError, match="no state named q"):
        btlang.simulate(spec, x0={"q": 1})
    with pytest.raises(BtlangError, match="x0 or samples"):
        btlang.simulate(spec)
    with pytest.raises(BtlangError, match="no region named nowhere"):
        btlang.simulate(spec, samples=3, starts="nowhere")


def test_importing_btlang_loads_none_of_the_machinery() -> None:
    code = "import sys, btlang; print(btlang.__version__, 'sympy' in sys.modules, 'btlang.check' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.split() == [btlang.__version__, "False", "False"]
