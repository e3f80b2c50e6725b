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

import numba
import numpy as np
from numpy.typing import NDArray

from policies.batched import BatchedGridLearners, FloatArray, IntArray, _act, _cells, _update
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


class _Trials:
    """The trial bookkeeping of a lockstep run: counts, running steps and returns, records."""

    def __init__(
        self,
        b: int,
        trials: int,
        on_trial: Callable[[TrialRecord], None] | None,
        first_trial: int,
    ) -> None:
        self.trials = trials
        self.on_trial = on_trial
        self.first_trial = first_trial
        self.done = np.zeros(b, dtype=np.int64)
        self.steps = np.zeros(b, dtype=np.int64)
        self.returns = np.zeros(b)
        self.active = np.ones(b, dtype=np.bool_)

    def end(self, ended: NDArray[np.bool_], success: Any, visited: Any) -> None:
        """Record the trials of the learners in ``ended`` and start their next ones."""
        for i in np.flatnonzero(ended).tolist():
            if self.on_trial is not None:
                self.on_trial(
                    TrialRecord(
                        i,
                        self.first_trial + int(self.done[i]),
                        bool(success[i]),
                        int(self.steps[i]),
                        float(self.returns[i]),
                        int(visited[i]),
                    )
                )
            self.done[i] += 1
        self.steps[ended] = 0
        self.returns[ended] = 0.0
        self.active &= self.done < self.trials


@numba.njit(cache=True)
def _run_grid(
    kernel: Any,
    args: Any,
    actions: IntArray,
    reward: NDArray[np.float32],
    flags: NDArray[np.bool_],
    info: FloatArray,
    features: FloatArray,
    q: FloatArray,
    epsilon: FloatArray,
    alpha: FloatArray,
    gamma: float,
    grid: tuple[FloatArray, FloatArray, IntArray, IntArray],
    active: NDArray[np.bool_],
    uniforms: FloatArray,
    start: IntArray,
    seen: NDArray[np.bool_],
    visited: IntArray,
    updates: IntArray,
    steps: IntArray,
    returns: FloatArray,
    td: FloatArray,
    dq: FloatArray,
    max_steps: int,
) -> None:  # pragma: no cover - compiled; pinned to the Python loop by a test
    """Lockstep steps of grid learners and the vector env's step kernel, all compiled, until
    an active learner's episode ends (or ``max_steps``): what one pass of the Python loop of
    :func:`train_lockstep` does, step after step, without returning to Python."""
    b = actions.shape[0]
    low, scale, last, strides = grid
    cells = _cells(features, low, scale, last, strides)
    rewards = np.empty(b)  # the step's rewards (float64) and terminations, rewritten each step
    terminated = np.empty(b, dtype=np.bool_)
    for _ in range(max_steps):
        acts = _act(q, cells, epsilon, False, active, uniforms, start)
        for i in range(b):
            actions[i, 0] = acts[i]
        kernel(*args)
        for i in range(b):
            features[i, 0] = info[0, i, 0]
            features[i, 1] = info[1, i, 0]
            features[i, 2] = info[2, i, 0]
        following = _cells(features, low, scale, last, strides)
        for i in range(b):
            rewards[i] = reward[i, 0]
            terminated[i] = flags[0, i, 0]
        _update(
            q,
            cells,
            acts,
            rewards,
            following,
            terminated,
            alpha,
            gamma,
            active,
            seen,
            visited,
            td,
            dq,
        )
        ended = False
        for i in range(b):
            if active[i]:
                updates[i] += 1
                steps[i] += 1
                returns[i] += rewards[i]
                ended |= flags[0, i, 0] or flags[1, i, 0]
        cells = following
        if ended:
            return


def _compiled(env: Any, learners: Any) -> bool:
    """True if the run can take the compiled loop: grid learners without per-update schedules
    on the numba backend."""
    if not isinstance(learners, BatchedGridLearners) or env.backend != "numba":
        return False
    schedules = (learners.alpha_schedule, learners.epsilon_schedule)
    return all(s.constant or s.unit == "episode" for s in schedules)


def _train_compiled(env: Any, learners: BatchedGridLearners, run: _Trials) -> None:
    kernel, args, actions, (reward, flags, success, info) = env.compiled_step()
    b = env.num_envs
    td = np.zeros(b)
    dq = np.zeros(b)
    while run.active.any():
        learners._reserve(2 * env.max_cycles)
        features = np.ascontiguousarray(env.features[:, 0])
        _run_grid(
            kernel,
            args,
            actions,
            reward,
            flags,
            info,
            features,
            learners.q,
            learners.epsilon,
            learners.alpha,
            learners.gamma,
            learners._axes,
            run.active,
            learners._uniforms,
            learners._start,
            learners._seen,
            learners.visited,
            learners.updates,
            run.steps,
            run.returns,
            td,
            dq,
            env.max_cycles,
        )
        learners.last_td_error = np.where(run.active, td, learners.last_td_error)
        learners.last_delta_q = np.where(run.active, dq, learners.last_delta_q)
        done = flags[0, :, 0] | flags[1, :, 0]
        ended = done & run.active
        learners.end_episode(ended)
        run.end(ended, success, learners.visited)
        # every sub-env that ended restarts, the idle ones too (as the autoreset would)
        env.reset(options={"mask": done})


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
    ``first_trial``, for a resumed run). The env is reset first. Grid learners on the numba
    backend (without per-update schedules) run in a loop compiled with the env's step kernel
    (:meth:`~herd_marl.vector_env.HerdingVectorEnv.compiled_step`) that returns to Python only
    when an episode ends; it gives the same trials, bit for bit, as the Python loop.
    """
    _check(env, learners, trials)
    run = _Trials(env.num_envs, trials, on_trial, first_trial)
    env.reset()
    if _compiled(env, learners):
        _train_compiled(env, learners, run)  # type: ignore[arg-type]
        return
    features = env.features[:, 0]
    while run.active.any():
        active = run.active
        actions = learners.act(features, active=active)
        _, rewards, terminations, _, infos = env.step(actions[:, None])
        final = np.column_stack((infos["d1"][:, 0], infos["d2"][:, 0], infos["theta"][:, 0]))
        reward = rewards[:, 0]
        learners.update(features, actions, reward, final, terminations[:, 0], active=active)
        run.steps += active
        run.returns += np.where(active, reward.astype(np.float64), 0.0)
        ended = infos["_final"] & active
        if ended.any():
            learners.end_episode(ended)
            run.end(ended, infos["success"], learners.visited)
        features = env.features[:, 0]
