"""hunting_v0 beyond tests/test_every_env.py: capture by contact, removal of captured prey,
heterogeneous roles, rewards, options and the baseline."""

import numpy as np
import pytest
from _pettingzoo_suite import quiet_suite_warnings

from herd_marl.envs import hunting_v0
from policies.heuristic import CutOffAgainstWall

CONTACT = 0.15 + 0.1  # hunter radius + prey radius (m)


@pytest.fixture(autouse=True)
def _quiet_expected_warnings():
    # hunters and learnable prey are different roles with different spaces, by design
    # (PettingZoo's api_test exempts MPE's simple_tag from these warnings by name)
    with quiet_suite_warnings(
        "Agents have different observation space", "Observations are different shapes"
    ):
        yield


def test_roles_agents_and_spaces():
    env = hunting_v0.parallel_env(num_hunters=2, num_prey=3, learnable_prey=True)
    assert env.metadata["name"] == "hunting_v0"
    assert env.possible_agents == ["hunter_0", "hunter_1", "prey_0", "prey_1", "prey_2"]
    assert env.observation_space("hunter_0") is env.observation_space("hunter_1")
    assert env.observation_space("prey_0") is env.observation_space("prey_2")
    assert env.observation_space("hunter_0").shape == (5 + 2 + 5 * 3,)
    assert env.observation_space("prey_0").shape == (5 + 4 * 2 + 3 * 2,)
    assert hunting_v0.parallel_env(num_hunters=2).possible_agents == ["hunter_0", "hunter_1"]
    with pytest.raises(ValueError, match="learnable_prey='yes' is invalid: expected a bool"):
        hunting_v0.parallel_env(learnable_prey="yes")


def _two_prey(distance: float) -> dict:
    return {"herder_positions": [[0.0, 0.0]], "sheep_positions": [[distance, 0.0], [-2.5, 1.0]]}


def test_a_hunter_touching_a_prey_captures_it_on_the_next_step():
    env = hunting_v0.parallel_env(num_hunters=1, num_prey=2, action_type="abstract")
    env.reset(seed=0, options=_two_prey(CONTACT))
    far = env.unwrapped.world.sheep_positions[1].copy()
    _, rewards, terminations, _, infos = env.step({"hunter_0": 0})  # go toward the nearest prey
    assert rewards == {"hunter_0": 1.0}
    assert infos["hunter_0"]["captures"] == 1 and infos["hunter_0"]["remaining"] == 1
    assert infos["hunter_0"]["last_capture_step"] == 1
    assert terminations == {"hunter_0": False}
    sheep = env.unwrapped.world.sheep_positions
    assert sheep.shape == (1, 2) and np.hypot(*(sheep[0] - far)) < 0.05  # the far prey is left


def test_bodies_in_contact_capture_even_when_the_hunter_stands_still():
    env = hunting_v0.parallel_env(num_hunters=1, num_prey=2, action_type="abstract")
    env.reset(seed=0, options=_two_prey(CONTACT - 0.001))
    _, rewards, *_, infos = env.step({"hunter_0": 5})  # stop
    assert rewards["hunter_0"] == 1.0 and infos["hunter_0"]["captured"] == 1


def test_a_hunter_half_a_metre_away_does_not_capture():
    env = hunting_v0.parallel_env(num_hunters=1, num_prey=2, action_type="abstract")
    env.reset(seed=0, options=_two_prey(CONTACT + 0.5))
    _, rewards, *_, infos = env.step({"hunter_0": 0})
    assert rewards["hunter_0"] == 0.0 and infos["hunter_0"]["captures"] == 0
    assert env.unwrapped.world.sheep_positions.shape == (2, 2)
    assert infos["hunter_0"]["last_capture_step"] is None


def test_capture_needs_contact_not_proximity():
    """Without the contact handler's report nothing is captured, however close the bodies."""
    env = hunting_v0.parallel_env(num_hunters=1, num_prey=2, action_type="abstract")
    env.reset(seed=0, options=_two_prey(CONTACT))
    world = env.unwrapped.world
    world._recorder.contacts[("herder", "sheep")] = _NeverTouched()
    _, rewards, *_ = env.step({"hunter_0": 0})
    gap = np.hypot(*(world.sheep_positions[0] - world.herder_positions[0]))
    assert gap < CONTACT + 0.01 and rewards["hunter_0"] == 0.0


