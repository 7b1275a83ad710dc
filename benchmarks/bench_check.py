"""Time of `btlang check` on every shipped spec (goal: ≤ 10 s each on 2 cores).

    python benchmarks/bench_check.py
    python benchmarks/bench_check.py --baseline ../other-checkout [--baseline-python ../venv/bin/python]

The first form prints the total per spec and the slowest checks, so a regression points at its
cause. With ``--baseline`` every spec is checked by that checkout's btlang (imported by
``--baseline-python``, an interpreter with that checkout installed, or on PYTHONPATH when it is
not installed anywhere) and by this one,
alternately in fresh processes (the better of ``--repeat`` runs each), and the times and their
ratio are printed and written to docs/benchmarks/check.md with the machine they ran on.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
REPORT = ROOT / "docs" / "benchmarks" / "check.md"

# Run in a fresh interpreter with the checkout first on the path: the time of Checker.run alone
# (no imports, no parsing), and the verdict counts, on one line.
_TIMED = """
import sys, time
from btlang.check import Checker
try:
    from btlang.lang.spec import load_spec
except ImportError:  # a baseline from before the stage subpackages
    from btlang.spec import load_spec
spec = load_spec(sys.argv[1])
start = time.perf_counter()
report = Checker(spec).run()
seconds = time.perf_counter() - start
counts = {}
for c in report.checks:
    counts[c.verdict.value] = counts.get(c.verdict.value, 0) + 1
import btlang
print(seconds, btlang.__file__, ",".join(f"{n} {k}" for k, n in sorted(counts.items())))
"""


def _specs() -> list[Path]:
    return sorted(p for p in SPECS.glob("*") if p.suffix in (".yaml", ".bt"))


def _timed(python: str, checkout: Path, spec: Path) -> tuple[float, str]:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run([python, "-c", _TIMED, str(spec)], env=env, cwd=checkout,
                         check=True, capture_output=True, text=True).stdout.split(" ", 2)
    _IMPORTED.add(out[1])  # which btlang each side really ran, for the report
    return float(out[0]), out[2].strip()


_IMPORTED: set[str] = set()




def side_by_side(baseline: Path, python: str, repeat: int) -> None:
    rows = []
    for path in _specs():
        base_times: list[float] = []
        new_times: list[float] = []
        verdicts = ("", "")
        old = baseline / "specs" / path.name
        for _ in range(repeat):  # alternate, so that a change in the machine's speed hits both
            if old.is_file():
                try:
                    t, base_counts = _timed(python, baseline, old)
                    base_times.append(t)
                except subprocess.CalledProcessError:  # a spec the baseline cannot read
                    base_counts = "(baseline cannot check it)"
            else:
                base_counts = "(not in the baseline)"
            t, new_counts = _timed(sys.executable, ROOT, path)
            new_times.append(t)
            verdicts = (base_counts, new_counts)
        b = min(base_times) if base_times else None
        n = min(new_times)
        rows.append((path.name, b, n, n / b if b else None, *verdicts))
        shown = f"{b:6.2f} s" if b is not None else "     —  "
        print(f"{path.name:<24} baseline {shown}  this {n:6.2f} s  "
              + (f"ratio {n / b:5.2f}  " if b else "") + f"({verdicts[0]} | {verdicts[1]})", flush=True)
    worst = max(r[3] for r in rows if r[3] is not None)
    lines = ["# `btlang check` time per shipped spec, side by side", "",
             "Written by `python benchmarks/bench_check.py --baseline DIR`: each spec checked by the",
             f"baseline checkout and by this one, alternately in fresh processes, the better of {repeat} runs each",
             "(Checker.run only, without imports and parsing).", "",
             f"Machine: {describe()}.", "",
             "| spec | baseline (s) | this (s) | ratio | baseline verdicts | these verdicts |",
             "|---|---:|---:|---:|---|---|"]
    lines += [f"| {name} | {'—' if b is None else f'{b:.2f}'} | {n:.2f} | {'—' if r is None else f'{r:.2f}'} | {vb} | {vn} |"
              for name, b, n, r, vb, vn in rows]
    lines += ["", f"Largest ratio: {worst:.2f}."]
    print("imported: " + "; ".join(sorted(_IMPORTED)))
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text("\n".join(lines) + "\n")
    print(f"written: {REPORT.relative_to(ROOT)}")


def alone() -> None:
    from btlang.check import Checker
    from btlang.lang.spec import load_spec

    for path in _specs():
        spec = load_spec(path)
        start = time.perf_counter()
        report = Checker(spec).run()
        total = time.perf_counter() - start
        counts: dict[str, int] = {}
        for c in report.checks:
            counts[c.verdict.value] = counts.get(c.verdict.value, 0) + 1
        flag = "" if total <= 10 else "  OVER 10 s"
        print(f"{path.name:<24} {total:6.2f} s{flag}  " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
        for c in sorted(report.checks, key=lambda c: -c.result.seconds)[:3]:
            print(f"    {c.result.seconds:6.2f} s  {c.key}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", type=Path, help="another btlang checkout to time side by side")
    parser.add_argument("--baseline-python", default=sys.executable,
                        help="the interpreter that imports the baseline's btlang (default: this one)")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    if args.baseline is not None:
        side_by_side(args.baseline.resolve(), args.baseline_python, args.repeat)
    else:
        alone()


if __name__ == "__main__":
    main()
