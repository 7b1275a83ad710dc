"""The library's entry points: a spec loaded, its regions compiled, its guarantees checked, its tree
run — the four things the command line does, as functions that return data.

>>> import btlang
>>> spec = btlang.load("specs/robot_door.bt")
>>> tree = btlang.regions_of(spec)
>>> [leaf.node.name for leaf in tree.partition]    # the leaves whose operating region is not empty
['at_goal', 'to_door', 'to_goal']
>>> report = btlang.verify(spec, samples=20)
>>> report.holds, report.exit_code
(True, 0)
>>> run = btlang.simulate(spec, x0={"px": -8, "py": -6}, t_max=30)
>>> run.states.shape          # (ticks, starts, states)
(3000, 1, 2)
>>> bool(run.reached_goal[0]), bool(run.entered_unsafe[0])
(True, False)
>>> runs = btlang.simulate(spec, samples=50, t_max=60, seed=1)
>>> int(runs.reached_goal.sum()), runs.time_to_goal.shape
(50, (50,))
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.check import Checker, Report
from btlang.errors import BtlangError
from btlang.lang.spec import Spec, load_spec
from btlang.regions import CompiledTree, compile_tree
from btlang.sim.simulate import BatchResult, Simulator
from btlang.sim.workers import CHUNK

START_SEED_OFFSET = 17  # the seed offset `btlang simulate --samples` draws its starts with


def load(path: str | Path) -> Spec:
    """The spec in ``path`` (``.bt`` or YAML), resolved and typed; a located
    :class:`~btlang.errors.BtlangError` when it is not valid."""
    return load_spec(path)


def regions_of(spec: Spec) -> CompiledTree:
    """The tree's influence regions, pathways and operating regions (``btlang regions``)."""
    return compile_tree(spec)


def verify(spec: Spec, samples: int | None = None, seed: int = 0, validated: bool = False, *,
           compiled: CompiledTree | None = None, executor: Executor | None = None, spec_path: str | Path | None = None,
           chunk_size: int = CHUNK, progress: Callable[[str], None] | None = None) -> Report:
    """Every check that applies to ``spec`` (``btlang check``): ``report.holds`` is True only when
    every guarantee is proved or tested with no undischarged assumption. ``samples`` per tested
    claim (default: the spec's, else 200); ``validated`` also tries validated integration on the
    tested reach claims.

    The tested claims' simulations can run on an ``executor`` (a process pool, Dask) in pieces of
    ``chunk_size`` starts; its workers load the spec from ``spec_path``. The verdicts do not depend
    on the executor or the number of workers."""
    checker = Checker(spec, compiled, seed=seed, samples=samples, validated=validated, executor=executor,
                      spec_path=str(spec_path) if spec_path is not None else None, chunk_size=chunk_size)
    checker.progress = progress  # told each stage's name as it starts (the command line's status line)
    return checker.run()


def verify_safety(spec: Spec, samples: int | None = None, seed: int = 0, *,
                  compiled: CompiledTree | None = None, progress: Callable[[str], None] | None = None) -> Report:
    """The checks ``btlang simulate`` runs first (:meth:`Checker.run_safety`): well-formedness,
    the tree's safety and the template's roles; ``report.holds`` then says only that these hold.
    ``progress`` is told the name of each stage as it starts."""
    checker = Checker(spec, compiled, seed=seed, samples=samples)
    checker.progress = progress
    return checker.run_safety()


