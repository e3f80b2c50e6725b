"""herding_v0's rules over B sub-envs: what its PettingZoo env (B = 1, pymunk) and both
backends of ``herding_v0.vector_env`` run.

The kernels loop over sub-envs (``numba.prange``) and call, for each, the compiled rules of
:mod:`herd_marl.tasks.herding`: the herders' action decoding and the sheep's field
(``herding.velocities_one``), the observation (``herding.observe_one``) and the team reward
(:func:`~herd_marl.tasks.herding.team_reward`). On pymunk (and on numba with a sheep
behaviour of one's own) a step is those kernels around the physics; on numba with the paper's
field it is one fused kernel (:func:`_fused_step`) that runs the same functions and the circle
physics over SIMD groups of sub-envs. Sub-env i draws its start from its own Generator: the
task's sampler in the PettingZoo env, the compiled sampler (:mod:`herd_marl.vector_starts`,
the same distribution, exactly the task sampler's start when seeded) in the vector env; with
the paper's field nothing else in an episode is random.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import bound, njit, njit_batched
from herd_marl.actions import CONTINUOUS
from herd_marl.circle_physics import (
    PARALLEL_FROM,
    CircleBatch,
    StepConstants,
    advance_group,
    pack_group,
    unpack_group,
)
from herd_marl.flock import LANES, FieldConstants, field_lanes
from herd_marl.starts import flock_com_limit, settled_formation
from herd_marl.tasks.batch import BatchRules
from herd_marl.tasks.herding import (
    FEATURES,
    OBSERVATION,
    HerdingScore,
    HerdingTask,
    herder_velocities_one,
    herding_velocities,
    herding_velocities_parallel,
    observe_one,
    team_reward,
)
from herd_marl.vector_starts import StartRules, sample_starts

__all__ = ["HerdingBatch", "fused_step_parallel", "fused_step_serial"]

FloatArray = NDArray[np.float64]

_D1 = OBSERVATION.fixed_start("d1")
_THETA = OBSERVATION.fixed_start("theta")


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


def _fused_step(
    pos: FloatArray,
    vel: FloatArray,
    bias: FloatArray,
    m: int,
    kind: int,
    indices: NDArray[np.int64],
    moves: FloatArray,
    table: FloatArray,
    coefficients: FloatArray,
    field: FieldConstants,
    lanes: FloatArray,
    herder_moves: FloatArray,
    touch: NDArray[np.int64],
    lane_escapes: NDArray[np.int64],
    radius: FloatArray,
    inv_mass: FloatArray,
    physics: StepConstants,
    pairs: NDArray[np.int64],
    data: FloatArray,
    goal: FloatArray,
    k: int,
    low: FloatArray,
    high: FloatArray,
    out: FloatArray,
    out32: NDArray[np.float32],
    dist: FloatArray,
    d2: FloatArray,
    escapes: NDArray[np.int64],
    score: HerdingScore,
    max_cycles: int,
    prev_d2: FloatArray,
    cycles: NDArray[np.int64],
    reward: NDArray[np.float32],
    flags: NDArray[np.bool_],
    success: NDArray[np.bool_],
    info: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to the pymunk backend by the fidelity tests
    """One control step of every sub-env: rules, circle physics, observation, reward.

    Sub-envs go in groups of W (``lanes.shape[-1]``: :data:`~herd_marl.flock.LANES`, or B
    if smaller). A group's positions, velocities and bias velocities are copied into ``lanes``
    (groups, 5, 2, bodies, W), sub-env innermost (planes: positions, velocities, bias, desired
    velocities, field scratch), where
    the flock field (:func:`~herd_marl.flock.field_lanes`) and the physics
    (:func:`~herd_marl.circle_physics.advance_lanes`) run over the whole group in SIMD, then
    copied back (a short last group repeats its last sub-env, whose copy is discarded). The
    herders' action decoding (into ``herder_moves`` (groups, M, 2)), the observation and the
    reward run sub-env by sub-env (decoding with ``sqrt`` for CPython's ``hypot``: equal to
    rounding). ``touch``, ``lane_escapes`` (groups, W), ``pairs`` and ``data`` (groups,
    capacity, ...) are the physics' scratch, ``dist`` (B, N) the observation's; ``physics``
    the contact model's scalars (:class:`~herd_marl.circle_physics.StepConstants`), ``field``
    eq. 1-4's (:class:`~herd_marl.flock.FieldConstants`), ``score`` and ``max_cycles`` what
    :func:`_score_one` takes.
    """
    envs = pos.shape[0]
    width = lanes.shape[4]
    no_hits = np.zeros((1, 1), dtype=np.int64)  # herding records no contacts
    for g in prange(lanes.shape[0]):
        first = g * width
        size = min(width, envs - first)
        group = lanes[g]
        ld = group[3]
        hm = herder_moves[g]
        pack_group(pos, vel, bias, group, first, size)
        for w in range(width):
            b = first + min(w, size - 1)
            herder_velocities_one(
                pos[b, :m], pos[b, m:], kind, indices[b], moves[b], table, coefficients, False, hm
            )
            for i in range(m):
                ld[0, i, w] = hm[i, 0]
                ld[1, i, w] = hm[i, 1]
        field_lanes(
            group[0],
            m,
            field.k1,
            field.k2,
            field.k3,
            field.k4,
            field.shift,
            field.max_speed,
            field.arena_radius,
            field.eps,
            ld,
            group[4],
        )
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
            0,
            no_hits,
        )
        unpack_group(group, pos, vel, bias, first, size, lane_escapes[g], escapes)
        for w in range(size):
            b = first + w
            d2[b] = observe_one(
                pos[b, :m],
                vel[b, :m],
                pos[b, m:],
                goal[0],
                goal[1],
                k,
                low,
                high,
                out[b],
                out32[b],
                dist[b],
            )
            _score_one(b, out, d2, score, max_cycles, prev_d2, cycles, reward, flags, success, info)


fused_step_serial, fused_step_parallel = njit_batched(_fused_step)


@njit(inline="always")
def _score_one(
    b: int,
    obs: FloatArray,
    d2: FloatArray,
    score: HerdingScore,
    max_cycles: int,
    prev_d2: FloatArray,
    cycles: NDArray[np.int64],
    reward: NDArray[np.float32],
    flags: NDArray[np.bool_],
    success: NDArray[np.bool_],
    info: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Sub-env b's step outcome from its new d2 and observation ``obs`` (B, M, D): success and
    the team reward (:func:`~herd_marl.tasks.herding.team_reward`, in float64 as the PettingZoo
    env computes it, then stored as float32) and truncation at ``max_cycles``, written for
    every herder: ``reward`` (B, M), ``flags`` (2, B, M) (terminated, truncated), ``success``
    (B,) and ``info`` (3, B, M) (d1, d2, theta)."""
    value = d2[b]
    r, hit = team_reward(prev_d2[b], value, score)
    success[b] = hit
    prev_d2[b] = value
    cycles[b] += 1
    cut = cycles[b] >= max_cycles
    for i in range(reward.shape[1]):
        reward[b, i] = r
        flags[0, b, i] = hit
        flags[1, b, i] = cut
        info[0, b, i] = obs[b, i, _D1]
        info[1, b, i] = value
        info[2, b, i] = obs[b, i, _THETA]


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
        self._fused = isinstance(self.physics, CircleBatch) and not self._custom
        """Whether a step is the fused kernel: the numba physics with the paper's field."""
        if self._fused:
            self._fused_scratch()
        self._start_rules: StartRules | None = None
        self._derive()

    _DERIVED = (
        "_bodies",
        "_fused_args",
        "_fused_call",
        "_observe_args",
        "_outcome_call",
        "_own",
        "_own_velocities",
    )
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
        # the fused kernel replaces the velocity kernel on numba: bind (and compile) it only
        # where a step calls it
        self._own_velocities = (
            None if self._fused else bound(self._velocities, *self._velocity_args(self._own))
        )
        if self._fused:  # the fused kernel, bound to the rules' own actions and outcome
            indices, moves = self._indices_and_moves(self._own)
            self._fused_args = self.fused_args(indices, moves, self._step_outcome)
            self._fused_call = bound(self._fused_kernel, *self._fused_args)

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
        if chosen is self._own and self._own_velocities is not None:
            self._own_velocities(*self._velocity_args(chosen))
        else:
            self._velocities(*self._velocity_args(chosen))
        if self._custom:
            sheep = self.slices["sheep"]
            for b in range(self.num_envs):
                self.desired_velocities[b, sheep] = self.flock_velocities(b, sheep)

    def _indices_and_moves(self, chosen: NDArray[Any]) -> tuple[NDArray[np.int64], FloatArray]:
        """The kernels' action arguments for the role's actions ``chosen``: indices (B, M)
        and no moves (B, 0, 2) for a discrete action type, else no indices and moves."""
        if self._actions.kind == CONTINUOUS:
            return self._no_indices, np.asarray(chosen, dtype=np.float64)
        return chosen, self._no_moves

    def _velocity_args(self, chosen: NDArray[Any]) -> tuple[Any, ...]:
        """The velocity kernel's arguments for the role's actions ``chosen``."""
        a = self._actions
        indices, moves = self._indices_and_moves(chosen)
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

    # ------------------------------------------------------------------ the numba backend
    def _fused_scratch(self) -> None:
        """The fused kernel's scratch arrays and its step outcome (module docstring)."""
        b, m, n = self.num_envs, self.task.num_herders, self.task.num_sheep
        model = self.physics.model  # type: ignore[union-attr]
        width = min(LANES, b)  # a batch smaller than a group pads nothing
        groups = -(-b // width)
        self._lanes = np.zeros((groups, 5, 2, m + n, width))
        self._herder_moves = np.zeros((groups, m, 2))
        self._touch = np.zeros((groups, width), dtype=np.int64)
        self._lane_escapes = np.zeros((groups, width), dtype=np.int64)
        self._pairs = np.zeros((groups, model.capacity, 2), dtype=np.int64)
        self._data = np.zeros((groups, model.capacity, 6))
        self._dist = np.zeros((b, n))
        self._constants = model.constants
        self._fused_kernel = fused_step_parallel if b >= PARALLEL_FROM else fused_step_serial
        self._step_outcome = self.new_outcome(self.success)

    def new_outcome(self, success: NDArray[np.bool_] | None = None) -> tuple[Any, ...]:
        """Arrays the fused kernel fills with a step's outcome: rewards (B, M) float32,
        terminations and truncations (2, B, M), success (B,) (``success``, or a new array),
        d1, d2, theta (3, B, M)."""
        b, m = self.num_envs, self.task.num_herders
        return (
            np.zeros((b, m), dtype=np.float32),
            np.zeros((2, b, m), dtype=np.bool_),
            np.zeros(b, dtype=np.bool_) if success is None else success,
            np.zeros((3, b, m)),
        )

    def fused_args(
        self, indices: NDArray[np.int64], moves: FloatArray, outcome: tuple[Any, ...]
    ) -> tuple[Any, ...]:
        """The fused kernel's arguments (:func:`_fused_step`) for these actions and outcome
        arrays (:meth:`new_outcome`)."""
        a, task, physics = self._actions, self.task, self.physics
        columns = task.observation_columns
        model = physics.model  # type: ignore[union-attr]
        role = self._role.prefix
        return (
            physics.pos,
            physics.vel,
            physics.bias,
            task.num_herders,
            a.kind,
            indices,
            moves,
            a.table,
            a.coefficients,
            self._field,
            self._lanes,
            self._herder_moves,
            self._touch,
            self._lane_escapes,
            model.radius,
            model.inv_mass,
            self._constants,
            self._pairs,
            self._data,
            task.goal,
            task.observed_sheep,
            columns.low,
            columns.high,
            self.obs,
            self.observations[role],
            self._dist,
            self.d2,
            physics.escapes,
            task.score,
            self.max_cycles,
            self.prev_d2,
            self.cycles,
            *outcome,
        )

    @property
    def fused_kernel(self) -> Any:
        """The fused step kernel of this batch size (serial or parallel build)."""
        return self._fused_kernel

    def advance(self, actions: Mapping[str, NDArray[Any]]) -> None:
        """One control step; on the numba physics with the paper's field, one fused kernel
        (rules, physics, observation, score; the step counter included)."""
        if not self._fused:
            super().advance(actions)
            return
        chosen = actions[self._role.prefix]
        if chosen is not self._own:
            self._own[...] = chosen
        self._fused_call(*self._fused_args)
        outcome = self._step_outcome
        role = self._role.prefix
        self.rewards[role][:] = outcome[0]
        self.terminations[role][:] = outcome[1][0]

    @property
    def start_rules(self) -> StartRules:
        """The start distribution as the compiled sampler takes it (made on first use)."""
        if self._start_rules is None:
            task = self.task
            wp, p = task.world_params, task.params
            offsets = settled_formation(task.num_sheep, task.flock_params)
            self._start_rules = StartRules(
                offsets,
                flock_com_limit(offsets, wp, p.start_com_radius),
                task.goal,
                p.start_min_goal_distance,
                task.herder_start_radius,
                p.start_min_herder_com_distance,
                p.start_cone_half_angle,
                wp.sheep_radius,
                wp.herder_radius,
                task.start == "constrained",
            )
        return self._start_rules

    def reset(
        self,
        rows: Sequence[int],
        options: Sequence[Mapping[str, Any]],
        seeded: bool | None = None,
    ) -> None:
        """New episodes for sub-envs ``rows``. From the PettingZoo env (``seeded`` None): the
        task's sampler. From the vector env: the compiled sampler
        (:func:`~herd_marl.vector_starts.sample_starts`), the same distribution in one pass,
        exactly the task sampler's start for a ``seeded`` reset; fixed positions in
        ``options`` are placed first and the rest sampled around them."""
        if seeded is None:
            super().reset(rows, options)
            return
        m = self.task.num_herders
        pos = self.physics.pos
        fixed: set[str] = set()
        for b, opts in zip(rows, options, strict=True):
            if "herder_positions" in opts:
                pos[b, :m] = opts["herder_positions"]
            if "sheep_positions" in opts:
                pos[b, m:] = opts["sheep_positions"]
            fixed.update(opts)
        index = np.asarray(rows, dtype=np.intp)
        sample_starts(
            self.start_rules,
            self.rngs,
            index,
            pos,
            m,
            fix_sheep="sheep_positions" in fixed,
            fix_herders="herder_positions" in fixed,
            exact=seeded,
        )
        self.place(index)

    def vector_infos(self) -> dict[str, NDArray[Any]]:
        m = self.task.num_herders
        return {
            "d1": self.obs[:, :, _D1].copy(),
            "d2": np.repeat(self.d2[:, None], m, axis=1),
            "theta": self.obs[:, :, _THETA].copy(),
            "success": self.success.copy(),
            "escapes": self.physics.escapes.copy(),
        }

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
