"""tracking_v0.vector_env and hunting_v0.vector_env: B sub-envs of the task as one
batched env, each sub-env the PettingZoo env bit for bit (same starts from the same seeds, same
trajectories under the same actions), same-step autoreset, masks, errors."""

from __future__ import annotations

import numpy as np
import pytest

from herd_marl.envs import hunting_v0, tracking_v0

CASES = {
    "tracking": (tracking_v0, {"num_trackers": 2, "num_sheep": 3}),
    "hunting": (hunting_v0, {"num_hunters": 2, "num_prey": 3}),
    "hunting-learnable-prey": (
        hunting_v0,
        {"num_hunters": 2, "num_prey": 2, "learnable_prey": True},
    ),
}


def _random_actions(env, rng, action_type):
    """One batch of random actions for every role (an array for one role, else a dict)."""
    out = {}
    for role in env.roles:
        shape = (env.num_envs, role.count)
        if action_type == "continuous":
            out[role.prefix] = rng.uniform(-1.2, 1.2, (*shape, 2))
        else:
            out[role.prefix] = rng.integers(0, env.single_action_spaces[role.prefix].n, shape)
    return out if len(env.roles) > 1 else out[env.roles[0].prefix]


def _rows(batch, role, b):
    return batch[role.prefix][b] if isinstance(batch, dict) else batch[b]


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
def test_each_sub_env_is_the_parallel_env_from_its_seed_bit_for_bit(case, action_type):
    module, kwargs = CASES[case]
    seeds = [11, 12]
    vector = module.vector_env(2, max_cycles=30, action_type=action_type, **kwargs)
    twins = [module.parallel_env(max_cycles=30, action_type=action_type, **kwargs) for _ in seeds]
    obs, _ = vector.reset(options={"seeds": np.array(seeds)})
    twin_obs = [twin.reset(seed=s)[0] for twin, s in zip(twins, seeds, strict=True)]
    np.testing.assert_array_equal(vector.state(), np.stack([t.state() for t in twins]))
    rng = np.random.default_rng(0)
    endings = 0
    for _ in range(70):  # two episodes of 30 steps and part of a third: autoresets included
        for b in range(len(twins)):
            for role in vector.roles:
                for i, agent in enumerate(role.agents):
                    expected = twin_obs[b].get(agent)
                    got = _rows(obs, role, b)[i]
                    if expected is None:
                        assert not got.any()
                    else:
                        np.testing.assert_array_equal(got, expected)
        actions = _random_actions(vector, rng, action_type)
        obs, rewards, terminations, truncations, infos = vector.step(actions)
        for b, twin in enumerate(twins):
            live = list(twin.agents)
            step = {}
            for role in vector.roles:
                row = _rows(actions, role, b)
                for i, agent in enumerate(role.agents):
                    if agent in live:
                        a = row[i]
                        # the vector env clips in float64, as the PettingZoo env does
                        step[agent] = a if action_type == "continuous" else int(a)
            twin_obs[b], reward, term, trunc, _ = twin.step(step)
            for role in vector.roles:
                for i, agent in enumerate(role.agents):
                    if agent in reward:
                        assert _rows(rewards, role, b)[i] == np.float32(reward[agent])
                        assert _rows(terminations, role, b)[i] == term[agent]
                        assert _rows(truncations, role, b)[i] == trunc[agent]
            assert infos["_final"][b] == (not twin.agents)
            if not twin.agents:
                endings += 1
                twin_obs[b], _ = twin.reset()  # continues the twin's Generator, as autoreset does
    assert endings >= 4


def test_the_same_seed_gives_the_same_run_and_sub_envs_do_not_depend_on_the_batch():
    def run(num_envs):
        env = tracking_v0.vector_env(num_envs, seed=5, num_trackers=2, num_sheep=2)
        obs, _ = env.reset()
        out = [obs[:2]]
        rng = np.random.default_rng(1)
        for _ in range(40):
            actions = rng.integers(0, 6, (3, 2))[:num_envs]  # the same rows whatever B
            obs, *_ = env.step(actions)
            out.append(obs[:2])
        return np.stack(out)

    np.testing.assert_array_equal(run(2), run(2))
    np.testing.assert_array_equal(run(2), run(3))
    other = tracking_v0.vector_env(2, seed=6, num_trackers=2, num_sheep=2)
    assert not np.array_equal(other.reset()[0], run(2)[0])


