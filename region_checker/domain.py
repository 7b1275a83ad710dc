"""A box domain over named symbols (exact bounds, periodic coordinates), and what a search over
it returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker.evaluate import constant_interval
from region_checker.exact import exact_value, sign


def _number(value: Any) -> Any:
    """Bounds as exact sympy numbers (a float is taken at its exact binary value)."""
    if isinstance(value, sp.Basic) and not isinstance(value, sp.Float):
        if value.free_symbols or value.has(sp.oo, -sp.oo, sp.zoo, sp.nan):
            raise ValueError(f"a domain bound must be a finite real constant, not {value}")
        return value
    return exact_value(value)


@dataclass(frozen=True)
class Domain:
    """A box D = Π [lo_i, hi_i]; ``periodic`` marks angle coordinates (their box is one period)."""

    symbols: tuple[sp.Symbol, ...]
    lower: tuple[Any, ...]
    upper: tuple[Any, ...]
    periodic: tuple[bool, ...] = ()

    @staticmethod
    def of(bounds: dict[sp.Symbol, tuple[Any, Any]], periodic: set[sp.Symbol] | None = None) -> "Domain":
        syms = tuple(bounds)
        per = periodic or set()
        return Domain(syms, tuple(_number(bounds[s][0]) for s in syms),
                      tuple(_number(bounds[s][1]) for s in syms), tuple(s in per for s in syms))

    @property
    def float_box(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Float box enclosing D (outward)."""
        lo = np.array([constant_interval(b)[0] for b in self.lower])
        hi = np.array([constant_interval(b)[1] for b in self.upper])
        return lo, hi

    def float_bounds(self) -> dict[sp.Symbol, tuple[float, float]]:
        """The float box per symbol."""
        lo, hi = self.float_box
        return {s: (float(a), float(b)) for s, a, b in zip(self.symbols, lo, hi)}

    def contains(self, point: Sequence[Any]) -> bool:
        """Is the point certainly in the exact box D (lower ≤ x ≤ upper, decided exactly)?

        Floats are taken at their exact binary values, so float(π) > π is outside [−π, π].
        """
        for v, lo, hi in zip(point, self.lower, self.upper):
            try:
                value = exact_value(v)
            except (TypeError, ValueError):
                return False
            below, above = sign(value - lo), sign(hi - value)
            if below is None or above is None or below < 0 or above < 0:
                return False
        return True

    def names(self) -> list[str]:
        return [s.name for s in self.symbols]

    def restrict(self, symbols: list[sp.Symbol]) -> "Domain":
        idx = [self.symbols.index(s) for s in symbols]
        return Domain(tuple(symbols), tuple(self.lower[i] for i in idx), tuple(self.upper[i] for i in idx),
                      tuple(self.periodic[i] for i in idx) if self.periodic else ())


@dataclass
class SearchOutcome:
    status: Literal["empty", "witness", "unknown"]
    witness: dict[str, Any] | None = None
    boxes: int = 0
    depth: int = 0
    undecided_fraction: float = 0.0
    samples: int = 0
    method: str = ""
    seconds: float = 0.0
    frontier: tuple[NDArray[np.float64], NDArray[np.float64]] | None = field(default=None, repr=False)
