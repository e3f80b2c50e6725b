"""Compiled pieces shared by the tasks' observation kernels.

Each task fills its observation matrix in one numba pass (the observation is most of a step's
cost); the blocks that several layouts share live here once. They are inlined into the calling
kernel at numba-IR level (``inline="always"``), so a kernel runs the same floating-point
operations in the same order as when the loops were written out in it, and its output is
bit-for-bit the same.

They are compiled with :func:`herd_marl._jit.njit`, whose on-disk cache is stamped with every
source of the package, so a calling kernel is recompiled after an edit here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from herd_marl._jit import njit
from herd_marl.tasks.layout import Block

__all__ = [
    "clip_row",
    "fill_nearest_minus_own",
    "fill_others_minus_own",
    "fill_own_state",
    "own_state_blocks",
]


def own_state_blocks(speed: str) -> tuple[Block, Block]:
    """The layout of the columns :func:`fill_own_state` writes first in every task's
    observation: own position (bounded by the arena radius R) and own velocity (by twice the
    agent's top speed, the symbol ``speed``: contacts can push a body faster than it drives)."""
    return (
        Block("own_position", "own position x, y (m)", "-R", "R", width=2),
        Block("own_velocity", "own velocity x, y (m/s)", f"-2 * {speed}", f"2 * {speed}", width=2),
    )


FloatArray = NDArray[np.float64]


@njit(inline="always")
def fill_own_state(
    row: FloatArray, positions: FloatArray, velocities: FloatArray, i: int
) -> tuple[float, float]:  # pragma: no cover - compiled; covered through the task kernels
    """Write body i's position x, y and velocity x, y at ``row[0:4]`` (every layout starts so);
    return its position (x, y), the origin of the relative entries that follow."""
    x = positions[i, 0]
    y = positions[i, 1]
    row[0] = x
    row[1] = y
    row[2] = velocities[i, 0]
    row[3] = velocities[i, 1]
    return x, y


@njit(inline="always")
def _put_minus_own(
    row: FloatArray, c: int, points: FloatArray, j: int, x: float, y: float
) -> None:  # pragma: no cover - compiled; inlined into the helpers below
    """Write ``points[j] - (x, y)`` at ``row[c]``, ``row[c + 1]``."""
    row[c] = points[j, 0] - x
    row[c + 1] = points[j, 1] - y


@njit(inline="always")
def fill_others_minus_own(
    row: FloatArray, c: int, points: FloatArray, i: int, x: float, y: float
) -> int:  # pragma: no cover - compiled; covered through the task kernels
    """Write ``points[j] - (x, y)`` for every row j != i, in order, at ``row[c:]``.

    ``points`` (m, 2) are the positions of the agent's own group and (x, y) = ``points[i]``
    its own position, so the block has 2 (m - 1) entries. Returns the column after it.
    """
    for j in range(points.shape[0]):
        if j != i:
            _put_minus_own(row, c, points, j, x, y)
            c += 2
    return c


@njit(inline="always")
def fill_nearest_minus_own(
    row: FloatArray,
    c: int,
    points: FloatArray,
    k: int,
    x: float,
    y: float,
    dist: FloatArray,
) -> int:  # pragma: no cover - compiled; covered through the task kernels
    """Write the ``k`` points nearest (x, y), nearest first, minus (x, y) at ``row[c:]``.

    Nearest by repeated minimum of the squared distance (ties: lower index first; a chosen
    point's distance becomes inf), O(k n) with no allocation: ``dist`` (n,) is a scratch
    buffer the caller allocates once per kernel call. Needs k <= n = ``points.shape[0]``.
    Returns the column after the 2 k entries.
    """
    n = points.shape[0]
    for j in range(n):
        dist[j] = (points[j, 0] - x) ** 2 + (points[j, 1] - y) ** 2
    for _ in range(k):
        best = 0
        low = dist[0]
        for j in range(1, n):
            if dist[j] < low:
                best = j
                low = dist[j]
        dist[best] = np.inf
        _put_minus_own(row, c, points, best, x, y)
        c += 2
    return c


@njit(inline="always")
def clip_row(
    row: FloatArray, low: FloatArray, high: FloatArray
) -> None:  # pragma: no cover - compiled; covered through the task kernels
    """Clip every entry of ``row`` in place to its bounds ``[low[c], high[c]]``."""
    for c in range(row.shape[0]):
        row[c] = min(max(row[c], low[c]), high[c])
