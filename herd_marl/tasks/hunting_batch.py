"""hunting_v0's rules over B sub-envs: what its PettingZoo env (B = 1, pymunk) and both
backends of ``hunting_v0.vector_env`` run.

The kernels loop over sub-envs (``numba.prange``) and call, for each, the compiled functions of
:mod:`herd_marl.tasks.hunting`: :func:`~herd_marl.tasks.hunting.nearest_points` (the reference
point of every agent's discrete actions), the observation kernels
:func:`~herd_marl.tasks.hunting.hunter_observation` and
:func:`~herd_marl.tasks.hunting.prey_observation`, the action decoding of
:mod:`herd_marl.actions` and the flock field of :mod:`herd_marl.flock` (scripted prey flee the
hunters over the live prey only, in their index order, as the world's shrinking prey group
does). A capture is a contact between a hunter and a prey in any substep, recorded by the
physics below whose split the hunters lie (the pymunk worlds' ``pre_solve`` record, or the
circle physics' own); a captured prey's body is then taken out of the world (parked beyond
:data:`~herd_marl.circle_physics.PARKED`), so shapes never change. With the potential field the
task draws no random number after its start; scripted prey of another behaviour are moved by it
per sub-env after the kernels (the plain-numpy path), drawing from the sub-env's Generator.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import njit_batched
from herd_marl.actions import CONTINUOUS, decode_action
from herd_marl.circle_physics import PARALLEL_FROM, PARKED
from herd_marl.flock import FieldConstants, field_with
from herd_marl.tasks.batch import BatchRules
from herd_marl.tasks.hunting import (
    HuntingTask,
    hunter_observation,
    nearest_points,
    prey_observation,
)

__all__ = ["HuntingBatch"]

FloatArray = NDArray[np.float64]


def _desired(
    pos: FloatArray,
    m: int,
    alive: NDArray[np.bool_],
    kind: int,
    hunter_indices: NDArray[np.int64],
    hunter_moves: FloatArray,
    hunter_table: FloatArray,
    hunter_coefficients: FloatArray,
    learnable_prey: bool,
    prey_indices: NDArray[np.int64],
    prey_moves: FloatArray,
    prey_table: FloatArray,
    prey_coefficients: FloatArray,
    field: FieldConstants,
    live: FloatArray,
    flee: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Every body's desired velocity (B, n, 2) into ``out``: the hunters' actions decoded about
    their nearest live prey; the live prey's actions decoded about their nearest hunter
    (``learnable_prey``) or their field over the live prey (eq. 1-4, fleeing the hunters);
    captured prey at rest. ``live`` and ``flee`` (B, K, 2) are scratch."""
    for b in prange(pos.shape[0]):
        hunters = pos[b, :m]
        count = 0
        for k in range(alive.shape[1]):
            if alive[b, k]:
                live[b, count, 0] = pos[b, m + k, 0]
                live[b, count, 1] = pos[b, m + k, 1]
                count += 1
        reference = nearest_points(hunters, live[b, :count])
        for i in range(m):
            out[b, i, 0], out[b, i, 1] = decode_action(
                kind,
                hunter_indices[b, i],
                hunter_moves[b, i, 0],
                hunter_moves[b, i, 1],
                hunters[i, 0],
                hunters[i, 1],
                reference[i, 0],
                reference[i, 1],
                hunter_table,
                hunter_coefficients,
                True,
            )
        if not learnable_prey:
            field_with(live[b, :count], hunters, field, flee[b, :count])
        row = 0
        for k in range(alive.shape[1]):
            body = m + k
            if not alive[b, k]:
                out[b, body, 0] = 0.0
                out[b, body, 1] = 0.0
            elif not learnable_prey:
                out[b, body, 0] = flee[b, row, 0]
                out[b, body, 1] = flee[b, row, 1]
                row += 1
            else:
                near = nearest_points(pos[b, body : body + 1], hunters)
                out[b, body, 0], out[b, body, 1] = decode_action(
                    kind,
                    prey_indices[b, k],
                    prey_moves[b, k, 0],
                    prey_moves[b, k, 1],
                    pos[b, body, 0],
                    pos[b, body, 1],
                    near[0, 0],
                    near[0, 1],
                    prey_table,
                    prey_coefficients,
                    True,
                )


