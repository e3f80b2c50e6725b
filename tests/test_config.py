"""Parameter dataclasses: unknown keys and invalid values fail early and say why."""

import numpy as np
import pytest

from herd_marl.config import (
    ActionParams,
    FlockParams,
    HerdingParams,
    WorldParams,
    build,
    split_params,
)
from herd_marl.envs import herding_v0, hunting_v0, tracking_v0


def test_paper_values_are_the_defaults():
    flock = FlockParams()
    assert (flock.k1, flock.k2, flock.k3, flock.k4, flock.shift) == (1.0, 0.8, 1.0, 0.02, 0.05)
    world = WorldParams()
    assert world.arena_diameter == 7.0 and world.arena_radius == 3.5 and world.dt == 0.05
    task = HerdingParams()
    assert task.goal == (0.0, -2.8) and task.goal_radius == 0.25


def test_unknown_key_names_it_and_lists_valid_ones():
    with pytest.raises(TypeError) as info:
        split_params({"sheep_speed": 1.0}, FlockParams, WorldParams)
    message = str(info.value)
    assert (
        "'sheep_speed'" in message and "sheep_max_speed" in message and "arena_diameter" in message
    )
    with pytest.raises(TypeError, match="'bogus'"):
        herding_v0.parallel_env(bogus=3)
    with pytest.raises(TypeError, match="'nope'"):
        build(ActionParams, {"nope": 1})


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"num_sheep": 0}, "num_sheep"),
        ({"num_herders": 0}, "num_herders"),
        ({"sheep_max_speed": -0.5}, "sheep_max_speed"),
        ({"herder_max_speed": 0.0}, "herder_max_speed"),
        ({"goal_y": -3.4}, "goal"),
        ({"goal_radius": 0.0}, "goal_radius"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"start": "anywhere"}, "start"),
        ({"action_type": "teleport"}, "action_type"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"approach_angle": 4.0}, "approach_angle"),
        ({"observed_sheep": 0}, "observed_sheep"),
    ],
)
def test_invalid_value_raises_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError) as info:
        herding_v0.parallel_env(**kwargs)
    assert field in str(info.value)
    assert "expected" in str(info.value)


def test_overrides_reach_the_world_and_the_flock():
    env = herding_v0.parallel_env(sheep_max_speed=0.3, arena_diameter=8.0, goal_radius=0.3)
    assert env.task.flock_params.sheep_max_speed == 0.3
    assert env.world.arena_radius == 4.0
    assert env.task.params.goal_radius == 0.3


@pytest.mark.parametrize(
    ("kwargs", "field", "kind"),
    [
        ({"sheep_max_speed": "0.4"}, "sheep_max_speed", "a real number, not str"),
        ({"goal_x": None}, "goal_x", "a real number, not NoneType"),
        ({"observed_sheep": "3"}, "observed_sheep", "an integer, not str"),
        ({"substeps": 2.0}, "substeps", "an integer, not float"),
        ({"wall_segments": True}, "wall_segments", "an integer, not bool"),
        ({"k1": 1j}, "k1", "a real number, not complex"),
    ],
)
def test_a_value_of_the_wrong_type_names_the_key(kwargs, field, kind):
    with pytest.raises(ValueError, match=rf"^{field}=.* is invalid: expected {kind}$"):
        herding_v0.parallel_env(**kwargs)


def test_numpy_numbers_are_numbers():
    env = herding_v0.parallel_env(
        num_herders=np.int32(2),
        num_sheep=np.int64(4),
        observed_sheep=np.int64(3),
        sheep_max_speed=np.float32(0.25),
        substeps=np.int16(3),
        max_cycles=np.int64(7),
    )
    params, flock = env.unwrapped.task.params, env.unwrapped.task.flock_params
    assert type(params.observed_sheep) is int and params.observed_sheep == 3
    assert type(flock.sheep_max_speed) is float and flock.sheep_max_speed == 0.25
    assert env.observation_space("herder_0").shape == (12 + 2 + 2 * 3,)
    env.reset(seed=0)
    env.step({"herder_0": 0, "herder_1": 5})
    assert (
        tracking_v0.parallel_env(num_trackers=np.int64(2), num_sheep=np.uint8(3)).max_num_agents
        == 2
    )
    assert hunting_v0.parallel_env(
        num_prey=np.int64(2), capture_reward=np.float64(2)
    ).max_num_agents


@pytest.mark.parametrize(
    ("module", "kwargs", "field"),
    [
        (herding_v0, {"herder_max_speed": 1e300}, "herder_max_speed"),
        (herding_v0, {"sheep_max_speed": 1e39}, "sheep_max_speed"),
        (herding_v0, {"arena_diameter": 1e300}, "arena_diameter"),
        (herding_v0, {"k2": 1e300}, "k2"),
        (herding_v0, {"around_gain": 1e305}, "around_gain"),
        (herding_v0, {"progress_weight": 1e300}, "progress_weight"),
        (herding_v0, {"dt": 1e-308}, "herder_mass/herder_max_speed/dt"),
        (herding_v0, {"sheep_mass": 1e300}, "sheep_mass/herder_max_speed/dt"),
        (tracking_v0, {"target_max_speed": 1e300}, "target_max_speed"),
        (tracking_v0, {"flee_gain": 1e300}, "flee_gain"),
        (tracking_v0, {"tracked_reward": -1e300}, "tracked_reward"),
        (hunting_v0, {"capture_reward": 1e300}, "capture_reward"),
    ],
)
def test_absurd_finite_values_whose_consequences_overflow_are_rejected(module, kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}=.* is invalid: expected .*overflow|float32"):
        module.parallel_env(**kwargs)