class _NeverTouched(set):
    """A contact record that drops every report (stands in for a world without the handler)."""

    def add(self, item):
        return None


def test_several_hunters_and_the_last_capture_terminate_everyone():
    env = hunting_v0.parallel_env(num_hunters=2, num_prey=2, action_type="abstract")
    env.reset(
        seed=0,
        options={
            "herder_positions": [[0.0, 0.0], [2.0, 0.0]],
            "sheep_positions": [[-CONTACT, 0.0], [2.0 + CONTACT, 0.0]],
        },
    )
    _, rewards, terminations, truncations, infos = env.step({"hunter_0": 0, "hunter_1": 0})
    assert rewards == {"hunter_0": 2.0, "hunter_1": 2.0}  # +1 to the team per capture
    assert terminations == {"hunter_0": True, "hunter_1": True}
    assert not any(truncations.values()) and env.agents == []
    assert infos["hunter_0"]["remaining"] == 0
    assert env.unwrapped.world.sheep_positions.shape == (0, 2)
    assert env.state()[-2:].tolist() == [0.0, 0.0]


def test_learnable_prey_captured_terminates_and_leaves_the_agents():
    env = hunting_v0.parallel_env(
        num_hunters=1, num_prey=2, learnable_prey=True, action_type="abstract"
    )
    observations, _ = env.reset(seed=0, options=_two_prey(CONTACT))
    state_shape = env.state().shape
    observations, rewards, terminations, truncations, infos = env.step(
        {"hunter_0": 0, "prey_0": 5, "prey_1": 5}
    )
    assert set(observations) == {"hunter_0", "prey_0", "prey_1"}
    assert rewards == {"hunter_0": 1.0, "prey_0": -1.0, "prey_1": 0.0}
    assert terminations == {"hunter_0": False, "prey_0": True, "prey_1": False}
    assert not any(truncations.values())
    assert infos["prey_0"]["captured"] and not infos["prey_1"]["captured"]
    assert env.agents == ["hunter_0", "prey_1"]
    assert env.state().shape == state_shape and env.state()[-2:].tolist() == [0.0, 1.0]
    hunter = observations["hunter_0"]
    assert hunter[4] == 0.5  # half the prey still free
    assert hunter[5:10].tolist() == [0.0] * 5  # the captured prey's slot is zeros
    assert hunter[14] == 1.0
    # the survivor keeps being driven by its own actions after the removal shifted its body
    before = env.unwrapped.world.sheep_positions[0].copy()
    for _ in range(10):
        observations, *_ = env.step({"hunter_0": 5, "prey_1": 0})  # toward the hunter
    after = env.unwrapped.world.sheep_positions[0]
    assert np.hypot(*after) < np.hypot(*before) - 0.2
    assert observations["prey_1"][0:2] == pytest.approx(after, abs=1e-5)
    with pytest.raises(ValueError, match="'prey_0', which is not live"):
        env.step({"hunter_0": 0, "prey_0": 0, "prey_1": 0})


