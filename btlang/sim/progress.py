"""Progress of a campaign on stderr: a bar redrawn in place on a terminal, plain lines otherwise
(a log file gets one line per chunk), nothing at all when asked to be quiet (``--quiet``,
``--format json``)."""

from __future__ import annotations

import time
from typing import TextIO

BAR = 24


class ChunkProgress:
    """Chunks done, starts per second and state·steps per second over what ran in this process's
    campaign (chunks loaded from a campaign folder count as done, not in the rate), and the ETA."""

    def __init__(self, stream: TextIO, total_starts: int, steps_per_start: int, prefix: str = "[simulate]",
                 enabled: bool = True):
        self.stream, self.total, self.steps, self.prefix = stream, total_starts, steps_per_start, prefix
        self.enabled = enabled
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.resumed: int | None = None

    def __call__(self, done: int, chunks: int, ran: int) -> None:
        if not self.enabled or chunks <= 1:
            return
        if self.resumed is None:
            self.resumed = done if ran == 0 else 0
            if ran == 0:
                self.stream.write(f"{self.prefix} {done}/{chunks} chunks already in the campaign folder\n")
                self.stream.flush()
                return
        seconds = max(time.perf_counter() - self.start, 1e-9)
        rate = ran / seconds
        left = self.total * (chunks - done) / chunks
        eta = f"{left / rate:,.0f} s" if rate > 0 and done < chunks else "—"
        text = (f"{done}/{chunks} chunks, {rate:,.0f} starts/s ({rate * self.steps:,.3g} state·steps/s), "
                f"ETA {eta}")
        if self.tty:
            filled = round(BAR * done / chunks)
            self.stream.write(f"\r{self.prefix} [{'#' * filled}{'.' * (BAR - filled)}] {text}   "
                              + ("\n" if done == chunks else ""))
        else:
            self.stream.write(f"{self.prefix} {text}\n")
        self.stream.flush()
