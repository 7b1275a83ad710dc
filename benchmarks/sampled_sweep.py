"""Sampled-loop safety of every shipped spec, over a sweep of tick periods.

    python benchmarks/sampled_sweep.py            # writes docs/benchmarks/sampled.md

Each shipped spec is read as if it stated ``period h`` (the text with that line added, resolved
in place so its networks load; no file is written) for every h of PERIODS, and only its
tree-safety check is run: the sampled-loop rule of docs/checks.md. The table says, per spec and
period, whether safety of the sampled loop is proved, refuted (with a certified one-tick exit)
or unknown, and the largest period of the sweep at which it is proved. A second table gives,
at a few periods, each leaf contract with a decrease certificate counted in ticks (docs/checks.md,
"Leaf contracts counted in ticks"): its tick bound N and τ = N·h, or why it is not proved.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from btlang.check import Checker  # noqa: E402
from machine import describe  # noqa: E402
from btlang.check.contracts import Contracts  # noqa: E402
from btlang.check.sampled_safety import SampledTreeSafety  # noqa: E402
from btlang.lang.loader import load_text  # noqa: E402
from btlang.lang.spec import Spec, resolve  # noqa: E402
from btlang.output import write_output  # noqa: E402

SPECS = ROOT / "specs"
REPORT = ROOT / "docs" / "benchmarks" / "sampled.md"
PERIODS = (0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
CONTRACT_PERIODS = (0.01, 0.05, 0.1)


def with_period(path: Path, h: float) -> Spec:
    """The spec at ``path`` read as ticking every ``h`` seconds."""
    text = re.sub(r"(?m)^period:? .*\n", "", path.read_text())  # a stated period gives way to the sweep's
    if path.suffix == ".bt":
        text, n = re.subn(r"(?m)^tree ", f"period {h!r}\n\ntree ", text, count=1)
        fmt = "bt"
    else:
        text, n = re.subn(r"(?m)^tree:", f"period: {h!r}\ntree:", text, count=1)
        fmt = "yaml"
    if n != 1:
        raise ValueError(f"{path.name}: no tree to put a period before")
    return resolve(load_text(text, str(path), fmt, path))


def sampled_safety(path: Path, h: float) -> tuple[str, float, str]:
    """The tree-safety verdict of the sampled loop at period ``h``, its time and its evidence."""
    start = time.perf_counter()
    result = SampledTreeSafety(Checker(with_period(path, h), samples=20)).run().tree_safety
    seconds = time.perf_counter() - start
    if result is None:
        return "—", seconds, "the spec names no unsafe region"
    verdict = "proved" if result.passes else (f"{result.verdict.value} provided" if result.verdict.passes
                                              else result.verdict.value)
    return verdict, seconds, result.evidence()


def sampled_contracts(path: Path, h: float) -> list[tuple[str, str]]:
    """(leaf, what its contract's check says) for every fts contract of the spec at period ``h``."""
    checker = Checker(with_period(path, h), samples=20)
    Contracts(checker).run()
    out = []
    for c in checker.report.checks:
        if not c.key.startswith("fts:"):
            continue
        r = c.result
        if c.reading != "sampled":
            cell = "continuous-time only (rate or no certificate)"
        elif r.passes:
            cell = f"N = {r.extra['ticks']} (τ = {r.extra['tau']:.4g} s)"
        else:
            cell = f"{r.verdict.value}: {(r.detail or r.method)[:90]}"
        out.append((c.key[4:], cell))
    return out


def whole_check(path: Path, h: float) -> str:
    """Every guarantee of the spec at period ``h``: "hold", or the first check that does not pass."""
    report = Checker(with_period(path, h), samples=20).run()
    if report.holds:
        return "all hold"
    first = next(c for c in report.checks if not c.result.passes)
    why = "rests on an assumption" if first.verdict.passes else first.verdict.value
    return f"{first.key}: {why}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--specs", nargs="*", help="spec files (default: every shipped spec)")
    parser.add_argument("-o", "--out", default=str(REPORT))
    args = parser.parse_args()
    paths = [Path(p) for p in args.specs] if args.specs else sorted(
        p for p in SPECS.glob("*") if p.suffix in (".yaml", ".bt"))
    rows, reasons = [], {}
    for path in paths:
        cells, largest = [], None
        for h in PERIODS:
            verdict, seconds, evidence = sampled_safety(path, h)
            print(f"{path.name} h={h:g}: {verdict} ({seconds:.1f} s)", flush=True)
            cells.append(verdict)
            if verdict == "proved":
                largest = h
            elif path.name not in reasons:
                reasons[path.name] = f"h = {h:g} s: {evidence}"
        rows.append((path.name, cells, largest))
    machine = describe()
    lines = ["# Sampled-loop safety of the shipped specs", "",
             "Written by `python benchmarks/sampled_sweep.py`: each shipped spec read as ticking every h seconds "
             "(inputs held between ticks), and its tree-safety check for that loop (docs/checks.md, \"Safety of "
             "the sampled loop\").", "", f"Machine: {machine}.", "",
             "| spec | " + " | ".join(f"h = {h:g} s" for h in PERIODS) + " | largest proved |",
             "|---|" + "---|" * len(PERIODS) + "---:|"]
    for name, cells, largest in rows:
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {'—' if largest is None else f'{largest:g} s'} |")
    lines += ["", "Where it is not proved, the first reason (the smallest period where it is not):", ""]
    lines += [f"- **{name}**, {why}" for name, why in reasons.items()]
    lines += ["", "## Leaf contracts counted in ticks", "",
              "Each contract `fts(from = B, certificate = V, decrease = ε)` of a shipped spec, for the leaf alone "
              "ticked every h: N, the proved bound on the ticks until a tick state is in the success region, and "
              "τ = N·h.", "",
              "| spec | leaf | " + " | ".join(f"h = {h:g} s" for h in CONTRACT_PERIODS) + " |",
              "|---|---|" + "---|" * len(CONTRACT_PERIODS)]
    for path in paths:
        columns = [sampled_contracts(path, h) for h in CONTRACT_PERIODS]
        print(f"{path.name}: contracts done", flush=True)
        for k, (leaf, _) in enumerate(columns[0] if columns else []):
            lines.append(f"| {path.name} | {leaf} | " + " | ".join(col[k][1] for col in columns) + " |")
    lines += ["", "## Every guarantee at a period", "",
              "`btlang check` on each shipped spec read as ticking every h: whether every guarantee holds for the "
              "sampled loop (safety, the contracts counted in ticks, the leaf graph over ticks), else the first "
              "check that does not pass.", "",
              "| spec | " + " | ".join(f"h = {h:g} s" for h in CONTRACT_PERIODS) + " |",
              "|---|" + "---|" * len(CONTRACT_PERIODS)]
    for path in paths:
        cells = [whole_check(path, h) for h in CONTRACT_PERIODS]
        print(f"{path.name}: whole check done", flush=True)
        lines.append(f"| {path.name} | " + " | ".join(cells) + " |")
    write_output("\n".join(lines) + "\n", args.out, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
