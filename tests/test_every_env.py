"""The checks every env module gets, parametrised over the modules found under herd_marl.envs.

A new module under ``herd_marl.envs`` is picked up by ``pkgutil`` (``_rollout.env_modules``) and
runs every check here without an edit; the checks that need committed data (golden digests,
the memory-growth figure of ``benchmarks.throughput``) fail until the module is added there.

Per golden case (module x action type x variant of ``_rollout.VARIANTS``): PettingZoo's AEC and
parallel API tests, its seed tests, its state and render tests, the committed rollout digest
(``python -m tests.regen_golden`` rewrites them when a change of dynamics is intended), and the
same-seed check. Per module and variant: pickle and deepcopy mid-episode while bodies touch.
Once: PettingZoo's max-cycles test per module, and a short run of the memory-growth figure.
"""

from __future__ import annotations

import copy
import hashlib
import pickle
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from _pettingzoo_suite import pettingzoo_suite, quiet_suite_warnings
from _rollout import (
    GOLDEN_PATH,
    GOLDEN_SEED,
    GOLDEN_STEPS,
    VARIANTS,
    env_modules,
    golden_cases,
    load_golden,
    random_actions,
    rollout_digest,
)
from pettingzoo.test import max_cycles_test

from benchmarks import throughput
from herd_marl.config import MAX_GAIN, MAX_SPEED

MODULES = env_modules()
CASES = golden_cases()
GOLDEN = load_golden()
COPY_CASES = [
    (name, variant) for name in MODULES for variant in VARIANTS.get(name, [{}]) if variant
] + [(name, {}) for name in MODULES]


@pytest.fixture(autouse=True)
def _quiet_expected_warnings():
    # roles with different spaces (hunters and learnable prey) are by design
    with quiet_suite_warnings(
        "Agents have different observation space", "Observations are different shapes"
    ):
        yield


def test_modules_are_found():
    assert {"herding_v0", "hunting_v0", "tracking_v0"} <= set(MODULES)


def test_every_case_has_a_committed_golden_digest():
    missing = sorted(set(CASES) - set(GOLDEN))
    stale = sorted(set(GOLDEN) - set(CASES))
    assert not missing and not stale, (
        f"golden digests missing for {missing}, left over for {stale}: run "
        f"`python -m tests.regen_golden` and commit {GOLDEN_PATH.name}"
    )


@pytest.mark.golden
@pytest.mark.parametrize("key", sorted(CASES))
def test_rollout_matches_its_golden_digest(key):
    module, kwargs = CASES[key]
    digest = rollout_digest(module.parallel_env(**kwargs), GOLDEN_SEED, GOLDEN_STEPS)
    assert digest == GOLDEN.get(key), (
        f"{key}: the trajectory changed. If that is intended, run `python -m "
        "tests.regen_golden` and say so in the commit; otherwise the change broke determinism "
        "or the default dynamics"
    )


@pytest.mark.parametrize("key", sorted(CASES))
def test_same_seed_same_trajectory_other_seed_differs(key):
    module, kwargs = CASES[key]
    first = rollout_digest(module.parallel_env(**kwargs), 5, 60)
    assert rollout_digest(module.parallel_env(**kwargs), 5, 60) == first
    assert rollout_digest(module.parallel_env(**kwargs), 6, 60) != first


@pytest.mark.parametrize("key", sorted(CASES))
def test_pettingzoo_suite(key):
    module, kwargs = CASES[key]
    pettingzoo_suite(module, kwargs, api_cycles=200, seed_cycles=100)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_max_cycles(name):
    max_cycles_test(MODULES[name])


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


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize(("name", "variant"), COPY_CASES)
@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
def test_a_copy_mid_episode_with_contacts_continues_like_the_original(
    name, variant, action_type, how
):
    env = MODULES[name].parallel_env(action_type=action_type, max_cycles=None, **variant)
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


@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
@pytest.mark.parametrize(("name", "variant"), COPY_CASES)
def test_observations_stay_finite_at_the_parameter_limits(name, variant, action_type):
    env = MODULES[name].parallel_env(action_type=action_type, **variant, **LIMITS)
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


def test_memory_growth_figure_covers_every_env_and_stays_flat():
    covered = {name.split()[0] for name in throughput.MEMORY_ENVS}
    assert covered == set(MODULES), f"benchmarks.throughput.MEMORY_ENVS misses {set(MODULES)}"
    growth = throughput.reset_memory_growth(episodes=500, warm_up=300, steps=30)
    assert set(growth) == set(throughput.MEMORY_ENVS)
    # a leak of ~1 KB per episode shows; allocator noise in so short a run stays below 2 KB
    assert all(value is None or value < 2048 for value in growth.values()), growth


COUNT_ARGUMENTS = {
    "herding_v0": "num_herders",
    "hunting_v0": "num_hunters",
    "tracking_v0": "num_trackers",
}


@pytest.mark.parametrize("name", sorted(COUNT_ARGUMENTS))
def test_more_agents_than_can_ever_fit_are_rejected_up_front(name):
    argument = COUNT_ARGUMENTS[name]
    with pytest.raises(ValueError, match=rf"^{argument}=600 is invalid: .* at most \d+ fit"):
        MODULES[name].parallel_env(**{argument: 600})


@pytest.mark.parametrize(
    ("name", "kwargs", "constraint"),
    [
        ("herding_v0", {"start_min_herder_com_distance": 8.0}, "start_min_herder_com_distance"),
        ("hunting_v0", {"start_min_distance": 8.0}, "start_min_distance"),
        ("tracking_v0", {"start_min_distance": 8.0}, "start_min_distance"),
    ],
)
def test_a_start_that_finds_no_room_names_the_constraint(name, kwargs, constraint):
    env = MODULES[name].parallel_env(**kwargs)
    with pytest.raises(RuntimeError, match=rf"found room; .*rejected by: {constraint} .*\(100%"):
        env.reset(seed=0)
