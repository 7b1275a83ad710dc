"""Where the checker's heavier methods stop on the shipped specs, from their own output.

    python benchmarks/check_limits.py [--write docs/benchmarks/limits.md]

docs/checks.md explains why validated integration and certificate synthesis stop where they do;
this script runs them and records what they report:
  - `btlang check --validated` on the pendulum and on the double integrator with its certificates
    taken out (with them, ranking certificates prove those claims and integration is not tried):
    every check whose evidence reports validated integration, with the share of the cover proved,
    the time it took and where the rest stopped;
  - `btlang certify` on the double integrator's two leaves (the certificates its spec ships) and
    on the pendulum's safety leaf (where no contract can exist).
Each command's wall time is measured here. With --write the page records the machine too.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from machine import describe, page_command  # noqa: E402

VERDICT = re.compile(r"^[✓~✗?!] ")


def btlang(*args: str) -> tuple[str, float]:
    """A btlang command's stdout and wall time, run as a user runs it."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "btlang", *args], cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode not in (0, 1):
        raise SystemExit(f"btlang {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    return done.stdout, seconds


def blocks_reporting(output: str, phrase: str) -> list[str]:
    """The checks of a `check` output (a verdict line and its evidence) whose text holds ``phrase``."""
    blocks: list[list[str]] = []
    for line in output.splitlines():
        if VERDICT.match(line):
            blocks.append([line])
        elif blocks and line.startswith(" "):
            blocks[-1].append(line)
        elif blocks:
            blocks.append([])
    return ["\n".join(b) for b in blocks if b and phrase in " ".join(s.strip() for s in b)]


def without_certificates(text: str) -> str:
    """A spec's text with each fts contract's certificate and rate taken out (so it is simulated)."""
    return re.sub(r"certificate: [^,]*, rate: [^,}]*(, )?", "", text)


def section(title: str, command: str, seconds: float, body: str) -> list[str]:
    return [f"## {title}", "", f"`{command}` ({seconds:.1f} s wall)", "", "```text", body.rstrip(), "```", ""]


def page() -> str:
    lines = ["# Where validated integration and certificate synthesis stop", "",
             "Written by `python benchmarks/check_limits.py --write docs/benchmarks/limits.md`, from the "
             "commands' own output; docs/checks.md explains each result.", "", f"Machine: {describe()}.", ""]
    out, seconds = btlang("check", "specs/pendulum.yaml", "--validated")
    lines += section("The pendulum, validated integration", "btlang check specs/pendulum.yaml --validated", seconds,
                     "\n".join(blocks_reporting(out, "validated integration")))
    with tempfile.TemporaryDirectory() as tmp:
        bare = Path(tmp) / "double_integrator_without_certificates.yaml"
        bare.write_text(without_certificates((ROOT / "specs" / "double_integrator.yaml").read_text()))
        out, seconds = btlang("check", str(bare), "--validated")
    lines += section("The double integrator without its certificates, validated integration",
                     "btlang check double_integrator_without_certificates.yaml --validated", seconds,
                     "\n".join(blocks_reporting(out, "validated integration")))
    for spec, leaf, extra in (("double_integrator.yaml", "safety", []),
                              ("double_integrator.yaml", "model_based", ["--exits"]),
                              ("pendulum.yaml", "safety", [])):
        out, seconds = btlang("certify", f"specs/{spec}", "--leaf", leaf, *extra)
        command = " ".join(["btlang certify", f"specs/{spec}", "--leaf", leaf, *extra])
        lines += section(f"certify: {spec}, leaf {leaf}", command, seconds, out)
    return "\n".join(lines)


if __name__ == "__main__":
    page_command(__doc__.split("\n\n")[0], page)
