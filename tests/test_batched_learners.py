"""BatchedGridLearners: B grid Q-learners in one table equal B sequential QLearners bit for bit."""

import math

import numpy as np
import pytest
from _batched import drive

from policies import GridRepresentation, QLearner, load, save
from policies.batched import BatchedGridLearners
from policies.schedules import ExponentialDecay, LinearDecay

SEEDS = [3, 11, 0, 42, 7]


def _points(rng: np.random.Generator, b: int) -> np.ndarray:
    """Feature points (d1, d2, theta) that also fall outside the grid's box (clamped cells)."""
    return np.column_stack(
        [rng.uniform(-0.5, 7.0, b), rng.uniform(-0.5, 7.0, b), rng.uniform(-math.pi, math.pi, b)]
    )


def _learners(seeds, **kwargs) -> list[QLearner]:
    return [QLearner(GridRepresentation(), 6, seed=s, **kwargs) for s in seeds]


def _drive(batch, learners, steps: int, seed: int, greedy_every: int = 0):
    """The same random transitions for the batch and for each learner one by one; every
    action, TD error and episode end compared as it happens."""

    def transition(rng, feats, actions):
        rewards = rng.normal(size=len(feats)).astype(np.float32)  # the env's are float32
        terminated = rng.random(len(feats)) < 0.05
        return rewards, terminated, _points(rng, len(feats))

    def greedy(t: int) -> bool:
        return bool(greedy_every) and t % greedy_every == 0

    drive(batch, learners, steps, np.random.default_rng(seed), _points, transition, greedy)


def _assert_same(batch: BatchedGridLearners, learners: list[QLearner]) -> None:
    for i, (lr, twin) in enumerate(zip(learners, batch.to_learners(), strict=True)):
        assert np.array_equal(twin.table.to_array(), lr.table.to_array())
        assert twin.updates == lr.updates and twin.episodes == lr.episodes
        assert twin.visited == lr.visited == batch.visited[i]
        assert twin.alpha == lr.alpha and twin.epsilon == lr.epsilon
        assert twin.random_state()[0] == lr.random_state()[0]
        assert twin.random_state()[1] == lr.random_state()[1]


def test_a_batch_equals_sequential_learners_on_the_same_transitions():
    batch = BatchedGridLearners(GridRepresentation(), 6, SEEDS, epsilon=0.3)
    learners = _learners(SEEDS, epsilon=0.3)
    # several uniform blocks' worth of steps: the early fetch of a block must not matter
    _drive(batch, learners, steps=5000, seed=1, greedy_every=7)
    _assert_same(batch, learners)


def test_schedules_by_update_and_by_episode_move_as_the_learners_do():
    kwargs = {
        "alpha": ExponentialDecay(0.5, 0.999, 0.05, unit="update"),
        "epsilon": LinearDecay(0.9, 0.05, 300, unit="episode"),
    }
    batch = BatchedGridLearners(GridRepresentation(), 6, SEEDS, **kwargs)
    learners = _learners(SEEDS, **kwargs)
    _drive(batch, learners, steps=2000, seed=2)
    _assert_same(batch, learners)
    assert len(set(batch.epsilon.tolist())) > 1  # the learners' episodes differ


def test_converting_to_learners_and_back_continues_the_same_run(tmp_path):
    batch = BatchedGridLearners(GridRepresentation(), 6, SEEDS[:3], epsilon=0.2)
    twins = _learners(SEEDS[:3], epsilon=0.2)
    _drive(batch, twins, steps=700, seed=3)
    # through QLearners and the policy files, then on: still the same as the learners
    saved = [save(lr, tmp_path / f"l{i}.npz") for i, lr in enumerate(batch.to_learners())]
    again = BatchedGridLearners.from_learners([load(p) for p in saved])
    _drive(again, twins, steps=700, seed=4)
    _assert_same(again, twins)


def test_cells_are_the_grids_states():
    grid = GridRepresentation()
    batch = BatchedGridLearners(grid, 6, [0, 1, 2, 3])
    rng = np.random.default_rng(5)
    for _ in range(50):
        pts = _points(rng, 4)
        assert batch.cells(pts).tolist() == [grid.index(tuple(p)) for p in pts]


