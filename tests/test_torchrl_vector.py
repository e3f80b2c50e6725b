"""``herding_v0.torchrl_env``: TorchRL's spec check, the multi-agent key layout, partial resets
on top of the vector env's same-step autoreset, and training with the docs' TorchRL snippet and
``examples/torchrl_ippo.py`` on it. Skipped without the ``torchrl`` extra."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="extra 'torchrl' not installed: pip install -e '.[torchrl]'")

import torch
from _examples import load_example
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

from herd_marl.envs import herding_v0
from herd_marl.wrappers.torchrl_vector import GROUP, INFO_KEYS, HerdingTorchRLEnv

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "site" / "tutorials" / "use_with_your_learner.md"
D2 = 10
"""Index of d2 (COM-to-goal distance) in the observation."""


@pytest.mark.parametrize(
    ("action_type", "num_herders"), [("continuous", 3), ("abstract", 1), ("concrete", 2)]
)
def test_check_env_specs_passes(action_type, num_herders):
    env = herding_v0.torchrl_env(
        num_envs=4, num_herders=num_herders, num_sheep=5, action_type=action_type, seed=0
    )
    assert isinstance(env, HerdingTorchRLEnv)
    check_env_specs(env)
    env.close()
    assert env.is_closed


def test_keys_and_shapes_follow_torchrl_multi_agent_layout():
    b, m = 5, 3
    env = herding_v0.torchrl_env(num_envs=b, num_herders=m, num_sheep=6, action_type="continuous")
    assert env.batch_size == torch.Size([b])
    assert env.group_map == {GROUP: ["herder_0", "herder_1", "herder_2"]}
    d = env.vector_env.obs_size
    td = env.rollout(3, break_when_any_done=False)
    assert td.batch_size == torch.Size([b, 3])
    assert td[GROUP, "observation"].shape == (b, 3, m, d)
    assert td[GROUP, "action"].shape == (b, 3, m, 2)
    assert td["next", GROUP, "reward"].shape == (b, 3, m, 1)
    for key in ("done", "terminated", "truncated"):
        assert td["next", GROUP, key].shape == (b, 3, m, 1)
        assert td["next", key].shape == (b, 3, 1)
        assert td["next", key].dtype == torch.bool
    for key in INFO_KEYS:
        assert td["next", GROUP, "info", key].shape == (b, 3, m)
    # one team reward, the same for every herder
    rewards = td["next", GROUP, "reward"]
    assert torch.equal(rewards, rewards[..., :1, :].expand_as(rewards))
    # the spec says what the data are
    assert env.full_action_spec_unbatched[GROUP, "action"].shape == (m, 2)
    assert env.observation_spec[GROUP, "observation"].shape == (b, m, d)
    high = torch.as_tensor(env.vector_env.single_observation_space.high)
    assert torch.equal(env.observation_spec[GROUP, "observation"].space.high[0, 0], high)
    # discrete actions are the action index (categorical, as PettingZooWrapper's default)
    discrete = herding_v0.torchrl_env(num_envs=2, num_herders=2, action_type="abstract")
    spec = discrete.full_action_spec_unbatched[GROUP, "action"]
    assert spec.shape == (2,) and spec.dtype == torch.int64 and spec.space.n == 6


def test_episode_end_returns_the_last_observation_and_reset_the_next_start():
    """At a done step "next" holds the episode's last observation; the following step starts
    from the new episode, whose first observation the vector env made in the same step, so
    TorchRL's reset of the ended sub-envs calls no second reset of the vector env."""
    env = herding_v0.torchrl_env(num_envs=3, num_herders=2, num_sheep=5, max_cycles=4, seed=3)
    calls: list[Any] = []
    vector_reset = env.vector_env.reset

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs.get("options"))
        return vector_reset(*args, **kwargs)

    env.vector_env.reset = spy  # type: ignore[method-assign]
    stop = TensorDict({GROUP: {"action": torch.full((3, 2), 5)}}, batch_size=[3])
    td = env.reset()
    assert len(calls) == 1
    starts = [td[GROUP, "observation"].clone()]
    for t in range(1, 9):
        td = env.step(td.update(stop))
        done = td["next", "done"].squeeze(-1)
        assert done.all() == (t % 4 == 0) and (done.any() == done.all())
        last = td["next", GROUP, "observation"].clone()
        td = step_mdp(td)
        if done.all():
            td = env.reset(td.update({"_reset": done[:, None]}))
            new = td[GROUP, "observation"]
            assert not torch.allclose(new, last)  # a new start, not the last observation
            assert (new[..., D2] > 0.5).all()  # constrained starts: the COM is >= 1 m away
            starts.append(new.clone())
    assert len(calls) == 1  # the vector env's autoreset served both resets
    assert not torch.equal(starts[0], starts[1]) and not torch.equal(starts[1], starts[2])


