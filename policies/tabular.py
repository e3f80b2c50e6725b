"""The fixed grid discretiser of the paper's CA and AA learners.

The paper (Section III-B) discretises the continuous state ``{d1, d2, theta}`` into
``n1 x n2 x n3 = 16 x 16 x 32 = 8192`` cells. The ranges are decided defaults (docs/design.md,
"Decided defaults"): d1 and d2 on
``[0, 6.4)`` metres (6.4 m covers the farthest arena point from the goal) and theta on
``[-pi, pi)`` radians (signed, so that left and right mean something).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

from policies.representation import QTable

DEFAULT_BINS: tuple[int, int, int] = (16, 16, 32)
DEFAULT_LOW: tuple[float, float, float] = (0.0, 0.0, -math.pi)
DEFAULT_HIGH: tuple[float, float, float] = (6.4, 6.4, math.pi)


def _sequence(name: str, value: Any, kind: type, expected: str) -> tuple[Any, ...]:
    """``value`` as a tuple of ``kind`` instances (numbers.Integral or numbers.Real, so numpy
    scalars count); anything else raises ``ValueError`` naming the argument ``name``."""
    try:
        items = tuple(value)
    except TypeError:
        items = None
    if not items or any(isinstance(v, bool) or not isinstance(v, kind) for v in items):
        raise ValueError(f"{name}={value!r} is not valid; expected {expected}")
    return items


def _check_box(
    low: Sequence[float], high: Sequence[float], n_dims: int
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Validate a feature box; returns (low, high) as float tuples."""
    low_t = tuple(float(v) for v in _sequence("low", low, numbers.Real, "a sequence of numbers"))
    high_t = tuple(float(v) for v in _sequence("high", high, numbers.Real, "a sequence of numbers"))
    if len(low_t) != n_dims:
        raise ValueError(
            f"low={low!r} has length {len(low_t)}; expected {n_dims} values, one per entry of bins"
        )
    if len(high_t) != n_dims:
        raise ValueError(
            f"high={high!r} has length {len(high_t)}; expected {n_dims} values, one per entry of "
            "bins"
        )
    for i, (lo, hi) in enumerate(zip(low_t, high_t, strict=True)):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"low[{i}]={lo!r}, high[{i}]={hi!r} are not valid; expected finite low < high"
            )
    return low_t, high_t


def _index3(axes: tuple[tuple[float, float, int, int], ...]) -> Any:
    """An unrolled :meth:`GridRepresentation.index` for three features."""
    (lo0, k0, m0, s0), (lo1, k1, m1, s1), (lo2, k2, m2, _) = axes

    def index(features: Sequence[float]) -> int:
        """The cell id of a feature point ``(d1, d2, theta)`` (clamped at the box edges)."""
        x, y, z = features
        i = int((x - lo0) * k0)
        i = 0 if i < 0 else (m0 if i > m0 else i)
        j = int((y - lo1) * k1)
        j = 0 if j < 0 else (m1 if j > m1 else j)
        k = int((z - lo2) * k2)
        k = 0 if k < 0 else (m2 if k > m2 else k)
        return i * s0 + j * s1 + k

    return index


