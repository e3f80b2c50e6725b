"""herding_v0 behaviour beyond the PettingZoo contract and tests/test_every_env.py: layout,
rewards, options, errors, the compiled step."""

import math
import warnings

import numpy as np
import pytest

from herd_marl.envs import herding_v0
from herd_marl.features import herding_features, spread


def test_spaces_are_identical_objects_across_herders():
    env = herding_v0.parallel_env(num_herders=3)
    spaces = {id(env.observation_space(a)) for a in env.possible_agents}
    assert len(spaces) == 1
    assert env.observation_space("herder_1") is env.observation_space("herder_1")
    assert env.metadata["name"] == "herding_v0" and env.metadata["render_fps"] == 20


def test_observation_layout_matches_the_world():
    env = herding_v0.parallel_env(num_herders=3, num_sheep=7, observed_sheep=4)
    obs, infos = env.reset(seed=2)
    world = env.unwrapped.world
    herders, sheep = world.herder_positions, world.sheep_positions
    goal = np.array([0.0, -2.8])
    centre = sheep.mean(axis=0)
    assert env.observation_space("herder_0").shape == (12 + 2 * 2 + 2 * 4,)
    for i, agent in enumerate(env.agents):
        o = obs[agent].astype(np.float64)
        h = herders[i]
        d1, d2, theta = herding_features(h, centre, goal)
        assert np.allclose(o[0:2], h, atol=1e-6)
        assert np.allclose(o[2:4], world.herder_velocities[i], atol=1e-6)
        assert np.allclose(o[4:6], goal - h, atol=1e-6)
        assert np.allclose(o[6:8], centre - h, atol=1e-6)
        assert np.isclose(o[8], spread(sheep), atol=1e-6)
        assert np.allclose(o[9:12], [d1, d2, theta], atol=1e-6)
        others = [herders[j] - h for j in range(3) if j != i]
        assert np.allclose(o[12:16], np.concatenate(others), atol=1e-6)
        order = np.argsort(np.linalg.norm(sheep - h, axis=1), kind="stable")[:4]
        assert np.allclose(o[16:24], (sheep[order] - h).ravel(), atol=1e-6)
        assert infos[agent]["d1"] == pytest.approx(d1)
        assert infos[agent]["theta"] == pytest.approx(theta)
        assert -math.pi <= infos[agent]["theta"] < math.pi
        assert set(infos[agent]) >= {"d1", "d2", "theta", "success", "escapes"}


def test_reward_is_progress_minus_penalty_and_shared():
    env = herding_v0.parallel_env(num_herders=2)
    _, infos = env.reset(seed=4)
    d2_before = infos["herder_0"]["d2"]
    _, rewards, _, _, infos = env.step({"herder_0": 0, "herder_1": 0})
    expected = -0.01 + 10 * (d2_before - infos["herder_0"]["d2"])
    assert rewards["herder_0"] == pytest.approx(expected) == rewards["herder_1"]


def test_success_terminates_everyone_with_the_bonus():
    env = herding_v0.parallel_env(num_herders=2, num_sheep=1)
    goal = np.array([0.0, -2.8])
    options = {"sheep_positions": [[0.0, -2.5]], "herder_positions": [[0.0, -1.6], [0.5, -1.7]]}
    env.reset(seed=0, options=options)
    for _ in range(100):
        _, rewards, terminations, truncations, infos = env.step({a: 0 for a in env.agents})
        if not env.agents:
            break
    assert all(terminations.values()) and not any(truncations.values())
    assert infos["herder_0"]["success"] and infos["herder_0"]["d2"] < 0.25
    assert rewards["herder_0"] > 9.0
    assert np.linalg.norm(env.unwrapped.world.sheep_positions.mean(axis=0) - goal) < 0.25
    # after the end: an empty step is a no-op, an action is an error naming the agent
    assert env.step({}) == ({}, {}, {}, {}, {})
    with pytest.raises(ValueError, match="herder_0"):
        env.step({"herder_0": 0})


