"""Monte Carlo campaigns through one execution seam (:mod:`btlang.sim.workers`): chunks of starts, each seeded from the
campaign's seed, run on any ``concurrent.futures.Executor`` — inline, a local process pool
(``--workers N``), or a Dask cluster (``client.get_executor()``) — and combined in chunk order.

The chunks and their seeds depend only on the number of starts and the seed, never on how many
workers run them, so the summary is bit-identical for 1, 2 or 4 workers. A campaign of at most one
chunk draws its starts with the seed ``simulate`` always used (seed + 17), so its numbers are those
of earlier releases.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.sim.workers import CHUNK, run_tasks, worker_allocator

START_SEED_OFFSET = 17

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Chunk:
    index: int
    size: int
    seed: int


def plan(samples: int, seed: int, chunk: int = CHUNK) -> list[Chunk]:
    """The campaign's chunks: sizes and seeds from the sample count and the seed alone."""
    count = max(1, math.ceil(samples / chunk))
    sizes = [samples // count + (1 if k < samples % count else 0) for k in range(count)]
    if count == 1:
        return [Chunk(0, samples, seed + START_SEED_OFFSET)]
    children = np.random.SeedSequence(seed).spawn(count)
    return [Chunk(k, n, int(c.generate_state(1)[0])) for k, (n, c) in enumerate(zip(sizes, children))]


@lru_cache(maxsize=4)
def _loaded(spec_path: str, check_samples: int, backend: str = "numpy") -> tuple[Any, Any, Any]:
    """Spec, checker (for sampling) and simulator, once per worker process."""
    from btlang.check import Checker
    from btlang.regions import compile_tree
    from btlang.sim.simulate import Simulator
    from btlang.lang.spec import load_spec

    spec = load_spec(spec_path)
    compiled = compile_tree(spec)
    return spec, Checker(spec, compiled, samples=check_samples), Simulator(compiled, backend=backend)


def run_chunk(spec_path: str, starts: str | None, chunk: Chunk, t_max: float, dt: float,
              runs: tuple[tuple[str, str | None], ...],
              run_progress: Callable[[str, float], None] | None = None, backend: str = "numpy") -> dict[str, Any]:
    """One chunk: its starts drawn from ``starts`` (a region name; None: outside the unsafe region)
    with the chunk's seed, then every run (the tree, or a controller alone) from the same starts,
    on the simulator's ``backend``."""
    with worker_allocator():
        return _run_chunk(spec_path, starts, chunk, t_max, dt, runs, run_progress, backend)


def _run_chunk(spec_path: str, starts: str | None, chunk: Chunk, t_max: float, dt: float,
               runs: tuple[tuple[str, str | None], ...],
               run_progress: Callable[[str, float], None] | None, backend: str) -> dict[str, Any]:
    spec, checker, sim = _loaded(spec_path, 40, backend)
    g = spec.guarantees
    where = spec.regions[starts] if starts else ~spec.regions[g.unsafe]
    X0 = checker.sample(where, chunk.size, chunk.seed)
    out: dict[str, Any] = {"index": chunk.index, "starts": X0, "runs": {}}
    cost = [j for j, st in enumerate(spec.states.values()) if st.cost]
    for name, only in runs:
        step = (lambda f, name=name: run_progress(name, f)) if run_progress is not None else None
        res = sim.run(X0, t_max, dt, only=only, progress=step)
        out["runs"][name] = {
            "time_to_goal": res.time_to_goal, "in_goal_at_end": res.in_goal_at_end,
            "entered_unsafe": res.entered_unsafe, "min_margin": res.min_margin,
            "final_cost": res.final[:, cost[0]] if cost else np.full(len(X0), np.nan),
            "switches": res.switches, "max_switches_per_second": res.max_switches_per_second,
            "escape_time": res.escape_time,
        }
    return out


def execute(executor: Executor | None, spec_path: str, starts: str | None, chunks: list[Chunk], t_max: float,
            dt: float, runs: tuple[tuple[str, str | None], ...],
            progress: Callable[[int, int, int], None] | None = None,
            run_progress: Callable[[str, float], None] | None = None,
            finished: dict[int, dict[str, Any]] | None = None,
            on_result: Callable[[dict[str, Any]], None] | None = None,
            backend: str = "numpy") -> list[dict[str, Any]]:
    """Every chunk, on ``executor`` (None: here), returned in chunk order. Chunks already in
    ``finished`` (by index) are not run again; each newly finished one goes to ``on_result`` as
    soon as it is done (a campaign folder writes it), and to ``progress`` (chunks done, total,
    starts run here). A chunk that fails is retried once; a second failure stops the campaign with
    the chunk's seed range in the message. ``run_progress`` (run name, fraction) follows each run
    inside a chunk, when run here."""
    results = dict(finished or {})
    todo = [c for c in chunks if c.index not in results]
    ran = 0

    def record(k: int, result: dict[str, Any]) -> None:
        nonlocal ran
        c = todo[k]
        results[c.index] = result
        ran += c.size
        if on_result is not None:
            on_result(result)
        if progress:
            progress(len(results), len(chunks), ran)

    if progress and results:
        progress(len(results), len(chunks), 0)
    if executor is None:
        for k, c in enumerate(todo):
            record(k, run_chunk(spec_path, starts, c, t_max, dt, runs, run_progress, backend))
    else:
        run_tasks(executor, run_chunk, [(spec_path, starts, c, t_max, dt, runs, None, backend) for c in todo],
                  lambda k: f"chunk {todo[k].index} ({todo[k].size} starts, seed {todo[k].seed})", record)
    return [results[c.index] for c in chunks]


class DaskExecutor(Executor):
    """A Dask cluster as a ``concurrent.futures.Executor`` (``Client.get_executor()``) that also
    closes its client — and the local cluster it started, for ``local:N`` — on shutdown."""

    def __init__(self, client: Any, cluster: Any = None):
        self._client, self._cluster = client, cluster
        self._inner = client.get_executor()

    @classmethod
    def connect(cls, scheduler: str) -> DaskExecutor:
        """``tcp://HOST:PORT`` (a running scheduler) or ``local:N`` (N single-threaded worker
        processes on this machine, loopback only)."""
        from btlang.errors import BtlangError

        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise BtlangError("--scheduler needs dask.distributed: pip install 'btlang[dask]'") from None
        if scheduler.startswith("local:"):
            count = scheduler.split(":", 1)[1]
            if not count.isdigit() or not 1 <= int(count) <= 1024:
                raise BtlangError(f"--scheduler {scheduler}: write local:N with N a worker count from 1 to 1024")
            cluster = LocalCluster(n_workers=int(count), threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None)
            return cls(Client(cluster), cluster)
        _check_address(scheduler)
        return cls(_connect(Client, scheduler))

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._inner.shutdown(wait=wait and not cancel_futures)
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


SCHEDULER_TIMEOUT_S = 30.0
_ADDRESS = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]{1,253}):(?P<port>[0-9]{1,5})")


