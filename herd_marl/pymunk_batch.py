"""B pymunk worlds behind the array interface of the circle physics: the reference physics of
every task's simulator.

A task's batched rules (:class:`~herd_marl.tasks.batch.BatchRules`) read and write the bodies of
B sub-envs as (B, n, 2) position and velocity arrays and ask their physics to step them at
desired velocities. Two physics serve that interface: the compiled circle physics
(:class:`~herd_marl.circle_physics.CircleBatch`, the numba backend) and :class:`PymunkBatch`,
one :class:`~herd_marl.world.World` per sub-env (the pymunk backend, and with B = 1 the
PettingZoo env). Here a step hands each world its row of desired velocities and copies the
world's bodies back into the arrays, so a rule sees the same numbers on either physics.

A body the rules take out of the world (a captured prey) is parked, as on the circle physics:
its position moved beyond :data:`~herd_marl.circle_physics.PARKED`; the rules then call
:meth:`PymunkBatch.commit` for the sub-envs concerned, which removes such bodies from their
pymunk spaces, so they meet nothing from the next step on; their rows stay parked.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from herd_marl.circle_physics import PARKED
from herd_marl.config import WorldParams
from herd_marl.world import BodyGroup, World

__all__ = ["PymunkBatch"]

FloatArray = NDArray[np.float64]


class PymunkBatch:
    """B pymunk worlds of the same body groups, as arrays (module docstring).

    Args:
        world_params: the world of every sub-env.
        groups: the body groups, in the order of the arrays' bodies.
        slices: each group's slice of the arrays' bodies, by name (those of the rules).
        num_envs: B.
        split: record contacts between the bodies below this index and those from it on (0:
            none); it must fall between two groups.

    Attributes:
        worlds: sub-env i's pymunk world.
        pos: (B, n, 2) body positions (m), groups in order.
        vel: (B, n, 2) body velocities (m/s).
        bias: (B, n, 2) zeros: pymunk keeps its overlap correction inside its space.
        escapes: (B,) bodies projected back inside the wall since the last :meth:`clear`.
        hits: (B, n) 1 where body k >= split touched a body below split in the last step.
    """

    def __init__(
        self,
        world_params: WorldParams,
        groups: Sequence[BodyGroup],
        slices: Mapping[str, slice],
        num_envs: int,
        split: int = 0,
    ) -> None:
        self.worlds = [World(world_params, groups) for _ in range(num_envs)]
        self.slices = dict(slices)
        n = max((part.stop for part in self.slices.values()), default=0)
        self.pos = np.zeros((num_envs, n, 2))
        self.vel = np.zeros((num_envs, n, 2))
        self.bias = np.zeros((num_envs, n, 2))
        self.escapes = np.zeros(num_envs, dtype=np.int64)
        self.hits = np.zeros((num_envs, n), dtype=np.int64)
        self.split = int(split)
        self._pairs: list[tuple[str, str]] = []
        if split:
            below = [g.name for g in groups if self.slices[g.name].stop <= split]
            above = [g.name for g in groups if self.slices[g.name].start >= split]
            if len(below) + len(above) != len(groups):
                raise ValueError(f"split={split} falls inside a body group: {self.slices}")
            self._pairs = [(a, b) for a in below for b in above]
            for world in self.worlds:
                for a, b in self._pairs:
                    world.record_contacts(a, b)
        self._rows_of_env = self._views()
        """Per sub-env, views of its rows of ``pos`` and ``vel`` (made once: read every step)."""
        self._in = np.ones((num_envs, n), dtype=np.bool_)
        """Whether body k of sub-env b is in its world (not removed)."""
        self._rows: list[dict[str, NDArray[np.intp]] | None] = [None] * num_envs
        """Per sub-env, once a body was removed: the array rows of each group's bodies still
        in the world, in the world's order; None while every body is in."""

    def _views(self) -> list[tuple[FloatArray, FloatArray]]:
        return [(self.pos[b], self.vel[b]) for b in range(len(self.worlds))]

    def __getstate__(self) -> dict[str, object]:
        return {k: v for k, v in self.__dict__.items() if k != "_rows_of_env"}

    def __setstate__(self, state: dict[str, object]) -> None:
        """A copy's views are of its own arrays (a copied view would be an array apart)."""
        self.__dict__.update(state)
        self._rows_of_env = self._views()

    def clear(self, rows: NDArray[np.intp]) -> None:
        """New episodes for sub-envs ``rows``: each world rebuilt with its bodies at the rows'
        positions (the caller's to set), at rest."""
        for b in np.asarray(rows).tolist():
            pos = self.pos[b]
            self.worlds[b].reset({name: pos[part] for name, part in self.slices.items()})
            self._in[b] = True
            self._rows[b] = None
        self.vel[rows] = 0.0
        self.escapes[rows] = 0
        self.hits[rows] = 0

    def step(self, desired: FloatArray) -> None:
        """One control step of every world, bodies driven at ``desired`` (B, n, 2)."""
        if self._pairs:
            self.hits.fill(0)
        for b, world in enumerate(self.worlds):
            live = self._rows[b]
            if live is None:
                world.step(desired[b])
            else:
                world.step({name: desired[b, rows] for name, rows in live.items()})
            self._read(b, world, live)

    def _read(self, b: int, world: World, live: dict[str, NDArray[np.intp]] | None) -> None:
        """Copy world b's bodies, escapes and contacts into the arrays."""
        if live is None:
            world.read_into(*self._rows_of_env[b])
        else:
            for name, rows in live.items():
                self.pos[b, rows] = world.positions(name)
                self.vel[b, rows] = world.velocities(name)
        self.escapes[b] = world.escapes
        if not self._pairs:
            return
        for group_a, group_b in self._pairs:
            first = self.slices[group_b].start
            for _, k in world.contacts(group_a, group_b):
                self.hits[b, first + k if live is None else live[group_b][k]] = 1

    def commit(self, rows: NDArray[np.intp]) -> None:
        """Take the bodies the rules parked in this step in sub-envs ``rows`` out of their
        worlds."""
        parked = (self.pos[rows, :, 0] >= PARKED) & self._in[rows]
        for r, b in enumerate(np.asarray(rows).tolist()):
            if not parked[r].any():
                continue
            world = self.worlds[b]
            live = self._rows[b] or {
                name: np.arange(part.start, part.stop) for name, part in self.slices.items()
            }
            for name, index in live.items():
                gone = parked[r, index]
                if gone.any():
                    world.remove(name, np.flatnonzero(gone).tolist())
                    live[name] = index[~gone]
            self._in[b] &= ~parked[r]
            self._rows[b] = live
            self.vel[b, parked[r]] = 0.0
