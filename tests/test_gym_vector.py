"""``gymnasium.make_vec("herd_marl/SingleHerding-v0", vectorization_mode="vector_entry_point")``.

Gymnasium's ``env_checker`` does not cover ``VectorEnv``, so these check its contract by
behaviour: spaces and kwargs as the single-env registration has them, shapes and dtypes of every
output, seeding, and the same-step autoreset (the last observation in ``final_obs``, the new
episode's first one returned).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector.utils import batch_space

import herd_marl  # noqa: F401  (registers the env)
from herd_marl.wrappers.vector import AUTORESET_MODE, SingleAgentVectorEnv, SingleHerdingVectorEnv

ID = "herd_marl/SingleHerding-v0"
D2 = 10
"""Index of d2 (COM-to-goal distance) in the observation."""


def make(num_envs: int = 4, **kwargs: object) -> SingleAgentVectorEnv:
    env = gymnasium.make_vec(
        ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )
    assert isinstance(env, SingleAgentVectorEnv) and env.team == "num_herders"
    return env


def test_make_vec_returns_a_vector_env_on_the_numba_backend():
    env = make(3)
    assert isinstance(env, gymnasium.vector.VectorEnv)
    assert env.num_envs == 3 and env.vector.num_envs == 3
    assert env.vector.backend == "numba" and env.vector.num_herders == 1
    assert env.spec is not None and env.spec.id == ID
    if AUTORESET_MODE is not None:  # Gymnasium >= 1.1
        assert env.metadata["autoreset_mode"] is gymnasium.vector.AutoresetMode.SAME_STEP
    else:
        assert not hasattr(gymnasium.vector, "AutoresetMode")
    env.close()


@pytest.mark.parametrize("action_type", ["abstract", "concrete", "continuous"])
def test_spaces_are_the_single_envs_batched(action_type):
    env = make(5, action_type=action_type, num_sheep=7)
    single = gymnasium.make(ID, action_type=action_type, num_sheep=7)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space == batch_space(single.observation_space, 5)
    assert env.action_space == batch_space(single.action_space, 5)
    assert env.vector.num_sheep == 7


def test_outputs_have_the_batched_shapes_and_dtypes():
    env = make(4, num_sheep=6)
    obs, infos = env.reset(seed=0)
    assert obs.shape == (4, env.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    assert isinstance(infos, dict)
    env.action_space.seed(0)
    obs, rewards, terminations, truncations, infos = env.step(env.action_space.sample())
    assert obs.shape == (4, env.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    assert rewards.shape == (4,) and rewards.dtype == np.float64
    assert terminations.shape == truncations.shape == (4,)
    assert terminations.dtype == truncations.dtype == np.bool_
    for key, dtype in (("d1", np.floating), ("d2", np.floating), ("theta", np.floating)):
        assert infos[key].shape == (4,) and np.issubdtype(infos[key].dtype, dtype)
        assert infos[f"_{key}"].all()
    assert infos["success"].shape == (4,) and infos["success"].dtype == np.bool_
    assert infos["escapes"].shape == (4,)
    assert infos["final_obs"].shape == obs.shape and infos["final_obs"].dtype == np.float32
    assert not infos["_final_obs"].any() and not infos["_final"].any()
    # d2 of the info is the observation's (float32 there)
    assert np.allclose(infos["d2"], obs[:, D2], atol=1e-5)


def test_continuous_actions_take_one_row_per_sub_env():
    env = make(3, action_type="continuous")
    env.reset(seed=1)
    obs, *_ = env.step(np.zeros((3, 2), dtype=np.float32))
    assert obs.shape[0] == 3
    with pytest.raises(ValueError, match=r"expected real numbers of shape \(3, 2\)"):
        env.step(np.zeros((3,), dtype=np.float32))


def test_bad_input_is_refused():
    env = make(3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\) and dtype int64 given; expected"):
        env.step(np.zeros(2, dtype=np.int64))
    # a wrong dtype is named with the shape passed, not the (B, 1) batch handed on inside
    with pytest.raises(
        ValueError,
        match=r"shape \(3,\) and dtype float64 given; expected "
        r"integers of shape \(3,\)",
    ):
        env.step(np.zeros(3))
    with pytest.raises(
        ValueError,
        match=r"reset\(options='mask'\) is invalid: expected None "
        "or a dict",
    ):
        env.reset(options="mask")
    with pytest.raises(ValueError, match="one integer seed"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(TypeError, match="exactly one agent; do not pass num_herders"):
        make(2, num_herders=2)
    with pytest.raises(ValueError, match="does not render"):
        make(2, render_mode="rgb_array")
    # Gymnasium's __del__ closes an env whose constructor refused its arguments
    SingleHerdingVectorEnv.__new__(SingleHerdingVectorEnv).close_extras()


def rollout(env: SingleAgentVectorEnv, seed: int, steps: int) -> list[np.ndarray]:
    """Observations of ``steps`` steps of fixed pseudo-random actions after reset(seed)."""
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(123).integers(0, 6, size=(steps, env.num_envs))
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return out


def test_same_seed_same_run_and_sub_envs_independent_of_the_batch():
    first = rollout(make(3), seed=7, steps=20)
    again = rollout(make(3), seed=7, steps=20)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    other = rollout(make(3), seed=8, steps=20)
    assert not np.array_equal(first[0], other[0])
    # sub-env i of seed s starts the same in any batch size
    wide, _ = make(6).reset(seed=7)
    assert np.array_equal(wide[:3], first[0])
    # the sub-envs of one batch differ from each other
    assert len({row.tobytes() for row in first[0]}) == 3


def test_episode_limit_truncates_and_resets_in_the_same_step():
    env = make(2, max_episode_steps=3)
    obs, _ = env.reset(seed=0)
    stop = np.full(2, 5)  # the stop action never herds the flock in
    for _ in range(2):
        obs, _, terminations, truncations, infos = env.step(stop)
        assert not truncations.any() and not infos["_final_obs"].any()
        assert np.array_equal(infos["final_obs"], obs)  # rows of running envs: the observation
    before = obs
    obs, _, terminations, truncations, infos = env.step(stop)
    assert truncations.all() and not terminations.any()
    assert infos["_final_obs"].all() and infos["_final"].all() and infos["_final_info"].all()
    # stopped herders barely move the flock: the final observation is close to the last one,
    # while the returned one is a new start
    assert np.abs(infos["final_obs"][:, D2] - before[:, D2]).max() < 0.05
    assert not np.allclose(infos["final_obs"], obs)
    assert env.observation_space.contains(obs)
    for _ in range(2):  # the new episodes run their 3 steps again
        _, _, _, truncations, _ = env.step(stop)
        assert not truncations.any()
    _, _, _, truncations, _ = env.step(stop)
    assert truncations.all()


@pytest.mark.parametrize(("max_cycles", "limit"), [(2, 2), (9, 5)])
def test_limit_is_the_smaller_of_max_cycles_and_max_episode_steps(max_cycles, limit):
    env = make(2, max_cycles=max_cycles, max_episode_steps=5)
    env.reset(seed=0)
    for step in range(1, limit + 1):
        _, _, _, truncations, _ = env.step(np.full(2, 5))
        assert truncations.all() == (step == limit)


def test_registration_limit_is_400_steps():
    env = make(2)
    assert env.vector.max_cycles == 400


def test_success_terminates_reports_and_restarts():
    env = make(3, num_sheep=5)
    env.reset(seed=0)
    goal = np.array([0.0, -2.8])
    flock = goal + 0.05 * np.eye(5, 2)
    sheep = np.repeat(flock[None], 3, axis=0)
    sheep[1:] = env.vector.sheep_positions[1:]  # only sub-env 0 starts on the goal
    env.reset(seed=0, options={"sheep_positions": sheep})
    _, rewards, terminations, truncations, infos = env.step(np.full(3, 5))
    assert terminations.tolist() == [True, False, False] and not truncations.any()
    assert infos["_final_obs"].tolist() == [True, False, False]
    assert infos["success"].tolist() == [True, False, False]
    assert infos["final_info"]["success"][0]
    assert rewards[0] > 9.0  # the success bonus
    assert infos["final_obs"][0, D2] < 0.25  # the episode's last observation: COM on the goal
    obs_after = env.step(np.full(3, 5))[0]
    assert obs_after[0, D2] > 0.5  # sub-env 0 runs a new episode from a constrained start


def test_sync_vectorisation_of_the_single_env_still_works():
    env = gymnasium.make_vec(ID, num_envs=2, vectorization_mode="sync")
    assert isinstance(env, gymnasium.vector.SyncVectorEnv)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2, env.single_observation_space.shape[0])
