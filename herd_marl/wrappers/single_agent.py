"""One-agent envs with the Gymnasium ``Env`` API, for single-agent libraries.

Every env module ``<task>_v<k>`` is registered as ``gymnasium.make("herd_marl/Single<Task>-v<k>")``
(:func:`herd_marl.registry.register_gymnasium`): ``"herd_marl/SingleHerding-v0"`` (one herder),
``"herd_marl/SingleTracking-v0"`` (one tracker), ``"herd_marl/SingleHunting-v0"`` (one hunter,
scripted prey), and a new task's module without an edit; each with ``max_episode_steps=400``:
as in Gymnasium's own envs, the time limit
lives in the registration (``TimeLimit``), so the wrapped ParallelEnv runs with
``max_cycles=None`` and only terminates (herding: on success; hunting: when every prey is
caught; tracking never terminates).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from numpy.typing import NDArray

from herd_marl.env import RENDER_MODES
from herd_marl.registry import find

__all__ = ["SingleAgentEnv", "SingleHerdingEnv", "SingleHuntingEnv", "SingleTrackingEnv"]


class SingleAgentEnv(gymnasium.Env):
    """An env module's one-agent configuration as a Gymnasium env (what every registered id
    builds).

    Observation, action, reward, info and start state are the agent's in the module's
    specification.

    Args:
        render_mode: None, "human" or "rgb_array".
        env_module: the env module, e.g. ``"tracking_v0"`` (the registration sets it).
        **kwargs: passed to the module's ``parallel_env``; its team size (the ``ENTRY``'s
            ``team_argument``) is fixed to 1, and the env must then have one learnable agent.

    Attributes:
        team: the module's team-size argument, fixed to 1.
        agent: the one learnable agent, e.g. ``"herder_0"``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": list(RENDER_MODES), "render_fps": 20}
    default_module: ClassVar[str] = "herding_v0"

    def __init__(
        self, render_mode: str | None = None, env_module: str | None = None, **kwargs: Any
    ) -> None:
        registered = find(env_module or self.default_module)
        self.team = registered.entry.team_argument
        if self.team in kwargs:
            raise TypeError(f"{type(self).__name__} has exactly one agent; do not pass {self.team}")
        kwargs.setdefault("max_cycles", None)
        self.parallel = registered.parallel_env(render_mode=render_mode, **{self.team: 1}, **kwargs)
        agents = self.parallel.possible_agents
        if len(agents) != 1:
            raise TypeError(
                f"{registered.name} with {self.team}=1 and {kwargs} has the learnable agents "
                f"{agents}: a one-agent Gymnasium env needs exactly one"
            )
        self.agent: str = agents[0]
        self.render_mode = render_mode
        # the wrapped env's frame rate, 1 / its dt (the class value is the default dt's)
        self.metadata = {**type(self).metadata, "render_fps": self.parallel.metadata["render_fps"]}
        self.observation_space = self.parallel.observation_space(self.agent)
        self.action_space = self.parallel.action_space(self.agent)
        self._inner_seeded = False

    @property
    def world(self) -> Any:
        """The pymunk world of the wrapped env."""
        return self.parallel.world

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and not self._inner_seeded:
            # the first reset without a seed draws the inner env's seed from our Generator
            seed = int(self.np_random.integers(2**31))
        self._inner_seeded = True
        obs, infos = self.parallel.reset(seed=seed, options=options)
        return obs[self.agent], infos[self.agent]

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        agent = self.agent
        obs, rewards, terminations, truncations, infos = self.parallel.step({agent: action})
        return (
            obs[agent],
            float(rewards[agent]),
            bool(terminations[agent]),
            bool(truncations[agent]),
            infos[agent],
        )

    def render(self) -> NDArray[np.uint8] | None:
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()


class SingleHerdingEnv(SingleAgentEnv):
    """herding_v0 with one herder (``herder_0``) as a Gymnasium env: see
    :mod:`herd_marl.envs.herding_v0`; keyword arguments go to its ``parallel_env``."""


class SingleTrackingEnv(SingleAgentEnv):
    """tracking_v0 with one tracker (``tracker_0``) as a Gymnasium env: see
    :mod:`herd_marl.envs.tracking_v0`; keyword arguments go to its ``parallel_env``."""

    default_module = "tracking_v0"


class SingleHuntingEnv(SingleAgentEnv):
    """hunting_v0 with one hunter (``hunter_0``) and scripted prey as a Gymnasium env: see
    :mod:`herd_marl.envs.hunting_v0`; keyword arguments go to its ``parallel_env``."""

    default_module = "hunting_v0"
