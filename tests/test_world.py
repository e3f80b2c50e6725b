"""The pymunk world: batch bookkeeping, containment, contacts, removal."""

import copy
import gc
import math
import os
import pickle
import subprocess
import sys
import weakref

import numpy as np
import pymunk
import pytest

from herd_marl import _pymunk_access
from herd_marl.config import WorldParams
from herd_marl.envs import herding_v0
from herd_marl.world import BodyGroup, World

PARAMS = WorldParams()
GROUPS = [BodyGroup("herder", 0.15, 5.0), BodyGroup("sheep", 0.1, 1.0)]


def _world(herders, sheep):
    world = World(PARAMS, GROUPS)
    world.reset({"herder": np.asarray(herders, float), "sheep": np.asarray(sheep, float)})
    return world


def test_batch_records_map_to_the_right_bodies():
    rng = np.random.default_rng(0)
    herders = rng.uniform(-1, 1, size=(3, 2))
    sheep = rng.uniform(-2, 2, size=(7, 2)) + np.array([0, 0.05])
    world = _world(herders, sheep)
    assert np.allclose(world.herder_positions, herders)
    assert np.allclose(world.sheep_positions, sheep)
    velocities = {"herder": rng.uniform(-1, 1, (3, 2)), "sheep": rng.uniform(-0.5, 0.5, (7, 2))}
    world.step(velocities)
    for name, bodies in world._bodies.items():
        per_body = np.array([tuple(b.position) for b in bodies])
        assert np.allclose(world.positions(name), per_body)


def test_free_bodies_move_with_their_desired_velocity():
    world = _world([[0.0, 0.0]], [[2.0, 0.0]])
    velocities = {"herder": np.array([[1.0, 0.0]]), "sheep": np.array([[0.0, 0.5]])}
    world.step(velocities)
    # the force reaching the desired velocity acts after the first substep's position update
    lag = (PARAMS.substeps - 1) / PARAMS.substeps
    assert np.allclose(world.herder_positions, [[PARAMS.dt * lag, 0.0]])
    assert np.allclose(world.sheep_velocities, [[0.0, 0.5]])
    before = world.sheep_positions.copy()
    world.step(velocities)
    assert np.allclose(world.sheep_positions - before, [[0.0, 0.5 * PARAMS.dt]])
    assert np.allclose(world.herder_velocities, [[1.0, 0.0]])


def test_a_group_left_out_is_held_at_rest():
    world = _world([[0.0, 0.0]], [[2.0, 0.0]])
    world.step({"herder": np.array([[1.0, 0.0]]), "sheep": np.array([[0.5, 0.0]])})
    world.step({"herder": np.array([[1.0, 0.0]])})
    assert np.allclose(world.sheep_velocities, 0.0)


def test_contacts_are_recorded_by_collision_handler():
    world = World(PARAMS, GROUPS)
    world.record_contacts("herder", "sheep")
    # overlapping by 1 cm (exactly touching circles are no contact for Chipmunk)
    world.reset({"herder": np.array([[0.0, 0.0], [2.0, 0.0]]), "sheep": np.array([[0.24, 0.0]])})
    world.step({})
    assert world.contacts("herder", "sheep") == {(0, 0)}


def test_remove_keeps_the_mapping_consistent():
    world = _world([[0.0, 0.0]], [[1.0, 0.0], [2.0, 0.0], [-1.0, 1.0]])
    world.remove("sheep", [1])
    assert world.count("sheep") == 2
    assert np.allclose(world.sheep_positions, [[1.0, 0.0], [-1.0, 1.0]])
    world.step({"sheep": np.array([[0.0, 1.0], [1.0, 0.0]])})
    assert np.allclose(world.sheep_velocities, [[0.0, 1.0], [1.0, 0.0]])
    moved = world.sheep_positions - np.array([[1.0, 0.0], [-1.0, 1.0]])
    assert moved[0, 0] == 0 and moved[0, 1] > 0 and moved[1, 0] > 0 and moved[1, 1] == 0


def test_escaped_body_is_projected_back_and_counted():
    world = _world([[0.0, 0.0]], [[1.0, 0.0]])
    body = world._bodies["sheep"][0]
    body.position = (4.0, 0.0)  # teleport outside, as a tunnelling body would end up
    escaped = world.step({})
    assert escaped == 1 and world.escapes == 1
    r = math.hypot(*world.sheep_positions[0])
    assert np.isclose(r, PARAMS.arena_radius - 0.1)
    assert np.isclose(math.hypot(*body.position), PARAMS.arena_radius - 0.1)


