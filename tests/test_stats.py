"""The benchmark's rliable aggregates: reproducible, and harmless to numpy's global state.

rliable resamples through numpy's legacy global random state, so these tests use it too.
"""

# ruff: noqa: NPY002

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rliable", reason="the summaries need rliable: pip install -e '.[paper]'")

from benchmarks.stats import iqm_ci

VALUES = [0.9, 0.95, 1.0, 0.5, 0.97]


def test_the_interval_is_the_same_on_every_call() -> None:
    first = iqm_ci(VALUES)
    np.random.random(7)  # whatever else used the global state in between
    assert iqm_ci(VALUES) == first
    assert first is not None and first["iqm"] == pytest.approx(np.mean([0.9, 0.95, 0.97]))
    low, high = first["ci95"]
    assert 0.5 <= low <= first["iqm"] <= high <= 1.0
    assert iqm_ci([None, None]) is None


def test_the_global_state_is_restored() -> None:
    np.random.seed(123)
    expected = np.random.random(3)
    np.random.seed(123)
    iqm_ci(VALUES)
    np.testing.assert_array_equal(np.random.random(3), expected)
