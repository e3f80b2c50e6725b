"""Distillation into CART trees, the tree's text/DOT export, and exact save/load of the new
tree learners (AA:distilled, AA+DTB:value)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from herd_marl.actions import ABSTRACT_COMMANDS
from policies import QLearner, TreeRepresentation, load, save
from policies.export import tree_to_dot, tree_to_text

pytest.importorskip("sklearn", reason="distillation needs scikit-learn: pip install -e '.[paper]'")

from policies.distill import fit_cart, learner_from_cart, teacher_labels


def hand_tree() -> QLearner:
    """theta < 0: approach from the right; else d2 < 2 m: go toward, otherwise go around left."""
    tree = TreeRepresentation(seed=0, n_s=2**62)
    learner = QLearner(tree, 6, seed=0, epsilon=0.0)
    below, above = tree.split_leaf(0, 2, 0.0, learner.table)
    near, far = tree.split_leaf(above, 1, 2.0, learner.table)
    for leaf, action in ((below, 2), (near, 0), (far, 3)):
        row = [0.0] * 6
        row[action] = 1.0
        learner.table.set_row(leaf, row)
    return learner


def uniform_points(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform((0, 0, -math.pi), (6.4, 6.4, math.pi), size=(n, 3))


def test_distilling_a_hand_made_trees_labels_recovers_that_tree() -> None:
    teacher = hand_tree()
    points = uniform_points(20_000, 0)
    student = learner_from_cart(fit_cart(points, teacher_labels(teacher, points), 3, 0), 6)
    tree = student.representation
    assert isinstance(tree, TreeRepresentation)
    assert tree.leaves == 3 and tree.depth == 2
    assert sorted(e.dim for e in tree.splits) == [1, 2]
    for event in tree.splits:
        expected = 0.0 if event.dim == 2 else 2.0
        assert event.threshold == pytest.approx(expected, abs=0.01)
    test = uniform_points(20_000, 1)
    agree = np.mean([teacher.greedy_action(p) == student.greedy_action(p) for p in test])
    assert agree > 0.998


def test_the_fixed_tree_routes_like_the_cart_model() -> None:
    teacher = hand_tree()
    points = uniform_points(5000, 2)
    labels = teacher_labels(teacher, points)
    model = fit_cart(points, labels, 8, 0)
    student = learner_from_cart(model, 6)
    test = uniform_points(5000, 3)
    # thresholds t' = nextafter(t, inf) make "x < t'" the same test as CART's "x <= t"
    cart = model.predict(test)
    ours = [student.greedy_action(p) for p in test]
    assert list(cart) == ours
    on_thresholds = np.array([[1.0, float(t), 0.0] for t in model.tree_.threshold if t != -2])
    assert list(model.predict(on_thresholds)) == [student.greedy_action(p) for p in on_thresholds]


def test_text_export_of_a_known_tree_is_exact() -> None:
    assert tree_to_text(hand_tree(), ABSTRACT_COMMANDS) == (
        "theta < 0 rad: approach from the right  [leaf 1]\n"
        "theta >= 0 rad\n"
        "|   d2 < 2 m: go toward  [leaf 3]\n"
        "|   d2 >= 2 m: go around from the left  [leaf 4]\n"
    )


def test_dot_export_of_a_known_tree_is_exact() -> None:
    assert tree_to_dot(hand_tree(), ABSTRACT_COMMANDS, name="hand") == (
        'digraph "hand" {\n'
        "  node [fontname=Helvetica];\n"
        '  n0 [shape=box, label="theta < 0 rad?"];\n'
        '  n0 -> n1 [label="yes"];\n'
        '  n1 [shape=ellipse, label="approach from the right\\nleaf 1"];\n'
        '  n0 -> n2 [label="no"];\n'
        '  n2 [shape=box, label="d2 < 2 m?"];\n'
        '  n2 -> n3 [label="yes"];\n'
        '  n3 [shape=ellipse, label="go toward\\nleaf 3"];\n'
        '  n2 -> n4 [label="no"];\n'
        '  n4 [shape=ellipse, label="go around from the left\\nleaf 4"];\n'
        "}\n"
    )


def test_export_marks_ties_and_untrained_leaves_and_rejects_a_grid() -> None:
    tree = TreeRepresentation(seed=0)
    learner = QLearner(tree, 6, seed=0)
    assert tree_to_text(learner, ABSTRACT_COMMANDS) == "(one leaf): untrained  [leaf 0]\n"
    learner.table.set_row(0, [1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert "go toward | stop" in tree_to_text(learner, ABSTRACT_COMMANDS)
    from policies import GridRepresentation

    with pytest.raises(ValueError, match="expected a TreeRepresentation"):
        tree_to_text(QLearner(GridRepresentation(), 6, seed=0))


def assert_exact_copy(a: QLearner, b: QLearner) -> None:
    np.testing.assert_array_equal(a.table.to_array(), b.table.to_array())
    assert a.params() == b.params()
    assert a.representation.to_dict() == b.representation.to_dict()
    ta, tb = a.representation, b.representation
    assert isinstance(ta, TreeRepresentation) and isinstance(tb, TreeRepresentation)
    for n in range(ta.nodes_created):
        np.testing.assert_array_equal(ta.records(n), tb.records(n))
    assert a.random_state() == b.random_state()


def test_a_distilled_learner_round_trips_exactly(tmp_path: Path) -> None:
    teacher = hand_tree()
    points = uniform_points(3000, 4)
    student = learner_from_cart(fit_cart(points, teacher_labels(teacher, points), 6, 0), 6)
    copy = load(save(student, tmp_path / "distilled.npz"))
    assert isinstance(copy, QLearner)
    assert_exact_copy(student, copy)
    assert tree_to_text(copy) == tree_to_text(student)


@pytest.mark.parametrize("target", ["model", "mc"])
def test_a_value_tree_round_trips_and_continues_identically(target: str, tmp_path: Path) -> None:
    from test_value_split import _feed_tree

    def fresh() -> TreeRepresentation:
        return TreeRepresentation(
            seed=1, split_rule="value", value_target=target, buffer_size=3000, value_delta=0.3
        )

    learner = _feed_tree(fresh(), "sign", 12_000, 3)
    copy = load(save(learner, tmp_path / "value.npz"))
    assert isinstance(copy, QLearner)
    assert_exact_copy(learner, copy)
    for run in (learner, copy):
        rng = np.random.default_rng(9)
        for _ in range(3000):
            f = (1.0, 1.0, float(rng.uniform(-math.pi, math.pi)))
            run.update(f, run.act(f), float(rng.normal()), f, False)
        run.end_episode()
    assert_exact_copy(learner, copy)


def test_a_model_tree_with_empty_leaves_loads(tmp_path: Path) -> None:
    tree = TreeRepresentation(seed=0, split_rule="value", value_target="model")
    learner = QLearner(tree, 6, seed=0)
    tree.split_leaf(0, 2, 0.0, learner.table)  # two leaves, no records
    copy = load(save(learner, tmp_path / "empty.npz"))
    assert isinstance(copy, QLearner) and copy.representation.to_dict() == tree.to_dict()


def around(left_below: bool) -> QLearner:
    """Go around the flock from the left when theta < 0 and from the right otherwise (or the
    mirror): the two-leaf policy distillation finds for one herder."""
    tree = TreeRepresentation(seed=0, n_s=2**62)
    learner = QLearner(tree, 6, seed=0, epsilon=0.0)
    below, above = tree.split_leaf(0, 2, 0.0, learner.table)
    for leaf, action in ((below, 3 if left_below else 4), (above, 4 if left_below else 3)):
        row = [0.0] * 6
        row[action] = 1.0
        learner.table.set_row(leaf, row)
    return learner


def _clear_of_zero_theta(points: np.ndarray) -> np.ndarray:
    return points[np.abs(points[:, 2]) > 0.2]


def test_distil_recovers_a_two_leaf_teacher_and_is_the_team_version_with_one_herder() -> None:
    from herd_marl.envs import herding_v0
    from policies.distill import distil, distil_team

    env = herding_v0.parallel_env(num_sheep=5, action_type="abstract", max_cycles=40)
    teacher = around(True)
    args = ((2, 3), list(range(8)), [20, 21])
    one = distil(teacher, env, *args, dagger_rounds=1)
    team = distil_team({"herder_0": teacher}, env, *args, dagger_rounds=1)
    assert one.leaves == team.leaves and one.scores == team.scores
    assert one.points == {size: counts["herder_0"] for size, counts in team.points.items()}
    assert (
        one.learner.table.to_array().tolist() == team.learners["herder_0"].table.to_array().tolist()
    )
    points = _clear_of_zero_theta(uniform_points(2000, 3))
    np.testing.assert_array_equal(
        teacher_labels(one.learner, points), teacher_labels(teacher, points)
    )
    assert set(one.scores) == {2, 3} and all(
        set(score) == {"constrained", "unconstrained", "leaves"} for score in one.scores.values()
    )


def test_distil_team_gives_every_herder_its_own_teachers_tree() -> None:
    from herd_marl.envs import herding_v0
    from policies.distill import distil_team

    env = herding_v0.parallel_env(num_herders=2, num_sheep=5, action_type="abstract", max_cycles=40)
    teachers = {"herder_0": around(True), "herder_1": around(False)}
    result = distil_team(teachers, env, (2,), list(range(8)), [20], dagger_rounds=1)
    assert result.leaves == 2 and sorted(result.learners) == ["herder_0", "herder_1"]
    points = _clear_of_zero_theta(uniform_points(2000, 4))
    for agent, teacher in teachers.items():
        student = result.learners[agent]
        assert student.n_states == 2
        np.testing.assert_array_equal(
            teacher_labels(student, points), teacher_labels(teacher, points)
        )
    assert set(result.points[2]) == {"herder_0", "herder_1"}
    assert result.scores[2]["leaves"] == 2.0
