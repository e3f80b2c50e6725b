"""The learners on the real herding_v0 env: the adapter, episodes, and the AA learning test."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from herd_marl.envs import herding_v0
from policies import (
    GridRepresentation,
    IndependentLearners,
    QLearner,
    TreeRepresentation,
    features_by_agent,
    info_features,
    observation_features,
    run_episode,
)


def test_features_from_infos_and_observations_agree() -> None:
    env = herding_v0.parallel_env(num_herders=2, num_sheep=5)
    obs, infos = env.reset(seed=3)
    feats = features_by_agent(infos)
    assert set(feats) == {"herder_0", "herder_1"}
    for agent in env.agents:
        f = info_features(infos[agent])
        assert feats[agent] == f
        assert all(type(v) is float for v in f)
        assert 0.0 <= f[0] and 0.0 <= f[1] and -math.pi <= f[2] < math.pi
        np.testing.assert_allclose(observation_features(obs[agent]), f, rtol=1e-6, atol=1e-6)


def test_the_few_line_training_loop_runs() -> None:
    env = herding_v0.parallel_env(num_sheep=5, action_type="abstract")
    learner = QLearner(GridRepresentation(), env.action_space("herder_0").n, seed=0)
    _, infos = env.reset(seed=0)
    f = info_features(infos["herder_0"])
    steps = 0
    while env.agents:
        a = learner.act(f)
        _, rewards, terms, _, infos = env.step({"herder_0": a})
        f2 = info_features(infos["herder_0"])
        learner.update(f, a, rewards["herder_0"], f2, terms["herder_0"])
        f = f2
        steps += 1
    assert learner.updates == steps
    assert 1 <= steps <= 400
    assert learner.visited >= 1


def test_run_episode_with_grid_tree_and_concrete_actions() -> None:
    for action_type, rep in (
        ("abstract", TreeRepresentation(seed=0, n_s=200)),
        ("concrete", GridRepresentation()),
    ):
        env = herding_v0.parallel_env(num_sheep=5, action_type=action_type, max_cycles=100)
        learner = QLearner(rep, env.action_space("herder_0").n, seed=1)
        results = [run_episode(env, learner, seed=s) for s in range(3)]
        assert all(1 <= r.steps <= 100 for r in results)
        assert learner.updates == sum(r.steps for r in results)
        assert learner.episodes == 3
        for r in results:
            assert r.success == (r.steps < 100)
            assert r.escapes == 0
    greedy = run_episode(env, learner, seed=9, learn=False, greedy=True)
    assert learner.episodes == 3 and greedy.td_errors == {"herder_0": 0.0}


def test_independent_learners_on_two_herders() -> None:
    env = herding_v0.parallel_env(num_herders=2, num_sheep=5, max_cycles=50)
    team = IndependentLearners.for_env(env, lambda s: TreeRepresentation(seed=s), seed=0)
    result = run_episode(env, team, seed=0)
    assert set(result.returns) == {"herder_0", "herder_1"}
    # shared team reward
    assert result.returns["herder_0"] == result.returns["herder_1"]
    assert team["herder_0"].updates == team["herder_1"].updates == result.steps
    with pytest.raises(ValueError, match="single QLearner but the env has 2 agents"):
        run_episode(env, team["herder_0"], seed=0)


def test_seeded_training_is_reproducible() -> None:
    def train(seed: int) -> tuple[list[int], np.ndarray]:
        env = herding_v0.parallel_env(num_sheep=5, max_cycles=100)
        learner = QLearner(GridRepresentation(), 6, seed=seed)
        steps = [run_episode(env, learner, seed=s).steps for s in range(4)]
        return steps, learner.table.to_array()

    s1, q1 = train(5)
    s2, q2 = train(5)
    assert s1 == s2
    np.testing.assert_array_equal(q1, q2)


@pytest.mark.slow
def test_abstract_actions_learn_to_herd_five_sheep() -> None:
    """AA (grid + abstract actions): >= 0.6 success over the last 200 of 2,000 seeded trials.

    The prototype behind the defaults (docs/design.md, "Decided defaults") reached about 0.9
    over a 500-trial window by 2,000 trials; a random AA policy succeeds about 20% of the time,
    so 0.6 shows learning with margin for seed noise.
    """
    env = herding_v0.parallel_env(num_sheep=5, action_type="abstract", start="constrained")
    learner = QLearner(GridRepresentation(), 6, alpha=0.1, gamma=0.99, epsilon=0.1, seed=0)
    start = time.perf_counter()
    successes = [run_episode(env, learner, seed=trial).success for trial in range(2000)]
    elapsed = time.perf_counter() - start
    first, last = np.mean(successes[:200]), np.mean(successes[-200:])
    print(f"AA success: first 200 {first:.3f}, last 200 {last:.3f}; {elapsed:.1f} s")
    assert last >= 0.6
    assert last > first
