"""The command line: thin wrappers over the library, one output path, exit codes by contract.

Exit codes: 0 success (for `check`: every guarantee holds), 1 a check failed or is unknown, 2 the
input is invalid. A user mistake prints a located diagnostic, never a traceback.

One module per command (:mod:`~btlang.cli.check`, :mod:`~btlang.cli.simulate`, :mod:`~btlang.cli.train`,
:mod:`~btlang.cli.certify`, :mod:`~btlang.cli.show`, :mod:`~btlang.cli.convert`), what they share in
:mod:`~btlang.cli.arguments`, and the program in :mod:`~btlang.cli.app`. The CLI is the top layer:
nothing else in btlang imports it.
"""

from btlang.cli.app import build_parser, main, run

__all__ = ["build_parser", "main", "run"]
