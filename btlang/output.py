"""Writing what the user asked for: only regular files, atomically (temp file + rename), with the
mode a plain open() would give; nothing half-written on an error or an interrupt."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, TextIO

from btlang.errors import BtlangError


def check_output_path(out: str, what: str = "-o") -> Path:
    """Refuse, before anything runs, an output that is not a regular file or a new name in an
    existing folder: btlang never replaces a symlink, FIFO, device or folder."""
    target = Path(out)
    if target.is_symlink() or (target.exists() and not target.is_file()):
        raise BtlangError(f"{what} {out}: not a regular file; btlang writes only regular files (give a new path)")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise BtlangError(f"{what} {out}: the folder {parent} does not exist")
    return target


def check_not_the_input(out: str | None, source: str | Path, what: str = "-o") -> None:
    """Refuse, before any work, an output that is the file the command reads: converting writes
    the model, not the text, so the source's comments would be lost."""
    if out is None:
        return
    target, original = Path(out), Path(source)
    try:
        same = target.exists() and original.exists() and target.samefile(original)
    except OSError:
        same = False
    if same:
        raise BtlangError(f"{what} {out} is the spec this command reads: write to another file (its comments "
                          "would be lost)")


def write_file(path: str | Path, data: str | bytes, what: str = "output") -> None:
    """Write a side file (weights, provenance, a dataset) the way every output is written:
    atomically, never through a symlink, never onto a FIFO or a folder."""
    write_output(data, str(path), None, what)  # type: ignore[arg-type]


def write_output(text: str | bytes, out: str | None, stdout: TextIO, what: str = "-o") -> None:
    """Write to ``out`` atomically (temp file + rename), or to stdout: nothing half-written. The
    file gets the mode a plain open() would give it (0666 minus the umask), or keeps the mode of
    the file it replaces."""
    if out is None:
        stdout.write(text if isinstance(text, str) else text.decode())
        return
    target = check_output_path(out, what)
    if target.exists():
        mode = target.stat().st_mode & 0o777
    else:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".btlang-")
    except OSError as err:
        raise BtlangError(f"{what} {out}: cannot write there ({err.strerror or err})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(text.encode("utf-8") if isinstance(text, str) else text)
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise BtlangError(f"{what} {out}: cannot write there ({err.strerror or err})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def json_document(schema: str, data: dict[str, Any]) -> str:
    """A JSON output: ``{"schema": schema, **data}``, strict JSON (a non-finite number, which JSON
    has no spelling for, becomes null), indented, ending in a newline."""
    def strict(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: strict(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [strict(v) for v in value]
        return value

    return json.dumps(strict({"schema": schema, **data}), indent=2, ensure_ascii=False, allow_nan=False) + "\n"
