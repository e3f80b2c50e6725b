"""Compiled relaxation of a large flock to rest: L-BFGS on the pair potential of eq. 2.

Between sheep, the field of eq. 2 is minus the gradient of the pair potential::

    U = sum_{pairs} phi(|d|),   phi(d) = -K1 / (d + shift) + K2 / d,
    phi'(d) = K1 / (d + shift)^2 - K2 / d^2        (the bracket of eq. 2)

so sheep k's uncapped velocity ``c1_k`` is ``-dU/dp_k`` and a flock at rest (no herder, no
wall) is a stationary point of U. Integrating the capped field (what the small flocks use) is
gradient descent at a step the cap keeps small; minimising U with L-BFGS reaches the same kind
of rest state in hundreds of evaluations of U instead of thousands of field steps.

Everything here is compiled and sequential, with no BLAS: the same input gives the same bits
every call and in every process on a machine, and no BLAS thread pool competes for the cores
(scipy's L-BFGS-B spent 95% of its time in OpenBLAS's threads on a loaded 2-core machine: 3.1 s
instead of 0.15 s for 300 sheep). The one licence taken is ``fastmath={"reassoc"}`` in the pair
sums, which lets LLVM add them in SIMD lanes (2.8x faster at n = 1000); the lane order is fixed
by the compiled code, so it is deterministic, but a CPU with other vector widths may round the
last bits differently (the formation is still at rest to the same tolerance).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from herd_marl._jit import njit

__all__ = ["pair_energy_gradient", "relax_flock"]

FloatArray = NDArray[np.float64]

_C1 = 1e-4
"""Sufficient decrease (Armijo) constant of the line search."""
_C2 = 0.9
"""Curvature constant of the (strong Wolfe) line search: usual for quasi-Newton methods."""
_LINE_TRIES = 60
"""Energy evaluations a line search may take before it settles for its best point."""


@njit(error_model="numpy", fastmath={"reassoc"})
def pair_energy_gradient(
    p: FloatArray, k1: float, k2: float, shift: float, eps: float, grad: FloatArray
) -> float:  # pragma: no cover - compiled
    """U of the flock ``p`` = (x_0..x_{n-1}, y_0..y_{n-1}) (length 2n); writes dU/dp into
    ``grad``. Each pair is visited once (i < j), distances floored at ``eps`` as in eq. 2."""
    n = p.shape[0] // 2
    grad[:] = 0.0
    energy = 0.0
    for i in range(n):
        xi = p[i]
        yi = p[n + i]
        gx = 0.0
        gy = 0.0
        row = 0.0
        for j in range(i + 1, n):
            dx = xi - p[j]
            dy = yi - p[n + j]
            d = max(math.sqrt(dx * dx + dy * dy), eps)
            inv = 1.0 / d
            att = 1.0 / (d + shift)
            row += k2 * inv - k1 * att
            b = (k1 * att * att - k2 * inv * inv) * inv  # phi'(d) / d
            fx = b * dx
            fy = b * dy
            gx += fx
            gy += fy
            grad[j] -= fx
            grad[n + j] -= fy
        grad[i] += gx
        grad[n + i] += gy
        energy += row
    return energy


@njit
def _worst_speed_sq(grad: FloatArray) -> float:  # pragma: no cover - compiled
    """Largest squared per-sheep norm of ``grad`` (x block, then y block)."""
    n = grad.shape[0] // 2
    worst = 0.0
    for i in range(n):
        worst = max(worst, grad[i] * grad[i] + grad[n + i] * grad[n + i])
    return worst


@njit(error_model="numpy")
def relax_flock(
    p: FloatArray,
    k1: float,
    k2: float,
    shift: float,
    eps: float,
    tolerance: float,
    memory: int,
    max_iterations: int,
) -> tuple[FloatArray, int, int]:  # pragma: no cover - compiled
    """Minimise U from ``p`` (x block, then y block) until every sheep's |dU/dp| is below
    ``tolerance`` (m/s: the uncapped field speed), by L-BFGS with ``memory`` pairs and a
    strong Wolfe line search (Nocedal & Wright, Alg. 3.5-3.6; the field is far from convex
    while a spread-out start contracts, so the search must be able to lengthen steps and the
    curvature condition keeps every stored pair usable, s.y > 0).

    Returns the positions, the iterations and the evaluations of U taken; iterations equal to
    ``max_iterations`` mean the tolerance was not reached.
    """
    dim = p.shape[0]
    x = p.copy()
    g = np.empty(dim)
    f = pair_energy_gradient(x, k1, k2, shift, eps, g)
    evaluations = 1
    s_mem = np.zeros((memory, dim))
    y_mem = np.zeros((memory, dim))
    rho = np.zeros(memory)
    alpha = np.zeros(memory)
    stored = 0  # pairs stored so far (the newest is at (stored - 1) % memory)
    q = np.empty(dim)
    x_try = np.empty(dim)
    g_try = np.empty(dim)
    x_lo = np.empty(dim)
    g_lo = np.empty(dim)
    tol_sq = tolerance * tolerance
    iteration = 0
    while iteration < max_iterations and _worst_speed_sq(g) >= tol_sq:
        iteration += 1
        # two-loop recursion: q = H g, the step is -q
        q[:] = g
        count = min(stored, memory)
        for c in range(count):
            slot = (stored - 1 - c) % memory
            alpha[slot] = rho[slot] * np.dot(s_mem[slot], q)
            q -= alpha[slot] * y_mem[slot]
        if count > 0:
            newest = (stored - 1) % memory
            q *= np.dot(s_mem[newest], y_mem[newest]) / np.dot(y_mem[newest], y_mem[newest])
            step = 1.0
        else:  # no curvature known yet: a short steepest-descent trial the search lengthens
            step = 1e-3 / math.sqrt(np.dot(q, q))
        for c in range(count - 1, -1, -1):
            slot = (stored - 1 - c) % memory
            q += (alpha[slot] - rho[slot] * np.dot(y_mem[slot], q)) * s_mem[slot]
        slope0 = -np.dot(g, q)
        if slope0 >= 0.0:  # not a descent direction (rounding): forget the curvature
            stored = 0
            q[:] = g
            step = 1e-3 / math.sqrt(np.dot(q, q))
            slope0 = -np.dot(g, q)
        # strong Wolfe line search along -q: bracket, then zoom (x_lo: best point so far)
        x_lo[:] = x
        g_lo[:] = g
        f_lo = f
        slope_lo = slope0
        a_lo = 0.0
        a_hi = 0.0
        f_hi = 0.0
        bracketed = False
        accepted = False
        a = step
        for _ in range(_LINE_TRIES):
            x_try[:] = x - a * q
            f_try = pair_energy_gradient(x_try, k1, k2, shift, eps, g_try)
            evaluations += 1
            slope = -np.dot(g_try, q)
            if f_try > f + _C1 * a * slope0 or f_try >= f_lo:
                a_hi = a
                f_hi = f_try
                bracketed = True
            elif abs(slope) <= -_C2 * slope0:
                accepted = True
                break
            else:
                if bracketed:
                    if slope * (a_hi - a_lo) >= 0.0:
                        a_hi = a_lo
                        f_hi = f_lo
                elif slope >= 0.0:  # past the minimum: it lies between a_lo and a
                    a_hi = a_lo
                    f_hi = f_lo
                    bracketed = True
                a_lo = a
                f_lo = f_try
                slope_lo = slope
                x_lo[:] = x_try
                g_lo[:] = g_try
                if not bracketed:
                    a = 2.0 * a  # still going down: lengthen the step
                    continue
            # zoom: quadratic interpolation from the a_lo end, kept inside the bracket
            width = a_hi - a_lo
            if abs(width) <= 1e-12 * max(a_lo, a_hi):
                break  # the bracket is down to rounding
            denom = 2.0 * (f_hi - f_lo - slope_lo * width)
            a = a_lo - slope_lo * width * width / denom if denom > 0.0 else a_lo + 0.5 * width
            a = min(max(a, min(a_lo, a_hi) + 0.1 * abs(width)), max(a_lo, a_hi) - 0.1 * abs(width))
        if not accepted:
            if a_lo == 0.0:
                break  # no decrease found along the direction: as low as rounding allows
            x_try[:] = x_lo
            g_try[:] = g_lo
            f_try = f_lo
        x_lo[:] = x_try - x  # the step and the gradient change, stored if s.y > 0
        g_lo[:] = g_try - g
        sy = np.dot(x_lo, g_lo)
        if sy > 0.0:
            slot = stored % memory
            s_mem[slot] = x_lo
            y_mem[slot] = g_lo
            rho[slot] = 1.0 / sy
            stored += 1
        x[:] = x_try
        g[:] = g_try
        f = f_try
    return x, iteration, evaluations
