"""Compiled rigid-body contacts for circles inside a circular wall: the vector env's physics.

The pymunk world (:mod:`herd_marl.world`) runs Chipmunk, a general 2-D engine, one env at a
time. Herding needs only a small part of it: velocity-controlled circles, frictionless and
inelastic, in a circle. This module is that part written for a batch of envs, with the structure
of Chipmunk's step so that the two agree where it matters:

* each substep first moves every body by its velocity plus its *bias* velocity (Chipmunk's
  overlap correction, used for one substep and then cleared), then finds the contacts at the new
  positions, sets every velocity to the commanded one (the world drives bodies with the force
  that reaches the commanded velocity in one substep, with damping off), and solves the contacts
  by sequential impulses (``iterations`` Gauss-Seidel sweeps with accumulated, clamped impulses,
  as Chipmunk does);
* a contact removes the approaching normal velocity of its two bodies, split by their masses
  (elasticity 0, friction 0), and pushes overlapping bodies apart through the bias velocity,
  ``bias_coef * max(0, depth - slop) / dt`` with Chipmunk's default bias coefficient
  ``1 - 0.9 ** (60 dt)`` and the world's slop of 2 mm;
* after the control step, a centre found beyond the wall is projected back and counted as an
  escape, as the world does.

The worlds of a batch are stepped in groups (:func:`advance_lanes`), laid out with the world
as the innermost axis, so that the moves and the contact test run over 4 or 8 worlds per SIMD
instruction; a world whose bodies may touch is solved on its own (on strided views of its
rows), with exactly the operations it would get alone. A solve stops after a sweep that changes
no impulse, since every later sweep would repeat it bit for bit.

What it does not reproduce: the wall is the exact circle of radius R (the world's is a polygon
of 64 thick chords tangent to that circle, up to 4 mm farther out at the corners); contact
impulses are not warm-started from the previous step (Chipmunk caches them per touching pair);
contacts are visited in index order (Chipmunk in the order of its bounding-box tree). Where no
bodies touch both integrate the same velocities and agree to rounding; with contacts they agree
in distribution (the fidelity tests compare success rates, times to goal and flock spacing).

The missing warm start matters in dense piles only: there the impulses of 10 sweeps from zero
fall short of Chipmunk's 10 sweeps from the last step's, and a large flock pressed by several
herders gives way more easily (drive-from-behind with five herders brings 100 sheep home
far more often than on pymunk). With ``WorldParams.solver_iterations = 100`` the two agree there
too (both rows are in docs/vector_fidelity.md); a solve stops at the first sweep that changes no
impulse, so sparse contacts cost no more.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import njit, njit_batched
from herd_marl.config import WorldParams
from herd_marl.flock import LANES

__all__ = [
    "CONTACT_SLOP",
    "PARALLEL_FROM",
    "PARKED",
    "CircleBatch",
    "ContactModel",
    "StepConstants",
    "advance_group",
    "advance_lanes",
    "bias_coefficient",
    "contact_capacity",
    "pack_group",
    "unpack_group",
]

FloatArray = NDArray[np.float64]

CONTACT_SLOP = 0.002
"""Overlap (m) left uncorrected, the pymunk world's ``collision_slop``."""

PARKED = 1.0e6
"""A body whose centre lies this far from the origin or farther is out of the world (a removed
body, as a captured prey is): it meets no wall and is never projected back. Park removed bodies
apart from each other (:meth:`CircleBatch.remove` spaces them 10 m apart), so they never touch."""
_PARKED2 = PARKED * PARKED


def bias_coefficient(substep_dt: float) -> float:
    """Chipmunk's share of an overlap corrected per substep: ``1 - collision_bias ** dt`` with
    its default ``collision_bias = 0.9 ** 60`` (10% of the overlap per 1/60 s)."""
    return 1.0 - math.pow(math.pow(0.9, 60.0), substep_dt)


