"""Per-step cost of the tabular learners: act + update (+ tree routing and split checks).

Runs the learners on a pre-drawn stream of random feature points (no env), so the figure is the
learner's own cost per control step, to compare with the env's step (tens of microseconds).

Cases:
- ``grid``: AA grid (16 x 16 x 32 cells, 6 actions).
- ``grid-concrete``: CA grid (33 actions).
- ``tree-depth-d`` (d = 5, 10): a fixed, balanced tree of depth d (2^d leaves, splits cycling
  through theta, d2, d1 at the middle of each range), ``n_s`` so large that no split check runs:
  routing, act, update and the record buffer.
- ``tree-growing``: the default Table I tree (n_s = 1000) fed delta-Q that differs on either
  side of theta = 0, so checks and one split really happen; split checks amortised in.
- ``route-*``: ``index()`` alone.
- ``split-check``: the cost of one Table I check on a full leaf buffer (1,000 records), in
  microseconds per check; it runs once per ``n_s`` updates.

Usage: ``python -m benchmarks.learners [--steps N] [--repeats R] [--out results/learners.json]``.
Prints a Markdown table and writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.processes import hold
from policies import GridRepresentation, QLearner, TreeRepresentation
from policies.representation import StateRepresentation


def balanced_tree(depth: int, seed: int = 0) -> tuple[TreeRepresentation, QLearner]:
    """A tree split at the middle of each leaf's range, dims cycling theta, d2, d1."""
    tree = TreeRepresentation(n_s=10**12, seed=seed)
    learner = QLearner(tree, 6, seed=seed)
    frontier = [0]
    order = (2, 1, 0)
    for level in range(depth):
        dim = order[level % 3]
        nxt = []
        for leaf in frontier:
            lo, hi = tree.bounds(leaf)
            nxt.extend(tree.split_leaf(leaf, dim, 0.5 * (lo[dim] + hi[dim]), learner.table))
        frontier = nxt
    return tree, learner


def feature_stream(n: int, seed: int) -> list[tuple[float, float, float]]:
    """``n`` random points uniform in the default box (metres, metres, radians)."""
    rng = np.random.default_rng(seed)
    pts = np.column_stack(
        [rng.uniform(0, 6.4, n), rng.uniform(0, 6.4, n), rng.uniform(-math.pi, math.pi, n)]
    )
    return [tuple(row) for row in pts.tolist()]


def time_learning(
    learner: QLearner, feats: list[tuple[float, float, float]], shaped: bool
) -> float:
    """Seconds for ``len(feats) - 1`` steps of act + update (reward: d2 progress, or theta sign)."""
    act = learner.act
    update = learner.update
    n = len(feats) - 1
    t0 = time.perf_counter()
    f = feats[0]
    for i in range(n):
        a = act(f)
        f2 = feats[i + 1]
        # Shaped: reward depends on theta's sign, so delta-Q differs across theta = 0.
        r = (1.0 if f[2] < 0.0 else -1.0) if shaped else 0.1 * (f[1] - f2[1]) - 0.01
        update(f, a, r, f2, False)
        f = f2
    return time.perf_counter() - t0


def time_routing(rep: StateRepresentation, feats: list[tuple[float, float, float]]) -> float:
    """Seconds for ``index()`` on every point."""
    index = rep.index
    t0 = time.perf_counter()
    for f in feats:
        index(f)
    return time.perf_counter() - t0


def time_check(repeats: int) -> float:
    """Microseconds of one Table I check of a root with a full buffer of 1,000 records."""
    best = math.inf
    feats = feature_stream(1001, 7)
    rng = np.random.default_rng(7)
    for r in range(repeats):
        tree = TreeRepresentation(n_s=10**12, m_o=0.0, seed=r)  # m_o = 0: never splits
        learner = QLearner(tree, 6, seed=r)
        for f in feats[:1000]:
            tree.observe(0, f, int(rng.integers(6)), float(rng.normal()), 0.0, learner.table)
        t0 = time.perf_counter()
        for _ in range(10):
            tree._check(0, learner.table)
        best = min(best, (time.perf_counter() - t0) / 10)
    return best * 1e6


def run(steps: int, repeats: int) -> list[dict[str, Any]]:
    feats = feature_stream(steps + 1, 0)
    rows: list[dict[str, Any]] = []

    def best_of(make: Any, fn: Any) -> tuple[float, Any]:
        best, obj = math.inf, None
        for r in range(repeats):
            obj = make(r)
            best = min(best, fn(obj))
        return best, obj

    cases: list[tuple[str, Any, bool]] = [
        ("grid", lambda r: QLearner(GridRepresentation(), 6, seed=r), False),
        ("grid-concrete", lambda r: QLearner(GridRepresentation(), 33, seed=r), False),
        ("tree-depth-5", lambda r: balanced_tree(5, r)[1], False),
        ("tree-depth-10", lambda r: balanced_tree(10, r)[1], False),
        ("tree-growing", lambda r: QLearner(TreeRepresentation(seed=r), 6, seed=r), True),
    ]
    for name, make, shaped in cases:
        secs, learner = best_of(make, lambda lrn, s=shaped: time_learning(lrn, feats, s))
        rows.append(
            {
                "case": name,
                "what": "act + update",
                "us_per_step": secs / steps * 1e6,
                "states": learner.n_states,
                **(
                    {"depth": learner.representation.depth}
                    if isinstance(learner.representation, TreeRepresentation)
                    else {}
                ),
            }
        )
    for name, make in [
        ("route-grid", lambda r: GridRepresentation()),
        ("route-tree-depth-5", lambda r: balanced_tree(5, r)[0]),
        ("route-tree-depth-10", lambda r: balanced_tree(10, r)[0]),
    ]:
        secs, rep = best_of(make, lambda rep: time_routing(rep, feats))
        rows.append(
            {
                "case": name,
                "what": "index()",
                "us_per_step": secs / len(feats) * 1e6,
                "states": rep.n_states,
            }
        )
    check_us = time_check(repeats)
    rows.append(
        {
            "case": "split-check",
            "what": "one Table I check, 1,000 records (us per check)",
            "us_per_check": check_us,
            "us_per_step_amortised_n_s_1000": check_us / 1000,
        }
    )
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| case | measures | us/step | states |", "|---|---|---|---|"]
    for row in rows:
        if "us_per_check" in row:
            lines.append(
                f"| {row['case']} | {row['what']} | {row['us_per_check']:.0f} us/check "
                f"({row['us_per_step_amortised_n_s_1000']:.2f} us/step at n_s=1000) | |"
            )
        else:
            lines.append(
                f"| {row['case']} | {row['what']} | {row['us_per_step']:.2f} | {row['states']} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--steps", type=int, default=200_000, help="steps per timing run")
    parser.add_argument("--repeats", type=int, default=3, help="timing runs; the best is kept")
    parser.add_argument(
        "--out", type=Path, default=Path("results/learners.json"), help="JSON file of the timings"
    )
    args = parser.parse_args(argv)
    with hold(args.out, file=True):
        rows = run(args.steps, args.repeats)
        print(markdown(rows))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "benchmark": "learners",
            "steps": args.steps,
            "repeats": args.repeats,
            "python": platform.python_version(),
            "numpy": np.__version__,
            "machine": platform.machine(),
            "rows": rows,
        }
        args.out.write_text(json.dumps(payload, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
