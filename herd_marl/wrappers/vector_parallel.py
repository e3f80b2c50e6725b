"""A one-sub-env vector env behind the PettingZoo ``ParallelEnv`` dict API.

Loops written for ``herding_v0.parallel_env`` (``policies.run_episode``, the single-herder
benchmark's jobs, PettingZoo-style scripts) then run on the vector env's compiled physics
unchanged: ``herding_v0.parallel_env(...)`` and ``VectorParallelEnv(herding_v0.vector_env(1,
backend="numba", ...))`` take and return the same dicts. The vector env resets a finished
sub-env in the same step; this wrapper reports that step's outcome and then has no live agents
until the next ``reset()``, as a ParallelEnv does.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from herd_marl.vector_env import HerdingVectorEnv

__all__ = ["VectorParallelEnv"]


class VectorParallelEnv(ParallelEnv):
    """Sub-env 0 of ``vector`` (which must hold exactly one) as a ParallelEnv.

    ``reset(seed=s)`` re-seeds the sub-env's Generator; ``options`` may hold
    ``"herder_positions"`` (M, 2) and ``"sheep_positions"`` (N, 2) as for ``parallel_env``.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "herding_v0_vector", "render_modes": []}

    def __init__(self, vector: HerdingVectorEnv) -> None:
        if vector.num_envs != 1:
            raise ValueError(
                f"VectorParallelEnv wraps a vector env of one sub-env, got num_envs="
                f"{vector.num_envs}"
            )
        self.vector = vector
        self.possible_agents = [f"herder_{i}" for i in range(vector.num_herders)]
        self.agents: list[str] = []
        observation_space = vector.single_observation_space
        self.observation_spaces = dict.fromkeys(self.possible_agents, observation_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, vector.single_action_space)

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        batched = {key: np.asarray(value)[None] for key, value in (options or {}).items()}
        obs, infos = self.vector.reset(seed=seed, options=batched)
        self.agents = self.possible_agents[:]
        return self._split(obs, infos)

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() with no live agents; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing or len(actions) != len(self.agents):
            raise ValueError(
                f"expected one action per live agent {self.agents}, got {sorted(actions)}"
            )
        batch = np.asarray([[actions[a] for a in self.agents]])
        obs, rewards, terms, truncs, infos = self.vector.step(batch)
        view = infos["final_obs"] if infos["_final"][0] else obs
        observations, per_agent = self._split(view, infos)
        agents = self.agents
        self.agents = [] if infos["_final"][0] else agents
        return (
            observations,
            {a: float(rewards[0, i]) for i, a in enumerate(agents)},
            {a: bool(terms[0, i]) for i, a in enumerate(agents)},
            {a: bool(truncs[0, i]) for i, a in enumerate(agents)},
            per_agent,
        )

    def _split(
        self, obs: NDArray[np.float32], infos: Mapping[str, Any]
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        observations = {a: obs[0, i] for i, a in enumerate(self.possible_agents)}
        per_agent = {
            a: {
                "d1": float(infos["d1"][0, i]),
                "d2": float(infos["d2"][0, i]),
                "theta": float(infos["theta"][0, i]),
                "success": bool(infos["success"][0]),
                "escapes": int(infos["escapes"][0]),
            }
            for i, a in enumerate(self.possible_agents)
        }
        return observations, per_agent
