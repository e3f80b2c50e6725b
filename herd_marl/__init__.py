"""herd_marl: PettingZoo multi-agent environments for agent-based herding on a pymunk world."""

from herd_marl.env import HerdMarlEnv
from herd_marl.envs import herding_v0

__version__ = "0.1.0"

__all__ = ["HerdMarlEnv", "__version__", "herding_v0"]

import gymnasium as _gymnasium

_gymnasium.register(
    id="herd_marl/SingleHerding-v0",
    entry_point="herd_marl.wrappers.single_agent:SingleHerdingEnv",
    vector_entry_point="herd_marl.wrappers.vector:SingleHerdingVectorEnv",
    max_episode_steps=400,
)
