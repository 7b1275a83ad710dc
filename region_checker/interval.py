"""Vectorized interval arithmetic with outward rounding.

An interval array is a pair ``(lo, hi)`` of float64 arrays; element k encloses one quantity on
box k. Every operation rounds outward: the result encloses the exact real result for every point
of the operands. IEEE-754 +, −, ×, ÷ and sqrt are correctly rounded, so one ulp outward
(``np.nextafter``) is enough for them. The libm transcendental functions are not correctly
rounded; they are widened by :data:`TRANSCENDENTAL_ULPS` ulps, far more than their documented
errors (≤ 1–2 ulp for glibc's sin, cos, exp, log, atan, tan).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Interval = tuple[Array, Array]

TRANSCENDENTAL_ULPS = 4
INF = np.inf
PI_LO = np.nextafter(math.pi, -INF)
PI_HI = np.nextafter(math.pi, INF)
TWO_PI_LO = np.nextafter(2 * math.pi, -INF)
TWO_PI_HI = np.nextafter(2 * math.pi, INF)


def down(x: Array) -> Array:
    return np.nextafter(x, -INF)


def up(x: Array) -> Array:
    return np.nextafter(x, INF)


def widen(lo: Array, hi: Array, ulps: int = TRANSCENDENTAL_ULPS) -> Interval:
    """Widen by ``ulps`` units in the last place (and at least the smallest subnormal)."""
    tiny = np.float64(5e-324)
    # Infinite bounds stay as they are (np.spacing(inf) is NaN, which would lose the bound).
    with np.errstate(invalid="ignore"):
        finite_lo, finite_hi = np.isfinite(lo), np.isfinite(hi)
        if finite_lo.all() and finite_hi.all():  # the usual case: the same widths, no masking
            return clean(lo - (ulps * np.abs(np.spacing(lo)) + tiny), hi + (ulps * np.abs(np.spacing(hi)) + tiny))
        lo = lo - np.where(finite_lo, ulps * np.abs(np.spacing(lo)) + tiny, 0.0)
        hi = hi + np.where(finite_hi, ulps * np.abs(np.spacing(hi)) + tiny, 0.0)
    return clean(lo, hi)


FLOAT_MAX = float(np.finfo(np.float64).max)


def clean(lo: Array, hi: Array) -> Interval:
    """Keep every bound sound when floats run out.

    NaN bounds (0·∞, ∞−∞) mean nothing is known: widen them to the whole line. A lower bound that
    overflowed to +∞ (x² on [1e200, 1e201]) only says the value exceeds the largest float, so it
    becomes that float; likewise an upper bound of −∞. An infinite bound never decides a
    comparison in the direction it has lost.
    """
    lo, hi = np.minimum(lo, FLOAT_MAX), np.maximum(hi, -FLOAT_MAX)   # both keep a NaN a NaN
    nan_lo, nan_hi = np.isnan(lo), np.isnan(hi)
    if nan_lo.any() or nan_hi.any():  # rare: mended where needed
        lo, hi = np.where(nan_lo, -INF, lo), np.where(nan_hi, INF, hi)
    return lo, hi


def const(lo: float, hi: float, n: int) -> Interval:
    return np.full(n, lo, dtype=np.float64), np.full(n, hi, dtype=np.float64)


def add(a: Interval, b: Interval) -> Interval:
    lo, hi = clean(down(a[0] + b[0]), up(a[1] + b[1]))
    # A sum of nonnegatives is nonnegative: rounding 0 + 0 down must not make it −5e-324 (a
    # square root of a sum of squares would then be undefined).
    return np.where((a[0] >= 0) & (b[0] >= 0), np.maximum(lo, 0.0), lo), hi


def sub(a: Interval, b: Interval) -> Interval:
    return clean(down(a[0] - b[1]), up(a[1] - b[0]))


def neg(a: Interval) -> Interval:
    return -a[1], -a[0]


def mul(a: Interval, b: Interval) -> Interval:
    with np.errstate(invalid="ignore", over="ignore"):
        p0, p1, p2, p3 = a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]
    lo, hi = np.minimum(np.minimum(p0, p1), np.minimum(p2, p3)), np.maximum(np.maximum(p0, p1), np.maximum(p2, p3))
    if not (np.isnan(lo).any() or np.isnan(hi).any()):
        # No product is NaN (np.minimum and np.maximum pass a NaN on), so no factor bound is: the
        # general case below would give exactly these bounds, without its NaN bookkeeping.
        return clean(down(lo), up(hi))
    return _mul_with_nans(a, b)


def _mul_with_nans(a: Interval, b: Interval) -> Interval:
    with np.errstate(invalid="ignore", over="ignore"):
        products = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
    # 0·∞ is NaN in IEEE but 0 for intervals (a real times 0 is 0). A NaN bound of a factor is
    # not that: it knows nothing, and so does the product.
    unknown = np.isnan(a[0]) | np.isnan(a[1]) | np.isnan(b[0]) | np.isnan(b[1])
    products = np.where(np.isnan(products), 0.0, products)
    lo, hi = down(products.min(axis=0)), up(products.max(axis=0))
    return clean(np.where(unknown, -INF, lo), np.where(unknown, INF, hi))


def reciprocal(a: Interval) -> Interval:
    lo, hi = a
    contains_zero = (lo <= 0) & (hi >= 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rlo, rhi = down(1.0 / hi), up(1.0 / lo)
    rlo = np.where(contains_zero, -INF, rlo)
    rhi = np.where(contains_zero, INF, rhi)
    return clean(rlo, rhi)


def div(a: Interval, b: Interval) -> Interval:
    return mul(a, reciprocal(b))


def ipow(a: Interval, n: int) -> Interval:
    """Integer power: exact monotonicity pieces, one rounding per multiplication."""
    if n == 0:
        ones = np.ones_like(a[0])
        return ones, ones
    if n < 0:
        return reciprocal(ipow(a, -n))
    lo, hi = a
    with np.errstate(over="ignore"):
        plo, phi = np.power(lo, n), np.power(hi, n)
    # np.power for integer exponents multiplies repeatedly: allow one ulp per multiplication.
    ulps = max(1, int(math.ceil(math.log2(n))) * 2)
    if n % 2 == 1:
        return widen(plo, phi, ulps)
    alo = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(plo, phi))
    ahi = np.maximum(plo, phi)
    wlo, whi = widen(alo, ahi, ulps)
    return np.maximum(wlo, 0.0), whi


def sqrt(a: Interval) -> Interval:
    lo = np.maximum(a[0], 0.0)
    hi = np.where(a[1] < 0, np.nan, a[1])
    out_lo, out_hi = down(np.sqrt(lo)), up(np.sqrt(hi))
    return np.maximum(out_lo, 0.0), out_hi


def exp(a: Interval) -> Interval:
    with np.errstate(over="ignore"):
        lo, hi = widen(np.exp(a[0]), np.exp(a[1]))
    return np.maximum(lo, 0.0), hi


def log(a: Interval) -> Interval:
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(a[0] <= 0, -INF, np.log(np.maximum(a[0], 5e-324)))
        hi = np.where(a[1] <= 0, np.nan, np.log(np.maximum(a[1], 5e-324)))
    lo, hi = widen(lo, hi)
    return clean(lo, hi)


def atan(a: Interval) -> Interval:
    lo, hi = widen(np.arctan(a[0]), np.arctan(a[1]))
    return np.maximum(lo, -PI_HI / 2), np.minimum(hi, PI_HI / 2)


def _contains_point(lo: Array, hi: Array, offset: float, period: float) -> NDArray[np.bool_]:
    """Does [lo, hi] contain offset + k·period for some integer k? Errs towards yes.

    The quotient (lo − offset)/period carries rounding errors that grow with it (the subtraction,
    the division, and offset and period being floats near multiples of π), so the first candidate
    k is taken low by a margin that grows with |q| too; a smaller k only makes the answer yes more
    often. Beyond 2⁴⁰ the floats are too coarse to place a multiple of π: always yes."""
    q = (lo - offset) / period
    k = np.ceil(q - 1e-9 - 8 * np.finfo(float).eps * np.abs(q))
    point = offset + k * period
    slack = 1e-9 * (1.0 + np.abs(point))
    coarse = ~(np.maximum(np.abs(lo), np.abs(hi)) < 2.0 ** 40)
    return (point <= hi + slack) | coarse


def _periodic(a: Interval, fn: Callable[[Array], Array], peak: float, trough: float) -> Interval:
    """Enclosure of sin or cos: the endpoint values, widened, plus ±1 where the interval holds a
    peak (peak + 2kπ) or a trough (trough + 2kπ); the whole [-1, 1] once it spans a period."""
    lo, hi = a
    full = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo >= TWO_PI_LO)
    with np.errstate(invalid="ignore"):
        flo, fhi = fn(lo), fn(hi)
    rlo, rhi = widen(np.minimum(flo, fhi), np.maximum(flo, fhi))
    has_max = _contains_point(lo, hi, peak, 2 * math.pi)
    has_min = _contains_point(lo, hi, trough, 2 * math.pi)
    rhi = np.where(has_max | full, 1.0, np.minimum(rhi, 1.0))
    rlo = np.where(has_min | full, -1.0, np.maximum(rlo, -1.0))
    return rlo, rhi


def cos(a: Interval) -> Interval:
    return _periodic(a, np.cos, 0.0, math.pi)


def sin(a: Interval) -> Interval:
    return _periodic(a, np.sin, math.pi / 2, -math.pi / 2)


def tan(a: Interval) -> Interval:
    lo, hi = a
    pole = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo >= PI_LO) | _contains_point(lo, hi, math.pi / 2, math.pi)
    with np.errstate(invalid="ignore"):
        rlo, rhi = widen(np.tan(lo), np.tan(hi))
    pole |= ~(rlo <= rhi)   # tan rises between poles: a fall from lo to hi means one lies between
    return np.where(pole, -INF, rlo), np.where(pole, INF, rhi)


def wrap(a: Interval) -> Interval:
    """atan2(sin u, cos u): u − 2πk when one window ((2k−1)π, (2k+1)π) holds the whole interval."""
    lo, hi = a
    finite = np.isfinite(lo) & np.isfinite(hi)
    k = np.where(finite, np.round((np.where(finite, lo, 0) + np.where(finite, hi, 0)) / 2 / (2 * math.pi)), 0.0)
    shift = mul((k, k), const(TWO_PI_LO, TWO_PI_HI, len(k)))
    slo, shi = sub(a, shift)
    inside = finite & (slo > -PI_LO) & (shi < PI_LO)
    return np.where(inside, slo, -PI_HI), np.where(inside, shi, PI_HI)


def abs_wrap(a: Interval) -> Interval:
    """|atan2(sin u, cos u)|: also sharp where u straddles an odd multiple of π (the jump)."""
    lo, hi = a
    wlo, whi = wrap(a)
    inside_lo, inside_hi = iabs((wlo, whi))
    finite = np.isfinite(lo) & np.isfinite(hi)
    k = np.where(finite, np.round(((np.where(finite, lo, 0) + np.where(finite, hi, 0)) / 2 - math.pi) / (2 * math.pi)), 0.0)
    p_lo, p_hi = mul((2 * k + 1, 2 * k + 1), const(PI_LO, PI_HI, len(lo)))  # the odd multiple of π
    reach = np.maximum(up(p_hi - lo), up(hi - p_lo))   # how far u gets from it
    straddles = finite & (lo <= p_hi) & (hi >= p_lo) & (reach < PI_LO) & ~((wlo > -PI_LO) & (whi < PI_LO))
    jump_lo = np.maximum(down(PI_LO - reach), 0.0)
    return np.where(straddles, jump_lo, inside_lo), np.where(straddles, PI_HI, inside_hi)


def atan2(y: Interval, x: Interval) -> Interval:
    """Extremes over a box are at its corners unless it meets the origin or the cut x ≤ 0, y = 0."""
    ylo, yhi = y
    xlo, xhi = x
    cut = (xlo <= 0) & (ylo <= 0) & (yhi >= 0)
    corners = np.stack([np.arctan2(ylo, xlo), np.arctan2(ylo, xhi), np.arctan2(yhi, xlo), np.arctan2(yhi, xhi)])
    rlo, rhi = widen(corners.min(axis=0), corners.max(axis=0))
    finite = np.isfinite(ylo) & np.isfinite(yhi) & np.isfinite(xlo) & np.isfinite(xhi)
    bad = cut | ~finite
    return np.where(bad, -PI_HI, np.maximum(rlo, -PI_HI)), np.where(bad, PI_HI, np.minimum(rhi, PI_HI))


def iabs(a: Interval) -> Interval:
    lo, hi = a
    alo = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    return alo, np.maximum(np.abs(lo), np.abs(hi))


def sign(a: Interval) -> Interval:
    lo, hi = a
    slo = np.where(lo > 0, 1.0, np.where(lo == 0, 0.0, -1.0))
    shi = np.where(hi < 0, -1.0, np.where(hi == 0, 0.0, 1.0))
    return slo, shi


def imin(*args: Interval) -> Interval:
    return np.minimum.reduce([a[0] for a in args]), np.minimum.reduce([a[1] for a in args])


def imax(*args: Interval) -> Interval:
    return np.maximum.reduce([a[0] for a in args]), np.maximum.reduce([a[1] for a in args])


def hull(a: Interval, b: Interval) -> Interval:
    return np.minimum(a[0], b[0]), np.maximum(a[1], b[1])
