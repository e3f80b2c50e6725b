"""Wrappers: the one-agent Gymnasium envs for single-agent libraries (herding, tracking and
hunting with one learnable agent)."""

from herd_marl.wrappers.single_agent import SingleHerdingEnv, SingleHuntingEnv, SingleTrackingEnv

__all__ = ["SingleHerdingEnv", "SingleHuntingEnv", "SingleTrackingEnv"]