def test_truncation_at_max_cycles():
    env = herding_v0.parallel_env(max_cycles=5, action_type="abstract")
    env.reset(seed=0)
    for _k in range(5):
        _, _, _terminations, truncations, _ = env.step({"herder_0": 5})
    assert truncations == {"herder_0": True} and env.agents == []


def test_reset_options_place_bodies():
    env = herding_v0.parallel_env(num_herders=2, num_sheep=3)
    herders = np.array([[1.0, 1.0], [-1.0, 1.0]])
    sheep = np.array([[0.0, 0.0], [0.4, 0.0], [0.0, 0.4]])
    env.reset(seed=0, options={"herder_positions": herders, "sheep_positions": sheep})
    assert np.allclose(env.unwrapped.world.herder_positions, herders)
    assert np.allclose(env.unwrapped.world.sheep_positions, sheep)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"herder_positions": [[0.0, 0.0]]}, "shape"),
        ({"sheep_positions": np.zeros((5, 3))}, "shape"),
        ({"herder_positions": [[3.45, 0.0], [0.0, 0.0]]}, "outside the arena"),
        ({"sheep_positions": [[0, 0], [1, 1], [0, 1], [1, 0], [np.nan, 0]]}, "NaN"),
        ({"start": "sideways"}, "start"),
    ],
)
def test_bad_reset_options(options, match):
    env = herding_v0.parallel_env(num_herders=2)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ([("start", "constrained")], r"reset\(options=.*expected None or a dict .* not a list"),
        ("start", r"reset\(options='start'\) is invalid"),
        ({"sheep_positions": [[0, 0], [1]]}, r"options\['sheep_positions'\] .* rectangular array"),
        ({"herder_positions": np.array([[0.5 + 1j, 0.0]])}, r"'herder_positions'\].*complex128"),
        ({"herder_positions": [["a", "b"]]}, r"options\['herder_positions'\] .* dtype <U1"),
        ({"herder_positions": [[True, False]]}, r"options\['herder_positions'\] .* dtype bool"),
    ],
)
def test_reset_options_of_the_wrong_type_name_the_option(options, match):
    env = herding_v0.parallel_env()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_unknown_option_warns_with_its_name():
    env = herding_v0.parallel_env()
    with pytest.warns(UserWarning, match="herder_position"):
        env.reset(seed=0, options={"herder_position": [[0, 0]]})


def test_constrained_start_puts_the_flock_between_herder_and_goal():
    env = herding_v0.parallel_env(num_herders=1)
    for seed in range(50):
        _, _infos = env.reset(seed=seed)
        world = env.unwrapped.world
        centre = world.sheep_positions.mean(axis=0)
        behind = centre - np.array([0.0, -2.8])
        away = world.herder_positions[0] - centre
        cos = behind @ away / np.linalg.norm(behind) / np.linalg.norm(away)
        assert cos >= math.cos(math.pi / 4) - 1e-9
        assert np.linalg.norm(away) >= 1.0 and np.linalg.norm(behind) >= 1.0


BAD_ACTIONS = {
    "abstract": [6, -1, 2.0, "1", np.array([1, 2]), True],
    "concrete": [33, 1.5, None],
    "continuous": [
        np.array([np.nan, 0.0]),
        np.array([np.inf, 0.0]),
        np.zeros(3),
        np.array(["a", "b"]),
        3,
    ],
}


@pytest.mark.parametrize(
    ("action_type", "action"), [(k, a) for k, v in BAD_ACTIONS.items() for a in v]
)
def test_bad_action_raises_before_the_world_changes(action_type, action):
    env = herding_v0.parallel_env(num_herders=2, action_type=action_type)
    env.reset(seed=0)
    world = env.unwrapped.world
    before = world.sheep_positions.copy(), world.herder_positions.copy()
    good = env.action_space("herder_1").sample()
    with pytest.raises(ValueError) as info:
        env.step({"herder_0": action, "herder_1": good})
    assert "herder_0" in str(info.value) and "expected" in str(info.value)
    assert np.array_equal(world.sheep_positions, before[0])
    assert np.array_equal(world.herder_positions, before[1])


