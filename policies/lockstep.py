"""Train B Q-learners on the B sub-envs of a herding vector env, in lockstep.

The learners are either :class:`~policies.batched.BatchedGridLearners` (grid methods: one
compiled call acts or learns for all B) or :class:`SequentialLearners`, B ordinary
:class:`~policies.qlearner.QLearner` s of any representation called one after another (the
tree methods: every split is ``TreeRepresentation``'s own). Learner b acts in sub-env b only,
so each learner's run is an ordinary single-herder training run (trial after trial, each a
fresh start), and B of them cost one vector step and two learner calls per step. A learner
that has done its ``trials`` stops acting and learning while the others finish (its sub-env
idles with action 0).

The learning is :class:`~policies.qlearner.QLearner`'s, transition for transition (eq. 5 on
the step's final point, no bootstrap on success, bootstrap on truncation); the starts are the
vector env's (each sub-env's own Generator), drawn from the same distribution as the PettingZoo
env's training starts but not the same ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from policies.batched import BatchedGridLearners
from policies.qlearner import QLearner

__all__ = ["LockstepLearners", "SequentialLearners", "TrialRecord", "train_lockstep"]


class LockstepLearners(Protocol):
    """What :func:`train_lockstep` needs of B learners (as :class:`BatchedGridLearners`)."""

    num_learners: int
    n_actions: int

    @property
    def visited(self) -> Any: ...

    def act(self, features: Any, greedy: bool = False, active: Any = None) -> Any: ...

    def update(
        self,
        features: Any,
        actions: Any,
        rewards: Any,
        next_features: Any,
        terminated: Any,
        active: Any = None,
    ) -> Any: ...

    def end_episode(self, mask: Any) -> None: ...


class SequentialLearners:
    """B :class:`~policies.qlearner.QLearner` s (any representation) behind the batched
    learners' interface: each call loops over the active learners in index order."""

    def __init__(self, learners: list[QLearner]) -> None:
        if not learners or not all(isinstance(lr, QLearner) for lr in learners):
            raise ValueError("learners is not valid; expected a non-empty list of QLearners")
        if len({lr.n_actions for lr in learners}) != 1:
            raise ValueError("the learners' action counts differ; a lockstep batch shares one")
        self.learners = learners
        self.num_learners = len(learners)
        self.n_actions = learners[0].n_actions

    @property
    def visited(self) -> NDArray[np.int64]:
        """Distinct visited states of each learner (B,)."""
        return np.array([lr.visited for lr in self.learners], dtype=np.int64)

    def _active(self, active: Any) -> list[int]:
        if active is None:
            return list(range(self.num_learners))
        return np.flatnonzero(np.asarray(active, dtype=np.bool_)).tolist()

    def act(self, features: Any, greedy: bool = False, active: Any = None) -> NDArray[np.int64]:
        """``QLearner.act`` of every active learner on its row of ``features`` (others: 0)."""
        rows = np.asarray(features, dtype=np.float64).tolist()
        out = np.zeros(self.num_learners, dtype=np.int64)
        for b in self._active(active):
            out[b] = self.learners[b].act(rows[b], greedy)
        return out

    def update(
        self,
        features: Any,
        actions: Any,
        rewards: Any,
        next_features: Any,
        terminated: Any,
        active: Any = None,
    ) -> NDArray[np.float64]:
        """``QLearner.update`` of every active learner on its transition; TD errors (B,)."""
        rows = np.asarray(features, dtype=np.float64).tolist()
        nxt = np.asarray(next_features, dtype=np.float64).tolist()
        td = np.zeros(self.num_learners)
        for b in self._active(active):
            td[b] = self.learners[b].update(
                rows[b], int(actions[b]), float(rewards[b]), nxt[b], bool(terminated[b])
            )
        return td

    def end_episode(self, mask: Any) -> None:
        """``QLearner.end_episode`` of the learners where ``mask`` is True."""
        for b in self._active(mask):
            self.learners[b].end_episode()


@dataclass(frozen=True)
class TrialRecord:
    """One finished training trial of one learner.

    Attributes:
        learner: the learner's index b (and its sub-env's).
        trial: the learner's trial number, from 0.
        success: the trial ended in the goal (else it was truncated).
        steps: control steps taken.
        returns: sum of the trial's rewards.
        visited: the learner's distinct visited states after the trial.
    """

    learner: int
    trial: int
    success: bool
    steps: int
    returns: float
    visited: int


def _check(env: Any, learners: LockstepLearners, trials: int) -> None:
    if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials < 1:
        raise ValueError(f"trials={trials!r} is not valid; expected an integer >= 1")
    if env.num_herders != 1:
        raise ValueError(
            f"the env has {env.num_herders} herders; lockstep training is single-herder"
        )
    if env.num_envs != learners.num_learners:
        raise ValueError(
            f"the env has {env.num_envs} sub-envs but there are {learners.num_learners} "
            "learners; expected one sub-env per learner"
        )
    n = getattr(env.single_action_space, "n", None)
    if n != learners.n_actions:
        raise ValueError(
            f"the env's action space {env.single_action_space} does not match the learners' "
            f"{learners.n_actions} actions"
        )


def train_lockstep(
    env: Any,
    learners: LockstepLearners | BatchedGridLearners | SequentialLearners,
    trials: int,
    on_trial: Callable[[TrialRecord], None] | None = None,
    first_trial: int = 0,
) -> None:
    """Train learner b on sub-env b of ``env`` (``herding_v0.vector_env`` with one herder and
    the learners' discrete action type) until every learner has ``trials`` more trials.

    ``on_trial`` receives every finished trial as it ends (trial numbers count from
    ``first_trial``, for a resumed run). The env is reset first.
    """
    _check(env, learners, trials)
    b = env.num_envs
    env.reset()
    features = env.features[:, 0]
    done = np.zeros(b, dtype=np.int64)
    steps = np.zeros(b, dtype=np.int64)
    returns = np.zeros(b)
    active = np.ones(b, dtype=np.bool_)
    while active.any():
        actions = learners.act(features, active=active)
        _, rewards, terminations, _, infos = env.step(actions[:, None])
        final = np.column_stack((infos["d1"][:, 0], infos["d2"][:, 0], infos["theta"][:, 0]))
        reward = rewards[:, 0]
        learners.update(features, actions, reward, final, terminations[:, 0], active=active)
        steps += active
        returns += np.where(active, reward.astype(np.float64), 0.0)
        ended = infos["_final"] & active
        if ended.any():
            learners.end_episode(ended)
            for i in np.flatnonzero(ended).tolist():
                if on_trial is not None:
                    on_trial(
                        TrialRecord(
                            i,
                            first_trial + int(done[i]),
                            bool(infos["success"][i]),
                            int(steps[i]),
                            float(returns[i]),
                            int(learners.visited[i]),
                        )
                    )
                done[i] += 1
            steps[ended] = 0
            returns[ended] = 0.0
            active &= done < trials
        features = env.features[:, 0]
