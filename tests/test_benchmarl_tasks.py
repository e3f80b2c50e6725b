"""The follow-up tasks as BenchMARL tasks (``tracking_task``, ``hunting_task``): their specs by
agent group, the state, the reward scale on every group, and a BenchMARL IPPO run with two
groups (hunters and learnable prey). Skipped without the ``benchmarl`` extra."""

from __future__ import annotations

import pytest

pytest.importorskip(
    "benchmarl", reason="extra 'benchmarl' not installed: pip install -e '.[benchmarl]'"
)

import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from herd_marl.wrappers.benchmarl_task import HerdMarlTask, hunting_task, tracking_task


def _env(task, num_envs=2, continuous=True, seed=0):
    return task.get_env_fun(num_envs, continuous, seed, "cpu")()


@pytest.mark.parametrize(
    ("task", "groups"),
    [
        (tracking_task(num_trackers=2, max_cycles=40), {"tracker": 2}),
        (hunting_task(num_hunters=2, num_prey=3), {"hunter": 2}),
        (hunting_task(num_hunters=2, num_prey=2, learnable_prey=True), {"hunter": 2, "prey": 2}),
    ],
)
@pytest.mark.parametrize("continuous", [True, False])
def test_every_group_has_its_specs(task, groups, continuous):
    env = _env(task, continuous=continuous)
    check_env_specs(env)
    assert {g: len(a) for g, a in task.group_map(env).items()} == groups
    obs = task.observation_spec(env)
    assert sorted(obs.keys(True, True)) == sorted((g, "observation") for g in groups)
    assert task.info_spec(env) is None  # these envs report no per-agent infos
    assert task.state_spec(env) is None
    actions = task.action_spec(env)
    for group, count in groups.items():
        shape = actions[group, "action"].shape
        assert shape == ((count, 2) if continuous else (count,))
    assert task.max_steps(env) == task.config.get("max_cycles", 400)


def test_the_state_and_the_reward_scale_cover_every_group():
    task = hunting_task(num_hunters=1, num_prey=2, learnable_prey=True, state=True,
                        reward_scale=0.5)  # fmt: skip
    env = _env(task, num_envs=1)
    assert task.state_spec(env)["state"].shape == env.vector_env.state_space.shape
    (transform,) = task.get_env_transforms(env)
    assert sorted(transform.in_keys) == [("hunter", "reward"), ("prey", "reward")]
    scaled = TransformedEnv(_env(task, num_envs=1, seed=3), transform)
    plain = _env(task, num_envs=1, seed=3)

    def chase(td):
        td.set(("hunter", "action"), torch.full((1, 1, 2), 0.8))
        return td.set(("prey", "action"), torch.zeros(1, 2, 2))

    a = plain.rollout(60, policy=chase, break_when_any_done=False)
    b = scaled.rollout(60, policy=chase, break_when_any_done=False)
    for group in ("hunter", "prey"):
        assert torch.allclose(b["next", group, "reward"], 0.5 * a["next", group, "reward"])
    assert HerdMarlTask.TRACKING.get_task(config={}).name == "TRACKING"


def test_benchmarl_trains_hunters_and_prey_as_two_groups(tmp_path):
    from benchmarl.algorithms import IppoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    config = ExperimentConfig.get_from_yaml()
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.on_policy_collected_frames_per_batch = 64
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 32
    config.max_n_frames = 128
    config.evaluation = False
    config.loggers = []
    config.checkpoint_interval = 0
    config.save_folder = str(tmp_path)
    config.render = False
    experiment = Experiment(
        task=hunting_task(num_hunters=1, num_prey=2, learnable_prey=True, max_cycles=32),
        algorithm_config=IppoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    assert sorted(experiment.group_map) == ["hunter", "prey"]
    experiment.run()
    assert experiment.total_frames == 128