def test_unknown_and_missing_agents_are_rejected():
    env = herding_v0.parallel_env(num_herders=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agent 'sheep_0'"):
        env.step({"herder_0": 0, "herder_1": 0, "sheep_0": 0})
    with pytest.raises(ValueError, match="herder_1"):
        env.step({"herder_0": 0})


def test_step_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        herding_v0.parallel_env().step({"herder_0": 0})


def test_continuous_actions_are_clipped_and_capped():
    env = herding_v0.parallel_env(action_type="continuous", max_cycles=None)
    env.reset(seed=0, options={"herder_positions": [[0.0, 0.0]]})
    for _ in range(3):
        env.step({"herder_0": np.array([5.0, 5.0])})
    speed = np.linalg.norm(env.unwrapped.world.herder_velocities[0])
    assert speed == pytest.approx(1.5, rel=1e-6)


def test_rendering_does_not_change_observations():
    plain = herding_v0.parallel_env()
    drawn = herding_v0.parallel_env(render_mode="rgb_array")
    o1, _ = plain.reset(seed=5)
    o2, _ = drawn.reset(seed=5)
    for _ in range(10):
        frame = drawn.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        o1, *_ = plain.step({"herder_0": 1})
        o2, *_ = drawn.step({"herder_0": 1})
        assert np.array_equal(o1["herder_0"], o2["herder_0"])


def test_render_without_mode_warns():
    env = herding_v0.parallel_env()
    env.reset(seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert env.render() is None
    assert any("render_mode=None" in str(w.message) for w in caught)


@pytest.mark.parametrize("num_herders", [1, 2, 5])
@pytest.mark.parametrize("action_type", ["abstract", "concrete", "continuous"])
def test_any_number_of_herders_observations_stay_finite(num_herders, action_type):
    env = herding_v0.parallel_env(num_herders=num_herders, num_sheep=12, action_type=action_type)
    obs, _ = env.reset(seed=1)
    space = env.observation_space("herder_0")
    for _ in range(100):
        if not env.agents:
            obs, _ = env.reset()
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        for o in obs.values():
            assert np.isfinite(o).all() and space.contains(o)


@pytest.mark.parametrize("action_type", ["abstract", "concrete", "continuous"])
@pytest.mark.parametrize(("num_herders", "num_sheep"), [(1, 5), (3, 10)])
def test_the_compiled_step_decodes_as_the_action_type_about_the_reference_points(
    action_type, num_herders, num_sheep
):
    """The herding rules' compiled step moves the herders as the role's action type decodes
    their actions about the task's reference points (the flock's COM) and the sheep by the
    paper's field: the two plain-numpy statements a task written without kernels uses."""
    env = herding_v0.parallel_env(
        num_herders=num_herders, num_sheep=num_sheep, action_type=action_type
    )
    env.reset(seed=4)
    base = env.unwrapped
    rules, task = base.episode, base.task
    actions = base.action_types["herder"]
    rng = np.random.default_rng(0)
    for _ in range(20):
        chosen = {a: env.action_space(a).sample() for a in env.agents}
        bodies = base.body_positions()
        canonical = [actions.validate(a, chosen[a]) for a in env.agents]
        herders = actions.velocities(
            canonical, bodies["herder"], task.reference_points(bodies, env.agents)
        )
        sheep = task.behaviour(
            bodies["sheep"], rules.physics.vel[0, num_herders:], bodies["herder"], rng
        )
        env.step(chosen)
        if not env.agents:
            break
        assert np.array_equal(rules.desired_velocities[0, :num_herders], herders)
        np.testing.assert_allclose(
            rules.desired_velocities[0, num_herders:], sheep, rtol=0, atol=1e-12
        )


def test_a_custom_flock_moves_the_sheep():
    class Still:
        def __call__(self, sheep, sheep_velocities, herders, rng):
            return np.zeros_like(sheep)

    env = herding_v0.parallel_env(behaviour=Still())
    env.reset(seed=0)
    env.step({"herder_0": 0})
    assert np.array_equal(env.unwrapped.world.sheep_velocities, np.zeros((5, 2)))
