"""Rollout digests and the golden cases every env module is pinned to.

:func:`rollout_digest` hashes what an env hands to a learner (observations, rewards, the global
state) over a seeded random-action rollout, so two runs with equal digests are bit-identical.
:func:`golden_cases` lists, for every module under ``herd_marl.envs`` (found with ``pkgutil`` by
:func:`herd_marl.registry.discover`, so a new env needs no edit here), one case per action type
and per variant of :func:`variants` (its defaults and its ``ENTRY.variants``);
``tests/golden_digests.json`` holds their digests, written on purpose by
``python -m tests.regen_golden`` and checked by ``tests/test_every_env.py``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from herd_marl.registry import discover

__all__ = [
    "ACTION_TYPES",
    "GOLDEN_PATH",
    "GOLDEN_SEED",
    "GOLDEN_STEPS",
    "env_modules",
    "golden_cases",
    "load_golden",
    "random_actions",
    "rollout_digest",
    "variants",
]

ACTION_TYPES = ("abstract", "concrete", "continuous")
GOLDEN_PATH = Path(__file__).with_name("golden_digests.json")
GOLDEN_SEED = 3
GOLDEN_STEPS = 450
"""Steps of a golden rollout: past the default ``max_cycles`` of 400, so a reset is included."""


def env_modules() -> dict[str, ModuleType]:
    """Every env module under ``herd_marl.envs``, by name (sorted)."""
    return {name: env.module for name, env in sorted(discover().items())}


def variants() -> dict[str, list[dict[str, Any]]]:
    """Keyword arguments of every module's cases: its defaults (``{}``), then the variants its
    ``ENTRY`` declares (the benchmark's flock sizes and the roles and groups that the defaults
    leave out)."""
    return {
        name: [{}, *(dict(variant) for variant in env.entry.variants)]
        for name, env in sorted(discover().items())
    }


def _case_key(module: str, action_type: str, kwargs: dict[str, Any]) -> str:
    extra = ",".join(f"{k}={kwargs[k]!r}" for k in sorted(kwargs))
    return f"{module}/{action_type}" + (f"/{extra}" if extra else "")


def golden_cases() -> dict[str, tuple[ModuleType, dict[str, Any]]]:
    """``{key: (module, kwargs)}`` of every golden rollout (``kwargs`` include action_type)."""
    cases = {}
    modules = env_modules()
    for name, kwargs_list in variants().items():
        module = modules[name]
        for action_type in ACTION_TYPES:
            for variant in kwargs_list:
                key = _case_key(name, action_type, variant)
                cases[key] = (module, {"action_type": action_type, **variant})
    return cases


def load_golden() -> dict[str, str]:
    """The committed digests, ``{}`` if the file is missing."""
    if not GOLDEN_PATH.exists():
        return {}
    return json.loads(GOLDEN_PATH.read_text())


def random_actions(env: Any, rng: np.random.Generator) -> dict[str, Any]:
    """One seeded random action per live agent. Continuous ones are uniform, also outside the
    box (the env clips them); a discrete one is action 0 (head for the agent's reference
    point: the flock, the target, the nearest prey or hunter) half of the time, else uniform,
    so that bodies touch and prey are captured within a short rollout."""
    if env.unwrapped.action_type == "continuous":
        return {a: rng.uniform(-1.3, 1.3, 2).astype(np.float32) for a in env.agents}
    return {
        a: 0 if rng.random() < 0.5 else int(rng.integers(env.action_space(a).n)) for a in env.agents
    }


def rollout_digest(env: Any, seed: int, steps: int) -> str:
    """Digest of ``steps`` steps of ``env`` from ``reset(seed)`` with :func:`random_actions`
    drawn from a Generator seeded with ``seed``; resets when the episode is over.

    Hashes every observation and reward (agents sorted) and the global state of every step.
    """
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    digest = hashlib.sha256()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        obs, rewards, *_ = env.step(random_actions(env, rng))
        for agent in sorted(obs):
            digest.update(obs[agent].tobytes())
            digest.update(np.float64(rewards[agent]).tobytes())
        digest.update(env.state().tobytes())
    return digest.hexdigest()
