"""Builds the PettingZoo-style ``parallel_env`` / ``raw_env`` / ``env`` trio of an env module."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from herd_marl.env import HerdMarlEnv

__all__ = ["aec_factories"]


def aec_factories(
    parallel_env: Callable[..., HerdMarlEnv], doc: str | None
) -> tuple[Callable[..., AECEnv], Callable[..., AECEnv]]:
    """The ``raw_env`` and ``env`` of a module whose native API is ``parallel_env``.

    ``raw_env(**kwargs)`` is the AEC view of ``parallel_env(**kwargs)`` (PettingZoo's
    ``parallel_to_aec_wrapper``); ``env(**kwargs)`` adds the order-enforcing wrapper, as
    PettingZoo's own env modules do.
    """

    def raw_env(**kwargs: Any) -> AECEnv:
        return parallel_to_aec_wrapper(parallel_env(**kwargs))

    def env(**kwargs: Any) -> AECEnv:
        return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))

    raw_env.__doc__ = f"AEC version of ``parallel_env`` (same arguments).\n\n{doc or ''}"
    env.__doc__ = f"AEC version with PettingZoo's order enforcing (same arguments).\n\n{doc or ''}"
    return raw_env, env
