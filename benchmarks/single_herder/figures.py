"""Fig. 3-6 of the paper from a run folder's trials and job results (matplotlib, PNG)."""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Wedge

from .report import eval_set

__all__ = ["make_figures", "moving_mean", "read_trials"]

WINDOW = 500
D2_MAX = 6.4
GOAL = (0.0, -2.8)


def moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    """The mean of the last ``window`` values at every position (fewer at the start)."""
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty(len(x))
    for i in range(len(x)):
        lo = max(0, i + 1 - window)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def read_trials(out: Path) -> dict[str, dict[int, dict[str, np.ndarray]]]:
    """A run folder's trials.csv as ``{method: {seed: {"success", "states": array}}}``."""
    data: dict[str, dict[int, dict[str, list[float]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(list))
    )
    with (out / "trials.csv").open() as f:
        for row in csv.DictReader(f):
            job = data[row["method"]][int(row["seed"])]
            job["success"].append(float(row["success"]))
            job["states"].append(float(row["distinct_states"]))
    return {
        m: {s: {k: np.asarray(v) for k, v in cols.items()} for s, cols in seeds.items()}
        for m, seeds in data.items()
    }


def fig3(out: Path, results: list[dict[str, Any]]) -> None:
    """Success rate (moving 500-trial window) and distinct states vs trials, 95% band over seeds."""
    data = read_trials(out)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for k, (method, seeds) in enumerate(data.items()):
        colour = f"C{k}"
        success = np.array([moving_mean(s["success"], WINDOW) for s in seeds.values()])
        states = np.array([s["states"] for s in seeds.values()])
        x = np.arange(1, success.shape[1] + 1)
        for values, ax in ((success, ax1), (states, ax2)):
            mean = values.mean(axis=0)
            ax.plot(x, mean, color=colour, label=method)
            if values.shape[0] > 1:
                half = 1.96 * values.std(axis=0, ddof=1) / math.sqrt(values.shape[0])
                ax.fill_between(x, mean - half, mean + half, color=colour, alpha=0.2)
        first = next((r for r in results if r["method"] == method and r["split_trials"]), None)
        if first is not None:
            t = np.asarray(first["split_trials"])
            curve = moving_mean(seeds[first["seed"]]["success"], WINDOW)
            ax1.plot(
                t + 1,
                curve[t],
                "v",
                mfc="none",
                color=colour,
                ms=5,
                label=f"{method} splits (seed {first['seed']})",
            )
    ax1.set_ylabel(f"success rate ({WINDOW}-trial window)")
    ax1.set_ylim(0, 1.02)
    ax1.legend(fontsize=7, loc="lower right")
    ax2.set_yscale("log")
    ax2.set_ylabel("distinct states visited")
    ax2.set_xlabel("trial")
    ax1.set_title("Fig. 3: learning (mean and 95% band over seeds)")
    fig.tight_layout()
    fig.savefig(out / "fig3_learning.png", dpi=110)
    plt.close(fig)


def _tree_result(results: list[dict[str, Any]]) -> dict[str, Any] | None:
    trees = [r for r in results if r.get("tree")]
    literal = [r for r in trees if r["method"] == "AA+DTB"]
    return (literal or trees or [None])[0]


def _draw_wheel(ax: Any, boxes: list[list[list[float]]]) -> None:
    """Leaves as wedges in (d2 radial, theta angular); leaves that differ only in d1 overlap."""
    cmap = plt.get_cmap("tab20")
    for k, (lo, hi) in enumerate(boxes):
        r0, r1 = max(lo[1], 0.0), min(hi[1], D2_MAX)
        a0, a1 = math.degrees(lo[2]), math.degrees(hi[2])
        ax.add_patch(
            Wedge(
                (0, 0),
                r1,
                a0,
                a1,
                width=r1 - r0,
                color=cmap(k % 20),
                alpha=0.55,
                lw=0.3,
                ec="white",
            )
        )
    ax.set_xlim(-D2_MAX, D2_MAX)
    ax.set_ylim(-D2_MAX, D2_MAX)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def fig4(out: Path, results: list[dict[str, Any]]) -> None:
    """The final DTB partition as the paper's colourwheel, and snapshots at the splits."""
    tree = _tree_result(results)
    fig = plt.figure(figsize=(10, 5))
    if tree is None:
        fig.text(0.5, 0.5, "no AA+DTB method in this run", ha="center")
    else:
        snaps = tree["snapshots"]
        pick = (
            np.unique(np.linspace(0, len(snaps) - 1, min(len(snaps), 12)).astype(int))
            if snaps
            else []
        )
        final = [[n["low"], n["high"]] for n in tree["tree"]["nodes"] if n["kind"] == "leaf"]
        ax = fig.add_axes((0.0, 0.05, 0.45, 0.85))
        _draw_wheel(ax, final)
        ax.set_title(
            f"{tree['method']} seed {tree['seed']}: {len(final)} leaves\n"
            "(d2 radial, theta angular)",
            fontsize=9,
        )
        for j, idx in enumerate(pick):
            sub = fig.add_axes((0.47 + (j % 4) * 0.13, 0.66 - (j // 4) * 0.31, 0.12, 0.27))
            _draw_wheel(sub, snaps[idx]["leaves"])
            sub.set_title(f"trial {snaps[idx]['trial']}: {len(snaps[idx]['leaves'])}", fontsize=7)
    fig.suptitle("Fig. 4: DTB state representation (colourwheel)")
    fig.savefig(out / "fig4_colorwheel.png", dpi=110)
    plt.close(fig)


def fig4_snapshots(out: Path, results: list[dict[str, Any]]) -> None:
    """Every split of the plotted tree as a small colourwheel (Fig. 4 shows a selection)."""
    tree = _tree_result(results)
    snaps = tree["snapshots"] if tree is not None else []
    columns = 10
    rows = max(1, math.ceil(len(snaps) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(columns * 1.2, rows * 1.3), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, snap in zip(axes.ravel(), snaps, strict=False):
        ax.set_axis_on()
        _draw_wheel(ax, snap["leaves"])
        ax.set_title(f"t {snap['trial']}: {len(snap['leaves'])}", fontsize=6)
    title = (
        "no AA+DTB method in this run"
        if tree is None
        else (
            f"{tree['method']} seed {tree['seed']}: the partition after each of its "
            f"{len(snaps)} splits (trial: leaves)"
        )
    )
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "fig4_snapshots.png", dpi=60)
    plt.close(fig)


def _case_result(results: list[dict[str, Any]]) -> dict[str, Any]:
    return _tree_result(results) or results[0]


def fig5(out: Path, results: list[dict[str, Any]]) -> None:
    """Herder and COM paths of the greedy policy on the six cases, coloured by the state visited."""
    run = _case_result(results)
    cmap = plt.get_cmap("tab20")
    fig, axes = plt.subplots(2, 3, figsize=(10, 7))
    for ax, case in zip(axes.ravel(), run["cases"], strict=True):
        herder = np.asarray(case["herder"])
        com = np.asarray(case["com"])
        states = np.asarray(case["state"])
        ax.add_patch(plt.Circle((0, 0), 3.5, fill=False, color="black", lw=0.8))
        ax.scatter(herder[:, 0], herder[:, 1], c=[cmap(s % 20) for s in states], s=3)
        ax.plot(com[:, 0], com[:, 1], color="black", lw=1)
        ax.plot(*GOAL, "s", color="tab:green", ms=8)
        ax.plot(*com[0], "^", color="black", ms=7)
        ax.plot(*herder[0], "o", color="black", ms=6, mfc="none")
        outcome = f"goal in {case['time_s']:.1f} s" if case["success"] else "failed"
        ax.set_title(f"case {case['case']}: {outcome}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-3.6, 3.6)
        ax.set_ylim(-3.6, 3.6)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"Fig. 5: greedy {run['method']} (seed {run['seed']}); colour = state")
    fig.tight_layout()
    fig.savefig(out / "fig5_trajectories.png", dpi=110)
    plt.close(fig)


def fig6(out: Path, results: list[dict[str, Any]]) -> None:
    """The six cases as paths in (d2, theta) on the colourwheel."""
    run = _case_result(results)
    fig, axes = plt.subplots(2, 3, figsize=(10, 7))
    boxes = (
        [[n["low"], n["high"]] for n in run["tree"]["nodes"] if n["kind"] == "leaf"]
        if run.get("tree")
        else []
    )
    for ax, case in zip(axes.ravel(), run["cases"], strict=True):
        _draw_wheel(ax, boxes)
        f = np.asarray(case["features"])
        x, y = f[:, 1] * np.cos(f[:, 2]), f[:, 1] * np.sin(f[:, 2])
        ax.plot(x, y, color="black", lw=1)
        ax.plot(x[0], y[0], "o", color="black", ms=5)
        ax.plot(x[-1], y[-1], "x", color="red", ms=6)
        ax.set_title(f"case {case['case']}", fontsize=9)
    fig.suptitle("Fig. 6: state trajectories in (d2, theta); o start, x end")
    fig.tight_layout()
    fig.savefig(out / "fig6_state_trajectories.png", dpi=110)
    plt.close(fig)


def fig7(out: Path, results: list[dict[str, Any]]) -> None:
    """Compactness: leaves (log) against greedy unconstrained success, per tree job.

    Every tree job is a point (held-out or validation starts, as the run was evaluated); the
    AA grid's mean is a line; each distilled job also draws its candidate sizes as a curve
    (scored on the validation starts, where its size was chosen).
    """
    which = eval_set(results)
    key = f"{which}_unconstrained"
    fig, ax = plt.subplots(figsize=(7, 4.5))
    grid = [r["evaluation"][key]["success_rate"] for r in results if r["method"] == "AA"]
    if grid:
        ax.axhline(float(np.mean(grid)), color="gray", ls="--", label="AA grid (mean over seeds)")
    methods = list(dict.fromkeys(r["method"] for r in results if r.get("tree")))
    cmap = plt.get_cmap("tab10")
    for k, name in enumerate(methods):
        runs = [r for r in results if r["method"] == name and r.get("tree")]
        for j, r in enumerate(runs):
            frontier = r.get("distillation", {}).get("validation")
            if frontier:
                pts = sorted((v["leaves"], v["unconstrained"]) for v in frontier.values())
                ax.plot(
                    *zip(*pts, strict=True),
                    color=cmap(k),
                    alpha=0.35,
                    lw=1,
                    label=f"{name} candidates (validation)" if j == 0 else None,
                )
        xs = [r["representation"]["leaves"] for r in runs]
        ys = [r["evaluation"][key]["success_rate"] for r in runs]
        ax.scatter(xs, ys, color=cmap(k), s=30, zorder=3, label=name)
    ax.set_xscale("log")
    ax.set_xlabel("leaves (states in use)")
    ax.set_ylabel(f"greedy success, {which.replace('_', '-')} unconstrained starts")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("Fig. 7: how compact can a working tree be?")
    fig.tight_layout()
    fig.savefig(out / "fig7_compactness.png", dpi=110)
    plt.close(fig)


def make_figures(out: Path, results: list[dict[str, Any]]) -> None:
    """Write the figures into ``out`` (fig7 only when the run has a tree method)."""
    fig3(out, results)
    fig4(out, results)
    fig4_snapshots(out, results)
    fig5(out, results)
    fig6(out, results)
    if any(r.get("tree") for r in results):
        fig7(out, results)
