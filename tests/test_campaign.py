"""Campaigns: chunks seeded from the campaign's seed, the same summary whatever runs them
(inline, 2 local processes, a Dask LocalCluster), exact binomial intervals, failures named."""

from __future__ import annotations

import io
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from btlang.sim.campaign import CHUNK, Chunk, clopper_pearson, execute, plan
from btlang.cli import main
from btlang.errors import BtlangError

from conftest import SPECS
from helpers import without_period

ROBOT = str(SPECS / "robot_door.bt")


@given(st.integers(1, 200_000), st.integers(0, 2**31))
def test_the_plan_depends_on_the_sample_count_and_the_seed_only(samples: int, seed: int) -> None:
    chunks = plan(samples, seed)
    assert sum(c.size for c in chunks) == samples and all(c.size <= CHUNK for c in chunks)
    assert chunks == plan(samples, seed)
    if samples <= CHUNK:   # one chunk: the starts simulate always drew (seed + 17)
        assert chunks == [Chunk(0, samples, seed + 17)]
    else:
        assert len({c.seed for c in chunks}) == len(chunks)


def _summary(*extra: str) -> dict:
    out, err = io.StringIO(), io.StringIO()
    code = main(["simulate", ROBOT, "--samples", "2500", "--chunk-size", "1000", "--t-max", "4", "--seed", "3",
                 "--format", "json",
                 "--quiet", *extra], out, err)
    assert code == 0, err.getvalue()
    return json.loads(out.getvalue())


def test_the_summary_is_bit_identical_for_one_and_two_workers_and_a_dask_cluster() -> None:
    one = _summary("--workers", "1")
    assert one["chunks"] == 3 and one["starts"] == 2_500
    assert _summary("--workers", "2") == one
    pytest.importorskip("dask.distributed")
    assert _summary("--scheduler", "local:2") == one


def test_a_chunk_that_fails_twice_stops_the_campaign_with_its_seed() -> None:
    chunks = plan(5, 11)
    with ThreadPoolExecutor(2) as pool, pytest.raises(BtlangError, match=r"chunk 0 \(5 starts, seed 28\) failed twice"):
        execute(pool, str(SPECS / "no_such_spec.yaml"), None, chunks, 1.0, 0.01, (("tree", None),))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 400), st.data())
def test_clopper_pearson_is_scipys_exact_interval(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, n))
    lo, hi = clopper_pearson(k, n)
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high, abs=1e-12)
    assert lo <= k / n <= hi


def test_monte_carlo_prints_the_intervals_and_the_paired_difference() -> None:
    out = io.StringIO()
    assert main(["simulate", str(SPECS / "double_integrator.yaml"), "--samples", "50", "--t-max", "30", "--compare",
                 "--quiet"], out, io.StringIO()) == 0
    text = out.getvalue()
    assert "95 % intervals (rates: Clopper–Pearson" in text and "tree − this, reached G" in text
    row = next(line for line in text.splitlines() if line.startswith("tree "))
    assert "/50" in row
    assert np.isfinite(float(row.split()[3]))


# --- campaign folders: resumable, inspectable -------------------------------------------------------
CAMPAIGN = ["simulate", ROBOT, "--samples", "1200", "--chunk-size", "100", "--t-max", "8", "--seed", "8",
            "--workers", "1", "--format", "json"]


@pytest.fixture(scope="module")
def uninterrupted() -> dict:
    out, err = io.StringIO(), io.StringIO()
    assert main([*CAMPAIGN, "--quiet"], out, err) == 0, err.getvalue()
    return json.loads(out.getvalue())


