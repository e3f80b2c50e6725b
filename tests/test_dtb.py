"""The decision-tree (DTB) state representation of Table I, on synthetic delta-Q data."""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from policies import QLearner, TreeRepresentation, histogram_intersection
from policies.similarity import candidate_similarity, policy_gate

STEP = 2 * math.pi / 16  # candidate spacing in theta at the root (K = 15 inside [-pi, pi))


def feed(
    tree: TreeRepresentation,
    learner: QLearner,
    n: int,
    seed: int,
    delta_q: Callable[[list[float], float], float],
    target: Callable[[list[float], int], float] = lambda f, a: 0.0,
    n_actions: int = 6,
) -> None:
    """Observe ``n`` uniform points of the default box with random actions."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform((0, 0, -math.pi), (6.4, 6.4, math.pi), size=(n, 3)).tolist()
    acts = rng.integers(n_actions, size=n).tolist()
    noise = rng.standard_normal(n).tolist()
    for f, a, e in zip(pts, acts, noise, strict=True):
        tree.observe(tree.index(f), f, a, delta_q(f, e), target(f, a), learner.table)


def make(seed: int = 0, **kwargs: object) -> tuple[TreeRepresentation, QLearner]:
    tree = TreeRepresentation(seed=seed, **kwargs)  # type: ignore[arg-type]
    return tree, QLearner(tree, 6, seed=seed)


# --- eq. 8 ----------------------------------------------------------------------------------------


def test_histogram_intersection_values() -> None:
    assert histogram_intersection(np.array([0.0, 1.0]), np.array([0.0, 1.0]), 10) == 1.0
    assert histogram_intersection(np.array([0.0, 0.1]), np.array([0.9, 1.0]), 10) == 0.0
    # 4 values each over [0, 1] in 2 bins: D1 = (3 low, 1 high), D2 = (1 low, 3 high) -> 2/4
    d1 = np.array([0.0, 0.1, 0.2, 0.9])
    d2 = np.array([0.1, 0.8, 0.9, 1.0])
    assert histogram_intersection(d1, d2, 2) == 0.5
    assert histogram_intersection(np.full(5, 3.0), np.full(5, 3.0), 10) == 1.0
    with pytest.raises(ValueError, match="equal 1-D"):
        histogram_intersection(np.zeros(3), np.zeros(4), 10)


def test_vectorised_similarity_equals_the_reference_when_no_sampling_is_needed() -> None:
    rng = np.random.default_rng(0)
    values = rng.normal(size=100)
    # half below, half above: the samples are the whole sides, so M is deterministic
    side = np.zeros((1, 100), dtype=bool)
    side[0, :50] = True
    m = candidate_similarity(side, values, 50, 30, 10, rng)
    assert m[0] == histogram_intersection(values[:50], values[50:], 10)
    # too few records on a side: not evaluated
    side[0, :] = False
    side[0, :20] = True
    assert candidate_similarity(side, values, 50, 30, 10, rng)[0] == math.inf


def _similarity_by_hand(side, values, sample_size, min_records, bins, rng) -> list[float]:
    """Eq. 8 per candidate as the docstring states it, one record at a time: the same
    permutation per candidate, the first m records of each side in it, equal bins over their
    pooled range."""
    n_cand, n = side.shape
    counts = side.sum(axis=1)
    valid = [min(c, n - c) >= min_records for c in counts]
    perm = rng.permuted(np.tile(np.arange(n), (sum(valid), 1)), axis=1)
    out, row = [], 0
    for c in range(n_cand):
        if not valid[c]:
            out.append(math.inf)
            continue
        m = min(sample_size, counts[c], n - counts[c])
        order = perm[row].tolist()
        row += 1
        d1 = [values[i] for i in order if side[c, i]][:m]
        d2 = [values[i] for i in order if not side[c, i]][:m]
        lo, hi = min(d1 + d2), max(d1 + d2)
        scale = bins / (hi - lo) if hi > lo else 0.0
        h1, h2 = [0] * bins, [0] * bins
        for d, h in ((d1, h1), (d2, h2)):
            for v in d:
                h[min(max(int((v - lo) * scale), 0), bins - 1)] += 1
        out.append(sum(min(a, b) for a, b in zip(h1, h2, strict=True)) / m)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_compiled_similarity_equals_the_rule_computed_by_hand(seed) -> None:
    rng = np.random.default_rng(seed)
    n, candidates = 300, 40
    side = rng.random((candidates, n)) < np.linspace(0.02, 0.98, candidates)[:, None]
    values = np.round(rng.normal(size=n), 1) if seed % 2 else rng.normal(size=n)  # ties too
    args = (side, values, 50, 30, 10)
    got = candidate_similarity(*args, np.random.default_rng(seed + 100))
    assert got.tolist() == _similarity_by_hand(*args, np.random.default_rng(seed + 100))
    assert np.isinf(got).any() and np.isfinite(got).any()


def test_policy_gate_passes_only_significant_opposite_preferences() -> None:
    rng = np.random.default_rng(1)
    n = 400
    actions = rng.integers(2, size=n)
    below = rng.random(n) < 0.5
    # below: action 0 is better by 1; above: action 1 is better by 1; noise 0.1
    targets = np.where(below == (actions == 0), 1.0, 0.0) + 0.1 * rng.standard_normal(n)
    side = np.stack([below, rng.random(n) < 0.5])  # the true split, and a random one
    assert policy_gate(side, actions, targets, 2, 5.0, 10).tolist() == [True, False]
    # same preference on both sides: no split
    same = np.where(actions == 0, 1.0, 0.0) + 0.1 * rng.standard_normal(n)
    assert policy_gate(side, actions, same, 2, 5.0, 10).tolist() == [False, False]


# --- Table I on synthetic data ----------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_different_delta_q_across_theta_zero_splits_on_theta_near_zero(seed: int) -> None:
    tree, learner = make(seed)
    feed(tree, learner, 1000, seed, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0))
    assert tree.leaves == 2
    assert tree.nodes_created == 3
    assert tree.depth == 1
    (event,) = tree.splits
    assert event.dim == 2
    assert abs(event.threshold) <= STEP + 1e-12
    assert event.m < 0.05
    assert event.node == 0 and (event.left, event.right) == (1, 2)
    assert event.visit == 1000
    assert tree.bounds(1)[1][2] == event.threshold
    assert tree.bounds(2)[0][2] == event.threshold


@pytest.mark.parametrize("seed", range(20))
def test_identical_delta_q_distributions_never_split(seed: int) -> None:
    tree, learner = make(seed)
    feed(tree, learner, 5000, 100 + seed, lambda f, e: e)
    assert tree.checks == 5
    assert tree.splits == []
    assert tree.leaves == 1


def test_children_inherit_the_parents_q_row_and_range() -> None:
    tree, learner = make(0)
    learner.table.rows[0] = [0.5, -1.0, 2.0, 0.0, 0.25, 3.0]
    feed(tree, learner, 1000, 0, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0))
    assert len(learner.table) == tree.nodes_created == 3
    assert learner.table.rows[1] == learner.table.rows[2] == [0.5, -1.0, 2.0, 0.0, 0.25, 3.0]
    assert learner.table.rows[1] is not learner.table.rows[2]
    lo, hi = tree.bounds(0)
    (event,) = tree.splits
    assert tree.bounds(1) == (lo, (hi[0], hi[1], event.threshold))
    assert tree.bounds(2) == ((lo[0], lo[1], event.threshold), hi)
    # children start with empty buffers and zero visits
    assert len(tree.records(1)) == len(tree.records(2)) == 0


def test_hand_split_and_counters() -> None:
    tree, learner = make(0)
    learner.table.rows[0] = [1.0, 2.0, 0, 0, 0, 0]
    left, right = tree.split_leaf(0, 2, 0.0, learner.table)
    ll, lr = tree.split_leaf(left, 1, 3.2, learner.table)
    assert (left, right, ll, lr) == (1, 2, 3, 4)
    assert tree.leaves == tree.n_states == 3
    assert tree.nodes_created == tree.size == len(learner.table) == 5
    assert tree.depth == 2
    assert tree.leaf_ids() == [2, 3, 4]
    assert learner.table.rows[4] == [1.0, 2.0, 0, 0, 0, 0]
    assert tree.index((1.0, 1.0, -1.0)) == 3
    assert tree.index((1.0, 5.0, -1.0)) == 4
    assert tree.index((1.0, 5.0, 1.0)) == 2
    assert tree.path((1.0, 5.0, -1.0)) == [0, 1, 4]
    assert tree.leaf((1.0, 1.0, 0.0)) == 2  # x == threshold goes right
    with pytest.raises(ValueError, match="leaf=0"):
        tree.split_leaf(0, 1, 1.0, learner.table)
    with pytest.raises(ValueError, match=r"threshold=4\.0"):
        tree.split_leaf(2, 2, 4.0, learner.table)
    with pytest.raises(ValueError, match="dim=3"):
        tree.split_leaf(2, 3, 0.5, learner.table)


def random_tree(seed: int, splits: int) -> TreeRepresentation:
    tree, learner = make(seed)
    rng = np.random.default_rng(seed)
    for _ in range(splits):
        leaf = int(rng.choice(tree.leaf_ids()))
        dim = int(rng.integers(3))
        lo, hi = tree.bounds(leaf)
        tree.split_leaf(leaf, dim, float(rng.uniform(lo[dim], hi[dim])), learner.table)
    return tree


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 20),
    d1=st.floats(0.0, 6.4, exclude_max=True),
    d2=st.floats(0.0, 6.4, exclude_max=True),
    theta=st.floats(-math.pi, math.pi, exclude_max=True),
)
def test_every_point_routes_to_exactly_one_leaf(
    seed: int, d1: float, d2: float, theta: float
) -> None:
    tree = random_tree(seed, 30)
    point = (d1, d2, theta)
    leaf = tree.index(point)
    assert leaf in tree.leaf_ids()
    containing = [
        n
        for n in tree.leaf_ids()
        if all(lo <= x < hi for x, lo, hi in zip(point, *tree.bounds(n), strict=True))
    ]
    assert containing == [leaf]


@settings(max_examples=50, deadline=None)
@given(point=st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-10, 10)))
def test_points_outside_the_box_still_route_to_a_leaf(point: tuple[float, float, float]) -> None:
    tree = random_tree(3, 30)
    assert tree.index(point) in tree.leaf_ids()


def test_same_seed_same_tree() -> None:
    def grow(seed: int) -> dict:
        tree, learner = make(seed, n_s=500, m_o=0.2)
        feed(tree, learner, 6000, 7, lambda f, e: 0.1 * e + 2.0 * math.sin(f[2]) + 0.5 * f[1])
        return tree.to_dict()

    first = grow(5)
    assert len(first["splits"]) >= 2
    assert grow(5) == first


def test_to_dict_is_plain_data_and_round_trips() -> None:
    tree, learner = make(0, n_s=500, m_o=0.2)
    feed(tree, learner, 6000, 7, lambda f, e: 0.1 * e + 2.0 * math.sin(f[2]) + 0.5 * f[1])
    data = tree.to_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["leaves"] == tree.leaf_ids()
    assert len(data["nodes"]) == tree.nodes_created
    assert [n["kind"] for n in data["nodes"]].count("leaf") == tree.leaves
    assert data["splits"][0].keys() == {
        "visit",
        "node",
        "dim",
        "threshold",
        "m",
        "m_o",
        "left",
        "right",
        "depth",
        "gain",
        "z",
    }
    records = [tree.records(n) for n in range(tree.nodes_created)]
    copy = TreeRepresentation.from_dict(data, records, tree.rng_state)
    assert copy.to_dict() == data
    for n in range(tree.nodes_created):
        np.testing.assert_array_equal(copy.records(n), records[n])


def test_visited_counts_split_leaves_too() -> None:
    tree, learner = make(0)
    feed(tree, learner, 1200, 0, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0))
    assert tree.leaves == 2
    assert tree.visited == 3  # the root, then both children


def test_ring_buffer_keeps_the_latest_records() -> None:
    tree, learner = make(0, n_s=10**9, buffer_size=100, min_records=10)
    for i in range(250):
        tree.observe(0, (1.0, 1.0, 0.0), i % 6, float(i), 0.0, learner.table)
    recs = tree.records(0)
    assert recs.shape == (100, 7)
    assert recs[:, 4].tolist() == [float(i) for i in range(150, 250)]
    assert tree.clock == 250


def test_a_learner_drives_the_tree() -> None:
    tree = TreeRepresentation(seed=0)
    learner = QLearner(tree, 6, seed=0, epsilon=1.0)
    rng = np.random.default_rng(0)
    for _ in range(1000):
        f = tuple(rng.uniform((0, 0, -math.pi), (6.4, 6.4, math.pi)).tolist())
        a = learner.act(f)
        r = 5.0 if f[2] >= 0 else 0.0
        learner.update(f, a, r + rng.standard_normal(), f, True)
    assert tree.clock == 1000
    rec = tree.records(0) if tree.leaves == 1 else tree.records(1)
    assert rec.shape[1] == 7
    assert tree.splits and tree.splits[0].dim == 2
    assert len(learner.table) == tree.nodes_created


# --- variants ------------------------------------------------------------------------------------


def test_split_dims_restricts_the_split_dimensions() -> None:
    tree, learner = make(0, split_dims=(0, 1))
    feed(tree, learner, 3000, 0, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0))
    assert all(e.dim in (0, 1) for e in tree.splits)
    assert tree.splits == []  # d1 and d2 thresholds do not separate the two distributions


def test_guards_stop_growth() -> None:
    for kwargs in ({"max_nodes": 2}, {"max_depth": 0}):
        tree, learner = make(0, **kwargs)
        feed(tree, learner, 3000, 0, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0))
        assert tree.splits == []

    def octants(f: list[float], e: float) -> float:
        # eight well separated delta-Q clusters, one per pi/4 of theta: keeps splitting
        return 10.0 * math.floor((f[2] + math.pi) / (math.pi / 4)) + 0.1 * e

    tree, learner = make(0)
    feed(tree, learner, 8000, 0, octants)
    assert tree.nodes_created >= 5
    tree, learner = make(0, max_nodes=3)
    feed(tree, learner, 8000, 0, octants)
    assert tree.nodes_created == 3


def policy_target(f: list[float], a: int) -> float:
    """Below theta = 0 action 0 is better, above it action 1 (TD target 1 vs 0)."""
    return float((f[2] < 0) == (a == 0)) if a in (0, 1) else -1.0


def test_policy_gate_splits_where_the_greedy_action_changes() -> None:
    tree, learner = make(0, policy_gate_z=5.0)
    feed(tree, learner, 1000, 0, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0), target=policy_target)
    (event,) = tree.splits
    assert event.dim == 2 and abs(event.threshold) <= STEP + 1e-12
    assert event.m_o is None
    # with no delta-Q signal the gate alone still finds the dimension (M then picks among the
    # theta thresholds where the two sides' greedy actions differ significantly)
    tree, learner = make(0, policy_gate_z=5.0)
    feed(tree, learner, 1000, 0, lambda f, e: e, target=policy_target)
    (event,) = tree.splits
    assert event.dim == 2


def test_policy_gate_blocks_splits_that_do_not_change_the_policy() -> None:
    tree, learner = make(0, policy_gate_z=5.0)
    # delta-Q differs across theta = 0 (the literal rule would split) but action 0 is best
    # everywhere
    feed(
        tree,
        learner,
        3000,
        0,
        lambda f, e: e + (5.0 if f[2] >= 0 else 0.0),
        target=lambda f, a: float(a == 0),
    )
    assert tree.splits == []


def test_calibrated_m_o_comes_from_the_null_distribution() -> None:
    tree, learner = make(0, m_o_permutations=10, m_o_percentile=5.0)
    feed(tree, learner, 1000, 0, lambda f, e: e + (5.0 if f[2] >= 0 else 0.0))
    (event,) = tree.splits
    assert event.dim == 2 and abs(event.threshold) <= STEP + 1e-12
    # the minimum M over ~270 candidate x action pairs under the null is far above 0.05
    assert 0.2 < event.m_o < 0.9


def test_sibling_leaves_with_the_same_greedy_action_merge() -> None:
    tree, learner = make(0, merge_siblings=True, n_s=100, m_o=0.0)
    left, right = tree.split_leaf(0, 2, 0.0, learner.table)
    learner.table.rows[left] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    learner.table.rows[right] = [3.0, 2.0, 0.0, 0.0, 0.0, 0.0]
    greedy_before = [learner.greedy_action((1.0, 1.0, t)) for t in (-1.0, 1.0)]
    feed(tree, learner, 400, 0, lambda f, e: e)
    assert tree.leaves == 1
    assert tree.leaf_ids() == [0]
    (merge,) = tree.merges
    assert (merge.node, merge.left, merge.right) == (0, left, right)
    assert [learner.greedy_action((1.0, 1.0, t)) for t in (-1.0, 1.0)] == greedy_before
    assert learner.table.rows[0][0] > learner.table.rows[0][1]
    assert tree.to_dict()["nodes"][left]["kind"] == "removed"
    assert tree.depth == 0


def test_sibling_leaves_with_different_greedy_actions_stay() -> None:
    tree, learner = make(0, merge_siblings=True, n_s=100, m_o=0.0)
    left, right = tree.split_leaf(0, 2, 0.0, learner.table)
    learner.table.rows[left] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    learner.table.rows[right] = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    feed(tree, learner, 400, 0, lambda f, e: e)
    assert tree.leaves == 2
    assert tree.merges == []


# --- arguments ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_s": 0}, "n_s=0"),
        ({"m_o": 1.5}, r"m_o=1.5 .*\[0, 1\]"),
        ({"n_thresholds": 0}, "n_thresholds=0"),
        ({"sample_size": 0}, "sample_size=0"),
        ({"histogram_bins": 0}, "histogram_bins=0"),
        ({"buffer_size": 50}, r"buffer_size=50 .*>= 2 \* min_records = 60"),
        ({"split_dims": (3,)}, r"split_dims=\(3,\)"),
        ({"split_dims": (1, 1)}, r"split_dims=\(1, 1\)"),
        ({"split_dims": ()}, r"split_dims=\(\)"),
        ({"policy_gate_z": -1.0}, "policy_gate_z=-1.0"),
        ({"gate_min_records": 1}, "gate_min_records=1"),
        ({"m_o_permutations": -1}, "m_o_permutations=-1"),
        ({"m_o_percentile": 150.0}, "m_o_percentile=150.0"),
        ({"policy_gate_z": 3.0, "m_o_permutations": 5}, "m_o_permutations=5 .*policy_gate_z"),
        ({"merge_siblings": 1}, "merge_siblings=1"),
        ({"max_nodes": 0}, "max_nodes=0"),
        ({"max_depth": -1}, "max_depth=-1"),
        ({"seed": -3}, "seed=-3"),
        ({"low": (0.0, 0.0, 1.0), "high": (6.4, 6.4, 1.0)}, r"low\[2\]=1.0"),
    ],
)
def test_tree_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TreeRepresentation(**kwargs)


def test_observing_with_a_foreign_table_is_an_error() -> None:
    tree, _ = make(0)
    other = QLearner(TreeRepresentation(), 6)
    other.table.append_copy(0)
    with pytest.raises(RuntimeError, match="Q table has 2 rows but the tree has 1 nodes"):
        tree.split_leaf(0, 2, 0.0, other.table)
