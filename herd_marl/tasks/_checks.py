"""Argument and reset-option checks shared by the tasks.

Messages follow :func:`herd_marl.tasks.base.check_positions`: the argument, its value and what
was expected.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from herd_marl.config import WorldParams
from herd_marl.tasks.base import check_positions, option_array

__all__ = ["check_count", "check_point", "herder_and_sheep_options", "option_positions"]

FloatArray = NDArray[np.float64]


def check_count(name: str, value: Any, minimum: int = 1) -> None:
    """Raise ``ValueError`` unless ``value`` is an integer (``numbers.Integral``, numpy
    integers included; not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name}={value!r} is invalid: expected an integer >= {minimum}")


def check_point(name: str, value: Any, arena_radius: float, body_radius: float) -> FloatArray:
    """Validate a reset option holding one body position: real numbers
    (:func:`~herd_marl.tasks.base.option_array`), shape (2,), finite, inside the arena."""
    array = option_array(name, value)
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


def option_positions(
    options: Mapping[str, Any], key: str, count: int, arena_radius: float, body_radius: float
) -> FloatArray | None:
    """``options[key]`` checked by :func:`~herd_marl.tasks.base.check_positions`, or None.

    None means the reset options leave those ``count`` bodies to be sampled.
    """
    if key not in options:
        return None
    return check_positions(key, options[key], count, arena_radius, body_radius)


def herder_and_sheep_options(
    options: Mapping[str, Any], world_params: WorldParams, num_herders: int, num_sheep: int
) -> tuple[FloatArray | None, FloatArray | None]:
    """The checked ``"herder_positions"`` and ``"sheep_positions"`` options (None: not given).

    Herders are checked first, so with both wrong the error names ``herder_positions``.
    """
    r = world_params.arena_radius
    herders = option_positions(
        options, "herder_positions", num_herders, r, world_params.herder_radius
    )
    sheep = option_positions(options, "sheep_positions", num_sheep, r, world_params.sheep_radius)
    return herders, sheep
