"""Task features that learners use: the paper's state {d1, d2, theta} (Fig. 1), COM, spread.

All functions are pure numpy over arrays whose last axis is (x, y) in metres and broadcast over
leading (batch) axes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from herd_marl._jit import njit

__all__ = [
    "com",
    "com_rows",
    "com_xy",
    "herding_features",
    "signed_angle",
    "spread",
    "wrap_angle",
]

FloatArray = NDArray[np.float64]


def com(points: FloatArray) -> FloatArray:
    """Centre of mass (equal masses) of ``points`` shaped (..., n, 2) -> (..., 2), metres."""
    return np.mean(points, axis=-2)


@njit(inline="always")
def com_xy(points: FloatArray) -> tuple[float, float]:  # pragma: no cover - compiled
    """The COM (x, y) of ``points`` (n >= 1, 2) for compiled code: the coordinates summed in
    index order, then divided by n (every kernel that needs the flock's COM uses this one, so
    all agree to the bit)."""
    cx = 0.0
    cy = 0.0
    n = points.shape[0]
    for j in range(n):
        cx += points[j, 0]
        cy += points[j, 1]
    return cx / n, cy / n


@njit
def com_rows(points: FloatArray, k: int) -> FloatArray:  # pragma: no cover - compiled
    """The COM of ``points`` (n, 2) repeated as ``k`` rows (k, 2): the reference point of k
    herders' discrete actions, in one compiled call (``np.mean`` + broadcast cost ~5 us)."""
    cx, cy = com_xy(points)
    out = np.empty((k, 2))
    for i in range(k):
        out[i, 0] = cx
        out[i, 1] = cy
    return out


def spread(points: FloatArray) -> FloatArray:
    """Flock spread: mean distance of ``points`` (..., n, 2) to their COM -> (...), metres."""
    offsets = points - com(points)[..., None, :]
    return np.mean(np.sqrt(np.sum(offsets * offsets, axis=-1)), axis=-1)


def wrap_angle(angle: FloatArray | float) -> FloatArray:
    """Wrap angles (radians) into [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def signed_angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Signed angle from vectors ``a`` to ``b`` (..., 2), radians in [-pi, pi).

    Positive when ``b`` is counter-clockwise of ``a``. Zero when either vector is zero (the
    angle is undefined there; zero keeps observations finite).
    """
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return wrap_angle(np.arctan2(cross, dot))


def herding_features(
    herder: FloatArray, flock_com: FloatArray, goal: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The paper's state (d1, d2, theta) for herders (..., 2) and a flock COM (..., 2).

    Returns the tuple ``(d1, d2, theta)``:

    - d1: herder-to-goal distance (m);
    - d2: COM-to-goal distance (m);
    - theta: signed angle from the vector herder->goal to the vector COM->goal (rad,
      [-pi, pi)): 0 when herder, COM and goal are aligned on the same side; its sign says on
      which side of the goal-to-COM line the herder is, so "left" and "right" mean something
      to a learner.
    """
    to_goal_h = np.asarray(goal) - herder
    to_goal_c = np.asarray(goal) - flock_com
    d1 = np.sqrt(np.sum(to_goal_h * to_goal_h, axis=-1))
    d2 = np.sqrt(np.sum(to_goal_c * to_goal_c, axis=-1))
    return d1, d2, signed_angle(to_goal_h, to_goal_c)
