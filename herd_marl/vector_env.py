"""Thousands of herding envs per call: ``herding_v0.vector_env``.

A :class:`HerdingVectorEnv` holds B sub-envs of the herding task as arrays (B envs x bodies x 2)
and steps them all in one call: the herders' actions and the sheep's field, the physics, the
observations and rewards. The rules are the kernels of :mod:`herd_marl.tasks.herding` that the
PettingZoo env runs with a batch of one, so the two differ only in the backend:

* ``backend="numba"``: the compiled circle physics of :mod:`herd_marl.circle_physics`, fused with
  the rules into one kernel that runs over the sub-envs on all cores, in groups of
  :data:`~herd_marl.flock.LANES` laid out for SIMD; its flock field is
  :func:`~herd_marl.flock.field_lanes`, the same equations as the PettingZoo env's to rounding;
* ``backend="pymunk"``: one pymunk :class:`~herd_marl.world.World` per sub-env, stepped in a
  loop: the exact dynamics of ``herding_v0.parallel_env`` (the fidelity reference).

Sub-envs that end (success or ``max_cycles``) are reset in the same step, as Gymnasium's
same-step autoreset: the step returns their new first observation in ``obs``, their last one in
``infos["final_obs"]`` and a mask in ``infos["_final"]`` (with ``record_final_state`` set, their
last global state too, in ``infos["final_state"]``). Every sub-env owns a
``numpy.random.Generator``; sub-env i of ``seed=s`` is seeded by
``SeedSequence(s, spawn_key=(i,))``, so its episodes are the same whatever the batch size.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import njit, njit_batched
from herd_marl.actions import CONTINUOUS, make_action_type
from herd_marl.circle_physics import (
    PARALLEL_FROM,
    ContactModel,
    StepConstants,
    advance_group,
    pack_group,
    unpack_group,
)
from herd_marl.flock import LANES, FieldConstants, field_lanes
from herd_marl.starts import flock_com_limit, settled_formation
from herd_marl.tasks.base import mask_rows, option_array, vector_options
from herd_marl.tasks.herding import (
    FEATURES,
    OBSERVATION,
    HerdingScore,
    HerdingTask,
    herder_velocities_one,
    herding_observation,
    herding_observation_parallel,
    observe_one,
    team_reward,
)
from herd_marl.tasks.herding_batch import HerdingBatch
from herd_marl.vector_starts import StartRules, sample_starts

__all__ = ["BACKENDS", "HerdingVectorEnv"]

FloatArray = NDArray[np.float64]

BACKENDS = ("numba", "pymunk")

_OPTION_KEYS = frozenset({"herder_positions", "mask", "seeds", "sheep_positions"})
"""The keys of :meth:`HerdingVectorEnv.reset`'s options."""


def _step_numba(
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


_step_serial, _step_parallel = njit_batched(_step_numba)


_D1 = OBSERVATION.fixed_start("d1")
_THETA = OBSERVATION.fixed_start("theta")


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


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name}={value!r} is invalid: expected an integer >= 1")
    return int(value)


