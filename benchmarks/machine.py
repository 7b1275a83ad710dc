"""The machine a benchmark ran on, as the generated docs state it."""

from __future__ import annotations

import io
import os
import platform
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO


def describe() -> str:
    """CPU model, logical CPUs, Python, numpy and the OS, on one line."""
    import numpy as np

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} logical CPUs; Python {platform.python_version()}, numpy {np.__version__}; "
            f"{platform.system()} {platform.release()}")


class _Tee(io.TextIOBase):
    def __init__(self, *streams: TextIO):
        self.streams = streams

    def write(self, text: str) -> int:
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self) -> None:
        for stream in self.streams:
            stream.flush()


@contextmanager
def recorded(argv: list[str], title: str, what: str) -> Iterator[list[str]]:
    """Run a benchmark's ``main`` as usual; with ``--write PAGE`` in ``argv`` (taken out of it), also
    write everything it printed into PAGE: the title, what it measures, the command, the machine.

    The page is written only when the run ends without an error, so a failed run leaves the old
    page as it was."""
    args = list(argv)
    page = None
    if "--write" in args:
        at = args.index("--write")
        if at + 1 >= len(args):
            raise SystemExit("--write needs the page's path")
        page = Path(args.pop(at + 1))
        args.pop(at)
    if page is None:
        yield args
        return
    captured = io.StringIO()
    stdout = sys.stdout
    sys.stdout = _Tee(stdout, captured)  # type: ignore[assignment]
    try:
        yield args
    finally:
        sys.stdout = stdout
    command = " ".join(["python", Path(sys.argv[0]).as_posix(), *args[1:], "--write", page.as_posix()])
    page.write_text(f"# {title}\n\n{what}\n\nWritten by `{command}`.\n\nMachine: {describe()}.\n\n"
                    f"```text\n{captured.getvalue().rstrip()}\n```\n")


def page_command(description: str, page: Callable[[], str]) -> None:
    """The command line of a script that builds one generated page: ``--write PAGE`` writes it
    there, otherwise it is printed."""
    import argparse

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--write", type=Path, help="write the page here instead of printing it")
    args = parser.parse_args()
    text = page()
    if args.write:
        args.write.write_text(text)
    else:
        print(text)
