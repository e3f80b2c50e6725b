"""Plane-vector helpers of the tasks' scripted heuristics (plain numpy, metres and radians).

The heuristics live in their task files (``DriveFromBehind`` in :mod:`herd_marl.tasks.herding`,
``PursueAndSpread`` in :mod:`~herd_marl.tasks.tracking`, ``CutOffAgainstWall`` in
:mod:`~herd_marl.tasks.hunting`); the vector arithmetic they share is here, once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["cap", "heading", "rotate", "unit"]

FloatArray = NDArray[np.float64]


def unit(v: FloatArray) -> FloatArray:
    """The unit vector along ``v`` (2,); zero for a zero vector (no direction to follow)."""
    norm = float(np.hypot(v[0], v[1]))
    return v / norm if norm > 0.0 else np.zeros(2)


def rotate(v: FloatArray, angle: float) -> FloatArray:
    """``v`` (2,) rotated counter-clockwise by ``angle`` (radians)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def heading(angle: FloatArray | float) -> FloatArray:
    """Unit vectors (..., 2) at ``angle`` (radians)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def cap(velocity: FloatArray, max_speed: float) -> FloatArray:
    """Velocities (k, 2) with their norm capped at ``max_speed``."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    return velocity * np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))[:, None]
