"""What every command shares: the exit codes, the argument parser (usage errors exit 2 with btlang's
prefix) and its number types with their limits, and the spec-dependent argument parsers.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any




EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


EXIT_INTERRUPTED = 130  # the shell's convention for SIGINT
EXIT_TERMINATED = 143  # and for SIGTERM


class Parser(argparse.ArgumentParser):
    """argparse that reports usage errors with exit code 2 and our prefix, and takes options only
    as written (no abbreviations: `--samp 200` is an error, not `--samples 200`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"btlang: error: {message}\n")
        raise SystemExit(EXIT_INVALID)


def finite_in(lo: float, hi: float, strict_lo: bool = True) -> Any:
    """An argparse type: a finite float in (lo, hi] (or [lo, hi])."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        if not math.isfinite(value) or value > hi or (value <= lo if strict_lo else value < lo):
            raise argparse.ArgumentTypeError(f"'{text}': give a number {'>' if strict_lo else '>='} {lo:g} "
                                             f"and <= {hi:g}")
        return value
    return parse


def count_in(lo: int, hi: int) -> Any:
    """An argparse type: an integer in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"'{text}': give an integer from {lo} to {hi:,}")
        return value
    return parse


MAX_T = 1e6            # s of simulated time


MIN_DT, MAX_DT = 1e-6, 1.0


MAX_SAMPLES = 10_000_000
# A run's steps and a campaign's state-steps (starts × steps): past these a command would run for
# days without a word; the limit says so before it starts.
MAX_STEPS = 100_000_000
MAX_STATE_STEPS = 200_000_000_000


MAX_SEED = 2**32 - 1   # numpy seeds are non-negative; campaigns derive chunk seeds from it


def compile_spec(path: str):  # type: ignore[no-untyped-def]
    from btlang.regions import compile_tree
    from btlang.lang.spec import load_spec

    return compile_tree(load_spec(path))


def parse_x0(text: str, spec) -> "list[float]":  # type: ignore[no-untyped-def]
    """--x0 'y=0,v=0,theta=pi,omega=0,J=0' (missing states are 0); values are expressions."""
    from btlang.errors import Location, UsageError, did_you_mean
    from btlang.lang.expr import Typed, build_expression

    values = {name: 0.0 for name in spec.states}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, equals, expr = part.partition("=")
        name = name.strip()
        if not equals:
            raise UsageError(f"'{part}' is not name=value", Location("--x0"),
                             "write the start as name=value pairs, e.g. --x0 'x=0.5, v=0' (other states 0)")
        if name not in spec.states:
            raise UsageError(f"'{name}' is not a state of the spec", Location("--x0"),
                             did_you_mean(name, spec.states) or f"its states: {', '.join(spec.states)}")

        def resolve(n: str, loc: Location) -> Typed:
            raise UsageError(f"'{n}' is not a constant", loc,
                             "a start value is a number or an expression of numbers, such as pi/2")

        value = build_expression(expr.strip(), Location("--x0", 1, 1, expr), resolve).value
        if not getattr(value, "is_number", False) or not value.is_real or not value.is_finite:
            raise UsageError(f"'{part}': the value of {name} must be a finite real number", Location("--x0"))
        bounds = spec.states[name].bounds
        if bounds is not None and not (bounds[0] <= value <= bounds[1]):
            raise UsageError(f"{name} = {float(value):.6g} is outside the bounds the spec declares for "
                             f"it, [{float(bounds[0]):.6g}, {float(bounds[1]):.6g}]", Location("--x0"),
                             "start inside them, or widen the state's bounds")
        values[name] = float(value)
    return [values[n] for n in spec.states]


def state_text(point: dict[str, Any] | None) -> str:
    return ", ".join(f"{k}={float(v):.4g}" for k, v in (point or {}).items())


def format_counterexample(ce: dict[str, object] | None) -> str:
    if not ce:
        return ""
    parts = []
    for k, v in ce.items():
        parts.append(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}")
    return ", ".join(parts)


TRACE_SUFFIXES = (".csv", ".npz", ".json")


PLOT_SUFFIXES = (".png", ".pdf", ".svg")
