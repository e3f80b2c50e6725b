"""B decision-tree Q-learners in lockstep: routing, Q tables and leaf records in arrays, and
Table I run by each learner's own :class:`~policies.dtb.TreeRepresentation`.

The AA+DTB methods spend almost all of their time between split checks: routing a point to its
leaf, the epsilon-greedy choice, the eq. 5 update and appending the update's record to the
leaf's buffer. :class:`BatchedTreeLearners` does those for B learners at once in compiled
kernels (and inside the compiled lockstep loop of :mod:`policies.lockstep`), over arrays that
mirror each tree: the nodes' split dimension, threshold and children, their visits and seen
marks, the Q rows, and a ring buffer of records per leaf. Every ``n_s`` visits of a leaf the
batch hands that leaf's records and the counters to the learner's ``TreeRepresentation``, which
runs its own check (the split rule is written once, there); if the tree split or merged, the
arrays are rebuilt from it.

It is the same learner as :class:`~policies.qlearner.QLearner` over the same tree: the same
uniforms in the same order, the same floating-point operations and the same records, so the
same checks see the same data and the trees make the same splits (tested against sequential
learners on the same transitions). :meth:`BatchedTreeLearners.learner` gives learner b back as
an ordinary ``QLearner`` (records, counters and random streams included), so saving, loading,
evaluation and the figures are unchanged.

Covered: the rules whose records are ``(features, action, delta-Q, target, episode)``, i.e. the
similarity rule (the literal Table I and its gate, calibration, ``split_dims`` and merge
variants) and the value rule on TD targets. Not covered (use
:class:`policies.lockstep.SequentialLearners`): the value rule's Monte Carlo and model targets,
which join returns or transitions after the update, and eligibility traces.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from policies._jit import njit
from policies.batched import BatchedQLearners, FloatArray, IntArray, no_grid
from policies.dtb import TreeRepresentation
from policies.qlearner import QLearner
from policies.representation import QTable

__all__ = ["BatchedTreeLearners"]

_FIRST_NODES = 64
"""Node capacity of the arrays to start with (doubled when a tree outgrows it)."""
_FIRST_SLOTS = 16
"""Record buffers per learner to start with (doubled when the leaves outgrow them)."""


@njit
def _leaves(
    features: FloatArray, dim: IntArray, thr: FloatArray, left: IntArray, right: IntArray
) -> IntArray:  # pragma: no cover - compiled; pinned to TreeRepresentation.index by a test
    """The leaf of every row of ``features`` (B, k) in tree b, as ``TreeRepresentation.index``:
    go left while ``x[dim] < threshold``."""
    out = np.empty(features.shape[0], dtype=np.int64)
    for b in range(features.shape[0]):
        n = 0
        d = dim[b, 0]
        while d >= 0:
            n = left[b, n] if features[b, d] < thr[b, n] else right[b, n]
            d = dim[b, n]
        out[b] = n
    return out


@njit
def _record(
    leaves: IntArray,
    features: FloatArray,
    actions: IntArray,
    dq: FloatArray,
    targets: FloatArray,
    active: NDArray[np.bool_],
    notes: tuple[IntArray, IntArray, IntArray, FloatArray, IntArray, IntArray, IntArray, int],
) -> bool:  # pragma: no cover - compiled; pinned to TreeRepresentation.observe by a test
    """``TreeRepresentation.observe`` for every active learner: tick the clock, append the
    update's record to the leaf's ring buffer, count the visit, and mark the leaf due (in
    ``due``) when its visits reach a multiple of ``n_s``; True if any learner is due."""
    visits, clock, episodes, rec, slot, count, due, n_s = notes
    k = features.shape[1]
    size = rec.shape[2]
    any_due = False
    for b in range(leaves.shape[0]):
        if not active[b]:
            continue
        clock[b] += 1
        s = leaves[b]
        buffer = slot[b, s]
        row = count[b, buffer] % size
        for d in range(k):
            rec[b, buffer, row, d] = features[b, d]
        rec[b, buffer, row, k] = actions[b]
        rec[b, buffer, row, k + 1] = dq[b]
        rec[b, buffer, row, k + 2] = targets[b]
        rec[b, buffer, row, k + 3] = episodes[b]
        count[b, buffer] += 1
        visits[b, s] += 1
        if visits[b, s] % n_s == 0:
            due[b] = s
            any_due = True
    return any_due


def _grown(array: np.ndarray, axis: int, size: int, fill: Any) -> np.ndarray:
    """``array`` enlarged to ``size`` along ``axis``, the new part filled with ``fill``."""
    shape = list(array.shape)
    shape[axis] = size - array.shape[axis]
    return np.concatenate([array, np.full(shape, fill, dtype=array.dtype)], axis=axis)


class BatchedTreeLearners(BatchedQLearners):
    """B epsilon-greedy Q-learners over B decision trees, acting and learning in one call each.

    Args:
        learners: B ``QLearner`` s over :class:`~policies.dtb.TreeRepresentation` s with the
            same tree parameters (except the seed), actions, gamma and schedules. Their trees,
            tables, counters and random streams are copied; the learners are not changed.

    Attributes: those of :class:`~policies.batched.BatchedQLearners`; ``q`` is
    (B, node capacity, actions), rows past a tree's nodes unused.
    """

    def __init__(self, learners: Sequence[QLearner]) -> None:
        learners = list(learners)
        if not learners:
            raise ValueError("learners=[] is not valid; expected at least one QLearner")
        params = None
        for i, learner in enumerate(learners):
            tree = learner.representation
            if not isinstance(tree, TreeRepresentation):
                raise ValueError(
                    f"learners[{i}] is not a tree learner; grids batch in BatchedGridLearners"
                )
            if tree.wants_transitions:
                raise ValueError(
                    f"learners[{i}]'s tree joins returns or transitions after the update "
                    f"(split_rule={tree.split_rule!r}, value_target={tree.value_target!r}); "
                    "train it with policies.lockstep.SequentialLearners"
                )
            mine = {**tree.params(), "seed": None}
            if params is not None and mine != params:
                raise ValueError(
                    f"learners[{i}]'s tree parameters differ from learners[0]'s; a batch "
                    "shares them (only the seeds may differ)"
                )
            params = mine
        self._check_shared(learners, "trees")
        self._build(learners)

    @classmethod
    def from_learners(cls, learners: Sequence[QLearner]) -> BatchedTreeLearners:
        """The same as the constructor (for symmetry with ``BatchedGridLearners``)."""
        return cls(learners)

    def _build(self, learners: Sequence[QLearner]) -> None:
        self._build_common(learners)
        self._copy_generators(learners)
        # the batch's own trees: copies without records (the records live in the rings)
        self._trees = [
            TreeRepresentation.from_dict(
                learner.representation.to_dict(),  # type: ignore[attr-defined]
                None,
                learner.representation.rng_state,  # type: ignore[attr-defined]
            )
            for learner in learners
        ]
        first = self._trees[0]
        self.n_features = first.n_features
        self._n_s = first.n_s
        b = len(learners)
        nodes = max(tree.nodes_created for tree in self._trees)
        capacity = _FIRST_NODES
        while capacity < nodes:
            capacity *= 2
        self._dim = np.full((b, capacity), -1, dtype=np.int64)
        self._thr = np.full((b, capacity), np.nan)
        self._left = np.full((b, capacity), -1, dtype=np.int64)
        self._right = np.full((b, capacity), -1, dtype=np.int64)
        self._visits = np.zeros((b, capacity), dtype=np.int64)
        self._seen = np.zeros((b, capacity), dtype=np.bool_)
        self._slot = np.full((b, capacity), -1, dtype=np.int64)
        self.q = np.zeros((b, capacity, self.n_actions))
        self.visited = np.zeros(b, dtype=np.int64)
        self._clock = np.zeros(b, dtype=np.int64)
        self._tree_episodes = np.zeros(b, dtype=np.int64)
        self._due = np.full(b, -1, dtype=np.int64)
        slots = _FIRST_SLOTS
        while slots < max(tree.leaves for tree in self._trees):
            slots *= 2
        width = self.n_features + 4
        self._rec = np.zeros((b, slots, first.buffer_size, width))
        self._count = np.zeros((b, slots), dtype=np.int64)
        self._free: list[list[int]] = [[] for _ in range(b)]
        self._next_slot = np.zeros(b, dtype=np.int64)
        for i, learner in enumerate(learners):
            tree = self._trees[i]
            self._clock[i], _, _, _, self._tree_episodes[i] = tree.counters()
            self._mirror(i, learner.table)
            source = learner.representation
            assert isinstance(source, TreeRepresentation)
            for node in range(tree.nodes_created):
                if self._slot[i, node] >= 0:
                    rows = source.records(node)
                    buffer = self._slot[i, node]
                    self._rec[i, buffer, : len(rows)] = rows
                    self._count[i, buffer] = len(rows)

    # -- the arrays and the trees -------------------------------------------------------------

    def _grow_nodes(self, nodes: int) -> None:
        capacity = self._dim.shape[1]
        while capacity < nodes:
            capacity *= 2
        for name, fill in (
            ("_dim", -1),
            ("_thr", np.nan),
            ("_left", -1),
            ("_right", -1),
            ("_visits", 0),
            ("_seen", False),
            ("_slot", -1),
        ):
            setattr(self, name, _grown(getattr(self, name), 1, capacity, fill))
        self.q = _grown(self.q, 1, capacity, 0.0)

    def _take_slot(self, b: int) -> int:
        """A free record buffer of learner b (emptied), growing the pool when all are used."""
        if self._free[b]:
            buffer = self._free[b].pop()
        else:
            buffer = int(self._next_slot[b])
            self._next_slot[b] += 1
            if buffer >= self._rec.shape[1]:
                size = 2 * self._rec.shape[1]
                self._rec = _grown(self._rec, 1, size, 0.0)
                self._count = _grown(self._count, 1, size, 0)
        self._count[b, buffer] = 0
        return buffer

    def _mirror(self, b: int, table: QTable) -> None:
        """Rebuild learner b's arrays from its tree and ``table`` (after a split or merge)."""
        tree = self._trees[b]
        dim, thr, left, right = tree.routing()
        n = len(dim)
        if n > self._dim.shape[1]:
            self._grow_nodes(n)
        self._dim[b, :n] = dim
        self._thr[b, :n] = thr
        self._left[b, :n] = left
        self._right[b, :n] = right
        _, visits, seen, visited, _ = tree.counters()
        self._visits[b, :n] = visits
        self._seen[b, :n] = seen
        self.visited[b] = visited
        self.q[b, :n] = table.to_array()
        for node in range(n):
            buffered = tree.buffered(node)
            buffer = int(self._slot[b, node])
            if buffered and buffer < 0:
                self._slot[b, node] = self._take_slot(b)
            elif not buffered and buffer >= 0:
                self._free[b].append(buffer)
                self._slot[b, node] = -1

    def _records(self, b: int, node: int) -> NDArray[np.float64]:
        """Learner b's buffered records of leaf ``node``, oldest first (as the tree's deque)."""
        buffer = self._slot[b, node]
        count = int(self._count[b, buffer])
        size = self._rec.shape[2]
        rows = self._rec[b, buffer]
        if count <= size:
            return rows[:count].copy()
        head = count % size
        return np.concatenate([rows[head:], rows[:head]])

    def _sync_tree(self, b: int) -> TreeRepresentation:
        """Learner b's tree with the counters the arrays hold."""
        tree = self._trees[b]
        n = tree.nodes_created
        tree.set_counters(
            int(self._clock[b]),
            self._visits[b, :n].tolist(),
            self._seen[b, :n].tolist(),
            int(self.visited[b]),
            int(self._tree_episodes[b]),
        )
        return tree

    def _check(self, b: int, leaf: int) -> None:
        """Table I on learner b's ``leaf`` by its tree; the arrays follow a split or merge."""
        tree = self._sync_tree(b)
        n = tree.nodes_created
        table = QTable.from_array(self.q[b, :n])
        merges = len(tree.merges)
        tree.check(leaf, table, self._records(b, leaf))
        if tree.nodes_created != n or len(tree.merges) != merges:
            self._mirror(b, table)

    def settle(self) -> None:
        """Run the split checks that came due (the compiled loop returns to Python for them)."""
        for b in np.flatnonzero(self._due >= 0).tolist():
            leaf = int(self._due[b])
            self._due[b] = -1
            self._check(b, leaf)

    # -- conversion ---------------------------------------------------------------------------

    def tree(self, b: int) -> TreeRepresentation:
        """Learner b's tree (structure, splits and counters current; its record buffers are
        filled only by :meth:`learner`). Read it, do not change it."""
        return self._sync_tree(b)

    def learner(self, b: int) -> QLearner:
        """Learner b as an ordinary ``QLearner`` in exactly its batched state (tree with its
        records, Q table, counters, schedule values, Generators and unconsumed uniforms)."""
        tree = self._sync_tree(b)
        width = self.n_features + 4
        records = [
            self._records(b, node) if self._slot[b, node] >= 0 else np.zeros((0, width))
            for node in range(tree.nodes_created)
        ]
        return self._learner(b, records)

    def save(self, b: int, path: str | os.PathLike[str], compress: bool = True) -> Path:
        """Write learner b to ``path`` (see ``BatchedQLearners.save``): its tree without
        buffers, and the records straight from the rings."""
        from policies.io import save

        tree = self._sync_tree(b)
        records = {n: self._records(b, n) for n in tree.leaf_ids() if self._slot[b, n] >= 0}
        learner = self._learner(b, None)
        return save(learner, path, compress, q=self.q[b, : tree.nodes_created], records=records)

    def _learner(self, b: int, records: list[np.ndarray] | None) -> QLearner:
        """Learner b over a copy of its tree holding ``records`` (None: empty buffers)."""
        tree = self._trees[b]
        rep = TreeRepresentation.from_dict(tree.to_dict(), records, tree.rng_state)
        learner = self._as_learner(b, rep)
        learner.table = QTable.from_array(self.q[b, : tree.nodes_created])
        return learner

    # -- states -------------------------------------------------------------------------------

    def states(self, features: Any) -> IntArray:
        """The leaf (state id) of each learner's feature point in its tree, (B, k) -> (B,)."""
        return _leaves(self._features(features), self._dim, self._thr, self._left, self._right)

    leaves = states

    def _notes(self) -> tuple[Any, ...]:
        return (
            self._visits,
            self._clock,
            self._tree_episodes,
            self._rec,
            self._slot,
            self._count,
            self._due,
            self._n_s,
        )

    def compiled_parts(self) -> tuple[bool, tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]]:
        """The trees' parts of the compiled lockstep loop (see ``BatchedQLearners``); the
        arrays change when a tree grows, so ask again after :meth:`settle`."""
        nodes = (self._dim, self._thr, self._left, self._right)
        return True, no_grid(), nodes, self._notes()

    def _observed(
        self,
        features: FloatArray,
        states: IntArray,
        actions: IntArray,
        dq: FloatArray,
        targets: FloatArray,
        mask: NDArray[np.bool_],
    ) -> None:
        """Record every update in its leaf and run the checks that came due."""
        if _record(states, features, actions, dq, targets, mask, self._notes()):
            self.settle()

    def end_episode(self, mask: Any) -> None:
        """The learners where ``mask`` (B,) is True ended an episode (their trees number the
        next records with the next episode)."""
        mask = np.asarray(mask, dtype=np.bool_)
        super().end_episode(mask)
        self._tree_episodes += mask
