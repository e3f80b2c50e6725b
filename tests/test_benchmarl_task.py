"""herd_marl.wrappers.benchmarl_task: BenchMARL's view of the vector env (specs, state, reward
scale, refused configs), a BenchMARL IPPO and MAPPO run on it with marl-eval output, and the
scaling benchmark's deep rows (trained, evaluated on the PettingZoo env, resumed per seed).
Skipped without the ``benchmarl`` extra."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip(
    "benchmarl", reason="extra 'benchmarl' not installed: pip install -e '.[benchmarl]'"
)

import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

import benchmarks.deep_learners as deep
from benchmarks.scaling import evaluate_cell
from herd_marl.envs import herding_v0
from herd_marl.wrappers.benchmarl_task import HerdMarlTask, herding_task


def _env(task, num_envs=3, continuous=True, seed=0):
    return task.get_env_fun(num_envs, continuous, seed, "cpu")()


def test_the_task_names_the_vector_envs_specs():
    task = herding_task(num_herders=2, num_sheep=5, max_cycles=50)
    assert HerdMarlTask.HERDING.get_task(config={"num_sheep": 5}).config == {"num_sheep": 5}
    env = _env(task)
    check_env_specs(env)
    assert task.group_map(env) == {"herder": ["herder_0", "herder_1"]}
    assert task.max_steps(env) == 50
    obs = task.observation_spec(env)
    assert list(obs.keys(True, True)) == [("herder", "observation")]
    assert obs["herder", "observation"].shape == (2, env.vector_env.obs_size)
    assert ("herder", "info", "success") in task.info_spec(env).keys(True, True)
    assert task.state_spec(env) is None
    assert task.action_spec(env)["herder", "action"].shape == (2, 2)
    discrete = _env(task, continuous=False)
    assert discrete.vector_env.action_type == "abstract"
    assert task.action_spec(discrete)["herder", "action"].space.n == 6
    with_state = herding_task(num_herders=2, num_sheep=5, state=True)
    env = _env(with_state)
    (key,) = with_state.state_spec(env).keys()
    assert key == "state"
    assert with_state.state_spec(env)["state"].shape == env.vector_env.task.state_space().shape
    assert "state" not in with_state.observation_spec(env).keys()


def test_the_reward_scale_scales_what_the_learner_sees():
    task = herding_task(num_herders=1, num_sheep=5, reward_scale=0.1)
    plain, scaled = _env(task, seed=4), _env(task, seed=4)
    scaled = TransformedEnv(scaled, task.get_env_transforms(scaled)[0])
    assert task.get_env_transforms(plain)[0].scale == pytest.approx(0.1)
    assert herding_task(num_sheep=5).get_env_transforms(plain) == []

    def push(td):
        return td.set(("herder", "action"), torch.full((3, 1, 2), 0.5))

    a = plain.rollout(5, policy=push, break_when_any_done=False)
    b = scaled.rollout(5, policy=push, break_when_any_done=False)
    reward = a["next", "herder", "reward"]
    assert reward.abs().sum() > 0
    assert torch.allclose(b["next", "herder", "reward"], 0.1 * reward)


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"num_envs": 4}, "set by BenchMARL"),
        ({"seed": 1, "action_type": "abstract"}, "set by BenchMARL"),
        ({"reward_scale": 0}, "reward_scale=0 is not valid"),
        ({"reward_scale": "big"}, "reward_scale='big' is not valid"),
    ],
)
def test_bad_configs_are_refused(config, message):
    with pytest.raises(ValueError, match=message):
        herding_task(**config)


@pytest.fixture
def small_batches(monkeypatch):
    """BenchMARL runs of one batch of 4 sub-envs x 16 steps (the benchmark's defaults are
    64 x 64)."""
    small = deep.BENCHMARL | {
        "on_policy_n_envs_per_worker": 4,
        "on_policy_collected_frames_per_batch": 64,
        "on_policy_n_minibatch_iters": 1,
        "on_policy_minibatch_size": 32,
        "evaluation_episodes": 2,
    }
    monkeypatch.setattr(deep, "BENCHMARL", small)
    return small


@pytest.mark.parametrize("policy", ["ippo-benchmarl", "mappo-benchmarl"])
def test_benchmarl_trains_and_acts_on_the_pettingzoo_env(policy, small_batches, tmp_path):
    act, info = deep.train_deep(policy, 2, 5, 0, 2 * 64 + 10, 30, tmp_path / "benchmarl")
    assert info["env_steps"] == 2 * 64 and info["train_seconds"] > 0
    folder = tmp_path / info["benchmarl_folder"]
    (marl_eval,) = folder.glob("*.json")
    results = json.loads(marl_eval.read_text())
    (env_name,) = results
    assert env_name == "herd_marl"
    (task_results,) = results[env_name].values()
    (algorithm,) = task_results
    assert algorithm == policy.split("-")[0]
    env = herding_v0.parallel_env(num_herders=2, num_sheep=5, action_type="continuous")
    observations, infos = env.reset(seed=3)
    first = act(env, observations, infos)
    again = act(env, observations, infos)
    assert sorted(first) == ["herder_0", "herder_1"]
    for agent, action in first.items():
        assert action.shape == (2,) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0) and np.array_equal(action, again[agent])
    env.close()


def test_a_deep_row_pools_its_seeds_and_resumes_from_finished_ones(
    small_batches, tmp_path, monkeypatch
):
    learn = {"seeds": [0, 1], "deep_steps": 64}
    row = evaluate_cell("mappo-benchmarl", 1, 5, 3, 30_000, 40, learn, tmp_path)
    assert row["episodes"] == 6 and row["seeds"] == [0, 1] and len(row["seed_success_rates"]) == 2
    assert row["training_env_steps"] == 2 * 64 and len(row["train_seconds"]) == 2
    saved = sorted(p.name for p in (tmp_path / "deep").glob("*.json"))
    assert saved == ["mappo-benchmarl_M1_N5_seed0.json", "mappo-benchmarl_M1_N5_seed1.json"]

    def refuse(*args, **kwargs):
        raise AssertionError("a finished seed was trained again")

    monkeypatch.setattr("benchmarks.scaling.train_deep", refuse)
    assert evaluate_cell("mappo-benchmarl", 1, 5, 3, 30_000, 40, learn, tmp_path) == row
    # other hyperparameters: the saved seed no longer counts, so it trains (here: refused)
    monkeypatch.setattr(deep, "BENCHMARL", small_batches | {"lr": 3e-4})
    with pytest.raises(AssertionError, match="trained again"):
        evaluate_cell("mappo-benchmarl", 1, 5, 3, 30_000, 40, learn, tmp_path)
