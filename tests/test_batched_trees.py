"""BatchedTreeLearners: B tree Q-learners in arrays equal B sequential QLearners, splits too."""

import numpy as np
import pytest
from _batched import drive

from policies import QLearner, TreeRepresentation, load, save
from policies.batched_tree import BatchedTreeLearners

SEEDS = [3, 11, 0, 42]

# small buffers and a permissive M_o, so that random transitions split the trees often
FAST = {"n_s": 40, "min_records": 5, "sample_size": 10, "buffer_size": 60, "m_o": 0.6}


def _learners(seeds, tree=None, **kwargs) -> list[QLearner]:
    return [
        QLearner(TreeRepresentation(seed=100 + s, **(tree or FAST)), 6, seed=s, **kwargs)
        for s in seeds
    ]


def _points(rng: np.random.Generator, b: int) -> np.ndarray:
    return np.column_stack(
        [rng.uniform(0.0, 6.4, b), rng.uniform(0.0, 6.4, b), rng.uniform(-np.pi, np.pi, b)]
    )


def _drive(batch, learners, steps: int, seed: int, noise: float = 1.0) -> None:
    """The same random transitions for the batch and the learners; every action and TD error
    compared as it happens (both see the trees as they are split)."""

    def transition(rng, feats, actions):
        # rewards that depend on the point and the action: a structure worth splitting on
        b = len(feats)
        rewards = np.sign(feats[:, 2]) * (actions - 2.5) + noise * rng.normal(size=b)
        terminated = rng.random(b) < 0.03
        nxt = np.clip(feats + rng.normal(scale=0.2, size=(b, 3)), [0, 0, -np.pi], [6.4, 6.4, np.pi])
        return rewards.astype(np.float32), terminated, nxt

    rng = np.random.default_rng(seed)
    drive(batch, learners, steps, rng, _points, transition, lambda t: t % 11 == 0)


def _assert_same(batch: BatchedTreeLearners, learners: list[QLearner]) -> None:
    for i, (lr, twin) in enumerate(zip(learners, batch.to_learners(), strict=True)):
        mine, theirs = twin.representation, lr.representation
        assert isinstance(mine, TreeRepresentation) and isinstance(theirs, TreeRepresentation)
        assert mine.to_dict() == theirs.to_dict()  # nodes, splits, merges, counters
        for node in range(theirs.nodes_created):
            assert np.array_equal(mine.records(node), theirs.records(node))
        assert mine.rng_state == theirs.rng_state
        assert np.array_equal(twin.table.to_array(), lr.table.to_array())
        assert twin.updates == lr.updates and twin.episodes == lr.episodes
        assert twin.visited == lr.visited == batch.visited[i]
        assert twin.random_state() == lr.random_state()


def test_a_tree_batch_equals_sequential_learners_and_makes_the_same_splits():
    learners = _learners(SEEDS, epsilon=0.3)
    batch = BatchedTreeLearners(learners)
    twins = _learners(SEEDS, epsilon=0.3)
    _drive(batch, twins, steps=3000, seed=1)
    _assert_same(batch, twins)
    splits = [len(lr.representation.splits) for lr in twins]
    assert min(splits) >= 3  # the trees grew, and grew differently
    assert len(set(splits)) > 1
    assert batch.q.shape[1] >= max(lr.representation.nodes_created for lr in twins)
    # the learners handed to the batch were copied, not changed
    assert all(lr.updates == 0 and lr.representation.leaves == 1 for lr in learners)


@pytest.mark.parametrize(
    "variant",
    [
        {"merge_siblings": True},
        {"policy_gate_z": 1.0, "gate_min_records": 3},
        {"split_rule": "value", "value_target": "td", "value_z": 0.5, "value_min_records": 3},
        {"split_dims": (1, 2), "max_nodes": 9},
    ],
)
def test_tree_variants_batch_the_same_way(variant):
    tree = {**FAST, **variant}
    if variant.get("split_rule") == "value":
        tree.pop("m_o")
    batch = BatchedTreeLearners(_learners(SEEDS[:3], tree, epsilon=0.3))
    twins = _learners(SEEDS[:3], tree, epsilon=0.3)
    _drive(batch, twins, steps=2500, seed=2)
    _assert_same(batch, twins)
    assert sum(len(lr.representation.splits) for lr in twins) > 0


def test_merges_shrink_the_batch_trees_as_the_learners_do():
    tree = {**FAST, "merge_siblings": True}
    twins = _learners(SEEDS, tree, epsilon=0.5)
    batch = BatchedTreeLearners(_learners(SEEDS, tree, epsilon=0.5))
    _drive(batch, twins, steps=6000, seed=7, noise=0.0)
    _assert_same(batch, twins)
    assert sum(len(lr.representation.merges) for lr in twins) > 0


def test_converting_to_learners_and_back_continues_the_same_run(tmp_path):
    twins = _learners(SEEDS[:2], epsilon=0.2)
    batch = BatchedTreeLearners(_learners(SEEDS[:2], epsilon=0.2))
    _drive(batch, twins, steps=900, seed=3)
    saved = [save(lr, tmp_path / f"t{i}.npz") for i, lr in enumerate(batch.to_learners())]
    again = BatchedTreeLearners.from_learners([load(p) for p in saved])
    _drive(again, twins, steps=900, seed=4)
    _assert_same(again, twins)


