"""One driver for the batched-learner tests: a batch and B ``QLearner`` s on the same transitions.

:func:`drive` feeds both the same points, rewards, terminations and episode ends, and compares
every action and TD error as it happens, so a test only supplies how points are drawn and how
a step's transition follows from the point and the actions.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Transition = Callable[[np.random.Generator, np.ndarray, np.ndarray], tuple[Any, Any, Any]]
"""``(rng, points, actions) -> (rewards float32, terminated bool, next points)``, each (B, ...)."""


def drive(
    batch: Any,
    learners: list[Any],
    steps: int,
    rng: np.random.Generator,
    points: Callable[[np.random.Generator, int], np.ndarray],
    transition: Transition,
    greedy: Callable[[int], bool],
) -> None:
    """``steps`` lockstep steps of ``batch`` and of each learner one by one, from ``points``;
    step t acts greedily if ``greedy(t)``; an episode ends at a termination or with
    probability 0.02, and restarts from a new point."""
    b = len(learners)
    feats = points(rng, b)
    for t in range(steps):
        actions = batch.act(feats, greedy=greedy(t))
        expected = [
            lr.act(tuple(f), greedy=greedy(t)) for lr, f in zip(learners, feats, strict=True)
        ]
        assert actions.tolist() == expected
        rewards, terminated, nxt = transition(rng, feats, actions)
        td = batch.update(feats, actions, rewards, nxt, terminated)
        for i, lr in enumerate(learners):
            assert td[i] == lr.update(
                tuple(feats[i]), int(actions[i]), rewards[i], tuple(nxt[i]), bool(terminated[i])
            )
        ended = terminated | (rng.random(b) < 0.02)
        batch.end_episode(ended)
        for i in np.flatnonzero(ended):
            learners[i].end_episode()
        feats = np.where(ended[:, None], points(rng, b), nxt)
