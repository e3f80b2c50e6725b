"""The decision-tree-based (DTB) state representation of the paper (Section III-C, Table I).

The tree starts as one state (the root, covering the whole feature box) and grows by splitting
leaves. Each leaf keeps a ring buffer of its most recent ``(features, action, delta-Q, target)``
records, fed by the learner after every Q update (``delta-Q`` = alpha times the TD error). Every
``n_s`` visits of a leaf, Table I runs on that leaf:

1. propose ``n_thresholds`` thresholds evenly inside the leaf's own range in each splittable
   dimension (``low + (high - low) k / (K + 1)``, ``k = 1..K``);
2. for each threshold and each action with at least ``min_records`` records on both sides, draw
   equal-size samples D1, D2 (``min(sample_size, n_below, n_above)`` records each, without
   replacement, from the tree's own Generator) and compute M (eq. 8, histogram intersection over
   ``histogram_bins`` bins); the threshold's M is the lowest over actions;
3. split at the threshold of lowest M if it is below ``m_o``. From then on points below the
   threshold route to the left child and the others to the right child; both children inherit
   the parent's range (cut at the threshold) and its Q row, and start with empty buffers and
   zero visits (the parent's records are dropped: they were made under the parent's values).

docs/design.md ("DTB: the literal reading of Table I") records that this literal reading
always over-splits: the dynamics are nearly deterministic, so delta-Q varies smoothly inside any
leaf and some threshold always separates it. The variants below are therefore offered, all off
by default:

- ``policy_gate_z``: the *significant policy gate*. A candidate may split only if each side's own
  greedy action (argmax of the mean TD target over that side's records) beats the other side's
  by a Welch z above ``policy_gate_z``, with at least ``gate_min_records`` records per action and
  side. M then only picks the location (the passing candidate of lowest M, among those where
  M is defined); ``m_o`` is not applied.
- ``m_o_permutations``: calibrate M_o at every check as the ``m_o_percentile`` percentile of the
  null distribution of the minimum M, obtained by permuting the delta-Q values among the records
  of each action (breaking the link with the features); replaces ``m_o``.
- ``split_dims``: the dimensions that may be split (e.g. ``(1, 2)`` forbids d1).
- ``merge_siblings``: at a leaf's check, if its sibling is also a leaf, both have had at least
  ``n_s`` visits since they were created and their greedy action sets agree, merge them back
  into the parent (Q row: visit-weighted mean, so the greedy policy is unchanged).
- ``split_rule="value"``: the *value-of-split* criterion of :mod:`policies.value_split` instead
  of eq. 8. A candidate qualifies where the two sides' best actions differ; the leaf splits at
  the qualifying candidate of largest gain (record-weighted return improvement of acting by side
  over the leaf's best action) if the gain exceeds ``value_delta``, its z exceeds ``value_z``
  and the gain times the leaf's share of all visits exceeds ``value_cost`` (a cost per leaf, in
  return units per step of the whole policy, that stops refinement where few visits land).
  ``value_target="mc"`` (default) judges on Monte Carlo returns-to-go, joined when the episode
  ends (``end_episode``, or a terminal step; truncated episodes bootstrap their tail with the
  learner's value of the last state), clustered by episode; ``"td"`` on the one-step TD targets,
  as independent records. ``value_honest`` chooses the best actions on the records of even
  episodes and measures gain and z on the odd ones.
- ``max_nodes`` / ``max_depth``: guards; no split that would exceed them. Off by default here; the
  benchmark sets a 1,023-node guard (docs/design.md, "Decided defaults").

Nodes are stored in flat Python lists (state id = node id) so that routing a point to its leaf
is a short loop of list look-ups (about 0.3 us at depth 5 and 0.6 us at depth 10). One check
costs about 2 ms with the defaults (vectorised over candidates), i.e. about 2 us per update at
``n_s = 1000``; ``m_o_permutations = P`` multiplies that by ``1 + P``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from policies.representation import QTable
from policies.similarity import min_similarity_over_actions, policy_gate
from policies.tabular import DEFAULT_HIGH, DEFAULT_LOW, _check_box
from policies.value_split import model_value_of_split, value_of_split

LEAF = -1
"""``dim`` of a node that is a leaf in use."""
REMOVED = -2
"""``dim`` of a node merged back into its parent (no longer in the tree)."""
RECORD_EXTRA = 4
"""Columns of a record after the features: action, delta-Q, target, episode."""
VALUE_TARGETS = ("mc", "td", "model")
"""What the value rule judges on: Monte Carlo returns, TD targets, or the leaf's transitions."""
MAX_PENDING = 100_000
"""Monte Carlo mode: steps kept before their returns are joined without an episode end."""


@dataclass(frozen=True)
class SplitEvent:
    """One split of a leaf.

    Attributes:
        visit: number of updates the tree had observed when it split (its global clock).
        node: id of the leaf that split (now an internal node).
        dim: feature dimension of the threshold (0 d1, 1 d2, 2 theta for herding).
        threshold: the threshold, in that feature's unit; left child: ``x[dim] < threshold``.
        m: the similarity M (eq. 8) of the chosen candidate (``None`` for a hand split).
        m_o: the threshold M had to beat (``m_o``, or the calibrated one; ``None`` with the
            policy gate and for a hand split). ``None`` rather than NaN keeps the events
            comparable and strict JSON.
        left, right: ids of the two children.
        depth: depth of the children (root: 0).
        gain, z: with ``split_rule="value"``, the chosen candidate's gain (return units per
            visit of the leaf) and its z; ``None`` otherwise.
    """

    visit: int
    node: int
    dim: int
    threshold: float
    m: float | None
    m_o: float | None
    left: int
    right: int
    depth: int
    gain: float | None = None
    z: float | None = None


