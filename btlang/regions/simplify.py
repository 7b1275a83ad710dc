"""Boolean minimisation of an abstract region from its truth table, with don't-cares.

Exponential in the number of atoms, so bounded: past :data:`MAX_SIMPLIFY_ATOMS` a region is kept
as derived (correct, just not minimal), and only constancy is decided up to
:data:`MAX_CONSTANT_ATOMS`; a large tree never hangs the compiler.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp
from sympy.logic.boolalg import POSform, SOPform

from btlang.regions.formula import evaluate_formula

MAX_SIMPLIFY_ATOMS = 6
MAX_CONSTANT_ATOMS = 12


def atom_name(symbol: sp.Symbol) -> str:
    """A symbol's name, the order atoms are listed in (``str`` gives the same, through sympy's printer)."""
    return str(symbol.name)


def simplify_region(expr: Any, dontcare: Any) -> tuple[Any, bool]:
    """Minimal form of an abstract region (fewer literals of CNF/DNF), if small enough.

    The truth table is computed with numpy; a region that is constant on every row that can
    occur (Ω = ∅, say) is found for up to MAX_CONSTANT_ATOMS atoms, and minimised forms are
    computed for up to MAX_SIMPLIFY_ATOMS.
    """
    atoms = sorted(expr.atoms(sp.Symbol), key=atom_name)
    if not atoms:
        return expr, True
    if len(atoms) > MAX_CONSTANT_ATOMS:
        return expr, False
    rows, columns = truth_table_columns(atoms)
    return minimal_form(atoms, evaluate_formula(expr, columns, {}, len(rows)), columns, dontcare, expr)


def truth_table_columns(atoms: list[Any]) -> tuple[Any, dict[Any, Any]]:
    rows = np.arange(2 ** len(atoms))
    return rows, {a: ((rows >> (len(atoms) - 1 - k)) & 1).astype(bool) for k, a in enumerate(atoms)}


def minimal_form(atoms: list[Any], value: Any, columns: dict[Any, Any], dontcare: Any, derived: Any) -> tuple[Any, bool]:
    """The minimal form of the region whose truth table over ``atoms`` is ``value``; ``derived``
    (with False) when there are too many atoms to minimise and the region is not constant."""
    rows = np.arange(len(value))
    relevant = [t for t in _terms(dontcare) if t.atoms(sp.Symbol) <= set(atoms)]
    impossible = evaluate_formula(sp.Or(*relevant), columns, {}, len(rows)) if relevant else np.zeros(len(rows), bool)
    care = ~impossible
    if not value[care].any():
        return sp.false, True
    if value[care].all():
        return sp.true, True
    if len(atoms) > MAX_SIMPLIFY_ATOMS:
        return derived, False
    minterms = [int(r) for r in rows[value & care]]
    dontcares = [int(r) for r in rows[impossible]]
    candidates = [SOPform(atoms, minterms, dontcares), POSform(atoms, minterms, dontcares)]
    best = min(candidates, key=lambda e: (_literal_count(e), sp.count_ops(e), sp.default_sort_key(e)))
    return best, True


def _terms(expr: Any) -> list[Any]:
    return list(expr.args) if isinstance(expr, sp.Or) else ([] if expr is sp.false else [expr])


def _literal_count(expr: Any) -> int:
    if isinstance(expr, sp.Symbol):
        return 1
    if isinstance(expr, sp.Not):
        return 1
    return sum(_literal_count(a) for a in expr.args) if isinstance(expr, sp.And | sp.Or) else 0