class HerdingVectorEnv:
    """B herding sub-envs stepped together (module docstring); built by
    ``herding_v0.vector_env``.

    Args:
        task: the herding task (parameters, spaces, start rules); its sheep must follow the
            paper's potential field.
        num_envs: B >= 1.
        action_type: "abstract", "concrete" or "continuous".
        backend: one of ``BACKENDS`` ("numba", "pymunk").
        seed: seeds every sub-env's Generator (None: fresh entropy).
        max_cycles: steps after which a sub-env is truncated.

    Attributes:
        record_final_state: when True (default False), every step's infos also hold
            ``final_state`` (B, S) float32, the :meth:`state` at the step's end before any
            autoreset (the rows of the ``_final`` sub-envs are their last states), for
            centralised critics that bootstrap from the state of a truncated episode.
    """

    record_final_state: bool = False

    def __init__(
        self,
        task: HerdingTask,
        num_envs: int,
        action_type: str = "abstract",
        backend: str = "numba",
        seed: int | None = None,
        max_cycles: int = 400,
    ) -> None:
        self.num_envs = _positive_int("num_envs", num_envs)
        self.max_cycles = _positive_int("max_cycles", max_cycles)
        if backend not in BACKENDS:
            raise ValueError(f"backend={backend!r} is invalid: expected one of {list(BACKENDS)}")
        wp = task.world_params
        self.task = task
        self.backend = backend
        self.action_type = action_type
        self._actions = make_action_type(action_type, wp.herder_max_speed, task.action_params)
        self.num_herders = m = task.num_herders
        self.num_sheep = n = task.num_sheep
        self.obs_size = task.obs_size
        self.dt = wp.dt
        self.roles = task.roles()
        """The task's roles of learnable agents (one: the herders)."""
        self.single_observation_space: spaces.Box = task.observation_space(self.roles[0])
        self.single_action_space: spaces.Space = self._actions.space
        self.state_space: spaces.Box = task.state_space()
        b = self.num_envs
        self._batch: HerdingBatch | None = None
        """The pymunk backend: the task's batched rules over B pymunk worlds, whose arrays
        the env's are (the numba backend has arrays of its own and the fused kernel)."""
        if backend == "pymunk":
            batch = self._batch = task.batch_rules(
                b, {"herder": self._actions}, self.max_cycles, physics="pymunk"
            )
            self._pos, self._vel = batch.physics.pos, batch.physics.vel
            self._obs, self._obs32 = batch.obs, batch.observations["herder"]
            self._d2, self._prev_d2 = batch.d2, batch.prev_d2
            self._cycles, self._escapes = batch.cycles, batch.physics.escapes
        else:
            self._pos = np.zeros((b, m + n, 2))
            self._vel = np.zeros((b, m + n, 2))
            self._obs = np.zeros((b, m, self.obs_size))
            self._obs32 = np.zeros((b, m, self.obs_size), dtype=np.float32)
            self._d2 = np.zeros(b)
            self._prev_d2 = np.zeros(b)
            self._cycles = np.zeros(b, dtype=np.int64)
            self._escapes = np.zeros(b, dtype=np.int64)
        self._bias = np.zeros((b, m + n, 2))
        self._dist = np.zeros((b, n))
        self._field = task.behaviour.kernel_args
        self._all = np.arange(b, dtype=np.intp)
        self._no_moves = np.zeros((b, 0, 2))  # the moves of discrete actions: none
        self._rules = self._start_rules(task)
        self._rngs: list[np.random.Generator] = []
        self._seed_all(seed)
        if backend == "numba":
            model = ContactModel.of_world(
                np.array([wp.herder_radius] * m + [wp.sheep_radius] * n),
                np.array([wp.herder_mass] * m + [wp.sheep_mass] * n),
                wp,
            )
            self._model = model
            self._physics = model.constants
            width = min(LANES, b)  # a batch smaller than a group pads nothing
            groups = -(-b // width)
            self._lanes = np.zeros((groups, 5, 2, m + n, width))
            self._herder_moves = np.zeros((groups, m, 2))
            self._touch = np.zeros((groups, width), dtype=np.int64)
            self._lane_escapes = np.zeros((groups, width), dtype=np.int64)
            self._pairs = np.zeros((groups, model.capacity, 2), dtype=np.int64)
            self._data = np.zeros((groups, model.capacity, 6))
        self._was_reset = False
        self._closed = False

    # ------------------------------------------------------------------ setup
    @staticmethod
    def _start_rules(task: HerdingTask) -> StartRules:
        """The task's start distribution for the compiled sampler."""
        wp, p = task.world_params, task.params
        offsets = settled_formation(task.num_sheep, task.flock_params)
        return StartRules(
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

    def _seed_all(self, seed: Any) -> None:
        """Give sub-env i the Generator of ``SeedSequence(seed, spawn_key=(i,))``."""
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0
        ):
            raise ValueError(f"seed={seed!r} is invalid: expected None or an integer >= 0")
        entropy = np.random.SeedSequence(None if seed is None else int(seed)).entropy
        self._rngs = [
            np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy, spawn_key=(i,))))
            for i in range(self.num_envs)
        ]
        if self._batch is not None:
            self._batch.rngs = self._rngs

    # ------------------------------------------------------------------ reading
    @property
    def herder_positions(self) -> FloatArray:
        """(B, M, 2) herder positions (m), a copy."""
        return self._pos[:, : self.num_herders].copy()

    @property
    def sheep_positions(self) -> FloatArray:
        """(B, N, 2) sheep positions (m), a copy."""
        return self._pos[:, self.num_herders :].copy()

    @property
    def herder_velocities(self) -> FloatArray:
        """(B, M, 2) herder velocities (m/s), a copy."""
        return self._vel[:, : self.num_herders].copy()

    @property
    def sheep_velocities(self) -> FloatArray:
        """(B, N, 2) sheep velocities (m/s), a copy."""
        return self._vel[:, self.num_herders :].copy()

    @property
    def features(self) -> FloatArray:
        """(B, M, 3) float64 ``(d1, d2, theta)`` of the current observation of every herder
        (the tabular learners' feature points; for sub-envs just reset, of their new start)."""
        return self._obs[:, :, FEATURES].copy()

    def state(self) -> NDArray[np.float32]:
        """(B, S) global states, each laid out as ``parallel_env(...).state()``."""
        m = self.num_herders
        return self.task.batched_state(
            self._pos[:, :m], self._vel[:, :m], self._pos[:, m:], self._vel[:, m:]
        )

    # ------------------------------------------------------------------ episode
    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env (or those of ``options["mask"]``); ``seed`` re-seeds them all.

        ``options`` may hold ``"mask"`` (B,) bool, ``"herder_positions"`` (B, M, 2),
        ``"sheep_positions"`` (B, N, 2) and ``"seeds"`` (B,) integers >= 0: each reset sub-env
        i then starts exactly as ``parallel_env(...).reset(seed=seeds[i])`` does, bit for bit
        (the PettingZoo sampler's draws from ``numpy.random.default_rng(seeds[i])``, compiled;
        the sub-env keeps that Generator for its later autoresets, which draw in faster blocks
        and so are not the PettingZoo env's later starts). A start is then a function of its
        seed alone: a training run can give every trial its own seed and be resumed exactly,
        and a held-out evaluation on the vector env needs no positions copied. Rows of
        sub-envs outside the mask are ignored.
        Returns the observations (B, M, D) float32 and the infos.
        """
        self._check_open("reset")
        options = vector_options(options, _OPTION_KEYS)
        envs = self._all if "mask" not in options else mask_rows(options["mask"], self.num_envs)
        if not self._was_reset and envs.size < self.num_envs:
            raise ValueError("the first reset() must reset every sub-env: drop options['mask']")
        fixed = self._fixed_positions(options, envs)
        seeds = self._sub_env_seeds(options["seeds"], envs) if "seeds" in options else None
        if seed is not None:
            self._seed_all(seed)
        if seeds is not None:
            for b, s in zip(envs.tolist(), seeds, strict=True):
                self._rngs[b] = np.random.default_rng(s)
        self._reset_envs(envs, fixed, exact=seeds is not None)
        self._was_reset = True
        return self._obs32.copy(), self._infos(np.zeros(self.num_envs, dtype=bool))

    def _sub_env_seeds(self, seeds: Any, envs: NDArray[np.intp]) -> list[int]:
        """The checked ``options["seeds"]`` of the sub-envs ``envs``, as Python ints."""
        array = np.asarray(seeds)
        if array.shape != (self.num_envs,) or array.dtype.kind not in "iu":
            raise ValueError(
                f"options['seeds'] is invalid: expected integers of shape ({self.num_envs},), "
                f"got dtype {array.dtype} and shape {array.shape}"
            )
        chosen = array[envs]
        if chosen.size and chosen.min() < 0:
            raise ValueError("options['seeds'] is invalid: expected integers >= 0")
        return [int(s) for s in chosen.tolist()]

    def _fixed_positions(
        self, options: Mapping[str, Any], envs: NDArray[np.intp]
    ) -> dict[str, FloatArray]:
        """The checked position options, rows of ``envs`` only."""
        wp = self.task.world_params
        fixed = {}
        for key, count, radius in (
            ("herder_positions", self.num_herders, wp.herder_radius),
            ("sheep_positions", self.num_sheep, wp.sheep_radius),
        ):
            if key in options:
                fixed[key] = check_batch_positions(
                    key, options[key], self.num_envs, count, wp.arena_radius, radius, envs
                )
        return fixed

    def _reset_envs(
        self, envs: NDArray[np.intp], fixed: Mapping[str, FloatArray], exact: bool = False
    ) -> None:
        """Sample (or place) the starts of ``envs``, zero their state, observe them; ``exact``
        samples as the PettingZoo env does (a seeded reset; see :func:`sample_starts`)."""
        m = self.num_herders
        if "herder_positions" in fixed:
            self._pos[envs, :m] = fixed["herder_positions"]
        if "sheep_positions" in fixed:
            self._pos[envs, m:] = fixed["sheep_positions"]
        sample_starts(
            self._rules,
            self._rngs,
            envs,
            self._pos,
            m,
            fix_sheep="sheep_positions" in fixed,
            fix_herders="herder_positions" in fixed,
            exact=exact,
        )
        if self._batch is not None:  # the worlds rebuilt at the starts, observed
            self._batch.place(envs)
            return
        self._vel[envs] = 0.0
        self._bias[envs] = 0.0
        self._cycles[envs] = 0
        self._escapes[envs] = 0
        self._observe(envs)
        self._prev_d2[envs] = self._d2[envs]

    def _observe(self, envs: NDArray[np.intp]) -> None:
        m = self.num_herders
        kernel = herding_observation_parallel if envs.size >= PARALLEL_FROM else herding_observation
        kernel(
            envs,
            self._pos[:, :m],
            self._vel[:, :m],
            self._pos[:, m:],
            self.task.goal,
            self.task.observed_sheep,
            self.task.observation_columns.low,
            self.task.observation_columns.high,
            self._obs,
            self._obs32,
            self._d2,
        )

    # ------------------------------------------------------------------ stepping
    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """Advance every sub-env one control step; reset those that end (module docstring).

        Args:
            actions: (B, M) integers for discrete action types, (B, M, 2) finite reals for
                "continuous" (clipped to [-1, 1]).

        Returns:
            ``obs`` (B, M, D) float32, ``rewards`` (B, M) float32 (the team reward of each
            sub-env, per herder), ``terminations`` and ``truncations`` (B, M) bool, ``infos``
            (arrays: ``d1``, ``d2``, ``theta`` (B, M) of the step taken, ``success`` and
            ``escapes`` (B,), ``final_obs`` (B, M, D) and ``_final`` (B,); ``final_state``
            (B, S) when :attr:`record_final_state` is set).

        Raises:
            ValueError: ``actions`` of the wrong shape, dtype or range, or NaN; raised before
                any sub-env moves.
            RuntimeError: ``step`` before the first ``reset``.
        """
        self._check_open("step")
        if not self._was_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        indices, moves = self._check_actions(actions)
        outcome = self._new_outcome()
        if self.backend == "numba":
            self._step_compiled(indices, moves, outcome)
        else:
            self._step_pymunk(indices, moves, outcome)
        rewards, flags, success, info = outcome
        done = flags[0, :, 0] | flags[1, :, 0]
        infos = {
            "d1": info[0],
            "d2": info[1],
            "theta": info[2],
            "success": success,
            "escapes": self._escapes.copy(),
            "final_obs": self._obs32.copy(),
            "_final": done,
        }
        if self.record_final_state:
            infos["final_state"] = self.state()
        if done.any():
            self._reset_envs(np.flatnonzero(done).astype(np.intp), {})
        return self._obs32.copy(), rewards, flags[0], flags[1], infos

    def _new_outcome(self) -> tuple[Any, ...]:
        """Fresh arrays the kernels fill with a step's outcome (what step returns, so never
        touched by a later step): rewards (B, M) float32, terminations and truncations
        (2, B, M), success (B,), d1, d2, theta (3, B, M)."""
        b, m = self.num_envs, self.num_herders
        return (
            np.empty((b, m), dtype=np.float32),
            np.empty((2, b, m), dtype=np.bool_),
            np.empty(b, dtype=np.bool_),
            np.empty((3, b, m)),
        )

    def _infos(self, success: NDArray[np.bool_]) -> dict[str, Any]:
        m = self.num_herders
        return {
            "d1": self._obs[:, :, _D1].copy(),
            "d2": np.repeat(self._d2[:, None], m, axis=1),
            "theta": self._obs[:, :, _THETA].copy(),
            "success": success,
            "escapes": self._escapes.copy(),
        }

    def _check_actions(self, actions: Any) -> tuple[NDArray[np.int64], FloatArray]:
        """The actions as the kernels take them (indices, moves), or a ValueError."""
        b, m = self.num_envs, self.num_herders
        try:
            array = np.asarray(actions)
        except (TypeError, ValueError) as error:
            raise ValueError(f"actions are not an array: {error}") from None
        if self._actions.kind == CONTINUOUS:
            if array.shape != (b, m, 2) or array.dtype.kind not in "fiu":
                raise ValueError(
                    f"actions of shape {array.shape} and dtype {array.dtype} given, expected "
                    f"real numbers of shape ({b}, {m}, 2) (num_envs, num_herders, 2) for "
                    f"{self.single_action_space}"
                )
            moves = array.astype(np.float64)
            if not np.all(np.isfinite(moves)):
                bad = tuple(int(v) for v in np.argwhere(~np.isfinite(moves))[0][:2])
                raise ValueError(f"actions[{bad[0]}, {bad[1]}] contains NaN or inf")
            return np.zeros((b, 0), dtype=np.int64), np.clip(moves, -1.0, 1.0)
        if array.shape != (b, m) or array.dtype.kind not in "iu":
            raise ValueError(
                f"actions of shape {array.shape} and dtype {array.dtype} given, expected "
                f"integers of shape ({b}, {m}) (num_envs, num_herders) for "
                f"{self.single_action_space}"
            )
        n = self._actions.n  # type: ignore[attr-defined]
        if array.min() < 0 or array.max() >= n:  # two reductions, no temporary array
            bad = tuple(int(v) for v in np.argwhere((array < 0) | (array >= n))[0])
            raise ValueError(
                f"actions[{bad[0]}, {bad[1]}] = {int(array[bad])} is out of range [0, {n}) of "
                f"{self.single_action_space}"
            )
        return np.ascontiguousarray(array, dtype=np.int64), self._no_moves

    def _kernel_args(
        self, indices: NDArray[np.int64], moves: FloatArray, outcome: tuple[Any, ...]
    ) -> tuple[Any, ...]:
        """The arguments of the numba backend's step kernel for these actions and outputs."""
        a = self._actions
        return (
            self._pos,
            self._vel,
            self._bias,
            self.num_herders,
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
            self._model.radius,
            self._model.inv_mass,
            self._physics,
            self._pairs,
            self._data,
            self.task.goal,
            self.task.observed_sheep,
            self.task.observation_columns.low,
            self.task.observation_columns.high,
            self._obs,
            self._obs32,
            self._dist,
            self._d2,
            self._escapes,
            self.task.score,
            self.max_cycles,
            self._prev_d2,
            self._cycles,
            *outcome,
        )

    def _kernel(self) -> Any:
        return _step_parallel if self.num_envs >= PARALLEL_FROM else _step_serial

    def _step_compiled(
        self, indices: NDArray[np.int64], moves: FloatArray, outcome: tuple[Any, ...]
    ) -> None:
        self._kernel()(*self._kernel_args(indices, moves, outcome))

    def compiled_step(self) -> tuple[Any, tuple[Any, ...], NDArray[np.int64], tuple[Any, ...]]:
        """The numba backend's step for a training loop compiled with numba, which calls it
        without returning to Python (``policies.lockstep`` does, for tabular learners).

        Returns ``(kernel, args, actions, outcome)``: ``kernel(*args)`` advances every sub-env
        one step, as :meth:`step` does but without its checks and without the autoreset (reset
        the ended sub-envs with ``reset(options={"mask": ...})`` afterwards); it takes its
        actions from ``actions`` (B, M) int64, which the loop fills in place, and writes the
        step's outcome into the arrays of ``outcome``: rewards (B, M) float32, flags (2, B, M)
        bool (terminations, truncations), success (B,) bool and info (3, B, M) (d1, d2,
        theta, of the step taken). The current features are :attr:`features`, also readable
        from ``args`` by a compiled loop as the float64 observations (B, M, D).

        Raises:
            ValueError: the backend is not ``"numba"`` or the action type is continuous.
        """
        if self.backend != "numba" or self._actions.kind == CONTINUOUS:
            raise ValueError(
                f"compiled_step() needs backend='numba' and a discrete action type; this env "
                f"has backend={self.backend!r}, action_type={self.action_type!r}"
            )
        if not self._was_reset:
            raise RuntimeError("compiled_step() called before reset(); call reset() first")
        actions = np.zeros((self.num_envs, self.num_herders), dtype=np.int64)
        outcome = self._new_outcome()
        return self._kernel(), self._kernel_args(actions, self._no_moves, outcome), actions, outcome

    def _step_pymunk(
        self, indices: NDArray[np.int64], moves: FloatArray, outcome: tuple[Any, ...]
    ) -> None:
        batch = self._batch
        assert batch is not None
        batch.advance({"herder": moves if self._actions.kind == CONTINUOUS else indices})
        rewards, flags, success, info = outcome
        rewards[:] = batch.rewards["herder"]
        success[:] = batch.success
        flags[0] = success[:, None]
        flags[1] = (self._cycles >= self.max_cycles)[:, None]
        info[0] = self._obs[:, :, _D1]
        info[1] = self._d2[:, None]
        info[2] = self._obs[:, :, _THETA]

    def close(self) -> None:
        """Release the sub-envs' worlds (pymunk backend); the env cannot be reset or stepped
        after (both raise ``RuntimeError``). Closing twice is harmless."""
        if self._batch is not None:
            self._batch.physics.worlds.clear()  # type: ignore[union-attr]
        self._closed = True

    def _check_open(self, call: str) -> None:
        if self._closed:
            raise RuntimeError(f"{call}() called after close(); build a new env")


