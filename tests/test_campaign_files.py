"""Campaign folders are validated data: a damaged, faked or inflated chunk is never summed, a
hand-edited manifest never counts a chunk twice, and nothing ends in a traceback."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from btlang.cli import main

from conftest import SPECS

RUN = ["simulate", str(SPECS / "robot_door.bt"), "--samples", "300", "--chunk-size", "100", "--t-max", "4",
       "--seed", "2", "--workers", "1", "--quiet", "--format", "json"]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("campaign") / "c"
    out = io.StringIO()
    assert main([*RUN, "--campaign", str(folder)], out, io.StringIO()) == 0
    return folder


def _copy(campaign: Path, tmp_path: Path) -> Path:
    import shutil

    target = tmp_path / "c"
    shutil.copytree(campaign, target)
    return target


def _report(folder: Path) -> tuple[int, dict | None, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(["report", str(folder), "--format", "json"], out, err)
    assert "Traceback" not in err.getvalue()
    return code, json.loads(out.getvalue()) if out.getvalue() else None, err.getvalue()


def _rewrite(path: Path, change) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


@pytest.mark.parametrize("change", [
    lambda a: a.__setitem__("run0.time_to_goal", a["run0.time_to_goal"][:50]),         # wrong length
    lambda a: a.__setitem__("run0.entered_unsafe", a["run0.entered_unsafe"].astype(float)),  # wrong dtype
    lambda a: a.pop("run0.switches"),                                                   # missing key
    lambda a: a.__setitem__("extra", np.zeros(3)),                                      # unknown key
    lambda a: a.__setitem__("index", np.int64(2)),                                      # another chunk's index
    lambda a: a.__setitem__("starts", np.full_like(a["starts"], np.nan)),               # not finite
], ids=["length", "dtype", "missing", "extra", "index", "nan"])
def test_a_damaged_chunk_is_named_and_not_counted(campaign: Path, tmp_path: Path, change) -> None:
    folder = _copy(campaign, tmp_path)
    _rewrite(folder / "chunk-00001.npz", change)
    code, summary, _ = _report(folder)
    assert code == 1 and summary is not None and not summary["complete"]
    assert summary["damaged_chunks"] == ["chunk-00001.npz"] and summary["starts"] == 200


def test_a_truncated_or_inflated_chunk_is_damaged_not_a_traceback(campaign: Path, tmp_path: Path) -> None:
    folder = _copy(campaign, tmp_path)
    chunk = folder / "chunk-00000.npz"
    chunk.write_bytes(chunk.read_bytes()[:200])
    bomb = folder / "chunk-00002.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:  # 1.5 kB that inflates to 200 MB
        z.writestr("starts.npy", b"\0" * 200_000_000)
    code, summary, _ = _report(folder)
    assert code == 1 and sorted(summary["damaged_chunks"]) == ["chunk-00000.npz", "chunk-00002.npz"]
    assert summary["starts"] == 100


def test_a_manifest_that_counts_a_chunk_twice_is_refused(campaign: Path, tmp_path: Path) -> None:
    folder = _copy(campaign, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["chunks"].append(dict(manifest["chunks"][0]))
    (folder / "manifest.json").write_text(json.dumps(manifest))
    code, summary, err = _report(folder)
    assert code == 2 and summary is None and "damaged: its chunks are not 0…3 once each" in err


@pytest.mark.parametrize("period", [0, -0.05, "0.05", True, float("inf")])
def test_a_manifest_with_a_period_that_is_not_one_is_refused(campaign: Path, tmp_path: Path, period) -> None:
    folder = _copy(campaign, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["period"] == 0.05   # the door robot's own tick
    manifest["period"] = period
    (folder / "manifest.json").write_text(json.dumps(manifest))
    code, summary, err = _report(folder)
    assert code == 2 and summary is None and "its period is not a positive number of seconds or null" in err


def test_the_report_of_a_sampled_campaign_says_so(campaign: Path) -> None:
    out = io.StringIO()
    assert main(["report", str(campaign)], out, io.StringIO()) == 0
    assert out.getvalue().splitlines()[1] == ("sampled loop: the tree ticks every 0.05 s and holds each input until "
                                              "the next tick")


def test_fuzzed_chunk_files_are_never_summed_and_never_a_traceback(campaign: Path, tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    original = (campaign / "chunk-00001.npz").read_bytes()
    for k in range(12):
        folder = _copy(campaign, tmp_path / str(k))
        data = bytearray(original)
        if k % 3 == 0:
            data = data[: int(rng.integers(1, len(data)))]
        else:
            for i in rng.integers(0, len(data), int(rng.integers(1, 20))):
                data[int(i)] = int(rng.integers(0, 256))
        (folder / "chunk-00001.npz").write_bytes(bytes(data))
        code, summary, _ = _report(folder)
        assert code in (0, 1)
        counted = 300 if code == 0 else summary["starts"]
        assert counted in (200, 300)
        if counted == 300:  # the bytes changed where nothing is read: the chunk is whole
            assert summary["complete"]


# --- summaries in bounded memory ------------------------------------------------------------------------
def test_the_quantile_interval_covers_the_true_quantile_at_its_level() -> None:
    from btlang.sim.campaign import quantile_intervals

    rng = np.random.default_rng(1)
    hits = {"p50": 0, "p90": 0}
    for _ in range(400):
        sample = rng.exponential(1.0, 200)
        out = quantile_intervals(sample, (0.5, 0.9))
        for key, true in (("p50", np.log(2)), ("p90", np.log(10))):
            hits[key] += out[key]["low"] <= true <= out[key]["high"]
    assert all(0.93 <= h / 400 <= 0.995 for h in hits.values()), hits


def test_the_multinomial_paired_bootstrap_is_the_resampling_bootstrap() -> None:
    from btlang.sim.campaign import paired_difference

    rng = np.random.default_rng(3)
    a, b = rng.random(500) < 0.7, rng.random(500) < 0.6
    diff = a.astype(float) - b.astype(float)
    classic = diff[rng.integers(0, 500, (4000, 500))].mean(axis=1)
    ours = paired_difference(a, b, seed=5, resamples=4000)
    assert ours["value"] == pytest.approx(diff.mean())
    assert ours["low"] == pytest.approx(np.quantile(classic, 0.025), abs=0.01)
    assert ours["high"] == pytest.approx(np.quantile(classic, 0.975), abs=0.01)


@pytest.mark.parametrize("n", [1_000_000, pytest.param(10_000_000, marks=pytest.mark.slow)])
def test_a_large_campaign_summarizes_in_bounded_memory(n: int) -> None:
    import tracemalloc

    from btlang.sim.campaign import summarize

    rng = np.random.default_rng(0)
    run = {"time_to_goal": np.where(rng.random(n) < 0.9, rng.exponential(5.0, n), np.nan),
           "in_goal_at_end": rng.random(n) < 0.9, "entered_unsafe": np.zeros(n, dtype=bool),
           "min_margin": rng.random(n), "final_cost": np.full(n, np.nan),
           "switches": np.zeros(n, dtype=np.int64), "max_switches_per_second": np.zeros(n, dtype=np.int64),
           "escape_time": np.full(n, np.nan)}
    other = dict(run, in_goal_at_end=rng.random(n) < 0.8)
    tracemalloc.start()
    summary, _ = summarize({"tree": run, "model_based alone": other}, {"tree": None, "model_based alone": "u"}, 1,
                           "", None, 60.0, 0.01, 1000)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert summary["starts"] == n
    # A few passes over the arrays (0.4 GB at 10⁷ starts); a resampling bootstrap (1000 × n
    # indices) would need 8 GB at 10⁶ and 80 GB at 10⁷.
    assert peak < 0.75 * 2**30 * n / 10_000_000


# --- the scheduler: its address checked first, its handshake bounded in time ---------------------------
@pytest.mark.parametrize("address", ["http://localhost:8786", "nonsense", "tcp://[::1", "tcp://host:99999",
                                     "tcp://a b:1"])
def test_a_scheduler_address_that_is_not_one_is_a_clear_error(address: str) -> None:
    pytest.importorskip("dask.distributed")
    err = io.StringIO()
    code = main([*RUN, "--scheduler", address], io.StringIO(), err)
    assert code == 2 and "write tcp://HOST:PORT" in err.getvalue() and "Traceback" not in err.getvalue()


@pytest.mark.parametrize("banner", [None, b"HTTP/1.1 200 OK\r\n" + b"\xff" * 64])
def test_a_listener_that_is_not_a_scheduler_gives_up_in_time(monkeypatch, banner) -> None:
    import socket
    import threading
    import time

    pytest.importorskip("dask.distributed")
    import btlang.sim.campaign as campaign_module

    monkeypatch.setattr(campaign_module, "SCHEDULER_TIMEOUT_S", 2.0)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]
    held = []

    def accept() -> None:
        try:
            while True:
                conn, _ = server.accept()
                held.append(conn)
                if banner is not None:
                    conn.sendall(banner)
        except OSError:
            pass

    threading.Thread(target=accept, daemon=True).start()
    start = time.monotonic()
    err = io.StringIO()
    code = main([*RUN, "--scheduler", f"tcp://127.0.0.1:{port}"], io.StringIO(), err)
    elapsed = time.monotonic() - start
    server.close()
    for conn in held:
        conn.close()
    assert code == 2 and "cannot reach a Dask scheduler" in err.getvalue() and "Traceback" not in err.getvalue()
    assert elapsed < 30


@pytest.mark.parametrize("args", [["--t-max", "1e6", "--dt", "1e-6"],
                                  ["--samples", "10000000", "--t-max", "150", "--dt", "0.001"]])
def test_a_run_too_long_to_finish_is_refused_before_it_starts(args) -> None:
    err = io.StringIO()
    code = main(["simulate", str(SPECS / "cart_wall.bt"), *args], io.StringIO(), err)
    assert code == 2 and "more than btlang runs" in err.getvalue() and "steps" in err.getvalue()


# --- one run per folder; a stop stops the pool --------------------------------------------------------
def test_a_folder_another_live_run_holds_is_refused_and_a_stale_lock_taken_over(campaign: Path, tmp_path: Path) -> None:
    import os
    import subprocess

    folder = _copy(campaign, tmp_path)
    (folder / ".lock").write_text(f"{os.getpid()}\n")  # a live process: this one
    err = io.StringIO()
    assert main([*RUN, "--campaign", str(folder)], io.StringIO(), err) == 2
    assert "another run (process" in err.getvalue()
    gone = subprocess.Popen(["true"])
    gone.wait()
    (folder / ".lock").write_text(f"{gone.pid}\n")  # its process has exited: a stale lock
    assert main([*RUN, "--campaign", str(folder)], io.StringIO(), io.StringIO()) == 0
    assert not (folder / ".lock").exists()


def test_a_chunk_that_cannot_be_saved_stops_the_pool_at_once(tmp_path: Path, monkeypatch) -> None:
    import btlang.cli.simulate as simulate_cli
    from btlang.errors import BtlangError
    from btlang.sim.campaign_store import CampaignDir

    calls = []
    real = simulate_cli.shutdown
    monkeypatch.setattr(simulate_cli, "shutdown", lambda executor, cancel: (calls.append(cancel), real(executor, cancel)))

    def full_disk(self, result):
        raise BtlangError("--campaign: cannot write there (No space left on device)")

    monkeypatch.setattr(CampaignDir, "save", full_disk)
    err = io.StringIO()
    args = [a if a != "1" or i != RUN.index("--workers") + 1 else "2" for i, a in enumerate(RUN)]
    code = main([*args, "--campaign", str(tmp_path / "c")], io.StringIO(), err)
    assert code == 2 and "No space left" in err.getvalue()
    assert calls == [True]  # the pool is stopped with its pending chunks cancelled
    assert not (tmp_path / "c" / ".lock").exists()


def test_sigterm_stops_a_campaign_like_ctrl_c(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "c"
    run = ["simulate", str(SPECS / "robot_door.bt"), "--samples", "1200", "--chunk-size", "100", "--t-max", "8",
           "--seed", "8", "--workers", "2", "--format", "json", "--campaign", str(folder)]
    proc = subprocess.Popen([sys.executable, "-m", "btlang", *run], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 120
    while not list(folder.glob("chunk-*.npz")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    saved = sorted(folder.glob("chunk-*.npz"))
    assert 1 <= len(saved) < 12 and not list(folder.glob(".btlang-*")) and not (folder / ".lock").exists()
    out = io.StringIO()
    assert main([*run[:-2], "--campaign", str(folder)], out, io.StringIO()) == 0  # resumes
    assert json.loads(out.getvalue())["starts"] == 1200


def test_an_empty_campaign_name_is_an_error_not_ignored() -> None:
    err = io.StringIO()
    assert main([*RUN, "--campaign", ""], io.StringIO(), err) == 2 and "--campaign: give a folder" in err.getvalue()


def test_a_manifest_label_reaches_the_terminal_only_printable(campaign: Path, tmp_path: Path) -> None:
    folder = _copy(campaign, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["label"] = "\x1b[2J\x1b]0;owned\x07 "
    (folder / "manifest.json").write_text(json.dumps(manifest))
    out = io.StringIO()
    assert main(["report", str(folder)], out, io.StringIO()) == 0
    assert "\x1b" not in out.getvalue() and "\\x1b[2J" in out.getvalue()


def test_a_campaign_of_an_older_format_is_refused_with_what_to_do(campaign: Path, tmp_path: Path) -> None:
    from btlang.sim.campaign_store import FORMAT

    folder = _copy(campaign, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["format"] = FORMAT - 1  # its chunks lack a field this btlang reads
    (folder / "manifest.json").write_text(json.dumps(manifest))
    err = io.StringIO()
    assert main(["report", str(folder)], io.StringIO(), err) == 2
    assert f"older format ({FORMAT - 1}; this btlang reads {FORMAT}): run it again into a new folder" in err.getvalue()
    assert "Traceback" not in err.getvalue()
