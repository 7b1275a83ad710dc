"""Interval linear algebra, outward rounded and vectorized over sets (the Lohner form's matrix
products and the enclosed inverse of its re-orthogonalised basis)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from region_checker import interval as iv

Array = NDArray[np.float64]


def point(a: Array) -> iv.Interval:
    return a, a


def imatmul(a: iv.Interval, b: iv.Interval) -> iv.Interval:
    """(N, p, q) × (N, q, r) interval matrices: one outward rounding per product and per sum."""
    alo, ahi = a
    blo, bhi = b
    out: iv.Interval | None = None
    for k in range(alo.shape[-1]):
        term = iv.mul((alo[..., :, k, None], ahi[..., :, k, None]), (blo[..., None, k, :], bhi[..., None, k, :]))
        out = term if out is None else iv.add(out, term)
    assert out is not None
    return out


def imatvec(a: iv.Interval, v: iv.Interval) -> iv.Interval:
    lo, hi = imatmul(a, (v[0][..., None], v[1][..., None]))
    return lo[..., 0], hi[..., 0]


def inverse_enclosure(q: Array) -> iv.Interval:
    """An interval matrix containing q⁻¹ for nearly orthogonal float matrices q (N, n, n).

    With P = qᵀ and Δ = I − P q (enclosed), ‖Δ‖∞ ≤ δ < 1 gives q⁻¹ = (I − Δ)⁻¹ P and
    |q⁻¹ − P| ≤ ‖P‖∞ δ / (1 − δ) entrywise. Sets where δ ≥ 1/2 get an infinite enclosure.
    """
    p = np.swapaxes(q, -1, -2).copy()
    n = q.shape[-1]
    pq = imatmul(point(p), point(q))
    eye = np.broadcast_to(np.eye(n), pq[0].shape)
    dlo, dhi = iv.sub(point(eye), pq)
    # Row sums of n nonnegative floats: n roundings at most, covered by the factor (1 + 1e-12).
    delta = np.maximum(np.abs(dlo), np.abs(dhi)).sum(axis=-1).max(axis=-1) * (1 + 1e-12) + 1e-300
    norm_p = np.abs(p).sum(axis=-1).max(axis=-1) * (1 + 1e-12)
    with np.errstate(divide="ignore"):
        bound = np.where(delta < 0.5, iv.up(iv.up(norm_p * delta) / iv.down(1.0 - delta)), np.inf)
    b = bound[..., None, None]
    return iv.down(p - b), iv.up(p + b)
