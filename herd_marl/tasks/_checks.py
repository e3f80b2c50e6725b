"""Argument checks shared by the tracking and hunting tasks (herding keeps its own).

Messages follow :func:`herd_marl.tasks.base.check_positions`: the argument, its value and what
was expected.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["check_count", "check_point"]

FloatArray = NDArray[np.float64]


def check_count(name: str, value: Any, minimum: int = 1) -> None:
    """Raise ``ValueError`` unless ``value`` is an integer (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}={value!r} is invalid: expected an integer >= {minimum}")


def check_point(name: str, value: Any, arena_radius: float, body_radius: float) -> FloatArray:
    """Validate a reset option holding one body position: shape (2,), finite, inside the arena."""
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (2,):
        raise ValueError(f"options[{name!r}] has shape {array.shape}, expected (2,)")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"options[{name!r}] contains NaN or inf")
    limit = arena_radius - body_radius
    if math.hypot(*array) > limit:
        raise ValueError(
            f"options[{name!r}] = {array.tolist()} lies outside the arena: expected a "
            f"distance from the origin <= {limit:.3f} m (arena radius minus body radius)"
        )
    return array
