"""The split criteria of the decision tree: eq. 8 similarity and the significant policy gate.

Everything here is vectorised over *candidates*: a candidate is one threshold in one feature
dimension, and is given as a boolean row ``side[c]`` over the leaf's records (True: the record
lies below the threshold, "side 1"). A split check of a leaf evaluates tens to hundreds of
candidates at once, and runs once every ``N_s`` visits, so its cost per step stays well under a
microsecond.

Eq. 8 (histogram intersection) of two equal-size samples ``D1``, ``D2`` binned over the same
edges::

    M = sum_i min(n1_i, n2_i) / |D1|

``M = 1`` for identical histograms and ``M = 0`` for disjoint ones. The edges are
``bins`` equal bins over the pooled range ``[min(D1 u D2), max(D1 u D2)]``; when that range is
empty (all values equal) both samples fall in one bin and ``M = 1``.

The samples come from one numpy permutation per candidate; drawing D1 and D2 from it and
binning them is a compiled loop (:func:`_similarities`), which halves the cost of a check.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from policies._jit import njit


def histogram_intersection(d1: np.ndarray, d2: np.ndarray, bins: int) -> float:
    """Eq. 8 for two samples of equal size (reference implementation, one pair).

    Args:
        d1, d2: 1-D samples of the same length (>= 1).
        bins: number of equal bins over the pooled range of both samples.
    """
    d1 = np.asarray(d1, dtype=np.float64)
    d2 = np.asarray(d2, dtype=np.float64)
    if d1.ndim != 1 or d1.shape != d2.shape or d1.size == 0:
        raise ValueError(
            f"d1 and d2 have shapes {d1.shape} and {d2.shape}; expected equal 1-D, non-empty"
        )
    lo = min(d1.min(), d2.min())
    hi = max(d1.max(), d2.max())
    if hi <= lo:
        return 1.0
    n1, _ = np.histogram(d1, bins=bins, range=(lo, hi))
    n2, _ = np.histogram(d2, bins=bins, range=(lo, hi))
    return float(np.minimum(n1, n2).sum() / d1.size)


def candidate_similarity(
    side: np.ndarray,
    values: np.ndarray,
    sample_size: int,
    min_records: int,
    bins: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Eq. 8 for every candidate split of one set of records (one action's delta-Q values).

    For candidate ``c`` the records split into ``side[c]`` (below the threshold) and its
    complement. When both sides hold at least ``min_records`` records, ``m = min(sample_size,
    n_below, n_above)`` records are drawn from each side without replacement (``|D1| = |D2|``),
    binned over their pooled range and compared with eq. 8.

    Args:
        side: bool array ``(C, n)``.
        values: float array ``(n,)``, the delta-Q records.
        sample_size: the size of D1 and D2 when both sides are large enough.
        min_records: fewest records a side may have for the candidate to be evaluated.
        bins: histogram bins.
        rng: the source of the samples.

    Returns:
        float array ``(C,)``: M per candidate, ``inf`` where a side has too few records.
    """
    n_cand, n = side.shape
    result = np.full(n_cand, np.inf)
    n_below = side.sum(axis=1)
    n_above = n - n_below
    valid = (n_below >= min_records) & (n_above >= min_records)
    if not valid.any():
        return result
    side_v = side[valid]
    m = np.minimum(sample_size, np.minimum(n_below[valid], n_above[valid]))
    rows = side_v.shape[0]
    # One independent uniform permutation of the records per candidate; the first m records of
    # each side in that order are a uniform sample of size m without replacement (D1, D2).
    perm = rng.permuted(np.tile(np.arange(n), (rows, 1)), axis=1)
    result[valid] = _similarities(side_v, perm, np.asarray(values, dtype=np.float64), m, bins)
    return result


@njit
def _similarities(
    side: NDArray[np.bool_],
    perm: NDArray[np.int64],
    values: NDArray[np.float64],
    m: NDArray[np.int64],
    bins: int,
) -> NDArray[np.float64]:  # pragma: no cover - compiled; pinned by tests
    """Eq. 8 of each row: D1 (D2) = the first ``m[r]`` records below (above) the threshold in
    the order ``perm[r]``, binned into ``bins`` equal bins over their pooled range (bin
    ``int((v - lo) * bins / (hi - lo))``, the last bin closed; one bin if ``hi == lo``)."""
    rows, n = perm.shape
    out = np.empty(rows)
    below = np.zeros(bins, dtype=np.int64)
    above = np.zeros(bins, dtype=np.int64)
    chosen = np.empty(n, dtype=np.int64)  # the records of D1 and D2, in permutation order
    for r in range(rows):
        size = m[r]
        lo = np.inf
        hi = -np.inf
        k1 = 0
        k2 = 0
        count = 0
        for j in range(n):
            i = perm[r, j]
            if side[r, i]:
                if k1 == size:
                    continue
                k1 += 1
            else:
                if k2 == size:
                    continue
                k2 += 1
            chosen[count] = i
            count += 1
            lo = min(lo, values[i])
            hi = max(hi, values[i])
            if k1 == size and k2 == size:
                break
        span = hi - lo
        scale = bins / span if span > 0 else 0.0
        below[:] = 0
        above[:] = 0
        for c in range(count):
            i = chosen[c]
            b = int((values[i] - lo) * scale)
            b = 0 if b < 0 else (bins - 1 if b > bins - 1 else b)
            if side[r, i]:
                below[b] += 1
            else:
                above[b] += 1
        shared = 0
        for b in range(bins):
            shared += min(below[b], above[b])
        out[r] = shared / size
    return out