def contact_capacity(bodies: int) -> int:
    """Room for contacts per env: circles touch at most 6 of their size, so 4 pairs per body
    plus one wall contact each is ample; contacts beyond it are dropped (never seen)."""
    return 5 * bodies + 8


class StepConstants(NamedTuple):
    """The scalars of :func:`advance_lanes` as a compiled step passes them on, by name."""

    arena_radius: float
    substep_dt: float
    substeps: int
    bias_coef: float
    iterations: int


class ContactModel:
    """The constants of :func:`advance_lanes` for one world configuration.

    Args:
        radius: (n,) body radii in group order (herders, then sheep).
        mass: (n,) body masses.
        arena_radius: R of the wall (m).
        substep_dt: the substep (s).
        substeps: substeps per control step.
        iterations: solver sweeps per substep (at most; a solve stops once a sweep changes no
            impulse): ``WorldParams.solver_iterations``, Chipmunk's ``Space.iterations``.
    """

    def __init__(
        self,
        radius: FloatArray,
        mass: FloatArray,
        arena_radius: float,
        substep_dt: float,
        substeps: int,
        iterations: int = 10,
    ) -> None:
        self.radius = np.ascontiguousarray(radius, dtype=np.float64)
        self.iterations = int(iterations)
        self.inv_mass = 1.0 / np.ascontiguousarray(mass, dtype=np.float64)
        self.arena_radius = float(arena_radius)
        self.substep_dt = float(substep_dt)
        self.substeps = int(substeps)
        self.bias_coef = bias_coefficient(substep_dt)
        self.capacity = contact_capacity(len(self.radius))

    @classmethod
    def of_world(
        cls, radius: FloatArray, mass: FloatArray, world_params: WorldParams
    ) -> ContactModel:
        """The model of bodies of ``radius`` and ``mass`` in the world ``world_params``
        describes (its arena, substeps and solver sweeps)."""
        wp = world_params
        return cls(
            radius,
            mass,
            wp.arena_radius,
            wp.dt / wp.substeps,
            wp.substeps,
            wp.solver_iterations,
        )

    @property
    def constants(self) -> StepConstants:
        """The model's scalars as one named bundle."""
        return StepConstants(
            self.arena_radius, self.substep_dt, self.substeps, self.bias_coef, self.iterations
        )


@njit(inline="always")
def _find_contacts(
    pos: FloatArray,
    radius: FloatArray,
    inv_mass: FloatArray,
    arena_radius: float,
    bias_scale: float,
    slop: float,
    pairs: NDArray[np.int64],
    data: FloatArray,
) -> int:  # pragma: no cover - compiled
    """Fill ``pairs[c] = (i, j)`` (j = -1: the wall) and ``data[c] = (nx, ny, normal mass,
    target bias velocity, normal impulse, bias impulse)`` for every touching pair; return
    their count. The normal points from body i to body j (to the wall: outward)."""
    n = pos.shape[0]
    cap = pairs.shape[0]
    count = 0
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
        for j in range(i + 1, n):
            dx = pos[j, 0] - xi
            dy = pos[j, 1] - yi
            reach = ri + radius[j]
            d2 = dx * dx + dy * dy
            if d2 >= reach * reach or count >= cap:
                continue
            d = math.sqrt(d2)
            if d > 0.0:
                nx = dx / d
                ny = dy / d
            else:  # coincident centres: any normal separates them
                nx = 1.0
                ny = 0.0
            pairs[count, 0] = i
            pairs[count, 1] = j
            data[count, 0] = nx
            data[count, 1] = ny
            data[count, 2] = 1.0 / (inv_mass[i] + inv_mass[j])
            data[count, 3] = bias_scale * max(0.0, reach - d - slop)
            data[count, 4] = 0.0
            data[count, 5] = 0.0
            count += 1
        inner = arena_radius - ri
        r2 = xi * xi + yi * yi
        if (inner > 0.0 and r2 <= inner * inner) or r2 >= _PARKED2:
            continue  # clear of the wall (no square root), or out of the world
        r = math.sqrt(r2)
        if r + ri > arena_radius and count < cap and r > 0.0:
            pairs[count, 0] = i
            pairs[count, 1] = -1
            data[count, 0] = xi / r
            data[count, 1] = yi / r
            data[count, 2] = 1.0 / inv_mass[i]
            data[count, 3] = bias_scale * max(0.0, r + ri - arena_radius - slop)
            data[count, 4] = 0.0
            data[count, 5] = 0.0
            count += 1
    return count


