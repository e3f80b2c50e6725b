"""The Gymnasium registration of the single-herder env."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import herd_marl  # noqa: F401  (registers the env)


@pytest.mark.parametrize("action_type", ["abstract", "concrete", "continuous"])
def test_check_env_is_clean(action_type):
    env = gymnasium.make("herd_marl/SingleHerding-v0", action_type=action_type)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_time_limit_lives_in_the_registration():
    env = gymnasium.make("herd_marl/SingleHerding-v0")
    assert env.spec.max_episode_steps == 400
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(5)  # stop: never succeeds
        steps += 1
        if terminated or truncated:
            break
    assert steps == 400 and truncated and not terminated and not info["success"]


def test_matches_the_parallel_env():
    from herd_marl.envs import herding_v0

    single = gymnasium.make("herd_marl/SingleHerding-v0")
    parallel = herding_v0.parallel_env()
    o1, _ = single.reset(seed=3)
    o2, _ = parallel.reset(seed=3)
    assert np.array_equal(o1, o2["herder_0"])
    for a in [0, 3, 1, 4, 2]:
        o1, r1, *_ = single.step(a)
        o2, r2, *_ = parallel.step({"herder_0": a})
        assert np.array_equal(o1, o2["herder_0"]) and r1 == r2["herder_0"]
