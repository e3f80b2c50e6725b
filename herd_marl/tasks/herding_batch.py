"""herding_v0's rules over B sub-envs: what its PettingZoo env (B = 1, pymunk) and the pymunk
backend of ``herding_v0.vector_env`` run.

The kernels loop over sub-envs (``numba.prange``) and call, for each, the compiled rules of
:mod:`herd_marl.tasks.herding`: the herders' action decoding and the sheep's field
(:func:`~herd_marl.tasks.herding.velocities_one`), the observation
(:func:`~herd_marl.tasks.herding.observe_one`) and the team reward
(:func:`~herd_marl.tasks.herding.team_reward`). The numba backend of the vector env runs the
same three functions fused with the circle physics in one kernel
(:mod:`herd_marl.vector_env`). Sub-env i draws its start from its own Generator
(``HerdingTask.start_positions``); with the paper's field nothing else in an episode is random.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import bound, njit_batched
from herd_marl.actions import CONTINUOUS
from herd_marl.circle_physics import PARALLEL_FROM
from herd_marl.tasks.batch import BatchRules
from herd_marl.tasks.herding import (
    FEATURES,
    HerdingScore,
    HerdingTask,
    herding_velocities,
    herding_velocities_parallel,
    observe_one,
    team_reward,
)

__all__ = ["HerdingBatch"]

FloatArray = NDArray[np.float64]


def _outcome(
    rows: NDArray[np.intp],
    pos: FloatArray,
    vel: FloatArray,
    m: int,
    goal: FloatArray,
    k: int,
    low: FloatArray,
    high: FloatArray,
    score: HerdingScore,
    first: bool,
    obs: FloatArray,
    obs32: NDArray[np.float32],
    d2: FloatArray,
    prev_d2: FloatArray,
    success: NDArray[np.bool_],
    reward: FloatArray,
    done: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    """Sub-envs ``rows`` after their physics (or, ``first``, at their start): the observations
    (float64 and float32) and d2, success and, after a step, the team reward of every herder
    (0 at the start); d2 becomes the next step's ``prev_d2``."""
    n = pos.shape[1] - m
    for t in prange(rows.shape[0]):
        b = rows[t]
        dist = np.empty(n)
        d2[b] = observe_one(
            pos[b, :m],
            vel[b, :m],
            pos[b, m:],
            goal[0],
            goal[1],
            k,
            low,
            high,
            obs[b],
            obs32[b],
            dist,
        )
        value, hit = team_reward(prev_d2[b], d2[b], score)
        prev_d2[b] = d2[b]
        success[b] = hit
        for i in range(m):
            reward[b, i] = 0.0 if first else value
            done[b, i] = hit and not first


_outcome_serial, _outcome_parallel = njit_batched(_outcome)


