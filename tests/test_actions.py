"""Action decoding: the compiled kernels against plain-Python references, and CPython's hypot."""

import math

import numba
import numpy as np
import pytest

from herd_marl._pymath import hypot
from herd_marl.actions import ABSTRACT_COMMANDS, make_action_type
from herd_marl.config import ActionParams

PARAMS = ActionParams()
SPEED = 1.5


@numba.njit
def _hypot_all(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = hypot(x[i], y[i])
    return out


def test_compiled_hypot_is_cpythons_bit_for_bit():
    rng = np.random.default_rng(0)
    n = 200_000
    cases = [
        (rng.uniform(-10, 10, n), rng.uniform(-10, 10, n)),
        # every scale from 1e-300 to 1e300, and very unequal pairs
        (rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n), rng.normal(size=n)),
        # nearly equal magnitudes, where rounding is hardest
        (a := rng.uniform(-1, 1, n), a * (1 + rng.normal(size=n) * 1e-9)),
        (rng.uniform(-1, 1, n) * 1e305, rng.uniform(-1, 1, n) * 1e308),
    ]
    for x, y in cases:
        expected = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
        assert np.array_equal(_hypot_all(x, y), expected)
    for a, b in [(0.0, 0.0), (-0.0, 3.0), (3.0, -4.0), (math.inf, math.nan), (1e-310, 0.0)]:
        assert hypot(a, b) == math.hypot(a, b)
    assert math.isnan(hypot(math.nan, 1.0))


def _python_bearing(x, y, rx, ry):
    dx, dy = rx - x, ry - y
    dist = math.hypot(dx, dy)
    return (dx / dist, dy / dist, dist) if dist > 0.0 else (0.0, 0.0, 0.0)


def _python_abstract(a, x, y, rx, ry, p: ActionParams, speed: float):
    """The module docstring's table, written out in plain Python."""
    ux, uy, dist = _python_bearing(x, y, rx, ry)
    ca, sa = math.cos(p.approach_angle), math.sin(p.approach_angle)
    if a == 5:
        return 0.0, 0.0
    if a == 0:
        hx, hy = ux, uy
    elif a == 1:
        hx, hy = ca * ux - sa * uy, sa * ux + ca * uy
    elif a == 2:
        hx, hy = ca * ux + sa * uy, -sa * ux + ca * uy
    else:
        pull = p.around_gain * (dist - p.around_radius) / p.around_radius
        side = 1.0 if a == 3 else -1.0
        hx, hy = -side * uy + pull * ux, side * ux + pull * uy
    norm = math.hypot(hx, hy)
    scale = speed / norm if norm > 0.0 else 0.0
    return hx * scale, hy * scale


def _python_concrete(a, x, y, rx, ry, p: ActionParams, speed: float):
    k = p.concrete_headings
    if a == k:
        c = s = 0.0
    else:
        angle = 2.0 * math.pi * a / k
        c, s = float(np.cos(angle)), float(np.sin(angle))
    ux, uy, _ = _python_bearing(x, y, rx, ry)
    return (c * ux - s * uy) * speed, (s * ux + c * uy) * speed


@pytest.mark.parametrize(
    ("name", "reference", "n"),
    [
        ("abstract", _python_abstract, len(ABSTRACT_COMMANDS)),
        ("concrete", _python_concrete, PARAMS.concrete_headings + 1),
    ],
)
def test_compiled_decoding_equals_the_python_reference(name, reference, n):
    action_type = make_action_type(name, SPEED, PARAMS)
    rng = np.random.default_rng(1)
    for k in (1, 3):
        for _ in range(300):
            actions = rng.integers(0, n, k).tolist()
            positions = rng.uniform(-3, 3, (k, 2))
            ref = rng.uniform(-3, 3, (k, 2))
            if rng.random() < 0.1:  # an agent exactly on its reference point
                ref[0] = positions[0]
            got = action_type.velocities(actions, positions, ref)
            expected = [
                reference(a, *positions[i], *ref[i], PARAMS, SPEED) for i, a in enumerate(actions)
            ]
            assert got.shape == (k, 2)
            assert np.array_equal(got, np.array(expected)), (actions, positions, ref)


@pytest.mark.parametrize("name", ["abstract", "concrete"])
def test_decoding_needs_one_position_and_reference_per_action(name):
    action_type = make_action_type(name, SPEED, PARAMS)
    with pytest.raises(ValueError, match=r"2 actions need positions and reference points"):
        action_type.velocities([0, 1], np.zeros((1, 2)), np.zeros((2, 2)))
    assert action_type.velocities([], np.zeros((0, 2)), np.zeros((0, 2))).shape == (0, 2)


def test_compiled_continuous_decoding_equals_the_python_reference():
    """A velocity as a fraction of top speed, its norm capped at top speed (class docstring)."""
    action_type = make_action_type("continuous", SPEED, PARAMS)
    rng = np.random.default_rng(2)
    for k in (1, 3):
        for _ in range(300):
            moves = [action_type.validate("a", rng.uniform(-1.5, 1.5, 2)) for _ in range(k)]
            expected = []
            for x, y in moves:
                d = max(math.sqrt(x * x + y * y), 1.0)
                expected.append((x / d * SPEED, y / d * SPEED))
            got = action_type.velocities(moves, np.zeros((k, 2)), np.zeros((k, 2)))
            assert np.array_equal(got, np.array(expected))
    assert action_type.velocities([], np.zeros((0, 2)), np.zeros((0, 2))).shape == (0, 2)
