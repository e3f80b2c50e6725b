"""Versioned public env modules, each with ``parallel_env``, ``env`` (AEC), ``raw_env`` and
``ENTRY`` (what tests and benchmarks need to know, :class:`herd_marl.registry.EnvEntry`).

Every module in this package whose name does not start with ``_`` is an env, found with
``pkgutil`` (:func:`herd_marl.registry.discover`): adding a module needs no edit here. Each is
imported on first use (``from herd_marl.envs import herding_v0`` or ``herd_marl.envs.herding_v0``).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from herd_marl.registry import module_names

__all__ = module_names(__path__)


def __getattr__(name: str) -> ModuleType:
    """Import env module ``name`` of this package on first access."""
    if name in module_names(__path__):
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(module_names(__path__)))