def check_batch_positions(
    name: str,
    value: Any,
    num_envs: int,
    count: int,
    arena_radius: float,
    body_radius: float,
    envs: NDArray[np.intp] | None = None,
) -> FloatArray:
    """A reset option of positions for every sub-env: real numbers of shape
    (num_envs, count, 2) (the checks of the PettingZoo env's options, per sub-env). The rows
    of ``envs`` (every sub-env if None) must be finite and inside the arena and are returned,
    (len(envs), count, 2); the other rows are ignored, whatever they hold."""
    array = option_array(name, value)
    if array.shape != (num_envs, count, 2):
        raise ValueError(
            f"options[{name!r}] has shape {array.shape}, expected ({num_envs}, {count}, 2)"
        )
    rows = np.arange(num_envs) if envs is None else envs
    array = array[rows]
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        raise ValueError(f"options[{name!r}][{int(rows[bad[0][0]])}] contains NaN or inf")
    limit = arena_radius - body_radius
    outside = np.argwhere(np.hypot(array[..., 0], array[..., 1]) > limit)
    if outside.size:
        row, k = (int(v) for v in outside[0])
        raise ValueError(
            f"options[{name!r}][{int(rows[row])}, {k}] = {array[row, k].tolist()} lies outside "
            "the arena: "
            f"expected a distance from the origin <= {limit:.3f} m (arena radius minus body "
            "radius)"
        )
    return array
