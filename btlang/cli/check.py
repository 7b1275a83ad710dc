"""``btlang check``: the report as text or JSON, and the exit code by its verdicts (0 only when
every guarantee holds, with no undischarged assumption).
"""

from __future__ import annotations

import argparse
import math
import textwrap
from pathlib import Path
from typing import TextIO

from btlang.output import json_document, write_output
from btlang.cli.arguments import format_counterexample
from btlang.cli.status import stage_progress
from btlang.cli.simulate import campaign_executor, shutdown


TEXT_WIDTH = 100   # columns of the text report; nothing is cut, long lines are wrapped


def _wrapped(text: str, first: str, rest: str) -> list[str]:
    """``text`` wrapped to TEXT_WIDTH columns at spaces, never inside a word (a word longer than
    a line stays whole)."""
    return textwrap.wrap(text, TEXT_WIDTH, initial_indent=first, subsequent_indent=rest,
                         break_long_words=False, break_on_hyphens=False) or [first.rstrip()]


def check_text(report) -> str:  # type: ignore[no-untyped-def]
    lines = [f"btlang check: {report.spec.source.source_map.file}"]
    if report.spec.period is not None:
        lines += _wrapped(f"loop: sampled, the tree ticks every {report.spec.period:g} s (inputs held between ticks); "
                          "claims marked (continuous-time) are about the loop with the controllers acting at every "
                          "instant", "", "  ")
    if report.roles:
        lines.append("roles: " + ", ".join(f"{k} = {v}" for k, v in report.roles.items()))
    lines.append("")
    for c in report.checks:
        mark = {"proved": "✓", "tested": "~", "refuted": "✗", "unknown": "?", "assumed": "·"}[c.verdict.value]
        if c.result.assumptions and c.verdict.passes:
            mark = "!"  # proved or tested, provided something no check discharges: not a pass
        about = f" ({c.reading})" if report.spec.period is not None and c.reading != "any" else ""
        # The title whole (wrapped under itself), then the reference, then the evidence.
        lines += _wrapped(f"{c.title}{about}", f"{mark} {c.verdict.value:<8} ", " " * 11)
        if c.reference != "—":
            lines += _wrapped(f"[{c.reference}]", " " * 6, " " * 7)
        if c.result.assumptions and c.verdict.passes:
            lines += _wrapped(f"{c.verdict.value}, {c.result.provided}: not a pass until that is discharged",
                              " " * 6, " " * 6)
        lines += _wrapped(c.result.evidence(), " " * 6, " " * 6)
        ce = c.result.counterexample or (c.result.witness if c.verdict.value == "proved" else None)
        if ce:
            label = {"refuted": "counterexample", "proved": "witness"}.get(c.verdict.value, "evidence state")
            lines += _wrapped(f"{label}: {format_counterexample(ce)}", " " * 6, " " * 8)
    counts: dict[str, int] = {}
    for c in report.checks:
        kind = f"{c.verdict.value} provided" if c.result.assumptions and c.verdict.passes else c.verdict.value
        counts[kind] = counts.get(kind, 0) + 1
    lines.append("")
    lines.append("summary: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) +
                 f" ({report.seconds:.1f} s)")
    if report.bounds:
        lines.append("bounds: " + ", ".join(f"{k} = {v:.1f} s" for k, v in report.bounds.items()))
    for note in report.notes:
        lines += _wrapped(f"note: {note}", "", "  ")
    for w in report.warnings:
        lines += _wrapped(f"warning: {w}", "", "  ")
    if report.holds:
        lines.append("guarantees hold: every check proved or tested (tested means sampled, not proved)")
    else:
        lines.append("guarantees do NOT hold: a check is refuted, unknown, or rests on an undischarged assumption")
    return "\n".join(lines) + "\n"


def check_json(report) -> dict[str, object]:  # type: ignore[no-untyped-def]
    return {
        "spec": report.spec.source.source_map.file, "period": report.spec.period, "holds": report.holds,
        "roles": report.roles,
        "checks": [{"key": c.key, "title": c.title, "reference": c.reference, "reading": c.reading,
                    "passes": c.result.passes,
                    **c.result.as_dict()}
                   for c in report.checks],
        "bounds": report.bounds, "notes": report.notes, "warnings": report.warnings,
        "seconds": round(report.seconds, 3),
    }


def cmd_check(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang import api

    spec = api.load(args.spec)
    samples = args.samples or (spec.guarantees.samples if spec.guarantees else 200)
    # The tested reach claims' simulations run on the campaign seam, in pieces of --chunk-size.
    executor = campaign_executor(args, math.ceil(samples / args.chunk_size))
    progress = stage_progress(args.stderr) if args.format == "text" else None
    try:
        report = api.verify(spec, args.samples, args.seed, args.validated, executor=executor,
                            spec_path=Path(args.spec).resolve(), chunk_size=args.chunk_size, progress=progress)
    finally:
        if executor is not None:
            shutdown(executor, cancel=True)
        if progress is not None:
            progress(None)
    text = json_document("btlang.check/1", check_json(report)) if args.format == "json" \
        else check_text(report)
    write_output(text, args.out, stdout)
    return report.exit_code
