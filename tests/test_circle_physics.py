"""The vector env's compiled circle physics: contacts, the wall, and worlds stepped side by side
(in SIMD lanes) exactly as if each were stepped alone."""

import numpy as np
import pytest

from herd_marl.circle_physics import (
    ContactModel,
    advance_lanes,
    bias_coefficient,
    contact_capacity,
)

ARENA = 3.5
DT = 0.025


def _model(n: int, substeps: int = 2) -> ContactModel:
    return ContactModel(np.full(n, 0.1), np.ones(n), ARENA, DT, substeps)


def _advance(pos, vel, bias, desired, model, split=0):
    """advance_lanes over worlds given as (W, n, 2) arrays; returns them and the escapes
    (and, with ``split`` > 0, the contact record (W, n) as a fifth item)."""
    lanes = [np.ascontiguousarray(np.transpose(a, (2, 1, 0))) for a in (pos, vel, bias, desired)]
    worlds = pos.shape[0]
    escapes = np.zeros(worlds, dtype=np.int64)
    advance_lanes(
        *lanes,
        model.radius,
        model.inv_mass,
        model.constants,
        worlds,
        np.zeros(worlds, dtype=np.int64),
        np.zeros((model.capacity, 2), dtype=np.int64),
        np.zeros((model.capacity, 6)),
        escapes,
        split,
        hits := np.zeros((pos.shape[1], worlds), dtype=np.int64),
    )
    back = [np.transpose(a, (2, 1, 0)) for a in lanes[:3]]
    return (*back, escapes) if split == 0 else (*back, escapes, hits.T)


def test_bodies_without_contact_move_at_their_commanded_velocity():
    model = _model(3)
    pos = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    desired = np.array([[[0.2, 0.0], [0.0, -0.3], [-0.1, 0.1]]])
    new_pos, vel, bias, escapes = _advance(pos, desired, np.zeros_like(pos), desired, model)
    assert np.allclose(new_pos, pos + desired * 2 * DT, rtol=0, atol=1e-15)
    assert np.array_equal(vel, desired)
    assert not bias.any() and escapes[0] == 0


def test_a_head_on_contact_removes_the_approach_and_pushes_the_overlap_apart():
    model = _model(2, substeps=1)
    pos = np.array([[[-0.095, 0.0], [0.095, 0.0]]])  # 1 cm overlap, past the 2 mm slop
    desired = np.array([[[0.5, 0.0], [-0.5, 0.0]]])  # straight at each other
    new_pos, vel, bias, _ = _advance(pos, desired, np.zeros_like(pos), desired, model)
    # inelastic, frictionless, equal masses: both stop along the normal
    assert np.allclose(vel, 0.0, atol=1e-12)
    # the bias velocity separates them along the normal only
    assert bias[0, 0, 0] < 0 < bias[0, 1, 0]
    assert np.allclose(bias[0, :, 1], 0.0)
    # the substep first moves both 0.5 * DT closer: overlap 0.2 - (0.19 - DT); the bias
    # velocity corrects its part beyond the slop, split between the equal masses
    overlap = 0.2 - (0.19 - 2 * 0.5 * DT)
    expected = bias_coefficient(DT) / DT * (overlap - 0.002) / 2
    assert bias[0, 1, 0] == pytest.approx(expected, rel=1e-9)
    assert np.allclose(new_pos[0, :, 0], [-0.095 + 0.5 * DT, 0.095 - 0.5 * DT])


def test_more_sweeps_push_a_pile_further_until_a_sweep_changes_nothing():
    """A row of 12 touching bodies, the first driven into the others at 1 m/s: solved to
    convergence the row moves as one rigid body (momentum 1 shared by 12 equal masses), but 10
    sweeps from zero impulses leave it compliant (the pusher keeps twice that speed, the far
    end half of it); past convergence more sweeps change no bit (the solve stops at a sweep
    that changes no impulse)."""
    n = 12
    pos = np.array([[[0.19 * k - 1.0, 0.0] for k in range(n)]])  # each pair 1 cm into the next
    desired = np.zeros_like(pos)
    desired[0, 0, 0] = 1.0  # the first body pushes the chain

    def after(iterations):
        model = ContactModel(np.full(n, 0.1), np.ones(n), ARENA, DT, 1, iterations)
        return _advance(pos, desired, np.zeros_like(pos), desired, model)[1]

    ten, many, more = after(10), after(2000), after(4000)
    assert np.allclose(many[0, :, 0], 1.0 / n, atol=1e-6) and np.allclose(many[0, :, 1], 0.0)
    assert np.array_equal(many, more)
    assert ten[0, 0, 0] > 2.0 / n and ten[0, -1, 0] < 0.5 / n


