"""tracking_v0's rules over B sub-envs: what its PettingZoo env (B = 1, pymunk) and both
backends of ``tracking_v0.vector_env`` run.

The kernels below loop over sub-envs (``numba.prange``) and call, for each, the compiled rules
of :mod:`herd_marl.tasks.tracking`
(:func:`~herd_marl.tasks.tracking.wander_step`,
:func:`~herd_marl.tasks.tracking.target_velocity`,
:func:`~herd_marl.tasks.tracking.nearest_distance`,
:func:`~herd_marl.tasks.tracking.tracking_reward`, the observation kernel), the action decoding of
:mod:`herd_marl.actions` and the flock field of :mod:`herd_marl.flock`. Sub-env i draws its
start and its wander from its own Generator in the PettingZoo env's order: the start positions,
the initial heading and turn rate, then one standard normal per step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import njit_batched
from herd_marl.actions import CONTINUOUS, decode_action
from herd_marl.circle_physics import PARALLEL_FROM
from herd_marl.flock import FieldConstants, field_with
from herd_marl.tasks.batch import BatchRules
from herd_marl.tasks.tracking import (
    OBSERVATION,
    TrackingConstants,
    TrackingTask,
    nearest_distance,
    target_velocity,
    tracking_observation,
    tracking_reward,
    wander_step,
)

__all__ = ["TrackingBatch"]

_DISTANCE = OBSERVATION.fixed_start("target_distance")

FloatArray = NDArray[np.float64]


def _desired(
    pos: FloatArray,
    m: int,
    kind: int,
    indices: NDArray[np.int64],
    moves: FloatArray,
    table: FloatArray,
    coefficients: FloatArray,
    field: FieldConstants,
    c: TrackingConstants,
    noise: FloatArray,
    phi: FloatArray,
    omega: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Every body's desired velocity (B, n, 2) into ``out``: the trackers' actions decoded about
    the target (``indices`` (B, M) or ``moves`` (B, M, 2) by ``kind``), the target's flight and
    wander (advanced by ``noise`` (B,)), the distractor sheep's field (eq. 1-4, fleeing the
    trackers)."""
    for b in prange(pos.shape[0]):
        trackers = pos[b, :m]
        tx = pos[b, m, 0]
        ty = pos[b, m, 1]
        for i in range(m):
            out[b, i, 0], out[b, i, 1] = decode_action(
                kind,
                indices[b, i],
                moves[b, i, 0],
                moves[b, i, 1],
                trackers[i, 0],
                trackers[i, 1],
                tx,
                ty,
                table,
                coefficients,
                True,
            )
        phi[b], omega[b] = wander_step(phi[b], omega[b], noise[b], c)
        out[b, m, 0], out[b, m, 1] = target_velocity(tx, ty, trackers, phi[b], c)
        field_with(pos[b, m + 1 :], trackers, field, out[b, m + 1 :])


