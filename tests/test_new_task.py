"""A new task is a tasks file plus an envs file: nothing in herd_marl changes.

The test writes both files of a tiny task ("reach": every herder must reach a goal point) into a
temporary package, imports them like any user module, and runs PettingZoo's own suite on it.
"""

import functools
import importlib
import sys
import textwrap
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

TASK_FILE = '''
"""reach: M herders must each come within 0.3 m of a goal point; nothing else in the world."""

import numpy as np
from gymnasium import spaces

from herd_marl.tasks.base import Outcome, Role, Task
from herd_marl.starts import sample_in_disc
from herd_marl.world import BodyGroup

GOAL = np.array([1.0, -1.0])


class ReachTask(Task):
    name = "reach"
    option_keys = frozenset({"herder_positions"})

    def __init__(self, num_herders, world_params, flock_params, action_params):
        super().__init__(world_params, flock_params, action_params)
        self.role = Role("herder", "herder", num_herders, world_params.herder_max_speed)
        r = world_params.arena_radius
        self.obs_space = spaces.Box(-2 * r, 2 * r, (2,), np.float32)
        self.state_box = spaces.Box(-r, r, (2 * num_herders,), np.float32)

    def body_groups(self):
        wp = self.world_params
        return [BodyGroup("herder", wp.herder_radius, wp.herder_mass)]

    def roles(self):
        return [self.role]

    def observation_space(self, role):
        return self.obs_space

    def state_space(self):
        return self.state_box

    def start_positions(self, rng, options):
        placed = [sample_in_disc(rng, 3.0) for _ in range(self.role.count)]
        return {"herder": np.asarray(options.get("herder_positions", placed), dtype=float)}

    def reference_points(self, world, agents):
        return np.repeat(GOAL[None, :], len(agents), axis=0)

    def scripted_velocities(self, world, rng):
        return {}

    def evaluate(self, world, agents, first):
        offsets = GOAL - world.herder_positions
        distance = np.hypot(offsets[:, 0], offsets[:, 1])
        obs, rewards, done, infos = {}, {}, {}, {}
        for agent in agents:
            i = int(agent.rpartition("_")[2])
            obs[agent] = offsets[i].astype(np.float32)
            rewards[agent] = -float(distance[i])
            done[agent] = bool(distance[i] < 0.3)
            infos[agent] = {"distance": float(distance[i])}
        return Outcome(obs, rewards, done, infos)

    def state(self, world):
        return world.herder_positions.ravel().astype(np.float32)
'''

ENV_FILE = '''
"""reach_v0: the spec of a user's task lives here, as for herding_v0."""

from herd_marl.config import ActionParams, FlockParams, WorldParams, split_params
from herd_marl.env import HerdMarlEnv
from herd_marl.envs._factory import aec_factories
from usertasks.tasks.reach import ReachTask


def parallel_env(num_herders=2, action_type="abstract", max_cycles=100, render_mode=None, **params):
    routed = split_params(params, WorldParams, FlockParams, ActionParams)
    task = ReachTask(
        num_herders,
        WorldParams(**routed[WorldParams]),
        FlockParams(**routed[FlockParams]),
        ActionParams(**routed[ActionParams]),
    )
    return HerdMarlEnv(task, action_type, max_cycles, render_mode, name="reach_v0")


raw_env, env = aec_factories(parallel_env, __doc__)
'''


@pytest.fixture(autouse=True)
def _quiet_unknown_option_warning():
    # PettingZoo's tests pass reset(options={"options": 1}); the env warns about unknown keys
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"reset\(options=\.\.\.\) ignores")
        yield


@pytest.fixture
def reach_v0(tmp_path, monkeypatch):
    package = tmp_path / "usertasks"
    for sub, name, text in (("tasks", "reach", TASK_FILE), ("envs", "reach_v0", ENV_FILE)):
        (package / sub).mkdir(parents=True, exist_ok=True)
        (package / sub / "__init__.py").write_text("")
        (package / sub / f"{name}.py").write_text(textwrap.dedent(text))
    (package / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("usertasks.envs.reach_v0")
    yield module
    for name in [m for m in sys.modules if m.startswith("usertasks")]:
        del sys.modules[name]


def test_a_task_written_as_two_files_passes_pettingzoo_suite(reach_v0):
    for action_type in ("abstract", "continuous"):
        api_test(parallel_to_aec(reach_v0.parallel_env(action_type=action_type)), num_cycles=100)
        parallel_api_test(reach_v0.parallel_env(action_type=action_type), num_cycles=100)
        parallel_seed_test(functools.partial(reach_v0.parallel_env, action_type=action_type))
    max_cycles_test(reach_v0)


def test_the_generic_env_runs_its_rules(reach_v0):
    env = reach_v0.parallel_env(num_herders=2, action_type="abstract")
    env.reset(seed=0, options={"herder_positions": [[-2.0, 1.0], [1.0, -1.5]]})
    assert env.unwrapped.world.herder_positions.tolist() == [[-2.0, 1.0], [1.0, -1.5]]
    finished = {}
    for step in range(1, 100):
        actions = {agent: 0 for agent in env.agents}  # "go toward" the task's reference point
        _, rewards, terminations, _, infos = env.step(actions)
        for agent, done in terminations.items():
            assert rewards[agent] == pytest.approx(-infos[agent]["distance"])
            if done:
                finished[agent] = step
        if not env.agents:
            break
    # the near herder (0.5 m off) arrives first and leaves env.agents while the other goes on
    assert finished["herder_1"] < finished["herder_0"]
    assert set(finished) == {"herder_0", "herder_1"}
    distance = np.hypot(*(env.unwrapped.world.herder_positions - [1.0, -1.0]).T)
    assert np.all(distance < 0.3 + 0.1)
