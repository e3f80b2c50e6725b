"""tracking_v0 beyond tests/test_every_env.py: the target model, rewards, options and the
baseline."""

import math

import numpy as np
import pytest
from _pettingzoo_suite import quiet_suite_warnings

from herd_marl.envs import tracking_v0
from policies.heuristic import PursueAndSpread

R = 3.5
DT = 0.05


@pytest.fixture(autouse=True)
def _quiet_unknown_option_warning():
    with quiet_suite_warnings():
        yield


def test_metadata_and_factories():
    env = tracking_v0.parallel_env(num_trackers=2)
    assert env.metadata["name"] == "tracking_v0"
    assert env.possible_agents == ["tracker_0", "tracker_1"]
    assert tracking_v0.raw_env().unwrapped.metadata["name"] == "tracking_v0"
    assert env.observation_space("tracker_0") is env.observation_space("tracker_1")
    assert env.observation_space("tracker_0").shape == (11 + 2,)
    assert tracking_v0.parallel_env(num_trackers=3, num_sheep=8).observation_space(
        "tracker_0"
    ).shape == (11 + 4 + 2 * 5,)


def _run(env, seed, steps, actions_of):
    observations, _ = env.reset(seed=seed)
    trace = [np.concatenate([observations[a] for a in env.agents])]
    for t in range(steps):
        observations, rewards, *_ = env.step(actions_of(t, env))
        trace.append(np.concatenate([observations[a] for a in env.possible_agents]))
        trace.append(np.array([rewards[a] for a in env.possible_agents], dtype=np.float32))
    return np.concatenate(trace)


