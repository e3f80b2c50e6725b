"""A single-herder herding env with the Gymnasium ``Env`` API, for single-agent libraries.

Registered as ``gymnasium.make("herd_marl/SingleHerding-v0")`` with ``max_episode_steps=400``: as
in Gymnasium's own envs, the time limit lives in the registration (``TimeLimit``), so the wrapped
ParallelEnv runs with ``max_cycles=None`` and only terminates (on success).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from numpy.typing import NDArray

from herd_marl.env import RENDER_MODES
from herd_marl.envs import herding_v0

__all__ = ["SingleHerdingEnv"]

_AGENT = "herder_0"


class SingleHerdingEnv(gymnasium.Env):
    """herding_v0 with one herder as a Gymnasium env.

    Observation, action, reward, info and start state are those of ``herder_0`` in
    :mod:`herd_marl.envs.herding_v0` (see its specification). Keyword arguments are passed to
    ``herding_v0.parallel_env`` (``num_herders`` is fixed to 1).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if "num_herders" in kwargs:
            raise TypeError("SingleHerdingEnv has exactly one herder; do not pass num_herders")
        kwargs.setdefault("max_cycles", None)
        self.parallel = herding_v0.parallel_env(num_herders=1, render_mode=render_mode, **kwargs)
        self.render_mode = render_mode
        # the wrapped env's frame rate, 1 / its dt (the class value is the default dt's)
        self.metadata = {**type(self).metadata, "render_fps": self.parallel.metadata["render_fps"]}
        self.observation_space = self.parallel.observation_space(_AGENT)
        self.action_space = self.parallel.action_space(_AGENT)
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
        return obs[_AGENT], infos[_AGENT]

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        obs, rewards, terminations, truncations, infos = self.parallel.step({_AGENT: action})
        return (
            obs[_AGENT],
            float(rewards[_AGENT]),
            bool(terminations[_AGENT]),
            bool(truncations[_AGENT]),
            infos[_AGENT],
        )

    def render(self) -> NDArray[np.uint8] | None:
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()