def _outcome(
    rows: NDArray[np.intp],
    first: bool,
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    hits: NDArray[np.int64],
    m: int,
    learnable_prey: bool,
    arena_radius: float,
    capture_reward: float,
    hunter_low: FloatArray,
    hunter_high: FloatArray,
    prey_low: FloatArray,
    prey_high: FloatArray,
    alive: NDArray[np.bool_],
    last: FloatArray,
    slot_pos: FloatArray,
    slot_vel: FloatArray,
    captured: NDArray[np.int64],
    captures: NDArray[np.int64],
    earlier: NDArray[np.bool_],
    hunter_obs: FloatArray,
    prey_obs: FloatArray,
    hunter_obs32: NDArray[np.float32],
    prey_obs32: NDArray[np.float32],
    hunter_reward: FloatArray,
    prey_reward: FloatArray,
    hunter_done: NDArray[np.bool_],
    prey_done: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    """Sub-envs ``rows`` after their physics (``first``: at their start, no capture): the
    prey touched by a hunter are captured (their position kept in ``last``, their body parked,
    their number in ``captures`` and added to ``captured``), then every agent's observation
    (float64 and float32; zeros for a prey captured in an earlier step), reward and
    termination."""
    k_prey = alive.shape[1]
    for r in prange(rows.shape[0]):
        b = rows[r]
        caught_now = 0
        for k in range(k_prey):
            was_alive = alive[b, k]
            earlier[b, k] = not was_alive  # captured in an earlier step
            if was_alive and not first and hits[b, m + k] > 0:
                last[b, k, 0] = pos[b, m + k, 0]
                last[b, k, 1] = pos[b, m + k, 1]
                alive[b, k] = False
                pos[b, m + k, 0] = PARKED + 10.0 * k
                pos[b, m + k, 1] = 0.0
                for a in range(2):
                    vel[b, m + k, a] = 0.0
                    bias[b, m + k, a] = 0.0
                caught_now += 1
            if alive[b, k]:
                slot_pos[b, k, 0] = pos[b, m + k, 0]
                slot_pos[b, k, 1] = pos[b, m + k, 1]
                slot_vel[b, k, 0] = vel[b, m + k, 0]
                slot_vel[b, k, 1] = vel[b, m + k, 1]
            else:
                slot_pos[b, k, 0] = last[b, k, 0]
                slot_pos[b, k, 1] = last[b, k, 1]
                slot_vel[b, k, 0] = 0.0
                slot_vel[b, k, 1] = 0.0
            prey_done[b, k] = not alive[b, k]
            prey_reward[b, k] = -capture_reward if was_alive and not alive[b, k] else 0.0
        captured[b] += caught_now
        captures[b] = caught_now
        remaining = 0
        for k in range(k_prey):
            remaining += alive[b, k]
        hunter_observation(
            pos[b, :m],
            vel[b, :m],
            slot_pos[b],
            slot_vel[b],
            alive[b],
            remaining / k_prey,
            hunter_low,
            hunter_high,
            hunter_obs[b],
        )
        value = 0.0 if first else capture_reward * caught_now
        for i in range(m):
            hunter_reward[b, i] = value
            hunter_done[b, i] = remaining == 0
            for j in range(hunter_obs.shape[2]):
                hunter_obs32[b, i, j] = hunter_obs[b, i, j]
        if learnable_prey:
            prey_observation(
                pos[b, :m],
                vel[b, :m],
                slot_pos[b],
                slot_vel[b],
                alive[b],
                arena_radius,
                prey_low,
                prey_high,
                prey_obs[b],
            )
            for k in range(k_prey):
                for j in range(prey_obs.shape[2]):
                    prey_obs32[b, k, j] = 0.0 if earlier[b, k] else prey_obs[b, k, j]


_desired_serial, _desired_parallel = njit_batched(_desired)
_outcome_serial, _outcome_parallel = njit_batched(_outcome)


class HuntingBatch(BatchRules):
    """B hunting sub-envs as arrays (module docstring); built by ``HuntingTask.batch_rules``.

    Attributes:
        alive: (B, K) whether each prey (by original index) is still in its episode.
        last: (B, K, 2) where each captured prey was captured (m).
        captured: (B,) prey captured in the episode so far.
    """

    task: HuntingTask

    def __init__(
        self,
        task: HuntingTask,
        num_envs: int,
        action_types: Mapping[str, Any],
        max_cycles: int,
        physics: str = "numba",
    ) -> None:
        super().__init__(
            task, num_envs, action_types, max_cycles, split=task.num_hunters, physics=physics
        )
        m, k = task.num_hunters, task.num_prey
        self.alive = np.ones((num_envs, k), dtype=np.bool_)
        self.last = np.zeros((num_envs, k, 2))
        self.captured = np.zeros(num_envs, dtype=np.int64)
        self._earlier = np.zeros((num_envs, k), dtype=np.bool_)
        self._slot_pos = np.zeros((num_envs, k, 2))
        self._slot_vel = np.zeros((num_envs, k, 2))
        self._live = np.zeros((num_envs, k, 2))
        self._flee = np.zeros((num_envs, k, 2))
        self._hunter_obs = np.zeros((num_envs, m, task.hunter_obs_size))
        self._prey_obs = np.zeros((num_envs, k, task.prey_obs_size))
        self._prey_obs32 = (
            self.observations["prey"]
            if task.learnable_prey
            else np.zeros((num_envs, k, task.prey_obs_size), dtype=np.float32)
        )
        self._prey_reward = self.rewards["prey"] if task.learnable_prey else np.zeros((num_envs, k))
        self._prey_done = (
            self.terminations["prey"]
            if task.learnable_prey
            else np.zeros((num_envs, k), dtype=np.bool_)
        )
        self._no_indices = {
            "hunter": np.zeros((num_envs, m), dtype=np.int64),
            "prey": np.zeros((num_envs, k), dtype=np.int64),
        }
        self._no_moves = {"hunter": np.zeros((num_envs, m, 2)), "prey": np.zeros((num_envs, k, 2))}
        self._all = np.arange(num_envs, dtype=np.intp)
        parallel = num_envs >= PARALLEL_FROM
        self._desired_kernel = _desired_parallel if parallel else _desired_serial
        self._outcome_kernel = _outcome_parallel if parallel else _outcome_serial
        self._field, self._custom = self.sheep_field(not task.learnable_prey)
        self.captures = np.zeros(num_envs, dtype=np.int64)
        self.last_capture_step = np.full(num_envs, -1, dtype=np.int64)

    def group_sizes(self) -> dict[str, int]:
        return {"herder": self.task.num_hunters, "sheep": self.task.num_prey}

    def begin(self, rows: Sequence[int]) -> None:
        index = np.asarray(rows, dtype=np.intp)
        self.alive[index] = True
        self.captured[index] = 0
        self.last_capture_step[index] = -1
        self._observe(index, first=True)

    def _chosen(self, actions: Mapping[str, NDArray[Any]], role: str) -> tuple[Any, Any]:
        """(indices, moves) of a role's actions as the kernels take them (zeros if absent)."""
        if role not in actions:
            return self._no_indices[role], self._no_moves[role]
        if self.action_types[role].kind == CONTINUOUS:
            return self._no_indices[role], np.asarray(actions[role], dtype=np.float64)
        return actions[role], self._no_moves[role]

    def desired(self, actions: Mapping[str, NDArray[Any]]) -> None:
        hunter = self.action_types["hunter"]
        prey = self.action_types.get("prey", hunter)
        hunter_indices, hunter_moves = self._chosen(actions, "hunter")
        prey_indices, prey_moves = self._chosen(actions, "prey")
        self._desired_kernel(
            self.physics.pos,
            self.task.num_hunters,
            self.alive,
            hunter.kind,
            hunter_indices,
            hunter_moves,
            hunter.table,
            hunter.coefficients,
            self.task.learnable_prey,
            prey_indices,
            prey_moves,
            prey.table,
            prey.coefficients,
            self._field,
            self._live,
            self._flee,
            self.desired_velocities,
        )
        if self._custom:
            m = self.task.num_hunters
            for b in range(self.num_envs):
                rows = m + np.flatnonzero(self.alive[b])
                self.desired_velocities[b, rows] = self.flock_velocities(b, rows)

    def outcome(self) -> None:
        self._observe(self._all, first=False)
        if self.captures.any():
            caught = np.flatnonzero(self.captures)
            self.last_capture_step[caught] = self.cycles[caught]
            self.physics.commit(caught)

    def _observe(self, rows: NDArray[np.intp], first: bool) -> None:
        task = self.task
        self._outcome_kernel(
            rows,
            first,
            self.physics.pos,
            self.physics.vel,
            self.physics.bias,
            self.physics.hits,
            task.num_hunters,
            task.learnable_prey,
            task.world_params.arena_radius,
            task.params.capture_reward,
            task.hunter_columns.low,
            task.hunter_columns.high,
            task.prey_columns.low,
            task.prey_columns.high,
            self.alive,
            self.last,
            self._slot_pos,
            self._slot_vel,
            self.captured,
            self.captures,
            self._earlier,
            self._hunter_obs,
            self._prey_obs,
            self.observations["hunter"],
            self._prey_obs32,
            self.rewards["hunter"],
            self._prey_reward,
            self.terminations["hunter"],
            self._prey_done,
        )

    def state(self) -> NDArray[np.float32]:
        m = self.task.num_hunters
        pos, vel = self.physics.pos, self.physics.vel
        return self.task.batched_state(
            pos[:, :m], vel[:, :m], self._slot_pos, self._slot_vel, self.alive
        )

    def infos(self, b: int, agents: Sequence[str]) -> dict[str, dict[str, Any]]:
        escapes = int(self.physics.escapes[b])
        step = int(self.last_capture_step[b])
        hunter = {
            "captures": int(self.captures[b]),
            "captured": int(self.captured[b]),
            "remaining": int(self.alive[b].sum()),
            "last_capture_step": None if step < 0 else step,
            "escapes": escapes,
        }
        prey = self.task.prey_index
        return {
            agent: {"captured": not self.alive[b, prey[agent]], "escapes": escapes}
            if agent in prey
            else dict(hunter)
            for agent in agents
        }
