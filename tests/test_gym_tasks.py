"""The Gymnasium registrations of the follow-up tasks' one-agent configurations:
``herd_marl/SingleTracking-v0`` (one tracker) and ``herd_marl/SingleHunting-v0`` (one hunter,
scripted prey), as single envs (Gymnasium's ``check_env``, the PettingZoo env's values) and as
vector envs on the numba backend (spaces, dtypes, same-step autoreset, seeding)."""

from __future__ import annotations

import functools
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector.utils import batch_space

import herd_marl  # noqa: F401  (registers the envs)
from herd_marl.envs import hunting_v0, tracking_v0
from herd_marl.wrappers.vector import SingleAgentVectorEnv

CASES = {
    "herd_marl/SingleTracking-v0": (tracking_v0, "num_trackers", "tracker_0"),
    "herd_marl/SingleHunting-v0": (hunting_v0, "num_hunters", "hunter_0"),
}


@pytest.mark.parametrize("env_id", sorted(CASES))
@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
def test_check_env_is_clean_and_the_values_are_the_parallel_envs(env_id, action_type):
    module, team, agent = CASES[env_id]
    env = gymnasium.make(env_id, action_type=action_type)
    assert env.spec.max_episode_steps == 400
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    parallel = module.parallel_env(action_type=action_type, **{team: 1})
    o1, _ = env.reset(seed=5)
    o2, _ = parallel.reset(seed=5)
    np.testing.assert_array_equal(o1, o2[agent])
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = env.action_space.sample() if action_type == "continuous" else int(rng.integers(6))
        o1, r1, term, _, _ = env.step(action)
        o2, r2, terms, _, _ = parallel.step({agent: action})
        np.testing.assert_array_equal(o1, o2[agent])
        assert r1 == r2[agent] and term == terms[agent]
        if term:
            break
    with pytest.raises(TypeError, match=f"do not pass {team}"):
        gymnasium.make(env_id, **{team: 2})


@pytest.mark.parametrize("env_id", sorted(CASES))
def test_make_vec_batches_the_one_agent_env_on_numba_with_same_step_autoreset(env_id):
    _, team, _ = CASES[env_id]
    env = gymnasium.make_vec(
        env_id, num_envs=4, vectorization_mode="vector_entry_point", max_cycles=15
    )
    assert isinstance(env, SingleAgentVectorEnv) and env.team == team
    assert env.vector.backend == "numba"
    single = gymnasium.make(env_id)
    assert env.single_observation_space == single.observation_space
    assert env.observation_space == batch_space(single.observation_space, 4)
    assert env.action_space == batch_space(single.action_space, 4)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (4, single.observation_space.shape[0]) and obs.dtype == np.float32
    first = obs.copy()
    again = gymnasium.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    np.testing.assert_array_equal(again.reset(seed=3)[0], first)  # same seed, same starts
    for _ in range(15):
        obs, rewards, terminations, truncations, infos = env.step(np.full(4, 5))  # stop
        assert rewards.dtype == np.float64 and rewards.shape == (4,)
        assert terminations.dtype == truncations.dtype == np.bool_
        assert env.observation_space.contains(obs)
    assert truncations.all() and infos["_final_obs"].all()  # the 15-step limit, all at once
    assert not np.array_equal(infos["final_obs"], obs)  # the last step's, not the new start
    with pytest.raises(ValueError, match=r"expected integers of shape \(4,\)"):
        env.step(np.zeros((4, 1), dtype=np.int64))
    with pytest.raises(ValueError, match="does not render"):
        gymnasium.make_vec(
            env_id, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array"
        )
    env.close()


def test_one_hunter_means_scripted_prey():
    for make in (gymnasium.make, functools.partial(gymnasium.make_vec, num_envs=2)):
        with pytest.raises(TypeError, match=r"\['hunter_0', 'prey_0'.*needs exactly one"):
            make("herd_marl/SingleHunting-v0", learnable_prey=True)
