"""Start-state sampling shared by the tasks: settled flock formations and constrained placements.

All randomness comes from the Generator passed in (the env's ``np_random``). The helpers draw
from it in a fixed order (a flock's COM, then its rotation; each body's point in turn), so a
task's starts are reproducible from the seed.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from herd_marl._settle import relax_flock
from herd_marl.config import FlockParams, WorldParams
from herd_marl.flock import EPS, potential_field_single

__all__ = [
    "BODY_TRIES",
    "EULER_MAX_SHEEP",
    "MAX_START_TRIES",
    "PlacementLog",
    "check_room",
    "flock_com_limit",
    "flock_then_herders",
    "forget_formations",
    "place_bodies",
    "place_formation",
    "retry_start",
    "sample_in_disc",
    "sample_settled_flock",
    "settled_formation",
]

FloatArray = NDArray[np.float64]
T = TypeVar("T")

MAX_START_TRIES = 2000
"""Whole start attempts (and flock COM draws) before a task gives up on its start parameters."""
BODY_TRIES = 200
"""Draws per body in :func:`place_bodies` before the attempt is abandoned (the caller retries)."""
_FLOCK_WALL_MARGIN = 0.05
"""Gap (m) kept between a sampled settled flock and the wall."""

_SETTLE_SCHEDULE = (0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 0.0005)
"""Euler step sizes (s), 2,000 steps each, of the small flocks' settle: the capped field
chatters at large steps in big flocks, so the step shrinks until the flock is at rest."""
_SETTLE_STEPS = 2000
_SETTLED_SPEED = 1e-3
"""A flock is at rest when no sheep's field speed (m/s) reaches this."""
EULER_MAX_SHEEP = 100
"""Largest flock settled by integrating the field; larger ones are relaxed by L-BFGS."""
_LBFGS_MEMORY = 20
"""Curvature pairs L-BFGS keeps (5-40 all converge; 20 took the fewest steps at 1,000 sheep)."""
_LBFGS_MAX_ITERATIONS = 20_000
"""Bound on L-BFGS steps for parameters whose flock never comes to rest (no attraction)."""


def _spiral(n: int) -> FloatArray:
    """The deterministic start of every settle: a sunflower (Vogel) spiral at roughly the
    rest spacing of two sheep, shape (n, 2)."""
    k = np.arange(n) + 0.5
    radius = 0.25 * np.sqrt(k)
    angle = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def _settle_euler(pos: FloatArray, params: FlockParams) -> FloatArray:
    """Integrate the capped field (no herder, no wall) over :data:`_SETTLE_SCHEDULE` until the
    flock is at rest or the schedule ends."""
    no_herders = np.zeros((0, 2))
    for dt in _SETTLE_SCHEDULE:
        for _ in range(_SETTLE_STEPS):
            # no wall: a huge arena radius makes eq. 4 vanish
            velocity = potential_field_single(pos, no_herders, params, 1e9)
            pos = pos + dt * velocity
        if np.max(np.sqrt(np.sum(velocity * velocity, axis=1))) < _SETTLED_SPEED:
            break
    return pos


def _settle_lbfgs(pos: FloatArray, params: FlockParams) -> FloatArray:
    """Minimise the pair potential of eq. 2 by L-BFGS until every sheep's field speed is
    below :data:`_SETTLED_SPEED` (see :mod:`herd_marl._settle`)."""
    n = pos.shape[0]
    flat = np.ascontiguousarray(pos.T).reshape(2 * n)  # x block, then y block
    relaxed, _, _ = relax_flock(
        flat,
        params.k1,
        params.k2,
        params.shift,
        EPS,
        _SETTLED_SPEED,
        _LBFGS_MEMORY,
        _LBFGS_MAX_ITERATIONS,
    )
    return np.stack([relaxed[:n], relaxed[n:]], axis=1)


@lru_cache(maxsize=64)
def _settled(n: int, params: FlockParams) -> FloatArray:
    """The settled formation of ``n`` sheep, centred on its COM, read-only (cached).

    Both methods start from :func:`_spiral` and stop at the same rest criterion. Up to
    :data:`EULER_MAX_SHEEP` sheep, the field is integrated, exactly as before L-BFGS existed:
    the tasks' starts, the benchmarks and the committed golden rollouts are built on those
    formations bit for bit, and 100 sheep settle that way in well under a second. Larger
    flocks took 8.5 s (300 sheep) to 93 s (1,000) that way and were still moving at the speed
    cap when the schedule ended; their field between sheep is minus the gradient of a pair
    potential, so L-BFGS on it finds a rest state in about a second at 1,000 sheep.
    """
    start = _spiral(n)
    pos = _settle_euler(start, params) if n <= EULER_MAX_SHEEP else _settle_lbfgs(start, params)
    pos = pos - pos.mean(axis=0)
    pos.setflags(write=False)
    return pos


