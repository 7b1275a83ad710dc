"""One hierarchy for every error btlang reports to a user.

Each error carries where it happened (file, line, column) and the source line, so the CLI can print
``file:line:col: message``, the line and a caret without a traceback.
"""

from __future__ import annotations

import difflib
import linecache
from dataclasses import dataclass
from collections.abc import Iterable


@dataclass(frozen=True)
class Location:
    """A position in a source file; line and column count from 1."""

    file: str | None = None
    line: int | None = None
    column: int | None = None
    source_line: str | None = None

    def shifted(self, text: str, offset: int) -> "Location":
        """The location ``offset`` characters into ``text``, where ``text`` starts at ``self``."""
        before = text[:offset]
        newlines = before.count("\n")
        if self.line is None:
            return self
        if newlines == 0:
            column = (self.column or 1) + offset
            return Location(self.file, self.line, column, self.source_line)
        column = offset - before.rfind("\n")
        return Location(self.file, self.line + newlines, column, None)


class BtlangError(Exception):
    """Base of all user-facing errors. ``str(err)`` is the formatted diagnostic."""

    kind = "error"

    def __init__(self, message: str, location: Location | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.location = location or Location()
        self.hint = hint

    def with_location(self, location: Location) -> "BtlangError":
        return type(self)(self.message, location, self.hint)

    def format(self, source_lines: list[str] | None = None) -> str:
        loc = self.location
        prefix = ""
        if loc.file is not None:
            prefix = loc.file
            if loc.line is not None:
                prefix += f":{loc.line}"
                if loc.column is not None:
                    prefix += f":{loc.column}"
            prefix += ": "
        out = [f"{prefix}{self.kind}: {self.message}"]
        line_text = loc.source_line
        if line_text is None and loc.line is not None:
            if source_lines is not None and 1 <= loc.line <= len(source_lines):
                line_text = source_lines[loc.line - 1]
            elif loc.file is not None:
                line_text = linecache.getline(loc.file, loc.line) or None
        if line_text is not None and loc.line is not None:
            shown = line_text.rstrip("\n")
            if len(shown) > 200:
                start = max(0, (loc.column or 1) - 100)
                shown = shown[start : start + 200]
                caret_col = (loc.column or 1) - start
            else:
                caret_col = loc.column or 1
            out.append(f"    {shown}")
            out.append("    " + " " * max(0, caret_col - 1) + "^")
        if self.hint:
            out.append(f"  hint: {self.hint}")
        return "\n".join(out)

    def __str__(self) -> str:
        return self.format()


class SpecSyntaxError(BtlangError, ValueError):
    """The text does not parse (grammar, YAML syntax, bad characters, limits)."""

    kind = "syntax error"


class SpecValidationError(BtlangError, ValueError):
    """The text parses but the spec is not well formed (unknown names, types, cycles, ...)."""

    kind = "invalid spec"


class InputFileError(BtlangError):
    """A file the command was given cannot be read as one (missing, a directory, a device, a FIFO)."""

    kind = "cannot read"


class UsageError(BtlangError):
    """A command-line argument's value is not one the command takes (the option is the location)."""

    kind = "invalid argument"


class CheckError(BtlangError):
    """A check could not be carried out (not a failed check: those are verdicts)."""

    kind = "check error"


class SimulationError(BtlangError):
    """A simulation could not go on (NaN in a controller, chattering, solver failure)."""

    kind = "simulation error"


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """A 'did you mean' hint for an unknown name, or None."""
    matches = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f"did you mean '{matches[0]}'?" if matches else None
