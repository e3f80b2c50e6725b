"""``tracking_v0.torchrl_env`` and ``hunting_v0.torchrl_env``: TorchRL's spec check, one agent
group per role, the root flags of an ended sub-env, a captured prey done in its group while its
sub-env runs on, and the values being the vector env's. Skipped without the ``torchrl`` extra."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="extra 'torchrl' not installed: pip install -e '.[torchrl]'")

import torch
from torchrl.envs.utils import check_env_specs

from herd_marl.envs import hunting_v0, tracking_v0
from herd_marl.wrappers.torchrl_tasks import TaskTorchRLEnv


@pytest.mark.parametrize(
    ("module", "kwargs", "groups"),
    [
        (tracking_v0, {"num_trackers": 2, "num_sheep": 2}, {"tracker": 2}),
        (tracking_v0, {"num_trackers": 2, "num_sheep": 2, "backend": "numba"}, {"tracker": 2}),
        (hunting_v0, {"num_hunters": 2, "num_prey": 3}, {"hunter": 2}),
        (
            hunting_v0,
            {"num_hunters": 2, "num_prey": 2, "learnable_prey": True, "state": True},
            {"hunter": 2, "prey": 2},
        ),
        (
            hunting_v0,
            {"num_hunters": 2, "num_prey": 2, "learnable_prey": True, "backend": "numba"},
            {"hunter": 2, "prey": 2},
        ),
    ],
)
@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
def test_specs_pass_and_every_role_is_a_group(module, kwargs, groups, action_type):
    env = module.torchrl_env(num_envs=3, seed=0, action_type=action_type, **kwargs)
    assert isinstance(env, TaskTorchRLEnv)
    assert {g: len(a) for g, a in env.group_map.items()} == groups
    check_env_specs(env)
    td = env.rollout(12, break_when_any_done=False)
    for group, count in groups.items():
        assert td["next", group, "observation"].shape[:3] == (3, 12, count)
        assert td["next", group, "reward"].shape == (3, 12, count, 1)
    assert ("state" in td.keys()) == kwargs.get("state", False)
    env.close()


def test_values_are_the_vector_envs_and_an_ended_sub_env_sets_the_root_flags():
    env = tracking_v0.torchrl_env(num_envs=2, seed=4, max_cycles=6)
    twin = tracking_v0.vector_env(2, seed=4, max_cycles=6)
    td = env.reset()
    obs, _ = twin.reset()
    np.testing.assert_array_equal(td["tracker", "observation"].numpy(), obs)
    for t in range(8):
        actions = np.full((2, 1), t % 6, dtype=np.int64)
        td["tracker", "action"] = torch.as_tensor(actions)
        out = env.step(td)["next"]
        obs, rewards, _, truncations, infos = twin.step(actions)
        expected = np.where(infos["_final"][:, None, None], infos["final_obs"], obs)
        np.testing.assert_array_equal(out["tracker", "observation"].numpy(), expected)
        np.testing.assert_array_equal(out["tracker", "reward"].numpy()[..., 0], rewards)
        assert out["done"].numpy()[:, 0].tolist() == infos["_final"].tolist()
        assert out["truncated"].numpy()[:, 0].tolist() == truncations.any(axis=1).tolist()
        td = env.reset(out) if out["done"].any() else out  # TorchRL's partial reset
        if out["done"].any():
            np.testing.assert_array_equal(td["tracker", "observation"].numpy(), obs)


def test_a_captured_prey_is_done_in_its_group_while_its_sub_env_runs_on():
    env = hunting_v0.torchrl_env(
        num_envs=1, learnable_prey=True, num_hunters=1, num_prey=2, action_type="continuous"
    )
    td = env.reset()
    # a prey next to the hunter (the wrapper steps whatever start its vector env holds)
    env.vector_env.reset(
        options={
            "herder_positions": np.array([[[0.0, 0.0]]]),
            "sheep_positions": np.array([[[0.35, 0.0], [-2.5, 2.0]]]),
        }
    )
    seen = False
    for _ in range(30):
        td["hunter", "action"] = torch.tensor([[[1.0, 0.0]]])
        td["prey", "action"] = torch.zeros(1, 2, 2)
        out = env.step(td)["next"]
        if out["prey", "done"][0, 0, 0]:
            seen = True
            assert not out["done"][0, 0] and not out["prey", "done"][0, 1, 0]
        td = out
    assert seen
