"""Compiled herding starts for many sub-envs at once: the start distribution of herding_v0.

A vector env resets thousands of sub-envs; the PettingZoo env's Python sampler (~0.2 ms a
start) would cost more than the step itself. This samples the same distribution (see
:mod:`herd_marl.envs.herding_v0`, "Starting State") in one compiled pass:

* the flock is the settled formation, its COM uniform in the disc that keeps it inside the wall
  (radius ``start_com_radius`` at most), redrawn until it is ``start_min_goal_distance`` from
  the goal, then rotated uniformly;
* each herder is uniform in its start disc, redrawn (up to ``BODY_TRIES`` times, else the whole
  start is drawn again) until it is ``start_min_herder_com_distance`` from the COM, within the
  cone behind the flock for constrained starts, and touches no sheep and no placed herder.

Randomness: each sub-env owns a ``numpy.random.Generator``; a reset draws a block of uniforms
from that sub-env's Generator only, and the kernel consumes it in the order the PettingZoo env's
sampler (:meth:`herd_marl.tasks.herding.HerdingTask.start_positions`) draws its uniforms. So
sub-env i's starts depend on its own seed, never on the batch size or on other sub-envs.

Two modes. The fast one (autoresets) keeps the whole block drawn, and a block that runs out (a
start that needs many redraws) is followed by a larger one. The exact one (seeded resets) makes
the start the PettingZoo sampler's bit for bit: a block that runs out is drawn again, larger,
from the same point of the stream; the Generator is then left just past the uniforms the start
used, as the Python sampler leaves it; and the flock is placed with numpy's arithmetic
(:func:`herd_marl.starts.place_formation`), whose rounding the compiled rotation does not share.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import njit, njit_batched
from herd_marl.starts import BODY_TRIES, MAX_START_TRIES, place_formation

__all__ = ["StartRules", "StartScalars", "sample_starts"]

FloatArray = NDArray[np.float64]

_SHORT = 0
"""Kernel status: the block of uniforms ran out."""
_PLACED = 1
"""Kernel status: the start was placed."""
_NO_ROOM = 2
"""Kernel status: ``MAX_START_TRIES`` whole attempts found no start."""


class StartRules:
    """The numbers of the herding start distribution, as the kernel takes them.

    Args:
        offsets: (N, 2) settled formation about its COM.
        com_limit: radius (m) of the disc of flock COMs (already shrunk to keep the flock in).
        goal: (2,) the goal.
        min_goal_distance, herder_limit, min_herder_com_distance, cone_half_angle: the
            herding parameters of the same names (``herder_limit`` is the herders' disc).
        sheep_radius, herder_radius: body radii (m).
        constrained: True for the constrained start (the cone applies).
    """

    def __init__(
        self,
        offsets: FloatArray,
        com_limit: float,
        goal: FloatArray,
        min_goal_distance: float,
        herder_limit: float,
        min_herder_com_distance: float,
        cone_half_angle: float,
        sheep_radius: float,
        herder_radius: float,
        constrained: bool,
    ) -> None:
        self.offsets = np.ascontiguousarray(offsets, dtype=np.float64)
        self.scalars = StartScalars(
            float(com_limit),
            float(goal[0]),
            float(goal[1]),
            float(min_goal_distance),
            float(herder_limit),
            float(min_herder_com_distance),
            float(cone_half_angle),
            float(sheep_radius + herder_radius),
            float(2.0 * herder_radius),
            bool(constrained),
        )


class StartScalars(NamedTuple):
    """The scalars of :class:`StartRules` as the compiled sampler reads them, by name."""

    com_limit: float
    goal_x: float
    goal_y: float
    min_goal_distance: float
    herder_limit: float
    min_herder_com_distance: float
    cone_half_angle: float
    sheep_gap: float
    """The closest a herder's centre may start to a sheep's: the sum of their radii (m)."""
    herder_gap: float
    """The closest two herders' centres may start: twice the herder radius (m)."""
    constrained: bool


@njit(inline="always")
def _in_disc(u: FloatArray, c: int, radius: float) -> tuple[float, float]:  # pragma: no cover
    """The point of the disc of ``radius`` that uniforms ``u[c], u[c + 1]`` map to."""
    r = radius * math.sqrt(u[c])
    a = 2.0 * math.pi * u[c + 1]
    return r * math.cos(a), r * math.sin(a)


@njit(inline="always")
def _herder_free(
    hx: float,
    hy: float,
    sheep: FloatArray,
    herders: FloatArray,
    placed: int,
    cx: float,
    cy: float,
    s: StartScalars,
) -> bool:  # pragma: no cover - compiled
    """Whether a herder at (hx, hy) satisfies every start rule (see the module docstring)."""
    ax = hx - cx
    ay = hy - cy
    if math.sqrt(ax * ax + ay * ay) < s.min_herder_com_distance:
        return False
    if s.constrained:  # the cone behind the flock: angle from (COM - goal) to (herder - COM)
        bx = cx - s.goal_x
        by = cy - s.goal_y
        angle = math.atan2(bx * ay - by * ax, bx * ax + by * ay)
        if abs(angle) > s.cone_half_angle:
            return False
    for j in range(sheep.shape[0]):
        if math.sqrt((sheep[j, 0] - hx) ** 2 + (sheep[j, 1] - hy) ** 2) < s.sheep_gap:
            return False
    for j in range(placed):
        if math.sqrt((herders[j, 0] - hx) ** 2 + (herders[j, 1] - hy) ** 2) < s.herder_gap:
            return False
    return True


@njit(inline="always")
def _sample_one(
    u: FloatArray,
    offsets: FloatArray,
    s: StartScalars,
    fix_sheep: bool,
    fix_herders: bool,
    herders: FloatArray,
    sheep: FloatArray,
    drawn: FloatArray,
) -> int:  # pragma: no cover - compiled
    """Place one start into ``herders`` (M, 2) and ``sheep`` (N, 2) (fixed ones are kept),
    consuming ``u`` in order; return a status (:data:`_PLACED`, :data:`_SHORT`, ...).

    ``drawn`` (4,) receives the uniforms used, the flock's COM x, y and its rotation (rad)."""
    c = 0
    end = u.shape[0]
    m = herders.shape[0]
    for _ in range(MAX_START_TRIES):
        if fix_sheep:
            cx = 0.0
            cy = 0.0
            for j in range(sheep.shape[0]):
                cx += sheep[j, 0]
                cy += sheep[j, 1]
            cx /= sheep.shape[0]
            cy /= sheep.shape[0]
        else:
            found = False
            cx = 0.0
            cy = 0.0
            for _ in range(MAX_START_TRIES):
                if c + 2 > end:
                    return _SHORT
                cx, cy = _in_disc(u, c, s.com_limit)
                c += 2
                if math.sqrt((cx - s.goal_x) ** 2 + (cy - s.goal_y) ** 2) >= s.min_goal_distance:
                    found = True
                    break
            if not found:
                return _NO_ROOM
            if c + 1 > end:
                return _SHORT
            angle = 2.0 * math.pi * u[c]
            c += 1
            drawn[1] = cx
            drawn[2] = cy
            drawn[3] = angle
            co = math.cos(angle)
            si = math.sin(angle)
            for j in range(offsets.shape[0]):
                sheep[j, 0] = offsets[j, 0] * co - offsets[j, 1] * si + cx
                sheep[j, 1] = offsets[j, 0] * si + offsets[j, 1] * co + cy
        if fix_herders:
            drawn[0] = c
            return _PLACED
        placed = 0
        while placed < m:
            ok = False
            for _ in range(BODY_TRIES):
                if c + 2 > end:
                    return _SHORT
                hx, hy = _in_disc(u, c, s.herder_limit)
                c += 2
                if _herder_free(hx, hy, sheep, herders, placed, cx, cy, s):
                    herders[placed, 0] = hx
                    herders[placed, 1] = hy
                    ok = True
                    break
            if not ok:
                break
            placed += 1
        if placed == m:
            drawn[0] = c
            return _PLACED
    return _NO_ROOM


def _sample(
    envs: NDArray[np.intp],
    u: FloatArray,
    offsets: FloatArray,
    s: StartScalars,
    fix_sheep: bool,
    fix_herders: bool,
    positions: FloatArray,
    num_herders: int,
    status: NDArray[np.int64],
    drawn: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:func:`_sample_one` for sub-envs ``envs`` (their uniforms are the rows of ``u``, what
    they drew the rows of ``drawn``) into ``positions`` (B, M + N, 2), herders first."""
    for t in prange(envs.shape[0]):
        b = envs[t]
        status[t] = _sample_one(
            u[t],
            offsets,
            s,
            fix_sheep,
            fix_herders,
            positions[b, :num_herders],
            positions[b, num_herders:],
            drawn[t],
        )


_sample_serial, _sample_parallel = njit_batched(_sample)

_BLOCK = 64
"""Uniforms drawn per body for a start (a typical start needs about a tenth of them)."""


def sample_starts(
    rules: StartRules,
    rngs: list[np.random.Generator],
    envs: NDArray[np.intp],
    positions: FloatArray,
    num_herders: int,
    fix_sheep: bool = False,
    fix_herders: bool = False,
    exact: bool = False,
) -> None:
    """Sample the starts of sub-envs ``envs`` into ``positions`` (B, M + N, 2) in place.

    ``rngs[b]`` is sub-env b's Generator (a PCG64 one if ``exact``). Fixed groups
    (``fix_sheep``, ``fix_herders``) must already be in ``positions``. ``exact`` gives each
    start of ``HerdingTask.start_positions(rngs[b], ...)`` bit for bit and leaves the Generator
    where that sampler leaves it (see the module docstring).

    Raises:
        RuntimeError: a sub-env found no start in ``MAX_START_TRIES`` attempts (its start
            parameters leave no room), named in the message.
    """
    size = _BLOCK * (num_herders + 2)
    pending = np.asarray(envs, dtype=np.intp)
    while pending.size:
        before = [rngs[b].bit_generator.state for b in pending.tolist()] if exact else []
        u = np.empty((pending.size, size))
        for t, b in enumerate(pending.tolist()):
            u[t] = rngs[b].random(size)
        status = np.zeros(pending.size, dtype=np.int64)
        drawn = np.zeros((pending.size, 4))
        kernel = _sample_parallel if pending.size >= 64 else _sample_serial
        kernel(
            pending,
            u,
            rules.offsets,
            rules.scalars,
            fix_sheep,
            fix_herders,
            positions,
            num_herders,
            status,
            drawn,
        )
        if np.any(status == _NO_ROOM):
            b = int(pending[np.flatnonzero(status == _NO_ROOM)[0]])
            raise RuntimeError(
                f"could not sample a herding start for sub-env {b} in {MAX_START_TRIES} tries; "
                "the start parameters leave no room (check start_* parameters and num_herders)"
            )
        if exact:
            _as_the_python_sampler(
                rules, rngs, pending, before, status, drawn, positions, num_herders, fix_sheep
            )
        pending = pending[status == _SHORT]
        size *= 4


def _as_the_python_sampler(
    rules: StartRules,
    rngs: list[np.random.Generator],
    envs: NDArray[np.intp],
    before: list[dict[str, Any]],
    status: NDArray[np.int64],
    drawn: FloatArray,
    positions: FloatArray,
    num_herders: int,
    fix_sheep: bool,
) -> None:
    """The exact mode's finish: rewind every Generator to its state ``before`` the block, then
    move a placed start's past the uniforms it used, and place its flock with numpy."""
    for t, b in enumerate(envs.tolist()):
        generator = rngs[b].bit_generator
        generator.state = before[t]
        if status[t] != _PLACED:
            continue  # short: its next, larger block starts from the same point
        generator.advance(int(drawn[t, 0]))  # one 64-bit draw per float64 uniform
        if not fix_sheep:
            positions[b, num_herders:] = place_formation(
                rules.offsets, drawn[t, 1:3].copy(), float(drawn[t, 3])
            )