def test_an_ended_episode_is_reported_and_reset_in_the_same_step():
    env = tracking_v0.vector_env(3, seed=0, max_cycles=5)
    env.reset()
    for _ in range(4):
        _, _, _, truncations, infos = env.step(np.zeros((3, 1), dtype=np.int64))
        assert not infos["_final"].any() and not truncations.any()
    last, _, _, truncations, infos = env.step(np.zeros((3, 1), dtype=np.int64))
    assert infos["_final"].all() and truncations.all()
    assert not np.array_equal(infos["final_obs"], last)  # new starts replaced the last states
    env.record_final_state = True
    _, _, _, _, infos = env.step(np.zeros((3, 1), dtype=np.int64))
    assert infos["final_state"].shape == (3, env.state_space.shape[0])


@pytest.mark.parametrize("backend", ["pymunk", "numba"])
def test_a_captured_prey_keeps_its_row_terminated_with_zeros(backend):
    env = hunting_v0.vector_env(
        1,
        learnable_prey=True,
        num_hunters=1,
        num_prey=2,
        action_type="continuous",
        backend=backend,
    )
    env.reset(
        options={
            "herder_positions": np.array([[[0.0, 0.0]]]),
            "sheep_positions": np.array([[[0.35, 0.0], [-2.5, 2.0]]]),
        }
    )
    captured_at = None
    for t in range(40):
        actions = {"hunter": np.array([[[1.0, 0.0]]]), "prey": np.zeros((1, 2, 2))}
        obs, rewards, terminations, _, _ = env.step(actions)
        if captured_at is None and terminations["prey"][0, 0]:
            captured_at = t
            assert rewards["prey"][0, 0] == -1.0 and rewards["hunter"][0, 0] == 1.0
            assert obs["prey"][0, 0].any()  # its last observation, from where it was caught
        elif captured_at is not None:
            assert terminations["prey"][0, 0] and rewards["prey"][0, 0] == 0.0
            assert not obs["prey"][0, 0].any()
            assert not terminations["prey"][0, 1]
    assert captured_at == 1  # the hunter reaches the prey 0.15 m off in its second step
    # the captured prey's slot of the state: alive flag 0, position zeroed (the pymunk world's
    # prey group has shrunk; the numba backend parks the body out of the world)
    columns = hunting_v0.parallel_env(learnable_prey=True, num_hunters=1, num_prey=2)
    columns = columns.unwrapped.task.state_columns
    assert env.state()[0, columns.slice("alive")].tolist() == [0.0, 1.0]


def test_a_masked_reset_resets_only_the_masked_sub_envs():
    env = tracking_v0.vector_env(3, seed=2)
    before, _ = env.reset()
    after, _ = env.reset(options={"mask": np.array([False, True, False])})
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.array_equal(after[1], before[1])
    with pytest.raises(ValueError, match="first reset"):
        tracking_v0.vector_env(2).reset(options={"mask": np.array([True, False])})


