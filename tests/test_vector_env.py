"""herding_v0.vector_env: its API, seeding, autoreset and errors, and the pymunk backend being
the PettingZoo env's dynamics bit for bit (the numba backend's fidelity: test_vector_fidelity)."""

from __future__ import annotations

import numpy as np
import pytest

from herd_marl import vector_starts
from herd_marl.envs import herding_v0

BACKENDS = ["numba", "pymunk"]


def _rollout(env, actions):
    """Observations and sheep positions of every step of ``actions`` after a reset."""
    obs, _ = env.reset()
    out = [(obs, env.sheep_positions)]
    for a in actions:
        obs, *_ = env.step(a)
        out.append((obs, env.sheep_positions))
    return out


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("action_type", ["abstract", "concrete", "continuous"])
def test_shapes_dtypes_and_spaces(backend, action_type):
    b, m, n = 5, 2, 7
    env = herding_v0.vector_env(
        b, num_herders=m, num_sheep=n, action_type=action_type, backend=backend, seed=0
    )
    single = herding_v0.parallel_env(num_herders=m, num_sheep=n, action_type=action_type)
    assert env.single_observation_space == single.observation_space("herder_0")
    assert env.single_action_space == single.action_space("herder_0")
    obs, infos = env.reset()
    assert obs.shape == (b, m, env.obs_size) and obs.dtype == np.float32
    rng = np.random.default_rng(0)
    for _ in range(20):
        if action_type == "continuous":
            actions = rng.uniform(-1, 1, (b, m, 2))
        else:
            actions = rng.integers(0, env.single_action_space.n, (b, m))
        obs, rewards, terms, truncs, infos = env.step(actions)
        assert obs.shape == (b, m, env.obs_size) and obs.dtype == np.float32
        assert all(env.single_observation_space.contains(o) for o in obs.reshape(-1, obs.shape[-1]))
        assert rewards.shape == (b, m) and rewards.dtype == np.float32
        assert np.all(rewards == rewards[:, :1])  # one team reward per sub-env
        assert terms.shape == truncs.shape == (b, m) and terms.dtype == np.bool_
        for key in ("d1", "d2", "theta"):
            assert infos[key].shape == (b, m)
        assert infos["success"].shape == infos["escapes"].shape == infos["_final"].shape == (b,)
        assert infos["final_obs"].shape == obs.shape
    state = env.state()
    assert state.shape == (b, *env.state_space.shape) and state.dtype == np.float32
    assert env.herder_positions.shape == (b, m, 2) and env.sheep_positions.shape == (b, n, 2)


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_trajectory_and_sub_envs_independent_of_batch_size(backend):
    rng = np.random.default_rng(1)
    actions = rng.integers(0, 6, (60, 9, 1))
    small = _rollout(herding_v0.vector_env(4, backend=backend, seed=3), actions[:, :4])
    large = _rollout(herding_v0.vector_env(9, backend=backend, seed=3), actions)
    again = _rollout(herding_v0.vector_env(9, backend=backend, seed=3), actions)
    for (o4, s4), (o9, s9), (a9, t9) in zip(small, large, again, strict=True):
        assert np.array_equal(o9, a9) and np.array_equal(s9, t9)
        assert np.array_equal(o4, o9[:4]) and np.array_equal(s4, s9[:4])
    other = _rollout(herding_v0.vector_env(9, backend=backend, seed=4), actions)
    assert not np.array_equal(other[0][1], large[0][1])
    # sub-envs of one batch start differently
    assert not np.array_equal(large[0][1][0], large[0][1][1])


@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
def test_pymunk_backend_is_the_parallel_env_bit_for_bit(action_type):
    """Sub-env b of the pymunk backend, started where parallel_env is started, follows the
    same trajectory to the bit: same world, same compiled rules."""
    b, m = 3, 2
    venv = herding_v0.vector_env(
        b, num_herders=m, num_sheep=6, action_type=action_type, backend="pymunk", seed=0
    )
    obs, _ = venv.reset()
    starts = (venv.herder_positions, venv.sheep_positions)
    rng = np.random.default_rng(2)
    steps = 120
    if action_type == "continuous":
        actions = rng.uniform(-1, 1, (steps, b, m, 2)).astype(np.float32)
    else:
        actions = rng.integers(0, 6, (steps, b, m))
    envs = [
        herding_v0.parallel_env(num_herders=m, num_sheep=6, action_type=action_type)
        for _ in range(b)
    ]
    single_obs = [
        env.reset(options={"herder_positions": starts[0][k], "sheep_positions": starts[1][k]})[0]
        for k, env in enumerate(envs)
    ]
    for k in range(b):
        assert np.array_equal(obs[k], np.stack([single_obs[k][a] for a in envs[k].agents]))
    for t in range(steps):
        obs, rewards, terms, _, infos = venv.step(actions[t])
        for k, env in enumerate(envs):
            if not env.agents:
                continue
            o, r, te, _, inf = env.step({a: actions[t, k, i] for i, a in enumerate(env.agents)})
            view = infos["final_obs"] if infos["_final"][k] else obs
            assert np.array_equal(view[k], np.stack([o[a] for a in o]))
            assert rewards[k, 0] == np.float32(r["herder_0"])
            assert bool(terms[k, 0]) == te["herder_0"]
            assert infos["d2"][k, 0] == inf["herder_0"]["d2"]
            if not infos["_final"][k]:  # (an ended sub-env already holds its next start)
                assert np.array_equal(venv.state()[k], env.state())


