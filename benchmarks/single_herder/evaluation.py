"""Greedy evaluation of a learned policy: success rate with a 95% CI, time to goal, cases."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.stats import wilson
from herd_marl.env import HerdMarlEnv
from policies import QLearner, info_features

from .cases import CASES, case_options

__all__ = ["case_trajectories", "evaluate_starts"]


def _greedy_episode(
    env: HerdMarlEnv, learner: QLearner, seed: int | None, options: dict[str, Any]
) -> tuple[bool, int, dict[str, list[Any]]]:
    _, infos = env.reset(seed=seed, options=options)
    world = env.world
    path: dict[str, list[Any]] = {"herder": [], "com": [], "features": [], "state": []}
    success = False
    steps = 0
    while True:
        feats = info_features(infos["herder_0"])
        path["herder"].append(world.herder_positions[0].tolist())
        path["com"].append(world.sheep_positions.mean(axis=0).tolist())
        path["features"].append(list(feats))
        path["state"].append(learner.representation.index(feats))
        if not env.agents:
            break
        _, _, _, _, infos = env.step({"herder_0": learner.act(feats, greedy=True)})
        steps += 1
        success = bool(infos["herder_0"]["success"])
    return success, steps, path


def evaluate_starts(
    env: HerdMarlEnv,
    learner: QLearner,
    start: str,
    seeds: list[int],
    on_episode: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Greedy success rate (with a 95% Wilson CI) and mean time to the goal (s) on ``seeds``;
    ``on_episode()`` is called after each episode (a progress bar's update)."""
    wins = []
    times = []
    for seed in seeds:
        success, steps, _ = _greedy_episode(env, learner, seed, {"start": start})
        if on_episode is not None:
            on_episode()
        wins.append(success)
        if success:
            times.append(steps * env.task.world_params.dt)
    n = len(seeds)
    k = int(sum(wins))
    low, high = wilson(k, n)
    return {
        "episodes": n,
        "success_rate": k / n if n else float("nan"),
        "ci95": [low, high],
        "mean_time_to_goal_s": float(np.mean(times)) if times else None,
    }


def case_trajectories(
    env: HerdMarlEnv, learner: QLearner, on_episode: Callable[[], None] | None = None
) -> list[dict[str, Any]]:
    """The greedy policy on the six cases: outcome and the herder/COM/state paths;
    ``on_episode()`` is called after each case."""
    out = []
    num_sheep = env.task.num_sheep
    for case in CASES:
        options = case_options(case, num_sheep, env.task.flock_params)
        success, steps, path = _greedy_episode(env, learner, 0, options)
        if on_episode is not None:
            on_episode()
        out.append(
            {
                "case": case.number,
                "description": case.description,
                "success": success,
                "time_s": steps * env.task.world_params.dt,
                **path,
            }
        )
    return out
