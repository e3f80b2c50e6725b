"""The value-of-split criteria and the tree's value rule, on synthetic records.

Each criterion must split where the best action differs between the two sides beyond noise,
and never on homogeneous records (one action best everywhere) or on noise-only records.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies import QLearner, TreeRepresentation
from policies.value_split import model_value_of_split, value_of_split

THRESHOLDS = np.linspace(0.05, 0.95, 19)
N = 6000


def _records(seed: int, effect: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points in [0, 1), actions 0..2, returns; ``effect``: ``"differs"`` (action 0 best below
    0.5, action 1 above), ``"same"`` (action 2 best everywhere, by a margin that depends on
    x), ``"noise"`` (returns independent of x and action)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, N)
    a = rng.integers(0, 3, N)
    noise = rng.normal(0, 1, N)
    if effect == "differs":
        g = noise + 1.5 * np.where(x < 0.5, a == 0, a == 1)
    elif effect == "same":
        g = noise + (1.0 + x) * (a == 2)
    else:
        g = noise
    return x, a, g, np.arange(N) // 20  # episodes of 20 records


@pytest.mark.parametrize("clustered", [True, False])
def test_value_of_split_finds_the_threshold_where_the_best_action_changes(clustered: bool) -> None:
    x, a, g, episodes = _records(0, "differs")
    side = x[None, :] < THRESHOLDS[:, None]
    values = value_of_split(
        side, a, g, 3, 10, clusters=episodes if clustered else None, select=episodes % 2 == 0
    )
    best = int(np.nanargmax(values.gain))
    assert THRESHOLDS[best] == pytest.approx(0.5)
    assert (values.below[best], values.above[best]) == (0, 1)
    # half the records gain 1.5 by acting differently: gain ~0.75, far beyond the noise
    assert values.gain[best] == pytest.approx(0.75, abs=0.15)
    assert values.z[best] > 5


@pytest.mark.parametrize("effect", ["same", "noise"])
@pytest.mark.parametrize("seed", range(5))
def test_value_of_split_never_passes_without_a_change_of_action(effect: str, seed: int) -> None:
    x, a, g, episodes = _records(seed, effect)
    side = x[None, :] < THRESHOLDS[:, None]
    values = value_of_split(side, a, g, 3, 10, clusters=episodes, select=episodes % 2 == 0)
    gain = np.nan_to_num(values.gain, nan=-np.inf)
    z = np.nan_to_num(values.z, nan=-np.inf)
    assert not ((gain > 0.2) & (z > 3)).any()
    if effect == "same":  # the best action is the same on both sides: nothing qualifies
        assert np.isnan(values.gain).all()


def test_clustering_widens_the_error_of_dependent_records() -> None:
    x, a, _, episodes = _records(1, "differs")
    rng = np.random.default_rng(7)
    # a large noise shared by the 20 records of an episode: they are not 20 samples
    shared = rng.normal(0, 3, N // 20)[episodes]
    g = shared + 0.1 * rng.normal(0, 1, N) + 1.5 * np.where(x < 0.5, a == 0, a == 1)
    side = x[None, :] < THRESHOLDS[:, None]
    independent = value_of_split(side, a, g, 3, 10)
    clustered = value_of_split(side, a, g, 3, 10, clusters=episodes)
    k = 9  # threshold 0.5
    assert clustered.z[k] < 0.5 * independent.z[k]


def _transitions(
    seed: int, effect: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A slow walk in [0, 1) that rarely leaves the leaf; the reward per step depends on the
    action as in :func:`_records` but is small (0.05): its value shows only when it persists."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, N)
    nxt = np.clip(x + rng.normal(0, 0.01, N), 0, 0.999)
    a = rng.integers(0, 3, N)
    noise = rng.normal(0, 0.02, N)
    if effect == "differs":
        r = noise + 0.05 * np.where(x < 0.5, a == 0, a == 1)
    elif effect == "same":
        r = noise + 0.05 * (a == 2)
    else:
        r = noise
    stays = rng.random(N) < 0.98
    return x, nxt, a, r, stays


@pytest.mark.parametrize("seed", range(3))
def test_model_value_of_split_values_persistent_actions(seed: int) -> None:
    x, nxt, a, r, stays = _transitions(seed, "differs")
    side = x[None, :] < THRESHOLDS[:, None]
    next_side = nxt[None, :] < THRESHOLDS[:, None]
    values = model_value_of_split(
        side, next_side, stays, a, r, 3, 0.99, 10, select=np.arange(N) % 2 == 0
    )
    best = int(np.nanargmax(values.gain_choose))
    assert abs(THRESHOLDS[best] - 0.5) <= 0.1
    assert {int(values.below[best]), int(values.above[best])} == {0, 1}
    # acting by side earns 0.05 per step on the half that the leaf's action misses, for
    # ~1 / (1 - 0.99 * 0.98) steps: a gain of order 0.05 * 34 / 2
    assert values.gain_measure[best] > 0.5


@pytest.mark.parametrize("effect", ["same", "noise"])
@pytest.mark.parametrize("seed", range(3))
def test_model_value_of_split_gains_nothing_without_a_change_of_action(
    effect: str, seed: int
) -> None:
    x, nxt, a, r, stays = _transitions(seed, effect)
    side = x[None, :] < THRESHOLDS[:, None]
    next_side = nxt[None, :] < THRESHOLDS[:, None]
    values = model_value_of_split(
        side, next_side, stays, a, r, 3, 0.99, 10, select=np.arange(N) % 2 == 0
    )
    choose = np.nan_to_num(values.gain_choose, nan=-np.inf)
    measure = np.nan_to_num(values.gain_measure, nan=-np.inf)
    assert not ((choose > 0.2) & (measure > 0.2)).any()


def _feed_tree(tree: TreeRepresentation, reward_of: str, steps: int, seed: int) -> QLearner:
    """Episodes of a walk in theta with d1 = d2 = 1; the reward of an action depends on the
    sign of theta (``"sign"``), on nothing but the action (``"same"``), or on nothing."""
    learner = QLearner(tree, 6, seed=seed, epsilon=0.5)
    rng = np.random.default_rng(seed)
    theta = 0.0
    for t in range(steps):
        f = (1.0, 1.0, theta)
        a = learner.act(f)
        if reward_of == "sign":
            r = 0.05 * (a == (0 if theta < 0 else 1))
        elif reward_of == "same":
            r = 0.05 * (a == 2)
        else:
            r = 0.0
        r += 0.02 * rng.standard_normal()
        theta = float(np.clip(theta + rng.normal(0, 0.05), -math.pi, math.pi - 1e-9))
        end = t % 200 == 199
        learner.update(f, a, r, (1.0, 1.0, theta), False)
        if end:
            learner.end_episode()
            theta = float(rng.uniform(-math.pi, math.pi))
    return learner


@pytest.mark.parametrize("target", ["model", "mc", "td"])
def test_the_value_rule_never_splits_homogeneous_or_noise_records(target: str) -> None:
    for reward_of in ("same", "noise"):
        tree = TreeRepresentation(
            seed=0, split_rule="value", value_target=target, buffer_size=4000, value_delta=0.5
        )
        _feed_tree(tree, reward_of, 20_000, 1)
        assert tree.leaves == 1, (reward_of, tree.splits)


def test_the_model_rule_splits_on_the_sign_of_theta() -> None:
    tree = TreeRepresentation(
        seed=0, split_rule="value", value_target="model", buffer_size=4000, value_delta=0.5
    )
    _feed_tree(tree, "sign", 20_000, 2)
    assert tree.splits, "the leaf should have split"
    first = tree.splits[0]
    assert first.dim == 2 and abs(first.threshold) < 0.8
    assert first.gain is not None and first.gain > 0.5


def test_value_rule_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="split_rule='values'"):
        TreeRepresentation(split_rule="values")
    with pytest.raises(ValueError, match="value_target='q'"):
        TreeRepresentation(split_rule="value", value_target="q")
    with pytest.raises(ValueError, match="policy_gate_z"):
        TreeRepresentation(split_rule="value", policy_gate_z=3.0)
    with pytest.raises(ValueError, match="value_delta=-1"):
        TreeRepresentation(split_rule="value", value_delta=-1)


def test_pruning_agreeing_siblings_keeps_the_greedy_policy() -> None:
    tree = TreeRepresentation(seed=0, n_s=2**40)
    learner = QLearner(tree, 6, seed=0)
    below, above = tree.split_leaf(0, 2, 0.0, learner.table)
    near, far = tree.split_leaf(above, 1, 2.0, learner.table)
    a, b = tree.split_leaf(below, 0, 3.0, learner.table)
    rows = {a: [0, 0, 1.0, 0, 0, 0], b: [0, 0, 2.0, 0, 0, 0.5], near: [3.0, 0, 0, 0, 0, 0]}
    rows[far] = [0, 0, 0, 1.0, 0, 0]
    for leaf, row in rows.items():
        learner.table.set_row(leaf, row)
    rng = np.random.default_rng(0)
    pts = rng.uniform((0, 0, -math.pi), (6.4, 6.4, math.pi), size=(2000, 3)).tolist()
    before = [learner.greedy_action(p) for p in pts]
    assert tree.prune_agreeing(learner.table) == 1  # a and b agree (action 2); near/far do not
    assert tree.leaves == 3
    assert [learner.greedy_action(p) for p in pts] == before
