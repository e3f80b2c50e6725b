"""B grid Q-learners in lockstep: one (B, states, actions) table and compiled act/update kernels.

A :class:`BatchedGridLearners` is B independent :class:`~policies.qlearner.QLearner` s over the
same :class:`~policies.tabular.GridRepresentation` (the CA and AA methods), each with its own
seed, stepping together with the B sub-envs of a vector env (``herding_v0.vector_env``). One
call acts (or updates) for all B learners, so a lockstep training loop costs two compiled calls
per step instead of 2 B Python ones.

It is the same learner, not an approximation: for every learner b the epsilon-greedy choice and
the eq. 5 update consume the same uniforms of the same Generator in the same order as
``QLearner`` (:data:`~policies.qlearner.UNIFORM_BLOCK` draws at a time; the batched learner
fetches a learner's next block a little early, which changes nothing in the sequence), compute
the same floating-point operations, bootstrap the same way (none from a terminal state, as usual
on truncation) and advance the same schedules. :meth:`BatchedGridLearners.to_learners` and
:meth:`BatchedGridLearners.from_learners` convert to and from B ordinary ``QLearner`` s bit for
bit, so saving, loading, evaluation and the figures are those of ``QLearner``.

The machinery every batch of tabular learners shares (the uniforms, the schedules, the
counters, ``act``/``update``/``end_episode``, the conversion of counters to ``QLearner``) is
:class:`BatchedQLearners`; :class:`BatchedGridLearners` adds the grid, and
:class:`policies.batched_tree.BatchedTreeLearners` the decision trees. Not covered: eligibility
traces (``trace_decay > 0``).
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from policies._jit import njit
from policies.qlearner import UNIFORM_BLOCK, QLearner
from policies.representation import QTable, StateRepresentation
from policies.schedules import Schedule
from policies.tabular import GridRepresentation

__all__ = ["BatchedGridLearners", "BatchedQLearners"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_MOST_PER_STEP = 2
"""Uniforms one learner consumes at most per act (explore test + random action, or greedy
choice + tie break); a block is fetched when fewer remain."""


@njit
def _cells(
    features: FloatArray, low: FloatArray, scale: FloatArray, last: IntArray, strides: IntArray
) -> IntArray:  # pragma: no cover - compiled; pinned to GridRepresentation.index by a test
    """The grid cell of every row of ``features`` (B, k), as ``GridRepresentation.index``:
    ``int((x - low) * bins / width)`` clamped to ``[0, bins - 1]``, row-major."""
    out = np.empty(features.shape[0], dtype=np.int64)
    for b in range(features.shape[0]):
        cell = 0
        for d in range(features.shape[1]):
            i = int((features[b, d] - low[d]) * scale[d])
            i = 0 if i < 0 else (last[d] if i > last[d] else i)
            cell += i * strides[d]
        out[b] = cell
    return out


@njit
def _act(
    q: FloatArray,
    cells: IntArray,
    epsilon: FloatArray,
    greedy: bool,
    active: NDArray[np.bool_],
    uniforms: FloatArray,
    start: IntArray,
) -> IntArray:  # pragma: no cover - compiled; pinned to QLearner.act by a test
    """Every active learner's epsilon-greedy action in its cell, as ``QLearner.act`` (0 for
    the others); consumes ``uniforms[b, start[b]:]`` and advances ``start``."""
    n_actions = q.shape[2]
    out = np.zeros(cells.shape[0], dtype=np.int64)
    for b in range(cells.shape[0]):
        if not active[b]:
            continue
        if not greedy:
            u = uniforms[b, start[b]]
            start[b] += 1
            if u < epsilon[b]:
                out[b] = int(uniforms[b, start[b]] * n_actions)
                start[b] += 1
                continue
        row = q[b, cells[b]]
        best = row[0]
        for a in range(1, n_actions):
            if row[a] > best:
                best = row[a]
        ties = 0
        first = -1
        for a in range(n_actions):
            if row[a] == best:
                ties += 1
                if first < 0:
                    first = a
        if ties == 1:
            out[b] = first
            continue
        k = int(uniforms[b, start[b]] * ties)
        start[b] += 1
        for a in range(n_actions):
            if row[a] == best:
                if k == 0:
                    out[b] = a
                    break
                k -= 1
    return out


@njit
def _update(
    q: FloatArray,
    cells: IntArray,
    actions: IntArray,
    rewards: FloatArray,
    next_cells: IntArray,
    terminated: NDArray[np.bool_],
    alpha: FloatArray,
    gamma: float,
    active: NDArray[np.bool_],
    seen: NDArray[np.bool_],
    visited: IntArray,
    td: FloatArray,
    dq: FloatArray,
    targets: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to QLearner.update by a test
    """Eq. 5 for every active learner, as ``QLearner.update``: target ``r`` from a terminal
    state, else ``r + gamma max_a' Q(s', a')``; writes the TD errors, Q changes and targets."""
    n_actions = q.shape[2]
    for b in range(cells.shape[0]):
        if not active[b]:
            continue
        target = rewards[b]
        if not terminated[b]:
            row = q[b, next_cells[b]]
            best = row[0]
            for a in range(1, n_actions):
                if row[a] > best:
                    best = row[a]
            target = rewards[b] + gamma * best
        s = cells[b]
        error = target - q[b, s, actions[b]]
        change = alpha[b] * error
        q[b, s, actions[b]] += change
        td[b] = error
        dq[b] = change
        targets[b] = target
        if not seen[b, s]:
            seen[b, s] = True
            visited[b] += 1


