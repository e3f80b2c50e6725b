"""A new task is a task file plus a version module: nothing else in the repository changes.

The test writes both files of a small task ("reach": every herder must come within a radius of
a goal point) as they would sit in ``herd_marl/tasks/reach.py`` and ``herd_marl/envs/reach_v0.py``,
into folders added to those two packages' ``__path__`` (where ``pkgutil`` and the import system
look, exactly as for a file in the repository). The task file holds the rules, the parameter
dataclass and the heuristic; the version module ``parallel_env`` and its ``ENTRY``. Then, with
no other edit, the task is found by :func:`herd_marl.registry.discover`, passes PettingZoo's suite
and every all-env check, gets golden cases, a memory-growth run, a table and figure panel in
``benchmarks.tasks``, a vector env on both backends, a TorchRL env, a Gymnasium id (one env and
``make_vec``) and a BenchMARL task.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import json
import sys
import textwrap
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _env_checks import (
    COPIES,
    check_copy_continues,
    check_entry,
    check_limits,
    check_same_seed,
    check_too_many_agents,
)
from _rollout import env_modules, golden_cases, load_golden, variants
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import herd_marl.envs
import herd_marl.tasks
from benchmarks import tasks, throughput
from herd_marl.registry import discover

TASK_FILE = '''
"""reach: M herders must each come within ``reach_radius`` of a goal point; nothing else."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from herd_marl.config import check_types, positive, require
from herd_marl.starts import check_room, place_bodies, retry_start
from herd_marl.tasks.base import Role, Task, check_positions
from herd_marl.tasks.batch import BatchRules
from herd_marl.world import BodyGroup


@dataclass(frozen=True)
class ReachParams:
    """The goal (m), how close counts as reached (m) and the start disc's radius (m)."""

    goal_x: float = 1.0
    goal_y: float = -1.0
    reach_radius: float = 0.3
    start_radius: float = 3.0

    def __post_init__(self) -> None:
        check_types(self)
        positive("reach_radius", self.reach_radius)
        positive("start_radius", self.start_radius)
        require(abs(self.goal_x) + abs(self.goal_y) < 3.0, "goal", self.goal_x, "inside")


class ReachTask(Task):
    name = "reach"
    option_keys = frozenset({"herder_positions"})

    def __init__(self, num_herders, world_params, flock_params, action_params, params):
        super().__init__(world_params, flock_params, action_params)
        self.params = params
        self.goal = np.array([params.goal_x, params.goal_y])
        wp = world_params
        self.limit = min(params.start_radius, wp.arena_radius - wp.herder_radius)
        check_room(num_herders, wp.herder_radius, self.limit, "num_herders", "the start disc")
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
        wp = self.world_params
        if "herder_positions" in options:
            given = options["herder_positions"]
            return {
                "herder": check_positions(
                    "herder_positions", given, self.role.count, wp.arena_radius, wp.herder_radius
                )
            }

        def free(point, placed):
            if any(np.hypot(*(point - q)) < 2 * wp.herder_radius for q in placed):
                return "touching another herder"
            return None

        herders = retry_start(
            lambda: place_bodies(rng, self.role.count, self.limit, free), "reach", "num_herders"
        )
        return {"herder": herders}

    def reference_points(self, positions, agents):
        return np.repeat(self.goal[None, :], len(agents), axis=0)

    def batch_rules(self, num_envs, action_types, max_cycles, physics="numba"):
        return ReachRules(self, num_envs, action_types, max_cycles, physics=physics)


