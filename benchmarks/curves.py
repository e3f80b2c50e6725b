"""Learning curves as a paper prints them: a moving mean drawn only where its window is full.

A moving mean over ``w`` trials at trial ``t < w`` averages only ``t`` trials, so its first
points are noisy (a success at trial 1 draws 1.0). The curves of Fig. 3
(:mod:`benchmarks.single_herder.figures`) and of ``docs/backends.png``
(:mod:`benchmarks.backends`) therefore start at trial ``w``, the first full window, and their
axis labels say how many trials each point averages.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["curve_window", "window_curve", "window_label"]


def window_curve(values: ArrayLike, window: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``(trials, means)``: for every trial ``t`` from ``window`` to ``len(values)`` (1-based),
    the mean of trials ``t - window + 1 .. t``; no point where fewer trials would be averaged.

    Raises:
        ValueError: ``window`` is not an integer in ``[1, len(values)]``, or ``values`` is not
            one-dimensional.
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be one-dimensional, got shape {x.shape}")
    if isinstance(window, bool) or not isinstance(window, int | np.integer):
        raise ValueError(f"window={window!r} is not valid; expected an integer")
    if not 1 <= window <= x.size:
        raise ValueError(f"window={window} is not valid; expected 1 <= window <= {x.size}")
    sums = np.cumsum(np.insert(x, 0, 0.0))
    means = (sums[window:] - sums[:-window]) / window
    return np.arange(window, x.size + 1, dtype=np.int64), means


def curve_window(trials: int, preferred: int = 500, fraction: int = 4) -> int:
    """The moving window of a learning curve over ``trials`` trials: ``preferred`` trials (the
    paper's 500), or a ``fraction``-th of the run when that is shorter, so that a short run
    still draws a curve (a 300-trial run: 75-trial windows from trial 75 on).

    Raises:
        ValueError: ``trials``, ``preferred`` or ``fraction`` is below 1.
    """
    for name, value in (("trials", trials), ("preferred", preferred), ("fraction", fraction)):
        if value < 1:
            raise ValueError(f"{name}={value} is not valid; expected an integer >= 1")
    return max(1, min(preferred, trials // fraction))


def window_label(window: int) -> str:
    """The caption of a curve's points: how many trials each averages, and where it starts."""
    return f"each point: the last {window:,} trials (curves start at trial {window:,})"