def no_grid() -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
    """Grid axes of the right types for a compiled loop that routes through a tree."""
    return (np.zeros(1), np.zeros(1), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))


def no_tree() -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """Tree routing arrays and record notes of the right types for a compiled loop that routes
    through a grid (see :meth:`BatchedQLearners.compiled_parts`)."""
    one = np.zeros((1, 1), dtype=np.int64)
    nodes = (one, np.zeros((1, 1)), one, one)
    scalar = np.zeros(1, dtype=np.int64)
    notes = (one, scalar, scalar, np.zeros((1, 1, 1, 1)), one, one, scalar, 1)
    return nodes, notes


class BatchedQLearners(ABC):
    """What every batch of B tabular Q-learners shares: the epsilon-greedy choice, the eq. 5
    update, the schedules, the counters and the random streams, each learner's as
    :class:`~policies.qlearner.QLearner` keeps them.

    A subclass supplies the states: :meth:`states` (feature points to state ids), the Q
    tables ``q`` (B, states, actions) with the ``_seen`` marks (B, states), :meth:`learner`
    (learner b as a ``QLearner``), and optionally :meth:`_observed` (what a representation
    records after an update) and the parts of the compiled lockstep loop
    (:meth:`compiled_parts`).

    Attributes:
        q: the Q tables, (B, states, actions) float64.
        updates: Q updates made by each learner (B,) int64.
        episodes: episodes ended by each learner (B,) int64.
        visited: distinct states each learner updated (B,) int64.
        alpha: the current learning rates (B,) float64.
        epsilon: the current exploration rates (B,) float64.
        last_td_error: each learner's latest TD error (B,).
        last_delta_q: each learner's latest Q change (B,).
    """

    q: FloatArray
    _seen: NDArray[np.bool_]
    visited: IntArray
    n_features: int

    def _build_common(self, learners: Sequence[QLearner]) -> None:
        """Counters, schedules and random streams of ``learners`` (one per batch row)."""
        first = learners[0]
        self.n_actions = first.n_actions
        self.gamma = first.gamma
        self.initial_q = first.initial_q
        self.seeds = [learner.seed for learner in learners]
        self.alpha_schedule = first.alpha_schedule
        self.epsilon_schedule = first.epsilon_schedule
        b = len(learners)
        self.num_learners = b
        self._everyone = np.ones(b, dtype=np.bool_)
        self.updates = np.array([learner.updates for learner in learners], dtype=np.int64)
        self.episodes = np.array([learner.episodes for learner in learners], dtype=np.int64)
        self.alpha = np.array([learner.alpha for learner in learners])
        self.epsilon = np.array([learner.epsilon for learner in learners])
        self.last_td_error = np.array([learner.last_td_error for learner in learners])
        self.last_delta_q = np.array([learner.last_delta_q for learner in learners])
        self._rngs = [learner._rng for learner in learners]
        pending = [learner.random_state()[1] for learner in learners]
        width = max(len(p) for p in pending) + UNIFORM_BLOCK + _MOST_PER_STEP
        self._uniforms = np.zeros((b, width))
        self._start = np.zeros(b, dtype=np.int64)
        self._end = np.zeros(b, dtype=np.int64)
        for i, p in enumerate(pending):
            self._uniforms[i, : len(p)] = p[::-1]  # QLearner pops from the end
            self._end[i] = len(p)

    @staticmethod
    def _check_shared(learners: Sequence[QLearner], kind: str) -> None:
        """Refuse learners that cannot share one batch (actions, gamma, schedules, traces)."""
        first = learners[0]
        for i, learner in enumerate(learners):
            if learner.trace_decay:
                raise ValueError(
                    f"learners[{i}] learns with eligibility traces (trace_decay="
                    f"{learner.trace_decay}); {kind} batch only one-step Q-learners"
                )
            same = (
                learner.n_actions == first.n_actions
                and learner.gamma == first.gamma
                and learner.alpha_schedule == first.alpha_schedule
                and learner.epsilon_schedule == first.epsilon_schedule
            )
            if not same:
                raise ValueError(
                    f"learners[{i}] differs from learners[0] in its actions, gamma or "
                    "schedules; a batch shares them"
                )

    def _copy_generators(self, learners: Sequence[QLearner]) -> None:
        """Give the batch copies of the learners' Generators (the learners stay unchanged)."""
        for i, learner in enumerate(learners):
            rng = np.random.default_rng()
            rng.bit_generator.state = learner._rng.bit_generator.state
            self._rngs[i] = rng

    def _as_learner(self, b: int, representation: StateRepresentation) -> QLearner:
        """Learner b as a ``QLearner`` over ``representation``: the batch's parameters, b's
        seed, counters, schedule values and random stream (its table still to be set)."""
        learner = QLearner(
            representation,
            self.n_actions,
            self.alpha_schedule,
            self.gamma,
            self.epsilon_schedule,
            self.seeds[b],
            self.initial_q,
        )
        return self._restore(b, learner)

    def _restore(self, b: int, learner: QLearner) -> QLearner:
        """Write learner b's counters, schedule values and random stream into ``learner``."""
        learner.updates = int(self.updates[b])
        learner.episodes = int(self.episodes[b])
        learner.alpha = float(self.alpha[b])
        learner.epsilon = float(self.epsilon[b])
        learner.last_td_error = float(self.last_td_error[b])
        learner.last_delta_q = float(self.last_delta_q[b])
        pending = self._uniforms[b, self._start[b] : self._end[b]]
        learner.set_random_state(self._rngs[b].bit_generator.state, pending[::-1].tolist())
        return learner

    @abstractmethod
    def learner(self, b: int) -> QLearner:
        """Learner b as an ordinary ``QLearner`` in exactly its batched state."""

    def to_learners(self) -> list[QLearner]:
        """B ordinary ``QLearner`` s in exactly this batch's state (tables, counters, schedule
        values, Generators and unconsumed uniforms): each continues as its batched self would."""
        return [self.learner(b) for b in range(self.num_learners)]

    @abstractmethod
    def save(self, b: int, path: str | os.PathLike[str], compress: bool = True) -> Path:
        """Write learner b to ``path`` as ``policies.save(self.learner(b), path)`` would (the
        same file content), without building Python copies of its table and records first:
        what a training run's checkpoints need."""

    # -- states -------------------------------------------------------------------------------

    @abstractmethod
    def states(self, features: Any) -> IntArray:
        """The state id of each learner's feature point, (B, k) -> (B,)."""

    def _features(self, features: Any) -> FloatArray:
        array = np.asarray(features, dtype=np.float64)
        k = self.n_features
        if array.shape != (self.num_learners, k):
            raise ValueError(
                f"features has shape {array.shape}; expected ({self.num_learners}, {k}) "
                "(one feature point per learner)"
            )
        if not np.isfinite(array).all():
            raise ValueError("features contains NaN or inf; expected finite feature points")
        return array

    @abstractmethod
    def compiled_parts(self) -> tuple[bool, tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]]:
        """``(tree, grid, nodes, notes)`` for the compiled lockstep loop (:mod:`policies.lockstep`):
        whether states are a tree's leaves, the grid axes (``_cells``), the trees' routing
        arrays (``_leaves``) and their record notes (``_record``); the unused kind is filled
        with ``no_grid()`` / ``no_tree()``, so the loop has one type signature (and one
        cache entry) for both."""

    def settle(self) -> None:
        """Do what the compiled loop left to Python (a tree's split checks); grids: nothing."""
        return None

    def _observed(
        self,
        features: FloatArray,
        states: IntArray,
        actions: IntArray,
        dq: FloatArray,
        targets: FloatArray,
        mask: NDArray[np.bool_],
    ) -> None:
        """After an update: what the representation records (a tree's records); grids: none."""
        return None

    # -- uniforms -----------------------------------------------------------------------------

    def _reserve(self, count: int) -> None:
        """Fetch blocks until every learner has at least ``count`` uniforms ready (a compiled
        loop of up to ``count / 2`` steps then needs no refill)."""
        while True:
            short = np.flatnonzero(self._end - self._start < count)
            if short.size == 0:
                return
            need = int(np.max(self._end - self._start)) + UNIFORM_BLOCK
            if need > self._uniforms.shape[1]:
                grown = np.zeros((self.num_learners, need))
                grown[:, : self._uniforms.shape[1]] = self._uniforms
                self._uniforms = grown
            for b in short.tolist():
                self._fetch(b)

    def _fetch(self, b: int) -> None:
        """Append learner b's next block to its unconsumed uniforms (moved to the front)."""
        left = self._uniforms[b, self._start[b] : self._end[b]].copy()
        count = len(left)
        self._uniforms[b, :count] = left
        self._uniforms[b, count : count + UNIFORM_BLOCK] = self._rngs[b].random(UNIFORM_BLOCK)
        self._start[b] = 0
        self._end[b] = count + UNIFORM_BLOCK

    # -- acting and learning ------------------------------------------------------------------

    def _mask(self, active: Any) -> NDArray[np.bool_]:
        if active is None:
            return self._everyone
        mask = np.asarray(active)
        if mask.shape != (self.num_learners,) or mask.dtype != np.bool_:
            raise ValueError(
                f"active has shape {mask.shape} and dtype {mask.dtype}; expected "
                f"({self.num_learners},) bool"
            )
        return mask

    def act(self, features: Any, greedy: bool = False, active: Any = None) -> IntArray:
        """Every learner's action for its feature point ``features[b]`` (B, k): epsilon-greedy
        (greedy with ``greedy``), ties broken at random, as ``QLearner.act``. Learners outside
        the bool mask ``active`` (default: all) draw nothing and get action 0."""
        mask = self._mask(active)
        states = self.states(features)
        self._reserve(_MOST_PER_STEP)
        return _act(self.q, states, self.epsilon, bool(greedy), mask, self._uniforms, self._start)

    def update(
        self,
        features: Any,
        actions: Any,
        rewards: Any,
        next_features: Any,
        terminated: Any,
        active: Any = None,
    ) -> FloatArray:
        """Eq. 5 for every learner's transition; returns the TD errors (B,).

        ``terminated[b]``: the step ended learner b's episode in a terminal state (no
        bootstrap); on truncation pass False and the final point as ``next_features[b]``.
        Learners outside the bool mask ``active`` (default: all) are left as they are (their
        TD error reads 0).
        """
        mask = self._mask(active)
        b = self.num_learners
        actions = np.asarray(actions)
        if actions.shape != (b,) or actions.dtype.kind not in "iu":
            raise ValueError(
                f"actions has shape {actions.shape} and dtype {actions.dtype}; "
                f"expected ({b},) integers"
            )
        if actions.min() < 0 or actions.max() >= self.n_actions:
            raise ValueError(f"actions must lie in [0, {self.n_actions})")
        rewards = np.asarray(rewards, dtype=np.float64)
        terminated = np.asarray(terminated, dtype=np.bool_)
        if rewards.shape != (b,) or terminated.shape != (b,):
            raise ValueError(f"rewards and terminated must have shape ({b},)")
        points = self._features(features)
        states = self.states(points)
        td = np.zeros(b)
        dq = np.zeros(b)
        targets = np.zeros(b)
        actions = actions.astype(np.int64)
        _update(
            self.q,
            states,
            actions,
            rewards,
            self.states(next_features),
            terminated,
            self.alpha,
            self.gamma,
            mask,
            self._seen,
            self.visited,
            td,
            dq,
            targets,
        )
        self.last_td_error = np.where(mask, td, self.last_td_error)
        self.last_delta_q = np.where(mask, dq, self.last_delta_q)
        self.updates += mask
        for name in ("alpha", "epsilon"):
            schedule = getattr(self, f"{name}_schedule")
            if not schedule.constant and schedule.unit == "update":
                values = getattr(self, name)
                for i in np.flatnonzero(mask).tolist():
                    values[i] = schedule(int(self.updates[i]))
        self._observed(points, states, actions, dq, targets, mask)
        return td

    def end_episode(self, mask: Any) -> None:
        """The learners where ``mask`` (B,) is True ended an episode (episode schedules move)."""
        mask = np.asarray(mask, dtype=np.bool_)
        self.episodes += mask
        for name in ("alpha", "epsilon"):
            schedule = getattr(self, f"{name}_schedule")
            if not schedule.constant and schedule.unit == "episode":
                values = getattr(self, name)
                for b in np.flatnonzero(mask).tolist():
                    values[b] = schedule(int(self.episodes[b]))


