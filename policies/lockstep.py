"""Train B Q-learners on the B sub-envs of a herding vector env, in lockstep.

The learners are a batch (:class:`~policies.batched.BatchedGridLearners` for the grid
methods, :class:`~policies.batched_tree.BatchedTreeLearners` for the decision trees: one
compiled call acts or learns for all B) or :class:`SequentialLearners`, B ordinary
:class:`~policies.qlearner.QLearner` s of any representation called one after another (the
tree rules a batch does not cover). With one herder per sub-env, learner b acts in sub-env b
only, so each learner's run is an ordinary single-herder training run (trial after trial, each
a fresh start), and B of them cost one vector step and two learner calls per step. With M
herders, learner ``b * M + h`` is herder h of sub-env b: independent learners, each on its own
herder's features and reward (the team reward of herding_v0), ending their trials together. A
learner that has done its ``trials`` stops acting and learning while the others finish (its
herder idles with action 0).

The learning is :class:`~policies.qlearner.QLearner`'s, transition for transition (eq. 5 on
the step's final point, no bootstrap on success, bootstrap on truncation); the starts are the
vector env's (each sub-env's own Generator), drawn from the same distribution as the PettingZoo
env's training starts but not the same ones.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from herd_marl.tasks import herding_batch
from policies._jit import njit
from policies.batched import BatchedQLearners, FloatArray, IntArray, _act, _cells, _update
from policies.batched_tree import _leaves, _record
from policies.qlearner import QLearner

__all__ = ["LockstepLearners", "SequentialLearners", "TrialRecord", "train_lockstep"]


class LockstepLearners(Protocol):
    """What :func:`train_lockstep` needs of B learners (as
    :class:`~policies.batched.BatchedGridLearners` has it)."""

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


def _per_learner(name: str, value: Any, b: int, least: int) -> IntArray:
    """``value`` (an integer or one per learner) as a (B,) int64 array, each >= ``least``."""
    array = np.asarray(value)
    if array.dtype == np.bool_ or array.dtype.kind not in "iu" or array.ndim > 1:
        raise ValueError(f"{name}={value!r} is not valid; expected an integer or {b} integers")
    array = np.broadcast_to(array, (b,)).astype(np.int64) if array.ndim == 0 else array
    if array.shape != (b,) or (array < least).any():
        raise ValueError(
            f"{name}={value!r} is not valid; expected an integer >= {least} or {b} of them"
        )
    return array.astype(np.int64)


def _check(env: Any, learners: Any) -> None:
    expected = env.num_envs * env.num_herders
    if learners.num_learners != expected:
        raise ValueError(
            f"the env has {env.num_envs} sub-envs of {env.num_herders} herder(s) but there "
            f"are {learners.num_learners} learners; expected one per herder ({expected})"
        )
    n = getattr(env.single_action_space, "n", None)
    if n != learners.n_actions:
        raise ValueError(
            f"the env's action space {env.single_action_space} does not match the learners' "
            f"{learners.n_actions} actions"
        )


class _Trials:
    """The trial bookkeeping of a lockstep run: counts, running steps and returns, records,
    and the seeds of the next starts."""

    def __init__(
        self,
        trials: IntArray,
        on_trial: Callable[[TrialRecord], None] | None,
        first_trial: IntArray,
        start_seeds: Callable[[int, int], int] | None,
        herders: int,
    ) -> None:
        b = trials.shape[0]
        self.herders = herders
        self.trials = trials
        self.on_trial = on_trial
        self.first_trial = first_trial
        self.start_seeds = start_seeds
        self.done = np.zeros(b, dtype=np.int64)
        self.steps = np.zeros(b, dtype=np.int64)
        self.returns = np.zeros(b)
        self.active = self.done < self.trials

    def end(self, ended: NDArray[np.bool_], success: Any, visited: Any) -> None:
        """Record the trials of the learners in ``ended`` and start their next ones."""
        for i in np.flatnonzero(ended).tolist():
            if self.on_trial is not None:
                self.on_trial(
                    TrialRecord(
                        i,
                        int(self.first_trial[i] + self.done[i]),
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

    def learners(self, per_env: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """A per-sub-env array as a per-learner one (every herder of the sub-env)."""
        return np.repeat(per_env, self.herders)

    def reset(self, env: Any, mask: NDArray[np.bool_] | None = None) -> None:
        """Reset the sub-envs of ``mask`` (all if None), each from its next trial's seed (that
        of its first herder's learner: the herders of a sub-env end their trials together)."""
        options: dict[str, Any] = {} if mask is None else {"mask": mask}
        if self.start_seeds is not None:
            trial = (self.first_trial + self.done)[:: self.herders]
            options["seeds"] = np.array(
                [self.start_seeds(i, int(t)) for i, t in enumerate(trial.tolist())],
                dtype=np.int64,
            )
        env.reset(options=options)


