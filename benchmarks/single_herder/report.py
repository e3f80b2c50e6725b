"""summary.json and summary.md: our numbers per method (seed ranges) beside the paper's."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.stats import iqm_ci

__all__ = [
    "PAPER",
    "TARGET_SUCCESS",
    "WINDOW",
    "eval_set",
    "last_window_label",
    "last_window_trials",
    "summarise",
    "write_summary",
]

PAPER: dict[str, dict[str, Any]] = {
    "CA": {"distinct_states_14k": "> 2,000"},
    "AA": {"distinct_states_14k": "~500"},
    "AA+DTB": {
        "distinct_states_14k": "11 in use (21 ever)",
        "leaves": 11,
        "nodes_created": 21,
        "depth": 5,
    },
}
"""What Mao & Ray report (Sec. IV-A); success rates are only shown as curves in Fig. 3."""

WINDOW = 500
"""Trials of the training success window: the last ``min(WINDOW, trials)`` of a job
(:func:`last_window_trials`), and the window whose first crossing of TARGET_SUCCESS is reported."""
TARGET_SUCCESS = 0.9
"""Training success (over WINDOW trials) whose first crossing is reported per job."""


def last_window_trials(trials: int) -> int:
    """How many trials the "last trials" success rate of a job of ``trials`` trials averages:
    ``min(WINDOW, trials)`` (a run shorter than the window averages all its trials)."""
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    return min(WINDOW, trials)


def last_window_label(trials: int) -> str:
    """The name of that window in tables and figures: ``"last 300 trials"`` for a run of 300
    trials, ``"last 500 trials"`` for any run of 500 or more."""
    return f"last {last_window_trials(trials):,} trials"


def _per_job_trials(out: Path) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    columns: dict[tuple[str, int], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    with (out / "trials.csv").open() as f:
        for row in csv.DictReader(f):
            job = columns[(row["method"], int(row["seed"]))]
            job["success"].append(float(row["success"]))
            job["distinct_states"].append(float(row["distinct_states"]))
    return {k: {c: np.asarray(v) for c, v in cols.items()} for k, cols in columns.items()}


def _window_success(success: np.ndarray, end: int) -> float | None:
    """Success rate over the WINDOW trials before trial ``end`` (None if not reached)."""
    if len(success) < end:
        return None
    return float(np.mean(success[max(0, end - WINDOW) : end]))


def _first_reaching(success: np.ndarray, level: float = TARGET_SUCCESS) -> float | None:
    """The first trial count ``t >= WINDOW`` at which the success rate of trials
    ``t - WINDOW .. t - 1`` reaches ``level`` (None if it never does)."""
    if len(success) < WINDOW:
        return None
    window = np.convolve(success, np.ones(WINDOW), mode="valid") / WINDOW
    hits = np.flatnonzero(window >= level - 1e-12)
    return float(hits[0] + WINDOW) if hits.size else None


def _range(values: list[float | None]) -> dict[str, float] | None:
    clean = [v for v in values if v is not None]
    if not clean:
        return None
    return {"mean": float(np.mean(clean)), "min": float(np.min(clean)), "max": float(np.max(clean))}


def summarise(
    out: Path,
    results: list[dict[str, Any]],
    elapsed: float,
    jobs_run: int,
    training: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Per method: seed ranges of every reported quantity (greedy success on the start set
    the jobs were evaluated on: held-out, or validation). ``training``: the ``--backend
    vector`` run's backend and training wall time, kept in the summary."""
    trials = _per_job_trials(out)
    which = eval_set(results)
    by_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        by_method[r["method"]].append(r)
    methods: dict[str, Any] = {}
    for name, runs in by_method.items():
        series = [trials[(name, r["seed"])] for r in runs]
        total = len(series[0]["success"])
        at_14k = min(14_000, total)
        rep = [r["representation"] for r in runs]
        # per-seed values reported both as ranges and as IQMs
        per_seed: dict[str, list[float | None] | None] = {
            "leaves": [x.get("leaves") for x in rep] if "leaves" in rep[0] else None,
            "training_success_last_500": [_window_success(s["success"], total) for s in series],
            f"greedy_{which}_constrained": [
                r["evaluation"][f"{which}_constrained"]["success_rate"] for r in runs
            ],
            f"greedy_{which}_unconstrained": [
                r["evaluation"][f"{which}_unconstrained"]["success_rate"] for r in runs
            ],
            "cases_solved": [float(sum(c["success"] for c in r["cases"])) for r in runs],
        }
        reach = [_first_reaching(s["success"]) for s in series]
        methods[name] = {
            "seeds": [r["seed"] for r in runs],
            "distinct_states_at": {
                "trial": at_14k,
                **(_range([float(s["distinct_states"][at_14k - 1]) for s in series]) or {}),
            },
            "distinct_states_final": _range([r["distinct_states"] for r in runs]),
            "leaves": _maybe_range(per_seed["leaves"]),
            "leaves_grown": _range([r.get("leaves_grown") for r in runs]),
            "nodes_created": _range([x.get("nodes_created") for x in rep])
            if "nodes_created" in rep[0]
            else None,
            "depth": _range([x.get("depth") for x in rep]) if "depth" in rep[0] else None,
            "training_success_last_500": _maybe_range(per_seed["training_success_last_500"]),
            # the trials "training_success_last_500" averages (fewer in a shorter run)
            "last_window_trials": last_window_trials(total),
            "training_success_at_2000": _range(
                [_window_success(s["success"], 2000) for s in series]
            ),
            "training_success_at_5000": _range(
                [_window_success(s["success"], 5000) for s in series]
            ),
            f"greedy_{which}_constrained": _maybe_range(per_seed[f"greedy_{which}_constrained"]),
            f"greedy_{which}_unconstrained": _maybe_range(
                per_seed[f"greedy_{which}_unconstrained"]
            ),
            "mean_time_to_goal_constrained_s": _range(
                [r["evaluation"][f"{which}_constrained"]["mean_time_to_goal_s"] for r in runs]
            ),
            "cases_solved": _maybe_range(per_seed["cases_solved"]),
            "trials_to_0_9": _range(reach),
            "never_reached_0_9": sum(r is None for r in reach),
            "train_seconds": _range([r["train_seconds"] for r in runs]),
            "paper": PAPER.get(name, {}),
        }
        # IQM and 95% stratified bootstrap CI (rliable) of the same per-seed values
        methods[name]["iqm"] = {
            key: None if values is None else iqm_ci(values) for key, values in per_seed.items()
        }
    summary: dict[str, Any] = {"wall_seconds": elapsed, "jobs_run": jobs_run, **(training or {})}
    if which != "held_out":  # summaries of held-out runs keep their original keys
        summary["eval_set"] = which
    summary["methods"] = methods
    return summary


