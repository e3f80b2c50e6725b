"""The one simulator of tracking_v0 and hunting_v0: their batched rules on B pymunk worlds
(:class:`herd_marl.pymunk_batch.PymunkBatch`) run the PettingZoo env (B = 1) and the vector env's
pymunk backend; a removed body leaves its pymunk space; a sheep behaviour of the user's own runs
on either physics, drawing from each sub-env's own Generator."""

from __future__ import annotations

import numpy as np
import pytest

from herd_marl.circle_physics import PARKED
from herd_marl.envs import hunting_v0, tracking_v0
from herd_marl.flock import PotentialField
from herd_marl.pymunk_batch import PymunkBatch


class JitteryField:
    """The potential field plus Gaussian jitter: a behaviour that draws from the Generator."""

    def __init__(self, field: PotentialField) -> None:
        self.field = field

    def __call__(self, sheep, sheep_velocities, herders, rng):
        calm = self.field(sheep, sheep_velocities, herders, rng)
        return calm + 0.05 * rng.standard_normal(calm.shape)


def _jittery(module, **kwargs):
    base = module.parallel_env(**kwargs).task
    return JitteryField(PotentialField(base.flock_params, base.world_params.arena_radius))


def test_the_pettingzoo_env_runs_on_the_batched_rules_over_one_pymunk_world():
    for env in (tracking_v0.parallel_env(), hunting_v0.parallel_env()):
        assert env.episode is not None
        assert isinstance(env.episode.physics, PymunkBatch)
        assert env.world is env.episode.physics.worlds[0]
        env.reset(seed=4)
        for _ in range(20):
            env.step({a: 1 for a in env.agents})
        # the arrays the rules read are the world's bodies
        positions = env.body_positions()
        for name in env.world.groups:
            np.testing.assert_array_equal(positions[name], env.world.positions(name))


def test_a_captured_prey_leaves_its_pymunk_space_and_its_row_stays_parked():
    env = hunting_v0.parallel_env(num_hunters=1, num_prey=2)
    env.reset(
        seed=0,
        options={"herder_positions": [[0.0, 0.0]], "sheep_positions": [[0.3, 0.0], [-2.5, 2.0]]},
    )
    caught = None
    for step in range(60):
        _, _, _, _, infos = env.step({"hunter_0": 1})  # abstract 1: run at the nearest prey
        if infos["hunter_0"]["captured"]:
            caught = step
            break
    assert caught is not None, "the hunter never reached the prey beside it"
    physics = env.episode.physics
    assert env.world.count("sheep") == 1  # out of the pymunk space
    prey = physics.pos[0, env.episode.slices["sheep"]]
    assert prey[0, 0] >= PARKED and np.all(physics.vel[0, 1] == 0.0)  # the captured one parked
    np.testing.assert_array_equal(env.world.positions("sheep"), prey[1:])  # the free one
    assert env.body_positions()["sheep"][0, 0] >= PARKED
    # the world keeps stepping the free prey alone; the parked row never moves again
    for _ in range(5):
        env.step({"hunter_0": 1})
    np.testing.assert_array_equal(physics.pos[0, 1], prey[0])
    np.testing.assert_array_equal(env.world.positions("sheep"), physics.pos[0, 2:3])


@pytest.mark.parametrize(
    ("module", "kwargs"),
    [(tracking_v0, {"num_trackers": 2, "num_sheep": 4}), (hunting_v0, {"num_prey": 3})],
)
def test_a_random_behaviour_of_ones_own_runs_on_both_physics_each_pymunk_sub_env_the_pettingzoo_env(
    module, kwargs
):
    behaviour = _jittery(module, **kwargs)
    seeds = [11, 12, 13]
    actions = np.random.default_rng(5).integers(0, 6, (40, len(seeds), 3))
    runs = {}
    for backend in ("pymunk", "numba"):
        vec = module.vector_env(3, backend=backend, behaviour=behaviour, **kwargs)
        vec.reset(options={"seeds": np.array(seeds)})
        states = []
        agents = vec.roles[0].count
        for t in range(40):
            vec.step(actions[t, :, :agents])
            states.append(vec.state())
        runs[backend] = np.array(states)
    for i, seed in enumerate(seeds):
        env = module.parallel_env(behaviour=behaviour, **kwargs)
        env.reset(seed=seed)
        for t in range(40):
            assert env.agents  # no episode ends this early (the vector env would autoreset)
            env.step({a: int(actions[t, i, k]) for k, a in enumerate(env.agents)})
            np.testing.assert_array_equal(env.state(), runs["pymunk"][t, i])
    # the numba physics follows in distribution; the jitter is the same draws, so the states
    # stay close over a short run (bodies seldom touch here)
    assert np.max(np.abs(runs["numba"] - runs["pymunk"])) < 0.5
    assert not np.array_equal(runs["pymunk"][:, 0], runs["pymunk"][:, 1])


def test_a_split_inside_a_body_group_is_refused():
    env = hunting_v0.parallel_env(num_hunters=2)
    task = env.task
    with pytest.raises(ValueError, match="split=1 falls inside a body group"):
        PymunkBatch(
            task.world_params,
            task.body_groups(),
            {"herder": slice(0, 2), "sheep": slice(2, 7)},
            1,
            split=1,
        )