def test_an_interrupted_campaign_resumes_to_the_identical_summary(tmp_path, uninterrupted) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "campaign"
    # SIGINT restored to its default in the child: a test runner's worker may ignore it, and an
    # ignored SIGINT is inherited (Python then installs no KeyboardInterrupt handler).
    proc = subprocess.Popen([sys.executable, "-m", "btlang", *CAMPAIGN, "--campaign", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not list(folder.glob("chunk-*.npz")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)  # Ctrl-C in the middle of the campaign
    _, err = proc.communicate(timeout=120)
    saved = sorted(folder.glob("chunk-*.npz"))
    assert proc.returncode == 130, err
    assert 1 <= len(saved) < 12 and "chunks are saved in" in err and "Traceback" not in err
    assert not list(folder.glob(".btlang-*"))  # no half-written chunk left behind
    # A damaged chunk file is run again, not trusted.
    saved[0].write_bytes(b"not an npz")
    out, err2 = io.StringIO(), io.StringIO()
    assert main([*CAMPAIGN, "--campaign", str(folder)], out, err2) == 0, err2.getvalue()
    assert json.loads(out.getvalue()) == uninterrupted
    assert err2.getvalue() == ""  # --format json: no progress output
    assert len(list(folder.glob("chunk-*.npz"))) == 12


def test_report_prints_the_summary_from_the_files_and_labels_a_partial_one(tmp_path, uninterrupted) -> None:
    folder = tmp_path / "c"
    text_run = [a for a in CAMPAIGN if a not in ("--format", "json")]
    out, err = io.StringIO(), io.StringIO()
    assert main([*text_run, "--campaign", str(folder)], out, err) == 0
    assert "12/12 chunks" in err.getvalue() and "starts/s" in err.getvalue() and "ETA" in err.getvalue()
    table = out.getvalue().splitlines()[:-1]  # all but the campaign-folder line
    report = io.StringIO()
    assert main(["report", str(folder)], report, io.StringIO()) == 0
    assert report.getvalue().splitlines()[:len(table)] == table
    as_json = io.StringIO()
    assert main(["report", str(folder), "--format", "json"], as_json, io.StringIO()) == 0
    summary = json.loads(as_json.getvalue())
    assert summary["complete"] and summary["runs"] == uninterrupted["runs"]
    (folder / "chunk-00007.npz").unlink()
    partial = io.StringIO()
    assert main(["report", str(folder)], partial, io.StringIO()) == 1
    assert partial.getvalue().startswith("PARTIAL (11 of 12 chunks finished): Monte Carlo: 1100 starts")
    # Another campaign's command is refused on this folder, and nothing in it changes.
    err = io.StringIO()
    assert main([*CAMPAIGN[:-6], "--seed", "9", "--workers", "1", "--campaign", str(folder)],
                io.StringIO(), err) == 2
    assert "holds a different campaign (seed differ)" in err.getvalue()
    assert len(list(folder.glob("chunk-*.npz"))) == 11


def test_report_refuses_what_is_not_a_campaign(tmp_path) -> None:
    err = io.StringIO()
    assert main(["report", str(tmp_path)], io.StringIO(), err) == 2 and "no readable campaign manifest" in err.getvalue()
    (tmp_path / "other.txt").write_text("x")
    err = io.StringIO()
    assert main([*CAMPAIGN, "--campaign", str(tmp_path)], io.StringIO(), err) == 2
    assert "not empty and holds no campaign" in err.getvalue()


def _check_json(spec: str, *extra: str) -> dict:
    out, err = io.StringIO(), io.StringIO()
    code = main(["check", spec, "--samples", "3000", "--chunk-size", "1000", "--format", "json", *extra], out, err)
    assert code == 0, err.getvalue()
    report = json.loads(out.getvalue())
    for c in report["checks"]:
        c.pop("seconds", None)
    report.pop("seconds", None)
    return report


@pytest.mark.slow  # the seam itself is tested by the bit-identical summary above, in the default run
def test_checks_tested_on_the_seam_give_the_same_report_for_one_and_two_workers_and_dask(tmp_path) -> None:
    # robot_door without its certificates, read in continuous time (a contract without a
    # certificate is not counted in ticks): each leaf's reach claim is simulated from 3000 starts,
    # three pieces of 1000 each, on whatever runs them.
    text = without_period((SPECS / "robot_door.bt").read_text())
    text = text.replace(", certificate = -px, decrease = 1/2", "").replace(
        ", certificate = sqrt((px - goal_x)**2 + (py - goal_y)**2), decrease = 1/4", "")
    spec = tmp_path / "door_tested.bt"
    spec.write_text(text)
    one = _check_json(str(spec), "--workers", "1")
    tested = [c for c in one["checks"] if c["verdict"] == "tested" and c.get("samples") == 3000]
    assert len(tested) >= 2, [c["claim"] for c in one["checks"]]
    assert _check_json(str(spec), "--workers", "2") == one
    pytest.importorskip("dask.distributed")
    assert _check_json(str(spec), "--scheduler", "local:2") == one


def test_a_task_that_fails_once_is_retried_and_its_result_kept() -> None:
    from btlang.sim.campaign import run_tasks

    calls: list[int] = []

    def flaky(k: int) -> int:
        calls.append(k)
        if k == 1 and calls.count(1) == 1:
            raise RuntimeError("worker lost")
        return 10 * k

    seen: list[tuple[int, int]] = []
    with ThreadPoolExecutor(2) as pool:
        assert run_tasks(pool, flaky, [(0,), (1,), (2,)], str, lambda k, r: seen.append((k, r))) == [0, 10, 20]
    assert calls.count(1) == 2 and sorted(seen) == [(0, 0), (1, 10), (2, 20)]


def test_the_worker_allocator_restores_what_the_worker_had(monkeypatch) -> None:
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_; a chunk runs with glibc's defaults and hands the
    # worker's setting back. Here: the calls made, through a stand-in for libc's two functions.
    import btlang.sim.workers as workers

    made: list[tuple[str, int, int]] = []

    class Libc:
        def mallopt(self, param: int, value: int) -> int:
            made.append(("mallopt", param, value))
            return 1

        def malloc_trim(self, pad: int) -> int:
            made.append(("malloc_trim", pad, 0))
            return 1

    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    with workers.worker_allocator():   # the real libc (a no-op where it is not glibc)
        np.ones(10**6).sum()
    monkeypatch.setattr(workers, "_glibc", lambda: Libc())
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with workers.worker_allocator():
        pass
    assert made == []
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    with workers.worker_allocator():
        assert made == [("mallopt", -3, 32 << 20), ("mallopt", -1, 256 << 20)]
    assert made[2:] == [("mallopt", -1, 65536), ("mallopt", -3, 128 << 10), ("malloc_trim", 0, 0)]
