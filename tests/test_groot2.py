"""BT.CPP watching the run: `simulate --btlog` writes BT.CPP's own log of the exported tree ticked
in the closed loop (what Groot2 replays), and `simulate --groot2 PORT` serves the live tree with
BT.CPP's Groot2 publisher, which a ZMQ client written here queries as Groot2 does."""

from __future__ import annotations

import io
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from btlang.cli import main
from btlang.interop.btlog import read_btlog
from btlang.lang.spec import load_spec
from btlang.regions import compile_tree
from btlang.sim.simulate import Simulator

from conftest import SPECS

bt = pytest.importorskip("behaviortreepy", reason="BehaviorTree.CPP's bindings (the btcpp extra)")


def _switches(names: list[str]) -> list[str]:
    return [n for k, n in enumerate(names) if k == 0 or names[k - 1] != n]


@pytest.mark.parametrize("spec_name, x0", [("robot_door.bt", "px=-8,py=3"), ("cart_wall.bt", "x=-1.5")])
def test_the_btlog_records_the_leaves_btlang_ran_in_order(spec_name: str, x0: str, tmp_path: Path) -> None:
    log = tmp_path / "run.btlog"
    out, err = io.StringIO(), io.StringIO()
    assert main(["simulate", str(SPECS / spec_name), "--x0", x0, "--t-max", "20", "--btlog", str(log)],
                out, err) == 0, err.getvalue()
    assert "same final state as btlang's run: yes" in out.getvalue()
    record = read_btlog(log)
    names = record.names()
    spec = load_spec(SPECS / spec_name)
    actions = {leaf.name for leaf in spec.leaves if leaf.kind == "action"}
    # BT.CPP logs status changes: an action enters RUNNING when it becomes the active leaf.
    started = [names[t.uid] for t in record.transitions if t.status == "RUNNING" and names[t.uid] in actions]
    # btlang's own run, leaf by leaf (its dispatcher, not BT.CPP).
    values = dict(kv.split("=") for kv in x0.split(","))
    start = np.array([[float(values.get(n, 0)) for n in spec.states]])
    res = Simulator(compile_tree(spec)).run(start, 20.0, 0.01, record=True)
    ids = {leaf.id: leaf.name for leaf in spec.leaves}
    ran = _switches([ids[int(i)] for i in res.trace["leaf"][:, 0]])
    assert _switches(started) == [n for n in ran if n in actions] and len(ran) >= 2
    assert all(t.usec >= 0 for t in record.transitions) and "<BehaviorTree" in record.xml


def test_a_btlog_output_is_checked_before_the_run(tmp_path: Path) -> None:
    err = io.StringIO()
    assert main(["simulate", str(SPECS / "cart_wall.bt"), "--btlog", str(tmp_path / "x.txt")], io.StringIO(), err) == 2
    assert "give a file ending in .btlog" in err.getvalue()
    victim = tmp_path / "victim"
    victim.write_text("keep")
    (tmp_path / "l.btlog").symlink_to(victim)
    assert main(["simulate", str(SPECS / "cart_wall.bt"), "--btlog", str(tmp_path / "l.btlog")],
                io.StringIO(), io.StringIO()) == 2
    assert victim.read_text() == "keep"
    assert main(["simulate", str(SPECS / "cart_wall.bt"), "--samples", "5", "--btlog", str(tmp_path / "m.btlog")],
                io.StringIO(), err) == 2 and "one run" in err.getvalue()


def _free_port() -> int:
    # Two consecutive free ports: the publisher binds PORT and PORT + 1.
    for _ in range(50):
        with socket.socket() as a:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
        try:
            with socket.socket() as b:
                b.bind(("127.0.0.1", port + 1))
            return port
        except OSError:
            continue
    pytest.skip("no two consecutive free ports")


def test_groot2_can_query_the_live_tree_while_it_runs(tmp_path: Path) -> None:
    if not bt.GROOT2_AVAILABLE:
        pytest.skip("this BehaviorTree.CPP build has no Groot2 publisher")
    zmq = pytest.importorskip("zmq")
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "btlang", "simulate", str(SPECS / "cart_wall.bt"), "--x0",
                             "x=-1.5", "--t-max", "4", "--groot2", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    context = zmq.Context()
    try:
        client = context.socket(zmq.REQ)
        client.setsockopt(zmq.RCVTIMEO, 20_000)
        client.setsockopt(zmq.LINGER, 0)
        client.connect(f"tcp://127.0.0.1:{port}")
        # Groot2's request: protocol 2, the request type, a request id (little-endian uint32).
        client.send(bytes([2, ord("T")]) + struct.pack("<I", 7))
        header, xml = client.recv_multipart()
        assert len(header) == 22 and header[:6] == bytes([2, ord("T")]) + struct.pack("<I", 7)
        assert b"braking" in xml and b"pushing" in xml
        # (uid, status) pairs, 3 bytes each; while it runs, some node is RUNNING (1). Asked again
        # until it is: the first answer may come before the first tick.
        for request in range(8, 48):
            client.send(bytes([2, ord("S")]) + struct.pack("<I", request))
            header, statuses = client.recv_multipart()
            pairs = [struct.unpack_from("<HB", statuses, k) for k in range(0, len(statuses), 3)]
            assert header[:2] == bytes([2, ord("S")]) and pairs
            if any(s == 1 for _, s in pairs):
                break
            time.sleep(0.05)
        assert any(s == 1 for _, s in pairs)
        started = time.monotonic()
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        assert "same final state as btlang's run: yes" in out
    finally:
        if proc.poll() is None:
            proc.kill()
        context.destroy(linger=0)
    assert time.monotonic() - started < 60
