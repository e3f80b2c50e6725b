"""The scripted drive-from-behind herder solves the task: the task is solvable."""

import numpy as np
import pytest

from herd_marl.envs import herding_v0
from policies.heuristic import DriveFromBehind


def _success_rate(num_herders: int, num_sheep: int, episodes: int, start: str) -> float:
    env = herding_v0.parallel_env(
        num_herders=num_herders, num_sheep=num_sheep, action_type="continuous", start=start
    )
    policy = DriveFromBehind()
    wins = 0
    for seed in range(episodes):
        env.reset(seed=seed)
        infos = {}
        while env.agents:
            *_, infos = env.step(policy(env))
        wins += infos["herder_0"]["success"]
    return wins / episodes


def test_heuristic_succeeds_on_90_percent_of_100_constrained_starts():
    assert _success_rate(1, 5, 100, "constrained") >= 0.9


@pytest.mark.parametrize("num_herders", [2, 3])
def test_heuristic_works_with_several_herders(num_herders):
    assert _success_rate(num_herders, 10, 10, "unconstrained") >= 0.8


def test_actions_are_inside_the_box():
    policy = DriveFromBehind()
    rng = np.random.default_rng(0)
    for _ in range(100):
        actions = policy.actions_for(
            rng.uniform(-3, 3, (3, 2)), rng.uniform(-2, 2, (6, 2)), np.array([0.0, -2.8])
        )
        assert actions.shape == (3, 2) and np.all(np.abs(actions) <= 1.0)
