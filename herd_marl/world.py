"""The pymunk world: a circular wall and named groups of velocity-controlled circle bodies.

A task declares its body groups (``"herder"`` and ``"sheep"`` for herding; trackers, a target,
hunters, prey for the other tasks) and the world simulates them: every control step the caller
gives a desired velocity per body, the world applies it before each of ``substeps`` pymunk steps
(pymunk keeps velocities but contacts change them, so they are re-applied) and reads positions and
velocities back as numpy arrays. The whole ``pymunk.Space`` is rebuilt at every :meth:`World.reset`
so no state leaks between episodes (only the wall's static segments, which carry no state, move
from the old space to the new one). A replaced space is freed at once by reference counting: no
reference cycle runs through it (pymunk's collision handlers keep their space, so the world cuts
that link when it drops a space; otherwise every old space with its C buffers would wait for a
full garbage collection, which is what made hunting episodes grow the process by kilobytes).

Copies (``pickle``, ``copy.deepcopy``) continue exactly like the original, also while bodies
touch. Chipmunk keeps state between steps that pymunk cannot read or write: the bias velocities
of its overlap correction, the contact impulses it warm-starts from, and the incremental
bounding-box tree whose pair order decides the order in which the solver visits contacts. So a
copy does not snapshot the space: the world logs what it was given since its last reset (the
start positions, the force records of every step, 16 bytes per body and step, and the removals)
and the copy rebuilds the space from them, step by step, then checks that it arrived at the
pickled body states bit for bit.

Reads and writes go through ``pymunk.batch`` (one C call for all bodies instead of ~3 us of
Python per body). The batch API iterates bodies in Chipmunk's own order and also reports the
wall's static body, so records are mapped to our bodies by id once per reset or removal, never
by position in the list. Without collision handlers the world calls Chipmunk's step directly
(pymunk's ``Space.step`` adds only bookkeeping for changes made during a step).

pymunk has no continuous collision detection. Thick wall segments and small substeps make
tunnelling unlikely; a body whose centre is found beyond the wall after a step anyway is projected
back inside, its outward velocity removed, and counted in :attr:`World.escapes`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pb
from numpy.typing import NDArray

from herd_marl._jit import njit
from herd_marl._pymunk_access import BodyIO, release
from herd_marl.config import WorldParams

__all__ = ["BodyGroup", "World"]

FloatArray = NDArray[np.float64]

_FLOAT64 = np.dtype(np.float64)

_NO_BODIES: FloatArray = np.zeros((0, 2))
_NO_BODIES.flags.writeable = False
"""The (0, 2) positions or velocities of a group that has no bodies (or does not exist)."""

_COLLISION_SLOP = 0.002
"""Allowed overlap of shapes (m); pymunk's default of 0.1 is meant for pixels, not metres."""


