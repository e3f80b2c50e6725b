"""The intervals every study reports (benchmarks.stats): Wilson, normal and Student-t."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks.stats import Z95, mean_ci, t975, wilson


def test_wilson_intervals_are_one_rule_for_every_study():
    """One Wilson interval: known values, [0, 1] without trials (the limit as n -> 0, where the
    two earlier copies disagreed: NaN and [0, 1]), and no study defining its own."""
    low, high = wilson(450, 500)
    assert (round(low, 4), round(high, 4)) == (0.8706, 0.9233)  # by hand: 0.8970 -+ 0.0264
    assert wilson(0, 0) == (0.0, 1.0)
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0
    tiny = wilson(1, 2)
    assert 0.0 < tiny[0] < 0.5 < tiny[1] < 1.0
    root = Path(__file__).resolve().parents[1] / "benchmarks"
    defining = sorted(
        str(path.relative_to(root))
        for path in root.rglob("*.py")
        if re.search(r"^def (wilson|mean_ci|student_ci|iqm_ci)\w*\(", path.read_text(), re.M)
    )
    assert defining == ["stats.py"]


def test_mean_and_t_intervals():
    values = np.array([1.0, 2.0, 3.0, 4.0])
    low, high = mean_ci(values)
    half = Z95 * np.std(values, ddof=1) / 2
    assert (low, high) == pytest.approx((2.5 - half, 2.5 + half))
    assert all(map(math.isnan, mean_ci(np.array([1.0]))))
    assert t975(4) == 2.776
    with pytest.raises(ValueError, match="the table holds 1 to 8 degrees of freedom"):
        t975(9)
