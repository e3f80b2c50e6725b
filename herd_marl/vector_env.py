"""Thousands of herding envs per call: ``herding_v0.vector_env``.

A :class:`HerdingVectorEnv` is the vector env of every task
(:class:`~herd_marl.task_vector_env.TaskVectorEnv`: B sub-envs as arrays, same-step
autoreset, ``final_obs`` and ``_final``, reset options ``mask`` and ``seeds``) over herding's
batched rules
(:class:`~herd_marl.tasks.herding_batch.HerdingBatch`, the rules the PettingZoo env runs with
B = 1), with what herding adds:

* ``backend="numba"`` (the default): one fused kernel per step, herding's rules and the
  compiled circle physics of :mod:`herd_marl.circle_physics` over the sub-envs on all cores, in
  groups of :data:`~herd_marl.flock.LANES` laid out for SIMD; its flock field is
  :func:`~herd_marl.flock.field_lanes`, the same equations as the PettingZoo env's to
  rounding. :meth:`HerdingVectorEnv.compiled_step` hands that kernel to compiled training loops;
* ``backend="pymunk"``: the same rules on one pymunk world per sub-env, the exact dynamics of
  ``herding_v0.parallel_env`` (the fidelity reference);
* starts from the compiled sampler (:mod:`herd_marl.vector_starts`): the PettingZoo sampler's
  start exactly for a seeded reset, the same distribution in one pass for autoresets;
* infos as arrays: ``d1``, ``d2``, ``theta`` (B, M), ``success`` and ``escapes`` (B,), and the
  reset options ``herder_positions`` (B, M, 2) and ``sheep_positions`` (B, N, 2).

Every sub-env owns a ``numpy.random.Generator``; sub-env i of ``seed=s`` is seeded by
``SeedSequence(s, spawn_key=(i,))``, so its episodes are the same whatever the batch size.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from herd_marl.actions import CONTINUOUS
from herd_marl.env import HerdMarlEnv
from herd_marl.task_vector_env import TaskVectorEnv
from herd_marl.tasks.base import option_array
from herd_marl.tasks.herding import FEATURES, HerdingTask
from herd_marl.tasks.herding_batch import HerdingBatch

__all__ = ["BACKENDS", "HerdingVectorEnv", "check_batch_positions"]

FloatArray = NDArray[np.float64]

BACKENDS = ("numba", "pymunk")


class HerdingVectorEnv(TaskVectorEnv):
    """B herding sub-envs stepped together (module docstring); built by
    ``herding_v0.vector_env``.

    Args:
        task: the herding task (parameters, spaces, start rules).
        num_envs: B >= 1.
        action_type: "abstract", "concrete" or "continuous".
        backend: one of ``BACKENDS`` ("numba", "pymunk").
        seed: seeds every sub-env's Generator (None: fresh entropy).
        max_cycles: steps after which a sub-env is truncated.

    Attributes:
        record_final_state: when True (default False), every step's infos also hold
            ``final_state`` (B, S) float32, the ``state()`` at the step's end before any
            autoreset (the rows of the ``_final`` sub-envs are their last states), for
            centralised critics that bootstrap from the state of a truncated episode.
    """

    _batch: HerdingBatch

    def __init__(
        self,
        task: HerdingTask,
        num_envs: int,
        action_type: str = "abstract",
        backend: str = "numba",
        seed: int | None = None,
        max_cycles: int = 400,
    ) -> None:
        if max_cycles is None:
            raise ValueError("max_cycles=None is invalid: expected an integer >= 1")
        super().__init__(
            lambda: HerdMarlEnv(task, action_type, max_cycles, name="herding_v0"),
            num_envs,
            seed,
            backend,
        )
        self._option_keys = frozenset({"herder_positions", "sheep_positions"})
        self.task = task
        self.action_type = action_type
        self.num_herders = task.num_herders
        self.num_sheep = task.num_sheep
        self.obs_size = task.obs_size
        self.dt = task.world_params.dt

    # ------------------------------------------------------------------ reading
    @property
    def herder_positions(self) -> FloatArray:
        """(B, M, 2) herder positions (m), a copy."""
        return self._batch.physics.pos[:, : self.num_herders].copy()

    @property
    def sheep_positions(self) -> FloatArray:
        """(B, N, 2) sheep positions (m), a copy."""
        return self._batch.physics.pos[:, self.num_herders :].copy()

    @property
    def herder_velocities(self) -> FloatArray:
        """(B, M, 2) herder velocities (m/s), a copy."""
        return self._batch.physics.vel[:, : self.num_herders].copy()

    @property
    def sheep_velocities(self) -> FloatArray:
        """(B, N, 2) sheep velocities (m/s), a copy."""
        return self._batch.physics.vel[:, self.num_herders :].copy()

    @property
    def features(self) -> FloatArray:
        """(B, M, 3) float64 ``(d1, d2, theta)`` of the current observation of every herder
        (the tabular learners' feature points; for sub-envs just reset, of their new start)."""
        return self._batch.obs[:, :, FEATURES].copy()

    # ------------------------------------------------------------------ episode
    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env (or those of ``options["mask"]``); ``seed`` re-seeds them all.

        ``options`` may hold ``"mask"`` (B,) bool, ``"herder_positions"`` (B, M, 2),
        ``"sheep_positions"`` (B, N, 2) (placed; the rest sampled around them) and ``"seeds"``
        (B,) integers >= 0: each reset sub-env i then starts exactly as
        ``parallel_env(...).reset(seed=seeds[i])`` does, bit for bit (the sub-env keeps that
        Generator for its later autoresets, which draw in faster blocks and so are not the
        PettingZoo env's later starts). A start is then a function of its seed alone: a
        training run can give every trial its own seed and be resumed exactly, and a held-out
        evaluation on the vector env needs no positions copied. Rows of sub-envs outside the
        mask are ignored. Returns the observations (B, M, D) float32 and the infos.
        """
        return super().reset(seed, options)  # type: ignore[return-value]

    def _rows(self, key: str, value: Any, envs: list[int]) -> FloatArray:
        """A position option, checked in the rows of ``envs`` (finite, inside the arena)."""
        wp = self.task.world_params
        herders = key == "herder_positions"
        check_batch_positions(
            key,
            value,
            self.num_envs,
            self.num_herders if herders else self.num_sheep,
            wp.arena_radius,
            wp.herder_radius if herders else wp.sheep_radius,
            np.asarray(envs, dtype=np.intp),
        )
        return option_array(key, value)

    # ------------------------------------------------------------------ stepping
    def compiled_step(self) -> tuple[Any, tuple[Any, ...], NDArray[np.int64], tuple[Any, ...]]:
        """The numba backend's step for a training loop compiled with numba, which calls it
        without returning to Python (``policies.lockstep`` does, for tabular learners).

        Returns ``(kernel, args, actions, outcome)``: ``kernel(*args)`` advances every sub-env
        one step, as ``step`` does but without its checks and without the autoreset (reset
        the ended sub-envs with ``reset(options={"mask": ...})`` afterwards); it takes its
        actions from ``actions`` (B, M) int64, which the loop fills in place, and writes the
        step's outcome into the arrays of ``outcome``: rewards (B, M) float32, flags (2, B, M)
        bool (terminations, truncations), success (B,) bool and info (3, B, M) (d1, d2,
        theta, of the step taken). The current features are :attr:`features`, also readable
        from ``args`` by a compiled loop as the float64 observations (B, M, D).

        Raises:
            ValueError: the backend is not ``"numba"`` or the action type is continuous.
        """
        batch = self._batch
        if self.backend != "numba" or batch.action_types["herder"].kind == CONTINUOUS:
            raise ValueError(
                f"compiled_step() needs backend='numba' and a discrete action type; this env "
                f"has backend={self.backend!r}, action_type={self.action_type!r}"
            )
        if not self._was_reset:
            raise RuntimeError("compiled_step() called before reset(); call reset() first")
        actions = np.zeros((self.num_envs, self.num_herders), dtype=np.int64)
        outcome = batch.new_outcome()
        no_moves = np.zeros((self.num_envs, 0, 2))
        return batch.fused_kernel, batch.fused_args(actions, no_moves, outcome), actions, outcome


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
