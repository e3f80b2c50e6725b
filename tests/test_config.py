"""Parameter dataclasses: unknown keys and invalid values fail early and say why."""

import pytest

from herd_marl.config import (
    ActionParams,
    FlockParams,
    HerdingParams,
    WorldParams,
    build,
    split_params,
)
from herd_marl.envs import herding_v0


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
