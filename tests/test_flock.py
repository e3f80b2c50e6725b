"""The potential field of eq. 1-4: signs, rest spacing, finiteness, and the compiled kernel."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from herd_marl.config import FlockParams
from herd_marl.flock import (
    LANES,
    PotentialField,
    SheepBehaviour,
    field_lanes,
    potential_field,
    potential_field_single,
)

PARAMS = FlockParams()
R = 3.5


def _rest_spacing(p: FlockParams) -> float:
    """The root of the bracket of eq. 2 by bisection: K1/(d+shift)^2 = K2/d^2."""
    lo, hi = 0.05, 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if p.k1 / (mid + p.shift) ** 2 - p.k2 / mid**2 < 0:
            lo = mid
        else:
            hi = mid
    return mid


def test_two_sheep_settle_at_the_rest_spacing():
    spacing = _rest_spacing(PARAMS)
    assert 0.41 < spacing < 0.43
    for start in (0.2, 1.0):
        pos = np.array([[-start / 2, 0.0], [start / 2, 0.0]])
        for _ in range(4000):
            pos = pos + 0.01 * potential_field(pos, np.zeros((0, 2)), PARAMS, 1e6)
        assert abs(np.linalg.norm(pos[1] - pos[0]) - spacing) < 1e-3


def test_sheep_flee_a_herder():
    sheep = np.array([[0.0, 0.0]])
    herder = np.array([[0.5, 0.0]])
    v = potential_field(sheep, herder, PARAMS, R)
    assert v[0, 0] < 0 and abs(v[0, 1]) < 1e-12
    assert np.isclose(np.linalg.norm(v[0]), PARAMS.sheep_max_speed)  # capped: K3/0.25 > v_m


def test_herders_sum_and_cancel():
    sheep = np.array([[0.0, 0.0]])
    v = potential_field(sheep, np.array([[1.5, 0.0], [-1.5, 0.0]]), PARAMS, R)
    assert np.allclose(v, 0.0, atol=1e-12)


def test_wall_pushes_inward():
    sheep = np.array([[3.3, 0.0], [0.0, -3.45]])
    v = potential_field(sheep, np.zeros((0, 2)), PARAMS, R)
    assert v[0, 0] < 0 and v[1, 1] > 0
    # at the centre every wall point is equally far: no wall term
    assert np.allclose(potential_field(np.zeros((1, 2)), np.zeros((0, 2)), PARAMS, R), 0.0)
    # outside the wall still pushes inward, finite
    outside = potential_field(np.array([[4.0, 0.0]]), np.zeros((0, 2)), PARAMS, R)
    assert np.isfinite(outside).all() and outside[0, 0] < 0


def test_speed_is_capped():
    rng = np.random.default_rng(0)
    v = potential_field(rng.normal(size=(20, 2)), rng.normal(size=(3, 2)), PARAMS, R)
    assert np.all(np.linalg.norm(v, axis=1) <= PARAMS.sheep_max_speed + 1e-12)


def test_coincident_points_give_no_nan():
    sheep = np.array([[0.5, 0.5], [0.5, 0.5], [1.0, 0.0]])
    herders = np.array([[0.5, 0.5], [1.0, 0.0]])
    for fn in (potential_field, potential_field_single):
        v = fn(sheep, herders, PARAMS, R)
        assert np.isfinite(v).all()
        assert np.all(np.linalg.norm(v, axis=1) <= PARAMS.sheep_max_speed + 1e-12)


def test_batched_equals_per_world():
    rng = np.random.default_rng(1)
    sheep = rng.uniform(-2, 2, size=(4, 7, 2))
    herders = rng.uniform(-2, 2, size=(4, 2, 2))
    batched = potential_field(sheep, herders, PARAMS, R)
    assert batched.shape == (4, 7, 2)
    for b in range(4):
        assert np.allclose(batched[b], potential_field(sheep[b], herders[b], PARAMS, R))


coordinates = arrays(
    np.float64, st.tuples(st.integers(1, 12), st.just(2)), elements=st.floats(-3.4, 3.4)
)


@settings(max_examples=200, deadline=None)
@given(sheep=coordinates, herders=arrays(np.float64, (2, 2), elements=st.floats(-3.4, 3.4)))
def test_compiled_kernel_matches_numpy_reference(sheep, herders):
    reference = potential_field(sheep, herders, PARAMS, R)
    compiled = potential_field_single(sheep, herders, PARAMS, R)
    assert np.isfinite(compiled).all()
    assert np.allclose(compiled, reference, rtol=1e-9, atol=1e-9)


def test_potential_field_is_a_sheep_behaviour():
    behaviour = PotentialField(PARAMS, R)
    assert isinstance(behaviour, SheepBehaviour)
    sheep = np.array([[0.0, 0.0], [0.3, 0.0]])
    out = behaviour(sheep, np.zeros_like(sheep), np.array([[1.0, 1.0]]), np.random.default_rng(0))
    assert np.allclose(out, potential_field(sheep, np.array([[1.0, 1.0]]), PARAMS, R))


@pytest.mark.parametrize("n", [1, 5, 30, 100])
def test_settled_formation_is_at_rest(n):
    from herd_marl.starts import settled_formation

    offsets = settled_formation(n, PARAMS)
    assert offsets.shape == (n, 2)
    assert np.allclose(offsets.mean(axis=0), 0.0, atol=1e-12)
    speed = np.linalg.norm(potential_field(offsets, np.zeros((0, 2)), PARAMS, 1e9), axis=1)
    assert speed.max() < 0.02


def _lane_field(sheep: np.ndarray, herders: np.ndarray) -> np.ndarray:
    """:func:`field_lanes` over worlds given as (W, n, 2) sheep and (W, m, 2) herders."""
    m = herders.shape[1]
    bodies = np.ascontiguousarray(np.concatenate([herders, sheep], axis=1).transpose(2, 1, 0))
    out = np.full_like(bodies, 7.0)
    terms = np.zeros_like(bodies)
    field_lanes(bodies, m, *PotentialField(PARAMS, R).kernel_args, out, terms)
    assert np.all(out[:, :m] == 7.0)  # the herder rows are left alone
    return out[:, m:].transpose(2, 1, 0)


@pytest.mark.parametrize(
    ("worlds", "n", "m"), [(LANES, 10, 1), (LANES, 30, 3), (3, 5, 2), (1, 2, 0)]
)
def test_lane_field_matches_the_reference_in_every_world(worlds, n, m):
    rng = np.random.default_rng(worlds * 100 + n + m)
    sheep = rng.uniform(-2.4, 2.4, size=(worlds, n, 2))
    herders = rng.uniform(-2.4, 2.4, size=(worlds, m, 2))
    lanes = _lane_field(sheep, herders)
    for w in range(worlds):
        reference = potential_field(sheep[w], herders[w], PARAMS, R)
        # a rearranged sum, not the same bits: agreement to rounding
        assert np.allclose(lanes[w], reference, rtol=1e-12, atol=1e-12)
        assert np.allclose(
            lanes[w],
            potential_field_single(sheep[w], herders[w], PARAMS, R),
            rtol=1e-12,
            atol=1e-12,
        )


def test_lane_field_worlds_are_independent_bit_for_bit():
    rng = np.random.default_rng(5)
    sheep = rng.uniform(-3, 3, size=(LANES, 12, 2))
    herders = rng.uniform(-3, 3, size=(LANES, 2, 2))
    together = _lane_field(sheep, herders)
    for w in range(LANES):
        alone = _lane_field(sheep[w : w + 1], herders[w : w + 1])[0]
        assert np.array_equal(together[w], alone)


@settings(max_examples=200, deadline=None)
@given(sheep=coordinates, herders=arrays(np.float64, (2, 2), elements=st.floats(-3.4, 3.4)))
def test_lane_field_is_finite_and_capped_on_any_flock(sheep, herders):
    v = _lane_field(sheep[None], herders[None])[0]
    assert np.isfinite(v).all()
    assert np.all(np.linalg.norm(v, axis=1) <= PARAMS.sheep_max_speed * (1 + 1e-12))


def test_lane_field_of_coincident_points_is_finite():
    sheep = np.array([[[0.5, 0.5], [0.5, 0.5], [0.5, 0.5 + 1e-9], [1.0, 0.0], [0.0, 0.0]]])
    herders = np.array([[[0.5, 0.5], [1.0, 0.0]]])
    v = _lane_field(sheep, herders)
    assert np.isfinite(v).all()