def test_bad_input_is_refused_before_any_sub_env_moves():
    env = hunting_v0.vector_env(2, seed=0, learnable_prey=True, num_hunters=1, num_prey=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({"hunter": np.zeros((2, 1), dtype=int), "prey": np.zeros((2, 2), dtype=int)})
    env.reset()
    state = env.state()
    with pytest.raises(ValueError, match="one array per role"):
        env.step(np.zeros((2, 1), dtype=int))
    with pytest.raises(ValueError, match=r"actions\['prey'\] of shape \(2, 1\) and dtype int64"):
        env.step({"hunter": np.zeros((2, 1), dtype=np.int64), "prey": np.zeros((2, 1), np.int64)})
    with pytest.raises(ValueError, match=r"actions\['hunter'\]\[1, 0\] = 6 is out of range"):
        env.step({"hunter": np.array([[0], [6]]), "prey": np.zeros((2, 2), dtype=np.int64)})
    np.testing.assert_array_equal(env.state(), state)
    with pytest.raises(AttributeError, match="keyed by role"):
        _ = env.single_observation_space
    with pytest.raises(ValueError, match="unknown key"):
        env.reset(options={"target_position": np.zeros((2, 2))})
    with pytest.raises(ValueError, match=r"reset\(options='mask'\) is invalid"):
        env.reset(options="mask")
    with pytest.raises(ValueError, match="one row per sub-env"):
        env.reset(options={"herder_positions": np.zeros((3, 1, 2))})
    with pytest.raises(ValueError, match=r"backend='cuda' is invalid: expected one of"):
        tracking_v0.vector_env(2, backend="cuda")
    with pytest.raises(ValueError, match="num_envs=0"):
        tracking_v0.vector_env(0)
    env.close()
    with pytest.raises(RuntimeError, match="after close"):
        env.reset()


# ---------------------------------------------------------------------------- numba backend
TRACKING = {"num_trackers": 2, "num_sheep": 3}


@pytest.mark.parametrize("action_type", ["abstract", "concrete", "continuous"])
def test_the_numba_backend_starts_as_the_parallel_env_and_runs_its_rules(action_type):
    """From the same seeds the numba sub-envs start as parallel_env().reset(seed) bit for bit
    (observations and states), and while no body touches another or the wall they step as
    the pymunk backend does to rounding: the rules are the same compiled functions and the
    integration the same; only contacts are solved differently."""
    seeds = np.arange(11, 19)
    kwargs = dict(max_cycles=30, action_type=action_type, **TRACKING)
    fast = tracking_v0.vector_env(len(seeds), backend="numba", **kwargs)
    reference = tracking_v0.vector_env(len(seeds), backend="pymunk", **kwargs)
    obs, _ = fast.reset(options={"seeds": seeds})
    twins = [tracking_v0.parallel_env(**kwargs) for _ in seeds]
    for b, (twin, s) in enumerate(zip(twins, seeds, strict=True)):
        twin_obs, _ = twin.reset(seed=int(s))
        for i, agent in enumerate(twin.possible_agents):
            np.testing.assert_array_equal(obs[b, i], twin_obs[agent])
        np.testing.assert_array_equal(fast.state()[b], twin.state())
    reference.reset(options={"seeds": seeds})
    task = twins[0].task
    wp = task.world_params
    radius = np.array([wp.herder_radius] * 2 + [wp.sheep_radius] * 4)
    columns = task.state_columns
    rng = np.random.default_rng(0)
    apart = np.ones(len(seeds), dtype=bool)  # no contact in the sub-env's run so far
    margin = 2.0 * wp.herder_max_speed * wp.dt  # farther than two bodies close in one step
    compared = 0
    for _ in range(20):
        actions = _random_actions(fast, rng, action_type)
        got = fast.step(actions)
        expected = reference.step(actions)
        state = reference.state().astype(np.float64)
        bodies = np.concatenate(
            [
                state[:, columns.slice(name)].reshape(len(seeds), -1, 2)
                for name in ("tracker_positions", "target_position", "sheep_positions")
            ],
            axis=1,
        )
        gaps = np.linalg.norm(bodies[:, :, None] - bodies[:, None], axis=-1)
        gaps -= radius[:, None] + radius[None, :]
        gaps[:, np.arange(6), np.arange(6)] = np.inf
        wall = wp.arena_radius - np.linalg.norm(bodies, axis=-1) - radius
        apart &= (gaps.min(axis=(1, 2)) > margin) & (wall.min(axis=1) > margin)
        for a, b in zip(got[:4], expected[:4], strict=True):
            np.testing.assert_allclose(a[apart], b[apart], rtol=0, atol=1e-5)
        np.testing.assert_allclose(fast.state()[apart], state[apart], rtol=0, atol=1e-5)
        compared += int(apart.sum())
    assert compared >= 20  # the comparison covered steps, not only starts


def test_the_numba_backend_is_seeded_per_sub_env_and_resets_at_max_cycles():
    """Sub-env i's run depends on its seed only (not on B, nor on the serial or parallel
    build), the same seed repeats the run bit for bit, and a sub-env is truncated and reset
    in the step that reaches max_cycles (final observation kept)."""
    kwargs = dict(max_cycles=12, **TRACKING)

    def run(num_envs):
        env = tracking_v0.vector_env(num_envs, seed=5, backend="numba", **kwargs)
        obs, _ = env.reset()
        rng = np.random.default_rng(1)
        frames, truncations, finals = [obs[:1].copy()], [], []
        for _ in range(25):
            actions = np.zeros((num_envs, 2), dtype=np.int64)
            actions[0] = rng.integers(0, 6, 2)  # sub-env 0's actions do not depend on B
            obs, rewards, term, trunc, infos = env.step(actions)
            frames.append(obs[:1].copy())
            truncations.append(trunc[0].copy())
            finals.append((infos["_final"][0], infos["final_obs"][0].copy()))
            assert not term.any()
            assert np.isfinite(rewards).all()
        return np.stack(frames), np.stack(truncations), finals

    one, cut, finals = run(1)
    many, cut_many, _ = run(20)  # >= 16 sub-envs: the parallel build
    np.testing.assert_array_equal(one, many)
    np.testing.assert_array_equal(cut, cut_many)
    again, _, _ = run(1)
    np.testing.assert_array_equal(one, again)
    ended = [t for t, (final, _) in enumerate(finals) if final]
    assert ended == [11, 23]
    assert cut[11].all() and not cut[10].any()
    # the step that ends returns the next episode's first observation, the last one in infos
    assert not np.array_equal(one[12], finals[11][1])


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_hunting_and_tracking_numba_backends_start_as_the_parallel_env(case):
    """From the same seeds every numba sub-env starts as parallel_env().reset(seed) does, bit
    for bit, for every role's observations and for the state."""
    module, kwargs = CASES[case]
    seeds = [21, 22, 23]
    env = module.vector_env(len(seeds), backend="numba", **kwargs)
    obs, _ = env.reset(options={"seeds": np.array(seeds)})
    for b, s in enumerate(seeds):
        twin = module.parallel_env(**kwargs)
        twin_obs, _ = twin.reset(seed=s)
        for role in env.roles:
            for i, agent in enumerate(role.agents):
                np.testing.assert_array_equal(_rows(obs, role, b)[i], twin_obs[agent])
        np.testing.assert_array_equal(env.state()[b], twin.state())


def test_hunting_on_numba_captures_as_on_pymunk_under_random_abstract_actions():
    """The same seeds and random abstract actions on both backends over 600 steps (episodes
    of 200): captures and ended episodes happen on both, and their totals agree within a
    fifth (contacts are solved differently, so the runs part after the first touch)."""
    kwargs = dict(max_cycles=200, num_hunters=2, num_prey=3)
    totals = {}
    for backend in ("pymunk", "numba"):
        env = hunting_v0.vector_env(6, backend=backend, **kwargs)
        env.reset(options={"seeds": np.arange(20, 26)})
        rng = np.random.default_rng(0)
        captures = ends = 0
        for _ in range(600):
            _, rewards, _, _, infos = env.step(rng.integers(0, 6, (6, 2)))
            captures += int(rewards.sum())  # each capture pays every hunter 1
            ends += int(infos["_final"].sum())
        totals[backend] = (captures // 2, ends)
    (caught, ended), (caught_numba, ended_numba) = totals["pymunk"], totals["numba"]
    assert caught > 3 and ended >= 18
    assert abs(caught_numba - caught) <= 0.2 * caught
    assert abs(ended_numba - ended) <= 0.2 * ended