def _check_address(scheduler: str) -> None:
    """tcp://HOST:PORT with a host name, an IPv4 address or a bracketed IPv6 one and a port in
    1..65535, before anything connects."""
    from btlang.errors import BtlangError

    match = _ADDRESS.fullmatch(scheduler)
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise BtlangError(f"--scheduler {scheduler[:80]}: write tcp://HOST:PORT of a running `dask scheduler` "
                          "(e.g. tcp://10.0.0.5:8786, tcp://[::1]:8786), or local:N")


def _connect(client: Any, scheduler: str) -> Any:
    """A Dask client of ``scheduler``, or a clear error within SCHEDULER_TIMEOUT_S: the handshake
    runs in a thread that is given up on, so a listener that accepts and never answers (or answers
    with something that is not Dask) cannot hang the command."""
    import threading

    from btlang.errors import BtlangError

    outcome: dict[str, Any] = {}

    def attempt() -> None:
        try:
            outcome["client"] = client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except BaseException as err:  # noqa: BLE001 - reported below, whatever the comm raised
            outcome["error"] = err

    thread = threading.Thread(target=attempt, name="btlang-dask-connect", daemon=True)
    thread.start()
    thread.join(SCHEDULER_TIMEOUT_S + 5)
    if "client" in outcome:
        return outcome["client"]
    why = (f"no answer within {SCHEDULER_TIMEOUT_S:g} s" if thread.is_alive()
           else f"{type(outcome['error']).__name__}: {str(outcome['error'])[:120]}")
    raise BtlangError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({why}); write tcp://HOST:PORT "
                      "of a running `dask scheduler`, or local:N")


