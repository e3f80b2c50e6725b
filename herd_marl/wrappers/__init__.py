"""Wrappers: the single-herder Gymnasium env for single-agent libraries."""

from herd_marl.wrappers.single_agent import SingleHerdingEnv

__all__ = ["SingleHerdingEnv"]
