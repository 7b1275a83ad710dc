"""The shipped pendulum controller's training run, as its provenance records it.

    python benchmarks/training_report.py          # writes docs/benchmarks/training.md

Reads specs/pendulum/mlp.provenance.json, which `btlang train` writes next to the weights, and writes
its figures as a page: the data, behavioral cloning under both held-out protocols, one row per DAgger
round, and the shipped weights' closed loop. Nothing is measured here, so the machine stated is the one
the provenance records (the training run's), not this one; a figure the provenance does not hold is
shown as "—" or left out, never filled in.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from btlang.output import write_output  # noqa: E402

PROVENANCE = ROOT / "specs" / "pendulum" / "mlp.provenance.json"
REPORT = ROOT / "docs" / "benchmarks" / "training.md"
COMMAND = "python benchmarks/training_report.py"


def count(n: Any) -> str:
    """An integer with thin groups of three digits, or "—" when not recorded."""
    return "—" if n is None else f"{n:,}".replace(",", " ")


def num(x: Any, digits: int = 3) -> str:
    """A float to ``digits`` significant figures, or "—" when not recorded."""
    return "—" if x is None else f"{x:.{digits}g}"


def seconds(x: Any) -> str:
    """A duration in seconds, or "not recorded"."""
    return "not recorded" if x is None else f"{x:.1f} s"


def start_sets(loop: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(name, rows) for each start set of a closed-loop record: the entries holding a "tree" row."""
    return [(name, rows) for name, rows in loop.items() if isinstance(rows, dict) and "tree" in rows]


def mse_row(label: str, record: dict[str, Any]) -> str:
    """A table row for one held-out or fresh-trajectory error record."""
    q = record.get("per_trajectory_mse", {})
    return (f"| {label} | {count(record.get('trajectories'))} | {count(record.get('pairs'))} | "
            f"{num(record.get('mse'))} | {num(q.get('median'))} | {num(q.get('p90'))} | {num(q.get('max'))} |")


def data_section(p: dict[str, Any]) -> list[str]:
    """The dataset and the run's times."""
    lines = ["## Data", "", "| figure | value |", "|---|---:|",
             f"| trajectories kept | {count(p.get('trajectories'))} |",
             f"| optimal-control solves | {count(p.get('solves'))} |",
             f"| state–control pairs | {count(p.get('pairs'))} |",
             f"| random walks of start states | {count(p.get('walks'))} |",
             f"| sampling interval | {num(p.get('sampling_interval_s'))} s |",
             f"| control bound u_max, energy weight α | {num(p.get('u_max'))}, {num(p.get('alpha'))} |",
             f"| horizon T | {num(p.get('horizon_s'), 6)} s |",
             f"| largest terminal residual | {num(p.get('max_terminal_residual'))} |",
             f"| largest Hamiltonian spread | {num(p.get('max_hamiltonian_spread'))} |",
             f"| data generation | {seconds(p.get('data_seconds'))} |",
             f"| behavioral cloning | {seconds(p.get('train_seconds'))} |",
             f"| DAgger rounds | {seconds(p.get('dagger', {}).get('seconds'))} |",
             f"| whole run | {seconds(p.get('wall_seconds'))} |"]
    if p.get("dataset_reused"):
        lines += ["", f"The dataset was read from `{p['dataset']}` (`--data`): the data time is the one "
                  "recorded with it, and the whole run's time is this run's, which read the data instead."]
    if p.get("data_sha256"):
        lines += ["", f"Data SHA-256: `{p['data_sha256']}`."]
    return lines


