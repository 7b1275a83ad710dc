"""Campaigns (#14): chunks seeded from the campaign's seed, the same summary whatever runs them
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

from btlang.campaign import CHUNK, Chunk, clopper_pearson, execute, plan
from btlang.cli import main
from btlang.errors import BtlangError

from conftest import SPECS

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
    code = main(["simulate", ROBOT, "--samples", "25000", "--t-max", "4", "--seed", "3", "--format", "json",
                 "--quiet", *extra], out, err)
    assert code == 0, err.getvalue()
    return json.loads(out.getvalue())


def test_the_summary_is_bit_identical_for_one_and_two_workers_and_a_dask_cluster() -> None:
    one = _summary("--workers", "1")
    assert one["chunks"] == 3 and one["starts"] == 25_000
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