@njit
def _states(
    features: FloatArray, tree: bool, grid: tuple[Any, ...], nodes: tuple[Any, ...]
) -> IntArray:  # pragma: no cover - compiled
    """The state of every row of ``features``: its tree leaf, or its grid cell."""
    if tree:
        return _leaves(features, *nodes)
    return _cells(features, *grid)


@njit
def _run(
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
    tree: bool,
    grid: tuple[Any, ...],
    nodes: tuple[Any, ...],
    notes: tuple[Any, ...],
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
    """Lockstep steps of a learner batch and the vector env's step kernel (``args`` from
    :meth:`~herd_marl.vector_env.HerdingVectorEnv.compiled_step`), all compiled, until an
    active learner's episode ends, a tree's split check is due or ``max_steps``: what one pass
    of the Python loop of :func:`train_lockstep` does, step after step, without returning to
    Python. The parts of both state kinds are passed (see
    :meth:`~policies.batched.BatchedQLearners.compiled_parts`), so that one build, cached,
    serves grids and trees.

    The env is stepped by the serial build of its kernel, whatever B: a cached function that
    calls numba's parallel build as loaded from its own cache is saved without it and crashes
    when loaded in a later process (numba 0.6x), and a lockstep batch is a handful of learners
    anyway."""
    m = actions.shape[1]
    b = features.shape[0]  # learners: herder h of sub-env e is learner e * m + h
    states = _states(features, tree, grid, nodes)
    before = np.empty_like(features)  # the step's starting points (features: its final ones)
    rewards = np.empty(b)  # the step's rewards (float64) and terminations, rewritten each step
    terminated = np.empty(b, dtype=np.bool_)
    targets = np.zeros(b)
    for _ in range(max_steps):
        acts = _act(q, states, epsilon, False, active, uniforms, start)
        for i in range(b):
            actions[i // m, i % m] = acts[i]
        herding_batch.fused_step_serial(*args)
        before[:] = features
        for i in range(b):
            e, h = i // m, i % m
            features[i, 0] = info[0, e, h]
            features[i, 1] = info[1, e, h]
            features[i, 2] = info[2, e, h]
            rewards[i] = reward[e, h]
            terminated[i] = flags[0, e, h]
        following = _states(features, tree, grid, nodes)
        _update(
            q,
            states,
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
            targets,
        )
        stop = tree and _record(states, before, acts, dq, targets, active, notes)
        ended = False
        for i in range(b):
            if active[i]:
                updates[i] += 1
                steps[i] += 1
                returns[i] += rewards[i]
                ended |= flags[0, i // m, i % m] or flags[1, i // m, i % m]
        states = following
        if ended or stop:
            return


def _compiled(env: Any, learners: Any) -> bool:
    """True if the run can take the compiled loop: a learner batch without per-update
    schedules on the numba backend."""
    if not isinstance(learners, BatchedQLearners) or env.backend != "numba":
        return False
    schedules = (learners.alpha_schedule, learners.epsilon_schedule)
    return all(s.constant or s.unit == "episode" for s in schedules)


def _train_compiled(env: Any, learners: BatchedQLearners, run: _Trials) -> None:
    kernel, args, actions, (reward, flags, success, info) = env.compiled_step()
    if kernel not in (herding_batch.fused_step_serial, herding_batch.fused_step_parallel):
        raise RuntimeError(f"compiled_step() returned an unknown kernel {kernel!r}")
    n = learners.num_learners
    td = np.zeros(n)
    dq = np.zeros(n)
    while run.active.any():
        learners._reserve(2 * env.max_cycles)
        features = np.ascontiguousarray(env.features.reshape(n, 3))
        tree, grid, nodes, notes = learners.compiled_parts()
        _run(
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
            tree,
            grid,
            nodes,
            notes,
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
        learners.settle()  # a tree's split checks (they come before the episode's end)
        done = flags[0, :, 0] | flags[1, :, 0]  # the herders of a sub-env end together
        flags[:] = False  # a return for a check must not read these as ended again
        ended = run.learners(done) & run.active
        if ended.any():
            learners.end_episode(ended)
            run.end(ended, run.learners(success), learners.visited)
        if done.any():
            # every sub-env that ended restarts, the idle ones too (as the autoreset would)
            run.reset(env, done)


def train_lockstep(
    env: Any,
    learners: LockstepLearners | BatchedQLearners | SequentialLearners,
    trials: int | Sequence[int] | IntArray,
    on_trial: Callable[[TrialRecord], None] | None = None,
    first_trial: int | Sequence[int] | IntArray = 0,
    start_seeds: Callable[[int, int], int] | None = None,
) -> None:
    """Train learner b on sub-env b of ``env`` (``herding_v0.vector_env`` with the learners'
    discrete action type) until learner b has done ``trials`` (or ``trials[b]``) more trials;
    with M herders per sub-env, learner ``b * M + h`` is herder h of sub-env b.

    Args:
        env: the vector env, one sub-env per learner (M per sub-env with M herders); it is
            reset first.
        learners: a batch (``BatchedGridLearners``, ``BatchedTreeLearners``) or
            ``SequentialLearners``.
        trials: trials to run, for every learner or one count per learner (0: it idles).
        on_trial: receives every finished trial as it ends.
        first_trial: the number of each learner's first trial here (a resumed run's trials
            done), for the records and the start seeds.
        start_seeds: ``start_seeds(b, trial)`` is the reset seed of sub-env b's trial
            (``reset(options={"seeds": ...})``); ``None`` leaves the starts to the sub-envs'
            own Generators.

    A batch on the numba backend (without per-update schedules) runs in a loop compiled with
    the env's step kernel (:meth:`~herd_marl.vector_env.HerdingVectorEnv.compiled_step`) that
    returns to Python only when an episode ends or a tree's split check is due; it gives the
    same trials, bit for bit, as the Python loop.
    """
    _check(env, learners)
    n, m = learners.num_learners, env.num_herders
    run = _Trials(
        _per_learner("trials", trials, n, 0),
        on_trial,
        _per_learner("first_trial", first_trial, n, 0),
        start_seeds,
        m,
    )
    run.reset(env)
    if _compiled(env, learners):
        _train_compiled(env, learners, run)  # type: ignore[arg-type]
        return
    features = env.features.reshape(n, 3)
    while run.active.any():
        active = run.active
        actions = learners.act(features, active=active)
        _, rewards, terminations, _, infos = env.step(actions.reshape(-1, m))
        final = np.stack([infos[k].reshape(n) for k in ("d1", "d2", "theta")], axis=1)
        reward = rewards.reshape(n)
        learners.update(features, actions, reward, final, terminations.reshape(n), active=active)
        run.steps += active
        run.returns += np.where(active, reward.astype(np.float64), 0.0)
        ended = run.learners(infos["_final"]) & active
        if ended.any():
            learners.end_episode(ended)
            run.end(ended, run.learners(infos["success"]), learners.visited)
        if start_seeds is not None and infos["_final"].any():
            run.reset(env, infos["_final"])  # the autoreset's starts, replaced by the seeded
        features = env.features.reshape(n, 3)