@dataclass
class Run:
    """Trajectories of a tree (or of one controller alone), one column per start.

    ``times`` (T,), ``states`` (T, N, n) in the order of :attr:`state_names`, ``inputs`` (T, N, m)
    in the order of :attr:`input_names`, ``leaves`` (T, N) the name of the active leaf at each tick;
    per start: ``time_to_goal`` (NaN where never reached), ``reached_goal``, ``entered_unsafe``,
    ``in_goal_at_end``, ``escape_time`` (when its state left every float bound within a step, NaN
    where never; the run is frozen from then on) and the ``final`` state. ``batch`` is the
    simulator's full result."""

    times: NDArray[np.float64]
    states: NDArray[np.float64]
    inputs: NDArray[np.float64]
    leaves: NDArray[np.str_]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    batch: BatchResult

    @property
    def time_to_goal(self) -> NDArray[np.float64]:
        return self.batch.time_to_goal

    @property
    def reached_goal(self) -> NDArray[np.bool_]:
        return ~np.isnan(self.batch.time_to_goal)

    @property
    def entered_unsafe(self) -> NDArray[np.bool_]:
        return self.batch.entered_unsafe

    @property
    def in_goal_at_end(self) -> NDArray[np.bool_]:
        return self.batch.in_goal_at_end

    @property
    def escape_time(self) -> NDArray[np.float64]:
        return self.batch.escape_time

    @property
    def final(self) -> NDArray[np.float64]:
        return self.batch.final

    def to_dataframe(self) -> Any:
        """One row per (tick, start): time, start, each state and input, the active leaf (needs
        pandas, which btlang does not depend on)."""
        try:
            import pandas as pd
        except ImportError:
            raise BtlangError("Run.to_dataframe needs pandas: pip install pandas") from None
        T, N = self.leaves.shape
        columns: dict[str, Any] = {"t": np.repeat(self.times, N), "start": np.tile(np.arange(N), T)}
        columns |= {name: self.states[:, :, j].ravel() for j, name in enumerate(self.state_names)}
        columns |= {name: self.inputs[:, :, j].ravel() for j, name in enumerate(self.input_names)}
        columns["leaf"] = self.leaves.ravel()
        return pd.DataFrame(columns)


def simulate(spec: Spec, x0: Mapping[str, float] | Sequence[Mapping[str, float]] | None = None,
             samples: int | None = None, t_max: float = 60.0, dt: float = 0.01, seed: int = 0,
             starts: str | None = None, controller: str | None = None, backend: str = "numpy",
             record: bool = True) -> Run:
    """Run the tree (``btlang simulate``): from the state ``x0`` (a mapping of state names to
    values; unnamed states start at 0), from several such states, or from ``samples`` states drawn
    with ``seed`` from the region named ``starts`` (default: outside the unsafe region), as the
    command line draws them. ``controller`` runs one controller alone instead of the tree.
    ``record=False`` keeps only the per-start outcomes (no trajectories, less memory)."""
    if (x0 is None) == (samples is None):
        raise BtlangError("simulate: give x0 or samples, not both")
    compiled = compile_tree(spec)
    names = tuple(spec.states)
    if x0 is not None:
        rows = [x0] if isinstance(x0, Mapping) else list(x0)
        unknown = sorted({k for r in rows for k in r} - set(names))
        if unknown:
            raise BtlangError(f"simulate: no state named {', '.join(unknown)}; the states are {', '.join(names)}")
        X0 = np.array([[float(r.get(n, 0.0)) for n in names] for r in rows])
    else:
        assert samples is not None
        X0 = _sampled_starts(spec, compiled, samples, seed, starts)
    sim = Simulator(compiled, backend=backend)
    batch = sim.run(X0, t_max, dt, only=controller, record=record)
    trace = batch.trace
    if record:
        # Leaf ids to names; an id that names no leaf (none active: the tree returned) is "".
        ids = trace["leaf"].astype(np.int64)
        names_by_id = np.full(max([*sim.leaves, int(ids.max(initial=0))]) + 2, "", dtype=object)
        for leaf_id, leaf in sim.leaves.items():
            names_by_id[leaf_id] = leaf.name
        leaves = names_by_id[np.where(ids >= 0, ids, len(names_by_id) - 1)].astype(str)
        times, states, inputs = trace["t"], trace["x"], trace["u"]
    else:
        times, states = np.zeros(0), np.zeros((0, len(X0), len(names)))
        inputs, leaves = np.zeros((0, len(X0), len(spec.inputs))), np.zeros((0, len(X0)), dtype=str)
    return Run(times, states, inputs, leaves, names, tuple(spec.inputs), batch)


def _sampled_starts(spec: Spec, compiled: CompiledTree, samples: int, seed: int,
                    starts: str | None) -> NDArray[np.float64]:
    g = spec.guarantees
    if starts is not None:
        if starts not in spec.regions:
            raise BtlangError(f"simulate: no region named {starts}; the spec has {', '.join(spec.regions)}")
        where = spec.regions[starts]
    elif g is not None and g.unsafe is not None:
        where = ~spec.regions[g.unsafe]
    else:
        raise BtlangError("simulate: samples needs guarantees.unsafe in the spec, or starts=REGION")
    X0 = Checker(spec, compiled, samples=40).sample(where, samples, seed + START_SEED_OFFSET)
    if len(X0) < samples:
        raise BtlangError(f"simulate: only {len(X0)} of {samples} starts found in the start region")
    return X0


__all__ = ["Run", "load", "regions_of", "simulate", "verify", "verify_safety"]
