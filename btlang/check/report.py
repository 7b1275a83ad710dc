"""The report of `btlang check`: one entry per check, its verdict and evidence, and exit codes."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from btlang.lang.spec import Spec
from region_checker import Result, Verdict

def timed(method):  # type: ignore[no-untyped-def]
    """Record the wall time of a check that computes its Result in a helper (simulations)."""
    def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        result = method(*args, **kwargs)
        if isinstance(result, Result) and not result.seconds:
            result.seconds = time.perf_counter() - start
        return result

    return wrapper


@dataclass
class Check:
    """One named check; ``safety`` marks the checks whose refutation means the tree may enter O."""

    key: str
    title: str
    reference: str
    result: Result
    safety: bool = False
    # Which closed loop the claim is about: "continuous-time", "sampled" (the spec's period), or
    # "any" (a claim about sets alone, true of both).
    reading: str = "any"

    @property
    def verdict(self) -> Verdict:
        return self.result.verdict


@dataclass
class Report:
    spec: Spec
    checks: list[Check] = field(default_factory=list)
    roles: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what applies and what does not; not claims
    bounds: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def holds(self) -> bool:
        return bool(self.checks) and all(c.result.passes for c in self.checks)

    @property
    def exit_code(self) -> int:
        return 0 if self.holds else 1

    def add(self, key: str, title: str, reference: str, result: Result, safety: bool = False,
            reading: str = "any") -> Result:
        """Record a check; ``reading`` is the loop it is about when the stage knows it (else the
        checker labels it with its stage's reading)."""
        self.checks.append(Check(key, title, reference, result, safety, reading))
        return result

    @property
    def refuted_safety(self) -> list[Check]:
        """Refuted checks that say the tree may enter the unsafe region."""
        return [c for c in self.checks if c.safety and c.verdict is Verdict.REFUTED]


def assumed_unknown(claim: str, why: str) -> Result:
    return Result(claim, Verdict.UNKNOWN, "not checked", detail=why)


def structural(claim: str, ok: bool, detail: str, counter: str | None = None) -> Result:
    return Result(claim, Verdict.PROVED if ok else Verdict.REFUTED, "structure of the spec", detail=detail,
                  counterexample={"explanation": counter} if (counter and not ok) else None)
