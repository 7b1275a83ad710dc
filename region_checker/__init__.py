"""region_checker: sound claims about regions and vector fields over box domains.

Standalone (no btlang import). Claims take sympy predicates/expressions and a :class:`Domain`,
and return a :class:`Result` with a :class:`Verdict` and its evidence:

* sets: :func:`subset`, :func:`equal`, :func:`is_empty`, :func:`nonempty`, :func:`disjoint`,
  :func:`covers`;
* vector fields: :func:`invariant` (barrier condition, certified exits),
  :func:`lyapunov_decrease`, :func:`exp_stable`.

Methods, cheapest sound first: symbolic simplification, sampling (Sobol + random) whose
candidates are re-verified exactly or with mpmath at 50 digits, and vectorized interval
branch-and-bound with outward rounding (``region_checker.interval``).
"""

from region_checker.claims import covers, disjoint, equal, is_empty, nonempty, subset
from region_checker.domain import Domain
from region_checker.invariance import invariant
from region_checker.search import find_point
from region_checker.stability import exp_stable, lyapunov_decrease
from region_checker.vector_field import lie_derivative
from region_checker.verdict import Assumption, Result, Verdict, confidence_bound, discharge, inherit

__all__ = [
    "Assumption", "Domain", "Result", "Verdict", "confidence_bound", "covers", "discharge", "disjoint", "equal", "exp_stable",
    "find_point", "inherit", "invariant", "is_empty", "lie_derivative", "lyapunov_decrease", "nonempty", "subset",
]
