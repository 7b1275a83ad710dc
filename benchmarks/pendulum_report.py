"""What the pendulum tree buys: the tree against each of its controllers alone, from the same starts.

    python benchmarks/pendulum_report.py [--write docs/benchmarks/pendulum.md]

Runs, through `btlang simulate` itself (its JSON summaries), the two campaigns and the single run
that docs/pendulum.md describes:
  - 200 starts drawn uniformly in B1 (seed 1), the tree and each controller alone (`--compare`);
  - 200 starts in S1_in, near downright rest (seed 2), the same;
  - 200 starts in B1 for the tree ticked every 0.01 s (specs/pendulum_ticked.yaml), the same;
  - one run from downright rest (`--x0 theta=pi`).
With --write the figures go into the page, with the machine they ran on; without it, to stdout.
"""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path
from typing import Any

from btlang.cli import main as btlang

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe, page_command  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPEC = str(ROOT / "specs" / "pendulum.yaml")
TICKED = str(ROOT / "specs" / "pendulum_ticked.yaml")
CAMPAIGNS = [(SPEC, "from B1, the safe set", ["--seed", "1"]),
             (SPEC, "from S1_in, near downright rest", ["--starts", "S1_in", "--seed", "2"]),
             (TICKED, "from B1, the tree ticked every 0.01 s (specs/pendulum_ticked.yaml)", ["--seed", "1"])]
SAMPLES = 200


def run(args: list[str], spec: str = SPEC) -> dict[str, Any]:
    """`btlang simulate SPEC ARGS --format json`, as a user runs it; its summary."""
    out, err = io.StringIO(), io.StringIO()
    code = btlang(["simulate", spec, *args, "--format", "json"], out, err)
    if code not in (0, 1):
        raise SystemExit(f"btlang simulate {' '.join(args)} failed ({code}): {err.getvalue()}")
    return json.loads(out.getvalue())


def campaign_table(summary: dict[str, Any]) -> list[str]:
    n = summary["starts"]
    rows = ["| run | reached G | in G at the end | time to G mean / max | entered O |", "|---|---|---|---|---|"]
    for label, r in summary["runs"].items():
        shown = "**tree**" if label == "tree" else label.replace("data_driven", "data-driven (MLP)").replace(
            "model_based", "model-based")
        mean, worst = r["time_to_goal_mean"], r["time_to_goal_max"]
        times = "—" if mean is None else f"{mean:.1f} / {worst:.1f} s"
        rows.append(f"| {shown} | {r['reached_goal']}/{n} | {r['in_goal_at_end']}/{n} | {times} | {r['entered_unsafe']} |")
    return rows


def page() -> str:
    lines = ["# The pendulum tree against its controllers alone", "",
             "Written by `python benchmarks/pendulum_report.py --write docs/benchmarks/pendulum.md`; every figure",
             "below is `btlang simulate`'s own summary (RK4, dt = 0.01 s, zero-order hold, 150 s per run).", "",
             f"Machine: {describe()}.", ""]
    for spec, title, args in CAMPAIGNS:
        summary = run(["--samples", str(SAMPLES), "--compare", *args], spec)
        command = " ".join(["btlang simulate", f"specs/{Path(spec).name}", "--samples", str(SAMPLES), "--compare",
                            *args])
        lines += [f"## {SAMPLES} starts {title}", "", f"`{command}`", "", *campaign_table(summary), ""]
        tree, alone = summary["runs"]["tree"], summary["runs"].get("data_driven alone")
        if alone is not None:
            lines += [f"The learned controller alone ends outside G from {summary['starts'] - alone['in_goal_at_end']} "
                      f"of {summary['starts']} starts and enters O from {alone['entered_unsafe']}; the tree enters O "
                      f"from {tree['entered_unsafe']} (smallest margin to O over all its runs: "
                      f"{tree['smallest_margin_to_unsafe']:.3g}).", ""]
    one = run(["--x0", "theta=pi"])
    leaves = ", ".join(f"{leaf} {t:.1f} s" for leaf, t in one["time_per_leaf"].items() if t > 0)
    lines += ["## One run from downright rest", "", "`btlang simulate specs/pendulum.yaml --x0 theta=pi`", "",
              f"- reached G: {'yes' if one['reached_goal'] else 'no'}"
              + (f", at t = {one['time_to_goal']:.2f} s" if one["reached_goal"] else ""),
              f"- time per leaf: {leaves}; switches: {one['switches']}",
              f"- largest |y|: {one['max_abs']['y']:.2f}; smallest margin to O: {one['smallest_margin_to_unsafe']:.3g}; "
              f"entered O: {'yes' if one['entered_unsafe'] else 'no'}", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    page_command(__doc__.split("\n\n")[0], page)
