"""A one-line status on a terminal for the commands that can take seconds (check, simulate, certify).

On a terminal the line names what the command is doing and the seconds so far, rewritten in place
and cleared at the end, so no command sits silent. Into a file or a pipe nothing is written: a log
gets no carriage-return frames (the commands' own newline-terminated lines are what a log keeps).
"""

from __future__ import annotations

import time
from typing import Callable, TextIO

Status = Callable[[str | None], None]


def stage_progress(stream: TextIO, label: str = "check") -> Status | None:
    """``show(stage)`` writes ``[label] stage … (N s)`` in place; ``show(None)`` clears the line.
    None when ``stream`` is not a terminal."""
    if not getattr(stream, "isatty", lambda: False)():
        return None
    start = time.perf_counter()

    def show(stage: str | None) -> None:
        if stage is None:
            stream.write("\r\x1b[2K")
        else:
            stream.write(f"\r\x1b[2K[{label}] {stage} … ({time.perf_counter() - start:.0f} s)")
        stream.flush()

    return show