class HerdingBatch(BatchRules):
    """B herding sub-envs as arrays (module docstring); built by ``HerdingTask.batch_rules``.

    Attributes:
        obs: (B, M, D) float64 observations (``observations["herder"]`` is them as float32).
        d2: (B,) distance from each flock's COM to the goal (m), after the last reset or step.
        prev_d2: (B,) the d2 the next step's progress reward starts from.
        success: (B,) whether the last step brought the COM within the goal radius.
    """

    task: HerdingTask

    def __init__(
        self,
        task: HerdingTask,
        num_envs: int,
        action_types: Mapping[str, Any],
        max_cycles: int,
        physics: str = "numba",
    ) -> None:
        super().__init__(task, num_envs, action_types, max_cycles, physics=physics)
        (self._role,) = task.roles()
        self._actions = self.action_types[self._role.prefix]
        m = task.num_herders
        self.d2 = np.zeros(num_envs)
        self.prev_d2 = np.zeros(num_envs)
        self.success = np.zeros(num_envs, dtype=np.bool_)
        self.obs = np.zeros((num_envs, m, task.obs_size))
        self._all = np.arange(num_envs, dtype=np.intp)
        continuous = self._actions.kind == CONTINUOUS
        self._no_indices = np.zeros((num_envs, 0 if continuous else m), dtype=np.int64)
        self._no_moves = np.zeros((num_envs, m if continuous else 0, 2))
        parallel = num_envs >= PARALLEL_FROM
        self._velocities = herding_velocities_parallel if parallel else herding_velocities
        self._outcome_kernel = _outcome_parallel if parallel else _outcome_serial
        self._field, self._custom = self.sheep_field()
        self._derive()

    _DERIVED = ("_bodies", "_observe_args", "_outcome_call", "_own", "_own_velocities")
    """What :meth:`_derive` makes from the arrays (views, argument tuples, bound kernels): a
    copy (pickle, deepcopy) leaves them out and makes them again."""

    def _derive(self) -> None:
        """Views of the bodies, the kernels' argument tuples and the kernels bound to them,
        made once: the PettingZoo env steps one sub-env, where dispatch is much of a step."""
        task, m, role = self.task, self.task.num_herders, self._role.prefix
        pos, vel = self.physics.pos, self.physics.vel
        self._bodies = (pos[:, :m], pos[:, m:])
        columns = task.observation_columns
        before = (pos, vel, m, task.goal, task.observed_sheep, columns.low, columns.high)
        after = (self.obs, self.observations[role], self.d2, self.prev_d2, self.success)
        self._observe_args = (
            (*before, task.score),
            (*after, self.rewards[role], self.terminations[role]),
        )
        head, tail = self._observe_args
        self._outcome_call = bound(self._outcome_kernel, self._all, *head, False, *tail)
        self._own = self.actions[role]
        self._own_velocities = bound(self._velocities, *self._velocity_args(self._own))

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k not in self._DERIVED}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._derive()

    def group_sizes(self) -> dict[str, int]:
        return {"herder": self.task.num_herders, "sheep": self.task.num_sheep}

    def begin(self, rows: Sequence[int]) -> None:
        self._observe(np.asarray(rows, dtype=np.intp), first=True)

    def desired(self, actions: Mapping[str, NDArray[Any]]) -> None:
        chosen = actions[self._role.prefix]
        if chosen is self._own:
            self._own_velocities(*self._velocity_args(chosen))
        else:
            self._velocities(*self._velocity_args(chosen))
        if self._custom:
            sheep = self.slices["sheep"]
            for b in range(self.num_envs):
                self.desired_velocities[b, sheep] = self.flock_velocities(b, sheep)

    def _velocity_args(self, chosen: NDArray[Any]) -> tuple[Any, ...]:
        """The velocity kernel's arguments for the role's actions ``chosen``."""
        a = self._actions
        if a.kind == CONTINUOUS:
            indices, moves = self._no_indices, np.asarray(chosen, dtype=np.float64)
        else:
            indices, moves = chosen, self._no_moves
        herders, sheep = self._bodies
        return (
            herders,
            sheep,
            a.kind,
            indices,
            moves,
            a.table,
            a.coefficients,
            self._field,
            self.desired_velocities,
        )

    def outcome(self) -> None:
        self._observe(self._all, first=False)

    def _observe(self, rows: NDArray[np.intp], first: bool) -> None:
        before, after = self._observe_args
        self._outcome_call(rows, *before, first, *after)

    def state(self) -> NDArray[np.float32]:
        m = self.task.num_herders
        pos, vel = self.physics.pos, self.physics.vel
        return self.task.batched_state(pos[:, :m], vel[:, :m], pos[:, m:], vel[:, m:])

    def infos(self, b: int, agents: Sequence[str]) -> dict[str, dict[str, Any]]:
        # d1 and theta are never clipped by their bounds; one tolist gives plain floats
        features = self.obs[b, :, FEATURES].tolist()
        d2 = float(self.d2[b])
        success = bool(self.success[b])
        escapes = int(self.physics.escapes[b])
        index = self.task.agent_index
        return {
            agent: {
                "d1": features[index[agent]][0],
                "d2": d2,
                "theta": features[index[agent]][2],
                "success": success,
                "escapes": escapes,
            }
            for agent in agents
        }