def test_same_step_autoreset_on_success_and_truncation():
    env = herding_v0.vector_env(3, backend="numba", seed=0, max_cycles=5)
    obs, _ = env.reset()
    goal = env.task.goal
    formation = env.sheep_positions[0] - env.sheep_positions[0].mean(axis=0)
    sheep = env.sheep_positions
    sheep[1] = formation + goal  # sub-env 1 starts on the goal: success on its first step
    herders = env.herder_positions
    herders[1] = [[0.0, 2.0]]
    env.reset(
        options={
            "mask": np.array([False, True, False]),
            "sheep_positions": sheep,
            "herder_positions": herders,
        }
    )
    stop = np.full((3, 1), 5)
    obs, rewards, terms, truncs, infos = env.step(stop)
    assert terms[:, 0].tolist() == [False, True, False]
    assert infos["_final"].tolist() == [False, True, False]
    assert infos["success"].tolist() == [False, True, False]
    assert rewards[1, 0] > 9.0  # the success bonus
    assert not np.array_equal(infos["final_obs"][1], obs[1])  # obs holds the new start
    assert np.allclose(infos["final_obs"][1, 0, 10], infos["d2"][1, 0], atol=1e-6)
    for _ in range(3):
        obs, rewards, terms, truncs, infos = env.step(stop)
        assert not truncs.any()
    obs, rewards, terms, truncs, infos = env.step(stop)
    # sub-envs 0 and 2 reach max_cycles = 5; sub-env 1 restarted 4 steps ago
    assert truncs[:, 0].tolist() == [True, False, True]
    assert infos["_final"].tolist() == [True, False, True]


def test_masked_reset_changes_only_the_masked_sub_envs():
    env = herding_v0.vector_env(4, seed=0)
    env.reset()
    for _ in range(5):
        env.step(np.zeros((4, 1), dtype=np.int64))
    before = env.sheep_positions
    mask = np.array([True, False, True, False])
    env.reset(options={"mask": mask})
    after = env.sheep_positions
    assert np.array_equal(before[~mask], after[~mask])
    assert not np.array_equal(before[0], after[0]) and not np.array_equal(before[2], after[2])


def test_seeded_reset_makes_each_start_a_function_of_its_seed_alone():
    env = herding_v0.vector_env(3, seed=0)
    env.reset()
    env.step(np.zeros((3, 1), dtype=np.int64))
    mask = np.array([True, False, True])
    untouched = env.sheep_positions[1]
    env.reset(options={"mask": mask, "seeds": np.array([7, 123, 9])})
    first = env.sheep_positions
    assert np.array_equal(first[1], untouched)  # outside the mask: neither reset nor re-seeded
    # the same seed gives the same start in any slot and after any history
    other = herding_v0.vector_env(2, seed=99)
    other.reset(options={"seeds": np.array([9, 7])})
    assert np.array_equal(other.sheep_positions[0], first[2])
    assert np.array_equal(other.sheep_positions[1], first[0])
    assert np.array_equal(other.herder_positions[1], env.herder_positions[0])
    assert not np.array_equal(first[0], first[2])


