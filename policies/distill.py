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

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policies.adapters import info_features, run_episode
from policies.dtb import TreeRepresentation
from policies.independent import IndependentLearners
from policies.qlearner import QLearner
from policies.tabular import DEFAULT_HIGH, DEFAULT_LOW

__all__ = [
    "FIXED_N_S",
    "DistillResult",
    "TeamDistillResult",
    "collect_features",
    "collect_team_features",
    "distil",
    "distil_team",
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


def collect_team_features(
    env: Any, policies: Mapping[str, Policy], seeds: Sequence[int], start: str = "constrained"
) -> dict[str, np.ndarray]:
    """The ``(d1, d2, theta)`` points each herder visits on ``env`` from ``seeds`` while every
    herder acts by its own greedy policy on its own features.

    ``env`` is a ``herding_v0.parallel_env`` with abstract actions; ``policies`` maps every
    herder to a function from its feature point to its action.
    """
    points: dict[str, list[tuple[float, float, float]]] = {agent: [] for agent in policies}
    for seed in seeds:
        _, infos = env.reset(seed=int(seed), options={"start": start})
        while env.agents:
            feats = {agent: info_features(infos[agent]) for agent in env.agents}
            for agent, point in feats.items():
                points[agent].append(point)
            _, _, _, _, infos = env.step({a: policies[a](feats[a]) for a in env.agents})
    return {a: np.asarray(p, dtype=np.float64).reshape(-1, 3) for a, p in points.items()}


def collect_features(
    env: Any, policy: Policy, seeds: Sequence[int], start: str = "constrained"
) -> np.ndarray:
    """The ``(d1, d2, theta)`` points a greedy ``policy`` visits on a single-herder ``env``
    from ``seeds`` (:func:`collect_team_features` with the one herder)."""
    return collect_team_features(env, {"herder_0": policy}, seeds, start)["herder_0"]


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


@dataclass
class TeamDistillResult:
    """:class:`DistillResult` for several herders, one tree each, all of the chosen size.

    Attributes:
        learners: ``{agent: fixed tree learner}`` of the chosen size.
        leaves: the chosen ``max_leaf_nodes``.
        scores: per candidate size, the team's validation success ``{"constrained": rate,
            "unconstrained": rate}`` and ``"leaves"``, the mean leaves grown per herder.
        points: per candidate size, the final training set of each herder.
    """

    learners: dict[str, QLearner]
    leaves: int
    scores: dict[int, dict[str, float]] = field(default_factory=dict)
    points: dict[int, dict[str, int]] = field(default_factory=dict)


def _greedy_success(
    env: Any, learner: QLearner | IndependentLearners, seeds: Sequence[int], start: str
) -> float:
    wins = sum(
        run_episode(env, learner, int(seed), {"start": start}, learn=False, greedy=True).success
        for seed in seeds
    )
    return wins / len(seeds) if seeds else 0.0


def _greedy_policies(learners: Mapping[str, QLearner]) -> dict[str, Policy]:
    return {a: (lambda f, lr=lr: lr.act(f, greedy=True)) for a, lr in learners.items()}


def _students(
    models: Mapping[str, Any], teachers: Mapping[str, QLearner], seed: int
) -> dict[str, QLearner]:
    """Each herder's fitted CART model as its fixed tree learner."""
    return {a: learner_from_cart(m, teachers[a].n_actions, seed=seed) for a, m in models.items()}


def distil_team(
    teachers: Mapping[str, QLearner],
    env: Any,
    sizes: Sequence[int],
    train_seeds: Sequence[int],
    validation_seeds: Sequence[int],
    dagger_rounds: int = 3,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> TeamDistillResult:
    """Distil each herder's ``teachers[agent]`` into a CART tree of each size in ``sizes``;
    keep the size whose team does best on validation.

    Round 0 labels the points each herder visits while the teachers act greedily from
    ``train_seeds`` (constrained starts), each with its own teacher; each of ``dagger_rounds``
    rounds adds the points each herder visits while the current trees act, labelled by its
    teacher, and refits. Each size is scored by the team's mean greedy success on
    ``validation_seeds`` with constrained and with unconstrained starts; the best mean wins,
    ties going to the smaller trees. A single-herder ``env`` with ``{"herder_0": teacher}`` is
    :func:`distil`.
    """
    if not sizes:
        raise ValueError("sizes is empty; expected candidate tree sizes (max_leaf_nodes)")
    agents = list(teachers)
    base = collect_team_features(env, _greedy_policies(teachers), train_seeds)
    base_labels = {a: teacher_labels(teachers[a], base[a]) for a in agents}
    result: TeamDistillResult | None = None
    best_score = -1.0
    scores: dict[int, dict[str, float]] = {}
    points: dict[int, dict[str, int]] = {}
    for size in sizes:
        data, labels = dict(base), dict(base_labels)
        models = {a: fit_cart(data[a], labels[a], size, seed) for a in agents}
        for _ in range(dagger_rounds):
            students = _students(models, teachers, seed)
            visited = collect_team_features(env, _greedy_policies(students), train_seeds)
            for a in agents:
                data[a] = np.concatenate([data[a], visited[a]])
                labels[a] = np.concatenate([labels[a], teacher_labels(teachers[a], visited[a])])
                models[a] = fit_cart(data[a], labels[a], size, seed)
        students = _students(models, teachers, seed)
        team: QLearner | IndependentLearners = (
            students[agents[0]] if len(agents) == 1 else IndependentLearners(students)
        )
        rates = {
            start: _greedy_success(env, team, validation_seeds, start)
            for start in ("constrained", "unconstrained")
        }
        leaves = float(np.mean([students[a].n_states for a in agents]))
        scores[size] = {**rates, "leaves": leaves}
        points[size] = {a: len(data[a]) for a in agents}
        score = (rates["constrained"] + rates["unconstrained"]) / 2
        if progress is not None:
            progress(f"k={size}: {leaves:g} leaves per herder, validation {rates}")
        if score > best_score:
            best_score = score
            result = TeamDistillResult(students, size)
    assert result is not None  # sizes is not empty
    result.scores = scores
    result.points = points
    return result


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
    the best mean wins, ties going to the smaller tree (:func:`distil_team` with one herder).
    """
    team = distil_team(
        {"herder_0": teacher},
        env,
        sizes,
        train_seeds,
        validation_seeds,
        dagger_rounds,
        seed,
        progress,
    )
    return DistillResult(
        team.learners["herder_0"],
        team.leaves,
        team.scores,
        {size: counts["herder_0"] for size, counts in team.points.items()},
    )
