"""CPython's ``math.hypot`` for two numbers, compiled with numba, equal to it bit for bit.

Numba's own ``math.hypot`` calls the C library's ``hypot``, which may differ from CPython's in
the last bit; a compiled kernel that replaced a Python loop using ``math.hypot`` would then
change trajectories. CPython (3.10 and later) computes the norm with ``vector_norm`` in
``Modules/mathmodule.c``: lossless scaling by a power of two, exact squares, compensated
summation and one differential correction of the square root (correctly rounded in nearly all
cases). This is that algorithm for n = 2, with the exact product done by Veltkamp-Dekker
splitting (the same bits as CPython's ``fma``; the scaled inputs lie in [0.5, 1), far from
overflow). A test compares it with ``math.hypot`` on millions of inputs.

Below 2**-1023 (deep subnormals, which no distance in an arena of metres comes near) CPython
versions differ among themselves: 3.10 and 3.11 divide by the maximum there, later versions
rescale by ``DBL_MIN`` first; this follows the later ones.
"""

from __future__ import annotations

import math

from herd_marl._jit import njit

__all__ = ["hypot"]

_SPLIT = 134217729.0  # 2**27 + 1: Veltkamp's constant for doubles
_DBL_MIN = 2.2250738585072014e-308  # smallest normal double


@njit(inline="always")
def _exact_square(x: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """(hi, lo) with hi = fl(x * x) and hi + lo = x * x exactly (Dekker's product)."""
    p = x * x
    c = _SPLIT * x
    xh = c - (c - x)
    xl = x - xh
    return p, ((xh * xh - p) + xh * xl + xl * xh) + xl * xl


@njit(inline="always")
def _scaled_norm(x: float, y: float, top: float) -> float:  # pragma: no cover - compiled
    """``vector_norm`` of (x, y) >= 0 with max ``top`` > 0 (frexp exponent >= -1023)."""
    _, exponent = math.frexp(top)
    scale = math.ldexp(1.0, -exponent)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for v in (x, y):
        hi, lo = _exact_square(v * scale)
        total = csum + hi  # compensated sum (|csum| >= |hi| here)
        frac2 += (csum - total) + hi
        csum = total
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _exact_square(h)
    hi = -hi
    lo = -lo
    total = csum + hi
    frac2 += (csum - total) + hi
    csum = total
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)  # differential correction
    return h / scale


@njit
def hypot(x: float, y: float) -> float:  # pragma: no cover - compiled; pinned by a test
    """``math.hypot(x, y)`` as CPython computes it, callable from compiled code."""
    x = abs(x)
    y = abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    top = max(x, y)
    if top == 0.0:
        return 0.0
    if math.frexp(top)[1] < -1023:  # tiny subnormals: make them normal first, as CPython does
        return _DBL_MIN * _scaled_norm(x / _DBL_MIN, y / _DBL_MIN, top / _DBL_MIN)
    return _scaled_norm(x, y, top)