def test_the_wall_stops_an_outward_body_and_projects_an_escape_back():
    model = _model(2)
    pos = np.array([[[ARENA - 0.1, 0.0], [ARENA + 0.5, 0.0]]])  # touching; beyond the wall
    desired = np.array([[[0.5, 0.0], [0.0, 0.0]]])
    new_pos, vel, _, escapes = _advance(pos, desired, np.zeros_like(pos), desired, model)
    assert vel[0, 0, 0] <= 1e-12  # no velocity through the wall
    assert escapes[0] == 1
    assert np.linalg.norm(new_pos[0, 1]) == pytest.approx(ARENA - 0.1)
    assert np.linalg.norm(new_pos[0, 0]) <= ARENA + 1e-9


def test_worlds_stepped_side_by_side_equal_each_world_stepped_alone():
    rng = np.random.default_rng(3)
    worlds, n = 8, 12
    model = _model(n)
    # a crowded flock: many worlds have contacts, some against the wall
    pos = rng.uniform(-1.0, 1.0, size=(worlds, n, 2)) * np.array([1.0, 1.0])
    pos[::3] *= 3.4
    desired = rng.uniform(-0.5, 0.5, size=(worlds, n, 2))
    bias = rng.uniform(-0.01, 0.01, size=(worlds, n, 2))
    together = _advance(pos, desired, bias, desired, model)
    for w in range(worlds):
        alone = _advance(
            pos[w : w + 1], desired[w : w + 1], bias[w : w + 1], desired[w : w + 1], model
        )
        for a, b in zip(together, alone, strict=True):
            assert np.array_equal(a[w], b[0])


def test_contact_capacity_leaves_room_for_every_touching_pair():
    assert contact_capacity(11) >= 4 * 11 + 11


def test_contacts_across_the_split_are_recorded_and_parked_bodies_meet_nothing():
    """Body 0 (below the split) drives into body 1: body 1 is recorded as touched, body 2
    (never touched) is not; a body parked beyond PARKED meets no wall, is not projected back
    and touches no one, while a body past the wall is projected back and counted."""
    from herd_marl.circle_physics import PARKED

    model = _model(4)
    pos = np.array(
        [
            [
                [0.0, 0.0],
                [model.radius[0] + model.radius[1] - 0.01, 0.0],
                [0.0, 2.0],
                [PARKED + 5.0, 0.0],
            ]
        ]
    )
    desired = np.zeros_like(pos)
    desired[0, 0] = (0.5, 0.0)
    new_pos, _, _, escapes, hits = _advance(pos, desired, np.zeros_like(pos), desired, model, 1)
    assert hits[0].tolist() == [0, 1, 0, 0]
    assert escapes[0] == 0
    np.testing.assert_array_equal(new_pos[0, 3], pos[0, 3])  # parked: at rest, where it was
    pos[0, 2] = (0.0, model.arena_radius + 0.05)  # beyond the wall: projected back, counted
    _, _, _, escapes, hits = _advance(pos, desired, np.zeros_like(pos), desired, model, 1)
    assert escapes[0] == 1


def test_solver_iterations_reach_both_physics_and_are_checked():
    from herd_marl.envs import herding_v0

    env = herding_v0.parallel_env(solver_iterations=37)
    env.reset(seed=0)
    assert env.unwrapped.world.space.iterations == 37
    for iterations, kwargs in ((37, {"solver_iterations": 37}), (10, {})):  # 10: Chipmunk's
        physics = herding_v0.vector_env(2, **kwargs)._batch.physics
        assert physics.model.constants.iterations == iterations
    with pytest.raises(ValueError, match="solver_iterations"):
        herding_v0.parallel_env(solver_iterations=0)