def test_state_key_is_the_global_state_and_the_last_one_at_an_episode_end():
    b, m, cycles = 3, 2, 4
    kwargs = {"num_herders": m, "num_sheep": 5, "action_type": "continuous", "seed": 7}
    env = herding_v0.torchrl_env(num_envs=b, state=True, max_cycles=cycles, **kwargs)
    check_env_specs(env)
    # a twin whose episodes run longer: after `cycles` steps it still holds the ended states
    twin = herding_v0.vector_env(b, max_cycles=cycles + 5, **kwargs)
    twin.reset(seed=3)
    env.set_seed(3)
    td = env.reset()
    assert torch.equal(td["state"], torch.as_tensor(twin.state()))
    assert td["state"].shape == (b, twin.task.state_space().shape[0])
    for t in range(cycles):
        action = torch.full((b, m, 2), 0.3 * (t % 2) - 0.1)
        td["herder", "action"] = action
        td = env.step(td)
        twin.step(action.numpy())
        assert torch.equal(td["next", "state"], torch.as_tensor(twin.state()))
        td = step_mdp(td)
    assert bool(td["done"].all())  # truncated at max_cycles, every sub-env
    # the next reset hands out the fresh starts the vector env drew: their state now
    td = env.reset(td.set("_reset", td["done"].clone()))
    assert torch.equal(td["state"], torch.as_tensor(env.vector_env.state()))
    assert not torch.equal(td["state"], torch.as_tensor(twin.state()))
    plain = herding_v0.torchrl_env(num_envs=b, **kwargs)
    assert "state" not in plain.reset().keys() and not plain.vector_env.record_final_state
    env.close()
    plain.close()


def test_partial_reset_of_a_running_sub_env_resets_only_it():
    env = herding_v0.torchrl_env(num_envs=3, num_herders=1, num_sheep=5, max_cycles=6, seed=1)
    td = env.reset()
    stop = {GROUP: {"action": torch.full((3, 1), 5)}}
    for _ in range(2):
        td = step_mdp(env.step(td.update(stop)))
    before = td[GROUP, "observation"].clone()
    mask = torch.tensor([[False], [True], [False]])
    td = env.reset(td.update({"_reset": mask}))
    after = td[GROUP, "observation"]
    assert torch.equal(after[[0, 2]], before[[0, 2]])
    assert not torch.allclose(after[1], before[1])
    # sub-env 1 restarted: it is truncated 2 steps after the others
    ends = []
    for _ in range(8):
        td = env.step(td.update(stop))
        ends.append(td["next", "truncated"].squeeze(-1).tolist())
        td = step_mdp(td)
        if td["done"].any():
            td = env.reset(td.update({"_reset": td["done"].clone()}))
    assert ends[3] == [True, False, True]  # step 6 of sub-envs 0 and 2
    assert ends[5] == [False, True, False]  # step 6 of sub-env 1