@pytest.mark.parametrize("block", [64, 1])
@pytest.mark.parametrize(
    ("m", "n", "start", "fix_sheep"),
    [
        (1, 5, "constrained", False),
        (3, 30, "constrained", False),
        (2, 10, "unconstrained", False),
        (3, 6, "constrained", True),
    ],
)
def test_the_exact_compiled_sampler_is_the_pettingzoo_sampler_bit_for_bit(
    m, n, start, fix_sheep, block, monkeypatch
):
    """Over 200 seeds the exact mode gives ``HerdingTask.start_positions``'s start bit for bit
    and leaves the Generator where that sampler does; with a block of 1 uniform per body every
    start runs out of uniforms and is drawn again from the same point of the stream."""
    monkeypatch.setattr(vector_starts, "_BLOCK", block)
    venv = herding_v0.vector_env(1, num_herders=m, num_sheep=n, start=start)
    fixed = venv.task.start_positions(np.random.default_rng(99), {})["sheep"]
    options = {"sheep_positions": fixed} if fix_sheep else {}
    for s in range(200):
        reference = np.random.default_rng(s)
        want = venv.task.start_positions(reference, options)
        rng = np.random.default_rng(s)
        pos = np.zeros((1, m + n, 2))
        pos[0, m:] = fixed
        vector_starts.sample_starts(
            venv._batch.start_rules, [rng], np.array([0]), pos, m, fix_sheep=fix_sheep, exact=True
        )
        assert np.array_equal(pos[0, :m], want["herder"]), s
        assert np.array_equal(pos[0, m:], want["sheep"]), s
        assert rng.random() == reference.random(), s


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_seeded_sub_env_starts_as_the_parallel_env_from_that_seed(backend):
    """``reset(options={"seeds": s})`` gives sub-env i the start of ``parallel_env().reset(
    seed=s[i])`` bit for bit (also around fixed positions); on pymunk the two then follow the
    same trajectory under the same actions, with no positions copied."""
    seeds = [5, 40000, 7]
    venv = herding_v0.vector_env(3, num_herders=2, num_sheep=6, backend=backend, seed=1)
    obs, _ = venv.reset(options={"seeds": np.array(seeds)})
    twins = [herding_v0.parallel_env(num_herders=2, num_sheep=6) for _ in seeds]
    for k, (twin, s) in enumerate(zip(twins, seeds, strict=True)):
        twin_obs, _ = twin.reset(seed=s)
        assert np.array_equal(obs[k], np.stack([twin_obs[a] for a in twin.agents]))
        assert np.array_equal(venv.state()[k], twin.state())
    sheep = np.stack([twin.unwrapped.world.sheep_positions for twin in twins])
    venv.reset(options={"seeds": np.array(seeds), "sheep_positions": sheep[::-1].copy()})
    for k, s in enumerate(seeds):
        twin = herding_v0.parallel_env(num_herders=2, num_sheep=6)
        twin.reset(seed=s, options={"sheep_positions": sheep[2 - k]})
        assert np.array_equal(venv.herder_positions[k], twin.unwrapped.world.herder_positions)
    if backend != "pymunk":
        return
    venv.reset(options={"seeds": np.array(seeds)})
    actions = np.random.default_rng(3).integers(0, 6, (60, 3, 2))
    for twin, s in zip(twins, seeds, strict=True):
        twin.reset(seed=s)
    for t in range(60):
        obs, rewards, _, _, infos = venv.step(actions[t])
        for k, twin in enumerate(twins):
            if twin.agents:
                o, r, _, _, _ = twin.step(dict(zip(twin.agents, actions[t, k], strict=True)))
                view = infos["final_obs"] if infos["_final"][k] else obs
                assert np.array_equal(view[k], np.stack([o[a] for a in o]))
                assert rewards[k, 0] == np.float32(r["herder_0"])


@pytest.mark.parametrize(
    "seeds, message",
    [
        (np.array([1, 2]), r"shape \(3,\)"),
        (np.array([1.0, 2.0, 3.0]), "integers"),
        (np.array([1, -2, 3]), ">= 0"),
    ],
)
def test_seeded_reset_refuses_bad_seeds(seeds, message):
    env = herding_v0.vector_env(3, seed=0)
    with pytest.raises(ValueError, match=message):
        env.reset(options={"seeds": seeds})


def test_fixed_positions_are_placed_and_the_rest_sampled_around_them():
    env = herding_v0.vector_env(2, seed=0, start="constrained")
    env.reset()
    sheep = env.sheep_positions
    sheep[0] = sheep[1]  # sub-env 0 gets sub-env 1's flock; herders are drawn around it
    env.reset(options={"sheep_positions": sheep})
    assert np.array_equal(env.sheep_positions, sheep)
    herder = env.herder_positions[0, 0]
    com = sheep[0].mean(axis=0)
    p = env.task.params
    assert np.hypot(*(herder - com)) >= p.start_min_herder_com_distance
    behind, away = com - env.task.goal, herder - com
    angle = np.arctan2(behind[0] * away[1] - behind[1] * away[0], behind @ away)
    assert abs(angle) <= p.start_cone_half_angle


