"""PettingZoo's own test suite on herding_v0, for every action type with 1 and 3 herders."""

import pytest
from _pettingzoo_suite import api_suite, quiet_suite_warnings, seed_suite, state_and_render_suite
from pettingzoo.test import max_cycles_test

from herd_marl.envs import herding_v0

CONFIGS = [(a, m) for a in ("abstract", "concrete", "continuous") for m in (1, 3)]


@pytest.fixture(autouse=True)
def _quiet_unknown_option_warning():
    with quiet_suite_warnings():
        yield


@pytest.mark.parametrize(("action_type", "num_herders"), CONFIGS)
def test_api(action_type, num_herders):
    api_suite(herding_v0, {"num_herders": num_herders, "action_type": action_type}, 500)


@pytest.mark.parametrize(("action_type", "num_herders"), CONFIGS)
def test_seed(action_type, num_herders):
    # 500 cycles: PettingZoo's default
    seed_suite(herding_v0, {"num_herders": num_herders, "action_type": action_type}, 500)


@pytest.mark.parametrize(("action_type", "num_herders"), CONFIGS)
def test_state_and_render(action_type, num_herders):
    state_and_render_suite(herding_v0, {"num_herders": num_herders, "action_type": action_type})


def test_max_cycles():
    max_cycles_test(herding_v0)


def test_spaces_are_identical_objects_across_herders():
    env = herding_v0.parallel_env(num_herders=3)
    spaces = {id(env.observation_space(a)) for a in env.possible_agents}
    assert len(spaces) == 1
    assert env.observation_space("herder_1") is env.observation_space("herder_1")
    assert env.metadata["name"] == "herding_v0" and env.metadata["render_fps"] == 20
