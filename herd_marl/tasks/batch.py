"""A task's rules over B sub-envs as arrays: the one simulator its envs run on.

A task that supplies :class:`BatchRules` (``Task.batch_rules``; tracking and hunting) is run by
them everywhere: B sub-envs held as (B, bodies, 2) arrays, the task's rules as batched kernels
over them, on one of two physics with the same array interface: ``"pymunk"``
(:class:`~herd_marl.pymunk_batch.PymunkBatch`, one pymunk world per sub-env, the reference) or
``"numba"`` (:class:`~herd_marl.circle_physics.CircleBatch`, the compiled circle physics on all
cores). The PettingZoo env is these rules over one sub-env on pymunk
(:class:`~herd_marl.env.HerdMarlEnv`), the vector env's two backends the same rules over B
sub-envs on either physics, so no rule is written twice. Every random number comes from
sub-env i's own Generator in one order (the start from ``Task.start_positions``, then the task's
per-episode and per-step draws), so sub-env i of either backend starts exactly as
``parallel_env().reset(seed=s_i)``; on pymunk it then runs the same trajectory bit for bit, on
numba it differs only by the physics (exact circle wall, no warm-started contacts).

A subclass declares how its episode starts and ends (:meth:`BatchRules.begin`), what its
scripted bodies and its agents' actions ask of the bodies (:meth:`BatchRules.desired`), and
what a step yields (:meth:`BatchRules.outcome`); this base class owns the bodies, the physics,
the Generators, the step counter and the order of those calls.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from herd_marl.circle_physics import CircleBatch, ContactModel
from herd_marl.flock import FieldConstants, PotentialField
from herd_marl.pymunk_batch import PymunkBatch

if TYPE_CHECKING:
    from herd_marl.actions import ActionType
    from herd_marl.tasks.base import Task

__all__ = ["BatchRules"]

FloatArray = NDArray[np.float64]


class BatchRules(ABC):
    """B sub-envs of one task as arrays (module docstring).

    Args:
        task: the task (its parameters, layouts and start sampler).
        num_envs: B >= 1.
        action_types: the action type of each role, by role prefix.
        max_cycles: steps after which a sub-env is truncated.
        split: the physics records contacts between the bodies below this index and the
            others (:class:`~herd_marl.circle_physics.CircleBatch`; 0: none).
        physics: ``"numba"`` (the compiled circle physics) or ``"pymunk"`` (one pymunk world
            per sub-env, :class:`~herd_marl.pymunk_batch.PymunkBatch`).

    Attributes:
        physics: the bodies of every sub-env, in the task's body-group order.
        rngs: sub-env i's Generator (the vector env sets them).
        cycles: (B,) steps since each sub-env's reset.
        slices: each body group's slice of the bodies, by group name.
        observations: per role, (B, A, D) float32 of the last reset or step (zeros for an
            agent out of its episode).
        rewards: per role, (B, A) float64 rewards of the last step (the PettingZoo env's
            values; the vector env hands them out as float32).
        terminations: per role, (B, A) bool terminations of the last step.
        desired_velocities: (B, bodies, 2) what :meth:`desired` wrote for this step.
    """

    def __init__(
        self,
        task: Task,
        num_envs: int,
        action_types: Mapping[str, ActionType],
        max_cycles: int,
        split: int = 0,
        physics: str = "numba",
    ) -> None:
        self.task = task
        self.num_envs = num_envs
        self.action_types = dict(action_types)
        self.max_cycles = max_cycles
        wp = task.world_params
        groups = task.body_groups()
        sizes = self.group_sizes()
        self.slices: dict[str, slice] = {}
        start = 0
        radius: list[float] = []
        mass: list[float] = []
        for group in groups:
            count = sizes[group.name]
            self.slices[group.name] = slice(start, start + count)
            radius += [group.radius] * count
            mass += [group.mass] * count
            start += count
        if physics == "numba":
            model = ContactModel.of_world(np.array(radius), np.array(mass), wp)
            self.physics: CircleBatch | PymunkBatch = CircleBatch(model, num_envs, split)
        elif physics == "pymunk":
            self.physics = PymunkBatch(wp, groups, self.slices, num_envs, split)
        else:
            raise ValueError(f"physics={physics!r} is invalid: expected 'pymunk' or 'numba'")
        self.desired_velocities = np.zeros_like(self.physics.pos)
        self.actions: dict[str, NDArray[Any]] = {
            role.prefix: self.action_types[role.prefix].batch(num_envs, role.count)
            for role in task.roles()
        }
        """Per role, action arrays of the rules' own that a caller may fill and pass to
        :meth:`advance` (the PettingZoo env does; a kernel may be bound to them)."""
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0)] * num_envs
        self.cycles = np.zeros(num_envs, dtype=np.int64)
        self.observations: dict[str, NDArray[np.float32]] = {}
        self.rewards: dict[str, NDArray[np.float64]] = {}
        self.terminations: dict[str, NDArray[np.bool_]] = {}
        for role in task.roles():
            shape = (num_envs, role.count)
            space = task.observation_space(role)
            self.observations[role.prefix] = np.zeros((*shape, *space.shape), dtype=np.float32)
            self.rewards[role.prefix] = np.zeros(shape)
            self.terminations[role.prefix] = np.zeros(shape, dtype=np.bool_)

    # ------------------------------------------------------------------ declarations
    @abstractmethod
    def group_sizes(self) -> dict[str, int]:
        """How many bodies each of the task's body groups holds, by group name."""

    @abstractmethod
    def begin(self, rows: Sequence[int]) -> None:
        """Start the episodes of sub-envs ``rows`` (their bodies placed, at rest): draw the
        task's per-episode numbers from each row's Generator, as the task's ``on_reset`` does,
        and set their episode state and observations."""

    @abstractmethod
    def desired(self, actions: Mapping[str, NDArray[Any]]) -> None:
        """Write every body's desired velocity of this step into ``desired_velocities``:
        the agents' ``actions`` (per role, (B, A) indices or (B, A, 2) moves) decoded and the
        scripted bodies' rules, drawing this step's random numbers from the Generators."""

    @abstractmethod
    def outcome(self) -> None:
        """After the physics: update the episode state and write the step's observations,
        rewards and terminations."""

    @abstractmethod
    def state(self) -> NDArray[np.float32]:
        """(B, S) global states, each laid out as the task's ``state``."""

    @abstractmethod
    def infos(self, b: int, agents: Sequence[str]) -> dict[str, dict[str, Any]]:
        """The PettingZoo infos of sub-env b's ``agents`` after its last reset or step."""

    def sheep_field(self, scripted: bool = True) -> tuple[FieldConstants, bool]:
        """The constants of the compiled potential field (eq. 1-4) the task's sheep follow, and
        whether they follow a behaviour of the task's own instead (``scripted`` False: no sheep
        is scripted, as hunting's learnable prey; never custom). A custom behaviour's sheep
        still get the compiled field in the kernels (its constants are then the task's
        defaults), then :meth:`flock_velocities` overwrites their rows."""
        behaviour = getattr(self.task, "behaviour", None)
        custom = scripted and not isinstance(behaviour, PotentialField)
        field = (
            behaviour
            if isinstance(behaviour, PotentialField)
            else PotentialField(self.task.flock_params, self.task.world_params.arena_radius)
        )
        return field.kernel_args, custom

    def vector_infos(self) -> dict[str, NDArray[Any]]:
        """Per-sub-env arrays the vector env adds to its reset's and step's infos (of the step
        taken, before any autoreset); none by default."""
        return {}

    def flock_velocities(self, b: int, rows: NDArray[np.intp] | slice) -> FloatArray:
        """What a task's own (uncompiled) sheep behaviour asks of bodies ``rows`` of sub-env b,
        reacting to its ``"herder"`` bodies; drawn from b's Generator. A task whose sheep do not
        follow the compiled potential field calls it per sub-env after its kernel: that is the
        plain-numpy path, slower and otherwise the same."""
        pos, vel = self.physics.pos[b], self.physics.vel[b]
        herders = pos[self.slices["herder"]]
        return self.task.behaviour(pos[rows], vel[rows], herders, self.rngs[b])  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ episode
    def reset(
        self,
        rows: Sequence[int],
        options: Sequence[Mapping[str, Any]],
        seeded: bool | None = None,
    ) -> None:
        """New episodes for sub-envs ``rows``: each one's start drawn by the task's sampler
        from its Generator (``options[k]`` the placement options of ``rows[k]``), then
        :meth:`begin`. ``seeded`` says whether the vector env reset the Generators from seeds
        (None: the PettingZoo env's reset); a task may sample faster when it is False, as
        long as the distribution is the same and a seeded start is the sampler's."""
        pos = self.physics.pos
        for b, opts in zip(rows, options, strict=True):
            start = self.task.start_positions(self.rngs[b], opts)
            for name, where in self.slices.items():
                pos[b, where] = start[name]
        self.place(rows)

    def place(self, rows: Sequence[int] | NDArray[np.intp]) -> None:
        """New episodes for sub-envs ``rows`` from the bodies' positions as they are (the
        caller placed them; :meth:`reset` samples them): their physics cleared, at rest, then
        :meth:`begin`."""
        index = np.asarray(rows, dtype=np.intp)
        self.physics.clear(index)
        self.cycles[index] = 0
        for role in self.observations:
            self.terminations[role][index] = False
        self.begin(index.tolist())

    def step(self, actions: Mapping[str, NDArray[Any]]) -> dict[str, NDArray[np.bool_]]:
        """One control step of every sub-env; returns the truncations per role (B, A): the
        agents in their episode at the step's start of a sub-env that reached ``max_cycles``
        (an agent that left before, a captured prey, is not truncated again)."""
        before = {prefix: t.copy() for prefix, t in self.terminations.items()}
        self.advance(actions)
        cut = self.cycles >= self.max_cycles
        return {prefix: cut[:, None] & ~left for prefix, left in before.items()}

    def advance(self, actions: Mapping[str, NDArray[Any]]) -> None:
        """One control step of every sub-env without the truncations (the PettingZoo env
        truncates by its own step count)."""
        self.desired(actions)
        self.physics.step(self.desired_velocities)
        if self.num_envs == 1:  # the PettingZoo env: an item costs far less than a ufunc
            self.cycles[0] += 1
        else:
            self.cycles += 1
        self.outcome()

    def set_generator(self, b: int, rng: np.random.Generator) -> None:
        """Give sub-env b the Generator ``rng``."""
        self.rngs[b] = rng