# --- statistics users can quote -------------------------------------------------------------------------
def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper–Pearson) interval for a binomial rate k/n."""
    from scipy.stats import beta

    alpha = 1 - level
    lo = 0.0 if k == 0 else float(beta.ppf(alpha / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - alpha / 2, k + 1, n - k))
    return lo, hi


def quantile_intervals(values: Array, quantiles: tuple[float, ...],
                       level: float = 0.95) -> dict[str, dict[str, float]]:
    """Each quantile of ``values`` with a distribution-free interval from the order statistics:
    [x_(l), x_(u)] with l, u the binomial(n, q) quantiles at (1 − level)/2 and (1 + level)/2 — the
    number of samples below the true q-quantile is binomial(n, q). One sort, no resampling: memory
    O(n), so 10⁷ starts summarize in a fraction of a gigabyte."""
    from scipy.stats import binom

    n = len(values)
    if n == 0:
        return {}
    ordered = np.sort(values)
    a = (1 - level) / 2
    out = {}
    for q in quantiles:
        lo = int(np.clip(binom.ppf(a, n, q) - 1, 0, n - 1))
        hi = int(np.clip(binom.ppf(1 - a, n, q), 0, n - 1))
        out[f"p{round(q * 100)}"] = {"value": float(np.quantile(ordered, q)), "low": float(ordered[lo]),
                                     "high": float(ordered[hi])}
    return out


def paired_difference(a: NDArray[np.bool_], b: NDArray[np.bool_], seed: int, resamples: int = 2000,
                      level: float = 0.95) -> dict[str, float]:
    """Rate(a) − rate(b) over the same starts, with a paired percentile-bootstrap interval.

    Each start's difference is −1, 0 or 1, so a bootstrap resample is fully described by how many
    of each it draws: a multinomial draw of the three counts, the same distribution as resampling
    the starts, in memory O(resamples) instead of O(resamples × starts)."""
    diff = a.astype(np.int8) - b.astype(np.int8)
    n = len(diff)
    counts = np.array([np.count_nonzero(diff == -1), np.count_nonzero(diff == 0), np.count_nonzero(diff == 1)])
    rng = np.random.default_rng(seed)
    draws = rng.multinomial(n, counts / n, size=resamples)
    boot = (draws[:, 2] - draws[:, 0]) / n
    alpha = (1 - level) / 2
    return {"value": float(diff.mean()), "low": float(np.quantile(boot, alpha)),
            "high": float(np.quantile(boot, 1 - alpha))}


def combine(results: list[dict[str, Any]]) -> dict[str, dict[str, Array]]:
    """The chunks' per-start arrays, concatenated in chunk order, per run."""
    names = list(results[0]["runs"])
    return {name: {key: np.concatenate([r["runs"][name][key] for r in results])
                   for key in results[0]["runs"][name]} for name in names}