def _maybe_range(values: list[float | None] | None) -> dict[str, float] | None:
    """:func:`_range` of ``values``, or None where the quantity does not apply."""
    return None if values is None else _range(values)


def _fmt_iqm(value: dict[str, Any] | None, digits: int = 2) -> str:
    if value is None:
        return "-"
    low, high = value["ci95"]
    return f"{value['iqm']:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def eval_set(results: list[dict[str, Any]]) -> str:
    """The evaluation set of a run's results ("held_out" or "validation"), one for all."""
    names = {name.rsplit("_", 1)[0] for r in results for name in r["evaluation"]}
    if len(names) != 1:
        raise ValueError(f"results evaluated on different start sets: {sorted(names)}")
    return names.pop()


def _fmt(value: dict[str, float] | None, digits: int = 2) -> str:
    if value is None:
        return "-"
    if value["min"] == value["max"]:
        return f"{value['mean']:.{digits}f}"
    return f"{value['mean']:.{digits}f} [{value['min']:.{digits}f}, {value['max']:.{digits}f}]"


def _grown(m: dict[str, Any]) -> str:
    """`` (grown X)`` when pruning made the reported trees smaller than they grew."""
    grown = m.get("leaves_grown")
    if not grown or not m["leaves"] or grown == m["leaves"]:
        return ""
    return f" (grown {_fmt(grown, 0)})"


