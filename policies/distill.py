"""Distilling a learner's greedy policy into a small CART tree, as a fixed tree learner.

A reference for the online trees: what a compact tree can do with another learner's knowledge.
The teacher (for the benchmark, AA's 16x16x32 grid) labels feature points with its greedy
action; a scikit-learn ``DecisionTreeClassifier(max_leaf_nodes=k)`` is fitted to them, then
DAgger rounds (Ross et al., 2011) add the points the *tree's own* greedy policy visits, labelled
by the teacher again, and refit. The fitted tree becomes a :class:`~policies.TreeRepresentation`
built by hand splits (:meth:`~policies.TreeRepresentation.split_leaf`) and a
:class:`~policies.QLearner` whose Q row in each leaf is 1 for the tree's action and 0 elsewhere,
so saving, loading, evaluation and plots treat it like every other learner.

scikit-learn is an optional dependency: ``pip install -e ".[paper]"``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policies.adapters import info_features, run_episode
from policies.dtb import TreeRepresentation
from policies.qlearner import QLearner
from policies.tabular import DEFAULT_HIGH, DEFAULT_LOW

__all__ = [
    "FIXED_N_S",
    "DistillResult",
    "collect_features",
    "distil",
    "fit_cart",
    "learner_from_cart",
    "require_sklearn",
    "teacher_labels",
]

FIXED_N_S = 2**62
"""``n_s`` of a fixed tree: its split check never comes (it is not meant to grow)."""

Policy = Callable[[Sequence[float]], int]


def _sklearn_tree() -> Any:
    try:
        from sklearn.tree import DecisionTreeClassifier
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("distillation needs scikit-learn: pip install -e '.[paper]'") from error
    return DecisionTreeClassifier


def require_sklearn() -> None:
    """Fail early, with the install line, when scikit-learn is missing."""
    _sklearn_tree()


def teacher_labels(teacher: QLearner, points: np.ndarray) -> np.ndarray:
    """The teacher's greedy action at every point (argmax of its Q row; ties: lowest action,
    so labels do not consume the teacher's random stream)."""
    return np.array([int(np.argmax(teacher.q_values(p))) for p in points], dtype=np.intp)


def collect_features(
    env: Any, policy: Policy, seeds: Sequence[int], start: str = "constrained"
) -> np.ndarray:
    """The ``(d1, d2, theta)`` points a greedy ``policy`` visits on ``env`` from ``seeds``.

    ``env`` is a single-herder ``herding_v0.parallel_env`` with abstract actions; ``policy``
    maps a feature point to an action.
    """
    points: list[tuple[float, float, float]] = []
    for seed in seeds:
        _, infos = env.reset(seed=int(seed), options={"start": start})
        while env.agents:
            feats = info_features(infos["herder_0"])
            points.append(feats)
            _, _, _, _, infos = env.step({"herder_0": policy(feats)})
    return np.asarray(points, dtype=np.float64).reshape(-1, 3)


def fit_cart(points: np.ndarray, labels: np.ndarray, leaves: int, seed: int) -> Any:
    """A fitted ``DecisionTreeClassifier(max_leaf_nodes=leaves)`` (best-first growth)."""
    if leaves < 2:
        raise ValueError(f"leaves={leaves!r} is not valid; expected an integer >= 2")
    model = _sklearn_tree()(max_leaf_nodes=leaves, random_state=seed)
    model.fit(points, labels)
    return model


