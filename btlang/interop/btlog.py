"""BehaviorTree.CPP's ``.btlog`` files (its FileLogger2 format, what Groot2 replays), read back.

The layout BT.CPP 4 writes, all integers little-endian:

* the magic ``BTCPP4-FileLogger2`` and one version byte (1);
* a uint32 n, then n bytes: the tree as XML, every node with its ``_uid``;
* an int64: the time of the first transition, in microseconds since the epoch;
* then 9 bytes per status change: the time since that first one in microseconds (6 bytes), the
  node's uid (uint16) and its new status (one byte: 0 idle, 1 running, 2 success, 3 failure,
  4 skipped).

``btlang simulate --btlog FILE`` writes one through BT.CPP's own logger while BT.CPP ticks the
exported tree; :func:`read_btlog` reads it to show (and test) what Groot2 will replay.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

from btlang.errors import BtlangError

MAGIC = b"BTCPP4-FileLogger2"
STATUSES = ("IDLE", "RUNNING", "SUCCESS", "FAILURE", "SKIPPED")
MAX_BTLOG_BYTES = 1 << 30


@dataclass(frozen=True)
class Transition:
    usec: int      # since the first transition
    uid: int
    status: str


@dataclass(frozen=True)
class BtLog:
    xml: str
    start_usec: int
    transitions: tuple[Transition, ...]

    def names(self) -> dict[int, str]:
        """Each node's uid → its name (the XML's ``_uid`` and ``name`` attributes)."""
        root = ElementTree.fromstring(self.xml)
        return {int(e.attrib["_uid"]): e.attrib.get("name", e.tag) for e in root.iter() if "_uid" in e.attrib}


def read_btlog(path: str | Path) -> BtLog:
    """A ``.btlog`` file, checked against the layout above (a :class:`BtlangError` otherwise)."""
    p = Path(path)
    if not p.is_file():
        raise BtlangError(f"{p}: not a regular file")
    if p.stat().st_size > MAX_BTLOG_BYTES:
        raise BtlangError(f"{p}: larger than {MAX_BTLOG_BYTES >> 20} MiB")
    data = p.read_bytes()
    head = len(MAGIC) + 1 + 4
    if len(data) < head or not data.startswith(MAGIC):
        raise BtlangError(f"{p}: not a BT.CPP FileLogger2 file (no {MAGIC.decode()} header)")
    (size,) = struct.unpack_from("<I", data, len(MAGIC) + 1)
    if head + size + 8 > len(data):
        raise BtlangError(f"{p}: the tree's XML runs past the end of the file")
    xml = data[head:head + size].decode("utf-8")
    (start,) = struct.unpack_from("<q", data, head + size)
    body = data[head + size + 8:]
    if len(body) % 9:
        raise BtlangError(f"{p}: {len(body)} bytes of transitions, not a whole number of 9-byte records")
    out = []
    for k in range(0, len(body), 9):
        usec = int.from_bytes(body[k:k + 6], "little")
        uid, status = struct.unpack_from("<HB", body, k + 6)
        if status >= len(STATUSES):
            raise BtlangError(f"{p}: transition {k // 9} has the status {status}, which BT.CPP does not write")
        out.append(Transition(usec, uid, STATUSES[status]))
    return BtLog(xml, start, tuple(out))
