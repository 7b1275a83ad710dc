"""Time of `btlang check` on every shipped spec (goal: ≤ 10 s each on 2 cores).

    python benchmarks/bench_check.py

Prints the total per spec and the slowest checks, so a regression points at its cause.
"""

from __future__ import annotations

import time
from pathlib import Path

from btlang.check import Checker
from btlang.spec import load_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"


def main() -> None:
    for path in sorted(p for p in SPECS.glob("*") if p.suffix in (".yaml", ".bt")):
        name = path.name
        spec = load_spec(path)
        start = time.perf_counter()
        report = Checker(spec).run()
        total = time.perf_counter() - start
        counts: dict[str, int] = {}
        for c in report.checks:
            counts[c.verdict.value] = counts.get(c.verdict.value, 0) + 1
        flag = "" if total <= 10 else "  OVER 10 s"
        print(f"{name:<24} {total:6.2f} s{flag}  " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
        slow = sorted(report.checks, key=lambda c: -c.result.seconds)[:3]
        for c in slow:
            print(f"    {c.result.seconds:6.2f} s  {c.key}")


if __name__ == "__main__":
    main()
