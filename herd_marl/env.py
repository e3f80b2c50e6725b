"""One generic PettingZoo ``ParallelEnv`` that runs any :class:`~herd_marl.tasks.base.Task`.

The env owns the PettingZoo contract (agents, spaces, seeding, validation, truncation,
rendering); the task owns the rules, as batched kernels (:meth:`Task.batch_rules`), which the
env runs over one sub-env on a pymunk world: the vector env runs the same rules over B. Versioned
public modules under ``herd_marl.envs`` build it for one task each.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from herd_marl.actions import ActionType, make_action_type
from herd_marl.render import Renderer
from herd_marl.tasks.base import Outcome, Role, Task
from herd_marl.tasks.batch import BatchRules
from herd_marl.world import World

__all__ = ["RENDER_MODES", "HerdMarlEnv"]

RENDER_MODES = ("human", "rgb_array")

_NEVER = np.iinfo(np.int64).max
"""The rules' own truncation step: never (the env truncates at its ``max_cycles``)."""


class HerdMarlEnv(ParallelEnv):
    """Runs ``task`` on a pymunk :class:`~herd_marl.world.World` as a PettingZoo ParallelEnv.

    Args:
        task: the task (body groups, roles, rules).
        action_type: "continuous", "concrete" or "abstract", for every role.
        max_cycles: steps after which every live agent is truncated; None never truncates (for
            wrappers whose time limit lives elsewhere, e.g. a Gymnasium registration).
        render_mode: None, "human" or "rgb_array".
        name: the env's versioned name, e.g. "herding_v0" (``metadata["name"]``).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "herd_marl",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
        "render_fps": 20,  # at the default dt; each instance sets 1 / its own dt
    }

    def __init__(
        self,
        task: Task,
        action_type: str = "abstract",
        max_cycles: int | None = 400,
        render_mode: str | None = None,
        name: str = "herd_marl",
    ) -> None:
        if max_cycles is not None and (
            isinstance(max_cycles, bool)
            or not isinstance(max_cycles, numbers.Integral)
            or max_cycles < 1
        ):
            raise ValueError(
                f"max_cycles={max_cycles!r} is invalid: expected an integer >= 1 or None"
            )
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode={render_mode!r} is invalid: expected None or one of "
                f"{list(RENDER_MODES)}"
            )
        # frames are one control step apart, so a video plays in real time at 1/dt frames/s
        self.metadata = {
            **type(self).metadata,
            "name": name,
            "render_fps": 1.0 / task.world_params.dt,
        }
        self.task = task
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        self._roles: list[Role] = task.roles()
        self._names = [(role.prefix, role.agents) for role in self._roles]
        self.possible_agents: list[str] = [a for role in self._roles for a in role.agents]
        self.agents: list[str] = []
        self._role_of: dict[str, Role] = {a: role for role in self._roles for a in role.agents}
        self._action_types: dict[str, ActionType] = {
            role.prefix: make_action_type(action_type, role.max_speed, task.action_params)
            for role in self._roles
        }
        self.action_type = action_type
        self.observation_spaces: dict[str, spaces.Space] = {
            a: task.observation_space(self._role_of[a]) for a in self.possible_agents
        }
        self.action_spaces: dict[str, spaces.Space] = {
            a: self._action_types[self._role_of[a].prefix].space for a in self.possible_agents
        }
        self.state_space: spaces.Box = task.state_space()
        self.np_random, self.np_random_seed = seeding.np_random(None)
        self._renderer: Renderer | None = None
        self._cycles = 0
        self._was_reset = False
        self._validators = {
            a: self._action_types[self._role_of[a].prefix].validate for a in self.possible_agents
        }
        self._live_key: list[str] | None = None
        self._live_set: frozenset[str] = frozenset()
        self.episode: BatchRules = task.batch_rules(1, self._action_types, _NEVER, physics="pymunk")
        """The task's batched rules over this one sub-env on pymunk, which run the env."""
        self._world: World = self.episode.physics.worlds[0]  # type: ignore[union-attr]
        self._actions = self.episode.actions

    @property
    def world(self) -> World:
        """The pymunk world of this env's bodies."""
        return self._world

    def body_positions(self) -> dict[str, NDArray[np.float64]]:
        """Every body group's positions (n, 2) by name, each group's bodies in their original
        order (a body taken out of the world, a captured prey, parked far outside it)."""
        pos = self.episode.physics.pos[0]
        return {name: pos[part] for name, part in self.episode.slices.items()}

    # ------------------------------------------------------------------ spaces
    @property
    def action_types(self) -> dict[str, ActionType]:
        """The action type of each role, by role prefix (a copy of the mapping)."""
        return dict(self._action_types)

    def observation_space(self, agent: str) -> spaces.Space:
        """The observation space of ``agent`` (the same object on every call)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        """The action space of ``agent`` (the same object on every call)."""
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ episode
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` re-seeds the env's one Generator.

        ``options`` may hold the task's placement keys (``task.option_keys``); other keys are
        ignored with a warning that names them.
        """
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(
                f"reset(options={options!r}) is invalid: expected None or a dict of option "
                f"keys {sorted(self.task.option_keys)}, not a {type(options).__name__}"
            )
        if seed is not None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        options = dict(options or {})
        unknown = sorted(set(options) - self.task.option_keys)
        if unknown:
            warnings.warn(
                f"reset(options=...) ignores unknown key(s) {unknown}; known keys: "
                f"{sorted(self.task.option_keys)}",
                stacklevel=2,
            )
        self.agents = self.possible_agents[:]
        self._cycles = 0
        self.episode.set_generator(0, self.np_random)
        self.episode.reset([0], [options])
        outcome = self._outcome(self.agents)
        self._was_reset = True
        if self.render_mode == "human":
            self.render()  # the window shows the start, not only the states after a step
        return outcome.observations, outcome.infos

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Advance every live agent by one control step (1/f s).

        Raises:
            ValueError: an unknown, dead or missing agent, or an action outside its space;
                raised before the world changes.
            RuntimeError: ``step`` before the first ``reset``.
        """
        if not self._was_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        self._live()
        canonical = self._validate(actions)
        if not self.agents:
            return {}, {}, {}, {}, {}
        for prefix, names in self._names:
            row = self._actions[prefix][0]
            for i, agent in enumerate(names):
                row[i] = canonical.get(agent, 0)
        self.episode.advance(self._actions)
        outcome = self._outcome(self.agents)
        self._cycles += 1
        truncated = self.max_cycles is not None and self._cycles >= self.max_cycles
        truncations = dict.fromkeys(self.agents, truncated)
        terminations = outcome.terminations
        if truncated or any(terminations.values()):
            self.agents = [a for a in self.agents if not (terminations[a] or truncated)]
        if self.render_mode == "human":
            self.render()
        return (
            outcome.observations,
            outcome.rewards,
            terminations,
            truncations,
            outcome.infos,
        )

    def _outcome(self, agents: list[str]) -> Outcome:
        """What the rules of :attr:`episode` hold for ``agents`` after a reset or a step."""
        rules = self.episode
        wanted = None if len(agents) == len(self.possible_agents) else set(agents)
        observations: dict[str, NDArray[np.float32]] = {}
        rewards: dict[str, float] = {}
        terminations: dict[str, bool] = {}
        for prefix, names in self._names:
            obs = rules.observations[prefix][0]
            reward = rules.rewards[prefix][0].tolist()
            done = rules.terminations[prefix][0].tolist()
            for i, agent in enumerate(names):
                if wanted is None or agent in wanted:
                    observations[agent] = obs[i].copy()
                    rewards[agent] = reward[i]
                    terminations[agent] = done[i]
        return Outcome(observations, rewards, terminations, rules.infos(0, agents))

    def _live(self) -> None:
        """Bring the set of live agents, which :meth:`_validate` checks against, up to date."""
        if self._live_key != self.agents:
            self._live_key = list(self.agents)
            self._live_set = frozenset(self.agents)

    def _validate(self, actions: Mapping[str, Any]) -> dict[str, Any]:
        """Check ``actions`` against the live agents (``_live`` brought their set up to date)
        and return their canonical values."""
        if type(actions) is dict and actions.keys() == self._live_set:
            # the common case, one action per live agent: only the actions need checking
            validate = self._validators
            return {agent: validate[agent](agent, action) for agent, action in actions.items()}
        if not isinstance(actions, Mapping):
            raise ValueError(
                f"actions must be a dict keyed by agent name, got {type(actions).__name__}"
            )
        for agent in actions:
            if agent not in self._live_set:
                if agent in self._role_of:
                    raise ValueError(
                        f"action given for agent {agent!r}, which is not live (terminated, "
                        f"truncated or episode over; call reset()); live agents: {self.agents}"
                    )
                raise ValueError(
                    f"unknown agent {agent!r}; possible agents: {self.possible_agents}"
                )
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(
                f"no action for live agent(s) {missing}; step() needs one action per live agent"
            )
        return {agent: self._validators[agent](agent, action) for agent, action in actions.items()}

    # ------------------------------------------------------------------ extras
    def state(self) -> NDArray[np.float32]:
        """The global state (an element of ``state_space``), documented by the task."""
        return self.episode.state()[0]

    def render(self) -> NDArray[np.uint8] | None:
        """Draw the world: an H x W x 3 uint8 frame ("rgb_array"), a window ("human")."""
        if self.render_mode is None:
            warnings.warn("render() called with render_mode=None; nothing drawn", stacklevel=2)
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.render_mode)
        return self._renderer.draw(self)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