def summarize(merged: dict[str, dict[str, Array]], runs: dict[str, str | None], seed: int, label: str,
              starts_name: str | None, t_max: float, dt: float, chunks: int,
              partial: str = "", period: float | None = None) -> tuple[dict[str, Any], list[str]]:
    """The campaign's summary (JSON-able) and its text table, from the per-start arrays: what
    `simulate --samples` prints and `btlang report` prints again from the files. ``period``: the
    spec's tick period, None for the continuous-time loop."""
    n = len(merged["tree"]["time_to_goal"])
    lines = [f"{partial}{label}Monte Carlo: {n} starts in {starts_name or 'B1 = complement of O'}, "
             f"t_max = {t_max:g} s, dt = {dt:g} s, seed {seed}" + (f", {chunks} chunks" if chunks > 1 else "")]
    if period is not None:
        lines.append(f"sampled loop: the tree ticks every {period:g} s and holds each input until the next tick")
    lines.append(f"{'run':<22}{'reached G':>10}{'in G at end':>12}{'t_G mean':>10}{'t_G p90':>9}{'t_G max':>9}"
                 f"{'entered O':>10}{'min margin':>11}")
    intervals = []
    summary: dict[str, Any] = {}
    for run_name, only in runs.items():
        res = merged[run_name]
        reached = ~np.isnan(res["time_to_goal"])
        tg = res["time_to_goal"][reached]
        margins = res["min_margin"]
        row: dict[str, Any] = {
            "reached_goal": int(reached.sum()), "in_goal_at_end": int(res["in_goal_at_end"].sum()),
            "time_to_goal_mean": float(tg.mean()) if len(tg) else None,
            "time_to_goal_max": float(tg.max()) if len(tg) else None,
            "entered_unsafe": int(res["entered_unsafe"].sum()),
            "escaped": int((~np.isnan(res["escape_time"])).sum()),
            "final_cost_mean": float(np.mean(res["final_cost"])),
            "time_to_goal_percentiles": ({p: float(np.percentile(tg, p)) for p in (10, 50, 90)} if len(tg) else None),
            "smallest_margin_to_unsafe": float(np.nanmin(margins)) if np.isfinite(margins).any() else None,
            "switches_median": float(np.median(res["switches"])) if only is None else None,
            "max_switches_per_second": int(res["max_switches_per_second"].max()) if only is None else None}
        row["intervals_95"] = {key: clopper_pearson(row[key], n)
                               for key in ("reached_goal", "in_goal_at_end", "entered_unsafe")}
        row["time_to_goal_quantiles"] = quantile_intervals(tg, (0.5, 0.9))
        if only is not None:
            row["paired_difference_reached_goal_tree_minus_this"] = paired_difference(
                ~np.isnan(merged["tree"]["time_to_goal"]), reached, seed)
        summary[run_name] = row
        mean = f"{row['time_to_goal_mean']:.1f}" if tg.size else "—"
        mx = f"{row['time_to_goal_max']:.1f}" if tg.size else "—"
        p90 = f"{np.percentile(tg, 90):.1f}" if tg.size else "—"
        margin = row["smallest_margin_to_unsafe"]
        margin_text = f"{margin:.3g}" if margin is not None else "—"
        lines.append(f"{run_name:<22}{row['reached_goal']:>6}/{n:<3}{row['in_goal_at_end']:>8}/{n:<3}"
                     f"{mean:>10}{p90:>9}{mx:>9}{row['entered_unsafe']:>10}{margin_text:>11}")
        ci = row["intervals_95"]
        paired = row.get("paired_difference_reached_goal_tree_minus_this")
        intervals.append(f"  {run_name}: reached G {ci['reached_goal'][0]:.3f}–{ci['reached_goal'][1]:.3f}, "
                         f"entered O {ci['entered_unsafe'][0]:.3f}–{ci['entered_unsafe'][1]:.3f}"
                         + (f"; tree − this, reached G: {paired['value']:+.3f} [{paired['low']:+.3f}, "
                            f"{paired['high']:+.3f}]" if paired is not None else ""))
    escapes = {name: row["escaped"] for name, row in summary.items() if row["escaped"]}
    if escapes:  # such a run's solution does not exist for all time: the rows above stop with it
        counts = ", ".join(f"{name} {k}/{n}" for name, k in escapes.items())
        lines.append("escaped (the state left every float bound within one step: a finite escape time or a "
                     f"singularity; each run frozen there): {counts}")
    lines.append("95 % intervals (rates: Clopper–Pearson; quantiles: order statistics; differences: paired bootstrap):")
    lines += intervals
    return {"period": period, "label": label.strip(), "starts": n, "chunks": chunks, "runs": summary}, lines