class _ContactRecorder:
    """The ``pre_solve`` callback of the world's collision handlers: records touching bodies.

    It holds the shape-to-body map and the contact sets, and no reference to the world or the
    space, so the callback adds no reference cycle through the space it is registered in.
    """

    __slots__ = ("contacts", "owner")

    def __init__(self) -> None:
        self.owner: dict[pymunk.Shape, tuple[str, int]] = {}
        """(group, index) of every body's shape."""
        self.contacts: dict[tuple[str, str], set[tuple[int, int]]] = {}
        """Per recorded (group_a, group_b): the (index in a, index in b) pairs that touched."""

    def __call__(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        group_a, group_b = data  # type: ignore[misc]
        shape_a, shape_b = arbiter.shapes
        owner_a = self.owner.get(shape_a)
        owner_b = self.owner.get(shape_b)
        if owner_a is None or owner_b is None:
            return
        if owner_a[0] != group_a:
            owner_a, owner_b = owner_b, owner_a
        self.contacts[(group_a, group_b)].add((owner_a[1], owner_b[1]))


@njit
def _scale_rows(
    gain: FloatArray, value: FloatArray, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """``out[k] = gain[k, 0] * value[k]`` for (n, 1) gains and (n, 2) rows: the products that
    ``np.multiply(gain, value, out=out)`` computes, without its per-call overhead."""
    for k in range(out.shape[0]):
        g = gain[k, 0]
        out[k, 0] = g * value[k, 0]
        out[k, 1] = g * value[k, 1]


@njit
def _max_radius(records: FloatArray, col: int) -> float:  # pragma: no cover - compiled
    """Largest distance from the origin of the points ``records[k, col:col + 2]``."""
    best = 0.0
    for k in range(records.shape[0]):
        x = records[k, col]
        y = records[k, col + 1]
        best = max(best, x * x + y * y)
    return math.sqrt(best)


@dataclass(frozen=True)
class BodyGroup:
    """A named group of identical circle bodies.

    Attributes:
        name: the group's name, used as the key of positions and velocities.
        radius: radius of each body (m).
        mass: mass of each body (kg); bodies never rotate.
    """

    name: str
    radius: float
    mass: float


class World:
    """Circular arena of radius ``params.arena_radius`` at the origin holding body groups.

    Args:
        params: arena, integration and wall parameters.
        groups: the body groups, in a fixed order (it is the order of the state vector).
    """

    def __init__(self, params: WorldParams, groups: Sequence[BodyGroup]) -> None:
        names = [group.name for group in groups]
        if len(set(names)) != len(names):
            raise ValueError(f"groups must have distinct names, got {names}")
        self.params = params
        self.groups: dict[str, BodyGroup] = {group.name: group for group in groups}
        self.arena_radius = params.arena_radius
        self._substep_dt = params.dt / params.substeps
        self._contact_pairs: set[tuple[str, str]] = set()
        self._recorder = _ContactRecorder()
        self.space: pymunk.Space = pymunk.Space()
        self._bodies: dict[str, list[pymunk.Body]] = {name: [] for name in names}
        self._slices: dict[str, slice] = {n: slice(0, 0) for n in names}
        # the batch read's record layout: which columns hold position and velocity
        self._get_fields = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
        layout = pb.get_body_layout(self._get_fields)
        self._pos_col = layout[pb.BodyFields.POSITION][0]
        self._vel_col = layout[pb.BodyFields.VELOCITY][0]
        self._pos_cols = slice(self._pos_col, self._pos_col + 2)
        self._vel_cols = slice(self._vel_col, self._vel_col + 2)
        self._stride = layout.float_stride
        self._records: FloatArray = np.zeros((0, self._stride))
        self._views: tuple[dict[str, FloatArray], dict[str, FloatArray]] | None = (
            {n: _NO_BODIES for n in names},
            {n: _NO_BODIES for n in names},
        )
        """Per group, views of this step's positions and velocities; made on first read
        (:meth:`_group_views`), None until then."""
        self.escapes = 0
        self.time = 0.0
        self.generation = 0
        """Counts re-indexings of the bodies (every reset and removal): what others cache
        about body indices is stale once it changes."""
        # the episode's inputs since the last reset, which a copy replays (see __getstate__)
        self._start: dict[str, FloatArray] | None = None
        self._log = bytearray()
        self._steps = 0
        self._removals: list[tuple[int, str, list[int]]] = []
        # pymunk never frees a batch Buffer's C arrays, so the world keeps three for its life
        self._id_buffer = pb.Buffer()
        self._set_buffer = pb.Buffer()
        self._get_buffer = pb.Buffer()
        self._wall_body = pymunk.Body(body_type=pymunk.Body.STATIC)
        self._wall = [
            pymunk.Segment(self._wall_body, a, b, params.wall_thickness)
            for a, b in self._wall_chords()
        ]

    # ------------------------------------------------------------------ copying
    def __getstate__(self) -> dict[str, object]:
        """The world's parameters and its episode's inputs, not its pymunk space.

        Vector-env wrappers (SuperSuit, RLlib) copy envs by pickling them. A snapshot of the
        space would lose what Chipmunk keeps between steps (see the module docstring), so the
        copy replays the episode instead; the body records and counters are kept to check it.
        """
        return {
            "params": self.params,
            "groups": list(self.groups.values()),
            "contact_pairs": sorted(self._contact_pairs),
            "start": self._start,
            "log": bytes(self._log),
            "steps": self._steps,
            "removals": list(self._removals),
            "records": self._records.tobytes(),
            "escapes": self.escapes,
            "time": self.time,
            "generation": self.generation,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild the world and replay its episode (:meth:`__getstate__`).

        Raises:
            RuntimeError: the replay did not reach the pickled state bit for bit, which happens
                only if bodies were changed through ``world.space`` instead of the world.
        """
        World.__init__(self, state["params"], state["groups"])
        self._contact_pairs = set(state["contact_pairs"])
        if state["start"] is not None:
            self._replay(state["start"], state["log"], state["steps"], state["removals"])
            replayed = (self._records.tobytes(), self.escapes, self.time)
            if replayed != (state["records"], state["escapes"], state["time"]):
                raise RuntimeError(
                    "could not copy the world: replaying its episode since the last reset did "
                    "not give the pickled body states; bodies changed through world.space "
                    "instead of World.reset / World.step / World.remove cannot be copied"
                )
        self.generation = state["generation"]

    def _replay(
        self,
        start: Mapping[str, FloatArray],
        log: bytes,
        steps: int,
        removals: Sequence[tuple[int, str, list[int]]],
    ) -> None:
        """Reset to ``start``, then run ``steps`` steps with the logged force records and the
        removals at the step counts they happened at (re-logging both as it goes)."""
        self.reset(start)
        pending = list(removals)
        offset = 0
        for step in range(steps + 1):
            while pending and pending[0][0] == step:
                _, group, indices = pending.pop(0)
                self.remove(group, indices)
            if step == steps:
                break
            forces = self._force_records
            forces.reshape(-1)[:] = np.frombuffer(log, np.float64, forces.size, offset)
            offset += forces.nbytes
            self._advance()

    # ------------------------------------------------------------------ building
    def record_contacts(self, group_a: str, group_b: str) -> None:
        """Record, at every step, which bodies of ``group_a`` touched bodies of ``group_b``.

        Uses a pymunk collision handler (``pre_solve`` fires for every touching pair in every
        substep). Takes effect from the next :meth:`reset`.
        """
        for name in (group_a, group_b):
            if name not in self.groups:
                raise ValueError(f"unknown body group {name!r}; groups: {list(self.groups)}")
        self._contact_pairs.add((group_a, group_b))

    def reset(self, positions: Mapping[str, FloatArray]) -> None:
        """Rebuild the space with bodies at ``positions[group]`` (shape (n, 2), metres), at rest."""
        missing = set(self.groups) - set(positions)
        if missing:
            raise ValueError(f"reset needs positions for groups {sorted(missing)}")
        space = pymunk.Space()
        space.collision_slop = _COLLISION_SLOP
        space.iterations = self.params.solver_iterations
        # no damping memory: each substep a body's velocity becomes exactly force / mass * dt,
        # the commanded velocity (see step)
        space.damping = 0.0
        # the wall's static body and segments move from the old space into the new one
        # (building 64 segments anew cost ~2/3 of a reset); shapes keep pymunk's defaults
        # friction = elasticity = 0 (frictionless, inelastic); everything is added in one
        # call, wall first, in a fixed order
        old = self._wall_body.space
        if old is not None:
            old.remove(self._wall_body, *self._wall)
        release(self.space)
        recorder = self._recorder
        recorder.owner = {}
        types = {name: k + 1 for k, name in enumerate(self.groups)}
        objects: list[pymunk.Body | pymunk.Shape] = [self._wall_body, *self._wall]
        self._start = {}
        for name, group in self.groups.items():
            xy = np.asarray(positions[name], dtype=np.float64).reshape(-1, 2)
            self._start[name] = xy.copy()
            bodies = []
            for x, y in xy.tolist():
                body = pymunk.Body(group.mass, math.inf)
                body.position = (x, y)
                shape = pymunk.Circle(body, group.radius)
                shape.collision_type = types[name]
                objects += (body, shape)
                bodies.append(body)
            self._bodies[name] = bodies
        space.add(*objects)
        recorder.contacts = {pair: set() for pair in self._contact_pairs}
        for group_a, group_b in self._contact_pairs:
            space.on_collision(
                types[group_a], types[group_b], pre_solve=recorder, data=(group_a, group_b)
            )
        self.space = space
        self.escapes = 0
        self.time = 0.0
        self._log.clear()
        self._steps = 0
        self._removals = []
        self._index_bodies()
        self._read_back()

    def _wall_chords(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """End points of the wall's segments: a closed polygon of thick chords whose inner
        surface is the circle of radius R."""
        n = self.params.wall_segments
        thickness = self.params.wall_thickness
        # the inner surface of a chord of radius rv with thickness t lies at rv cos(pi/n) - t
        rv = (self.arena_radius + thickness) / math.cos(math.pi / n)
        angles = np.linspace(0.0, 2.0 * math.pi, n + 1)
        corners = [(rv * math.cos(a), rv * math.sin(a)) for a in angles]
        return list(itertools.pairwise(corners))

    def _index_bodies(self) -> None:
        """Map the batch API's record order to our (group, index) order, by body id, and
        prepare the per-step batch calls."""
        self.generation += 1
        ordered = [body for name in self.groups for body in self._bodies[name]]
        self._slices: dict[str, slice] = {}
        start = 0
        for name in self.groups:
            count = len(self._bodies[name])
            self._slices[name] = slice(start, start + count)
            start += count
        owner = self._recorder.owner
        for name, bodies in self._bodies.items():
            for k, body in enumerate(bodies):
                for shape in body.shapes:
                    owner[shape] = (name, k)
        buffer = self._id_buffer
        buffer.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, buffer)
        ids = np.frombuffer(buffer.int_buf(), dtype=np.uintp).copy()
        position_of = {int(body_id): k for k, body_id in enumerate(ids)}
        self._perm = np.array([position_of[body.id] for body in ordered], dtype=np.intp)
        self._group_perm = {name: self._perm[part] for name, part in self._slices.items()}
        self._n_records = len(ids)
        # Chipmunk keeps bodies in insertion order until one is removed, so right after a
        # reset our order is the batch order (the static body's record comes last) and every
        # group is a contiguous block of records: writes and reads are then slices
        in_order = bool(np.array_equal(self._perm, np.arange(len(ordered))))
        # desired velocities and the forces that reach them, in batch order; the static
        # body's records stay 0 (its mass is 0, so it never gets a force)
        self._vel_records = np.zeros((self._n_records, 2))
        mass = np.zeros((self._n_records, 1))
        mass[self._perm, 0] = [body.mass for body in ordered]
        self._gain = mass / self._substep_dt
        self._force_records = np.zeros((self._n_records, 2))
        self._force_blocks: dict[str, tuple[FloatArray, FloatArray]] | None = None
        if in_order:
            self._force_blocks = {
                name: (self._gain[part], self._force_records[part])
                for name, part in self._slices.items()
            }
        self._force_bytes = memoryview(self._force_records).cast("B")  # what a step logs
        self._io = BodyIO(
            self.space,
            self._set_buffer,
            self._get_buffer,
            self._force_records,
            self._get_fields,
            self._stride,
            direct_step=not self._contact_pairs,
        )
        self._in_order = in_order
        self._rows_of: FloatArray | None = None
        self._rows: FloatArray = _NO_BODIES

    # ------------------------------------------------------------------ stepping
    def step(self, velocities: Mapping[str, FloatArray] | FloatArray) -> int:
        """Advance one control step ``params.dt`` with the desired velocity of every body.

        Args:
            velocities: ``velocities[group]`` of shape (n, 2) in m/s, a group left out held at
                rest; or one float64 array (bodies, 2) of every body in group order (the
                groups' order, then their bodies'), as a task's compiled step writes it.

        Returns:
            The number of bodies found outside the wall and projected back in this step.
        """
        blocks = self._force_blocks
        forces = self._force_records
        if type(velocities) is np.ndarray:
            n = len(self._perm)
            # (an unpickled array may carry an equal dtype that is another object)
            if velocities.dtype != _FLOAT64 or velocities.shape != (n, 2):
                raise ValueError(
                    f"velocities of shape {velocities.shape} and dtype {velocities.dtype} "
                    f"given, expected float64 of shape ({n}, 2): one row per body in group order"
                )
            if blocks is not None:  # one compiled write of every body's force
                _scale_rows(self._gain[:n], velocities, forces[:n])
                return self._advance()
            velocities = {name: velocities[part] for name, part in self._slices.items()}
        if blocks is not None:
            if len(velocities) < len(self.groups):
                forces.fill(0.0)  # a group left out is held at rest
            for name, value in velocities.items():
                gain, out = blocks[name]
                if (
                    type(value) is np.ndarray
                    and value.dtype is _FLOAT64
                    and value.shape == out.shape
                ):
                    _scale_rows(gain, value, out)  # one compiled call, ~0.4 us less
                else:  # other dtypes, lists, broadcasting, a wrong shape (numpy raises)
                    np.multiply(gain, value, out=out)
        else:  # bodies were removed: groups are scattered over the records
            records = self._vel_records
            records.fill(0.0)
            for name, value in velocities.items():
                records[self._group_perm[name]] = value
            np.multiply(self._gain, records, out=forces)
        return self._advance()

    def _advance(self) -> int:
        """Run the substeps with the force records as written, then read the state back."""
        # Chipmunk integrates positions *before* it solves contacts, so a velocity written
        # straight into a body would drive it into the wall unopposed. With damping 0 a force
        # m v / dt makes the velocity exactly v in the velocity step, which comes *before* the
        # contact solver, so contacts still correct it. Forces are cleared after every pymunk
        # step, so the same forces are written again before each substep.
        for contacts in self._recorder.contacts.values():
            contacts.clear()
        self._log += self._force_bytes
        self._steps += 1
        self._io.step(self.params.substeps, self._substep_dt)
        self.time += self.params.dt
        self._read_back()
        escaped = self._contain()
        self.escapes += escaped
        return escaped

    def _read_back(self) -> None:
        view = self._io.read()
        if view.shape[0] != self._n_records:
            raise RuntimeError(
                "the pymunk space holds other bodies than the world indexed; add and remove "
                "bodies through World.reset and World.remove, not world.space"
            )
        # a copy (slice + copy, or fancy indexing) so that containment may correct the arrays
        # in place and arrays handed out earlier keep their values
        if not self._in_order:
            records = view[self._perm]
        else:
            if view is not self._rows_of:
                # the fast read hands out one view for every read of as many bodies
                self._rows_of = view
                self._rows = view[: len(self._perm)]
            records = self._rows.copy()
        self._records = records
        self._views = None

    def _group_views(self) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
        """Per group, views of this step's positions and velocities, made at most once a step
        (a reader of the arrays, the batched rules, never asks for them)."""
        if self._views is None:
            records, pos, vel = self._records, self._pos_cols, self._vel_cols
            self._views = (
                {name: records[part, pos] for name, part in self._slices.items()},
                {name: records[part, vel] for name, part in self._slices.items()},
            )
        return self._views

    def _contain(self) -> int:
        """Project bodies whose centre crossed the wall back inside; return how many."""
        if _max_radius(self._records, self._pos_col) <= self.arena_radius:
            return 0
        # views of this step's records (all bodies, group order): corrections land in them
        pos = self._records[:, self._pos_cols]
        vel = self._records[:, self._vel_cols]
        radius_sq = pos[:, 0] * pos[:, 0] + pos[:, 1] * pos[:, 1]
        escaped = 0
        for name, part in self._slices.items():
            bodies = self._bodies[name]
            radius = np.sqrt(radius_sq[part])
            limit = self.arena_radius - self.groups[name].radius
            for k in np.flatnonzero(radius > self.arena_radius).tolist():
                row = part.start + k
                unit = pos[row] / radius[k]
                pos[row] = unit * limit
                outward = float(vel[row] @ unit)
                if outward > 0.0:
                    vel[row] -= outward * unit
                bodies[k].position = (float(pos[row, 0]), float(pos[row, 1]))
                bodies[k].velocity = (float(vel[row, 0]), float(vel[row, 1]))
                escaped += 1
        return escaped

    def remove(self, group: str, indices: Sequence[int]) -> None:
        """Take bodies ``indices`` of ``group`` out of the world (e.g. captured prey)."""
        doomed = set(int(k) for k in indices)
        bodies = self._bodies[group]
        for k in doomed:
            if not 0 <= k < len(bodies):
                raise IndexError(f"{group} has {len(bodies)} bodies, no index {k}")
        for k in sorted(doomed):
            body = bodies[k]
            self.space.remove(body, *body.shapes)
        self._bodies[group] = [b for k, b in enumerate(bodies) if k not in doomed]
        self._recorder.owner = {}
        self._removals.append((self._steps, group, sorted(doomed)))
        self._index_bodies()
        self._read_back()

    # ------------------------------------------------------------------ reading
    def positions(self, group: str) -> FloatArray:
        """Positions of ``group``'s bodies, shape (n, 2), metres (a view: do not modify)."""
        return self._group_views()[0][group]

    def read_into(self, pos: FloatArray, vel: FloatArray) -> None:
        """Copy every body's position and velocity, in group order, into ``pos`` and ``vel``
        (each (bodies in the world, 2))."""
        records = self._records
        pos[:] = records[:, self._pos_cols]
        vel[:] = records[:, self._vel_cols]

    def positions_by_group(self) -> dict[str, FloatArray]:
        """Every group's positions by name (views, as :meth:`positions`)."""
        return dict(self._group_views()[0])

    def velocities(self, group: str) -> FloatArray:
        """Velocities of ``group``'s bodies, shape (n, 2), m/s (a view: do not modify)."""
        return self._group_views()[1][group]

    def count(self, group: str) -> int:
        """Number of bodies currently in ``group``."""
        return len(self._bodies[group])

    def contacts(self, group_a: str, group_b: str) -> set[tuple[int, int]]:
        """Pairs (index in group_a, index in group_b) that touched during the last step."""
        return self._recorder.contacts[(group_a, group_b)]

    @property
    def sheep_positions(self) -> FloatArray:
        """Positions of the ``"sheep"`` group (N x 2, metres); empty if there is none."""
        return self._group_views()[0].get("sheep", _NO_BODIES)

    @property
    def herder_positions(self) -> FloatArray:
        """Positions of the ``"herder"`` group (M x 2, metres); empty if there is none."""
        return self._group_views()[0].get("herder", _NO_BODIES)

    @property
    def sheep_velocities(self) -> FloatArray:
        """Velocities of the ``"sheep"`` group (N x 2, m/s); empty if there is none."""
        return self._group_views()[1].get("sheep", _NO_BODIES)

    @property
    def herder_velocities(self) -> FloatArray:
        """Velocities of the ``"herder"`` group (M x 2, m/s); empty if there is none."""
        return self._group_views()[1].get("herder", _NO_BODIES)