def _outcome(
    rows: NDArray[np.intp],
    pos: FloatArray,
    vel: FloatArray,
    m: int,
    k: int,
    first: bool,
    c: TrackingConstants,
    low: FloatArray,
    high: FloatArray,
    nearest: FloatArray,
    tracked: NDArray[np.bool_],
    steps: NDArray[np.int64],
    tracked_steps: NDArray[np.int64],
    obs: FloatArray,
    obs32: NDArray[np.float32],
    reward: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Sub-envs ``rows`` after their physics (or, ``first``, at their start): the nearest
    tracker, whether the target is tracked, the step counts, the observations (float64 and
    float32) and, after a step, the shared reward."""
    for r in prange(rows.shape[0]):
        b = rows[r]
        trackers = pos[b, :m]
        tx = pos[b, m, 0]
        ty = pos[b, m, 1]
        nearest[b] = nearest_distance(tx, ty, trackers)
        tracked[b] = nearest[b] <= c.tracking_radius
        if not first:
            steps[b] += 1
            tracked_steps[b] += tracked[b]
        tracking_observation(
            trackers,
            vel[b, :m],
            pos[b, m : m + 1],
            vel[b, m : m + 1],
            pos[b, m + 1 :],
            k,
            c.arena_radius,
            1.0 if tracked[b] else 0.0,
            low,
            high,
            obs[b],
        )
        value = 0.0 if first else tracking_reward(tracked[b], nearest[b], c)
        for i in range(m):
            reward[b, i] = value
            for j in range(obs.shape[2]):
                obs32[b, i, j] = obs[b, i, j]


_desired_serial, _desired_parallel = njit_batched(_desired)
_outcome_serial, _outcome_parallel = njit_batched(_outcome)


class TrackingBatch(BatchRules):
    """B tracking sub-envs as arrays (module docstring); built by ``TrackingTask.batch_rules``.

    Attributes:
        phi: (B,) wander heading of each target (rad).
        omega: (B,) its turn rate (rad/s).
        nearest: (B,) distance from the target to its nearest tracker (m).
        tracked: (B,) whether the target is tracked.
        steps: (B,) steps of the episode so far.
        tracked_steps: (B,) those on which the target was tracked.
    """

    task: TrackingTask

    def __init__(
        self,
        task: TrackingTask,
        num_envs: int,
        action_types: Mapping[str, Any],
        max_cycles: int,
        physics: str = "numba",
    ) -> None:
        super().__init__(task, num_envs, action_types, max_cycles, physics=physics)
        (self._role,) = task.roles()
        self._actions = self.action_types[self._role.prefix]
        self.phi = np.zeros(num_envs)
        self.omega = np.zeros(num_envs)
        self.nearest = np.zeros(num_envs)
        self.tracked = np.zeros(num_envs, dtype=np.bool_)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.tracked_steps = np.zeros(num_envs, dtype=np.int64)
        self._noise = np.zeros(num_envs)
        self._obs = np.zeros((num_envs, task.num_trackers, task.obs_size))
        self._all = np.arange(num_envs, dtype=np.intp)
        self._no_moves = np.zeros((num_envs, task.num_trackers, 2))
        self._no_indices = np.zeros((num_envs, task.num_trackers), dtype=np.int64)
        parallel = num_envs >= PARALLEL_FROM
        self._desired_kernel = _desired_parallel if parallel else _desired_serial
        self._outcome_kernel = _outcome_parallel if parallel else _outcome_serial
        self._field, self._custom = self.sheep_field(task.num_sheep > 0)

    def group_sizes(self) -> dict[str, int]:
        return {"herder": self.task.num_trackers, "target": 1, "sheep": self.task.num_sheep}

    def begin(self, rows: Sequence[int]) -> None:
        for b in rows:
            self.phi[b], self.omega[b] = self.task.initial_wander(self.rngs[b])
        index = np.asarray(rows, dtype=np.intp)
        self.steps[index] = 0
        self.tracked_steps[index] = 0
        self._observe(index, first=True)

    def desired(self, actions: Mapping[str, NDArray[Any]]) -> None:
        sheep = self.slices["sheep"]
        # a behaviour of the task's own draws before the target's wander, as it always has
        flocks = [self.flock_velocities(b, sheep) for b in range(self.num_envs) if self._custom]
        for b, rng in enumerate(self.rngs):
            self._noise[b] = rng.standard_normal()
        a = self._actions
        chosen = actions[self._role.prefix]
        if a.kind == CONTINUOUS:
            indices, moves = self._no_indices, np.asarray(chosen, dtype=np.float64)
        else:
            indices, moves = chosen, self._no_moves
        self._desired_kernel(
            self.physics.pos,
            self.task.num_trackers,
            a.kind,
            indices,
            moves,
            a.table,
            a.coefficients,
            self._field,
            self.task.constants,
            self._noise,
            self.phi,
            self.omega,
            self.desired_velocities,
        )
        for b, flock in enumerate(flocks):
            self.desired_velocities[b, sheep] = flock

    def outcome(self) -> None:
        self._observe(self._all, first=False)

    def _observe(self, rows: NDArray[np.intp], first: bool) -> None:
        columns = self.task.observation_columns
        self._outcome_kernel(
            rows,
            self.physics.pos,
            self.physics.vel,
            self.task.num_trackers,
            self.task.observed_sheep,
            first,
            self.task.constants,
            columns.low,
            columns.high,
            self.nearest,
            self.tracked,
            self.steps,
            self.tracked_steps,
            self._obs,
            self.observations[self._role.prefix],
            self.rewards[self._role.prefix],
        )

    def state(self) -> NDArray[np.float32]:
        return self.task.batched_state(self.physics.pos, self.physics.vel, self.phi)

    def infos(self, b: int, agents: Sequence[str]) -> dict[str, dict[str, Any]]:
        steps = int(self.steps[b])
        shared = {
            "nearest_distance": float(self.nearest[b]),
            "tracked": bool(self.tracked[b]),
            "tracked_fraction": int(self.tracked_steps[b]) / steps if steps else 0.0,
            "escapes": int(self.physics.escapes[b]),
        }
        index = self.task.agent_index
        return {
            agent: {"distance": float(self._obs[b, index[agent], _DISTANCE]), **shared}
            for agent in agents
        }
