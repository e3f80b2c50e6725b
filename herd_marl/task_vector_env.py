"""B sub-envs of any task as one batched env: the vector env of every task
(``herding_v0.vector_env`` adds herding's infos and compiled step to it).

A :class:`TaskVectorEnv` holds B sub-envs of one task, run by the task's batched rules
(:class:`~herd_marl.tasks.batch.BatchRules`, the same rules that run its PettingZoo env with
B = 1), and steps them together as arrays:

* observations, rewards, terminations and truncations as arrays, (B, A, ...) per role of
  learnable agents in agent order; a task with one role (tracking, hunting with scripted prey)
  returns the arrays themselves, a task with several (hunting with learnable prey) a dict of
  them keyed by role (``"hunter"``, ``"prey"``), and takes its actions the same way;
* an agent that has left its episode (a captured prey) keeps its row: zeros observed, reward 0,
  terminated; its actions are ignored;
* same-step autoreset: a sub-env whose episode ended (every agent terminated or truncated) is
  reset in the step, its last observations in ``infos["final_obs"]`` and the mask in
  ``infos["_final"]``;
* seeding: sub-env i of ``seed=s`` draws from ``SeedSequence(s, spawn_key=(i,))``, so its
  episodes do not depend on B; ``reset(options={"seeds": [s_0, ...]})`` resets sub-env i as
  ``parallel_env(...).reset(seed=s_i)`` does, the same start and, under the same actions, the
  same trajectory bit for bit.

Two backends, the two physics of the rules:

* ``backend="pymunk"`` (the default): one pymunk world per sub-env, each sub-env bit for bit the
  PettingZoo env; a step costs about what B PettingZoo steps cost.
* ``backend="numba"``: the compiled circle physics, on all cores. Starts and random draws are
  the PettingZoo env's, from the same Generators in the same order; the physics is the circle
  physics (exact circular wall, contacts not warm-started), so trajectories follow the pymunk
  ones to rounding until bodies touch and agree in distribution after.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from herd_marl.env import HerdMarlEnv
from herd_marl.tasks.base import Role, mask_rows, option_array, vector_options
from herd_marl.tasks.batch import BatchRules

__all__ = ["BACKENDS", "TaskVectorEnv"]

BACKENDS = ("pymunk", "numba")
Batch = NDArray[Any] | dict[str, NDArray[Any]]


class TaskVectorEnv:
    """B sub-envs of one task stepped together (module docstring).

    Args:
        make_env: builds one sub-env (a PettingZoo env of the task, ``render_mode=None``).
        num_envs: B >= 1.
        seed: seeds every sub-env's Generator (None: fresh entropy).
        backend: ``"pymunk"`` or ``"numba"`` (module docstring).

    Attributes:
        record_final_state: when True, every step's infos also hold ``final_state`` (B, S),
            each sub-env's state at the step's end before any autoreset.
    """

    record_final_state: bool = False

    def __init__(
        self,
        make_env: Callable[[], HerdMarlEnv],
        num_envs: int,
        seed: int | None = None,
        backend: str = "pymunk",
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: expected an integer >= 1")
        if backend not in BACKENDS:
            raise ValueError(f"backend={backend!r} is invalid: expected one of {list(BACKENDS)}")
        self.num_envs = int(num_envs)
        self.backend = backend
        first = make_env()
        self.metadata = dict(first.metadata)
        self.roles: list[Role] = first.task.roles()
        self.single_observation_spaces: dict[str, spaces.Space] = {
            r.prefix: first.observation_space(r.agents[0]) for r in self.roles
        }
        self.single_action_spaces: dict[str, spaces.Space] = {
            r.prefix: first.action_space(r.agents[0]) for r in self.roles
        }
        self.state_space: spaces.Box = first.state_space
        self.max_cycles = first.max_cycles
        self._option_keys = frozenset(first.task.option_keys)
        self._batch: BatchRules = first.task.batch_rules(
            self.num_envs,
            first.action_types,
            np.iinfo(np.int64).max if first.max_cycles is None else first.max_cycles,
            physics=backend,
        )
        self._was_reset = False
        self._closed = False
        self._seed_all(seed)

    # ------------------------------------------------------------------ spaces
    @property
    def single_observation_space(self) -> spaces.Space:
        """The observation space of one agent of the task's only role."""
        return self.single_observation_spaces[self._only_role().prefix]

    @property
    def single_action_space(self) -> spaces.Space:
        """The action space of one agent of the task's only role."""
        return self.single_action_spaces[self._only_role().prefix]

    def _only_role(self) -> Role:
        if len(self.roles) != 1:
            raise AttributeError(
                f"this task has roles {[r.prefix for r in self.roles]}: use "
                "single_observation_spaces / single_action_spaces, keyed by role"
            )
        return self.roles[0]

    # ------------------------------------------------------------------ episode
    def _seed_all(self, seed: Any) -> None:
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0
        ):
            raise ValueError(f"seed={seed!r} is invalid: expected None or an integer >= 0")
        entropy = np.random.SeedSequence(None if seed is None else int(seed)).entropy
        for i in range(self.num_envs):
            sequence = np.random.SeedSequence(entropy, spawn_key=(i,))
            self._batch.set_generator(i, np.random.Generator(np.random.PCG64(sequence)))

    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[Batch, dict[str, Any]]:
        """Reset every sub-env (or those of ``options["mask"]``); ``seed`` re-seeds them all.

        ``options`` may hold ``"mask"`` (B,) bool, ``"seeds"`` (B,) integers >= 0 (sub-env i
        is reset as ``parallel_env(...).reset(seed=seeds[i])``) and the task's own placement
        keys with one row per sub-env (``options[key][i]`` goes to sub-env i). Rows of
        sub-envs outside the mask are ignored.
        """
        self._check_open("reset")
        options = vector_options(options, self._option_keys | {"mask", "seeds"})
        everyone = np.arange(self.num_envs)
        envs = mask_rows(options.pop("mask"), self.num_envs) if "mask" in options else everyone
        envs = envs.tolist()
        if not self._was_reset and len(envs) < self.num_envs:
            raise ValueError("the first reset() must reset every sub-env: drop options['mask']")
        seeds = self._seeds(options.pop("seeds")) if "seeds" in options else None
        rows = {key: self._rows(key, value, envs) for key, value in options.items()}
        if seed is not None:
            self._seed_all(seed)
        if seeds is not None:  # as parallel_env().reset(seed=s): the Generator of seed s
            for b in envs:
                self._batch.set_generator(b, np.random.default_rng(seeds[b]))
        self._batch.reset(
            envs,
            [{key: value[b] for key, value in rows.items()} for b in envs],
            seeded=seeds is not None,
        )
        self._was_reset = True
        return self._observe(), self._batch.vector_infos()

    def _seeds(self, seeds: Any) -> list[int]:
        array = np.asarray(seeds)
        if (
            array.shape != (self.num_envs,)
            or array.dtype.kind not in "iu"
            or (array.size and array.min() < 0)
        ):
            raise ValueError(
                f"options['seeds'] is invalid: expected integers >= 0 of shape "
                f"({self.num_envs},), got dtype {array.dtype} and shape {array.shape}"
            )
        return [int(s) for s in array.tolist()]

    def _rows(self, key: str, value: Any, envs: list[int]) -> NDArray[np.float64]:
        """The reset option ``key``, one row per sub-env (those outside ``envs`` ignored)."""
        array = option_array(key, value)
        if array.ndim < 1 or array.shape[0] != self.num_envs:
            raise ValueError(
                f"options[{key!r}] has shape {array.shape}: expected one row per sub-env, "
                f"({self.num_envs}, ...)"
            )
        return array

    # ------------------------------------------------------------------ stepping
    def step(self, actions: Batch) -> tuple[Batch, Batch, Batch, Batch, dict[str, Any]]:
        """Advance every sub-env one control step; reset those whose episode ended.

        Args:
            actions: per role (an array for a task with one role, else a dict by role) of
                shape (B, A) integers for discrete action types or (B, A, 2) reals for
                "continuous"; the rows of agents that have left their episode are ignored.

        Returns:
            ``obs``, ``rewards`` (float32), ``terminations``, ``truncations`` (bool), each
            (B, A, ...) per role, and ``infos``: ``final_obs`` (the step's observations before
            the autoreset), ``_final`` (B,) and, with :attr:`record_final_state`,
            ``final_state`` (B, S).

        Raises:
            ValueError: actions of the wrong shape or type, or outside their space; raised
                before any sub-env moves.
            RuntimeError: ``step`` before the first ``reset`` or after ``close``.
        """
        self._check_open("step")
        if not self._was_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        batch = self._check_actions(actions)
        truncated = self._batch.step(batch)
        rewards = {p: r.astype(np.float32) for p, r in self._batch.rewards.items()}
        terminated = {p: t.copy() for p, t in self._batch.terminations.items()}
        done = np.ones(self.num_envs, dtype=np.bool_)
        for prefix, term in terminated.items():
            done &= np.all(term | truncated[prefix], axis=1)
        final_obs = self._observe()
        infos: dict[str, Any] = self._batch.vector_infos()
        infos.update(final_obs=final_obs, _final=done)
        if self.record_final_state:
            infos["final_state"] = self.state()
        ended = np.flatnonzero(done).tolist()
        if ended:
            self._batch.reset(ended, [{} for _ in ended], seeded=False)
        obs = self._observe() if ended else final_obs
        return (
            obs,
            self._by_role(rewards),
            self._by_role(terminated),
            self._by_role(truncated),
            infos,
        )

    def _check_actions(self, actions: Batch) -> dict[str, NDArray[Any]]:
        """The actions per role, (B, A) int64 or (B, A, 2) clipped float32, or a ValueError
        naming what was wrong."""
        if len(self.roles) == 1:
            actions = {self.roles[0].prefix: actions}
        elif not isinstance(actions, Mapping) or set(actions) != {r.prefix for r in self.roles}:
            raise ValueError(
                f"actions must be a dict with one array per role {[r.prefix for r in self.roles]}"
            )
        by_role: dict[str, NDArray[Any]] = {}
        for role in self.roles:
            space = self.single_action_spaces[role.prefix]
            name = "actions" if len(self.roles) == 1 else f"actions[{role.prefix!r}]"
            try:
                array = np.asarray(actions[role.prefix])
            except (TypeError, ValueError) as error:
                raise ValueError(f"{name} are not an array: {error}") from None
            if isinstance(space, spaces.Discrete):
                expected, kinds = (self.num_envs, role.count), "iu"
            else:
                expected, kinds = (self.num_envs, role.count, *space.shape), "fiu"
            if array.shape != expected or array.dtype.kind not in kinds:
                what = "integers" if kinds == "iu" else "real numbers"
                raise ValueError(
                    f"{name} of shape {array.shape} and dtype {array.dtype} given, expected "
                    f"{what} of shape {expected} (num_envs, agents"
                    f"{', 2' if kinds != 'iu' else ''}) for {space}"
                )
            if isinstance(space, spaces.Discrete):
                if array.size and (array.min() < 0 or array.max() >= space.n):
                    b, i = (int(v) for v in np.argwhere((array < 0) | (array >= space.n))[0])
                    raise ValueError(
                        f"{name}[{b}, {i}] = {int(array[b, i])} is out of range "
                        f"[0, {space.n}) of {space}"
                    )
                array = np.ascontiguousarray(array, dtype=np.int64)
            else:
                array = np.asarray(array, dtype=np.float64)
                if not np.all(np.isfinite(array)):
                    b, i = (int(v) for v in np.argwhere(~np.isfinite(array))[0][:2])
                    raise ValueError(f"{name}[{b}, {i}] contains NaN or inf")
                # in float64, as the PettingZoo env clips one agent's action
                array = np.clip(array, -1.0, 1.0)
            by_role[role.prefix] = array
        return by_role

    # ------------------------------------------------------------------ reading
    def _observe(self) -> Batch:
        """A copy of every agent's observation of its sub-env's last reset or step (an agent
        that left in that step: its last one), zeros for agents out of their episode."""
        return self._by_role({p: o.copy() for p, o in self._batch.observations.items()})

    def _by_role(self, values: dict[str, NDArray[Any]]) -> Batch:
        return values[self.roles[0].prefix] if len(self.roles) == 1 else values

    def state(self) -> NDArray[np.float32]:
        """(B, S) global states, each laid out as ``parallel_env(...).state()``."""
        return self._batch.state()

    def close(self) -> None:
        """Close the env; it cannot be reset or stepped after (both raise ``RuntimeError``)."""
        self._closed = True

    def _check_open(self, call: str) -> None:
        if self._closed:
            raise RuntimeError(f"{call}() called after close(); build a new env")