class ReachRules(BatchRules):
    """The rules over B sub-envs as arrays, in plain numpy (no compiled kernel: slower than a
    compiled task, and the same on every backend): the PettingZoo env runs them with B = 1,
    the vector env with B sub-envs, on pymunk or on the compiled circle physics."""

    def __init__(self, task, num_envs, action_types, max_cycles, physics="numba"):
        super().__init__(task, num_envs, action_types, max_cycles, physics=physics)
        self.distance = np.zeros((num_envs, task.role.count))

    def group_sizes(self):
        return {"herder": self.task.role.count}

    def begin(self, rows):
        self._observe(np.asarray(rows, dtype=np.intp), first=True)

    def desired(self, actions):
        herders = self.physics.pos[:, self.slices["herder"]]
        goal = np.repeat(self.task.goal[None, :], self.task.role.count, axis=0)
        decode = self.action_types["herder"].velocities
        for b in range(self.num_envs):
            self.desired_velocities[b] = decode(list(actions["herder"][b]), herders[b], goal)
        self.desired_velocities[self.terminations["herder"]] = 0.0  # arrived: at rest

    def outcome(self):
        self._observe(np.arange(self.num_envs), first=False)

    def _observe(self, rows, first):
        offsets = self.task.goal - self.physics.pos[rows][:, self.slices["herder"]]
        distance = np.hypot(offsets[..., 0], offsets[..., 1])
        earlier = self.terminations["herder"][rows]  # arrived in an earlier step: a zero row
        bound = self.task.obs_space.high[0]
        self.observations["herder"][rows] = np.where(
            earlier[..., None], 0.0, np.clip(offsets, -bound, bound)
        )
        self.rewards["herder"][rows] = np.where(earlier | first, 0.0, -distance)
        self.terminations["herder"][rows] = earlier | (distance < self.task.params.reach_radius)
        self.distance[rows] = distance

    def infos(self, b, agents):
        reach = self.task.params.reach_radius
        infos = {}
        for i, agent in enumerate(self.task.role.agents):
            if agent in agents:
                distance = float(self.distance[b, i])
                infos[agent] = {"distance": distance, "reached": distance < reach}
        return infos

    def state(self):
        r = self.task.world_params.arena_radius
        herders = self.physics.pos[:, self.slices["herder"]].reshape(self.num_envs, -1)
        return np.clip(herders, -r, r).astype(np.float32)


@dataclass(frozen=True)
class GoToGoal:
    """The heuristic: every live herder heads straight for the goal at top speed."""

    def __call__(self, env):
        base = env.unwrapped
        offsets = base.task.goal - base.world.herder_positions
        norms = np.maximum(np.hypot(offsets[:, 0], offsets[:, 1]), 1e-12)[:, None]
        actions = (offsets / norms).astype(np.float32)
        return {agent: actions[base.task.agent_body(agent)[1]] for agent in base.agents}
'''

ENV_FILE = '''
"""reach_v0: the spec of a new task lives here, as for herding_v0."""

from herd_marl.config import ActionParams, FlockParams, WorldParams, split_params
from herd_marl.env import HerdMarlEnv
from herd_marl.envs._factory import aec_factories, torchrl_factory, vector_factory
from herd_marl.registry import EnvEntry, Metric, TaskBenchmark
from herd_marl.tasks.reach import GoToGoal, ReachParams, ReachTask


def parallel_env(num_herders=2, action_type="abstract", max_cycles=100, render_mode=None, **params):
    routed = split_params(params, WorldParams, FlockParams, ActionParams, ReachParams)
    task = ReachTask(
        num_herders,
        WorldParams(**routed[WorldParams]),
        FlockParams(**routed[FlockParams]),
        ActionParams(**routed[ActionParams]),
        ReachParams(**routed[ReachParams]),
    )
    return HerdMarlEnv(task, action_type, max_cycles, render_mode, name="reach_v0")


raw_env, env = aec_factories(parallel_env, __doc__)
vector_env = vector_factory(parallel_env, "reach_v0")
torchrl_env = torchrl_factory(vector_env, "reach_v0")