@njit(inline="always")
def _impulse(
    values: FloatArray,
    i: int,
    j: int,
    nx: float,
    ny: float,
    target: float,
    nmass: float,
    accumulated: float,
    inv_mass: FloatArray,
) -> float:  # pragma: no cover - compiled
    """One sequential-impulse update along the normal: bring the normal relative velocity of
    ``values`` (velocities or bias velocities) of i and j (j < 0: the static wall) to
    ``target`` or more, with the accumulated impulse kept >= 0; return the new accumulation."""
    if j >= 0:
        vrn = (values[j, 0] - values[i, 0]) * nx + (values[j, 1] - values[i, 1]) * ny
    else:
        vrn = -(values[i, 0] * nx + values[i, 1] * ny)
    new = max(accumulated + (target - vrn) * nmass, 0.0)
    step = new - accumulated
    values[i, 0] -= nx * step * inv_mass[i]
    values[i, 1] -= ny * step * inv_mass[i]
    if j >= 0:
        values[j, 0] += nx * step * inv_mass[j]
        values[j, 1] += ny * step * inv_mass[j]
    return new


@njit(inline="always")
def _solve_one(
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    radius: FloatArray,
    inv_mass: FloatArray,
    arena_radius: float,
    bias_scale: float,
    pairs: NDArray[np.int64],
    data: FloatArray,
    iterations: int,
) -> int:  # pragma: no cover - compiled
    """Find one env's contacts at ``pos`` (n, 2) and solve them into ``vel`` (already the
    commanded velocities) and ``bias`` by at most ``iterations`` sweeps of sequential
    impulses; return the contact count."""
    count = _find_contacts(
        pos, radius, inv_mass, arena_radius, bias_scale, CONTACT_SLOP, pairs, data
    )
    for _ in range(iterations):
        changed = False
        for c in range(count):
            i = pairs[c, 0]
            j = pairs[c, 1]
            nx = data[c, 0]
            ny = data[c, 1]
            nmass = data[c, 2]
            b = _impulse(bias, i, j, nx, ny, data[c, 3], nmass, data[c, 5], inv_mass)
            v = _impulse(vel, i, j, nx, ny, 0.0, nmass, data[c, 4], inv_mass)
            changed |= b != data[c, 5] or v != data[c, 4]
            data[c, 5] = b
            data[c, 4] = v
        if not changed:  # a sweep that moved nothing: every later one would repeat it
            break
    return count


@njit(error_model="numpy")
def _maybe_touching(
    pos: FloatArray, radius: FloatArray, arena_radius: float, touch: NDArray[np.int64]
) -> None:  # pragma: no cover - compiled
    """``touch[w]`` > 0 if world w (innermost axis of ``pos`` (2, n, W)) may have a contact:
    two bodies closer than their radii' sum, or a body not clear of the wall. The test of
    :func:`_find_contacts`, over W worlds at once (SIMD); a world flagged only near the wall
    then finds no contact there and is solved exactly as one that is not flagged."""
    n = pos.shape[1]
    worlds = pos.shape[2]
    for w in range(worlds):
        touch[w] = 0
    for i in range(n):
        for j in range(i + 1, n):
            reach = radius[i] + radius[j]
            reach2 = reach * reach
            for w in range(worlds):
                dx = pos[0, j, w] - pos[0, i, w]
                dy = pos[1, j, w] - pos[1, i, w]
                touch[w] += dx * dx + dy * dy < reach2
        inner = arena_radius - radius[i]
        inner2 = inner * inner if inner > 0.0 else -1.0
        for w in range(worlds):
            x = pos[0, i, w]
            y = pos[1, i, w]
            r2 = x * x + y * y
            touch[w] += (r2 > inner2) & (r2 < _PARKED2)