def test_starts_follow_the_start_rules():
    env = herding_v0.vector_env(400, seed=5, start="constrained")
    env.reset()
    p, wp = env.task.params, env.task.world_params
    sheep, herders = env.sheep_positions, env.herder_positions[:, 0]
    com = sheep.mean(axis=1)
    assert np.all(np.hypot(*(com - env.task.goal).T) >= p.start_min_goal_distance)
    assert np.all(np.hypot(*(herders - com).T) >= p.start_min_herder_com_distance)
    behind, away = com - env.task.goal, herders - com
    angle = np.arctan2(
        behind[:, 0] * away[:, 1] - behind[:, 1] * away[:, 0], np.sum(behind * away, axis=1)
    )
    assert np.all(np.abs(angle) <= p.start_cone_half_angle)
    gaps = np.hypot(*(sheep - herders[:, None]).transpose(2, 0, 1))
    assert np.all(gaps >= wp.sheep_radius + wp.herder_radius)
    # the flock is the settled formation, rotated: its pairwise distances are the formation's
    formation = env._batch.start_rules.offsets
    pair = np.hypot(*(sheep[:, :, None] - sheep[:, None]).transpose(3, 0, 1, 2))
    ref = np.hypot(*(formation[:, None] - formation[None]).transpose(2, 0, 1))
    assert np.allclose(pair, ref[None], atol=1e-9)
    # rotations and COMs spread over their ranges (not one fixed draw)
    assert np.std(com[:, 0]) > 0.5 and np.std(angle) > 0.2
    unconstrained = herding_v0.vector_env(400, seed=5, start="unconstrained")
    unconstrained.reset()
    com_u = unconstrained.sheep_positions.mean(axis=1)
    away_u = unconstrained.herder_positions[:, 0] - com_u
    behind_u = com_u - unconstrained.task.goal
    angle_u = np.arctan2(
        behind_u[:, 0] * away_u[:, 1] - behind_u[:, 1] * away_u[:, 0],
        np.sum(behind_u * away_u, axis=1),
    )
    assert np.mean(np.abs(angle_u) > p.start_cone_half_angle) > 0.5


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    ("action_type", "actions", "message"),
    [
        (
            "abstract",
            np.zeros((3, 2), dtype=np.int64),
            r"shape \(3, 2\).*expected integers of "
            r"shape \(3, 1\)",
        ),
        ("abstract", np.zeros((3, 1)), r"dtype float64 given, expected integers"),
        ("abstract", np.array([[0], [6], [1]]), r"actions\[1, 0\] = 6 is out of range \[0, 6\)"),
        ("abstract", np.array([[0], [-1], [1]]), r"actions\[1, 0\] = -1 is out of range"),
        ("concrete", np.array([[33], [0], [1]]), r"actions\[0, 0\] = 33 is out of range \[0, 33\)"),
        ("continuous", np.zeros((3, 1)), r"expected real numbers of shape \(3, 1, 2\)"),
        (
            "continuous",
            np.array([[[0.0, 0.0]], [[np.nan, 0.0]], [[0.0, 0.0]]]),
            r"actions\[1, 0\] contains NaN",
        ),
        ("continuous", np.array([[["a", "b"]]] * 3), r"dtype <U1 given"),
    ],
)
def test_bad_actions_are_refused_before_any_sub_env_moves(backend, action_type, actions, message):
    env = herding_v0.vector_env(3, action_type=action_type, backend=backend, seed=0)
    env.reset()
    before = (env.sheep_positions, env.herder_positions)
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    assert np.array_equal(before[0], env.sheep_positions)
    assert np.array_equal(before[1], env.herder_positions)


def test_bad_arguments_and_options_name_what_was_expected():
    with pytest.raises(ValueError, match=r"num_envs=0 is invalid: expected an integer >= 1"):
        herding_v0.vector_env(0)
    with pytest.raises(ValueError, match=r"backend='jax' is invalid: expected one of"):
        herding_v0.vector_env(2, backend="jax")
    with pytest.raises(ValueError, match=r"max_cycles=0 is invalid"):
        herding_v0.vector_env(2, max_cycles=0)
    with pytest.raises(ValueError, match=r"seed=-1 is invalid"):
        herding_v0.vector_env(2, seed=-1)
    with pytest.raises(TypeError, match="goal_radiuss"):
        herding_v0.vector_env(2, goal_radiuss=1.0)
    env = herding_v0.vector_env(2, seed=0)
    with pytest.raises(RuntimeError, match=r"step\(\) called before reset\(\)"):
        env.step(np.zeros((2, 1), dtype=np.int64))
    with pytest.raises(ValueError, match="first reset"):
        env.reset(options={"mask": np.array([True, False])})
    env.reset()
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['herders'\]"):
        env.reset(options={"herders": 1})
    with pytest.raises(ValueError, match=r"options\['mask'\] is invalid: expected a bool array"):
        env.reset(options={"mask": np.array([1, 0])})
    with pytest.raises(ValueError, match=r"has shape \(1, 2\), expected \(2, 1, 2\)"):
        env.reset(options={"herder_positions": [[0.0, 0.0]]})
    far = np.array([[[0.0, 0.0]], [[9.0, 0.0]]])
    with pytest.raises(ValueError, match=r"options\['herder_positions'\]\[1, 0\].*outside"):
        env.reset(options={"herder_positions": far})
    with pytest.raises(ValueError, match="NaN or inf"):
        env.reset(options={"herder_positions": far * np.nan})