def test_leaves_are_the_trees_states():
    twins = _learners(SEEDS[:3])
    batch = BatchedTreeLearners(_learners(SEEDS[:3]))
    _drive(batch, twins, steps=1500, seed=5)
    rng = np.random.default_rng(6)
    for _ in range(50):
        pts = _points(rng, 3)
        expected = [lr.representation.index(tuple(p)) for lr, p in zip(twins, pts, strict=True)]
        assert batch.leaves(pts).tolist() == expected


def test_what_a_tree_batch_cannot_take_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="learners=\\[\\]"):
        BatchedTreeLearners([])
    from policies import GridRepresentation

    with pytest.raises(ValueError, match="not a tree learner"):
        BatchedTreeLearners([QLearner(GridRepresentation(), 6, seed=0)])
    mc = TreeRepresentation(split_rule="value", value_target="mc", seed=1)
    with pytest.raises(ValueError, match="SequentialLearners"):
        BatchedTreeLearners([QLearner(mc, 6, seed=0)])
    with pytest.raises(ValueError, match="tree parameters differ"):
        BatchedTreeLearners(
            [
                QLearner(TreeRepresentation(n_s=100, seed=1), 6, seed=0),
                QLearner(TreeRepresentation(n_s=200, seed=2), 6, seed=1),
            ]
        )
    with pytest.raises(ValueError, match="traces"):
        BatchedTreeLearners([QLearner(TreeRepresentation(seed=1), 6, seed=0, trace_decay=0.5)])


def _lockstep(make, trials, first_trial=0, start_seeds=None, tree=None):
    from herd_marl.envs import herding_v0
    from policies.lockstep import train_lockstep

    env = herding_v0.vector_env(3, num_sheep=5, seed=4, max_cycles=120)
    learners = make(_learners([0, 1, 2], tree or {**FAST, "n_s": 100}, epsilon=0.3))
    records = []
    train_lockstep(env, learners, trials, records.append, first_trial, start_seeds)
    return learners, records


def test_the_compiled_loop_trains_trees_as_sequential_qlearners_do():
    from policies.lockstep import SequentialLearners, _compiled

    batch, batch_records = _lockstep(BatchedTreeLearners, 6)
    seq, seq_records = _lockstep(SequentialLearners, 6)
    from herd_marl.envs import herding_v0

    assert _compiled(herding_v0.vector_env(3), batch)
    assert batch_records == seq_records
    _assert_same(batch, seq.learners)
    assert all(len(lr.representation.splits) > 0 for lr in seq.learners)


def test_seeded_starts_make_a_learners_trials_independent_of_when_they_run():
    """With start seeds, trial t of learner b is a function of its state and seed alone: a
    learner that runs 4 trials, then 3 more from trial 4, equals one that runs 7."""
    from policies.lockstep import train_lockstep

    def seeds(b: int, trial: int) -> int:
        return 1000 * b + trial

    whole, whole_records = _lockstep(BatchedTreeLearners, 7, start_seeds=seeds)
    half, first_records = _lockstep(BatchedTreeLearners, [4, 2, 3], start_seeds=seeds)
    from herd_marl.envs import herding_v0

    again = BatchedTreeLearners(half.to_learners())
    env = herding_v0.vector_env(3, num_sheep=5, seed=77, max_cycles=120)  # another env seed
    rest = []
    train_lockstep(env, again, [3, 5, 4], rest.append, [4, 2, 3], seeds)
    key = lambda r: (r.learner, r.trial)  # noqa: E731
    assert sorted(first_records + rest, key=key) == sorted(whole_records, key=key)
    _assert_same(again, whole.to_learners())


def _same_files(a, b) -> None:
    with np.load(a) as x, np.load(b) as y:
        assert sorted(x.files) == sorted(y.files)
        for key in x.files:
            assert np.array_equal(x[key], y[key]), key


@pytest.mark.parametrize("compress", [True, False])
def test_a_batch_saves_learner_b_as_the_learner_itself_would_be_saved(tmp_path, compress):
    from policies import GridRepresentation
    from policies.batched import BatchedGridLearners

    trees = BatchedTreeLearners(_learners(SEEDS[:2], epsilon=0.3))
    _drive(trees, _learners(SEEDS[:2], epsilon=0.3), steps=1200, seed=8)
    grids = BatchedGridLearners(GridRepresentation(), 6, SEEDS[:2], epsilon=0.3)
    _drive(
        grids, [QLearner(GridRepresentation(), 6, seed=s, epsilon=0.3) for s in SEEDS[:2]], 300, 9
    )
    for name, batch in (("tree", trees), ("grid", grids)):
        for b in range(2):
            direct = batch.save(b, tmp_path / f"{name}{b}.npz", compress)
            via = save(batch.learner(b), tmp_path / f"{name}{b}_via.npz", compress)
            _same_files(direct, via)
