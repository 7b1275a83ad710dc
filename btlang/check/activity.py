"""What the leaf graph knows about one leaf's turn at being active, and the switching bits.

An :class:`Activity` is the leaf-graph form of a contract: *every solution of the leaf's own field
from a state of ``entry`` stays in ``within`` until it reaches ``target`` (or, when ``exits``, until
it leaves ``within``), and that takes at most ``tau`` seconds*. An FTS contract (B invariant,
reach S) is ``entry = within = B``; the paper's reach-avoid form for the model-based leaf is
``entry = S1'``, ``within = S1''``; an activity bound (reach S or leave a set outside which the leaf
is not active) has ``exits``. The stages that prove or test contracts return their activities as
facts (:mod:`btlang.check.facts`); the leaf graph only composes them.

Switching bits (docs/semantics.md) are updated before each tick's dispatch: a bit latches on where x is
in the inner region S', drops where x is outside S' ∪ S'', and keeps its value in between. So the
bits in force at a state satisfy: on ⇒ x ∈ S' ∪ S'', off ⇒ x ∉ S'. :class:`Bits` refines every
operating region by these facts (the paper's Ω1 with the bit on is S1ᶜ ∩ S1'' ∩ (S1' ∪ S1'') = ∅
once S1' ⊂ S1'' is proved), and says which bit changes a handover can carry.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import sympy as sp

from btlang.lang.spec import Spec, SwitchingRegion
from region_checker import Result, Verdict

Assignment = tuple[bool, ...]


@dataclass(frozen=True)
class Activity:
    leaf: str
    label: str  # how the report names it: "fts contract", "from S1'", …
    entry: Any
    within: Any
    target: Any
    tau: float
    basis: tuple[tuple[str, Result], ...]  # the checks it rests on, by report key: their assumptions carry over
    exits: bool = False
    # The loop its claim is about: "continuous-time", or "sampled" (the leaf ticked at the spec's
    # period, the target reached at a tick, tau = ticks × period).
    loop: str = "continuous-time"

    @property
    def verdict(self) -> Verdict:
        """PROVED when every claim it rests on is proved, else TESTED (the weakest of them)."""
        return Verdict.PROVED if all(r.verdict is Verdict.PROVED for _, r in self.basis) else Verdict.TESTED


@dataclass(frozen=True)
class Bit:
    symbol: sp.Symbol
    inner: Any
    outer: Any
    initial: str  # "inner", "outer" or "auto": the value before the first tick's update

    def holds(self, on: bool) -> Any:
        """What the state satisfies while the bit, as updated at that state, has this value."""
        return sp.Or(self.inner, self.outer) if on else sp.Not(self.inner)


class Bits:
    """The switching bits of a spec's tree."""

    def __init__(self, spec: Spec):
        self.bits: list[Bit] = []
        for leaf in spec.leaves:
            if isinstance(leaf.success, SwitchingRegion):
                sw = leaf.success
                self.bits.append(Bit(sw.memory, sw.inner.predicate, sw.outer.predicate, sw.initial))

    def __len__(self) -> int:
        return len(self.bits)

    def assignments(self) -> list[Assignment]:
        return list(itertools.product((True, False), repeat=len(self.bits)))

    def refined(self, omega: Any, m: Assignment) -> Any:
        """Ω with the bits fixed to m, where m can be the bits in force."""
        values = {b.symbol: sp.true if on else sp.false for b, on in zip(self.bits, m)}
        return sp.And(omega.xreplace(values), *[b.holds(on) for b, on in zip(self.bits, m)])

    def initially(self, m: Assignment) -> Any:
        """Where the bits can read m at t = 0, after the first update: a bit that starts inner
        (off) is on only where x ∈ S'."""
        return sp.And(*[b.inner if on and b.initial == "inner" else sp.true for b, on in zip(self.bits, m)])

    def change(self, m1: Assignment, m2: Assignment, closure: Any) -> Any:
        """Where the bits can read m1 just before a state and m2 at it (closures, for limits)."""
        parts = []
        for b, was, now in zip(self.bits, m1, m2):
            if was and now:
                parts.append(closure(sp.Or(b.inner, b.outer)))
            elif not was and not now:
                parts.append(closure(sp.Not(b.inner)))
            elif now:  # latched: the state is in S'
                parts.append(closure(b.inner))
            else:  # dropped: the state left S' ∪ S''
                parts.append(closure(sp.Not(sp.Or(b.inner, b.outer))))
        return sp.And(*parts)
