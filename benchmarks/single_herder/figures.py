"""Fig. 3-6 of the paper from a run folder's trials and job results (matplotlib, PNG)."""

from __future__ import annotations

import csv
import math
import textwrap
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Wedge

from benchmarks.curves import curve_window, window_curve, window_label

from .methods import METHODS
from .report import eval_set

__all__ = [
    "draw_fig3",
    "draw_fig4",
    "draw_fig4_snapshots",
    "draw_fig5",
    "draw_fig6",
    "leaf_colour",
    "make_figures",
    "read_trials",
]

WINDOW = 500
"""The paper's moving window of training success, in trials (a shorter run uses a quarter of
its trials: :func:`benchmarks.curves.curve_window`)."""
DPI = 110
SNAPSHOTS_DPI = 100
"""Resolution of the PNGs (fig4_snapshots.png: one panel per split, up to ~100 panels)."""
D2_MAX = 6.4
GOAL = (0.0, -2.8)
LEAF_COLOURS = 20
"""Leaves cycle through tab20's colours: a leaf (state id ``s``) is colour ``s % 20`` in the
colourwheels of Fig. 4 and 6 and along the herder's path in Fig. 5."""
WHEEL_KEY = (
    "Each wedge is one leaf (state) of the tree at its d2 range (radius: the flock's distance "
    "to the goal, 0 to 6.4 m) and theta range (angle, counter-clockwise from the right: the "
    "signed angle from goal-herder to goal-flock); leaves that differ only in d1 overlap. "
    "Colours only tell leaves apart ({n} colours, repeating by state id)."
)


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


def _save(fig: Figure, path: Path, dpi: int) -> None:
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _mean_band(
    ax: Any, x: np.ndarray, values: np.ndarray, colour: str, label: str, band: str
) -> None:
    """The mean over seeds (rows of ``values``) and, with two seeds or more, a band: ``"ci"``,
    the mean's 95% normal interval, or ``"range"``, the seeds' min to max (for a log axis,
    where an interval reaching below zero cannot be drawn)."""
    mean = values.mean(axis=0)
    ax.plot(x, mean, color=colour, label=label)
    if values.shape[0] < 2:
        return
    if band == "ci":
        half = 1.96 * values.std(axis=0, ddof=1) / math.sqrt(values.shape[0])
        low, high = mean - half, mean + half
    else:
        low, high = values.min(axis=0), values.max(axis=0)
    ax.fill_between(x, low, high, color=colour, alpha=0.2, lw=0)


def _teacher(method: str) -> str | None:
    """The method a distilled method was distilled from (None for a trained method)."""
    known = METHODS.get(method)
    return None if known is None else known.teacher


def draw_fig3(out: Path, results: list[dict[str, Any]]) -> Figure:
    """Fig. 3: training success (moving window, from its first full window) and distinct
    states against trials, mean and 95% band over seeds; tree methods' splits as ticks.

    A distilled method trains nothing of its own (its rows repeat its teacher's training), so
    when its teacher is in the run it is one marker at the last trial, on the teacher's curve,
    instead of a second curve hiding the teacher's.
    """
    data = read_trials(out)
    trials = min(len(s["success"]) for seeds in data.values() for s in seeds.values())
    window = curve_window(trials, WINDOW)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7.2), sharex=True, layout="constrained")
    rug = 0
    for k, (method, seeds) in enumerate(data.items()):
        colour = f"C{k}"
        teacher = _teacher(method)
        success = np.array([window_curve(s["success"][:trials], window)[1] for s in seeds.values()])
        x = np.arange(window, trials + 1)
        states = np.array([s["states"][:trials] for s in seeds.values()])
        if teacher is not None and teacher in data:
            label = f"{method}: {teacher} distilled after\ntrial {trials:,} (no curve of its own)"
            star = {"color": colour, "ms": 13, "mec": "black", "mew": 0.6, "ls": "none"}
            ax1.plot([trials], [success.mean(axis=0)[-1]], "*", zorder=5, clip_on=False,
                     label=label, **star)  # fmt: skip
            ax2.plot([trials], [states.mean(axis=0)[-1]], "*", zorder=5, clip_on=False, **star)
            continue
        label = method if teacher is None else f"{method} ({teacher}'s training, then distilled)"
        _mean_band(ax1, x, success, colour, label, "ci")
        _mean_band(ax2, np.arange(1, trials + 1), states, colour, label, "range")
        first = next((r for r in results if r["method"] == method and r["split_trials"]), None)
        if first is not None:
            t = np.asarray(first["split_trials"]) + 1
            ax1.plot(
                t,
                np.full(t.size, 0.025 + 0.04 * rug),
                "|",
                color=colour,
                ms=7,
                transform=ax1.get_xaxis_transform(),
                label=f"{method} splits (seed {first['seed']})",
            )
            rug += 1
    ax1.set_ylabel(f"training success\n(moving {window:,}-trial window)")
    ax1.set_ylim(0, 1.02)
    ax1.set_xlim(0, trials * 1.02)
    ax1.set_title(
        f"training success, mean and 95% band over seeds; {window_label(window)}", fontsize=9
    )
    ax2.set_yscale("log")
    ax2.set_ylabel("distinct states visited")
    ax2.set_xlabel("trial")
    ax2.set_title("distinct states visited, mean and range over seeds", fontsize=9)
    handles, labels = ax1.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)
    fig.suptitle("Fig. 3: learning")
    return fig


