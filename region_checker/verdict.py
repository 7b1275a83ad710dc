"""Verdicts and their evidence (DESIGN.md §1.6).

* ``PROVED`` — a sound argument: symbolic identity, outward-rounded interval branch-and-bound,
  exact algebra.
* ``REFUTED`` — a concrete counterexample that re-evaluates as a violation (exactly, or with
  mpmath at 50 digits).
* ``TESTED`` — no counterexample in N samples or simulations; not a proof, and it says so.
* ``UNKNOWN`` — undecided, with what is left (volume fraction, boxes).
* ``ASSUMED`` — declared by the user, not checked.

Combining verdicts follows sympy's fuzzy logic: cheapest sound method first, stop at the first
definite answer, unknown is never a pass.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any


class Verdict(enum.Enum):
    PROVED = "proved"
    REFUTED = "refuted"
    TESTED = "tested"
    UNKNOWN = "unknown"
    ASSUMED = "assumed"

    @property
    def passes(self) -> bool:
        """Proved or tested (what `btlang check` exits 0 on); unknown is never a pass."""
        return self in (Verdict.PROVED, Verdict.TESTED)


def confidence_bound(samples: int, confidence: float = 0.95) -> float:
    """Upper confidence bound on a violation probability after ``samples`` clean samples.

    Exact for 0 failures: 1 − (1 − c)^(1/n), about 3/n at 95 % ("rule of three").
    """
    if samples <= 0:
        return 1.0
    return 1.0 - (1.0 - confidence) ** (1.0 / samples)


@dataclass
class Result:
    """The outcome of one claim, with the evidence behind it."""

    claim: str
    verdict: Verdict
    method: str
    detail: str = ""
    counterexample: dict[str, Any] | None = None
    witness: dict[str, Any] | None = None
    boxes: int = 0
    depth: int = 0
    undecided_fraction: float = 0.0
    samples: int = 0
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def passes(self) -> bool:
        return self.verdict.passes

    def evidence(self) -> str:
        parts = [self.method]
        if self.boxes:
            parts.append(f"{self.boxes} boxes, depth {self.depth}")
        if self.verdict is Verdict.UNKNOWN and self.undecided_fraction:
            parts.append(f"undecided volume {self.undecided_fraction:.2e}")
        if self.verdict is Verdict.TESTED and self.samples:
            parts.append(f"{self.samples} samples, 95% bound on violation probability "
                         f"{confidence_bound(self.samples):.2g}")
        if self.detail:
            parts.append(self.detail)
        return "; ".join(parts)

    def as_dict(self) -> dict[str, Any]:
        def plain(value: Any) -> Any:
            if isinstance(value, dict):
                return {k: plain(v) for k, v in value.items()}
            if isinstance(value, list | tuple):
                return [plain(v) for v in value]
            if isinstance(value, float) and not math.isfinite(value):
                return str(value)
            if isinstance(value, int | float | str | bool) or value is None:
                return value
            return str(value)

        return {
            "claim": self.claim, "verdict": self.verdict.value, "method": self.method,
            "evidence": self.evidence(), "counterexample": plain(self.counterexample),
            "witness": plain(self.witness), "boxes": self.boxes, "depth": self.depth,
            "undecided_fraction": self.undecided_fraction, "samples": self.samples,
            "seconds": round(self.seconds, 4), **{k: plain(v) for k, v in self.extra.items()},
        }
