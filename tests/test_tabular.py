"""The grid representation, the Q table, the eq. 5 learner, schedules and independent learners."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from gymnasium.spaces import Discrete

from policies import (
    ConstantSchedule,
    ExponentialDecay,
    GridRepresentation,
    IndependentLearners,
    InverseTimeDecay,
    LinearDecay,
    QLearner,
    QTable,
    StateRepresentation,
    TreeRepresentation,
)
from policies.schedules import as_schedule, schedule_from_dict

# --- eq. 5 golden values ------------------------------------------------------------------------


def two_state_learner(alpha: float = 0.5, gamma: float = 0.5) -> QLearner:
    """A 1-D grid of two states: x in [0, 1) is state 0, x in [1, 2) state 1; two actions."""
    return QLearner(GridRepresentation(bins=(2,), low=(0.0,), high=(2.0,)), 2, alpha, gamma, 0.0, 0)


def test_golden_q_updates_by_hand() -> None:
    learner = two_state_learner()
    s0, s1 = (0.5,), (1.5,)
    # 1. non-terminal from Q = 0: target = 1 + 0.5 * 0 = 1, td = 1, Q(0, 0) = 0.5
    assert learner.update(s0, 0, 1.0, s1, False) == 1.0
    assert learner.table.rows == [[0.5, 0.0], [0.0, 0.0]]
    assert learner.last_delta_q == 0.5
    # 2. non-terminal bootstrapping from state 0: target = 0.25 + 0.5 * 0.5 = 0.5, Q(1, 1) = 0.25
    assert learner.update(s1, 1, 0.25, s0, False) == 0.5
    assert learner.table.rows == [[0.5, 0.0], [0.0, 0.25]]
    # 3. terminal: no bootstrap, target = r = 2, td = 1.5, Q(0, 0) = 0.5 + 0.75 = 1.25
    assert learner.update(s0, 0, 2.0, s1, True) == 1.5
    assert learner.table.rows == [[1.25, 0.0], [0.0, 0.25]]
    assert learner.last_td_error == 1.5
    assert learner.last_delta_q == 0.75
    assert learner.updates == 3


def test_truncation_bootstraps_but_termination_does_not() -> None:
    trunc, term = two_state_learner(), two_state_learner()
    for lrn in (trunc, term):
        lrn.table.rows[1] = [0.0, 4.0]
    # truncation is an ordinary (non-terminal) update: target = 1 + 0.5 * 4 = 3
    assert trunc.update((0.5,), 1, 1.0, (1.5,), False) == 3.0
    assert trunc.table.rows[0] == [0.0, 1.5]
    assert term.update((0.5,), 1, 1.0, (1.5,), True) == 1.0
    assert term.table.rows[0] == [0.0, 0.5]


def test_golden_update_with_paper_defaults() -> None:
    learner = QLearner(GridRepresentation(), 6, seed=0)  # alpha 0.1, gamma 0.99
    a, b = (1.0, 2.0, 0.5), (1.0, 1.9, 0.5)
    assert learner.update(b, 3, 1.0, a, True) == 1.0
    assert learner.q_values(b)[3] == 0.1
    td = learner.update(a, 2, -0.01, b, False)
    assert td == -0.01 + 0.99 * 0.1
    assert learner.q_values(a)[2] == 0.1 * (-0.01 + 0.99 * 0.1)
    assert learner.q_values(a)[2] == pytest.approx(0.0089, rel=1e-14)
    # eq. 5 in the paper's form, (1 - alpha) Q + alpha target, agrees to rounding
    assert learner.q_values(a)[2] == pytest.approx(0.9 * 0.0 + 0.1 * 0.089, abs=1e-17)


def test_update_rejects_bad_action() -> None:
    learner = two_state_learner()
    with pytest.raises(ValueError, match=r"action=2 .*\[0, 2\)"):
        learner.update((0.5,), 2, 0.0, (0.5,), False)
    with pytest.raises(ValueError, match="action=-1"):
        learner.update((0.5,), -1, 0.0, (0.5,), False)


# --- grid indexing --------------------------------------------------------------------------------


def test_grid_index_at_the_edges() -> None:
    grid = GridRepresentation()
    assert grid.size == grid.n_states == 16 * 16 * 32
    assert grid.strides == (512, 32, 1)
    below_pi = math.nextafter(math.pi, 0.0)
    assert grid.index((0.0, 0.0, -math.pi)) == 0
    assert grid.index((6.4, 6.4, below_pi)) == 15 * 512 + 15 * 32 + 31
    assert grid.cell(grid.index((0.0, 6.4, below_pi))) == (0, 15, 31)
    assert grid.cell(grid.index((6.4, 0.0, -math.pi))) == (15, 0, 0)
    # clamped outside the box: d = max and beyond, theta = pi, negative distances
    assert grid.cell(grid.index((100.0, -1.0, math.pi))) == (15, 0, 31)
    assert grid.cell(grid.index((-0.1, 7.0, -4.0))) == (0, 15, 0)
    # interior: bins of 0.4 m and pi/16 rad
    assert grid.cell(grid.index((0.41, 0.79, 0.0))) == (1, 1, 16)
    assert grid.cell(grid.index((6.39, 3.2, -0.01))) == (15, 8, 15)


def test_grid_index_accepts_arrays_lists_and_tuples_alike() -> None:
    grid = GridRepresentation()
    point = (2.3, 4.1, -1.2)
    expected = grid.index(point)
    assert grid.index(list(point)) == expected
    assert grid.index(np.array(point)) == expected
    assert grid.index(np.array(point, dtype=np.float32)) == expected
    # the unrolled 3-feature index equals the generic one everywhere
    rng = np.random.default_rng(0)
    pts = rng.uniform((-1, -1, -4), (8, 8, 4), size=(2000, 3))
    assert all(grid.index(p) == GridRepresentation.index(grid, p) for p in pts.tolist())


def test_grid_index_rejects_nan() -> None:
    with pytest.raises(ValueError):
        GridRepresentation().index((math.nan, 1.0, 0.0))


def test_grid_cell_bounds_contain_their_points() -> None:
    grid = GridRepresentation()
    rng = np.random.default_rng(1)
    for p in rng.uniform((0, 0, -math.pi), (6.4, 6.4, math.pi), size=(200, 3)).tolist():
        lo, hi = grid.bounds(grid.index(p))
        assert all(
            lo_i - 1e-12 <= x <= hi_i + 1e-12 for x, lo_i, hi_i in zip(p, lo, hi, strict=True)
        )
    assert grid.bounds(0) == ((0.0, 0.0, -math.pi), (0.4, 0.4, -math.pi + math.pi / 16))


def test_grid_counts_visited_on_update_only() -> None:
    learner = QLearner(GridRepresentation(), 6, seed=0)
    p, q = (1.0, 1.0, 0.0), (2.0, 2.0, 1.0)
    learner.act(p)
    learner.q_values(q)
    assert learner.visited == 0
    learner.update(p, 0, 0.0, q, False)
    learner.update(p, 1, 0.0, q, False)
    learner.update(q, 1, 0.0, p, True)
    assert learner.visited == 2
    assert learner.representation.visited_states() == sorted(
        [learner.representation.index(p), learner.representation.index(q)]
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bins": (16, 0, 32)}, "bins="),
        ({"bins": ()}, "bins="),
        ({"bins": (16, 16)}, "low=.* length 3; expected 2"),
        ({"low": (0.0, 0.0, 1.0), "high": (6.4, 6.4, 1.0)}, r"low\[2\]=1.0, high\[2\]=1.0"),
        ({"high": (6.4, math.inf, math.pi)}, r"high\[1\]=inf"),
    ],
)
def test_grid_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GridRepresentation(**kwargs)


def test_grid_round_trips_through_dict() -> None:
    grid = GridRepresentation(bins=(4, 5, 6), low=(0, 1, 2), high=(1, 2, 3))
    learner = QLearner(grid, 2, seed=0)
    learner.update((0.1, 1.1, 2.1), 0, 1.0, (0.9, 1.9, 2.9), False)
    copy = GridRepresentation.from_dict(grid.to_dict())
    assert copy.to_dict() == grid.to_dict()
    assert copy.visited == 1


# --- acting ---------------------------------------------------------------------------------------


def test_greedy_action_is_the_argmax() -> None:
    learner = QLearner(GridRepresentation(), 6, epsilon=0.0, seed=0)
    p = (1.0, 1.0, 0.0)
    learner.table.rows[learner.representation.index(p)] = [0.0, 0.2, 0.1, -1.0, 0.2001, 0.0]
    assert {learner.act(p) for _ in range(50)} == {4}
    assert learner.greedy_action(p) == 4
    np.testing.assert_array_equal(learner.q_values(p), [0.0, 0.2, 0.1, -1.0, 0.2001, 0.0])


def test_ties_are_broken_uniformly_at_random() -> None:
    learner = QLearner(GridRepresentation(), 6, epsilon=0.0, seed=3)
    p = (1.0, 1.0, 0.0)
    learner.table.rows[learner.representation.index(p)] = [0.0, 1.0, 0.0, 1.0, 1.0, 0.0]
    counts = np.bincount([learner.act(p) for _ in range(6000)], minlength=6)
    assert counts[[0, 2, 5]].tolist() == [0, 0, 0]
    assert all(1800 < c < 2200 for c in counts[[1, 3, 4]])


def test_epsilon_one_is_uniformly_random() -> None:
    learner = QLearner(GridRepresentation(), 6, epsilon=1.0, seed=4)
    p = (1.0, 1.0, 0.0)
    learner.table.rows[learner.representation.index(p)] = [9.0, 0, 0, 0, 0, 0]
    counts = np.bincount([learner.act(p) for _ in range(6000)], minlength=6)
    assert all(850 < c < 1150 for c in counts)
    assert learner.act(p, greedy=True) == 0


def test_exploration_rate_matches_epsilon() -> None:
    learner = QLearner(GridRepresentation(), 6, epsilon=0.1, seed=5)
    p = (1.0, 1.0, 0.0)
    learner.table.rows[learner.representation.index(p)] = [9.0, 0, 0, 0, 0, 0]
    non_greedy = sum(learner.act(p) != 0 for _ in range(20000))
    # epsilon * 5/6 of the steps pick another action
    assert non_greedy / 20000 == pytest.approx(0.1 * 5 / 6, abs=0.01)


def test_same_seed_same_actions_and_values() -> None:
    def run(seed: int) -> tuple[list[int], np.ndarray]:
        learner = QLearner(GridRepresentation(), 6, seed=seed)
        rng = np.random.default_rng(0)
        pts = rng.uniform((0, 0, -3), (6, 6, 3), size=(3000, 3)).tolist()
        actions = []
        for f, f2 in itertools.pairwise(pts):
            a = learner.act(f)
            actions.append(a)
            learner.update(f, a, f2[1] - f[1], f2, False)
        return actions, learner.table.to_array()

    a1, q1 = run(11)
    a2, q2 = run(11)
    a3, _ = run(12)
    assert a1 == a2
    np.testing.assert_array_equal(q1, q2)
    assert a1 != a3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_actions": 0}, "n_actions=0"),
        ({"n_actions": 2.5}, "n_actions=2.5"),
        ({"gamma": 1.5}, r"gamma=1.5 .*\[0, 1\]"),
        ({"alpha": 0.0}, r"alpha=0.0 .*\(0, 1\]"),
        ({"alpha": 1.5}, "alpha=1.5"),
        ({"alpha": "fast"}, "alpha='fast'"),
        ({"epsilon": -0.1}, r"epsilon=-0.1 .*\[0, 1\]"),
        ({"seed": -1}, "seed=-1"),
        ({"seed": 1.5}, "seed=1.5"),
    ],
)
def test_learner_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    args = {"n_actions": 6, **kwargs}
    with pytest.raises(ValueError, match=match):
        QLearner(GridRepresentation(), **args)


def test_learner_rejects_a_non_representation() -> None:
    with pytest.raises(ValueError, match="representation="):
        QLearner(object(), 6)  # type: ignore[arg-type]


def test_both_representations_follow_the_protocol() -> None:
    assert isinstance(GridRepresentation(), StateRepresentation)
    assert isinstance(TreeRepresentation(), StateRepresentation)


def test_q_table_grows_by_copying_rows() -> None:
    table = QTable(2, 3)
    table.set_row(1, [1.0, 2.0, 3.0])
    assert table.append_copy(1) == 2
    table.rows[2][0] = 7.0
    assert table.rows[1] == [1.0, 2.0, 3.0]
    assert table.rows[2] == [7.0, 2.0, 3.0]
    np.testing.assert_array_equal(QTable.from_array(table.to_array()).to_array(), table.to_array())
    with pytest.raises(ValueError, match="n_actions=3"):
        table.set_row(0, [1.0])
    with pytest.raises(ValueError, match="n_states=0"):
        QTable(0, 3)


def test_stats_report_what_a_benchmark_records() -> None:
    learner = QLearner(GridRepresentation(), 6, seed=0)
    learner.update((1.0, 1.0, 0.0), 0, 1.0, (1.0, 1.0, 0.1), True)
    stats = learner.stats()
    assert stats["states"] == 8192
    assert stats["visited"] == 1
    assert stats["updates"] == 1
    assert stats["last_td_error"] == 1.0
    assert stats["last_delta_q"] == pytest.approx(0.1)


# --- schedules ------------------------------------------------------------------------------------


def test_schedule_values() -> None:
    assert ConstantSchedule(0.1)(10**9) == 0.1
    exp = ExponentialDecay(1.0, 0.5, minimum=0.1)
    assert [exp(t) for t in range(5)] == [1.0, 0.5, 0.25, 0.125, 0.1]
    lin = LinearDecay(1.0, 0.0, steps=4)
    assert [lin(t) for t in range(6)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    inv = InverseTimeDecay(0.5, scale=10.0, power=1.0)
    assert [inv(t) for t in (0, 10, 30)] == [0.5, 0.25, 0.125]


def test_schedules_round_trip_and_validate() -> None:
    for sched in (
        ConstantSchedule(0.2),
        ExponentialDecay(0.3, 0.99, 0.01, unit="update"),
        LinearDecay(0.5, 0.05, 100),
        InverseTimeDecay(0.5, 1000.0, 0.75),
    ):
        assert schedule_from_dict(sched.to_dict()) == sched
    assert as_schedule(0.3, "alpha") == ConstantSchedule(0.3)
    with pytest.raises(ValueError, match=r"rate=1\.5"):
        ExponentialDecay(1.0, 1.5)
    with pytest.raises(ValueError, match="steps=0"):
        LinearDecay(1.0, 0.0, 0)
    with pytest.raises(ValueError, match="unit='trial'"):
        LinearDecay(1.0, 0.0, 5, unit="trial")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="schedule type 'Cosine'"):
        schedule_from_dict({"type": "Cosine"})


def test_learner_advances_schedules_by_update_and_by_episode() -> None:
    learner = two_state_learner()
    learner = QLearner(
        learner.representation,
        2,
        alpha=LinearDecay(0.5, 0.25, 2, unit="update"),
        epsilon=ExponentialDecay(0.8, 0.5, unit="episode"),
        seed=0,
    )
    assert (learner.alpha, learner.epsilon) == (0.5, 0.8)
    assert learner.update((0.5,), 0, 1.0, (0.5,), True) == 1.0
    assert learner.table.rows[0][0] == 0.5  # used alpha_0 = 0.5
    assert learner.alpha == 0.375
    learner.update((0.5,), 0, 1.0, (0.5,), True)
    assert learner.table.rows[0][0] == 0.5 + 0.375 * 0.5
    assert learner.alpha == 0.25
    assert learner.epsilon == 0.8
    learner.end_episode()
    learner.end_episode()
    assert learner.epsilon == 0.2
    assert learner.episodes == 2


# --- independent learners ---------------------------------------------------------------------


class _FakeParallelEnv:
    possible_agents = ("herder_0", "herder_1")

    def action_space(self, agent: str) -> Discrete:
        return Discrete(6)


def test_independent_learners_route_the_env_dicts() -> None:
    team = IndependentLearners.for_env(_FakeParallelEnv(), lambda s: GridRepresentation(), seed=0)
    assert team.agents == ["herder_0", "herder_1"]
    assert len(team) == 2
    assert team["herder_0"].seed != team["herder_1"].seed
    feats = {"herder_0": (1.0, 1.0, 0.0), "herder_1": (2.0, 1.0, 0.5)}
    nxt = {"herder_0": (1.0, 0.9, 0.0), "herder_1": (2.0, 0.9, 0.5)}
    actions = team.act(feats)
    assert set(actions) == {"herder_0", "herder_1"}
    assert all(0 <= a < 6 for a in actions.values())
    td = team.update(
        feats,
        actions,
        {"herder_0": 1.0, "herder_1": 1.0},
        nxt,
        {"herder_0": True, "herder_1": True},
    )
    assert td == {"herder_0": 1.0, "herder_1": 1.0}
    assert team["herder_1"].q_values(feats["herder_1"])[actions["herder_1"]] == pytest.approx(0.1)
    team.end_episode()
    assert all(s["episodes"] == 1 for s in team.stats().values())
    # only agents still present are acted for
    assert set(team.act({"herder_1": (2.0, 1.0, 0.5)})) == {"herder_1"}


def test_independent_learners_are_seeded_reproducibly() -> None:
    def seeds(root: int) -> list[int | None]:
        team = IndependentLearners.for_env(
            _FakeParallelEnv(), lambda s: TreeRepresentation(seed=s), seed=root
        )
        return [team[a].seed for a in team] + [team[a].representation.seed for a in team]

    assert seeds(3) == seeds(3)
    assert seeds(3) != seeds(4)


def test_independent_learners_reject_bad_input() -> None:
    with pytest.raises(ValueError, match="at least one agent"):
        IndependentLearners({})
    with pytest.raises(ValueError, match=r"learners\['a'\]"):
        IndependentLearners({"a": "not a learner"})  # type: ignore[dict-item]