def min_similarity_over_actions(
    side: np.ndarray,
    actions: np.ndarray,
    delta_q: np.ndarray,
    n_actions: int,
    sample_size: int,
    min_records: int,
    bins: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """M per candidate, the lowest over actions (docs/design.md, "DTB: the literal reading of
    Table I").

    ``delta_q`` records are grouped by the action they updated (delta-Q(s, a_i) in the paper);
    each action with enough records on both sides gives an M, and the candidate's M is the lowest
    of them (``inf`` if no action qualifies).

    Args:
        side: bool ``(C, n)``; actions: int ``(n,)``; delta_q: float ``(n,)``.
        n_actions: number of actions; the other arguments as :func:`candidate_similarity`.
    """
    result = np.full(side.shape[0], np.inf)
    for a in range(n_actions):
        sel = actions == a
        if int(sel.sum()) < 2 * min_records:
            continue
        m_a = candidate_similarity(side[:, sel], delta_q[sel], sample_size, min_records, bins, rng)
        np.minimum(result, m_a, out=result)
    return result


def policy_gate(
    side: np.ndarray,
    actions: np.ndarray,
    targets: np.ndarray,
    n_actions: int,
    z_min: float,
    min_records: int,
) -> np.ndarray:
    """The significant policy gate (docs/design.md, "Tree variants"), per candidate.

    Each side's own greedy action is the argmax over actions of the mean TD target
    ``r + gamma max Q(s')`` of that side's records (actions with at least ``min_records``
    records on that side). The candidate passes when the two sides' greedy actions differ, both
    actions have at least ``min_records`` records on both sides, and on each side its own greedy
    action beats the other side's by a Welch statistic
    ``z = (mean_own - mean_other) / sqrt(var_own / n_own + var_other / n_other) > z_min``.

    Args:
        side: bool ``(C, n)``; actions: int ``(n,)``; targets: float ``(n,)``.
        n_actions: number of actions.
        z_min: the significance margin (the prototype tried 5 and 3).
        min_records: fewest records of an action on a side (the prototype's: 10).

    Returns:
        bool ``(C,)``.
    """
    onehot = np.zeros((actions.size, n_actions))
    onehot[np.arange(actions.size), actions] = 1.0
    weighted = onehot * targets[:, None]
    squared = weighted * targets[:, None]
    below = side.astype(np.float64)
    above = 1.0 - below
    stats = []
    for w in (below, above):
        count = w @ onehot
        total = w @ weighted
        total_sq = w @ squared
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = total / count
            var = np.maximum(total_sq - count * mean * mean, 0.0) / (count - 1.0)
        eligible = count >= min_records
        greedy = np.argmax(np.where(eligible, mean, -np.inf), axis=1)
        stats.append((count, mean, var, eligible, greedy))
    rows = np.arange(side.shape[0])
    (_, _, _, elig1, g1), (_, _, _, elig2, g2) = stats
    ok = (g1 != g2) & elig1[rows, g1] & elig1[rows, g2] & elig2[rows, g1] & elig2[rows, g2]

    def welch(
        count: np.ndarray, mean: np.ndarray, var: np.ndarray, own: np.ndarray, other: np.ndarray
    ) -> np.ndarray:
        diff = mean[rows, own] - mean[rows, other]
        se = np.sqrt(var[rows, own] / count[rows, own] + var[rows, other] / count[rows, other])
        with np.errstate(invalid="ignore", divide="ignore"):
            z = diff / se
        return np.where(se > 0, z, np.where(diff > 0, np.inf, 0.0))

    z1 = welch(stats[0][0], stats[0][1], stats[0][2], g1, g2)
    z2 = welch(stats[1][0], stats[1][1], stats[1][2], g2, g1)
    return ok & (np.nan_to_num(z1, nan=0.0) > z_min) & (np.nan_to_num(z2, nan=0.0) > z_min)