def test_observation_matches_the_documented_layout():
    env = tracking_v0.parallel_env(num_trackers=3, num_sheep=7, action_type="continuous")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        observations, *_ = env.step(
            {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        )
    world = env.unwrapped.world
    trackers = world.herder_positions
    target = world.positions("target")[0]
    sheep = world.sheep_positions
    nearest = min(float(np.hypot(*(target - h))) for h in trackers)
    for i, agent in enumerate(env.agents):
        own = trackers[i]
        expected = [
            *own,
            *world.herder_velocities[i],
            *(target - own),
            *world.velocities("target")[0],
            np.hypot(*(target - own)),
            R - np.hypot(*target),
            float(nearest <= 1.0),
        ]
        for j in range(3):
            if j != i:
                expected += list(trackers[j] - own)
        order = np.argsort(np.hypot(*(sheep - own).T), kind="stable")[:5]
        expected += list((sheep[order] - own).ravel())
        np.testing.assert_allclose(observations[agent], expected, rtol=1e-5, atol=1e-5)


def test_reward_is_tracked_indicator_minus_distance_shaping():
    env = tracking_v0.parallel_env(num_trackers=2, action_type="abstract")
    env.reset(
        seed=0,
        options={"target_position": [0.0, 0.0], "herder_positions": [[0.6, 0.0], [-2.5, 0.0]]},
    )
    _, rewards, terminations, truncations, infos = env.step({"tracker_0": 5, "tracker_1": 5})
    info = infos["tracker_0"]
    assert info["tracked"] and info["nearest_distance"] <= 1.0
    assert rewards == {"tracker_0": 1.0, "tracker_1": 1.0}
    assert not any(terminations.values()) and not any(truncations.values())
    env.reset(
        seed=0,
        options={"target_position": [0.0, 0.0], "herder_positions": [[3.0, 0.0], [-3.0, 0.0]]},
    )
    _, rewards, *_, infos = env.step({"tracker_0": 5, "tracker_1": 5})
    d = infos["tracker_0"]["nearest_distance"]
    assert d > 1.0 and not infos["tracker_0"]["tracked"]
    assert rewards["tracker_0"] == pytest.approx(-0.01 * (d - 1.0))
    assert infos["tracker_0"]["distance"] == pytest.approx(
        float(np.hypot(*(env.unwrapped.world.positions("target")[0] - [3.0, 0.0]))), abs=0.01
    )


def test_tracked_fraction_is_the_mean_of_the_tracked_flags_and_no_termination():
    env = tracking_v0.parallel_env(num_trackers=3, action_type="continuous", max_cycles=120)
    policy = PursueAndSpread()
    _, infos = env.reset(seed=1)
    assert infos["tracker_0"]["tracked_fraction"] == 0.0
    flags = []
    steps = 0
    while env.agents:
        _, _, terminations, truncations, infos = env.step(policy(env))
        steps += 1
        flags.append(infos["tracker_0"]["tracked"])
        assert not any(terminations.values())
    assert steps == 120 and all(truncations.values())
    assert infos["tracker_1"]["tracked_fraction"] == pytest.approx(np.mean(flags))


def test_target_stays_inside_the_wall_when_driven_into_it():
    env = tracking_v0.parallel_env(num_trackers=2, action_type="abstract")
    env.reset(
        seed=0,
        options={"target_position": [3.3, 0.0], "herder_positions": [[2.8, 0.2], [2.8, -0.2]]},
    )
    radii = []
    for _ in range(400):
        env.step({"tracker_0": 0, "tracker_1": 0})  # both run at the target, pushing outward
        radii.append(math.hypot(*env.unwrapped.world.positions("target")[0]))
    assert max(radii) <= R - 0.1 + 0.02  # its surface within 2 cm of the wall, never through
    assert env.unwrapped.world.escapes == 0


def test_target_speed_is_capped_and_wander_turns_like_the_ou_process():
    """With the trackers standing far away, the heading in state() turns at an OU rate whose
    stationary standard deviation is wander_turn_std and whose steps are small (smooth)."""
    env = tracking_v0.parallel_env(num_trackers=1, action_type="abstract", max_cycles=None)
    rates = []
    speeds = []
    for seed in range(3):
        env.reset(seed=seed)
        heading = math.atan2(env.state()[-1], env.state()[-2])
        for _ in range(1500):
            env.step({"tracker_0": 5})
            state = env.state()
            new = math.atan2(state[-1], state[-2])
            rates.append(((new - heading + math.pi) % (2 * math.pi) - math.pi) / DT)
            heading = new
            speeds.append(math.hypot(*env.unwrapped.world.velocities("target")[0]))
    rates = np.array(rates)
    assert np.max(np.abs(rates)) * DT < 0.5  # no heading jumps: a smooth wander
    assert np.std(rates) == pytest.approx(1.5, rel=0.2)
    assert abs(np.mean(rates)) < 0.5  # mean 0; 3.5 standard errors over 3 x 75 s
    assert max(speeds) <= 2.5 + 1e-6


def test_target_flees_a_close_tracker():
    env = tracking_v0.parallel_env(num_trackers=1, action_type="abstract", wander_speed=0.0)
    env.reset(seed=0, options={"target_position": [0.0, 0.0], "herder_positions": [[0.8, 0.0]]})
    for _ in range(5):
        env.step({"tracker_0": 5})
    x, y = env.unwrapped.world.positions("target")[0]
    assert x < -0.2 and abs(y) < 0.05


def test_distractor_sheep_flee_the_trackers_and_are_observed():
    env = tracking_v0.parallel_env(num_trackers=1, num_sheep=1, action_type="abstract")
    options = {
        "target_position": [-2.0, 0.0],
        "herder_positions": [[0.5, 0.0]],
        "sheep_positions": [[1.0, 0.0]],
    }
    observations, _ = env.reset(seed=0, options=options)
    assert observations["tracker_0"][11:13].tolist() == pytest.approx([0.5, 0.0])
    for _ in range(10):
        env.step({"tracker_0": 5})
    assert env.unwrapped.world.sheep_positions[0, 0] > 1.2


def test_reset_options_place_bodies_and_bad_input_raises_like_herding():
    env = tracking_v0.parallel_env(num_trackers=2, num_sheep=2)
    options = {
        "target_position": [1.0, -1.0],
        "herder_positions": [[2.0, 0.0], [0.0, 2.0]],
        "sheep_positions": [[-1.0, 0.0], [-1.5, 0.0]],
    }
    env.reset(seed=0, options=options)
    world = env.unwrapped.world
    assert world.positions("target").tolist() == [[1.0, -1.0]]
    assert world.herder_positions.tolist() == options["herder_positions"]
    assert world.sheep_positions.tolist() == options["sheep_positions"]
    with pytest.raises(ValueError, match=r"options\['target_position'\] has shape \(1, 2\)"):
        env.reset(options={"target_position": [[1.0, 0.0]]})
    with pytest.raises(ValueError, match=r"options\['target_position'\] .* outside the arena"):
        env.reset(options={"target_position": [3.45, 0.0]})
    with pytest.raises(ValueError, match="NaN or inf"):
        env.reset(options={"target_position": [np.nan, 0.0]})
    with pytest.raises(ValueError, match=r"options\['herder_positions'\] has shape"):
        env.reset(options={"herder_positions": [[0.0, 0.0]]})
    with pytest.raises(ValueError, match=r"options\['sheep_positions'\]\[1\]"):
        env.reset(options={"sheep_positions": [[0.0, 0.0], [0.0, 3.5]]})
    with pytest.warns(UserWarning, match=r"ignores unknown key\(s\) \['goal'\]"):
        env.reset(options={"goal": 1})


def test_bad_arguments_and_actions_raise():
    with pytest.raises(ValueError, match=r"num_trackers=0 is invalid: expected an integer >= 1"):
        tracking_v0.parallel_env(num_trackers=0)
    with pytest.raises(ValueError, match=r"num_sheep=-1 is invalid: expected an integer >= 0"):
        tracking_v0.parallel_env(num_sheep=-1)
    with pytest.raises(ValueError, match=r"target_max_speed=-1\.0 is invalid"):
        tracking_v0.parallel_env(target_max_speed=-1.0)
    with pytest.raises(TypeError, match=r"unknown parameter\(s\) 'goal_radius'.*tracking_radius"):
        tracking_v0.parallel_env(goal_radius=0.3)
    env = tracking_v0.parallel_env(num_trackers=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({"tracker_0": 0, "tracker_1": 0})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['tracker_1'\]"):
        env.step({"tracker_0": 0})
    with pytest.raises(ValueError, match="invalid action for agent 'tracker_1'"):
        env.step({"tracker_0": 0, "tracker_1": 6})
    with pytest.raises(ValueError, match="unknown agent 'herder_0'"):
        env.step({"tracker_0": 0, "tracker_1": 0, "herder_0": 0})


def _tracked_fraction(num_trackers: int, seeds: range) -> float:
    env = tracking_v0.parallel_env(num_trackers=num_trackers, action_type="continuous")
    policy = PursueAndSpread()
    fractions = []
    for seed in seeds:
        env.reset(seed=seed)
        infos = {}
        while env.agents:
            *_, infos = env.step(policy(env))
        fractions.append(infos["tracker_0"]["tracked_fraction"])
    return float(np.mean(fractions))


def test_one_tracker_keeps_the_target_under_half_the_time_three_do_clearly_better():
    seeds = range(100, 104)
    alone = _tracked_fraction(1, seeds)
    team = _tracked_fraction(3, seeds)
    assert alone < 0.5
    assert team > 0.7 and team > alone + 0.3


def test_heuristic_actions_are_in_the_box():
    policy = PursueAndSpread()
    rng = np.random.default_rng(0)
    for m in (1, 2, 4):
        for _ in range(50):
            actions = policy.actions_for(
                rng.uniform(-2.4, 2.4, (m, 2)), rng.uniform(-3.3, 3.3, 2), rng.normal(0, 1, 2)
            )
            assert actions.shape == (m, 2) and np.all(np.abs(actions) <= 1.0)
            assert np.all(np.hypot(*actions.T) <= 1.0 + 1e-9)


@pytest.mark.parametrize(
    ("value", "match"),
    [([0.0, [1.0]], "rectangular array"), (np.array([1j, 0.0]), "complex128")],
)
def test_a_target_position_that_is_not_real_numbers_names_the_option(value, match):
    env = tracking_v0.parallel_env()
    with pytest.raises(ValueError, match=rf"options\['target_position'\] .*{match}"):
        env.reset(seed=0, options={"target_position": value})