def test_observations_stay_finite_with_bodies_piled_on_one_point():
    env = herding_v0.vector_env(2, num_sheep=5, seed=0)
    env.reset(
        options={"sheep_positions": np.zeros((2, 5, 2)), "herder_positions": np.zeros((2, 1, 2))}
    )
    for _ in range(30):
        obs, rewards, *_ = env.step(np.zeros((2, 1), dtype=np.int64))
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
    # the contact solver pulled the pile apart
    sheep = env.sheep_positions[0]
    gaps = np.hypot(*(sheep[:, None] - sheep[None]).transpose(2, 0, 1))[np.triu_indices(5, 1)]
    assert gaps.min() > 0.1


def test_compiled_step_is_one_step_without_the_autoreset_and_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="backend='numba'"):
        herding_v0.vector_env(2, backend="pymunk", seed=0).compiled_step()
    with pytest.raises(ValueError, match="discrete action type"):
        herding_v0.vector_env(2, action_type="continuous", seed=0).compiled_step()
    with pytest.raises(RuntimeError, match="before reset"):
        herding_v0.vector_env(2, seed=0).compiled_step()
    # the kernel call is the step: same outcome as step() on a twin env
    twin = herding_v0.vector_env(4, num_sheep=5, seed=3)
    env = herding_v0.vector_env(4, num_sheep=5, seed=3)
    twin.reset()
    env.reset()
    kernel, args, actions, (reward, flags, success, info) = env.compiled_step()
    chosen = np.array([[0], [2], [4], [5]])
    actions[:] = chosen
    kernel(*args)
    _, rewards, terminations, truncations, infos = twin.step(chosen)
    assert np.array_equal(reward, rewards) and np.array_equal(flags[0], terminations)
    assert np.array_equal(flags[1], truncations) and np.array_equal(success, infos["success"])
    assert np.array_equal(info[0], infos["d1"]) and np.array_equal(info[2], infos["theta"])
    assert np.array_equal(env.sheep_positions, twin.sheep_positions)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_closed_env_refuses_to_reset_or_step(backend):
    env = herding_v0.vector_env(2, num_sheep=3, backend=backend, seed=0)
    env.reset()
    env.close()
    env.close()  # closing twice is harmless
    with pytest.raises(RuntimeError, match=r"step\(\) called after close\(\)"):
        env.step(np.zeros((2, 1), dtype=np.int64))
    with pytest.raises(RuntimeError, match=r"reset\(\) called after close\(\)"):
        env.reset()


def test_options_that_are_not_a_dict_are_named():
    env = herding_v0.vector_env(2, num_sheep=3, seed=0)
    with pytest.raises(ValueError, match=r"reset\(options='mask'\) is invalid: expected None or"):
        env.reset(options="mask")


def test_a_masked_reset_ignores_the_rows_outside_its_mask_whatever_they_hold():
    env = herding_v0.vector_env(3, num_herders=1, num_sheep=3, backend="pymunk", seed=0)
    env.reset()
    before = env.herder_positions
    herders = np.full((3, 1, 2), np.nan)
    herders[1] = [[0.5, 0.5]]
    herders[2] = [[99.0, 0.0]]  # outside the arena, but not reset
    mask = np.array([False, True, False])
    env.reset(options={"mask": mask, "herder_positions": herders})
    after = env.herder_positions
    assert np.array_equal(after[1], [[0.5, 0.5]])
    assert np.array_equal(after[[0, 2]], before[[0, 2]])
    # a masked row is still checked, and named by its sub-env
    herders[1] = [[np.nan, 0.0]]
    with pytest.raises(ValueError, match=r"options\['herder_positions'\]\[1\] contains NaN"):
        env.reset(options={"mask": mask, "herder_positions": herders})
    herders[1] = [[9.0, 0.0]]
    with pytest.raises(ValueError, match=r"\[1, 0\] = \[9.0, 0.0\] lies outside the arena"):
        env.reset(options={"mask": mask, "herder_positions": herders})