def cloning_section(p: dict[str, Any]) -> list[str]:
    """Behavioral cloning's pair-split error, and the errors on whole held-out and fresh trajectories."""
    paper = p.get("paper", {})
    arch, opt = p.get("architecture", {}), p.get("optimizer", {})
    layers = " → ".join(str(n) for n in [arch.get("inputs", "—"), *arch.get("hidden", []), 1])
    lines = ["## Behavioral cloning", "",
             f"Network: {layers}, {arch.get('activation', '—')}, output {arch.get('output', '—')}; "
             f"{opt.get('name', '—')} at {num(opt.get('learning_rate'))} ({opt.get('schedule', '—')}), batch "
             f"{count(opt.get('batch'))}, {count(opt.get('iterations'))} iterations.", "",
             f"Split: {p.get('split', '—')}.", "",
             "| | this run | the paper |", "|---|---:|---:|",
             f"| state–control pairs | {count(p.get('pairs'))} | {count(paper.get('pairs'))} |",
             f"| train MSE | {num(p.get('train_mse'))} | {num(paper.get('train_mse'))} |",
             f"| test MSE (pair split) | {num(p.get('test_mse'))} | {num(paper.get('test_mse'))} |",
             "", "Whole trajectories the network never saw (MSE of u over their pairs, and per trajectory):", "",
             "| weights, trajectories | trajectories | pairs | MSE | median | p90 | max |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    dagger = p.get("dagger", {})
    if "behavioral_cloning_heldout_trajectories" in dagger:
        lines.append(mse_row("behavioral cloning, held out", dagger["behavioral_cloning_heldout_trajectories"]))
    if "heldout_trajectories" in p:
        lines.append(mse_row("shipped (kept round), held out", p["heldout_trajectories"]))
    for fresh in p.get("fresh_evaluations", []):
        lines.append(mse_row(f"shipped, fresh from seed {fresh['seed']}", fresh))
    for fresh in p.get("fresh_evaluations", []):
        lines += ["", f"Fresh trajectories from seed {fresh['seed']} (`btlang train specs/pendulum.yaml --evaluate "
                  f"{fresh['trajectories']} --seed {fresh['seed']}`, {count(fresh.get('solves'))} solves, "
                  f"{seconds(fresh.get('seconds'))}), by phase:", "",
                  "| phase | share of pairs | MSE |", "|---|---:|---:|"]
        lines += [f"| {name.replace('|', chr(92) + '|')} | {num(ph.get('share_of_pairs'))} | {num(ph.get('mse'))} |"
                  for name, ph in fresh.get("by_phase", {}).items()]
    return lines


def dagger_section(dagger: dict[str, Any]) -> list[str]:
    """One row per DAgger round: its labels, data, held-out error and closed loop, and the kept round."""
    s = dagger.get("settings", {})
    rounds = dagger.get("rounds", [])
    sets = [name for name, _ in start_sets(rounds[0].get("closed_loop", {}))] if rounds else []
    lines = ["## DAgger", "",
             f"Settings: {s.get('rounds', '—')} rounds of {count(s.get('iterations'))} iterations, "
             f"{s.get('starts', '—')} starts per source, {s.get('labels', '—')} labels per round, rollouts of "
             f"{num(s.get('rollout_s'))} s, the first {num(s.get('keep_s'))} s of each label's solution kept, "
             f"states from {'tree and alone' if s.get('alone') else 'tree'} runs, seed {s.get('seed', '—')}.", ""]
    if rounds and "closed_loop" in rounds[0]:
        loop = rounds[0]["closed_loop"]
        lines += [f"Each round in closed loop from {loop.get('starts')} starts per set (seed {loop.get('seed')}, "
                  f"{num(loop.get('t_max'))} s): the tree's mean time to G, and from how many starts the "
                  "controller alone reaches G (and, in parentheses, leaves the safe set). Score: the share of "
                  "starts the controller alone brings to G, counted up to a bar in each set (REACH_BAR in "
                  "btlang/learn/dagger.py), then minus the tree's summed mean times; the kept round has the "
                  "highest.", ""]
    header = "| round | labels (at the state / part way / failed) | pairs | held-out traj. MSE (median, p90) |"
    header += "".join(f" {name}: tree mean t_G | {name}: alone reached G (left safe set) |" for name in sets)
    lines += [header + " score | kept |", "|---|---|---:|---|" + "---:|---:|" * len(sets) + "---|---|"]
    for r in rounds:
        lab = r.get("labels")
        labels = "—" if lab is None else f"{lab['solved_at_target']} / {lab['solved_part_way']} / {lab['failed']}"
        held = r.get("heldout_trajectories", {})
        q = held.get("per_trajectory_mse", {})
        cells = [f"{r['round']}{' (cloning)' if r['round'] == 0 else ''}", labels, count(r.get("pairs")),
                 f"{num(held.get('mse'))} ({num(q.get('median'))}, {num(q.get('p90'))})"]
        loop = dict(start_sets(r.get("closed_loop", {})))
        for name in sets:
            rows = loop.get(name)
            if rows is None:
                cells += ["—", "—"]
                continue
            alone = next(row for who, row in rows.items() if who != "tree" and isinstance(row, dict))  # u alone
            unsafe = alone.get("entered_unsafe")
            cells += [f"{num(rows['tree'].get('time_to_goal_mean'))} s",
                      f"{alone['reached_goal']}/{rows['starts']}" + ("" if unsafe is None else f" ({unsafe})")]
        score = r.get("score")
        cells.append("—" if score is None else ", ".join(num(v, 4) for v in score))
        cells.append("**yes**" if r.get("kept") else "")
        lines.append("| " + " | ".join(cells) + " |")
    return lines + ["", f"Kept round: {dagger.get('kept_round', '—')}; the shipped weights are its network."]


def closed_loop_section(loop: dict[str, Any]) -> list[str]:
    """The shipped weights in closed loop, in the tree and alone, per start set."""
    lines = ["## The shipped weights in closed loop", "",
             f"{loop.get('starts')} starts per set, seed {loop.get('seed')}, {num(loop.get('t_max'))} s.", "",
             "| start set | controller | reached G | in G at the end | entered the unsafe set | mean time to G |",
             "|---|---|---:|---:|---:|---:|"]
    for name, rows in start_sets(loop):
        for who, row in rows.items():
            if isinstance(row, dict):
                lines.append(f"| {name} | {who} | {row['reached_goal']}/{rows['starts']} | "
                             f"{row.get('in_goal_at_end', '—')} | {row.get('entered_unsafe', '—')} | "
                             f"{num(row.get('time_to_goal_mean'))} s |")
    return lines


def report(p: dict[str, Any]) -> str:
    """The page, from the provenance ``p``."""
    lines = [f"<!-- Generated by `{COMMAND}` from specs/pendulum/mlp.provenance.json: do not edit. -->",
             "# Training the pendulum's controller", "",
             f"Written by `{COMMAND}` from specs/pendulum/mlp.provenance.json, the record `btlang train` keeps "
             "next to the shipped weights (specs/pendulum/mlp.npz); docs/learning.md explains the method.", "",
             f"Training command: `{p.get('command', '—')}` ({count(p.get('workers'))} workers).", "",
             f"Machine: the training run's, as its provenance records it: {p.get('machine', '—')}; "
             f"Python {p.get('python', '—')}, numpy {p.get('numpy', '—')}.", ""]
    lines += data_section(p) + [""] + cloning_section(p)
    lines += ([""] + dagger_section(p["dagger"])) if "dagger" in p else []
    lines += ([""] + closed_loop_section(p["closed_loop"])) if "closed_loop" in p else []
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--provenance", default=str(PROVENANCE))
    parser.add_argument("-o", "--out", default=str(REPORT))
    args = parser.parse_args()
    write_output(report(json.loads(Path(args.provenance).read_text())), args.out, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
