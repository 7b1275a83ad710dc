"""``python -m btlang``."""

from btlang.cli import run

raise SystemExit(run())
