"""Aggregates across seeds from rliable: interquartile mean and stratified bootstrap 95% CIs.

Agarwal et al. (2021), *Deep Reinforcement Learning at the Edge of the Statistical Precipice*:
with a handful of seeds, the IQM (mean of the middle 50% of runs) is more robust than the mean
and less wasteful than the median, and a bootstrap CI over runs says how far it may move. Our
single-herder benchmark is one task, so the stratified bootstrap resamples seeds.

rliable is an optional dependency (``pip install -e ".[paper]"``).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["BOOTSTRAP_REPS", "iqm_ci", "require_rliable"]

BOOTSTRAP_REPS = 2000
"""Bootstrap resamples per interval."""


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
