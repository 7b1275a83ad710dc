"""The vectorized dispatcher: active leaf per state for a whole batch, from the compiled Ω's.

Each abstract atom (a named region, a leaf's own predicate, a switching region with its memory
bit) is evaluated once over the batch with numpy; each leaf's operating region Ω_i is then a
boolean formula over those atom masks, evaluated with shared sub-formulas cached. The cost grows
with the number of atoms and leaves, not with the tree's depth, and no Python loop runs per state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.regions.formula import BoolArray
from btlang.regions.compiled import CompiledTree
from btlang.lang.spec import SwitchingRegion



def vectorize_predicate(symbols: list[sp.Symbol], predicate: Any) -> Callable[..., Any]:
    """A numpy function of the symbols' columns (scalars broadcast); repeated sub-expressions
    (``wrap(theta)`` in a quadratic form, say) are computed once."""
    return sp.lambdify(symbols, predicate, modules="numpy", cse=True)


class Dispatcher:
    """``active(X, M)`` → the pre-order id of the active leaf for each row of ``X``."""

    def __init__(self, compiled: CompiledTree, backend: str = "numpy"):
        spec = compiled.spec
        self.compiled = compiled
        self.state_symbols = spec.state_symbols
        self.memory_symbols = spec.memory_symbols
        self.leaves = compiled.partition
        self.leaf_ids = np.array([r.id for r in self.leaves], dtype=np.int64)
        symbols = self.state_symbols + self.memory_symbols
        # Regions of large trees may stay as derived (metadata symbols R_i, S_i, F_i and shared
        # names): those are evaluated from the abstract atoms they stand for, each once per tick.
        self._omegas = [r.omega for r in self.leaves]
        self._evaluate_omegas = compiled.evaluator(self._omegas)
        used = compiled.abstract_atoms_in(self._omegas)
        self._atoms = {a: vectorize_predicate(symbols, compiled.atoms[a]) for a in sorted(used, key=str)}
        self._switching: list[tuple[int, str, Any, Any]] = []
        switching_regions = []
        for leaf in spec.leaves:
            if isinstance(leaf.success, SwitchingRegion):
                sw = leaf.success
                self._switching.append((
                    self.memory_symbols.index(sw.memory), sw.initial,
                    vectorize_predicate(symbols, sw.inner.predicate),
                    vectorize_predicate(symbols, sw.outer.predicate),
                ))
                switching_regions.append(sw)
        # One pass per tick for `step`: the switching regions' inner and outer predicates and
        # every other atom, with common subexpressions shared across all of them (S1'' contains G
        # and C, say). A switching atom is then where(bit, outer, inner), not recomputed.
        self._switch_atoms: dict[sp.Symbol, int] = {}
        plain = []
        for a in sorted(used, key=str):
            hit = next((k for k, sw in enumerate(switching_regions)
                        if compiled.atoms[a] == sw.predicate_with(sw.memory)), None)
            if hit is not None:
                self._switch_atoms[a] = hit
            else:
                plain.append(a)
        self._plain_atoms = plain
        fused = [p for sw in switching_regions for p in (sw.inner.predicate, sw.outer.predicate)]
        fused += [compiled.atoms[a] for a in plain]
        # (On the numba backend `step` runs the tick kernel below instead.)
        self._fused = sp.lambdify(symbols, fused, modules="numpy", cse=True) \
            if fused and backend != "numba" else None
        # The numba backend runs the whole tick (predicates, memory, Ω's) as one compiled loop.
        self.plan = None
        self._tick_kernel: Any = None   # compiled on the first `step` (the simulator fuses its own)
        if backend == "numba":
            from btlang.kernels import TickPlan
            self.plan = TickPlan(
                self.state_symbols, self.memory_symbols,
                [(bit, sw.inner.predicate, sw.outer.predicate)
                 for (bit, *_), sw in zip(self._switching, switching_regions)],
                dict(self._switch_atoms), {a: compiled.atoms[a] for a in plain},
                compiled.evaluation_steps(self._omegas), self._omegas, list(self.leaf_ids))

    def _columns(self, X: NDArray[np.float64], M: BoolArray | None) -> list[Any]:
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        cols: list[Any] = [X[:, j] for j in range(X.shape[1])]
        if self.memory_symbols:
            if M is None:
                M = np.zeros((X.shape[0], len(self.memory_symbols)), dtype=bool)
            cols += [M[:, k] for k in range(M.shape[1])]
        return cols

    def atom_masks(self, X: NDArray[np.float64], M: BoolArray | None = None) -> dict[sp.Symbol, BoolArray]:
        cols = self._columns(X, M)
        n = len(cols[0])
        return {a: np.broadcast_to(np.asarray(f(*cols), dtype=bool), (n,)) for a, f in self._atoms.items()}

    def omega_masks(self, X: NDArray[np.float64], M: BoolArray | None = None) -> BoolArray:
        """Boolean matrix (N, number of partition leaves): membership in each Ω_i."""
        atoms = self.atom_masks(X, M)
        n = np.atleast_2d(X).shape[0]
        return np.stack(self._evaluate_omegas(atoms, n), axis=1)

    def active(self, X: NDArray[np.float64], M: BoolArray | None = None) -> NDArray[np.int64]:
        """Pre-order id of the active leaf per state (the Ω's partition the state space)."""
        masks = self.omega_masks(X, M)
        ids: NDArray[np.int64] = self.leaf_ids[np.argmax(masks, axis=1)]
        return ids

    def step(self, X: NDArray[np.float64], M: BoolArray) -> tuple[BoolArray, NDArray[np.int64]]:
        """One BT tick: update the memory bits, then the active leaf per state (one fused pass)."""
        if self.plan is not None:
            if self._tick_kernel is None:
                from btlang.kernels import TickKernel
                self._tick_kernel = TickKernel(self.plan)
            return self._tick_kernel(X, M)
        cols = self._columns(X, M)
        n = len(cols[0])
        values = [np.broadcast_to(np.asarray(v, dtype=bool), (n,)) for v in self._fused(*cols)] \
            if self._fused is not None else []
        M = M.copy()
        masks: dict[Any, BoolArray] = {}
        regions = len(self._switching)
        for k, (bit, _initial, _inner, _outer) in enumerate(self._switching):
            inner, outer = values[2 * k], values[2 * k + 1]
            M[:, bit] = np.where(inner, True, np.where(outer, M[:, bit], False))
        for a, k in self._switch_atoms.items():
            bit = self._switching[k][0]
            masks[a] = np.where(M[:, bit], values[2 * k + 1], values[2 * k])
        for j, a in enumerate(self._plain_atoms):
            masks[a] = values[2 * regions + j]
        omega = np.stack(self._evaluate_omegas(masks, n), axis=1)
        active: NDArray[np.int64] = self.leaf_ids[np.argmax(omega, axis=1)]
        return M, active

    def initial_memory(self, X: NDArray[np.float64]) -> BoolArray:
        """Memory bits at t = 0 (True: outer region in force), per each region's `initial`."""
        X = np.atleast_2d(X)
        M = np.zeros((X.shape[0], len(self.memory_symbols)), dtype=bool)
        cols = self._columns(X, M)
        for k, initial, _inner, outer in self._switching:
            if initial == "outer":
                M[:, k] = True
            elif initial == "auto":
                M[:, k] = np.broadcast_to(np.asarray(outer(*cols), dtype=bool), (X.shape[0],))
        return M

    def update_memory(self, X: NDArray[np.float64], M: BoolArray) -> BoolArray:
        """Latch to outer where x ∈ inner, drop to inner where x ∉ outer (docs/semantics.md, switching regions)."""
        M = M.copy()
        cols = self._columns(X, M)
        n = M.shape[0]
        for k, _initial, inner, outer in self._switching:
            in_inner = np.broadcast_to(np.asarray(inner(*cols), dtype=bool), (n,))
            in_outer = np.broadcast_to(np.asarray(outer(*cols), dtype=bool), (n,))
            M[:, k] = np.where(in_inner, True, np.where(in_outer, M[:, k], False))
        return M