def test_set_seed_makes_runs_reproducible():
    def first_obs(seed: int) -> torch.Tensor:
        env = herding_v0.torchrl_env(num_envs=3, num_sheep=5)
        env.set_seed(seed)
        return env.reset()[GROUP, "observation"]

    assert torch.equal(first_obs(11), first_obs(11))
    assert not torch.equal(first_obs(11), first_obs(12))


def test_bad_actions_are_refused():
    env = herding_v0.torchrl_env(num_envs=2, num_herders=2, action_type="abstract")
    td = env.reset()
    td[GROUP, "action"] = torch.full((2, 2), 6)  # Discrete(6): 6 is out of range
    with pytest.raises(ValueError):
        env.step(td)


# ----------------------------------------------------------------------------- training
_CONSTRUCTOR = re.compile(
    r"^base = herding_v0\.parallel_env\((?P<kwargs>[^\n]*)\)\n"
    r"env = PettingZooWrapper\([^\n]*\)\n",
    re.M,
)


def snippet_on_the_vector_env(num_envs: int, max_cycles: int) -> str:
    """The docs' TorchRL snippet with its two constructor lines replaced by ``torchrl_env``."""
    text = DOC.read_text()
    section = text.split("## TorchRL", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"^```python\n(.*?)^```$", section, re.M | re.S)
    assert code is not None, "the TorchRL section of the docs has no Python snippet"
    match = _CONSTRUCTOR.search(code[1])
    assert match is not None, "the snippet's constructor lines changed: update this test"
    constructor = (
        f"env = herding_v0.torchrl_env(num_envs={num_envs}, max_cycles={max_cycles}, "
        f"{match['kwargs']})\n"
    )
    return code[1][: match.start()] + constructor + code[1][match.end() :]


@pytest.mark.slow
def test_docs_torchrl_snippet_trains_on_the_vector_env():
    code = snippet_on_the_vector_env(num_envs=4, max_cycles=50)
    namespace: dict[str, Any] = {"__name__": "__snippet__"}
    torch.manual_seed(0)
    exec(compile(code, f"{DOC.name}:TorchRL (vector env)", "exec"), namespace)
    assert isinstance(namespace["env"].base_env, HerdingTorchRLEnv)
    batch = namespace["batch"]
    assert batch["next", GROUP, "reward"].shape == (4, 100, 3, 1)  # 400 frames of 4 envs
    assert batch["next", "done"].sum() >= 4  # every sub-env ended an episode (50 steps)
    assert math.isfinite(namespace["episode_return"]) and math.isfinite(namespace["loss"])


@pytest.mark.slow
def test_torchrl_example_trains_on_the_vector_env():
    example = load_example("torchrl_ippo")
    summaries = example.train(
        iterations=3,
        frames_per_batch=400,
        minibatch_size=200,
        num_epochs=1,
        num_herders=2,
        num_sheep=5,
        max_cycles=50,
        num_envs=8,
    )
    assert [s.env_steps for s in summaries] == [400, 800, 1200]
    assert all(s.episodes >= 8 for s in summaries)  # 50 steps of 8 envs: each ends one
    for s in summaries:
        for value in (s.team_return, s.loss_objective, s.loss_critic, s.success_rate):
            assert math.isfinite(value)
    with pytest.raises(ValueError, match="multiple of num_envs"):
        example.train(iterations=1, frames_per_batch=100, num_envs=8)


def test_torchrl_example_vector_env_has_the_pettingzoo_keys():
    example = load_example("torchrl_ippo")
    vector = example.make_env(num_herders=2, num_sheep=5, num_envs=3)
    single = example.make_env(num_herders=2, num_sheep=5)
    assert set(vector.observation_spec.keys(True, True)) == set(
        single.observation_spec.keys(True, True)
    )
    assert set(vector.full_done_spec.keys(True, True)) == set(
        single.full_done_spec.keys(True, True)
    )
    assert vector.observation_spec[GROUP, "observation"].shape[1:] == (
        single.observation_spec[GROUP, "observation"].shape
    )
    assert np.isclose(float(vector.transform[0].scale[0]), float(single.transform[0].scale[0]))
