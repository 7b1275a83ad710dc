"""Tighter bounds for non-smooth expressions: branch variants plus the mean-value form.

At every point a Min/Max/Abs/sign/Piecewise/wrap node equals one of its branches, so an upper
bound that holds for every branch still possible on a box holds for the expression. Each
branch variant is smooth on the box, and for smooth g the mean-value form
g(B) ⊆ g(c) + Σ_i ∂_i g(B)·(B_i − c_i) is far tighter than plain interval evaluation on small
boxes (its overestimation shrinks quadratically with the box width).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from region_checker import interval as iv
from region_checker.evaluate import IntervalEvaluator, UnsupportedExpression, is_wrap

MAX_VARIANTS = 16


def kinks(e: Any) -> list[Any]:
    """The nodes of ``e`` that may be non-smooth (outermost last, so inner choices are made first):
    kinks, jumps, and every atan2 (the angle wrap among them), whose branch cut is a jump."""
    found: list[Any] = []
    for node in sp.postorder_traversal(e):
        if isinstance(node, sp.Min | sp.Max | sp.Abs | sp.sign | sp.Piecewise | sp.atan2):
            if node not in found:
                found.append(node)
    return found


def branch_options(node: Any, ev: IntervalEvaluator, k: int) -> list[Any] | None:
    """Branches of ``node`` still possible on box k (None: unsupported)."""
    if isinstance(node, sp.Min | sp.Max):
        vals = [ev.value(a) for a in node.args]
        out = []
        for i, a in enumerate(node.args):
            lo_i, hi_i = vals[i][0][k], vals[i][1][k]
            others = [v for j, v in enumerate(vals) if j != i]
            if isinstance(node, sp.Min):
                impossible = any(lo_i > v[1][k] for v in others)  # a is never the smallest
            else:
                impossible = any(hi_i < v[0][k] for v in others)
            if not impossible:
                out.append(a)
        return out
    if isinstance(node, sp.Abs):
        lo, hi = ev.value(node.args[0])
        a = node.args[0]
        return [a] if lo[k] >= 0 else [-a] if hi[k] <= 0 else [a, -a]
    if isinstance(node, sp.sign):
        lo, hi = ev.value(node.args[0])
        return ([sp.Integer(1)] if lo[k] > 0 else [sp.Integer(-1)] if hi[k] < 0
                else [sp.Integer(1), sp.Integer(-1), sp.Integer(0)])
    if isinstance(node, sp.Piecewise):
        out = []
        earlier_true = False
        for value, cond in node.args:
            t, f = ev.truth(cond)
            if earlier_true:
                break
            if not f[k]:
                out.append(value)
            earlier_true = bool(t[k])
        return out
    if is_wrap(node):
        u = node.args[0].args[0]
        lo, hi = ev.value(u)
        wlo, whi = iv.wrap((lo[k:k + 1], hi[k:k + 1]))
        if not (wlo[0] > -np.pi + 1e-12 and whi[0] < np.pi - 1e-12):
            return None
        shift = round((lo[k] + hi[k]) / 2 / (2 * np.pi))
        return [u - 2 * shift * sp.pi]
    if isinstance(node, sp.atan2):
        # Any other atan2 (wrap(u − π) is atan2(−sin u, −cos u)) jumps on its cut {x ≤ 0, y = 0}:
        # smooth, and kept as it is, only on a box that stays off the cut.
        ylo, yhi = ev.value(node.args[0])
        xlo, _ = ev.value(node.args[1])
        off_cut = xlo[k] > 0 or ylo[k] > 0 or yhi[k] < 0
        return [node] if off_cut else None
    return None


def variants_per_box(e: Any, symbols: tuple[sp.Symbol, ...], lo: NDArray[np.float64], hi: NDArray[np.float64]
                     ) -> list[tuple[Any, ...] | None]:
    """For each box, the smooth expressions e may equal there (None: too many or unsupported)."""
    nodes = kinks(e)
    if not nodes:
        return [(e,)] * len(lo)
    ev = IntervalEvaluator({s: (lo[:, j].copy(), hi[:, j].copy()) for j, s in enumerate(symbols)}, len(lo))
    cache: dict[tuple[Any, ...], tuple[Any, ...] | None] = {}
    out: list[tuple[Any, ...] | None] = []
    for k in range(len(lo)):
        options: list[tuple[Any, ...]] | None = []
        for node in nodes:
            opts = branch_options(node, ev, k)
            if not opts:
                options = None
                break
            assert options is not None
            options.append(tuple(opts))
        if options is None:
            out.append(None)
            continue
        signature = tuple(options)
        if signature not in cache:
            count = int(np.prod([len(o) for o in options]))
            if count > MAX_VARIANTS:
                cache[signature] = None
            else:
                results = []
                for choice in itertools.product(*options):
                    mapping = dict(zip(nodes, choice))
                    expr = e
                    for _ in range(len(nodes) + 1):  # nested kinks resolve outside-in
                        new = expr.xreplace(mapping)
                        if new == expr:
                            break
                        expr = new
                    results.append(expr)
                cache[signature] = tuple(dict.fromkeys(results))
        out.append(cache[signature])
    return out


_GRADIENTS: dict[tuple[Any, tuple[sp.Symbol, ...]], list[Any]] = {}


def gradient(e: Any, symbols: tuple[sp.Symbol, ...]) -> list[Any]:
    key = (e, symbols)
    if key not in _GRADIENTS:
        _GRADIENTS[key] = [sp.diff(e, s) for s in symbols]
    return _GRADIENTS[key]


def mean_value_upper(e: Any, symbols: tuple[sp.Symbol, ...], lo: NDArray[np.float64],
                     hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Upper bound of a smooth ``e`` on each box by the mean-value form (outward rounded)."""
    c = (lo + hi) / 2
    centre = IntervalEvaluator({s: (c[:, j].copy(), c[:, j].copy()) for j, s in enumerate(symbols)}, len(lo))
    box = IntervalEvaluator({s: (lo[:, j].copy(), hi[:, j].copy()) for j, s in enumerate(symbols)}, len(lo))
    total = centre.value(e)
    for j, s in enumerate(symbols):
        d = box.value(gradient(e, symbols)[j])
        offset = (iv.down(lo[:, j] - c[:, j]), iv.up(hi[:, j] - c[:, j]))
        total = iv.add(total, iv.mul(d, offset))
    upper: NDArray[np.float64] = total[1]
    return upper


def prove_nonpositive(e: Any, symbols: tuple[sp.Symbol, ...], lo: NDArray[np.float64],
                      hi: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Boxes on which e ≤ 0 is proved (every possible branch, mean-value form)."""
    done = np.zeros(len(lo), dtype=bool)
    per_box = variants_per_box(e, symbols, lo, hi)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for k, variants in enumerate(per_box):
        if variants is not None:
            groups.setdefault(variants, []).append(k)
    for variants, rows in groups.items():
        idx = np.array(rows)
        ok = np.ones(len(idx), dtype=bool)
        for v in variants:
            try:
                ok &= mean_value_upper(v, symbols, lo[idx], hi[idx]) <= 0
            except UnsupportedExpression:
                ok[:] = False
            if not ok.any():
                break
        done[idx] = ok
    return done
