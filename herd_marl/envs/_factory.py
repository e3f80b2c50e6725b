"""Builds the PettingZoo-style ``parallel_env`` / ``raw_env`` / ``env`` trio of an env module."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from herd_marl.env import HerdMarlEnv

__all__ = ["aec_factories", "torchrl_factory", "vector_factory"]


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


def vector_factory(parallel_env: Callable[..., HerdMarlEnv], name: str) -> Callable[..., Any]:
    """The ``vector_env`` of a task module: B sub-envs of ``parallel_env(**kwargs)`` stepped
    together (:class:`herd_marl.task_vector_env.TaskVectorEnv`), on pymunk or numba."""
    from herd_marl.task_vector_env import TaskVectorEnv

    def vector_env(
        num_envs: int,
        seed: int | None = None,
        backend: str = "pymunk",
        max_cycles: int = 400,
        **kwargs: Any,
    ) -> TaskVectorEnv:
        if "render_mode" in kwargs:
            raise ValueError(f"{name}.vector_env does not render: drop render_mode")
        return TaskVectorEnv(
            lambda: parallel_env(max_cycles=max_cycles, **kwargs), num_envs, seed, backend
        )

    vector_env.__doc__ = (
        f"``num_envs`` sub-envs of ``{name}.parallel_env(max_cycles=..., **kwargs)`` stepped "
        "together as arrays (same-step autoreset, ``final_obs``, ``_final``; reset options "
        "``mask``, ``seeds`` and the env's placement keys with one row per sub-env): see "
        ":class:`herd_marl.task_vector_env.TaskVectorEnv`. ``backend``: ``'pymunk'`` (the task's "
        "batched rules on B pymunk worlds, each sub-env the PettingZoo env bit for bit) or "
        "``'numba'`` (the same rules on the compiled circle physics)."
    )
    return vector_env


def torchrl_factory(vector_env: Callable[..., Any], name: str) -> Callable[..., Any]:
    """The ``torchrl_env`` of a module whose ``vector_env`` is a
    :class:`herd_marl.task_vector_env.TaskVectorEnv`: one TorchRL agent group per role
    (:class:`herd_marl.wrappers.torchrl_tasks.TaskTorchRLEnv`)."""

    def torchrl_env(
        num_envs: int, device: str = "cpu", state: bool = False, **vector_env_kwargs: Any
    ) -> Any:
        try:
            from herd_marl.wrappers.torchrl_tasks import TaskTorchRLEnv
        except ModuleNotFoundError as error:
            from herd_marl.extras import missing_extra

            raise ModuleNotFoundError(
                missing_extra(error, "torchrl", f"{name}.torchrl_env"), name=error.name
            ) from error
        return TaskTorchRLEnv(vector_env(num_envs, **vector_env_kwargs), device=device, state=state)

    torchrl_env.__doc__ = (
        f"``{name}.vector_env(num_envs, **vector_env_kwargs)`` as a TorchRL ``EnvBase``: batch "
        "size [num_envs], one agent group per role; ``state=True`` adds the global state under "
        "the root key ``'state'``. Layout: :mod:`herd_marl.wrappers.torchrl_tasks`. Needs the "
        "``torchrl`` extra."
    )
    return torchrl_env
