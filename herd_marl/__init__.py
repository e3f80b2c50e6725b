"""herd_marl: PettingZoo multi-agent environments for agent-based herding on a pymunk world."""

from herd_marl.env import HerdMarlEnv
from herd_marl.envs import herding_v0

__version__ = "0.1.0"

__all__ = ["HerdMarlEnv", "__version__", "herding_v0"]

import gymnasium as _gymnasium

for _task in ("Herding", "Tracking", "Hunting"):
    _gymnasium.register(
        id=f"herd_marl/Single{_task}-v0",
        entry_point=f"herd_marl.wrappers.single_agent:Single{_task}Env",
        vector_entry_point=f"herd_marl.wrappers.vector:Single{_task}VectorEnv",
        max_episode_steps=400,
    )
del _task