ENTRY = EnvEntry(
    task=ReachTask,
    params=ReachParams,
    team_argument="num_herders",
    heuristic=GoToGoal,
    variants=({"num_herders": 3},),
    benchmark=TaskBenchmark(
        title="the goal reached",
        metrics=(
            Metric("reached", lambda info, env: info["reached"], "reached", summary="share"),
            Metric(
                "distance",
                lambda info, env: info["distance"],
                "final distance (m)",
                panel="final distance to the goal (m)",
            ),
        ),
        ends_early="every herder reached the goal",
    ),
)
'''


@pytest.fixture(autouse=True)
def _quiet_unknown_option_warning():
    # PettingZoo's tests pass reset(options={"options": 1}); the env warns about unknown keys
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"reset\(options=\.\.\.\) ignores")
        yield


@pytest.fixture
def reach_v0(tmp_path, monkeypatch):
    """The two files of the reach task, where the packages look for tasks and envs."""
    for package, folder, name, text in (
        (herd_marl.tasks, "tasks", "reach", TASK_FILE),
        (herd_marl.envs, "envs", "reach_v0", ENV_FILE),
    ):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / f"{name}.py").write_text(textwrap.dedent(text))
        monkeypatch.setattr(package, "__path__", [*package.__path__, str(tmp_path / folder)])
    importlib.invalidate_caches()
    yield importlib.import_module("herd_marl.envs.reach_v0")
    for package, name in ((herd_marl.envs, "reach_v0"), (herd_marl.tasks, "reach")):
        sys.modules.pop(f"{package.__name__}.{name}", None)
        if hasattr(package, name):
            delattr(package, name)


def test_discovery_finds_the_new_task(reach_v0):
    found = discover()
    assert found["reach_v0"].module is reach_v0
    assert list(found)[:3] == ["herding_v0", "tracking_v0", "hunting_v0"]  # declared order
    assert list(found)[-1] == "reach_v0"  # no order declared: after them
    assert herd_marl.envs.reach_v0 is reach_v0
    assert env_modules()["reach_v0"] is reach_v0


def test_a_task_written_as_two_files_passes_pettingzoo_suite(reach_v0):
    for action_type in ("abstract", "continuous"):
        api_test(parallel_to_aec(reach_v0.parallel_env(action_type=action_type)), num_cycles=100)
        parallel_api_test(reach_v0.parallel_env(action_type=action_type), num_cycles=100)
        parallel_seed_test(functools.partial(reach_v0.parallel_env, action_type=action_type))
    # PettingZoo's max_cycles test resets without a seed and counts every agent's steps: a
    # random start within the reach radius of the goal would end an agent's episode before
    # max_cycles (a flaky failure), so the goal is made unreachable in its 4 steps
    unreachable = {"reach_radius": 1e-9}
    max_cycles_test(
        SimpleNamespace(
            parallel_env=functools.partial(reach_v0.parallel_env, **unreachable),
            env=functools.partial(reach_v0.env, **unreachable),
        )
    )


def test_the_all_env_checks_cover_it_and_pass(reach_v0):
    cases = {key: case for key, case in golden_cases().items() if key.startswith("reach_v0/")}
    assert len(cases) == 3 * 2  # three action types, the defaults and the declared variant
    # the committed-data check names exactly the new cases: `python -m tests.regen_golden`
    # writes them
    assert set(golden_cases()) - set(load_golden()) == set(cases)
    assert variants()["reach_v0"] == [{}, {"num_herders": 3}]
    check_entry(reach_v0)
    for module, kwargs in cases.values():
        check_same_seed(module, kwargs)
    for variant in variants()["reach_v0"]:
        for action_type in ("abstract", "continuous"):
            check_limits(reach_v0, variant, action_type)
            for how in COPIES:
                check_copy_continues(reach_v0, variant, action_type, how)
    check_too_many_agents(reach_v0, "num_herders")


def test_the_memory_figure_covers_it(reach_v0):
    assert "reach_v0" in throughput.memory_envs()
    growth = throughput.episode_memory_growth("reach_v0", episodes=5, warm_up=2, steps=10)
    assert growth is None or np.isfinite(growth)


def test_the_tasks_benchmark_runs_and_reports_it(reach_v0, tmp_path, monkeypatch):
    assert list(tasks.benchmarked()) == ["tracking_v0", "hunting_v0", "reach_v0"]
    monkeypatch.setattr(tasks, "TEAM_SIZES", (1,))
    monkeypatch.setattr(tasks, "MAX_CYCLES", 20)
    tasks.main(["--episodes", "2", "--out", str(tmp_path / "run")])
    table = (tmp_path / "run" / "tasks.md").read_text()
    assert "### reach_v0: the goal reached" in table
    assert "| policy | M | reached | final distance (m) |\n|---|---:|---:|---|\n" in table
    assert "unless every prey is caught or every herder reached the goal." in table
    records = json.loads((tmp_path / "run" / "episodes.json").read_text())
    mine = [r for r in records if r["task"] == "reach_v0"]
    assert len(mine) == 3 * 2 and all({"reached", "distance"} <= set(r) for r in mine)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["heuristics"]["reach_v0"] == "GoToGoal()"
    assert Path(tmp_path / "run" / "tasks.png").stat().st_size > 0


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


def test_its_vector_env_is_its_parallel_env_per_sub_env(reach_v0):
    """The version module's one line gives the new task the vector API: each sub-env is the
    PettingZoo env from its seed, and a herder that reached the goal keeps a zero row."""
    vector = reach_v0.vector_env(2, max_cycles=60)
    twins = [reach_v0.parallel_env(max_cycles=60) for _ in range(2)]
    obs, _ = vector.reset(options={"seeds": np.array([3, 4])})
    twin_obs = [twin.reset(seed=s)[0] for twin, s in zip(twins, (3, 4), strict=True)]
    left = 0
    for _ in range(80):
        for b, twin in enumerate(twins):
            for i, agent in enumerate(twin.possible_agents):
                if agent in twin_obs[b]:
                    np.testing.assert_array_equal(obs[b, i], twin_obs[b][agent])
                else:
                    assert not obs[b, i].any()
                    left += 1
        actions = np.zeros((2, 2), dtype=np.int64)  # "go toward" the goal
        obs, rewards, terminations, _, infos = vector.step(actions)
        for b, twin in enumerate(twins):
            twin_obs[b], reward, term, _, _ = twin.step({a: 0 for a in twin.agents})
            for i, agent in enumerate(twin.possible_agents):
                if agent in reward:
                    assert rewards[b, i] == np.float32(reward[agent])
                    assert terminations[b, i] == term[agent]
            if not twin.agents:
                assert infos["_final"][b]
                twin_obs[b], _ = twin.reset()
    assert left > 0  # some herder reached the goal before the other and kept its zero row


def test_its_rules_run_on_the_compiled_physics_too(reach_v0):
    """The same plain-numpy rules on the numba backend: from the same seeds the sub-envs start
    where the pymunk ones do and, while no bodies touch, follow them to rounding."""
    runs = {}
    for backend in ("pymunk", "numba"):
        vector = reach_v0.vector_env(3, backend=backend, max_cycles=60)
        vector.reset(options={"seeds": np.array([5, 6, 7])})
        states = [vector.state()]
        for _ in range(6):
            vector.step(np.full((3, 2), 3, dtype=np.int64))  # abstract 3: go around, left
            states.append(vector.state())
        runs[backend] = np.array(states)
    np.testing.assert_array_equal(runs["numba"][0], runs["pymunk"][0])
    assert np.max(np.abs(runs["numba"] - runs["pymunk"])) < 1e-6
    assert np.max(np.abs(runs["pymunk"][-1] - runs["pymunk"][0])) > 0.1  # they moved


def test_its_torchrl_env_passes_torchrls_check(reach_v0):
    pytest.importorskip(
        "torchrl", reason="extra 'torchrl' not installed: pip install -e '.[torchrl]'"
    )
    from torchrl.envs.utils import check_env_specs

    for backend in ("pymunk", "numba"):
        env = reach_v0.torchrl_env(num_envs=2, seed=0, backend=backend)
        assert env.group_map == {"herder": ["herder_0", "herder_1"]}
        check_env_specs(env)


def test_it_gets_a_gymnasium_id_and_a_vector_id(reach_v0):
    import gymnasium

    ids = herd_marl.registry.register_gymnasium()
    assert "herd_marl/SingleReach-v0" in ids
    try:
        with pytest.raises(TypeError, match="exactly one agent; do not pass num_herders"):
            gymnasium.make("herd_marl/SingleReach-v0", num_herders=1)
        env = gymnasium.make("herd_marl/SingleReach-v0")
        obs, _ = env.reset(seed=3)
        parallel = reach_v0.parallel_env(num_herders=1, max_cycles=None)
        first, _ = parallel.reset(seed=3)
        np.testing.assert_array_equal(obs, first["herder_0"])
        vector = gymnasium.make_vec("herd_marl/SingleReach-v0", num_envs=3)
        batch, _ = vector.reset(seed=0)
        assert batch.shape == (3, *env.observation_space.shape)
        batch, rewards, *_ = vector.step(vector.action_space.sample())
        assert rewards.shape == (3,) and np.isfinite(batch).all()
    finally:
        gymnasium.registry.pop("herd_marl/SingleReach-v0", None)


def test_it_is_a_benchmarl_task(reach_v0):
    pytest.importorskip(
        "benchmarl", reason="extra 'benchmarl' not installed: pip install -e '.[benchmarl]'"
    )
    # the task enum is built from discover() when the module is imported: import it afresh
    spec = importlib.util.find_spec("herd_marl.wrappers.benchmarl_task")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert [member.name for member in module.HerdMarlTask] == [
        "HERDING",
        "TRACKING",
        "HUNTING",
        "REACH",
    ]
    task = module.HerdMarlTask.REACH.get_task(config={"num_herders": 2, "max_cycles": 50})
    env = task.get_env_fun(num_envs=2, continuous_actions=False, seed=0, device="cpu")()
    assert task.group_map(env) == {"herder": ["herder_0", "herder_1"]}
    assert task.max_steps(env) == 50
    rollout = env.rollout(3)
    assert rollout["next", "herder", "reward"].shape == (2, 3, 2, 1)
