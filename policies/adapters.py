"""Reading the learners' features from the herding env, and a one-call episode loop.

The herding env (``herd_marl.envs.herding_v0``) reports, per herder, ``infos[agent]["d1"]``,
``["d2"]`` and ``["theta"]`` (metres, metres, radians in [-pi, pi)); the same three values sit in
the float32 observation at the columns its layout names (``herd_marl.tasks.herding.OBSERVATION``).
The learners take the feature point ``(d1, d2, theta)``; these helpers build it as a tuple of
Python floats, the cheapest form for the learners' hot path (the float32 observation copy is
rounded, so infos are the primary source).

A training loop is then::

    obs, infos = env.reset(seed=s)
    f = info_features(infos["herder_0"])
    while env.agents:
        a = learner.act(f)
        obs, rewards, terms, truncs, infos = env.step({"herder_0": a})
        f2 = info_features(infos["herder_0"])
        learner.update(f, a, rewards["herder_0"], f2, terms["herder_0"])
        f = f2

or simply ``run_episode(env, learner, seed=s)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from herd_marl.tasks.herding import OBSERVATION
from policies.independent import IndependentLearners
from policies.qlearner import QLearner

FEATURE_NAMES: tuple[str, str, str] = ("d1", "d2", "theta")
"""Names of the feature point's entries, in order (metres, metres, radians)."""
OBSERVATION_FEATURE_INDICES: tuple[int, int, int] = tuple(  # type: ignore[assignment]
    OBSERVATION.fixed_start(name) for name in FEATURE_NAMES
)
"""Where d1, d2, theta sit in a herding_v0 observation vector (9, 10, 11)."""


def info_features(info: Mapping[str, Any]) -> tuple[float, float, float]:
    """``(d1, d2, theta)`` from one agent's info dict."""
    return (float(info["d1"]), float(info["d2"]), float(info["theta"]))


def observation_features(observation: np.ndarray) -> tuple[float, float, float]:
    """``(d1, d2, theta)`` from one agent's observation vector (float32, so rounded)."""
    i, j, k = OBSERVATION_FEATURE_INDICES
    return (float(observation[i]), float(observation[j]), float(observation[k]))


def features_by_agent(infos: Mapping[str, Mapping[str, Any]]) -> dict[str, tuple[float, ...]]:
    """``{agent: (d1, d2, theta)}`` for every agent in the env's infos dict."""
    return {agent: info_features(info) for agent, info in infos.items()}


@dataclass
class EpisodeResult:
    """What one episode of :func:`run_episode` did.

    Attributes:
        success: the env reported success (flock COM within the goal radius) at the last step.
        steps: control steps taken.
        returns: ``{agent: sum of rewards}`` (herding: the shared team reward).
        escapes: the env's ``escapes`` count in the last infos of the first agent.
        td_errors: mean absolute TD error per agent over the episode (0 if not learning).
    """

    success: bool
    steps: int
    returns: dict[str, float] = field(default_factory=dict)
    escapes: int = 0
    td_errors: dict[str, float] = field(default_factory=dict)


def _as_learners(env: Any, learner: QLearner | IndependentLearners) -> IndependentLearners:
    if isinstance(learner, IndependentLearners):
        return learner
    if isinstance(learner, QLearner):
        agents = list(env.possible_agents)
        if len(agents) != 1:
            raise ValueError(
                f"learner is a single QLearner but the env has {len(agents)} agents {agents}; "
                "expected IndependentLearners"
            )
        return IndependentLearners({agents[0]: learner})
    raise ValueError(
        f"learner={learner!r} is not valid; expected a QLearner or IndependentLearners"
    )


def run_episode(
    env: Any,
    learner: QLearner | IndependentLearners,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    learn: bool = True,
    greedy: bool = False,
) -> EpisodeResult:
    """Run one episode of a herding ParallelEnv with tabular learners.

    Args:
        env: a ``herding_v0.parallel_env(...)`` with a Discrete action type.
        learner: a :class:`QLearner` (single-herder env) or :class:`IndependentLearners`.
        seed: passed to ``env.reset``.
        options: passed to ``env.reset`` (e.g. fixed start positions).
        learn: apply eq. 5 after every step and call ``end_episode`` at the end.
        greedy: act greedily (evaluation); otherwise epsilon-greedy.
    """
    learners = _as_learners(env, learner)
    _, infos = env.reset(seed=seed, options=options)
    feats = features_by_agent(infos)
    returns = dict.fromkeys(env.agents, 0.0)
    td_sum = dict.fromkeys(env.agents, 0.0)
    steps = 0
    while env.agents:
        actions = learners.act({agent: feats[agent] for agent in env.agents}, greedy)
        _, rewards, terminations, _, infos = env.step(actions)
        next_feats = features_by_agent(infos)
        if learn:
            td = learners.update(feats, actions, rewards, next_feats, terminations)
            for agent, e in td.items():
                td_sum[agent] += abs(e)
        for agent in actions:
            returns[agent] += float(rewards[agent])
        feats = next_feats
        steps += 1
    if learn:
        learners.end_episode()
    last = next(iter(infos.values()), {}) if infos else {}
    return EpisodeResult(
        success=bool(last.get("success", False)),
        steps=steps,
        returns=returns,
        escapes=int(last.get("escapes", 0)),
        td_errors={a: (v / steps if steps else 0.0) for a, v in td_sum.items()},
    )