def fig3(out: Path, results: list[dict[str, Any]]) -> None:
    """Write ``fig3_learning.png`` (:func:`draw_fig3`)."""
    _save(draw_fig3(out, results), out / "fig3_learning.png", DPI)


def _tree_result(results: list[dict[str, Any]]) -> dict[str, Any] | None:
    trees = [r for r in results if r.get("tree")]
    literal = [r for r in trees if r["method"] == "AA+DTB"]
    return (literal or trees or [None])[0]


def _leaves(tree: dict[str, Any]) -> tuple[list[list[list[float]]], list[int]]:
    """A result's tree as its leaves' ``[low, high]`` boxes and their state ids."""
    leaves = [n for n in tree["nodes"] if n["kind"] == "leaf"]
    return [[n["low"], n["high"]] for n in leaves], [int(n["id"]) for n in leaves]


def leaf_colour(state: int) -> tuple[float, float, float, float]:
    """The colour of state id ``state`` in every figure (:data:`LEAF_COLOURS`)."""
    return plt.get_cmap("tab20")(int(state) % LEAF_COLOURS)


def _draw_wheel(
    ax: Any,
    boxes: list[list[list[float]]],
    ids: list[int] | None = None,
    guides: bool = False,
) -> None:
    """Leaves as wedges in (d2 radial, theta angular), leaf ``k`` coloured by ``ids[k]`` (its
    state id; default ``k``); leaves that differ only in d1 overlap. ``guides`` draws the d2
    rings and theta directions, labelled."""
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
                color=leaf_colour(k if ids is None else ids[k]),
                alpha=0.55,
                lw=0.3,
                ec="white",
            )
        )
    reach = D2_MAX
    if guides:
        for r in (2.0, 4.0, 6.0):
            ax.add_patch(Circle((0, 0), r, fill=False, ls=":", lw=0.8, color="0.25"))
            a = math.radians(112)
            ax.text(
                r * math.cos(a),
                r * math.sin(a),
                f"d2 = {r:g} m",
                fontsize=7,
                ha="center",
                va="center",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
            )
        for deg, text in ((0, "θ = 0"), (90, "θ = π/2"), (180, "θ = ±π"), (-90, "θ = -π/2")):
            a = math.radians(deg)
            ax.plot([0, D2_MAX * math.cos(a)], [0, D2_MAX * math.sin(a)], ls=":", lw=0.6, c="0.4")
            ax.text(
                (D2_MAX + 0.3) * math.cos(a),
                (D2_MAX + 0.3) * math.sin(a),
                text,
                fontsize=8,
                ha={0: "left", 180: "right"}.get(deg, "center"),
                va={90: "bottom", -90: "top"}.get(deg, "center"),
            )
        reach = D2_MAX * 1.3
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _snapshot_title(snap: dict[str, Any]) -> str:
    return f"trial {snap['trial'] + 1:,}\n{len(snap['leaves'])} leaves"