def settled_formation(n: int, params: FlockParams) -> FloatArray:
    """Offsets (n, 2) from the COM of ``n`` sheep at rest under eq. 1-2 (no herder, no wall).

    Computed once per (n, params) from a deterministic spiral (by integrating the field up to
    :data:`EULER_MAX_SHEEP` sheep, by L-BFGS on the field's potential beyond), so it does not
    consume randomness; callers rotate and translate it.
    """
    if n < 1:
        raise ValueError(f"num_sheep={n} is invalid: expected an integer >= 1")
    return _settled(int(n), params).copy()


def forget_formations() -> None:
    """Empty the cache of :func:`settled_formation`: the next call for each size computes it
    again (the throughput benchmark times that computation)."""
    _settled.cache_clear()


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


def flock_com_limit(
    offsets: FloatArray, world_params: WorldParams, com_radius: float, name: str = "num_sheep"
) -> float:
    """Radius (m) of the disc of COMs that keeps the formation ``offsets`` inside the wall
    (``com_radius`` at most), as :func:`sample_settled_flock` draws them.

    Raises:
        ValueError: the formation does not fit in the arena (``name`` is the argument named).
    """
    extent = float(np.max(np.sqrt(np.sum(offsets * offsets, axis=1))))
    limit = min(
        com_radius,
        world_params.arena_radius - world_params.sheep_radius - extent - _FLOCK_WALL_MARGIN,
    )
    if limit <= 0:
        raise ValueError(
            f"{name}={len(offsets)} is invalid: the settled flock ({extent:.2f} m "
            f"radius) does not fit in the arena of radius {world_params.arena_radius} m"
        )
    return limit


def sample_settled_flock(
    rng: np.random.Generator,
    num: int,
    flock_params: FlockParams,
    world_params: WorldParams,
    com_radius: float = math.inf,
    *,
    name: str = "num_sheep",
    accept: Callable[[FloatArray], bool] | None = None,
    reason: str = "where the task allows",
) -> FloatArray:
    """Positions (num, 2) of a settled flock, randomly rotated, with its COM uniform in a disc.

    The disc has radius ``com_radius`` (m), shrunk so that the whole formation stays inside
    the wall; the COM is redrawn (up to :data:`MAX_START_TRIES` times) until ``accept(com)``
    holds, then the rotation is drawn. Draws: the COM's two, per try, then one for the angle.

    Raises:
        ValueError: the settled flock of ``num`` bodies does not fit in the arena (``name`` is
            the argument named in the message).
        RuntimeError: no COM was accepted (``reason`` says where it was wanted).
    """
    offsets = settled_formation(num, flock_params)
    limit = flock_com_limit(offsets, world_params, com_radius, name)
    for _ in range(MAX_START_TRIES):
        centre = sample_in_disc(rng, limit)
        if accept is None or accept(centre):
            return place_formation(offsets, centre, 2.0 * math.pi * rng.random())
    raise RuntimeError(f"could not place the flock's COM {reason}")


def check_room(
    count: int, body_radius: float, region_radius: float, name: str, region: str
) -> None:
    """Raise ``ValueError`` up front if ``count`` bodies of ``body_radius`` (m) cannot have
    their centres in a disc of ``region_radius`` (m) without overlapping.

    Centres at least d = 2 ``body_radius`` apart in a convex region of area A and perimeter P
    number at most 2 A / (sqrt(3) d^2) + P / (2 d) + 1 (Oler's inequality), so more bodies
    than that can never be placed, however long the sampler tries. ``name`` is the count's
    argument and ``region`` says which start parameters make the disc, for the message.
    """
    d = 2.0 * body_radius
    area = math.pi * region_radius**2
    most = int(2.0 * area / (math.sqrt(3.0) * d * d) + math.pi * region_radius / d + 1.0)
    if count > most:
        raise ValueError(
            f"{name}={count} is invalid: {count} bodies of radius {body_radius} m cannot have "
            f"their centres in {region} (radius {region_radius:.3g} m) without overlapping; "
            f"at most {most} fit (Oler's packing bound)"
        )