class GridRepresentation:
    """A regular grid over a box of feature space; one state per cell.

    Cell ``(i_0, i_1, ..., i_{k-1})`` has state id ``i_0 * (n_1 * ... ) + ... + i_{k-1}``
    (row-major, like ``numpy.ravel_multi_index``). Bin ``i`` of dimension ``j`` covers
    ``[low_j + i w_j, low_j + (i + 1) w_j)`` with ``w_j = (high_j - low_j) / n_j``. Values below
    ``low_j`` fall in bin 0 and values at or above ``high_j`` in bin ``n_j - 1`` (clamped), so every
    finite point has a state; NaN raises ``ValueError``.

    Args:
        bins: number of bins per feature (each >= 1). Default ``(16, 16, 32)`` for
            ``(d1, d2, theta)``.
        low: lower edge per feature. Default ``(0, 0, -pi)`` (metres, metres, radians).
        high: upper edge per feature. Default ``(6.4, 6.4, pi)``.

    Attributes:
        size: number of cells.
        n_states: number of cells too (all are in use).
        visited: distinct cells updated at least once (counted by :meth:`observe`, so greedy
            evaluation does not inflate it).
    """

    def __init__(
        self,
        bins: Sequence[int] = DEFAULT_BINS,
        low: Sequence[float] = DEFAULT_LOW,
        high: Sequence[float] = DEFAULT_HIGH,
    ) -> None:
        expected = "a sequence of integers >= 1, one per feature"
        bins_t = tuple(int(b) for b in _sequence("bins", bins, numbers.Integral, expected))
        if any(b < 1 for b in bins_t):
            raise ValueError(f"bins={bins!r} is not valid; expected {expected}")
        self.bins: tuple[int, ...] = bins_t
        self.low, self.high = _check_box(low, high, len(bins_t))
        strides = []
        stride = 1
        for n in reversed(bins_t):
            strides.append(stride)
            stride *= n
        self._size = stride
        self.strides: tuple[int, ...] = tuple(reversed(strides))
        # (low, bins per unit, last bin, stride) per feature: everything index() needs, so that
        # the hot path is plain float arithmetic on Python objects.
        self._axes = tuple(
            (lo, n / (hi - lo), n - 1, st)
            for lo, hi, n, st in zip(self.low, self.high, bins_t, self.strides, strict=True)
        )
        self._seen = [False] * self._size
        self._visited = 0
        if len(bins_t) == 3:
            # The learner calls index() twice per step; the unrolled closure halves its cost
            # (about 0.3 us instead of 0.7 us) and computes exactly the same cell.
            self.index = _index3(self._axes)  # type: ignore[method-assign]

    @property
    def size(self) -> int:
        """Number of state ids (cells)."""
        return self._size

    @property
    def n_states(self) -> int:
        """Number of states in use: every cell."""
        return self._size

    @property
    def visited(self) -> int:
        """Distinct cells updated at least once."""
        return self._visited

    @property
    def n_features(self) -> int:
        """Length of a feature point."""
        return len(self.bins)

    def index(self, features: Sequence[float]) -> int:
        """The cell id of a feature point (clamped at the edges of the box)."""
        s = 0
        for x, (lo, k, last, stride) in zip(features, self._axes, strict=True):
            i = int((x - lo) * k)
            if i < 0:
                i = 0
            elif i > last:
                i = last
            s += i * stride
        return s

    def cell(self, state: int) -> tuple[int, ...]:
        """The per-feature bin indices of a cell id (inverse of the row-major numbering)."""
        if not 0 <= state < self._size:
            raise ValueError(f"state={state!r} is not valid; expected 0 <= state < {self._size}")
        return tuple((state // st) % n for st, n in zip(self.strides, self.bins, strict=True))

    def bounds(self, state: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``(low, high)`` corners of a cell, in feature units."""
        idx = self.cell(state)
        lows = tuple(
            lo + i * (hi - lo) / n
            for i, lo, hi, n in zip(idx, self.low, self.high, self.bins, strict=True)
        )
        highs = tuple(
            lo + (i + 1) * (hi - lo) / n
            for i, lo, hi, n in zip(idx, self.low, self.high, self.bins, strict=True)
        )
        return lows, highs

    def observe(
        self,
        state: int,
        features: Sequence[float],
        action: int,
        delta_q: float,
        target: float,
        table: QTable,
    ) -> None:
        """Count ``state`` as visited; the grid never changes, so delta-Q is not kept."""
        if not self._seen[state]:
            self._seen[state] = True
            self._visited += 1

    def visited_states(self) -> list[int]:
        """Sorted ids of the cells updated at least once."""
        return [s for s, seen in enumerate(self._seen) if seen]

    def stats(self) -> dict[str, int]:
        """``{"states": cells, "visited": distinct cells updated}``."""
        return {"states": self._size, "visited": self._visited}

    def to_dict(self) -> dict[str, Any]:
        """Plain data: parameters and the visited cells (enough to rebuild it exactly)."""
        return {
            "type": "GridRepresentation",
            "bins": list(self.bins),
            "low": list(self.low),
            "high": list(self.high),
            "visited_states": self.visited_states(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GridRepresentation:
        """Rebuild a grid written by :meth:`to_dict`."""
        grid = cls(bins=data["bins"], low=data["low"], high=data["high"])
        for s in data.get("visited_states", []):
            if not 0 <= s < grid._size:
                raise ValueError(f"visited state {s!r} is outside the grid of {grid._size} cells")
            if not grid._seen[s]:
                grid._seen[s] = True
                grid._visited += 1
        return grid

    def __repr__(self) -> str:
        return f"GridRepresentation(bins={self.bins}, low={self.low}, high={self.high})"
