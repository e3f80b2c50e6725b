"""The checks every env module is held to, as functions of a module and its arguments.

``tests/test_every_env.py`` runs them over every module that :func:`herd_marl.registry.discover`
finds; ``tests/test_new_task.py`` runs them on a task added as two files, to show that a new
module is checked the same way with nothing else edited.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import pickle
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from _rollout import random_actions, rollout_digest

from herd_marl.config import MAX_GAIN, MAX_SPEED

__all__ = [
    "COPIES",
    "LIMITS",
    "check_copy_continues",
    "check_entry",
    "check_limits",
    "check_same_seed",
    "check_too_many_agents",
]


def check_entry(module: ModuleType) -> None:
    """The module's ``ENTRY`` describes it: ``parallel_env`` takes every field of the declared
    parameter dataclass and the team argument, and runs the declared task class."""
    entry = module.ENTRY
    defaults = dataclasses.asdict(entry.params())
    env = module.parallel_env(**defaults, **{entry.team_argument: 2})
    assert type(env.unwrapped.task) is entry.task
    assert len(env.possible_agents) >= 2


def check_same_seed(module: ModuleType, kwargs: Mapping[str, Any]) -> None:
    """The same seed gives the same trajectory, another seed another one."""
    first = rollout_digest(module.parallel_env(**kwargs), 5, 60)
    assert rollout_digest(module.parallel_env(**kwargs), 5, 60) == first
    assert rollout_digest(module.parallel_env(**kwargs), 6, 60) != first


def _touching(world: Any) -> int:
    """Contacts in ``world``: pairs of bodies whose circles overlap, plus bodies that reach
    the wall (its inner surface is at the arena radius or beyond)."""
    positions = np.concatenate([world.positions(name) for name in world.groups])
    radii = np.concatenate(
        [np.full(world.count(name), group.radius) for name, group in world.groups.items()]
    )
    gaps = np.hypot(*(positions[:, None, :] - positions[None, :, :]).T).T
    overlap = (gaps < radii[:, None] + radii[None, :]) & ~np.eye(len(radii), dtype=bool)
    at_wall = np.hypot(*positions.T) + radii >= world.arena_radius
    return int(overlap.sum()) // 2 + int(at_wall.sum())


def _step_digest(env: Any, actions: dict[str, Any]) -> str:
    """Digest of one step's full output (observations, rewards, terminations, truncations,
    infos) and the state after it."""
    outputs = env.step(actions)
    digest = hashlib.sha256(repr([sorted(part.items()) for part in outputs[2:]]).encode())
    for agent in sorted(outputs[0]):
        digest.update(outputs[0][agent].tobytes())
        digest.update(np.float64(outputs[1][agent]).tobytes())
    digest.update(env.state().tobytes())
    return digest.hexdigest()


def _into_contact(env: Any) -> None:
    """Drive every agent into something until bodies touch in two steps in a row (so
    Chipmunk carries contact state from step to step); a removal of bodies (a capture: the
    prey leaves the world at once) counts as a touch. Discrete agents alternate, every 25
    steps, between heading for their reference point (action 0) and going around it
    (action 3, which runs into the wall near it); continuous ones run along +x into the
    wall. Fails if no bodies touch within 2000 steps."""
    world = env.unwrapped.world
    touching = 0
    for step in range(2000):
        if not env.agents:
            env.reset()
            touching = 0
        if env.unwrapped.action_type == "continuous":
            push: Any = np.array([1.0, 0.0], dtype=np.float32)
        else:
            push = 0 if step // 25 % 2 == 0 else 3
        generation = world.generation
        env.step(dict.fromkeys(env.agents, push))
        touched = _touching(world) or world.generation != generation
        touching = touching + 1 if touched else 0
        if touching >= 2 and env.agents:
            return
    pytest.fail("no bodies touched in 2 steps in a row within 2000 steps")


COPIES: dict[str, Callable[[Any], Any]] = {
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "deepcopy": copy.deepcopy,
}
"""The ways an env is copied mid-episode, by name."""


def check_copy_continues(
    module: ModuleType, variant: Mapping[str, Any], action_type: str, how: str
) -> None:
    """A copy (``COPIES[how]``) made mid-episode while bodies touch steps exactly like the
    original for 120 steps."""
    env = module.parallel_env(action_type=action_type, max_cycles=None, **variant)
    env.reset(seed=1)
    _into_contact(env)
    twin = COPIES[how](env)
    assert twin.agents == env.agents
    rng, twin_rng = np.random.default_rng(9), np.random.default_rng(9)
    for step in range(120):
        if not env.agents:
            assert not twin.agents
            break
        actions = random_actions(env, rng)
        assert _step_digest(twin, random_actions(twin, twin_rng)) == _step_digest(env, actions), (
            f"the copy differs from the original at step {step} after the copy"
        )


LIMITS = {
    "herder_max_speed": MAX_SPEED,
    "sheep_max_speed": MAX_SPEED,
    **dict.fromkeys(("k1", "k2", "k3", "k4"), MAX_GAIN),
}
"""The largest accepted values of the parameters every env takes."""


def check_limits(module: ModuleType, variant: Mapping[str, Any], action_type: str) -> None:
    """At the :data:`LIMITS`, spaces have finite bounds and 100 steps overflow nowhere: every
    observation, reward and state stays finite and in its space."""
    env = module.parallel_env(action_type=action_type, **variant, **LIMITS)
    spaces = [env.observation_space(a) for a in env.possible_agents] + [env.state_space]
    assert all(np.isfinite(s.low).all() and np.isfinite(s.high).all() for s in spaces)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    with np.errstate(all="raise"):  # no overflow anywhere on the way
        for _ in range(100):
            if not env.agents:
                env.reset()
            obs, rewards, *_ = env.step(random_actions(env, rng))
            for agent, value in obs.items():
                assert np.isfinite(value).all() and env.observation_space(agent).contains(value)
            assert np.isfinite(list(rewards.values())).all() and np.isfinite(env.state()).all()


def check_too_many_agents(module: ModuleType, team_argument: str) -> None:
    """600 agents (more than can ever fit) are rejected by ``parallel_env`` itself, naming
    the argument and how many fit."""
    with pytest.raises(ValueError, match=rf"^{team_argument}=600 is invalid: .* at most \d+ fit"):
        module.parallel_env(**{team_argument: 600})
