"""Versioned public env modules, each with ``parallel_env``, ``env`` (AEC) and ``raw_env``."""

from herd_marl.envs import herding_v0, hunting_v0, tracking_v0

__all__ = ["herding_v0", "hunting_v0", "tracking_v0"]
