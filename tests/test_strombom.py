"""Strömbom et al.'s collect-and-drive herders (policies.strombom): its two modes pinned on
hand-made flocks, the stop rule, the multi-herder assignment, and that it herds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from herd_marl.config import FlockParams
from herd_marl.envs import herding_v0
from policies.heuristic import Strombom
from policies.strombom import repulsion_distance

GOAL = np.array([0.0, -2.8])
R_A = 0.4


def test_r_a_is_where_eq2_attraction_and_repulsion_cancel():
    p = FlockParams()
    d = repulsion_distance(p)
    assert d == pytest.approx(0.4236, abs=1e-4)
    assert p.k1 / (d + p.shift) ** 2 == pytest.approx(p.k2 / d**2, rel=1e-12)
    with pytest.raises(ValueError, match=r"k1=0.5 <= k2=0.8"):
        repulsion_distance(FlockParams(k1=0.5))


def _flock(centre, n=5, spread=0.2):
    angles = 2 * math.pi * np.arange(n) / n
    return np.asarray(centre) + spread * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def test_a_cohesive_flock_is_driven_from_the_point_behind_it():
    sheep = _flock([1.0, 1.0])
    herders = np.array([[-2.5, 2.5]])  # far from every sheep: no stop
    modes, targets = Strombom().plan(herders, sheep, GOAL, R_A)
    centre = sheep.mean(axis=0)
    behind = (centre - GOAL) / np.hypot(*(centre - GOAL))
    assert modes == ["drive"]
    assert np.allclose(targets[0], centre + R_A * math.sqrt(5) * behind)
    action = Strombom().actions_for(herders, sheep, GOAL, R_A)[0]
    heading = (targets[0] - herders[0]) / np.hypot(*(targets[0] - herders[0]))
    assert np.allclose(action, heading)  # far away: full speed toward the driving point


def test_a_split_flock_has_its_furthest_sheep_collected_from_behind():
    sheep = np.vstack([_flock([1.0, 1.0], n=4), [[-1.5, 1.0]]])  # a stray 2.5 m away
    herders = np.array([[-3.0, -1.0]])
    centre = sheep.mean(axis=0)
    assert np.max(np.hypot(*(sheep - centre).T)) > R_A * 5 ** (2 / 3)  # beyond f_N
    modes, targets = Strombom().plan(herders, sheep, GOAL, R_A)
    stray = sheep[4]
    away = (stray - centre) / np.hypot(*(stray - centre))
    assert modes == ["collect"]
    assert np.allclose(targets[0], stray + R_A * away)


def test_the_herder_stands_still_within_3_r_a_of_a_sheep():
    sheep = _flock([1.0, 1.0])
    herders = np.array([[1.0, 2.0]])  # 0.8 m from the flock's top sheep
    modes, _ = Strombom().plan(herders, sheep, GOAL, R_A)
    assert modes == ["stop"]
    assert np.array_equal(Strombom().actions_for(herders, sheep, GOAL, R_A), np.zeros((1, 2)))
    assert Strombom(stop_factor=1.0).plan(herders, sheep, GOAL, R_A)[0] == ["drive"]


def test_strays_take_their_nearest_free_herder_and_the_rest_drive():
    sheep = np.vstack([_flock([0.0, 1.0], n=6), [[2.8, 1.0]], [[-2.2, 1.0]]])
    herders = np.array([[-3.0, 0.0], [0.0, 3.2], [3.0, 2.5]])
    modes, targets = Strombom().plan(herders, sheep, GOAL, R_A)
    centre = sheep.mean(axis=0)
    # the furthest stray (x = 2.8) takes herder 2, the nearer one (x = -2.2) herder 0
    assert modes == ["collect", "drive", "collect"]
    assert np.allclose(
        targets[2], sheep[6] + R_A * (sheep[6] - centre) / np.hypot(*(sheep[6] - centre))
    )
    assert np.allclose(
        targets[0], sheep[7] + R_A * (sheep[7] - centre) / np.hypot(*(sheep[7] - centre))
    )


def test_targets_stay_inside_the_arena():
    sheep = _flock([0.0, 2.9], n=30, spread=0.3)
    _, targets = Strombom().plan(np.array([[0.0, -3.0]]), sheep, GOAL, R_A, arena_radius=3.35)
    assert np.hypot(*targets[0]) <= 3.35 + 1e-12


def test_it_herds_small_flocks_to_the_goal():
    policy = Strombom()
    for num_herders, num_sheep in ((1, 5), (3, 10)):
        env = herding_v0.parallel_env(
            num_herders=num_herders, num_sheep=num_sheep, action_type="continuous"
        )
        wins = 0
        for seed in range(5):
            env.reset(seed=seed)
            while env.agents:
                actions = policy(env)
                assert set(actions) == set(env.agents)
                assert all(env.action_space(a).contains(v) for a, v in actions.items())
                *_, infos = env.step(actions)
            wins += infos["herder_0"]["success"]
        assert wins == 5