def test_prey_observation_matches_the_documented_layout():
    env = hunting_v0.parallel_env(
        num_hunters=2, num_prey=3, learnable_prey=True, action_type="continuous"
    )
    env.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(5):
        observations, *_ = env.step(
            {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        )
    world = env.unwrapped.world
    hunters, prey = world.herder_positions, world.sheep_positions
    for k in range(3):
        own = prey[k]
        expected = [*own, *world.sheep_velocities[k], 3.5 - np.hypot(*own)]
        for j in range(2):
            expected += [*(hunters[j] - own), *world.herder_velocities[j]]
        for other in range(3):
            if other != k:
                expected += [*(prey[other] - own), 1.0]
        np.testing.assert_allclose(observations[f"prey_{k}"], expected, rtol=1e-5, atol=1e-5)
    for i in range(2):
        own = hunters[i]
        expected = [*own, *world.herder_velocities[i], 1.0, *(hunters[1 - i] - own)]
        for k in range(3):
            expected += [*(prey[k] - own), *world.sheep_velocities[k], 1.0]
        np.testing.assert_allclose(observations[f"hunter_{i}"], expected, rtol=1e-5, atol=1e-5)


def test_reference_point_is_the_nearest_prey_for_hunters_and_nearest_hunter_for_prey():
    env = hunting_v0.parallel_env(
        num_hunters=2, num_prey=2, learnable_prey=True, action_type="abstract"
    )
    env.reset(
        seed=0,
        options={
            "herder_positions": [[-2.0, 0.0], [2.0, 0.0]],
            "sheep_positions": [[-1.0, 1.0], [1.0, -1.0]],
        },
    )
    task, positions = env.unwrapped.task, env.unwrapped.body_positions()
    np.testing.assert_array_equal(
        task.reference_points(positions, ["hunter_0", "prey_1", "hunter_1", "prey_0"]),
        [[-1.0, 1.0], [2.0, 0.0], [1.0, -1.0], [-2.0, 0.0]],
    )


def test_reset_options_and_bad_input_raise_like_herding():
    env = hunting_v0.parallel_env(num_hunters=2, num_prey=3)
    options = {
        "herder_positions": [[2.0, 0.0], [0.0, 2.0]],
        "sheep_positions": [[-1.0, 0.0], [-1.5, 0.0], [-1.0, -0.5]],
    }
    env.reset(seed=0, options=options)
    assert env.unwrapped.world.herder_positions.tolist() == options["herder_positions"]
    assert env.unwrapped.world.sheep_positions.tolist() == options["sheep_positions"]
    with pytest.raises(ValueError, match=r"options\['sheep_positions'\] has shape \(2, 2\)"):
        env.reset(options={"sheep_positions": [[0.0, 0.0], [1.0, 0.0]]})
    with pytest.raises(ValueError, match=r"options\['herder_positions'\]\[0\] .* outside"):
        env.reset(options={"herder_positions": [[3.4, 0.0], [0.0, 0.0]]})
    with pytest.warns(UserWarning, match=r"ignores unknown key\(s\) \['target_position'\]"):
        env.reset(options={"target_position": [0.0, 0.0]})
    with pytest.raises(ValueError, match=r"num_prey=0 is invalid: expected an integer >= 1"):
        hunting_v0.parallel_env(num_prey=0)
    with pytest.raises(ValueError, match=r"num_hunters=True is invalid"):
        hunting_v0.parallel_env(num_hunters=True)
    with pytest.raises(TypeError, match=r"unknown parameter\(s\) 'tracking_radius'"):
        hunting_v0.parallel_env(tracking_radius=1.0)
    with pytest.raises(ValueError, match=r"capture_reward=inf is invalid"):
        hunting_v0.parallel_env(capture_reward=float("inf"))


def _hunt(policy, num_hunters: int, seeds: range) -> tuple[float, float]:
    env = hunting_v0.parallel_env(num_hunters=num_hunters, action_type="continuous")
    rng = np.random.default_rng(0)
    captured = []
    for seed in seeds:
        env.reset(seed=seed)
        infos = {}
        while env.agents:
            if policy is None:
                actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
            else:
                actions = policy(env)
            *_, infos = env.step(actions)
        captured.append(infos["hunter_0"]["captured"])
    return float(np.mean(captured)), float(np.min(captured))


def test_heuristic_hunters_catch_every_prey_and_beat_random_ones():
    seeds = range(3)
    mean, least = _hunt(CutOffAgainstWall(), 2, seeds)
    assert least == 5
    random_mean, _ = _hunt(None, 2, seeds)
    assert random_mean < mean


def test_heuristic_assigns_distinct_prey():
    policy = CutOffAgainstWall()
    hunters = np.array([[0.0, 0.0], [0.1, 0.0], [3.0, 0.0]])
    prey = np.array([[0.2, 0.0], [2.5, 0.0], [-2.0, 0.0]])
    assert policy.assign(hunters, prey).tolist() == [2, 0, 1]
    assert policy.assign(hunters, prey[:1]).tolist() == [0, 0, 0]
    actions = policy.actions_for(hunters, np.zeros((0, 2)), np.zeros((0, 2)))
    assert actions.tolist() == [[0.0, 0.0]] * 3