def learner_from_cart(
    model: Any,
    n_actions: int,
    low: Sequence[float] = DEFAULT_LOW,
    high: Sequence[float] = DEFAULT_HIGH,
    seed: int = 0,
) -> QLearner:
    """A fixed tree learner acting as the fitted CART ``model`` does.

    scikit-learn sends ``x[f] <= t`` left; the tree sends ``x[f] < t'`` left, so each threshold
    becomes ``t' = nextafter(t, inf)`` and both trees route every point alike. A CART threshold
    outside a node's box (possible only for points outside the root box) sends the whole box one
    way and is not split. Each leaf's Q row is 1 for the CART leaf's class, 0 elsewhere.
    """
    tree = TreeRepresentation(low, high, n_s=FIXED_N_S, seed=seed)
    learner = QLearner(tree, n_actions, seed=seed, epsilon=0.0)
    cart = model.tree_
    classes = np.asarray(model.classes_, dtype=np.intp)
    pending = [(0, 0)]  # (CART node, our leaf)
    leaf_class: dict[int, int] = {}
    while pending:
        node, leaf = pending.pop()
        left, right = int(cart.children_left[node]), int(cart.children_right[node])
        if left < 0:
            leaf_class[leaf] = int(classes[int(np.argmax(cart.value[node][0]))])
            continue
        dim = int(cart.feature[node])
        threshold = float(np.nextafter(cart.threshold[node], np.inf))
        lo, hi = tree.bounds(leaf)
        if threshold <= lo[dim]:
            pending.append((right, leaf))
        elif threshold >= hi[dim]:
            pending.append((left, leaf))
        else:
            below, above = tree.split_leaf(leaf, dim, threshold, learner.table)
            pending += [(left, below), (right, above)]
    for leaf, action in leaf_class.items():
        row = [0.0] * n_actions
        row[action] = 1.0
        learner.table.set_row(leaf, row)
    return learner


@dataclass
class DistillResult:
    """The chosen tree learner and what each candidate size scored on the validation starts.

    Attributes:
        learner: the fixed tree learner of the chosen size.
        leaves: the chosen ``max_leaf_nodes``.
        scores: per candidate size, ``{"constrained": rate, "unconstrained": rate,
            "leaves": leaves actually grown}`` on the validation starts.
        points: size of the final training set (teacher rollouts plus DAgger points).
    """

    learner: QLearner
    leaves: int
    scores: dict[int, dict[str, float]] = field(default_factory=dict)
    points: dict[int, int] = field(default_factory=dict)


def _greedy_success(env: Any, learner: QLearner, seeds: Sequence[int], start: str) -> float:
    wins = sum(
        run_episode(env, learner, int(seed), {"start": start}, learn=False, greedy=True).success
        for seed in seeds
    )
    return wins / len(seeds) if seeds else 0.0


def distil(
    teacher: QLearner,
    env: Any,
    sizes: Sequence[int],
    train_seeds: Sequence[int],
    validation_seeds: Sequence[int],
    dagger_rounds: int = 3,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> DistillResult:
    """Distil ``teacher`` into a CART tree of each size in ``sizes``; keep the best on validation.

    Round 0 labels the points the teacher's greedy policy visits from ``train_seeds``
    (constrained starts); each of ``dagger_rounds`` rounds adds the points the current tree
    visits from the same seeds, labelled by the teacher, and refits. Each size is scored by its
    mean greedy success on ``validation_seeds`` with constrained and with unconstrained starts;
    the best mean wins, ties going to the smaller tree.
    """
    if not sizes:
        raise ValueError("sizes is empty; expected candidate tree sizes (max_leaf_nodes)")
    base = collect_features(env, lambda f: teacher.act(f, greedy=True), train_seeds)
    base_labels = teacher_labels(teacher, base)
    result: DistillResult | None = None
    best_score = -1.0
    scores: dict[int, dict[str, float]] = {}
    points: dict[int, int] = {}
    for size in sizes:
        data, labels = base, base_labels
        model = fit_cart(data, labels, size, seed)
        for _ in range(dagger_rounds):
            student = learner_from_cart(model, teacher.n_actions, seed=seed)
            visited = collect_features(env, lambda f, s=student: s.act(f, greedy=True), train_seeds)
            data = np.concatenate([data, visited])
            labels = np.concatenate([labels, teacher_labels(teacher, visited)])
            model = fit_cart(data, labels, size, seed)
        student = learner_from_cart(model, teacher.n_actions, seed=seed)
        rates = {
            start: _greedy_success(env, student, validation_seeds, start)
            for start in ("constrained", "unconstrained")
        }
        scores[size] = {**rates, "leaves": float(student.n_states)}
        points[size] = len(data)
        score = (rates["constrained"] + rates["unconstrained"]) / 2
        if progress is not None:
            progress(f"k={size}: {student.n_states} leaves, validation {rates}")
        if score > best_score:
            best_score = score
            result = DistillResult(student, size)
    assert result is not None  # sizes is not empty
    result.scores = scores
    result.points = points
    return result