def draw_fig4(results: list[dict[str, Any]]) -> Figure:
    """Fig. 4: the final partition of the plotted tree as the paper's colourwheel (with d2 and
    theta guides and a key), and up to 12 snapshots taken at its splits."""
    tree = _tree_result(results)
    fig = plt.figure(figsize=(11, 6.4))
    fig.suptitle("Fig. 4: DTB state representation (colourwheel)", y=0.985)
    if tree is None:
        fig.text(0.5, 0.5, "no tree method in this run", ha="center")
        return fig
    snaps = tree["snapshots"]
    pick = (
        np.unique(np.linspace(0, len(snaps) - 1, min(len(snaps), 12)).astype(int)) if snaps else []
    )
    boxes, ids = _leaves(tree["tree"])
    ax = fig.add_axes((0.01, 0.13, 0.44, 0.74))
    _draw_wheel(ax, boxes, ids, guides=True)
    ax.set_title(f"{tree['method']} seed {tree['seed']}, final: {len(boxes)} leaves", fontsize=10)
    ax.set_axis_off()
    for j, idx in enumerate(pick):
        sub = fig.add_axes((0.48 + (j % 4) * 0.13, 0.635 - (j // 4) * 0.245, 0.115, 0.175))
        _draw_wheel(sub, snaps[idx]["leaves"])
        sub.set_title(_snapshot_title(snaps[idx]), fontsize=8, linespacing=1.0)
    if len(pick):
        fig.text(
            0.735,
            0.885,
            f"after {len(pick)} of the {len(snaps)} trials in which it split "
            "(all of them: fig4_snapshots.png)",
            ha="center",
            fontsize=9,
        )
    fig.text(
        0.5,
        0.015,
        "\n".join(textwrap.wrap(WHEEL_KEY.format(n=LEAF_COLOURS), 150)),
        ha="center",
        va="bottom",
        fontsize=8,
    )
    return fig


def fig4(out: Path, results: list[dict[str, Any]]) -> None:
    """Write ``fig4_colorwheel.png`` (:func:`draw_fig4`)."""
    _save(draw_fig4(results), out / "fig4_colorwheel.png", DPI)


def draw_fig4_snapshots(results: list[dict[str, Any]]) -> Figure:
    """Every split of the plotted tree as a small colourwheel (Fig. 4 shows a selection)."""
    tree = _tree_result(results)
    snaps = tree["snapshots"] if tree is not None else []
    columns = 10
    rows = max(1, math.ceil(len(snaps) / columns))
    fig, axes = plt.subplots(
        rows, columns, figsize=(columns * 1.25, rows * 1.55 + 0.9), squeeze=False
    )
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, snap in zip(axes.ravel(), snaps, strict=False):
        ax.set_axis_on()
        _draw_wheel(ax, snap["leaves"])
        ax.set_title(_snapshot_title(snap), fontsize=8, linespacing=1.0)
    title = (
        "no tree method in this run"
        if tree is None
        else (
            f"{tree['method']} seed {tree['seed']}: the partition after each of the "
            f"{len(snaps)} trials in which it split (d2 radial, theta angular; colours tell "
            "leaves apart)"
        )
    )
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def fig4_snapshots(out: Path, results: list[dict[str, Any]]) -> None:
    """Write ``fig4_snapshots.png`` (:func:`draw_fig4_snapshots`)."""
    _save(draw_fig4_snapshots(results), out / "fig4_snapshots.png", SNAPSHOTS_DPI)


def _case_result(results: list[dict[str, Any]]) -> dict[str, Any]:
    return _tree_result(results) or results[0]


def _case_title(case: dict[str, Any], outcome: str | None = None) -> str:
    head = f"case {case['case']}" + (f": {outcome}" if outcome else "")
    return "\n".join([head, *textwrap.wrap(case.get("description", ""), 40)])


def draw_fig5(results: list[dict[str, Any]]) -> Figure:
    """Fig. 5: herder and COM paths of the greedy policy on the six cases, the herder's path
    coloured by the state it is in (the colours of Fig. 4 and 6), with a legend."""
    run = _case_result(results)
    fig, axes = plt.subplots(2, 3, figsize=(10.5, 8.6), layout="constrained")
    fig.get_layout_engine().set(h_pad=0.12)  # a gap between a title and the panel above
    for ax, case in zip(axes.ravel(), run["cases"], strict=True):
        herder = np.asarray(case["herder"])
        com = np.asarray(case["com"])
        states = np.asarray(case["state"])
        ax.add_patch(Circle((0, 0), 3.5, fill=False, color="black", lw=0.8))
        ax.scatter(herder[:, 0], herder[:, 1], c=[leaf_colour(s) for s in states], s=3)
        ax.plot(com[:, 0], com[:, 1], color="black", lw=1)
        ax.plot(*GOAL, "s", color="tab:green", ms=8)
        ax.plot(*com[0], "^", color="black", ms=7)
        ax.plot(*herder[0], "o", color="black", ms=6, mfc="none")
        outcome = f"goal in {case['time_s']:.1f} s" if case["success"] else "failed"
        ax.set_title(_case_title(case, outcome), fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-3.6, 3.6)
        ax.set_ylim(-3.6, 3.6)
        ax.set_xticks([])
        ax.set_yticks([])
    tree = bool(run.get("tree"))
    dots = tuple(
        Line2D([], [], marker="o", ls="none", ms=5, color=leaf_colour(s)) for s in (0, 2, 4)
    )
    path = "herder path, coloured by its state" + (
        " (leaf; colours as in Fig. 4 and 6)" if tree else f" ({LEAF_COLOURS} colours, repeating)"
    )
    handles = [
        dots,
        Line2D([], [], color="black", lw=1),
        Line2D([], [], marker="o", ls="none", color="black", mfc="none", ms=6),
        Line2D([], [], marker="^", ls="none", color="black", ms=7),
        Line2D([], [], marker="s", ls="none", color="tab:green", ms=8),
        Line2D([], [], color="black", lw=0.8),
    ]
    labels = [
        path,
        "flock centre of mass (COM) path",
        "herder start",
        "COM start",
        "goal",
        "arena wall",
    ]
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=3,
        fontsize=9,
        frameon=False,
        handler_map={tuple: HandlerTuple(ndivide=None)},
    )
    fig.suptitle(f"Fig. 5: greedy {run['method']} (seed {run['seed']}) on the six cases")
    return fig


def fig5(out: Path, results: list[dict[str, Any]]) -> None:
    """Write ``fig5_trajectories.png`` (:func:`draw_fig5`)."""
    _save(draw_fig5(results), out / "fig5_trajectories.png", DPI)


def draw_fig6(results: list[dict[str, Any]]) -> Figure:
    """Fig. 6: the six cases as paths in (d2, theta) on the final tree's colourwheel."""
    run = _case_result(results)
    fig, axes = plt.subplots(2, 3, figsize=(10.5, 8.4), layout="constrained")
    fig.get_layout_engine().set(h_pad=0.12)  # a gap between a title and the panel above
    boxes, ids = _leaves(run["tree"]) if run.get("tree") else ([], [])
    for ax, case in zip(axes.ravel(), run["cases"], strict=True):
        _draw_wheel(ax, boxes, ids)
        f = np.asarray(case["features"])
        x, y = f[:, 1] * np.cos(f[:, 2]), f[:, 1] * np.sin(f[:, 2])
        ax.plot(x, y, color="black", lw=1)
        ax.plot(x[0], y[0], "o", color="black", ms=5)
        ax.plot(x[-1], y[-1], "x", color="red", ms=7, mew=1.5)
        ax.set_title(_case_title(case), fontsize=9)
    handles = [
        Line2D([], [], color="black", lw=1),
        Line2D([], [], marker="o", ls="none", color="black", ms=5),
        Line2D([], [], marker="x", ls="none", color="red", ms=7, mew=1.5),
    ]
    labels = ["state path (d2 radial, theta angular)", "start", "end"]
    if boxes:
        handles.append(Patch(color=leaf_colour(0), alpha=0.55))
        labels.append(f"leaves of {run['method']}'s final tree (colours as in Fig. 4 and 5)")
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(f"Fig. 6: state trajectories of greedy {run['method']} (seed {run['seed']})")
    return fig


def fig6(out: Path, results: list[dict[str, Any]]) -> None:
    """Write ``fig6_state_trajectories.png`` (:func:`draw_fig6`)."""
    _save(draw_fig6(results), out / "fig6_state_trajectories.png", DPI)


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
