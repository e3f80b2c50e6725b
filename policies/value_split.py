"""The value-of-split criterion of the decision tree: is acting differently on two sides worth it?

The literal Table I rule asks whether the delta-Q records on the two sides of a threshold come
from different distributions. In a nearly deterministic task they almost always do, so the tree
keeps splitting (docs/design.md, "DTB: the literal reading of Table I"). This module asks a decision
question instead, in the spirit of the G algorithm (Chapman & Kaelbling, 1991) and of Continuous
U-Tree (Uther & Veloso, 1998), which split where the *returns* differ, but restricted to
differences that change the action:

For a leaf with records ``(x_i, a_i, g_i)`` (feature point, action, return estimate: the Monte
Carlo return-to-go or the one-step TD target) and a candidate threshold that cuts the records
into side 1 (below) and side 2 (above):

1. the leaf's own best action ``a_L`` is the argmax over actions of the mean return of all its
   records; each side's best action ``a_s`` the argmax of that side's means (actions with at
   least ``min_records`` records there);
2. the candidate qualifies only if ``a_1 != a_2`` (acting differently is the point of a split);
3. its *gain* is the record-weighted improvement of acting by side over acting as the leaf does,
   ``gain = sum_s (n_s / n) (mean_s[a_s] - mean_s[a_L])``, in return units per visit of the leaf;
4. its *z* is ``gain`` over its standard error, where the variance of each side-action mean is
   cluster-robust over episodes (records of one episode share its future, so they are not
   independent: the sandwich estimator ``sum_g (S_g - n_g mean)^2 / n^2`` over episode clusters
   ``g``); with ``select`` (sample splitting), the best actions are chosen on one half of the
   records and the gain and z measured on the other half, so choosing the maximum does not
   inflate the estimate.

The tree (:class:`policies.TreeRepresentation` with ``split_rule="value"``) splits at the
qualifying candidate of largest gain when its gain, its z and its gain weighted by the leaf's
share of all visits pass their margins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SplitValues", "value_of_split"]


@dataclass(frozen=True)
class SplitValues:
    """The value of every candidate split of one leaf (arrays of length C).

    Attributes:
        gain: record-weighted gain (return units per visit) of acting by side over the leaf's
            best action; NaN where the candidate does not qualify (same best action on both
            sides, or too few records of a needed action on a side).
        z: ``gain`` divided by its standard error (``inf`` for a positive gain with zero
            error); NaN where ``gain`` is.
        below, above: each side's best action (-1 where the side has no eligible action).
        leaf_action: the leaf's best action over all its records (-1 if none is eligible).
    """

    gain: np.ndarray
    z: np.ndarray
    below: np.ndarray
    above: np.ndarray
    leaf_action: int


def _group_sums(weights: np.ndarray, groups: np.ndarray, n_groups: int) -> np.ndarray:
    """``out[c, g] = sum of weights[c, i] over the records i with groups[i] == g``.

    A bincount over (candidate, group) pairs: for a handful of groups it is about ten times
    faster than the equivalent product with a one-hot matrix on this machine's BLAS.
    """
    n_cand = weights.shape[0]
    keys = groups[None, :] + (np.arange(n_cand) * n_groups)[:, None]
    return np.bincount(keys.ravel(), weights=weights.ravel(), minlength=n_cand * n_groups).reshape(
        n_cand, n_groups
    )


def _cluster_codes(clusters: np.ndarray) -> tuple[np.ndarray, int]:
    """Clusters renumbered 0 .. G-1, and G."""
    _, codes = np.unique(clusters, return_inverse=True)
    codes = codes.reshape(-1)
    return codes, (int(codes.max()) + 1 if codes.size else 1)


def _side_stats(
    weights: np.ndarray,
    actions: np.ndarray,
    n_actions: int,
    values: np.ndarray,
    keys: np.ndarray | None,
    n_keys: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Effective count, mean and variance of the mean, per (candidate, action).

    ``weights`` (C, n) is 1 for the records on the side. ``keys`` (n,) numbers each record's
    (action, cluster) pair (``None``: independent records); the variance of a mean is then the
    cluster-robust sandwich ``G / (G - 1) sum_g (S_g - n_g mean)^2 / n^2`` over the ``G``
    clusters' residual sums, and the effective count is ``min(records, clusters)`` (one episode
    of records is not many independent samples).
    """
    count = _group_sums(weights, actions, n_actions)
    total = _group_sums(weights * values, actions, n_actions)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
    n_cand = count.shape[0]
    # residual of each record about its own (candidate, side, action) mean
    resid = weights * (values[None, :] - np.nan_to_num(mean)[:, actions])
    if keys is None:
        squares = _group_sums(resid * resid, actions, n_actions)
        effective = count
        correction = 1.0
    else:
        offsets = (np.arange(n_cand) * n_keys)[:, None]
        flat = (keys[None, :] + offsets).ravel()
        shape = (n_cand, n_actions, n_keys // n_actions)
        sums = np.bincount(flat, weights=resid.ravel(), minlength=n_cand * n_keys).reshape(shape)
        members = np.bincount(flat, weights=weights.ravel(), minlength=n_cand * n_keys)
        clusters = (members.reshape(shape) > 0).sum(axis=2).astype(np.float64)
        squares = (sums * sums).sum(axis=2)
        effective = np.minimum(count, clusters)
        with np.errstate(invalid="ignore", divide="ignore"):
            correction = np.where(clusters > 1, clusters / (clusters - 1.0), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        var_mean = correction * squares / (count * count)
    return effective, mean, var_mean


def value_of_split(
    side: np.ndarray,
    actions: np.ndarray,
    returns: np.ndarray,
    n_actions: int,
    min_records: int,
    clusters: np.ndarray | None = None,
    select: np.ndarray | None = None,
) -> SplitValues:
    """The value of acting differently on the two sides of every candidate threshold.

    Args:
        side: bool ``(C, n)``, True where record ``i`` lies below candidate ``c``'s threshold.
        actions: int ``(n,)``, the action of each record.
        returns: float ``(n,)``, each record's return estimate.
        n_actions: number of actions.
        min_records: fewest records of an action on a side (in each half with ``select``) for
            it to count there.
        clusters: ``(n,)`` labels of dependent records (the episode of each record); ``None``:
            every record is its own cluster (independent records).
        select: bool ``(n,)``; when given, best actions are chosen on the records where it is
            True and gain and z are measured on the others (sample splitting).

    Returns:
        :class:`SplitValues`.
    """
    side = np.asarray(side, dtype=bool)
    actions = np.asarray(actions, dtype=np.intp)
    returns = np.asarray(returns, dtype=np.float64)
    n_cand, n = side.shape
    if actions.shape != (n,) or returns.shape != (n,):
        raise ValueError(
            f"actions {actions.shape} and returns {returns.shape} must both have shape ({n},)"
        )
    keys: np.ndarray | None = None
    n_keys = 0
    if clusters is not None:
        codes, n_clusters = _cluster_codes(np.asarray(clusters))
        keys = actions * n_clusters + codes
        n_keys = n_actions * n_clusters
    choose = np.ones(n, dtype=bool) if select is None else np.asarray(select, dtype=bool)
    measure = choose if select is None else ~choose
    below = side.astype(np.float64)
    above = 1.0 - below
    rows = np.arange(n_cand)

    def best(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        count, mean, _ = _side_stats(weights, actions, n_actions, returns, keys, n_keys)
        eligible = count >= min_records
        arg = np.argmax(np.where(eligible, mean, -np.inf), axis=1)
        return np.where(eligible.any(axis=1), arg, -1), eligible

    pooled = choose.astype(np.float64)[None, :]
    leaf_best, _ = best(pooled)
    leaf_action = int(leaf_best[0])
    chosen_below, _ = best(below * choose)
    chosen_above, _ = best(above * choose)
    nan = np.full(n_cand, np.nan)
    if leaf_action < 0:
        return SplitValues(nan, nan.copy(), chosen_below, chosen_above, leaf_action)

    n_measure = float(measure.sum())
    gain = np.zeros(n_cand)
    var = np.zeros(n_cand)
    ok = (chosen_below >= 0) & (chosen_above >= 0) & (chosen_below != chosen_above)
    for weights, own in ((below * measure, chosen_below), (above * measure, chosen_above)):
        count, mean, var_mean = _side_stats(weights, actions, n_actions, returns, keys, n_keys)
        own_c = np.maximum(own, 0)
        ok &= (count[rows, own_c] >= min_records) & (count[rows, leaf_action] >= min_records)
        share = weights.sum(axis=1) / n_measure if n_measure else np.zeros(n_cand)
        differs = own_c != leaf_action
        diff = np.where(differs, mean[rows, own_c] - mean[:, leaf_action], 0.0)
        v = np.where(differs, var_mean[rows, own_c] + var_mean[:, leaf_action], 0.0)
        gain += share * np.nan_to_num(diff)
        var += share * share * np.nan_to_num(v)
    se = np.sqrt(var)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(se > 0, gain / se, np.where(gain > 0, np.inf, 0.0))
    return SplitValues(
        np.where(ok, gain, np.nan), np.where(ok, z, np.nan), chosen_below, chosen_above, leaf_action
    )


@dataclass(frozen=True)
class ModelSplitValues:
    """The model-based value of every candidate split of one leaf (arrays of length C).

    Attributes:
        gain_choose, gain_measure: record-weighted value gain of the split's policy (each side
            acting by its own best action) over the leaf's policy, evaluated on the records used
            to choose the actions and on the held-out ones (the same records without
            ``select``); NaN where the candidate does not qualify.
        below, above: each side's best action (-1 where none is eligible).
        leaf_action: the unsplit leaf's best action (-1 if none is eligible).
    """

    gain_choose: np.ndarray
    gain_measure: np.ndarray
    below: np.ndarray
    above: np.ndarray
    leaf_action: int
    q_below: np.ndarray | None = None
    q_above: np.ndarray | None = None
    """``(C, A)``: each side's action values in the sub-MDP (chosen half); NaN for actions
    with too few records."""


def _model(
    weights: np.ndarray,
    actions: np.ndarray,
    n_actions: int,
    outside: np.ndarray,
    stay_below: np.ndarray,
    stay_above: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per (candidate, action) on one side: count, mean outside value, and the probabilities
    of staying in the leaf below / above the threshold."""
    count = _group_sums(weights, actions, n_actions)
    with np.errstate(invalid="ignore", divide="ignore"):
        y = _group_sums(weights * outside, actions, n_actions) / count
        p_below = _group_sums(weights * stay_below, actions, n_actions) / count
        p_above = _group_sums(weights * stay_above, actions, n_actions) / count
    return count, np.nan_to_num(y), np.nan_to_num(p_below), np.nan_to_num(p_above)


Model = tuple[np.ndarray, np.ndarray, np.ndarray]
"""A sub-MDP of :func:`_stack`: counts, outside values, in-leaf transition probabilities."""


def _stack(
    models: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Count ``(C, S, A)``, outside value ``(C, S, A)`` and in-leaf transition probabilities
    ``(C, S, A, S)`` of the sub-MDP whose states are the sides (``S = 1``: the unsplit leaf)."""
    count = np.stack([m[0] for m in models], axis=1)
    y = np.stack([m[1] for m in models], axis=1)
    p = np.stack([np.stack(m[2:], axis=-1) for m in models], axis=1)
    if len(models) == 1:  # the unsplit leaf: both "stay" columns are its one state
        p = p.sum(axis=-1, keepdims=True)
    return count, y, p


def _evaluate(y: np.ndarray, p: np.ndarray, policy: np.ndarray, gamma: float) -> np.ndarray:
    """Values ``(C, S)`` of the states under a fixed action per state (linear solves)."""
    n_cand, n_states = policy.shape
    c = np.arange(n_cand)[:, None]
    s = np.arange(n_states)[None, :]
    y_pi = y[c, s, policy]
    p_pi = p[c, s, policy]  # (C, S, S')
    system = np.eye(n_states)[None] - min(gamma, 1.0 - 1e-9) * p_pi
    return np.linalg.solve(system, y_pi[..., None])[..., 0]


def _best_actions(
    count: np.ndarray, y: np.ndarray, p: np.ndarray, gamma: float, min_records: int
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy actions ``(C, S)`` of the sub-MDP, by policy iteration (-1 where a state has no
    action with ``min_records`` records), and the action values ``(C, S, A)`` under them (NaN
    for such actions). A state keeps its action unless another is better by more than 1e-12,
    so the iteration cannot cycle between equal actions."""
    eligible = count >= min_records
    policy = np.argmax(np.where(eligible, y, -np.inf), axis=2)
    for _ in range(100):
        v = _evaluate(y, p, policy, gamma)
        q = np.where(eligible, y + gamma * np.einsum("csat,ct->csa", p, v), -np.inf)
        best = np.argmax(q, axis=2)
        current = np.take_along_axis(q, policy[..., None], axis=2)[..., 0]
        improved = np.take_along_axis(q, best[..., None], axis=2)[..., 0] > current + 1e-12
        if not improved.any():
            break
        policy = np.where(improved, best, policy)
    v = _evaluate(y, p, policy, gamma)
    q = np.where(eligible, y + gamma * np.einsum("csat,ct->csa", p, v), np.nan)
    return np.where(eligible.any(axis=2), policy, -1), q


def model_value_of_split(
    side: np.ndarray,
    next_side: np.ndarray,
    stays: np.ndarray,
    actions: np.ndarray,
    outside: np.ndarray,
    n_actions: int,
    gamma: float,
    min_records: int,
    select: np.ndarray | None = None,
) -> ModelSplitValues:
    """The value of splitting, from the leaf's transitions (U-Tree style, model based).

    Each record is a transition ``(x, a, r, x')`` of the leaf. ``outside`` is what the record
    earns outside the leaf: ``r`` plus, when ``x'`` leaves the leaf, the learner's discounted
    value of the next state (0 after a terminal step). For a candidate threshold the two sides
    are the states of a small MDP whose transitions ``x -> x'`` inside the leaf are counted from
    the records; value iteration gives each side's best action, which then *persists* (unlike a
    Monte Carlo estimate of a one-step deviation, whose effect is tiny at 20 Hz). The gain is
    ``sum_s w_s (V_split(s) - V_leaf)``, the record-weighted value of the split policy minus the
    unsplit leaf's (its best action everywhere), both evaluated by linear solves.

    Args:
        side: bool ``(C, n)``: record ``i`` starts below candidate ``c``'s threshold.
        next_side: bool ``(C, n)``: its next point lies below the threshold.
        stays: bool ``(n,)``: its next point lies in this leaf (and the step did not end the
            episode).
        actions: int ``(n,)``; outside: float ``(n,)``.
        n_actions, gamma: the learner's.
        min_records: fewest transitions of an action on a side for the side to use it.
        select: bool ``(n,)``; when given, the actions are chosen on the records where it is
            True and the gain is measured on the others (``gain_measure``).
    """
    side = np.asarray(side, dtype=bool)
    n_cand, n = side.shape
    actions = np.asarray(actions, dtype=np.intp)
    stays_f = np.asarray(stays, dtype=np.float64)[None, :]
    stay_below = stays_f * np.asarray(next_side, dtype=np.float64)
    stay_above = stays_f - stay_below
    outside = np.asarray(outside, dtype=np.float64)
    choose = np.ones(n, dtype=bool) if select is None else np.asarray(select, dtype=bool)
    measure = choose if select is None else ~choose

    def models(mask: np.ndarray) -> tuple[Model, Model]:
        w = mask.astype(np.float64)[None, :]
        split = [
            _model(s, actions, n_actions, outside, stay_below, stay_above)
            for s in (side * w, ~side * w)
        ]
        whole = [_model(w, actions, n_actions, outside, stays_f, stays_f * 0.0)]
        return _stack(split), _stack(whole)

    split_c, whole_c = models(choose)
    policy, q_split = _best_actions(*split_c, gamma, min_records)
    leaf_action = int(_best_actions(*whole_c, gamma, min_records)[0][0, 0])
    nan = np.full(n_cand, np.nan)
    if leaf_action < 0:
        return ModelSplitValues(nan, nan.copy(), policy[:, 0], policy[:, 1], leaf_action)
    safe = np.maximum(policy, 0)
    rows = np.arange(n_cand)

    def gain(mask: np.ndarray, split: Model, whole: Model) -> np.ndarray:
        share = np.stack([(side & mask).sum(axis=1), (~side & mask).sum(axis=1)], axis=1)
        share = share / max(float(mask.sum()), 1.0)
        v_split = _evaluate(split[1], split[2], safe, gamma)
        v_leaf = _evaluate(whole[1], whole[2], np.full((1, 1), leaf_action), gamma)[0, 0]
        counts = split[0]
        ok = (counts[rows, 0, safe[:, 0]] >= min_records) & (
            counts[rows, 1, safe[:, 1]] >= min_records
        )
        ok &= (counts[:, :, leaf_action] >= min_records).all(axis=1)
        return np.where(ok, (share * (v_split - v_leaf)).sum(axis=1), np.nan)

    qualifies = (policy[:, 0] >= 0) & (policy[:, 1] >= 0) & (policy[:, 0] != policy[:, 1])
    g_choose = np.where(qualifies, gain(choose, split_c, whole_c), np.nan)
    if select is None:
        g_measure = g_choose
    else:
        split_m, whole_m = models(measure)
        g_measure = np.where(qualifies, gain(measure, split_m, whole_m), np.nan)
    return ModelSplitValues(
        g_choose,
        g_measure,
        policy[:, 0],
        policy[:, 1],
        leaf_action,
        q_split[:, 0],
        q_split[:, 1],
    )