def test_bad_input_is_refused_with_what_was_expected():
    batch = BatchedGridLearners(GridRepresentation(), 6, [0, 1])
    with pytest.raises(ValueError, match=r"expected \(2, 3\)"):
        batch.act(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        batch.act(np.array([[0.0, 0.0, np.nan], [0.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"\[0, 6\)"):
        batch.update(np.zeros((2, 3)), [0, 6], [0.0, 0.0], np.zeros((2, 3)), [False, False])
    with pytest.raises(ValueError, match="GridRepresentation"):
        BatchedGridLearners("grid", 6, [0])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seeds"):
        BatchedGridLearners(GridRepresentation(), 6, [])
    other = QLearner(GridRepresentation(bins=(8, 8, 8)), 6, seed=1)
    with pytest.raises(ValueError, match=r"learners\[1\] differs"):
        BatchedGridLearners.from_learners([QLearner(GridRepresentation(), 6, seed=0), other])


def _lockstep(num_envs: int, trials: int, backend: str = "numba"):
    from herd_marl.envs import herding_v0
    from policies.lockstep import train_lockstep

    env = herding_v0.vector_env(num_envs, num_sheep=5, backend=backend, seed=9, max_cycles=150)
    batch = BatchedGridLearners(GridRepresentation(), 6, list(range(num_envs)), epsilon=0.2)
    records = []
    train_lockstep(env, batch, trials, records.append)
    return batch, records


def test_lockstep_training_gives_every_learner_its_trials_and_one_update_per_step():
    batch, records = _lockstep(3, 6)
    for b in range(3):
        mine = [r for r in records if r.learner == b]
        assert [r.trial for r in mine] == list(range(6))
        assert sum(r.steps for r in mine) == batch.updates[b]
        assert batch.episodes[b] == 6
        assert all(r.steps == 150 for r in mine if not r.success)
        assert mine[-1].visited == batch.visited[b]


def test_a_learners_lockstep_run_does_not_depend_on_the_others():
    alone, records_alone = _lockstep(1, 5)
    together, records = _lockstep(3, 5)
    assert [r for r in records if r.learner == 0] == records_alone
    assert np.array_equal(together.q[0], alone.q[0])


def test_lockstep_benchmark_writes_both_backends_times_and_successes(tmp_path):
    import json

    from benchmarks.lockstep import main

    out = tmp_path / "lockstep.json"
    main(["--methods", "AA", "--seeds", "0", "1", "--trials", "8", "--out", str(out)])
    result = json.loads(out.read_text())
    (row,) = result["rows"]
    for backend in ("pymunk", "vector"):
        r = row[backend]
        assert r["seconds"] > 0 and r["trials_per_s"] == pytest.approx(16 / r["seconds"])
        mean, low, high = r["last_quarter_success"]
        assert 0.0 <= mean <= 1.0 and (math.isnan(low) or low <= mean <= high)
    assert row["speedup"] == pytest.approx(
        row["vector"]["trials_per_s"] / row["pymunk"]["trials_per_s"]
    )
    assert "| AA | vector |" in out.with_suffix(".md").read_text()


def test_the_compiled_loop_and_sequential_qlearners_run_the_same_lockstep_training():
    from herd_marl.envs import herding_v0
    from policies.lockstep import SequentialLearners, train_lockstep

    def run(make):
        env = herding_v0.vector_env(3, num_sheep=5, seed=4, max_cycles=120)
        learners = make([QLearner(GridRepresentation(), 6, seed=s, epsilon=0.3) for s in range(3)])
        records = []
        train_lockstep(env, learners, 5, records.append)
        return learners, records

    from policies.lockstep import _compiled

    probe = herding_v0.vector_env(3, num_sheep=5, seed=4, max_cycles=120)
    grid = [QLearner(GridRepresentation(), 6, seed=s) for s in range(3)]
    # the batch takes the compiled loop, the QLearners the Python one: the two must agree
    assert _compiled(probe, BatchedGridLearners.from_learners(grid))
    assert not _compiled(probe, SequentialLearners(grid))
    batch, batch_records = run(BatchedGridLearners.from_learners)
    seq, seq_records = run(SequentialLearners)
    assert batch_records == seq_records
    for b, lr in enumerate(seq.learners):
        assert np.array_equal(batch.q[b], lr.table.to_array())


def test_tree_learners_train_in_lockstep_through_their_own_representation():
    from herd_marl.envs import herding_v0
    from policies import TreeRepresentation
    from policies.lockstep import SequentialLearners, train_lockstep

    env = herding_v0.vector_env(2, num_sheep=5, seed=1, max_cycles=120)
    trees = [TreeRepresentation(n_s=50, seed=10 + s) for s in range(2)]
    learners = SequentialLearners([QLearner(t, 6, seed=s) for s, t in enumerate(trees)])
    records = []
    train_lockstep(env, learners, 6, records.append)
    assert sorted((r.learner, r.trial) for r in records) == [
        (b, t) for b in (0, 1) for t in range(6)
    ]
    for b, lr in enumerate(learners.learners):
        assert lr.updates == sum(r.steps for r in records if r.learner == b)
        assert lr.episodes == 6 and trees[b].clock == lr.updates


def test_several_herders_per_sub_env_train_as_independent_learners():
    """With M herders, learner e * M + h is herder h of sub-env e: the compiled loop equals
    the Python loop over QLearners, and a sub-env's herders end their trials together."""
    from herd_marl.envs import herding_v0
    from policies.lockstep import SequentialLearners, train_lockstep

    def run(make):
        env = herding_v0.vector_env(2, num_herders=3, num_sheep=5, seed=4, max_cycles=80)
        learners = make([QLearner(GridRepresentation(), 6, seed=s, epsilon=0.3) for s in range(6)])
        records = []
        train_lockstep(env, learners, 4, records.append, start_seeds=lambda b, t: 10 * b + t)
        return learners, records

    batch, batch_records = run(BatchedGridLearners.from_learners)
    seq, seq_records = run(SequentialLearners)
    assert batch_records == seq_records
    for b, lr in enumerate(seq.learners):
        assert np.array_equal(batch.q[b], lr.table.to_array())
    by = {(r.learner, r.trial): r for r in batch_records}
    for e in range(2):
        for t in range(4):
            team = [by[(3 * e + h, t)] for h in range(3)]
            assert len({(r.success, r.steps, r.returns) for r in team}) == 1
    assert not np.array_equal(batch.q[0], batch.q[1])  # each herder learns on its own