@dataclass
class PlacementLog:
    """What :func:`place_bodies` could not do, for :func:`retry_start`'s message.

    Attributes:
        bodies: the placed bodies' name in the message, e.g. ``"herders"``.
        count: how many an attempt must place.
        best: the most placed in any attempt so far.
        rejected: per constraint (the predicate's reason), how many draws it rejected.
    """

    bodies: str
    count: int
    best: int = 0
    rejected: Counter[str] = field(default_factory=Counter)

    def summary(self) -> str:
        """Which constraints rejected the draws, most frequent first."""
        total = sum(self.rejected.values())
        reasons = ", ".join(
            f"{reason} ({100.0 * n / total:.0f}% of rejected draws)"
            for reason, n in self.rejected.most_common(3)
        )
        return (
            f"at most {self.best} of {self.count} {self.bodies} found room; their draws were "
            f"rejected by: {reasons or 'nothing'}"
        )


def place_bodies(
    rng: np.random.Generator,
    count: int,
    radius: float,
    accept: Callable[[FloatArray, list[FloatArray]], str | None],
    tries: int = BODY_TRIES,
    log: PlacementLog | None = None,
) -> FloatArray | None:
    """Positions (count, 2) of bodies placed one by one, each uniform in a disc, or None.

    Each body's point is drawn in the disc of ``radius`` (m) about the origin and redrawn until
    ``accept(point, placed)`` returns None, ``placed`` being the bodies already placed (the
    predicate carries the task's rules: gaps to the flock, to each other, a cone, and returns
    the violated rule's name otherwise, which ``log`` counts). None when a body finds no
    accepted point in ``tries`` draws: the caller then starts its whole attempt over.
    """
    placed: list[FloatArray] = []
    for _ in range(count):
        for _ in range(tries):
            point = sample_in_disc(rng, radius)
            reason = accept(point, placed)
            if reason is None:
                placed.append(point)
                break
            if log is not None:
                log.rejected[reason] += 1
        else:
            if log is not None:
                log.best = max(log.best, len(placed))
            return None
    return np.array(placed).reshape(count, 2)


def retry_start(
    attempt: Callable[[], T | None],
    what: str,
    count_name: str,
    tries: int = MAX_START_TRIES,
    log: PlacementLog | None = None,
) -> T:
    """The first result of ``attempt()`` that is not None, trying at most ``tries`` times.

    ``attempt`` samples a whole start and returns None when a part of it found no room.

    Raises:
        RuntimeError: every attempt failed; the message names the start (``what``), and the
            constraints that rejected the bodies' draws (``log``) or else the body count to
            check (``count_name``).
    """
    for _ in range(tries):
        result = attempt()
        if result is not None:
            return result
    if log is not None and log.rejected:
        raise RuntimeError(f"could not sample a {what} start in {tries} tries: {log.summary()}")
    raise RuntimeError(
        f"could not sample a {what} start in {tries} tries; the start "
        f"parameters leave no room (check start_* parameters and {count_name})"
    )


def flock_then_herders(
    rng: np.random.Generator,
    flock: FloatArray | None,
    herders: FloatArray | None,
    sample_flock: Callable[[np.random.Generator], FloatArray],
    sample_herders: Callable[[np.random.Generator, FloatArray], FloatArray | None],
    what: str,
    count_name: str,
    log: PlacementLog | None = None,
) -> dict[str, FloatArray]:
    """The ``{"herder": ..., "sheep": ...}`` start of a task with herder bodies and one flock.

    ``flock`` and ``herders`` are the positions the reset options fix (None: sample them). Each
    attempt takes the flock (``sample_flock(rng)`` unless fixed), then the herders around it
    (``sample_herders(rng, flock)`` unless fixed, None when they found no room); attempts are
    repeated by :func:`retry_start` (``what``, ``count_name`` and ``log``, which the herders'
    placement fills, go into its error message).
    """

    def attempt() -> dict[str, FloatArray] | None:
        sheep = flock if flock is not None else sample_flock(rng)
        placed = herders if herders is not None else sample_herders(rng, sheep)
        return None if placed is None else {"herder": placed, "sheep": sheep}

    return retry_start(attempt, what, count_name, log=log)
