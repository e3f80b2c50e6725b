"""herd_marl: PettingZoo multi-agent environments for agent-based herding on a pymunk world."""

from herd_marl.env import HerdMarlEnv
from herd_marl.envs import herding_v0

__version__ = "0.1.0"

__all__ = ["HerdMarlEnv", "__version__", "herding_v0"]

from herd_marl.registry import register_gymnasium as _register_gymnasium

_register_gymnasium()  # herd_marl/Single<Task>-v<k> for every env module