class BatchedGridLearners(BatchedQLearners):
    """B epsilon-greedy Q-learners over one grid, acting and learning in one call each.

    Args:
        representation: the grid all B learners share (its visited counts are not used: each
            learner keeps its own).
        n_actions: size of the discrete action set.
        seeds: one seed per learner (B = ``len(seeds)``).
        alpha, gamma, epsilon, initial_q: as :class:`~policies.qlearner.QLearner`; schedules
            are evaluated per learner, by update or by episode, as ``QLearner`` does.

    Attributes: those of :class:`BatchedQLearners`; ``q`` is (B, cells, actions).
    """

    def __init__(
        self,
        representation: GridRepresentation,
        n_actions: int,
        seeds: Sequence[int],
        alpha: float | Schedule = 0.1,
        gamma: float = 0.99,
        epsilon: float | Schedule = 0.1,
        initial_q: float = 0.0,
    ) -> None:
        if not isinstance(representation, GridRepresentation):
            raise ValueError(
                f"representation={representation!r} is not valid; expected a "
                "GridRepresentation (trees batch in policies.batched_tree)"
            )
        seeds = list(seeds)
        if not seeds:
            raise ValueError("seeds=[] is not valid; expected one seed per learner")
        # QLearner checks every argument; one per seed also gives each its own Generator
        self._build(
            [
                QLearner(representation, n_actions, alpha, gamma, epsilon, seed, initial_q)
                for seed in seeds
            ]
        )

    def _build(self, learners: Sequence[QLearner]) -> None:
        grid = learners[0].representation
        assert isinstance(grid, GridRepresentation)
        self._build_common(learners)
        self.representation = grid
        self.n_features = len(grid.bins)
        # the grid's own (low, bins per unit, last bin, stride) per feature, as arrays
        low, scale, last, strides = zip(*grid._axes, strict=True)
        self._axes = (
            np.array(low, dtype=np.float64),
            np.array(scale, dtype=np.float64),
            np.array(last, dtype=np.int64),
            np.array(strides, dtype=np.int64),
        )
        self.q = np.stack([learner.table.to_array() for learner in learners])
        self._seen = np.zeros((len(learners), grid.size), dtype=np.bool_)
        for i, learner in enumerate(learners):
            rep = learner.representation
            assert isinstance(rep, GridRepresentation)
            self._seen[i, rep.visited_states()] = True
        self.visited = self._seen.sum(axis=1).astype(np.int64)

    # -- conversion ---------------------------------------------------------------------------

    @classmethod
    def from_learners(cls, learners: Sequence[QLearner]) -> BatchedGridLearners:
        """B ``QLearner`` s of one grid, gamma, schedules and action count as one batch (their
        states, counters and random streams are copied; the learners are not changed)."""
        learners = list(learners)
        if not learners:
            raise ValueError("learners=[] is not valid; expected at least one QLearner")
        first = learners[0].representation
        for i, learner in enumerate(learners):
            rep = learner.representation
            if not isinstance(rep, GridRepresentation) or not isinstance(first, GridRepresentation):
                raise ValueError(f"learners[{i}] is not a grid learner; only those batch here")
            if rep.bins != first.bins or rep.low != first.low or rep.high != first.high:
                raise ValueError(
                    f"learners[{i}] differs from learners[0] in its grid; a batch shares it"
                )
        cls._check_shared(learners, "grids")
        batch = cls.__new__(cls)
        batch._build(learners)
        batch._copy_generators(learners)
        return batch

    def learner(self, b: int) -> QLearner:
        """Learner b as an ordinary ``QLearner`` in exactly its batched state."""
        learner = self._bare(b)
        learner.table = QTable.from_array(self.q[b])
        return learner

    def save(self, b: int, path: str | os.PathLike[str], compress: bool = True) -> Path:
        """Write learner b to ``path`` (see :meth:`BatchedQLearners.save`)."""
        from policies.io import save

        return save(self._bare(b), path, compress, q=self.q[b])

    def _bare(self, b: int) -> QLearner:
        """Learner b with the grid's visited marks, counters and random stream; its table is
        the constructor's fresh one, not the batch's Q values (``self.q[b]``), which the caller
        sets or writes."""
        grid = self.representation
        rep = GridRepresentation(grid.bins, grid.low, grid.high)
        unused = QTable(1, 1)  # a grid's observe only marks the cell as visited
        for s in np.flatnonzero(self._seen[b]).tolist():
            rep.observe(s, (), 0, 0.0, 0.0, unused)
        return self._as_learner(b, rep)

    # -- states -------------------------------------------------------------------------------

    def cells(self, features: Any) -> IntArray:
        """The grid cell (state id) of each learner's feature point, (B, k) -> (B,)."""
        return _cells(self._features(features), *self._axes)

    states = cells

    def compiled_parts(self) -> tuple[bool, tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]]:
        """The grid's parts of the compiled lockstep loop (see :class:`BatchedQLearners`)."""
        nodes, notes = no_tree()
        return False, self._axes, nodes, notes