def to_markdown(summary: dict[str, Any]) -> str:
    """The summary as Markdown tables (mean [min, max] over seeds)."""
    at = next(iter(summary["methods"].values()))["distinct_states_at"]["trial"]
    lines = [
        f"| method | seeds | distinct states @ trial {at:,} (paper @ 14,000) | leaves (paper) "
        "| nodes created (paper) | depth (paper) |",
        "|---|---:|---|---|---|---|",
    ]
    for name, m in summary["methods"].items():
        paper = m["paper"]
        lines.append(
            f"| {name} | {len(m['seeds'])} | {_fmt(m['distinct_states_at'], 0)} "
            f"({paper.get('distinct_states_14k', '-')}) | {_fmt(m['leaves'], 0)}{_grown(m)} "
            f"({paper.get('leaves', '-')}) | {_fmt(m['nodes_created'], 0)} "
            f"({paper.get('nodes_created', '-')}) | {_fmt(m['depth'], 0)} "
            f"({paper.get('depth', '-')}) |"
        )
    which = summary.get("eval_set", "held_out")
    label = which.replace("_", "-")
    # every job of a run trains the same number of trials; summaries from before this key: 500
    first = next(iter(summary["methods"].values()))
    last = int(first.get("last_window_trials", WINDOW))
    window = last_window_label(last)
    lines += [
        "",
        f"| method | train success @2k | @5k | {window} | greedy {label} constrained "
        f"| greedy {label} unconstrained | six cases solved | train time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, m in summary["methods"].items():
        lines.append(
            f"| {name} | {_fmt(m['training_success_at_2000'])} "
            f"| {_fmt(m['training_success_at_5000'])} "
            f"| {_fmt(m['training_success_last_500'])} "
            f"| {_fmt(m[f'greedy_{which}_constrained'])} "
            f"| {_fmt(m[f'greedy_{which}_unconstrained'])} | {_fmt(m['cases_solved'], 0)} / 6 "
            f"| {_fmt(m['train_seconds'], 0)} |"
        )
    lines += [
        "",
        f"| method | leaves | {window} | greedy {label} constrained "
        f"| greedy {label} unconstrained | six cases solved | trials to {TARGET_SUCCESS} "
        "training success |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, m in summary["methods"].items():
        iqm = m["iqm"]
        never = m["never_reached_0_9"]
        reach = _fmt(m["trials_to_0_9"], 0)
        if last < WINDOW:  # no window of WINDOW trials fits in the run: nothing to reach
            reach = f"- (needs {WINDOW:,} trials)"
        elif never:
            reach += f" ({never} of {len(m['seeds'])} seeds never)"
        lines.append(
            f"| {name} | {_fmt_iqm(iqm['leaves'], 0)} "
            f"| {_fmt_iqm(iqm['training_success_last_500'])} "
            f"| {_fmt_iqm(iqm[f'greedy_{which}_constrained'])} "
            f"| {_fmt_iqm(iqm[f'greedy_{which}_unconstrained'])} "
            f"| {_fmt_iqm(iqm['cases_solved'], 1)} | {reach} |"
        )
    lines += [
        "",
        "First two tables: mean [min, max] over seeds. Third: IQM [95% stratified bootstrap "
        "CI] over seeds (rliable), and the first trial count at which the success rate of the "
        f"last {WINDOW} training trials reached {TARGET_SUCCESS}, mean [min, max] over the seeds "
        f"that reached it. The {window} column: the training success over each job's {window}"
        + (f" (the run is shorter than {WINDOW:,} trials)." if last < WINDOW else "."),
    ]
    if summary["jobs_run"]:
        lines += [
            "",
            f"This invocation trained {summary['jobs_run']} job(s) in {summary['wall_seconds']:.0f}"
            " s of wall time (jobs finished by an earlier invocation are loaded, not rerun).",
        ]
    if summary.get("training_wall_seconds"):
        lines += [
            "",
            f"Training (backend {summary['backend']}: each method's seeds in lockstep on one "
            f"vector env) took {summary['training_wall_seconds']:.1f} s of wall time; the "
            "greedy evaluation ran on the pymunk env.",
        ]
    return "\n".join(lines) + "\n"


def write_summary(
    out: Path,
    results: list[dict[str, Any]],
    elapsed: float,
    jobs_run: int,
    training: dict[str, Any] | None = None,
) -> str:
    """Write summary.json and summary.md; return the Markdown."""
    summary = summarise(out, results, elapsed, jobs_run, training)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    markdown = to_markdown(summary)
    (out / "summary.md").write_text(markdown)
    return markdown
