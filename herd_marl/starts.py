"""Start-state sampling shared by the tasks: settled flock formations and constrained placements.

All randomness comes from the Generator passed in (the env's ``np_random``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from herd_marl.config import FlockParams
from herd_marl.flock import potential_field_single

__all__ = ["place_formation", "sample_in_disc", "settled_formation"]

FloatArray = NDArray[np.float64]

_SETTLE_SCHEDULE = (0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 0.0005)
"""Euler step sizes (s), 2,000 steps each: the capped field chatters at large steps in big
flocks, so the step shrinks until the flock is at rest."""
_SETTLE_STEPS = 2000
_SETTLED_SPEED = 1e-3


@lru_cache(maxsize=64)
def _settled(n: int, params: FlockParams) -> FloatArray:
    # start from a sunflower (Vogel) spiral at roughly the rest spacing, deterministic
    k = np.arange(n) + 0.5
    radius = 0.25 * np.sqrt(k)
    angle = k * math.pi * (3.0 - math.sqrt(5.0))
    pos = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    no_herders = np.zeros((0, 2))
    for dt in _SETTLE_SCHEDULE:
        for _ in range(_SETTLE_STEPS):
            # no wall: a huge arena radius makes eq. 4 vanish
            velocity = potential_field_single(pos, no_herders, params, 1e9)
            pos = pos + dt * velocity
        if np.max(np.sqrt(np.sum(velocity * velocity, axis=1))) < _SETTLED_SPEED:
            break
    pos = pos - pos.mean(axis=0)
    pos.setflags(write=False)
    return pos


def settled_formation(n: int, params: FlockParams) -> FloatArray:
    """Offsets (n, 2) from the COM of ``n`` sheep at rest under eq. 1-2 (no herder, no wall).

    Computed once per (n, params) by integrating the field from a deterministic spiral, so it
    does not consume randomness; callers rotate and translate it.
    """
    if n < 1:
        raise ValueError(f"num_sheep={n} is invalid: expected an integer >= 1")
    return _settled(int(n), params).copy()


def sample_in_disc(rng: np.random.Generator, radius: float) -> FloatArray:
    """A point uniform in the disc of ``radius`` (m) about the origin."""
    r = radius * math.sqrt(rng.random())
    a = 2.0 * math.pi * rng.random()
    return np.array([r * math.cos(a), r * math.sin(a)])


def place_formation(offsets: FloatArray, centre: FloatArray, angle: float) -> FloatArray:
    """``offsets`` rotated by ``angle`` (rad) and moved to ``centre``."""
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return offsets @ rotation.T + centre
