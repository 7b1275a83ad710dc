"""A Monte Carlo campaign of the pendulum tree on 1 and 2 local workers and on a 2-worker Dask
LocalCluster, measured side by side in one run: state-steps per second and parallel efficiency.

Run: python benchmarks/bench_campaign.py [STARTS] [T_MAX] [--write PAGE]   (a full campaign:
100000 150; default 20000 20; --write also puts the output into PAGE, e.g. docs/benchmarks/campaign.md). The summaries must be identical across the three; the script checks it.
"""

from __future__ import annotations

import os

# One BLAS thread per process, set before numpy loads (spawned workers inherit it): otherwise two
# worker processes each run two BLAS threads on two cores, and the baseline is not one core.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from multiprocessing import get_context  # noqa: E402
from pathlib import Path  # noqa: E402

from btlang.sim.campaign import combine, execute, plan  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import recorded  # noqa: E402

SPEC = str(Path(__file__).resolve().parents[1] / "specs" / "pendulum.yaml")


def campaign(executor, starts: int, t_max: float):  # type: ignore[no-untyped-def]
    chunks = plan(starts, 0)
    t = time.perf_counter()
    results = execute(executor, SPEC, None, chunks, t_max, 0.01, (("tree", None),))
    seconds = time.perf_counter() - t
    merged = combine(results)["tree"]
    digest = json.dumps({k: v.tolist() for k, v in merged.items()}, sort_keys=True)
    return seconds, digest


def main(argv: list[str]) -> None:
    starts = int(argv[1]) if len(argv) > 1 else 20_000
    t_max = float(argv[2]) if len(argv) > 2 else 20.0
    steps = starts * round(t_max / 0.01)
    rows = []
    base, ref = campaign(None, starts, t_max)
    rows.append(("1 worker (inline)", base))
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        seconds, digest = campaign(pool, starts, t_max)
    assert digest == ref, "the summary depends on the worker count"
    rows.append(("2 local processes", seconds))
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print("dask.distributed not installed: the Dask row is skipped")
    else:
        with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster, \
                Client(cluster) as client:
            seconds, digest = campaign(client.get_executor(), starts, t_max)
        assert digest == ref, "the summary differs on Dask"
        rows.append(("Dask LocalCluster, 2 workers", seconds))
    print(f"pendulum tree, {starts} starts x {t_max:g} s (dt = 0.01 s), {len(plan(starts, 0))} chunks; "
          "summaries identical")
    for label, seconds in rows:
        rate = steps / seconds
        print(f"  {label:30s} {seconds:7.1f} s  {rate / 1e6:6.2f} M state-steps/s  "
              f"parallel efficiency {base / seconds / (1 if label.startswith('1') else 2):5.0%}")


if __name__ == "__main__":
    with recorded(sys.argv, "A campaign on 1 worker, 2 processes and Dask",
                  "The pendulum tree's Monte Carlo campaign, the same chunks on each executor; the summaries "
                  "must be identical, and the parallel efficiency is the 1-worker time over twice the 2-worker "
                  "time.") as argv:
        main(argv)
