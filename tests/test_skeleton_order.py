"""The boolean skeleton knows the order of constants: letters comparing one function with
different constants are not independent (region_checker.propositional), and sup_abs's bisection
keeps a sound bound while it tightens it (region_checker.sampled_data).

Truth here comes from exact one-dimensional reasoning: for a non-constant linear g over the whole
plane, a set of relations g ⋈ c_i has a point exactly when the half-lines {t ⋈ c_i} share one,
which exact rational comparisons decide."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp

from region_checker.propositional import _without_abs, propositionally_unsatisfiable
from region_checker.sampled_data import sup_abs

x, y, v = sp.symbols("x y v", real=True)
R = sp.Rational
OPS = (">=", ">", "<=", "<")


def _feasible_1d(relations: list[tuple[str, sp.Rational]]) -> bool:
    """Whether some real t satisfies every t ⋈ c (exact)."""
    lo, lo_strict, hi, hi_strict = None, False, None, False
    for op, c in relations:
        if op in (">=", ">"):
            if lo is None or c > lo or (c == lo and op == ">"):
                lo, lo_strict = c, op == ">"
        elif hi is None or c < hi or (c == hi and op == "<"):
            hi, hi_strict = c, op == "<"
    if lo is None or hi is None:
        return True
    return lo < hi or (lo == hi and not lo_strict and not hi_strict)


@pytest.mark.parametrize("seed", range(6))
def test_relations_on_one_linear_function_are_decided_exactly(seed: int) -> None:
    rng = np.random.default_rng(seed)
    decided_empty = 0
    for _ in range(40):
        a, b = (R(int(k), int(rng.integers(1, 9))) for k in rng.integers(-9, 10, 2))
        if a == 0 and b == 0:
            a = R(1)
        g = a * x + b * y
        rels, exact = [], []
        for _ in range(int(rng.integers(2, 5))):
            op, c = OPS[int(rng.integers(4))], R(int(rng.integers(-4, 5)), int(rng.integers(1, 4)))
            scale = R(int(rng.choice([-3, -1, 2, 5])), int(rng.integers(1, 4)))  # the same g, scaled
            offset = R(int(rng.integers(-3, 4)))
            # scale·g + offset ⋈ scale·c + offset: the relation g ⋈ c, written another way
            rel = sp.Rel(scale * g + offset, scale * c + offset, op if scale > 0 else {">=": "<=", ">": "<", "<=": ">=", "<": ">"}[op])
            rels.append(rel)
            exact.append((op, c))
        p = sp.And(*rels)
        if p in (sp.true, sp.false):
            continue
        empty = propositionally_unsatisfiable(p)
        assert empty == (not _feasible_1d(exact)), (p, exact)
        decided_empty += empty
    assert decided_empty > 0


def test_strictness_decides_touching_constants() -> None:
    g = x + 2 * v
    assert not propositionally_unsatisfiable(sp.And(g >= 3, g <= 3))       # t = 3
    assert propositionally_unsatisfiable(sp.And(2 * g > 6, g <= 3))
    assert propositionally_unsatisfiable(sp.And(g >= 3, 2 * g < 6))
    assert not propositionally_unsatisfiable(sp.And(2 * x + 4 * v >= 3, g <= R(3, 2)))
    assert propositionally_unsatisfiable(sp.And(-3 * g + 1 >= -2, g > 1))  # a negative scale flips


def test_floats_are_their_binary_values_and_disguised_constants_are_certified() -> None:
    # 0.1 as a double is a little above 1/10.
    assert propositionally_unsatisfiable(sp.And(x >= 0.1, x <= R(1, 10)))
    assert not propositionally_unsatisfiable(sp.And(x >= R(1, 10), x <= 0.1))
    z = sp.cos(sp.pi / 7) - sp.cos(2 * sp.pi / 7) + sp.cos(3 * sp.pi / 7)  # exactly 1/2
    assert not propositionally_unsatisfiable(sp.And(x >= z, x <= R(1, 2)))
    assert propositionally_unsatisfiable(sp.And(x > z, x <= R(1, 2)))


def test_a_band_and_a_margin_on_a_slanted_function() -> None:
    """The shape the sampled-loop rule meets: B₀ ∩ {h ≤ δ} ∩ core, h = X − (x + c·v), the core a
    margin inside, written with |·|; c irrational."""
    c = 300 - 100 * sp.sqrt(7)
    h = 200 - (x + c * v)
    assert propositionally_unsatisfiable(sp.And(h <= R(404, 100), sp.Abs(x + c * v) <= 194, y > 0))
    assert not propositionally_unsatisfiable(sp.And(h <= 6, sp.Abs(x + c * v) <= 194))    # meet at 194
    assert propositionally_unsatisfiable(sp.And(h < 6, sp.Abs(x + c * v) <= 194))


def test_an_absolute_value_becomes_the_relations_it_is_equivalent_to() -> None:
    rng = np.random.default_rng(3)
    cases = [sp.Abs(v) <= 3 - x**2, sp.Abs(v) > 1 - x, -2 * sp.Abs(v - x) + y >= 1, 3 * sp.Abs(x + v) < y,
             sp.Abs(x) + y >= 2]
    for rel in cases:
        rewritten = _without_abs(rel)
        assert rewritten != rel
        f, g = sp.lambdify((x, y, v), rel), sp.lambdify((x, y, v), rewritten)
        for point in rng.uniform(-3, 3, (400, 3)):
            assert bool(f(*point)) == bool(g(*point)), (rel, point)
    assert propositionally_unsatisfiable(sp.And(sp.Abs(x) >= 2, x <= 1, x >= -1))
    assert not propositionally_unsatisfiable(sp.And(sp.Abs(x) >= 2, x <= 3, x >= -1))


def test_roots_count_as_total_only_of_a_base_positive_everywhere() -> None:
    r = sp.sqrt(x**2 + 1)
    assert propositionally_unsatisfiable(sp.And(r - x >= 5, r - x <= 4))
    # sqrt(x) is undefined below 0: the skeleton is not used, whatever the letters say.
    assert not propositionally_unsatisfiable(sp.And(sp.sqrt(x) + y >= 5, sp.sqrt(x) + y <= 4))
    assert not propositionally_unsatisfiable(sp.And(1 / x + y >= 5, 1 / x + y <= 4))


def test_the_bisected_sup_bound_is_sound_and_tighter_than_the_grid() -> None:
    """|g| for a function with cancelling terms near the origin, as in d²/dt² of a limit that
    depends on the distance: the bound is at least the sampled maximum and far below the naive one."""
    g = v**2 * (1 / sp.sqrt(x**2 + y**2 + 1) - (x**2 + y**2) / (x**2 + y**2 + 1) ** R(3, 2))  # = v²/(r²+1)^{3/2}
    lo, hi = np.array([-230.0, -230.0, -0.7]), np.array([230.0, 230.0, 0.7])
    bound = sup_abs(g, [x, y, v], lo, hi)
    f = sp.lambdify((x, y, v), g)
    rng = np.random.default_rng(0)
    pts = rng.uniform(lo, hi, (200_000, 3))
    pts[:1000, :2] *= 1e-3  # near the origin, where the maximum 0.49 is
    sampled = float(np.max(np.abs(f(*pts.T))))
    assert sampled <= bound < 20 * 0.49
    for corner in itertools.product(*zip(lo, hi)):
        assert abs(float(f(*corner))) <= bound
    # where: the bound is over the part that can hold only, still sound there.
    part = sup_abs(g, [x, y, v], lo, hi, where=x**2 + y**2 >= 100**2)
    assert part < bound and part >= 0.49 / (100**2 + 1) ** 1.5


@pytest.mark.parametrize("g, lo, hi, true_value", [
    (2 * sp.Min(x, 0), -1e308, 1e308, 2.0),                    # |2·Min(−1, 0)| = 2 inside the box
    (3 * sp.Min(x, 1) + 5, -1e308, 1e308, 25.0),               # |3·Min(−10, 1) + 5| = 25
    (3 * sp.Min(x, 1) + 5, -np.inf, np.inf, 25.0),
    (2 * sp.Abs(sp.Min(x, 0)), -9e307, 9e307, 2.0),
])
def test_sup_bounds_of_boxes_wider_than_the_largest_float_stay_sound(g, lo, hi, true_value) -> None:
    assert sup_abs(g, [x], np.array([lo]), np.array([hi])) >= true_value


def test_a_conjunction_past_the_truth_tables_letter_count_is_decided_by_what_it_forces() -> None:
    """More letters than the truth table takes: the conjuncts force letter values, the order of
    constants forces more, and a forced pair that no point takes makes the set empty."""
    many = [x * y > k for k in range(20)]
    g = x + 2 * v
    assert propositionally_unsatisfiable(sp.And(*many, g >= 5, sp.Or(g <= 4, y > 3), y <= 3))
    assert propositionally_unsatisfiable(sp.And(*many, sp.Abs(g) <= 4, g >= 5))
    # Satisfiable: x = 10, y = 3, v = -2.6 (g = 4.8, xy = 30): never called empty.
    assert not propositionally_unsatisfiable(sp.And(*many, g >= R(9, 2), sp.Or(g <= 5, y > 3), y <= 3))
