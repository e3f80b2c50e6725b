"""Q(lambda) eligibility traces of QLearner (``trace_decay``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from policies import GridRepresentation, QLearner, load, save

GRID = {"bins": (4, 1, 1), "low": (0.0, 0.0, -1.0), "high": (4.0, 1.0, 1.0)}


def chain(learner: QLearner, reward: float = 1.0) -> None:
    """One episode along cells 0 -> 1 -> 2 -> 3 with action 0, rewarded at the terminal step."""
    for x in range(3):
        f, f2 = (x + 0.5, 0.5, 0.0), (x + 1.5, 0.5, 0.0)
        learner.update(f, 0, reward if x == 2 else 0.0, f2, x == 2)
    learner.end_episode()


def test_traces_credit_every_step_of_the_episode() -> None:
    plain = QLearner(GridRepresentation(**GRID), 2, alpha=0.5, gamma=0.9, seed=0)
    traced = QLearner(GridRepresentation(**GRID), 2, alpha=0.5, gamma=0.9, seed=0, trace_decay=0.8)
    chain(plain)
    chain(traced)
    q_plain, q_traced = plain.table.to_array()[:, 0], traced.table.to_array()[:, 0]
    assert q_plain[:3].tolist() == [0.0, 0.0, 0.5]  # one-step: only the last step learns
    # with traces the terminal TD error 1.0 reaches back: e = (0.9 * 0.8)^k for k steps back
    assert q_traced[:3] == pytest.approx([0.5 * 0.72**2, 0.5 * 0.72, 0.5])
    assert traced.traces == {}  # cleared at the terminal step and at the end of the episode


def test_zero_trace_decay_is_one_step_q_learning_exactly() -> None:
    rng = np.random.default_rng(0)
    a = QLearner(GridRepresentation(), 6, seed=1)
    b = QLearner(GridRepresentation(), 6, seed=1, trace_decay=0.0)
    for _ in range(2000):
        f = tuple(rng.uniform((0, 0, -3), (6, 6, 3)).tolist())
        f2 = tuple(rng.uniform((0, 0, -3), (6, 6, 3)).tolist())
        r = float(rng.normal())
        a.update(f, a.act(f), r, f2, False)
        b.update(f, b.act(f), r, f2, False)
    np.testing.assert_array_equal(a.table.to_array(), b.table.to_array())


def test_traces_survive_save_and_load_mid_episode(tmp_path: Path) -> None:
    learner = QLearner(GridRepresentation(**GRID), 2, alpha=0.5, gamma=0.9, seed=0, trace_decay=0.8)
    learner.update((0.5, 0.5, 0.0), 1, 0.0, (1.5, 0.5, 0.0), False)
    learner.update((1.5, 0.5, 0.0), 0, 0.0, (2.5, 0.5, 0.0), False)
    copy = load(save(learner, tmp_path / "traced.npz"))
    assert isinstance(copy, QLearner)
    assert copy.traces == learner.traces and copy.trace_decay == 0.8
    for run in (learner, copy):
        run.update((2.5, 0.5, 0.0), 0, 1.0, (3.5, 0.5, 0.0), True)
    np.testing.assert_array_equal(learner.table.to_array(), copy.table.to_array())


def test_trace_decay_is_checked() -> None:
    with pytest.raises(ValueError, match=r"trace_decay=1\.0"):
        QLearner(GridRepresentation(), 6, trace_decay=1.0)