@dataclass(frozen=True)
class MergeEvent:
    """Two sibling leaves merged back into their parent (``merge_siblings``).

    Attributes:
        visit: the tree's global clock at the merge.
        node: id of the parent, a leaf again.
        left, right: ids of the removed children.
    """

    visit: int
    node: int
    left: int
    right: int


def _positive_int(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}={value!r} is not valid; expected an integer >= {minimum}")
    return int(value)


def _number(name: str, value: Any, lo: float, hi: float, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ValueError(f"{name}={value!r} is not valid; expected {what}")
    return float(value)


class TreeRepresentation:
    """A decision tree over feature space whose leaves are the learner's states (Table I).

    Args:
        low, high: the feature box of the root (default ``(0, 0, -pi)`` to ``(6.4, 6.4, pi)``:
            d1, d2 in metres, theta in radians). Points outside it still route to a leaf.
        n_s: visits of a leaf between split checks (decided default: 1000).
        m_o: split when the lowest M is below this (decided default: 0.05), in [0, 1].
        n_thresholds: candidate thresholds per dimension, evenly inside the leaf's range (15).
        sample_size: size of D1 and D2 (50).
        histogram_bins: bins of the eq. 8 histograms, over the pooled range of D1 and D2 (10).
        min_records: fewest records of an action on each side for its M to count (30).
        buffer_size: records kept per leaf, a ring buffer of the latest ones (1000).
        seed: seed of the tree's own Generator (sampling D1, D2 and permutations).
        split_dims: dimensions that may be split (default: all).
        policy_gate_z: Welch z margin of the significant policy gate (default ``None``: off).
        gate_min_records: fewest records per action and side for the gate (10).
        m_o_permutations: permutations for calibrating M_o (default 0: off, use ``m_o``).
        m_o_percentile: percentile of the null minimum M used as M_o (5).
        merge_siblings: merge sibling leaves whose greedy actions agree (default False).
        max_nodes: never create more nodes than this (default ``None``: no guard).
        max_depth: never split a leaf at this depth (default ``None``: no guard).
        split_rule: ``"similarity"`` (eq. 8, the paper's; default) or ``"value"``.
        value_target: ``"mc"`` (Monte Carlo returns-to-go; default) or ``"td"`` (TD targets).
        value_delta: least gain per visit of the leaf (return units) for a value split (0).
        value_z: least z of the gain for a value split (3).
        value_cost: least gain times the leaf's share of all visits for a value split (0).
        value_honest: choose the sides' actions and measure their gain on disjoint halves of
            the records (True).
        value_min_records: fewest records of an action on a side (in each half) for the value
            rule to use it (10). The value rule needs a larger ``buffer_size`` than eq. 8: the
            non-greedy actions get only epsilon / n_actions of a leaf's records.
        value_init_children: ``"model"`` target only: children start from their side's action
            values in the split's sub-MDP instead of the parent's row (a departure from Table
            I; actions with too few records get the side's lowest value). Default False.
    """

    def __init__(
        self,
        low: Sequence[float] = DEFAULT_LOW,
        high: Sequence[float] = DEFAULT_HIGH,
        n_s: int = 1000,
        m_o: float = 0.05,
        n_thresholds: int = 15,
        sample_size: int = 50,
        histogram_bins: int = 10,
        min_records: int = 30,
        buffer_size: int = 1000,
        seed: int | None = None,
        split_dims: Sequence[int] | None = None,
        policy_gate_z: float | None = None,
        gate_min_records: int = 10,
        m_o_permutations: int = 0,
        m_o_percentile: float = 5.0,
        merge_siblings: bool = False,
        max_nodes: int | None = None,
        max_depth: int | None = None,
        split_rule: str = "similarity",
        value_target: str = "mc",
        value_delta: float = 0.0,
        value_z: float = 3.0,
        value_cost: float = 0.0,
        value_honest: bool = True,
        value_min_records: int = 10,
        value_init_children: bool = False,
    ) -> None:
        if len(tuple(low)) == 0:
            raise ValueError(f"low={low!r} is not valid; expected at least one feature")
        self.low, self.high = _check_box(low, high, len(tuple(low)))
        k = len(self.low)
        self.n_s = _positive_int("n_s", n_s)
        self.m_o = _number("m_o", m_o, 0.0, 1.0, "a similarity threshold in [0, 1]")
        self.n_thresholds = _positive_int("n_thresholds", n_thresholds)
        self.sample_size = _positive_int("sample_size", sample_size)
        self.histogram_bins = _positive_int("histogram_bins", histogram_bins)
        self.min_records = _positive_int("min_records", min_records)
        self.buffer_size = _positive_int("buffer_size", buffer_size)
        if self.buffer_size < 2 * self.min_records:
            raise ValueError(
                f"buffer_size={buffer_size!r} is not valid; expected >= 2 * min_records "
                f"= {2 * self.min_records} (else no leaf can ever split)"
            )
        if seed is not None:
            seed = _positive_int("seed", seed, minimum=0)
        self.seed = seed
        dims = tuple(range(k)) if split_dims is None else tuple(split_dims)
        if (
            not dims
            or len(set(dims)) != len(dims)
            or any(isinstance(d, bool) or not isinstance(d, (int, np.integer)) for d in dims)
            or any(not 0 <= d < k for d in dims)
        ):
            raise ValueError(
                f"split_dims={split_dims!r} is not valid; expected distinct dimensions in [0, {k})"
            )
        self.split_dims = tuple(int(d) for d in dims)
        if policy_gate_z is not None:
            policy_gate_z = _number(
                "policy_gate_z", policy_gate_z, 0.0, math.inf, "a margin >= 0 or None"
            )
        self.policy_gate_z = policy_gate_z
        self.gate_min_records = _positive_int("gate_min_records", gate_min_records, minimum=2)
        self.m_o_permutations = _positive_int("m_o_permutations", m_o_permutations, minimum=0)
        if self.m_o_permutations and policy_gate_z is not None:
            raise ValueError(
                f"m_o_permutations={m_o_permutations!r} is not valid with policy_gate_z="
                f"{policy_gate_z!r}; the gate does not use M_o, so choose one of the two"
            )
        self.m_o_percentile = _number(
            "m_o_percentile", m_o_percentile, 0.0, 100.0, "a percentile in [0, 100]"
        )
        if not isinstance(merge_siblings, bool):
            raise ValueError(f"merge_siblings={merge_siblings!r} is not valid; expected a bool")
        self.merge_siblings = merge_siblings
        if max_nodes is not None:
            max_nodes = _positive_int("max_nodes", max_nodes)
        self.max_nodes = max_nodes
        if max_depth is not None:
            max_depth = _positive_int("max_depth", max_depth, minimum=0)
        self.max_depth = max_depth
        if split_rule not in ("similarity", "value"):
            raise ValueError(
                f"split_rule={split_rule!r} is not valid; expected 'similarity' or 'value'"
            )
        if split_rule == "value" and (policy_gate_z is not None or self.m_o_permutations):
            raise ValueError(
                f"split_rule={split_rule!r} is not valid with policy_gate_z or m_o_permutations "
                "(options of the similarity rule); choose one rule"
            )
        self.split_rule = split_rule
        if value_target not in VALUE_TARGETS:
            raise ValueError(
                f"value_target={value_target!r} is not valid; expected one of {VALUE_TARGETS}"
            )
        self.value_target = value_target
        self.value_delta = _number("value_delta", value_delta, 0.0, math.inf, "a number >= 0")
        self.value_z = _number("value_z", value_z, 0.0, math.inf, "a number >= 0")
        self.value_cost = _number("value_cost", value_cost, 0.0, math.inf, "a number >= 0")
        if not isinstance(value_honest, bool):
            raise ValueError(f"value_honest={value_honest!r} is not valid; expected a bool")
        self.value_honest = value_honest
        self.value_min_records = _positive_int("value_min_records", value_min_records, minimum=2)
        if not isinstance(value_init_children, bool):
            raise ValueError(
                f"value_init_children={value_init_children!r} is not valid; expected a bool"
            )
        self.value_init_children = value_init_children
        self._monte_carlo = split_rule == "value" and value_target == "mc"
        self._model_based = split_rule == "value" and value_target == "model"
        self._last: tuple[int, tuple[float, ...]] = (0, ())

        self._rng = np.random.default_rng(seed)
        # Flat per-node storage; node id = state id = Q-table row.
        self._dim: list[int] = []
        self._thr: list[float] = []
        self._left: list[int] = []
        self._right: list[int] = []
        self._parent: list[int] = []
        self._depth: list[int] = []
        self._lo: list[tuple[float, ...]] = []
        self._hi: list[tuple[float, ...]] = []
        self._visits: list[int] = []
        self._created: list[int] = []
        self._records: list[deque[tuple[float, ...]] | None] = []
        self._seen: list[bool] = []
        self._clock = 0
        self._leaves = 0
        self._visited = 0
        self._tree_depth = 0
        self._checks = 0
        self._splits: list[SplitEvent] = []
        self._merges: list[MergeEvent] = []
        self._episodes = 0
        self._gamma = 0.99
        # Monte Carlo mode: this episode's (features..., action, delta-Q, reward, bootstrap)
        self._pending: list[list[float]] = []
        self._new_node(parent=-1, depth=0, lo=self.low, hi=self.high)

    # -- the protocol ---------------------------------------------------------------------------

    @property
    def size(self) -> int:
        """State ids allocated: every node ever created."""
        return len(self._dim)

    @property
    def n_states(self) -> int:
        """States in use: the leaves."""
        return self._leaves

    @property
    def visited(self) -> int:
        """Distinct leaves ever updated, including leaves that have split since."""
        return self._visited

    @property
    def n_features(self) -> int:
        """Length of a feature point."""
        return len(self.low)

    def index(self, features: Sequence[float]) -> int:
        """The leaf (state id) of a feature point: go left while ``x[dim] < threshold``."""
        dim = self._dim
        thr = self._thr
        left = self._left
        right = self._right
        n = 0
        d = dim[0]
        while d >= 0:
            n = left[n] if features[d] < thr[n] else right[n]
            d = dim[n]
        return n

    leaf = index

    def observe(
        self,
        state: int,
        features: Sequence[float],
        action: int,
        delta_q: float,
        target: float,
        table: QTable,
    ) -> None:
        """Record one update of leaf ``state`` and run Table I every ``n_s`` visits.

        ``state`` must be the leaf of ``features`` (the learner passes the index it updated) and
        ``table`` the Q table whose rows this tree numbers: a split appends the children's rows.
        """
        self._clock += 1
        if not self._seen[state]:
            self._seen[state] = True
            self._visited += 1
        if self._monte_carlo:
            # joined with the return-to-go when the episode ends; the reward comes next
            self._pending.append([*features, action, delta_q, target, math.nan])
        elif self._model_based:
            # completed by observe_transition (reward, next point), called next
            self._last = (state, (*features, action, delta_q, target, self._episodes))
        else:
            records = self._records[state]
            records.append((*features, action, delta_q, target, self._episodes))  # type: ignore[union-attr]
        v = self._visits[state] + 1
        self._visits[state] = v
        if v % self.n_s == 0:
            self._check(state, table)

    @property
    def wants_transitions(self) -> bool:
        """True when the learner must call :meth:`observe_transition` after every
        :meth:`observe` (the ``"mc"`` and ``"model"`` targets of ``split_rule="value"``)."""
        return self._monte_carlo or self._model_based

    def observe_transition(
        self, reward: float, next_features: Sequence[float], gamma: float, terminated: bool
    ) -> None:
        """The reward, next point and discount of the update just observed.

        ``"model"``: completes the record of that update. ``"mc"``: a terminal step ends the
        episode's returns at once; otherwise they are joined at :meth:`end_episode`
        (:data:`MAX_PENDING` steps without an episode end are joined as if the episode had been
        truncated there).
        """
        self._gamma = float(gamma)
        if self._model_based:
            state, row = self._last
            nxt = tuple(float(v) for v in next_features)
            buf = self._records[state]
            if buf is not None:
                buf.append((*row, float(reward), float(terminated), *nxt))
            return
        if not self._monte_carlo or not self._pending:
            return
        self._pending[-1][-1] = float(reward)
        if terminated or len(self._pending) >= MAX_PENDING:
            self._join_returns()

    def end_episode(self) -> None:
        """An episode ended: join its Monte Carlo returns and start the next episode's records."""
        self._join_returns()
        self._episodes += 1

    def _join_returns(self) -> None:
        """Give every step of the episode so far its discounted return-to-go and file it in the
        leaf it routes to now; the last step's TD target bootstraps the tail."""
        pending = self._pending
        if not pending:
            return
        k = self.n_features
        gamma = self._gamma
        returns = [0.0] * len(pending)
        g = 0.0
        for t in range(len(pending) - 1, -1, -1):
            row = pending[t]
            reward = row[k + 3]
            if t == len(pending) - 1 or math.isnan(reward):
                g = row[k + 2]  # r + gamma max Q(s'), or r on a terminal step
            else:
                g = reward + gamma * g
            returns[t] = g
        for row, g in zip(pending, returns, strict=True):
            point = row[:k]
            buf = self._records[self.index(point)]
            buf.append((*point, row[k], row[k + 1], g, self._episodes))  # type: ignore[union-attr]
        self._pending = []

    # -- tree facts -----------------------------------------------------------------------------

    @property
    def leaves(self) -> int:
        """Number of leaves in use (the states the learner sees)."""
        return self._leaves

    @property
    def nodes_created(self) -> int:
        """Nodes ever created, the root included (merged-away nodes still count)."""
        return len(self._dim)

    @property
    def depth(self) -> int:
        """Depth of the deepest leaf in use (a lone root: 0)."""
        return self._tree_depth

    @property
    def splits(self) -> list[SplitEvent]:
        """The split events, in order."""
        return list(self._splits)

    @property
    def merges(self) -> list[MergeEvent]:
        """The merge events (only with ``merge_siblings``), in order."""
        return list(self._merges)

    @property
    def clock(self) -> int:
        """Updates observed so far."""
        return self._clock

    @property
    def checks(self) -> int:
        """Split checks run so far (Table I executions)."""
        return self._checks

    def leaf_ids(self) -> list[int]:
        """Ids of the leaves in use, ascending."""
        return [n for n, d in enumerate(self._dim) if d == LEAF]

    def bounds(self, node: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``(low, high)`` corners of a node's range (left-closed, right-open)."""
        if not 0 <= node < len(self._dim):
            raise ValueError(f"node={node!r} is not valid; expected 0 <= node < {len(self._dim)}")
        return self._lo[node], self._hi[node]

    def path(self, features: Sequence[float]) -> list[int]:
        """Node ids from the root to the leaf of ``features``."""
        n = 0
        out = [0]
        while self._dim[n] >= 0:
            n = self._left[n] if features[self._dim[n]] < self._thr[n] else self._right[n]
            out.append(n)
        return out

    def records(self, node: int) -> np.ndarray:
        """A leaf's buffered records as an array ``(n, n_features + 4)``.

        Columns: the features, the action, delta-Q, the TD target (with ``split_rule="value"``
        and ``value_target="mc"``: the Monte Carlo return-to-go instead), the episode number.
        Empty for internal nodes.
        """
        buf = self._records[node]
        width = self.n_features + RECORD_EXTRA
        if self._model_based:
            width += self.n_features + 2
        if not buf:
            return np.zeros((0, width))
        return np.array(buf, dtype=np.float64).reshape(len(buf), width)

    def stats(self) -> dict[str, int]:
        """Leaves in use, nodes created, depth, visited, splits, merges and checks."""
        return {
            "states": self._leaves,
            "visited": self._visited,
            "leaves": self._leaves,
            "nodes_created": len(self._dim),
            "depth": self._tree_depth,
            "splits": len(self._splits),
            "merges": len(self._merges),
            "checks": self._checks,
        }

    def params(self) -> dict[str, Any]:
        """The constructor arguments as plain data."""
        return {
            "low": list(self.low),
            "high": list(self.high),
            "n_s": self.n_s,
            "m_o": self.m_o,
            "n_thresholds": self.n_thresholds,
            "sample_size": self.sample_size,
            "histogram_bins": self.histogram_bins,
            "min_records": self.min_records,
            "buffer_size": self.buffer_size,
            "seed": self.seed,
            "split_dims": list(self.split_dims),
            "policy_gate_z": self.policy_gate_z,
            "gate_min_records": self.gate_min_records,
            "m_o_permutations": self.m_o_permutations,
            "m_o_percentile": self.m_o_percentile,
            "merge_siblings": self.merge_siblings,
            "max_nodes": self.max_nodes,
            "max_depth": self.max_depth,
            "split_rule": self.split_rule,
            "value_target": self.value_target,
            "value_delta": self.value_delta,
            "value_z": self.value_z,
            "value_cost": self.value_cost,
            "value_honest": self.value_honest,
            "value_min_records": self.value_min_records,
            "value_init_children": self.value_init_children,
        }

    def to_dict(self) -> dict[str, Any]:
        """The tree as plain data (JSON-able), for plots and for :func:`policies.save`.

        Keys: ``"type"``, ``"params"`` (constructor arguments), ``"nodes"`` (one dict per node
        id: ``id, parent, depth, kind`` (``"leaf"``, ``"split"`` or ``"removed"``), ``dim``,
        ``threshold`` (``None`` unless split), ``left``, ``right``, ``low``, ``high``,
        ``visits`` (since it became a leaf), ``created`` (clock at creation), ``seen``),
        ``"leaves"`` (ids in use), ``"splits"`` and ``"merges"`` (event dicts), and the counters
        ``clock``, ``checks``, ``visited``, ``depth``. Buffered records are not included (see
        :meth:`records`).
        """
        kinds = {LEAF: "leaf", REMOVED: "removed"}
        nodes = []
        for n, d in enumerate(self._dim):
            nodes.append(
                {
                    "id": n,
                    "parent": self._parent[n],
                    "depth": self._depth[n],
                    "kind": kinds.get(d, "split"),
                    "dim": d if d >= 0 else None,
                    "threshold": self._thr[n] if d >= 0 else None,
                    "left": self._left[n],
                    "right": self._right[n],
                    "low": list(self._lo[n]),
                    "high": list(self._hi[n]),
                    "visits": self._visits[n],
                    "created": self._created[n],
                    "seen": self._seen[n],
                }
            )
        return {
            "type": "TreeRepresentation",
            "params": self.params(),
            "nodes": nodes,
            "leaves": self.leaf_ids(),
            "splits": [asdict(e) for e in self._splits],
            "merges": [asdict(e) for e in self._merges],
            "clock": self._clock,
            "checks": self._checks,
            "visited": self._visited,
            "depth": self._tree_depth,
            "episodes": self._episodes,
            "pending": [list(row) for row in self._pending],
            "gamma": self._gamma,
        }

    @classmethod
    def from_dict(
        cls,
        data: dict[str, Any],
        records: Sequence[np.ndarray] | None = None,
        rng_state: dict[str, Any] | None = None,
    ) -> TreeRepresentation:
        """Rebuild a tree from :meth:`to_dict` output.

        Args:
            data: the plain data.
            records: per node, the array of :meth:`records` (restores the leaves' buffers);
                ``None`` leaves them empty.
            rng_state: ``Generator.bit_generator.state`` to restore (``None``: fresh from seed).
        """
        tree = cls(**data["params"])
        nodes = data["nodes"]
        if [nd["id"] for nd in nodes] != list(range(len(nodes))) or not nodes:
            raise ValueError("tree data has missing or unordered node ids")
        codes = {"leaf": LEAF, "removed": REMOVED}
        for attr in (
            "_dim",
            "_thr",
            "_left",
            "_right",
            "_parent",
            "_depth",
            "_lo",
            "_hi",
            "_visits",
            "_created",
            "_records",
            "_seen",
        ):
            getattr(tree, attr).clear()
        for nd in nodes:
            kind = nd["kind"]
            d = codes[kind] if kind in codes else int(nd["dim"])
            tree._dim.append(d)
            tree._thr.append(float(nd["threshold"]) if d >= 0 else math.nan)
            tree._left.append(int(nd["left"]))
            tree._right.append(int(nd["right"]))
            tree._parent.append(int(nd["parent"]))
            tree._depth.append(int(nd["depth"]))
            tree._lo.append(tuple(float(v) for v in nd["low"]))
            tree._hi.append(tuple(float(v) for v in nd["high"]))
            tree._visits.append(int(nd["visits"]))
            tree._created.append(int(nd["created"]))
            tree._seen.append(bool(nd["seen"]))
            tree._records.append(deque(maxlen=tree.buffer_size) if d == LEAF else None)
        if records is not None:
            if len(records) != len(nodes):
                raise ValueError(f"got {len(records)} record arrays for {len(nodes)} nodes")
            for n, arr in enumerate(records):
                buf = tree._records[n]
                if buf is None:
                    continue
                k = tree.n_features
                rows = np.asarray(arr, dtype=np.float64)
                if rows.size == 0:
                    continue
                widths = (2 * k + RECORD_EXTRA + 2,) if tree._model_based else (k + 3, k + 4)
                if rows.ndim != 2 or rows.shape[1] not in widths:
                    raise ValueError(
                        f"records of node {n} have shape {rows.shape}; expected (n, w) with w "
                        f"in {widths}"
                    )
                for i, row in enumerate(rows.tolist()):
                    # files written before the episode column: every record its own episode
                    episode = row[k + 3] if len(row) > k + 3 else -1.0 - i
                    extra = tuple(row[k + 4 :])
                    buf.append((*row[:k], int(row[k]), row[k + 1], row[k + 2], episode, *extra))
        tree._leaves = sum(1 for d in tree._dim if d == LEAF)
        tree._visited = int(data["visited"])
        tree._clock = int(data["clock"])
        tree._checks = int(data["checks"])
        tree._tree_depth = int(data["depth"])
        tree._episodes = int(data.get("episodes", 0))
        tree._pending = [[float(v) for v in row] for row in data.get("pending", [])]
        tree._gamma = float(data.get("gamma", 0.99))
        tree._splits = [SplitEvent(**e) for e in data["splits"]]
        tree._merges = [MergeEvent(**e) for e in data["merges"]]
        if rng_state is not None:
            tree._rng.bit_generator.state = rng_state
        return tree

    @property
    def rng_state(self) -> dict[str, Any]:
        """The tree Generator's state (for exact save/load)."""
        return self._rng.bit_generator.state

    def __repr__(self) -> str:
        return (
            f"TreeRepresentation(leaves={self._leaves}, nodes_created={len(self._dim)}, "
            f"depth={self._tree_depth}, n_s={self.n_s}, m_o={self.m_o})"
        )

    # -- state kept elsewhere between checks (policies.batched_tree) ----------------------------

    def routing(self) -> tuple[list[int], list[float], list[int], list[int]]:
        """Copies of every node's ``dim`` (:data:`LEAF`, :data:`REMOVED` or the split
        dimension), threshold, left and right child ids: what :meth:`index` walks."""
        return list(self._dim), list(self._thr), list(self._left), list(self._right)

    def counters(self) -> tuple[int, list[int], list[bool], int, int]:
        """``(clock, visits, seen, visited, episodes)``: the update clock, every node's visits
        since it became a leaf and its seen mark, the distinct leaves updated, the episodes."""
        return self._clock, list(self._visits), list(self._seen), self._visited, self._episodes

    def set_counters(
        self, clock: int, visits: Sequence[int], seen: Sequence[bool], visited: int, episodes: int
    ) -> None:
        """Overwrite what :meth:`counters` returns (a batched learner that counted the visits
        itself hands them back before a check or a conversion)."""
        if len(visits) != len(self._dim) or len(seen) != len(self._dim):
            raise ValueError(
                f"visits and seen have {len(visits)} and {len(seen)} entries; expected one per "
                f"node ({len(self._dim)})"
            )
        self._clock = int(clock)
        self._visits = [int(v) for v in visits]
        self._seen = [bool(v) for v in seen]
        self._visited = int(visited)
        self._episodes = int(episodes)

    def buffered(self, node: int) -> bool:
        """True if ``node`` keeps a record buffer (a leaf in use)."""
        return self._records[node] is not None

    def check(self, leaf: int, table: QTable, records: np.ndarray | None = None) -> None:
        """Run Table I on ``leaf`` now, as :meth:`observe` does every ``n_s`` visits (a split
        appends the children's rows to ``table``). ``records``: the leaf's records as a
        :meth:`records` array, oldest first, in place of its own buffer (a batched learner
        keeps them in arrays)."""
        if not 0 <= leaf < len(self._dim) or self._dim[leaf] != LEAF:
            raise ValueError(f"leaf={leaf!r} is not valid; expected the id of a leaf in use")
        self._check(leaf, table, records)

    # -- growth (Table I) -----------------------------------------------------------------------

    def _new_node(
        self, parent: int, depth: int, lo: tuple[float, ...], hi: tuple[float, ...]
    ) -> int:
        self._dim.append(LEAF)
        self._thr.append(math.nan)
        self._left.append(-1)
        self._right.append(-1)
        self._parent.append(parent)
        self._depth.append(depth)
        self._lo.append(lo)
        self._hi.append(hi)
        self._visits.append(0)
        self._created.append(self._clock)
        self._records.append(deque(maxlen=self.buffer_size))
        self._seen.append(False)
        self._leaves += 1
        return len(self._dim) - 1

    def candidates(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """The proposed thresholds of a node: ``(dims, thresholds)``, each of length C.

        ``n_thresholds`` per splittable dimension, at ``low + (high - low) k / (K + 1)`` for
        ``k = 1..K`` inside the node's own range.
        """
        lo, hi = self._lo[node], self._hi[node]
        frac = np.arange(1, self.n_thresholds + 1) / (self.n_thresholds + 1)
        dims = np.repeat(np.array(self.split_dims, dtype=np.intp), self.n_thresholds)
        ths = np.concatenate([lo[d] + (hi[d] - lo[d]) * frac for d in self.split_dims])
        return dims, ths

    def split_leaf(self, leaf: int, dim: int, threshold: float, table: QTable) -> tuple[int, int]:
        """Split ``leaf`` at ``x[dim] < threshold`` by hand; returns the children's ids.

        For building fixed trees (tests, benchmarks, hand-designed partitions). The children
        inherit the leaf's range and its Q row in ``table``, as in a Table I split; the event is
        recorded with ``m = m_o = None``.
        """
        if not 0 <= leaf < len(self._dim) or self._dim[leaf] != LEAF:
            raise ValueError(f"leaf={leaf!r} is not valid; expected the id of a leaf in use")
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)):
            raise ValueError(
                f"dim={dim!r} is not valid; expected an integer in [0, {self.n_features})"
            )
        if not 0 <= dim < self.n_features:
            raise ValueError(
                f"dim={dim!r} is not valid; expected an integer in [0, {self.n_features})"
            )
        lo, hi = self._lo[leaf][dim], self._hi[leaf][dim]
        if not lo < threshold < hi:
            raise ValueError(
                f"threshold={threshold!r} is not valid; expected a value strictly inside the "
                f"leaf's range ({lo!r}, {hi!r}) in dimension {dim}"
            )
        self._split(leaf, int(dim), float(threshold), None, None, table)
        return self._left[leaf], self._right[leaf]

    def _check(self, leaf: int, table: QTable, records: np.ndarray | None = None) -> None:
        self._checks += 1
        if self.merge_siblings and self._try_merge(leaf, table):
            return
        if self.max_nodes is not None and len(self._dim) + 2 > self.max_nodes:
            return
        if self.max_depth is not None and self._depth[leaf] >= self.max_depth:
            return
        buf = self._records[leaf]
        held = len(records) if records is not None else len(buf) if buf is not None else 0
        if buf is None or held < 2 * self.min_records:
            return
        k = self.n_features
        data = np.array(buf, dtype=np.float64) if records is None else records
        feats = data[:, :k]
        actions = data[:, k].astype(np.intp)
        delta_q = data[:, k + 1]
        targets = data[:, k + 2]
        dims, ths = self.candidates(leaf)
        side = feats[:, dims].T < ths[:, None]
        n_actions = table.n_actions
        if self._model_based:
            self._check_model(leaf, table, dims, ths, side, actions, data)
            return
        if self.split_rule == "value":
            self._check_value(leaf, table, dims, ths, side, actions, targets, data[:, k + 3])
            return
        sim = min_similarity_over_actions(
            side,
            actions,
            delta_q,
            n_actions,
            self.sample_size,
            self.min_records,
            self.histogram_bins,
            self._rng,
        )
        if not np.isfinite(sim).any():
            return
        m_o: float | None
        if self.policy_gate_z is not None:
            passes = policy_gate(
                side, actions, targets, n_actions, self.policy_gate_z, self.gate_min_records
            )
            ok = passes & np.isfinite(sim)
            if not ok.any():
                return
            best = int(np.flatnonzero(ok)[np.argmin(sim[ok])])
            m_o = None
        else:
            best = int(np.argmin(sim))
            m_o = self._calibrated_m_o(side, actions, delta_q, n_actions)
            if not sim[best] < m_o:
                return
        self._split(leaf, int(dims[best]), float(ths[best]), float(sim[best]), m_o, table)

    def _check_value(
        self,
        leaf: int,
        table: QTable,
        dims: np.ndarray,
        ths: np.ndarray,
        side: np.ndarray,
        actions: np.ndarray,
        returns: np.ndarray,
        episodes: np.ndarray,
    ) -> None:
        """The value-of-split rule (:mod:`policies.value_split`) on one leaf's records."""
        monte_carlo = self.value_target == "mc"
        select = None
        if self.value_honest:
            # whole episodes on either half (Monte Carlo records of an episode are dependent)
            halves = episodes if monte_carlo else np.arange(episodes.size)
            select = np.floor(halves).astype(np.int64) % 2 == 0
        values = value_of_split(
            side,
            actions,
            returns,
            table.n_actions,
            self.value_min_records,
            clusters=episodes if monte_carlo else None,
            select=select,
        )
        gain = np.nan_to_num(values.gain, nan=-np.inf)
        z = np.nan_to_num(values.z, nan=-np.inf)
        ok = (gain > self.value_delta) & (z > self.value_z)
        self._split_best(leaf, table, dims, ths, ok, gain, gain, z)

    def _split_best(
        self,
        leaf: int,
        table: QTable,
        dims: np.ndarray,
        ths: np.ndarray,
        ok: np.ndarray,
        rank: np.ndarray,
        gain: np.ndarray,
        z: np.ndarray | None,
    ) -> int | None:
        """Split ``leaf`` at the passing candidate of highest ``rank`` whose ``gain`` times the
        leaf's share of all visits also exceeds ``value_cost``; returns its index (or None)."""
        share = self._visits[leaf] / max(1, self._clock - self._created[leaf])
        ok = ok & (share * gain > self.value_cost)
        if not ok.any():
            return None
        best = int(np.argmax(np.where(ok, rank, -np.inf)))
        self._split(
            leaf,
            int(dims[best]),
            float(ths[best]),
            None,
            None,
            table,
            gain=float(gain[best]),
            z=None if z is None else float(z[best]),
        )
        return best

    def _check_model(
        self,
        leaf: int,
        table: QTable,
        dims: np.ndarray,
        ths: np.ndarray,
        side: np.ndarray,
        actions: np.ndarray,
        data: np.ndarray,
    ) -> None:
        """The model-based value rule on one leaf's transitions."""
        k = self.n_features
        targets = data[:, k + 2]
        episodes = data[:, k + 3]
        rewards = data[:, k + 4]
        terminal = data[:, k + 5] > 0.5
        nxt = data[:, k + 6 : 2 * k + 6]
        next_leaf = np.array([self.index(p) for p in nxt.tolist()])
        stays = (next_leaf == leaf) & ~terminal
        # outside the leaf: the reward, plus the bootstrap of a next state in another leaf
        outside = np.where(stays, rewards, targets)
        next_side = nxt[:, dims].T < ths[:, None]
        select = None
        if self.value_honest:
            select = np.floor(episodes).astype(np.int64) % 2 == 0
        values = model_value_of_split(
            side,
            next_side,
            stays,
            actions,
            outside,
            table.n_actions,
            self._gamma,
            self.value_min_records,
            select,
        )
        g_choose = np.nan_to_num(values.gain_choose, nan=-np.inf)
        g_measure = np.nan_to_num(values.gain_measure, nan=-np.inf)
        ok = (g_choose > self.value_delta) & (g_measure > self.value_delta)
        best = self._split_best(leaf, table, dims, ths, ok, g_choose, g_measure, None)
        if best is not None and self.value_init_children and values.q_below is not None:
            for child, q in (
                (self._left[leaf], values.q_below),
                (self._right[leaf], values.q_above),
            ):
                row = q[best]  # type: ignore[index]
                low = np.nanmin(row)
                table.set_row(child, np.where(np.isnan(row), low, row).tolist())

    def _calibrated_m_o(
        self, side: np.ndarray, actions: np.ndarray, delta_q: np.ndarray, n_actions: int
    ) -> float:
        """``m_o``, or the percentile of the minimum M under permuted delta-Q (the null)."""
        if self.m_o_permutations == 0:
            return self.m_o
        groups = [np.flatnonzero(actions == a) for a in range(n_actions)]
        minima = np.empty(self.m_o_permutations)
        for p in range(self.m_o_permutations):
            shuffled = delta_q.copy()
            for idx in groups:
                if idx.size > 1:
                    shuffled[idx] = delta_q[self._rng.permutation(idx)]
            minima[p] = min_similarity_over_actions(
                side,
                actions,
                shuffled,
                n_actions,
                self.sample_size,
                self.min_records,
                self.histogram_bins,
                self._rng,
            ).min()
        return float(np.percentile(minima, self.m_o_percentile))

    def _split(
        self,
        leaf: int,
        dim: int,
        threshold: float,
        m: float | None,
        m_o: float | None,
        table: QTable,
        gain: float | None = None,
        z: float | None = None,
    ) -> None:
        if len(table) != len(self._dim):
            raise RuntimeError(
                f"the Q table has {len(table)} rows but the tree has {len(self._dim)} nodes; "
                "observe() must be given the table of the learner that owns this tree"
            )
        depth = self._depth[leaf] + 1
        lo, hi = self._lo[leaf], self._hi[leaf]
        left_hi = tuple(threshold if i == dim else v for i, v in enumerate(hi))
        right_lo = tuple(threshold if i == dim else v for i, v in enumerate(lo))
        left = self._new_node(leaf, depth, lo, left_hi)
        right = self._new_node(leaf, depth, right_lo, hi)
        table.append_copy(leaf)
        table.append_copy(leaf)
        self._dim[leaf] = dim
        self._thr[leaf] = threshold
        self._left[leaf] = left
        self._right[leaf] = right
        self._records[leaf] = None
        self._leaves -= 1  # the parent stops being a leaf; _new_node counted both children
        self._tree_depth = max(self._tree_depth, depth)
        self._splits.append(
            SplitEvent(self._clock, leaf, dim, threshold, m, m_o, left, right, depth, gain, z)
        )

    def _try_merge(self, leaf: int, table: QTable) -> bool:
        parent = self._parent[leaf]
        if parent < 0 or not self._children_agree(parent, table):
            return False
        left, right = self._left[parent], self._right[parent]
        if self._visits[left] < self.n_s or self._visits[right] < self.n_s:
            return False
        self._merge(parent, table)
        return True

    def _children_agree(self, parent: int, table: QTable) -> bool:
        """Both children of ``parent`` are leaves with the same set of greedy actions."""
        left, right = self._left[parent], self._right[parent]
        if self._dim[parent] < 0 or self._dim[left] != LEAF or self._dim[right] != LEAF:
            return False
        q_left, q_right = table.rows[left], table.rows[right]
        best_left, best_right = max(q_left), max(q_right)
        greedy_left = [a for a, v in enumerate(q_left) if v == best_left]
        greedy_right = [a for a, v in enumerate(q_right) if v == best_right]
        return greedy_left == greedy_right

    def _merge(self, parent: int, table: QTable) -> None:
        """Merge the two leaf children of ``parent`` back into it (its Q row: their
        visit-weighted mean, or the plain mean if neither was visited)."""
        left, right = self._left[parent], self._right[parent]
        q_left, q_right = table.rows[left], table.rows[right]
        v_left, v_right = self._visits[left], self._visits[right]
        w = v_left / (v_left + v_right) if v_left + v_right else 0.5
        # A convex combination of two rows that share their argmax set keeps that set, so the
        # greedy policy is unchanged by the merge.
        table.set_row(parent, [w * a + (1.0 - w) * b for a, b in zip(q_left, q_right, strict=True)])
        for child in (left, right):
            self._dim[child] = REMOVED
            self._records[child] = None
        self._dim[parent] = LEAF
        self._thr[parent] = math.nan
        self._left[parent] = -1
        self._right[parent] = -1
        self._records[parent] = deque(maxlen=self.buffer_size)
        self._visits[parent] = 0
        self._leaves -= 1
        self._tree_depth = max(
            (self._depth[n] for n, d in enumerate(self._dim) if d == LEAF), default=0
        )
        self._merges.append(MergeEvent(self._clock, parent, left, right))

    def prune_agreeing(self, table: QTable) -> int:
        """Merge sibling leaves with the same greedy actions, bottom up, until none are left;
        returns the number of merges.

        The greedy policy is unchanged by construction (every merged point keeps its greedy
        action set), so a learned tree can be reported at the size its policy needs. Meant
        for a finished tree: the merged leaves start with empty buffers.
        """
        merged = 0
        changed = True
        while changed:
            changed = False
            for node in range(len(self._dim) - 1, -1, -1):
                if self._children_agree(node, table):
                    self._merge(node, table)
                    merged += 1
                    changed = True
        return merged