def test_a_replaced_space_is_freed_at_once():
    """No reference cycle keeps an old space (and its C memory) for the garbage collector,
    also with a collision handler recording contacts. With pymunk's public API only
    (HERD_MARL_PYMUNK_PUBLIC) the handler's link stays and the collector frees the space."""
    world = World(PARAMS, GROUPS)
    world.record_contacts("herder", "sheep")
    positions = {"herder": np.zeros((1, 2)), "sheep": np.array([[1.0, 0.0], [2.0, 0.0]])}
    world.reset(positions)
    world.step({})
    world.remove("sheep", [0])
    old = weakref.ref(world.space)
    gc.disable()
    try:
        world.reset(positions)
        if _pymunk_access.PUBLIC:
            assert old() is not None
            gc.collect()
        assert old() is None
    finally:
        gc.enable()


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_while_bodies_touch_continues_bit_for_bit(how):
    """A herder pushing two sheep into the wall: Chipmunk carries overlap-correction velocities,
    warm-started impulses and its pair order between steps, which a copy must reproduce."""
    world = World(PARAMS, GROUPS)
    world.record_contacts("herder", "sheep")
    world.reset({"herder": np.array([[2.6, 0.0]]), "sheep": np.array([[2.9, 0.1], [3.0, -0.2]])})
    push = {"herder": np.array([[1.5, 0.0]])}  # sheep held at rest
    for _ in range(5):
        world.step(push)
    world.remove("sheep", [1])
    world.step(push)
    assert world.contacts("herder", "sheep")
    twin = pickle.loads(pickle.dumps(world)) if how == "pickle" else copy.deepcopy(world)
    assert twin.generation == world.generation
    for k in range(40):
        velocity = {"herder": np.array([[1.5 * math.cos(k / 5), 1.5 * math.sin(k / 5)]])}
        world.step(velocity)
        twin.step(velocity)
        assert world._records.tobytes() == twin._records.tobytes()
        assert world.contacts("herder", "sheep") == twin.contacts("herder", "sheep")


def test_a_world_changed_through_its_space_cannot_be_copied():
    world = _world([[0.0, 0.0]], [[1.0, 0.0]])
    world.step({})
    world._bodies["sheep"][0].position = (1.5, 0.0)  # behind the world's back
    world.step({})
    with pytest.raises(RuntimeError, match=r"could not copy the world.*world\.space"):
        copy.deepcopy(world)


def test_space_is_rebuilt_on_reset():
    world = _world([[0.0, 0.0]], [[1.0, 0.0]])
    first = world.space
    world.reset({"herder": np.zeros((1, 2)), "sheep": np.ones((1, 2))})
    assert world.space is not first and isinstance(world.space, pymunk.Space)
    assert world.escapes == 0 and world.time == 0.0


def test_no_escapes_with_herders_driven_into_the_wall():
    """10^4 steps of three herders at full speed straight into the wall, sheep squeezed."""
    env = herding_v0.parallel_env(
        num_herders=3, num_sheep=10, action_type="continuous", max_cycles=None
    )
    env.reset(seed=3)
    world = env.unwrapped.world
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(3, 2))
    for step in range(10_000):
        if step % 500 == 0:
            directions = rng.normal(size=(3, 2))
        unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
        env.step({f"herder_{i}": unit[i].astype(np.float32) for i in range(3)})
        if not env.agents:  # the flock reached the goal by chance: start again
            env.reset(seed=step)
    assert world.escapes == 0
    for name in world.groups:
        radius = np.linalg.norm(world.positions(name), axis=1)
        assert np.all(radius <= PARAMS.arena_radius)


def test_prepared_batch_calls_match_the_public_batch_api(monkeypatch):
    """The world's direct Chipmunk calls and pymunk's public API give one trajectory."""
    rng = np.random.default_rng(5)
    herders, sheep = rng.uniform(-1, 1, (2, 2)), rng.uniform(-2, 2, (6, 2))
    monkeypatch.setattr(_pymunk_access, "PUBLIC", False)  # also under the environment switch
    fast = _world(herders, sheep)
    monkeypatch.setattr(_pymunk_access, "PUBLIC", True)
    public = _world(herders, sheep)
    assert fast._io.fast and not public._io.fast
    for step in range(50):
        if step == 25:  # scattered records after a removal
            fast.remove("sheep", [2])
            public.remove("sheep", [2])
        velocities = {
            "herder": rng.uniform(-1.5, 1.5, (2, 2)),
            "sheep": rng.uniform(-0.5, 0.5, (fast.count("sheep"), 2)),
        }
        fast.step(velocities)
        public.step(velocities)
        assert np.array_equal(fast.sheep_positions, public.sheep_positions)
        assert np.array_equal(fast.herder_velocities, public.herder_velocities)


