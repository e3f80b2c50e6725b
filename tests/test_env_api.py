"""PettingZoo's own test suite on herding_v0, for every action type with 1 and 3 herders."""

import functools
import warnings

import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)
from pettingzoo.test.state_test import state_test
from pettingzoo.utils.conversions import parallel_to_aec

from herd_marl.envs import herding_v0

CONFIGS = [(a, m) for a in ("abstract", "concrete", "continuous") for m in (1, 3)]


@pytest.fixture(autouse=True)
def _quiet_unknown_option_warning():
    # PettingZoo's tests pass reset(options={"options": 1}); we warn about unknown keys
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"reset\(options=\.\.\.\) ignores")
        yield


@pytest.mark.parametrize(("action_type", "num_herders"), CONFIGS)
def test_api(action_type, num_herders):
    env = herding_v0.parallel_env(num_herders=num_herders, action_type=action_type)
    api_test(parallel_to_aec(env), num_cycles=500)
    parallel_api_test(
        herding_v0.parallel_env(num_herders=num_herders, action_type=action_type), num_cycles=500
    )


@pytest.mark.parametrize(("action_type", "num_herders"), CONFIGS)
def test_seed(action_type, num_herders):
    seed_test(functools.partial(herding_v0.env, num_herders=num_herders, action_type=action_type))
    parallel_seed_test(
        functools.partial(herding_v0.parallel_env, num_herders=num_herders, action_type=action_type)
    )


@pytest.mark.parametrize(("action_type", "num_herders"), CONFIGS)
def test_state_and_render(action_type, num_herders):
    kwargs = {"num_herders": num_herders, "action_type": action_type}
    state_test(herding_v0.env(**kwargs), herding_v0.parallel_env(**kwargs))
    render_test(functools.partial(herding_v0.env, **kwargs))


def test_max_cycles():
    max_cycles_test(herding_v0)


def test_spaces_are_identical_objects_across_herders():
    env = herding_v0.parallel_env(num_herders=3)
    spaces = {id(env.observation_space(a)) for a in env.possible_agents}
    assert len(spaces) == 1
    assert env.observation_space("herder_1") is env.observation_space("herder_1")
    assert env.metadata["name"] == "herding_v0" and env.metadata["render_fps"] == 20
