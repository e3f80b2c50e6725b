"""The settled flock formation (herd_marl/starts.py): small flocks bit-identical to the field
integration the golden rollouts were made with, large flocks at rest, centred, deterministic."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from herd_marl.config import FlockParams
from herd_marl.flock import potential_field
from herd_marl.starts import _SETTLED_SPEED, EULER_MAX_SHEEP, forget_formations, settled_formation

PARAMS = FlockParams()

OLD_SHA256 = {
    1: "374708fff7719dd5979ec875d56cd2286f6d3cf7ec317a3b25632aab28ec37bb",
    5: "90ed5e83720845f7f2f9ed5ee46feb2893da1f2cc10209f2848a89aeb84821c9",
    30: "8d18f3ac044d33808d7e86009d37839fb6524e63bd22fef67807357bcb064803",
    100: "9c60b2dc231f8ace55da35eceeb441aea953758009e092bde78ae07333bb46c6",
}
"""SHA-256 of the formation's bytes as computed before L-BFGS existed (commit 89ca789)."""

MIN_SPACING = {EULER_MAX_SHEEP + 1: 0.13, 300: 0.08}
"""Floors on the closest pair (m): at rest it was 0.146 m at 101 sheep and 0.090-0.097 m at
300 (the flock's summed attraction squeezes neighbours closer as it grows); a floor 10% below
catches a collapse (sheep piling up), not the rounding of a different CPU."""


def _digest(offsets: np.ndarray) -> str:
    return hashlib.sha256(offsets.tobytes()).hexdigest()


@pytest.mark.golden
@pytest.mark.parametrize("n", sorted(OLD_SHA256))
def test_small_flocks_keep_the_integrated_formation_bit_for_bit(n):
    assert n <= EULER_MAX_SHEEP
    assert _digest(settled_formation(n, PARAMS)) == OLD_SHA256[n]


@pytest.mark.parametrize("n", sorted(MIN_SPACING))
def test_large_flocks_are_at_rest_centred_and_apart(n):
    offsets = settled_formation(n, PARAMS)
    assert offsets.shape == (n, 2)
    assert np.allclose(offsets.mean(axis=0), 0.0, atol=1e-12)
    # at rest under the numpy reference of eq. 1-2 (no herder; a huge arena: no wall)
    speed = np.linalg.norm(potential_field(offsets, np.zeros((0, 2)), PARAMS, 1e9), axis=1)
    assert speed.max() < _SETTLED_SPEED
    gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1)
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() > MIN_SPACING[n]


def test_large_formation_is_the_same_bits_every_call_and_in_another_process():
    n = EULER_MAX_SHEEP + 1
    first = _digest(settled_formation(n, PARAMS))
    forget_formations()
    assert _digest(settled_formation(n, PARAMS)) == first
    code = (
        "import hashlib; from herd_marl.config import FlockParams; "
        "from herd_marl.starts import settled_formation; "
        f"print(hashlib.sha256(settled_formation({n}, FlockParams()).tobytes()).hexdigest())"
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert other.stdout.strip() == first
