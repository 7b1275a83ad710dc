"""The execution seam: tasks run on any ``concurrent.futures.Executor`` — inline, a local process
pool, or a Dask cluster — with a retry and a located failure, and the allocator settings a worker
process runs them with.

Campaigns (:mod:`btlang.sim.campaign`), the checker's tested claims (:mod:`btlang.check.sampled`) and
DAgger's labelling run their work through :func:`run_tasks`. This module imports nothing of
btlang but its errors, so every layer may use it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from contextlib import contextmanager
from functools import lru_cache
from typing import Any

CHUNK = 10_000  # starts per task: fixed by the sample count, never by the workers


def run_tasks(executor: Executor | None, fn: Callable[..., Any], tasks: list[tuple[Any, ...]],
              describe: Callable[[int], str],
              on_done: Callable[[int, Any], None] | None = None) -> list[Any]:
    """``fn(*task)`` for every task, on ``executor`` (None: here, in order), results in task order.
    ``on_done(k, result)`` is called as each finishes (in finishing order on an executor). A task
    that fails is retried once; a second failure raises a BtlangError naming it by ``describe(k)``
    and both errors — never a silent partial result."""
    from btlang.errors import BtlangError

    results: dict[int, Any] = {}
    if executor is None:
        for k, task in enumerate(tasks):
            results[k] = fn(*task)
            if on_done is not None:
                on_done(k, results[k])
        return [results[k] for k in range(len(tasks))]
    submitted: dict[Future[Any], int] = {executor.submit(fn, *task): k for k, task in enumerate(tasks)}
    failed_once: dict[int, BaseException] = {}
    pending = set(submitted)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for future in sorted(done, key=lambda f: submitted[f]):
            k = submitted[future]
            try:
                result = future.result()
            except Exception as err:  # noqa: BLE001 - a worker's failure of any kind: retry once
                if k in failed_once:
                    raise BtlangError(f"{describe(k)} failed twice: {err} (first: {failed_once[k]})") from None
                failed_once[k] = err
                again = executor.submit(fn, *tasks[k])
                submitted[again] = k
                pending.add(again)
                continue
            results[k] = result
            if on_done is not None:
                on_done(k, result)
    return [results[k] for k in range(len(tasks))]


# glibc's mallopt parameters (malloc.h) and the sizes a chunk runs with: big enough that the
# simulator's per-step temporaries (a few hundred kB each at 10^4 states) come from the heap.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_CHUNK_MMAP_THRESHOLD, _CHUNK_TRIM_THRESHOLD = 32 << 20, 256 << 20
_GLIBC_DEFAULT_THRESHOLD = 128 << 10  # both thresholds' default


@contextmanager
def worker_allocator() -> Iterator[None]:
    """glibc's default allocator behaviour for the length of one chunk, on workers that changed it.

    A Dask nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (to return memory to the
    system), and any such variable also fixes glibc's mmap threshold at 128 kB: every temporary
    array of the simulator is then mmap'ed and unmapped, page faults included, which slows a chunk
    of the pendulum tree measurably (benchmarks/bench_campaign.py times the Dask runs). The worker's
    setting is restored afterwards and the memory trimmed, as the nanny intends. Elsewhere
    (no such variable, or not glibc) this does nothing."""
    trim = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    libc = _glibc() if trim is not None else None
    if libc is None:
        yield
        return
    libc.mallopt(_M_MMAP_THRESHOLD, _CHUNK_MMAP_THRESHOLD)
    libc.mallopt(_M_TRIM_THRESHOLD, _CHUNK_TRIM_THRESHOLD)
    try:
        yield
    finally:
        libc.mallopt(_M_TRIM_THRESHOLD, int(trim) if trim and trim.isdigit() else _GLIBC_DEFAULT_THRESHOLD)
        libc.mallopt(_M_MMAP_THRESHOLD, _GLIBC_DEFAULT_THRESHOLD)
        libc.malloc_trim(0)


@lru_cache(maxsize=1)
def _glibc() -> Any:
    import ctypes
    import ctypes.util
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return None
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None
