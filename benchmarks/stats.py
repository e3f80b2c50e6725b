"""The statistics of every study, in one place: binomial, normal and Student-t intervals, and
the interquartile mean with its stratified bootstrap interval (rliable).

* :func:`wilson`: the 95% Wilson score interval of a success rate (``[0, 1]`` with no trials,
  the interval's limit as n goes to 0: nothing is known).
* :func:`mean_ci`: the 95% normal interval of a mean (NaN below two values); used over many
  episodes.
* :func:`student_ci`: the 95% Student-t interval of a mean over a few seeds (scipy's exact
  quantile, which the ``paper`` extra brings); :func:`t975` is the tabled quantile of the
  fidelity comparisons, which run without scipy.
* :func:`iqm_ci`: aggregates across seeds from rliable, Agarwal et al. (2021), *Deep
  Reinforcement Learning at the Edge of the Statistical Precipice*: with a handful of seeds the
  IQM (mean of the middle 50% of runs) is more robust than the mean and less wasteful than the
  median, and a bootstrap interval over runs says how far it may move. The single-herder
  benchmark is one task, so the stratified bootstrap resamples seeds. rliable is an optional
  dependency (``pip install -e ".[paper]"``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "BOOTSTRAP_REPS",
    "Z95",
    "iqm_ci",
    "mean_ci",
    "require_rliable",
    "student_ci",
    "t975",
    "wilson",
]

BOOTSTRAP_REPS = 2000
"""Bootstrap resamples per interval."""

Z95 = 1.959963984540054
"""The standard normal's 97.5% quantile."""

_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306}
"""Student's t 97.5% quantiles (3 decimals) by degrees of freedom, as tables print them."""


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The 95% Wilson score interval of ``successes`` in ``n`` trials; ``(0, 1)`` for n = 0."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(values: np.ndarray) -> tuple[float, float]:
    """The 95% normal interval of the mean of ``values`` (NaN with fewer than 2)."""
    if values.size < 2:
        return (math.nan, math.nan)
    half = Z95 * float(np.std(values, ddof=1)) / math.sqrt(values.size)
    mean = float(values.mean())
    return (mean - half, mean + half)


def t975(dof: int) -> float:
    """Student's t 97.5% quantile at ``dof`` degrees of freedom, from the table (1 to 8)."""
    if dof not in _T975:
        raise ValueError(f"dof={dof!r}: the table holds 1 to {max(_T975)} degrees of freedom")
    return _T975[dof]


def student_ci(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and 95% Student-t interval of the mean of ``values`` (NaN interval below 2),
    clipped to [0, 1]: the values are success rates."""
    from scipy import stats

    x = np.asarray(values, dtype=np.float64)
    mean = float(x.mean())
    if x.size < 2:
        return (mean, math.nan, math.nan)
    half = float(stats.t.ppf(0.975, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return (mean, max(0.0, mean - half), min(1.0, mean + half))


def require_rliable() -> None:
    """Fail early, with the install line, when rliable is missing."""
    try:
        import rliable.library  # noqa: F401
    except ImportError as error:
        raise ImportError(
            "the benchmark's summaries need rliable: pip install -e '.[paper]'"
        ) from error


def iqm_ci(values: Sequence[float | None], seed: int = 0) -> dict[str, Any] | None:
    """IQM of ``values`` (one per seed; None skipped) with its 95% stratified bootstrap CI.

    Returns ``{"iqm": x, "ci95": [low, high], "runs": n}``, or None without values. The
    interval is reproducible: rliable 1.2 draws its resamples from numpy's *global* random
    state (its ``StratifiedBootstrap.update_indices`` calls ``np.random.choice`` and ignores
    ``random_state``), so that state is seeded with ``seed`` for the call and restored after it,
    leaving every other user of the global state undisturbed.
    """
    clean = [float(v) for v in values if v is not None]
    if not clean:
        return None
    from rliable import library as rly
    from rliable import metrics

    scores = {"runs": np.asarray(clean, dtype=np.float64).reshape(-1, 1)}
    saved = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002 - rliable's resampling reads only the global state
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch's notice about RandomState
            point, interval = rly.get_interval_estimates(
                scores,
                lambda s: np.array([metrics.aggregate_iqm(s)]),
                reps=BOOTSTRAP_REPS,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    return {
        "iqm": float(point["runs"][0]),
        "ci95": [float(interval["runs"][0, 0]), float(interval["runs"][1, 0])],
        "runs": len(clean),
    }
