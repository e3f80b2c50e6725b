"""The task protocol: everything that makes one task differ from another on the shared world.

A task (like an MPE scenario or a VMAS ``BaseScenario``) declares its body groups and its roles of
learnable agents, samples start states, and supplies its rules as batched kernels over B
sub-envs (:meth:`Task.batch_rules`, a :class:`~herd_marl.tasks.batch.BatchRules`): what its
scripted bodies do, how its agents' actions move their bodies, and what a step yields
(observations, rewards, terminations, infos). Those rules run everywhere: the generic PettingZoo
env (:class:`herd_marl.env.HerdMarlEnv`) is them over one sub-env on its pymunk world, the vector
env the same rules over B sub-envs on either physics, so no rule is written twice. A new task is
a file under ``tasks/`` (its task and its rules; plain numpy rules work, slower) plus a
versioned module under ``envs/``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from herd_marl.actions import ActionType
from herd_marl.config import ActionParams, FlockParams, WorldParams
from herd_marl.world import BodyGroup

if TYPE_CHECKING:
    from herd_marl.tasks.batch import BatchRules

__all__ = [
    "Outcome",
    "Role",
    "Task",
    "check_positions",
    "mask_rows",
    "option_array",
    "vector_options",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Role:
    """A kind of learnable agent: ``count`` agents named ``{prefix}_0 ...`` driving bodies of
    ``group`` at up to ``max_speed`` m/s. Agents of one role share identical spaces."""

    prefix: str
    group: str
    count: int
    max_speed: float

    @property
    def agents(self) -> list[str]:
        """The agent names of this role, in order."""
        return [f"{self.prefix}_{i}" for i in range(self.count)]


@dataclass
class Outcome:
    """What the env returns for the live agents after a reset or a step."""

    observations: dict[str, NDArray[np.float32]]
    rewards: dict[str, float]
    terminations: dict[str, bool]
    infos: dict[str, dict[str, Any]] = field(default_factory=dict)


def option_array(name: str, value: Any) -> FloatArray:
    """Reset option ``options[name]`` as a float64 array.

    Raises:
        ValueError: ``value`` is not a rectangular array of real numbers (a ragged list,
            strings, complex or boolean numbers, objects); the message names the option.
    """
    try:
        array = np.asarray(value)
    except (ValueError, TypeError) as error:
        raise ValueError(
            f"options[{name!r}] is invalid: expected a rectangular array of real numbers, got "
            f"a {type(value).__name__} numpy cannot make one of ({error})"
        ) from None
    if array.dtype.kind not in "iuf":
        raise ValueError(
            f"options[{name!r}] is invalid: expected real numbers, got an array of dtype "
            f"{array.dtype} (from a {type(value).__name__})"
        )
    return array.astype(np.float64)


def vector_options(options: Any, known: frozenset[str]) -> dict[str, Any]:
    """A vector env's ``reset(options=...)`` as a dict, checked against its ``known`` keys.

    Raises:
        ValueError: ``options`` is neither None nor a mapping, or holds a key not in
            ``known``; the message lists the known keys.
    """
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(
            f"reset(options={options!r}) is invalid: expected None or a dict with keys among "
            f"{sorted(known)}, not a {type(options).__name__}"
        )
    options = dict(options or {})
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(
            f"reset(options=...) got unknown key(s) {unknown}; known keys: {sorted(known)}"
        )
    return options


def mask_rows(value: Any, num_envs: int) -> NDArray[np.intp]:
    """The sub-envs a vector env's ``options["mask"]`` selects, as indices.

    Raises:
        ValueError: ``value`` is not a bool array of shape (num_envs,); the message names the
            option and what it got.
    """
    array = np.asarray(value)
    if array.dtype != np.bool_ or array.shape != (num_envs,):
        raise ValueError(
            f"options['mask'] is invalid: expected a bool array of shape ({num_envs},), got "
            f"dtype {array.dtype} and shape {array.shape}"
        )
    return np.flatnonzero(array).astype(np.intp)


def check_positions(
    name: str, value: Any, count: int, arena_radius: float, body_radius: float
) -> FloatArray:
    """Validate a reset option of body positions: real numbers (:func:`option_array`), shape
    (count, 2), finite, inside the arena."""
    array = option_array(name, value)
    if array.shape != (count, 2):
        raise ValueError(f"options[{name!r}] has shape {array.shape}, expected ({count}, 2)")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"options[{name!r}] contains NaN or inf")
    limit = arena_radius - body_radius
    radius = np.sqrt(np.sum(array * array, axis=1))
    outside = np.flatnonzero(radius > limit)
    if outside.size:
        k = int(outside[0])
        raise ValueError(
            f"options[{name!r}][{k}] = {array[k].tolist()} lies outside the arena: expected a "
            f"distance from the origin <= {limit:.3f} m (arena radius minus body radius)"
        )
    return array


class Task(ABC):
    """Base class of tasks (module docstring).

    Args:
        world_params, flock_params, action_params: the shared parameters.
    """

    name: str = "task"
    option_keys: frozenset[str] = frozenset()

    def __init__(
        self, world_params: WorldParams, flock_params: FlockParams, action_params: ActionParams
    ) -> None:
        self.world_params = world_params
        self.flock_params = flock_params
        self.action_params = action_params

    # --------------------------------------------------------------- declarations
    @abstractmethod
    def body_groups(self) -> list[BodyGroup]:
        """The world's body groups, in state order."""

    @abstractmethod
    def roles(self) -> list[Role]:
        """The roles of learnable agents, in agent order."""

    @abstractmethod
    def observation_space(self, role: Role) -> spaces.Box:
        """The observation space shared by every agent of ``role`` (one object per role)."""

    @abstractmethod
    def state_space(self) -> spaces.Box:
        """The space of the global state (the env's ``state()``, the rules'
        :meth:`~herd_marl.tasks.batch.BatchRules.state` per sub-env)."""

    # --------------------------------------------------------------- episode
    @abstractmethod
    def start_positions(
        self, rng: np.random.Generator, options: Mapping[str, Any]
    ) -> dict[str, FloatArray]:
        """Positions (n, 2) per body group for a new episode."""

    def agent_body(self, agent: str) -> tuple[str, int]:
        """The (group, current index) of the body that ``agent`` drives."""
        prefix, _, index = agent.rpartition("_")
        for role in self.roles():
            if role.prefix == prefix:
                return role.group, int(index)
        raise KeyError(agent)

    @abstractmethod
    def reference_points(
        self, positions: Mapping[str, FloatArray], agents: Sequence[str]
    ) -> FloatArray:
        """Reference point (k, 2) of each agent's discrete actions (flock COM, target, prey),
        from the bodies' ``positions`` by group (every body of a group in its original order;
        a removed one parked beyond :data:`~herd_marl.circle_physics.PARKED`)."""

    @abstractmethod
    def batch_rules(
        self,
        num_envs: int,
        action_types: Mapping[str, ActionType],
        max_cycles: int,
        physics: str = "numba",
    ) -> BatchRules:
        """The task's rules over B sub-envs as arrays
        (:class:`~herd_marl.tasks.batch.BatchRules`) on ``physics`` (``"pymunk"`` or
        ``"numba"``), which run its PettingZoo env and both backends of its vector env."""

    def draw(self, ax: Any, env: Any) -> None:  # noqa: B027
        """Task-specific drawing (goal, radius) of ``env`` (its ``body_positions()`` and its
        rules, ``env.episode``) on a matplotlib axis; optional."""