@njit(error_model="numpy")
def _move_lanes(
    pos: FloatArray, vel: FloatArray, bias: FloatArray, desired: FloatArray, dt: float
) -> None:  # pragma: no cover - compiled
    """Move every body of W worlds (arrays (2, n, W)) by its velocity plus its bias velocity
    over ``dt``, clear the bias and command the desired velocity (SIMD over the worlds)."""
    for a in range(2):
        for k in range(pos.shape[1]):
            for w in range(pos.shape[2]):
                pos[a, k, w] += (vel[a, k, w] + bias[a, k, w]) * dt
                bias[a, k, w] = 0.0
                vel[a, k, w] = desired[a, k, w]


@njit(inline="always")
def advance_lanes(
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    desired: FloatArray,
    radius: FloatArray,
    inv_mass: FloatArray,
    physics: StepConstants,
    count: int,
    touch: NDArray[np.int64],
    pairs: NDArray[np.int64],
    data: FloatArray,
    escapes: NDArray[np.int64],
    split: int,
    hits: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled; pinned to the pymunk world by the fidelity tests
    """One control step of W worlds laid out world-innermost: ``physics.substeps`` substeps
    driving the bodies at ``desired`` (2, n, W), contacts solved as in the module docstring;
    ``pos``, ``vel`` and ``bias`` (2, n, W) are updated in place and ``escapes[w]`` (W,) counts
    the bodies of world w projected back inside. Worlds ``count`` and up are padding (copies
    that fill a short group): they move, but their contacts are not solved.

    With ``split`` > 0, contacts between the bodies below ``split`` and those from it on are
    recorded: ``hits[k, w]`` (n, W) becomes 1 when body k >= split of world w touched one
    below in any substep (the pymunk world's ``pre_solve`` record; a hunter touching a prey).

    The moves, the commanded velocities and the contact test run over all W worlds at once;
    only a world that may touch (:func:`_maybe_touching`; bodies touch in about 1% of herding
    steps) is solved, on its own, with ``pairs`` and ``data`` (:func:`contact_capacity` rows)
    as contact scratch. Where most worlds of the group touched in a substep (a crowded flock),
    the next substep skips the test and solves every world, since finding no contact changes
    nothing. Each world gets the same operations, in the same order, as if it were stepped
    alone.
    """
    n = pos.shape[1]
    arena_radius = physics.arena_radius
    dt = physics.substep_dt
    substeps = physics.substeps
    bias_scale = physics.bias_coef / dt
    crowded = False
    for _ in range(substeps):
        _move_lanes(pos, vel, bias, desired, dt)
        if not crowded:
            _maybe_touching(pos, radius, arena_radius, touch)
        touching = 0
        for w in range(count):
            if crowded or touch[w] > 0:
                # the world's (n, 2) views: its bodies' rows, strided over the lanes
                found = _solve_one(
                    pos[:, :, w].T,
                    vel[:, :, w].T,
                    bias[:, :, w].T,
                    radius,
                    inv_mass,
                    arena_radius,
                    bias_scale,
                    pairs,
                    data,
                    physics.iterations,
                )
                touching += found > 0
                if split > 0:
                    for c in range(found):
                        if pairs[c, 0] < split <= pairs[c, 1]:
                            hits[pairs[c, 1], w] = 1
        crowded = 2 * touching > count
    limit2 = arena_radius * arena_radius
    for w in range(pos.shape[2]):
        escapes[w] = 0
        for k in range(n):
            x = pos[0, k, w]
            y = pos[1, k, w]
            r2 = x * x + y * y
            if r2 <= limit2 or r2 >= _PARKED2:
                continue
            r = math.sqrt(r2)
            if r > arena_radius:
                ux = x / r
                uy = y / r
                limit = arena_radius - radius[k]
                pos[0, k, w] = ux * limit
                pos[1, k, w] = uy * limit
                outward = vel[0, k, w] * ux + vel[1, k, w] * uy
                if outward > 0.0:
                    vel[0, k, w] -= outward * ux
                    vel[1, k, w] -= outward * uy
                escapes[w] += 1


@njit(inline="always")
def pack_group(
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    group: FloatArray,
    first: int,
    size: int,
) -> None:  # pragma: no cover - compiled
    """Copy worlds ``first`` .. ``first + size - 1`` of the (B, n, 2) arrays into the lanes
    ``group`` (planes 0-2 of (planes, 2, n, W): positions, velocities, bias), world innermost;
    lanes past ``size`` repeat the last world (padding whose copy is discarded)."""
    for w in range(group.shape[3]):
        b = first + min(w, size - 1)
        for i in range(pos.shape[1]):
            for a in range(2):
                group[0, a, i, w] = pos[b, i, a]
                group[1, a, i, w] = vel[b, i, a]
                group[2, a, i, w] = bias[b, i, a]


@njit(inline="always")
def advance_group(
    group: FloatArray,
    radius: FloatArray,
    inv_mass: FloatArray,
    physics: StepConstants,
    size: int,
    touch: NDArray[np.int64],
    pairs: NDArray[np.int64],
    data: FloatArray,
    escapes: NDArray[np.int64],
    split: int,
    hits: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """:func:`advance_lanes` on the lanes ``group`` (planes: positions, velocities, bias,
    desired velocities) with the scalars of ``physics`` (``split``, ``hits``: its contact
    record; ``split`` 0 records none)."""
    advance_lanes(
        group[0],
        group[1],
        group[2],
        group[3],
        radius,
        inv_mass,
        physics,
        size,
        touch,
        pairs,
        data,
        escapes,
        split,
        hits,
    )


@njit(inline="always")
def unpack_group(
    group: FloatArray,
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    first: int,
    size: int,
    group_escapes: NDArray[np.int64],
    escapes: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """The inverse of :func:`pack_group` for the ``size`` real worlds of ``group``, adding
    each world's escapes of the step to ``escapes`` (B,)."""
    for w in range(size):
        b = first + w
        for i in range(pos.shape[1]):
            for a in range(2):
                pos[b, i, a] = group[0, a, i, w]
                vel[b, i, a] = group[1, a, i, w]
                bias[b, i, a] = group[2, a, i, w]
        escapes[b] += group_escapes[w]


def _advance_batch(
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    desired: FloatArray,
    radius: FloatArray,
    inv_mass: FloatArray,
    physics: StepConstants,
    lanes: FloatArray,
    touch: NDArray[np.int64],
    pairs: NDArray[np.int64],
    data: FloatArray,
    lane_escapes: NDArray[np.int64],
    escapes: NDArray[np.int64],
    split: int,
    lane_hits: NDArray[np.int64],
    hits: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled; pinned to the pymunk world by the fidelity tests
    """One control step of B worlds held as (B, n, 2) arrays ``pos``, ``vel``, ``bias``
    driven at ``desired``: each group of W worlds is packed into ``lanes`` (groups, 4, 2, n, W)
    (:func:`pack_group`, the desired velocities into plane 3), advanced
    (:func:`advance_group`) and unpacked (:func:`unpack_group`); with ``split`` > 0, ``hits``
    (B, n) receives the step's contact record (``lane_hits`` (groups, n, W) its scratch)."""
    envs = pos.shape[0]
    width = lanes.shape[4]
    for g in prange(lanes.shape[0]):
        first = g * width
        size = min(width, envs - first)
        group = lanes[g]
        pack_group(pos, vel, bias, group, first, size)
        for w in range(width):
            b = first + min(w, size - 1)
            for i in range(pos.shape[1]):
                for a in range(2):
                    group[3, a, i, w] = desired[b, i, a]
                lane_hits[g, i, w] = 0
        advance_group(
            group,
            radius,
            inv_mass,
            physics,
            size,
            touch[g],
            pairs[g],
            data[g],
            lane_escapes[g],
            split,
            lane_hits[g],
        )
        unpack_group(group, pos, vel, bias, first, size, lane_escapes[g], escapes)
        if split > 0:
            for w in range(size):
                for i in range(pos.shape[1]):
                    hits[first + w, i] = lane_hits[g, i, w]


_advance_serial, _advance_parallel = njit_batched(_advance_batch)

PARALLEL_FROM = 16
"""Batches of at least this many worlds step on all cores; smaller ones serially (a parallel
launch costs a few microseconds)."""


class CircleBatch:
    """B worlds of one :class:`ContactModel`, stepped together: the state arrays a batched task
    step reads and writes, and the scratch of the compiled physics.

    Args:
        model: the bodies' radii and masses and the step's constants.
        num_envs: B.
        split: record contacts between the bodies below this index and those from it on
            (0: none).

    Attributes:
        pos: (B, n, 2) body positions (m), bodies in the model's order.
        vel: (B, n, 2) body velocities (m/s).
        bias: (B, n, 2) Chipmunk's overlap-correction velocities, carried between steps.
        escapes: (B,) bodies projected back inside the wall since the last :meth:`clear`.
        hits: (B, n) 1 where body k >= split touched a body below split in the last step.
    """

    def __init__(self, model: ContactModel, num_envs: int, split: int = 0) -> None:
        n = len(model.radius)
        self.model = model
        self.pos = np.zeros((num_envs, n, 2))
        self.vel = np.zeros((num_envs, n, 2))
        self.bias = np.zeros((num_envs, n, 2))
        self.escapes = np.zeros(num_envs, dtype=np.int64)
        width = min(LANES, num_envs)  # a batch smaller than a group pads nothing
        groups = -(-num_envs // width)
        self._lanes = np.zeros((groups, 4, 2, n, width))
        self._touch = np.zeros((groups, width), dtype=np.int64)
        self._lane_escapes = np.zeros((groups, width), dtype=np.int64)
        self._pairs = np.zeros((groups, model.capacity, 2), dtype=np.int64)
        self._data = np.zeros((groups, model.capacity, 6))
        self.split = int(split)
        self.hits = np.zeros((num_envs, n), dtype=np.int64)
        self._lane_hits = np.zeros((groups, n, width), dtype=np.int64)
        self._kernel = _advance_parallel if num_envs >= PARALLEL_FROM else _advance_serial

    def clear(self, rows: NDArray[np.intp]) -> None:
        """Bring worlds ``rows`` to rest for a new episode: zero velocities, bias and escapes
        (their positions are the caller's to set)."""
        self.vel[rows] = 0.0
        self.bias[rows] = 0.0
        self.escapes[rows] = 0

    def remove(self, b: int, k: int) -> None:
        """Take body k of world b out of the world: parked beyond :data:`PARKED`, 10 m from
        every other parked body, at rest (it touches nothing and meets no wall)."""
        self.pos[b, k] = (PARKED + 10.0 * k, 0.0)
        self.vel[b, k] = 0.0
        self.bias[b, k] = 0.0

    def commit(self, rows: NDArray[np.intp]) -> None:
        """Nothing to do after the rules parked bodies of worlds ``rows``: a parked body meets
        nothing here (the pymunk physics, :class:`~herd_marl.pymunk_batch.PymunkBatch`, takes
        such bodies out of its spaces)."""

    def step(self, desired: FloatArray) -> None:
        """One control step of every world, bodies driven at ``desired`` (B, n, 2)."""
        m = self.model
        self._kernel(
            self.pos,
            self.vel,
            self.bias,
            desired,
            m.radius,
            m.inv_mass,
            m.constants,
            self._lanes,
            self._touch,
            self._pairs,
            self._data,
            self._lane_escapes,
            self.escapes,
            self.split,
            self._lane_hits,
            self.hits,
        )