def test_batch_buffers_live_as_long_as_the_world():
    """pymunk never frees a batch Buffer's C arrays: a world that made new ones per reset
    leaked about 1 KB per episode. It keeps its three for its whole life."""
    world = _world([[0.0, 0.0]], [[1.0, 0.0]])
    buffers = (world._id_buffer, world._set_buffer, world._get_buffer)
    for _ in range(3):
        world.reset({"herder": np.zeros((1, 2)), "sheep": np.ones((1, 2))})
        world.step({})
    world.remove("sheep", [0])
    now = (world._id_buffer, world._set_buffer, world._get_buffer)
    assert all(a is b for a, b in zip(buffers, now, strict=True))


def test_fast_paths_are_taken_after_a_reset(monkeypatch):
    """Right after a reset Chipmunk's records are in our order, so forces are written per
    block and the direct step and read are used; collision handlers switch the direct step
    off (their callbacks need pymunk's Space.step), and a removal scatters the records."""
    monkeypatch.setattr(_pymunk_access, "PUBLIC", False)  # also under the environment switch
    world = _world([[0.0, 0.0], [1.0, 0.0]], [[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]])
    assert world._force_blocks is not None
    assert world._io.fast
    world.remove("sheep", [0])
    assert world._force_blocks is None  # Chipmunk moved its last body into the gap
    recording = World(PARAMS, GROUPS)
    recording.record_contacts("herder", "sheep")
    recording.reset({"herder": np.zeros((1, 2)), "sheep": np.ones((1, 2))})
    assert not recording._io.fast and recording._force_blocks is not None


def test_the_environment_switch_forces_the_public_api():
    """HERD_MARL_PYMUNK_PUBLIC=1 makes every world use pymunk's public API (CI runs the world
    and every-env tests so); the trajectory is the same, bit for bit."""
    code = (
        "import numpy as np; from herd_marl import _pymunk_access as a; "
        "from herd_marl.envs import herding_v0; "
        "env = herding_v0.parallel_env(); env.reset(seed=3); "
        "[env.step({'herder_0': 3}) for _ in range(50)]; "
        "print(a.PUBLIC, env.unwrapped.world._io.fast, "
        "env.unwrapped.world.sheep_positions.tobytes().hex())"
    )
    runs = {}
    for value in ("1", "0"):
        environ = {**os.environ, "HERD_MARL_PYMUNK_PUBLIC": value}
        out = subprocess.run(
            [sys.executable, "-c", code], env=environ, capture_output=True, text=True, check=True
        )
        runs[value] = out.stdout.split()
    assert runs["1"][:2] == ["True", "False"] and runs["0"][:2] == ["False", "True"]
    assert runs["1"][2] == runs["0"][2]


def test_one_array_in_group_order_moves_the_bodies_as_the_per_group_dict():
    """World.step takes every body's velocity as one (n, 2) array in group order (what the
    herding kernel writes) with the dict's trajectory, also once a removal scattered the
    groups over Chipmunk's records; a wrong shape is refused with the expected one."""
    rng = np.random.default_rng(8)
    herders, sheep = rng.uniform(-1, 1, (2, 2)), rng.uniform(-2, 2, (5, 2))
    by_group, as_array = _world(herders, sheep), _world(herders, sheep)
    for step in range(60):
        if step == 30:
            by_group.remove("sheep", [1])
            as_array.remove("sheep", [1])
        n = as_array.count("sheep")
        velocities = {"herder": rng.uniform(-1.5, 1.5, (2, 2)), "sheep": rng.uniform(-1, 1, (n, 2))}
        by_group.step(velocities)
        as_array.step(np.concatenate([velocities["herder"], velocities["sheep"]]))
        assert np.array_equal(by_group.sheep_positions, as_array.sheep_positions)
        assert np.array_equal(by_group.herder_velocities, as_array.herder_velocities)
    with pytest.raises(ValueError, match=r"expected float64 of shape \(6, 2\): one row per body"):
        as_array.step(np.zeros((5, 2)))
