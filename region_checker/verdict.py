"""Verdicts and their evidence.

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


@dataclass(frozen=True)
class Assumption:
    """A condition a proof rests on that the proof itself does not establish.

    ``key`` identifies it for discharge (two proofs that assume the same thing share a key);
    ``text`` says it in the report's words ("w stays in [0, 10]"). A result that carries an
    assumption is *proved, provided …*: it never counts as a pass until a proved check discharges
    it (:func:`discharge`), and composing results unions their assumptions (:func:`inherit`).
    """

    kind: str  # "domain": a coordinate stays in the domain's bounds; "scope": what the proof covers
    key: str
    text: str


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
    # Undischarged assumptions of a proved or tested verdict, and the discharged ones with what
    # discharged each (a reason or the key of the check that proves it).
    assumptions: tuple[Assumption, ...] = ()
    discharged: tuple[tuple[Assumption, str], ...] = ()

    @property
    def passes(self) -> bool:
        """Proved or tested, with every assumption discharged."""
        return self.verdict.passes and not self.assumptions

    @property
    def provided(self) -> str:
        """"provided a, b" for the undischarged assumptions ("" when there are none)."""
        return ("provided " + ", ".join(a.text for a in self.assumptions)) if self.assumptions else ""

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
        if self.assumptions and self.verdict.passes:
            parts.append(self.provided + " (not discharged: this check does not pass)")
        if self.discharged:
            parts.append("discharged: " + ", ".join(f"{a.text} ({by})" for a, by in self.discharged))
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
            "seconds": round(self.seconds, 4),
            "assumptions": [{"kind": a.kind, "key": a.key, "text": a.text} for a in self.assumptions],
            "discharged": [{"kind": a.kind, "key": a.key, "text": a.text, "by": by} for a, by in self.discharged],
            **{k: plain(v) for k, v in self.extra.items()},
        }


def inherit(result: Result, *parts: Result) -> Result:
    """``result`` carrying the assumptions of the parts it was built from, as well as its own: the
    one way a composed result is made, so no part's condition is dropped on the way up."""
    # Each part discharged what its own proof covers; an assumption another part still rests on
    # stays, even when it has the same text (one leaf's B bounds y during its own turns only).
    assumptions = dict.fromkeys(result.assumptions)
    discharged = dict(result.discharged)
    for part in parts:
        assumptions.update(dict.fromkeys(part.assumptions))
        discharged.update(dict(part.discharged))
    result.assumptions = tuple(assumptions)
    result.discharged = tuple((a, by) for a, by in discharged.items() if a not in assumptions)
    return result


def discharge(result: Result, assumption: Assumption, by: str) -> Result:
    """``result`` with ``assumption`` marked discharged by ``by`` — which must name a proved check
    or a sound argument the caller has established; only the caller can know that."""
    if assumption in result.assumptions:
        result.assumptions = tuple(a for a in result.assumptions if a != assumption)
        result.discharged = (*result.discharged, (assumption, by))
    return result
