"""The benchmarks' learning figures: what they draw, on small synthetic runs (no training).

Fig. 3-6 of the single-herder benchmark and docs/backends.png: curves start at their first full
window, a distilled method is a marker (not a curve over its teacher's), every figure keys its
colours and markers, and titles clear the panels above.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.patches import Wedge

from benchmarks import backends
from benchmarks.curves import curve_window, window_curve
from benchmarks.single_herder import figures
from benchmarks.single_herder.job import TRIAL_COLUMNS

PI = math.pi


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


# --- curves -----------------------------------------------------------------------------------


def test_a_window_curve_starts_at_its_first_full_window():
    trials, means = window_curve([1, 0, 0, 1, 1], 2)
    assert trials.tolist() == [2, 3, 4, 5]
    assert means.tolist() == [0.5, 0.0, 0.5, 1.0]
    trials, means = window_curve([1, 0, 1], 3)
    assert trials.tolist() == [3] and means.tolist() == pytest.approx([2 / 3])


@pytest.mark.parametrize("window", [0, 4, 2.5, True])
def test_a_window_outside_the_trials_is_refused(window):
    with pytest.raises(ValueError, match="window"):
        window_curve([1, 0, 1], window)


def test_the_curve_window_is_500_trials_or_a_quarter_of_a_short_run():
    assert curve_window(15_000) == 500
    assert curve_window(2_000) == 500
    assert curve_window(300) == 75
    assert curve_window(3) == 1
    with pytest.raises(ValueError, match="trials"):
        curve_window(0)


# --- a synthetic single-herder run ------------------------------------------------------------


def _write_trials(out: Path, series: dict[tuple[str, int], list[int]]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "trials.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(TRIAL_COLUMNS)
        for (method, seed), success in series.items():
            for t, s in enumerate(success):
                writer.writerow([method, seed, t, s, 100, 0.0, t + 1, "", "", ""])


def _tree() -> dict[str, Any]:
    """Three leaves: d2 < 3 (id 1), d2 >= 3 and theta < 0 (id 3), d2 >= 3 and theta >= 0 (4)."""
    full_lo, full_hi = [0.0, 0.0, -PI], [6.4, 6.4, PI]

    def node(i: int, kind: str, lo: list[float], hi: list[float]) -> dict[str, Any]:
        return {"id": i, "kind": kind, "low": lo, "high": hi}

    return {
        "nodes": [
            node(0, "split", full_lo, full_hi),
            node(1, "leaf", full_lo, [6.4, 3.0, PI]),
            node(2, "split", [0.0, 3.0, -PI], full_hi),
            node(3, "leaf", [0.0, 3.0, -PI], [6.4, 6.4, 0.0]),
            node(4, "leaf", [0.0, 3.0, 0.0], full_hi),
        ]
    }


def _cases() -> list[dict[str, Any]]:
    steps = 5
    line = np.linspace(0.0, 1.0, steps)
    return [
        {
            "case": k,
            "description": f"start number {k}, a description long enough to wrap in two lines",
            "success": k % 2 == 0,
            "time_s": 4.5,
            "herder": np.column_stack([line, 3.0 - line]).tolist(),
            "com": np.column_stack([line * 0.5, 1.5 - line]).tolist(),
            "features": np.column_stack([line + 1, 4.0 - line * 2, line - 0.5]).tolist(),
            "state": [4, 4, 3, 1, 1],
        }
        for k in range(1, 7)
    ]


def _results() -> list[dict[str, Any]]:
    """Two AA+DTB jobs (their tree split in trials 10 and 20), and AA and AA:distilled."""
    leaves = [[n["low"], n["high"]] for n in _tree()["nodes"] if n["kind"] == "leaf"]
    snaps = [
        {"trial": 9, "leaves": [[[0.0, 0.0, -PI], [6.4, 6.4, PI]]]},
        {"trial": 19, "leaves": leaves},
    ]
    tree = {
        "method": "AA+DTB",
        "seed": 0,
        "split_trials": [9, 19],
        "snapshots": snaps,
        "tree": _tree(),
        "cases": _cases(),
    }
    plain = [
        {"method": m, "seed": s, "split_trials": [], "tree": None, "cases": _cases()}
        for m in ("AA", "AA:distilled")
        for s in (0, 1)
    ]
    return [tree, {**tree, "seed": 1}, *plain]


def _run(tmp_path: Path, trials: int) -> Path:
    rng = np.random.default_rng(0)
    series = {}
    for seed in (0, 1):
        aa = (rng.random(trials) < np.linspace(0.2, 0.9, trials)).astype(int).tolist()
        series[("AA", seed)] = aa
        series[("AA:distilled", seed)] = aa  # the distilled job repeats its teacher's rows
        series[("AA+DTB", seed)] = (rng.random(trials) < 0.4).astype(int).tolist()
    _write_trials(tmp_path, series)
    return tmp_path


def _lines(ax: Any, label: str) -> list[Any]:
    """The lines of ``ax`` labelled ``label``, or starting with it if it ends in ``*``."""
    if label.endswith("*"):
        return [ln for ln in ax.get_lines() if ln.get_label().startswith(label[:-1])]
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


def _legend_texts(fig: Any) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


# --- Fig. 3 -----------------------------------------------------------------------------------


def test_fig3_curves_start_at_the_first_full_window_and_say_so(tmp_path):
    out = _run(tmp_path, 2_000)
    fig = figures.draw_fig3(out, _results())
    success, states = fig.axes[:2]
    (aa,) = _lines(success, "AA")
    x = aa.get_xdata()
    assert x[0] == 500 and x[-1] == 2_000 and len(x) == 1_501
    assert "500-trial window" in success.get_ylabel()
    assert "start at trial 500" in success.get_title()
    # distinct states are a count, not a window: from trial 1
    (aa_states,) = _lines(states, "AA")
    assert aa_states.get_xdata()[0] == 1


def test_fig3_short_run_uses_a_quarter_of_its_trials(tmp_path):
    out = _run(tmp_path, 300)
    success = figures.draw_fig3(out, _results()).axes[0]
    (aa,) = _lines(success, "AA")
    assert aa.get_xdata()[0] == 75 and "75-trial window" in success.get_ylabel()
    assert "500" not in success.get_ylabel()


def test_fig3_draws_the_distilled_method_as_one_marker_on_its_teachers_curve(tmp_path):
    out = _run(tmp_path, 800)
    fig = figures.draw_fig3(out, _results())
    success = fig.axes[0]
    (aa,) = _lines(success, "AA")
    (distilled,) = _lines(success, "AA:distilled*")
    assert len(distilled.get_xdata()) == 1 and distilled.get_linestyle() == "None"
    assert distilled.get_marker() == "*"
    assert distilled.get_xdata()[0] == 800
    assert distilled.get_ydata()[0] == pytest.approx(aa.get_ydata()[-1])
    assert "no curve of its own" in distilled.get_label()
    labels = _legend_texts(fig)
    assert labels[:2] == ["AA", "AA:distilled: AA distilled after\ntrial 800 (no curve of its own)"]
    assert "AA+DTB" in labels and "AA+DTB splits (seed 0)" in labels
    # the split ticks sit at the (1-based) trials where the tree split
    (ticks,) = _lines(success, "AA+DTB splits*")
    assert ticks.get_xdata().tolist() == [10, 20]


def test_fig3_a_distilled_method_without_its_teacher_keeps_its_curve(tmp_path):
    rng = np.random.default_rng(1)
    _write_trials(tmp_path, {("AA:distilled", 0): (rng.random(40) < 0.5).astype(int).tolist()})
    fig = figures.draw_fig3(tmp_path, [{"method": "AA:distilled", "seed": 0, "split_trials": []}])
    (curve,) = _lines(fig.axes[0], "AA:distilled*")
    assert len(curve.get_xdata()) == 40 - 10 + 1 and "AA's training" in curve.get_label()


# --- Fig. 4 -----------------------------------------------------------------------------------


def _extent(artist: Any, fig: Any) -> Any:
    return artist.get_window_extent(fig.canvas.get_renderer())


def test_fig4_title_clears_the_wheel_title_and_the_colours_have_a_key():
    fig = figures.draw_fig4(_results())
    fig.canvas.draw()
    wheel = fig.axes[0]
    assert not _extent(fig._suptitle, fig).overlaps(_extent(wheel.title, fig))
    texts = [t.get_text() for t in fig.texts]
    assert any("Each wedge is one leaf" in t and "colours" in t.lower() for t in texts)
    guides = [t.get_text() for t in wheel.texts]
    assert {"d2 = 2 m", "d2 = 4 m", "d2 = 6 m", "θ = 0", "θ = π/2"} <= set(guides)
    # the final wheel colours each leaf by its state id, as Fig. 5 colours the herder's path
    wedges = [p for p in wheel.patches if isinstance(p, Wedge)]
    expected = [figures.leaf_colour(i)[:3] for i in (1, 3, 4)]
    np.testing.assert_allclose([w.get_facecolor()[:3] for w in wedges], expected)


def test_fig4_snapshot_labels_are_legible():
    wheel = figures.draw_fig4(_results())
    every = figures.draw_fig4_snapshots(_results())
    for axes, dpi in ((wheel.axes[1:], figures.DPI), (every.axes, figures.SNAPSHOTS_DPI)):
        titles = [ax.title for ax in axes if ax.title.get_text()]
        assert [t.get_text() for t in titles] == ["trial 10\n1 leaves", "trial 20\n3 leaves"]
        assert all(t.get_fontsize() * dpi / 72 >= 10 for t in titles)  # >= 10 px tall


# --- Fig. 5 and 6 -----------------------------------------------------------------------------


def _no_title_overlaps_a_panel(fig: Any) -> bool:
    fig.canvas.draw()
    axes = [ax for ax in fig.axes if ax.get_visible()]
    return not any(
        _extent(a.title, fig).overlaps(_extent(b, fig)) for a in axes for b in axes if a is not b
    )


def test_fig5_keys_its_markers_and_colours_and_its_titles_clear_the_panels():
    fig = figures.draw_fig5(_results())
    assert _no_title_overlaps_a_panel(fig)
    labels = _legend_texts(fig)
    assert labels[0].startswith("herder path, coloured by its state")
    assert {"herder start", "COM start", "goal", "flock centre of mass (COM) path"} <= set(labels)
    (dots,) = [c for c in fig.axes[0].collections if isinstance(c, PathCollection)]
    expected = [figures.leaf_colour(s) for s in (4, 4, 3, 1, 1)]
    np.testing.assert_allclose(dots.get_facecolors(), expected)
    assert fig.axes[3].get_title().startswith("case 4: goal in 4.5 s\nstart number 4")


def test_fig6_keys_start_end_and_leaves_and_its_titles_clear_the_panels():
    fig = figures.draw_fig6(_results())
    assert _no_title_overlaps_a_panel(fig)
    labels = _legend_texts(fig)
    assert labels[:3] == ["state path (d2 radial, theta angular)", "start", "end"]
    assert labels[3].startswith("leaves of AA+DTB's final tree")
    start = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "o"]
    assert len(start) == 1 and start[0].get_xdata()[0] == pytest.approx(4.0 * math.cos(-0.5))


def test_make_figures_writes_every_figure(tmp_path):
    out = _run(tmp_path, 120)
    results = _results()
    for r in results:
        r["representation"] = {"leaves": 3}
        r["evaluation"] = {"held_out_unconstrained": {"success_rate": 0.5}}
    figures.make_figures(out, results)
    for name in (
        "fig3_learning",
        "fig4_colorwheel",
        "fig4_snapshots",
        "fig5_trajectories",
        "fig6_state_trajectories",
        "fig7_compactness",
    ):
        height, width = plt.imread(out / f"{name}.png").shape[:2]
        assert width >= 700 and height >= 200, name


# --- docs/backends.png ------------------------------------------------------------------------


def test_backends_curves_start_at_the_first_full_window(tmp_path):
    rng = np.random.default_rng(2)
    for backend in backends.BACKENDS:
        series = {
            (m, s): (rng.random(200) < 0.5).astype(int).tolist()
            for m in ("CA", "AA")
            for s in (0, 1, 2)
        }
        _write_trials(tmp_path / backend, series)
    fig = backends.draw(tmp_path, ["CA", "AA"], 50)
    for ax in fig.axes:
        lines = ax.get_lines()
        assert [ln.get_label() for ln in lines] == [
            "pymunk (mean over seeds)",
            "vector (mean over seeds)",
        ]
        assert all(ln.get_xdata()[0] == 50 and ln.get_xdata()[-1] == 200 for ln in lines)
    assert "50-trial window" in fig.axes[0].get_ylabel()
    assert "start at trial 50" in fig._suptitle.get_text()
    assert (
        backends.main(
            [
                "--figure-only",
                "--out",
                str(tmp_path),
                "--methods",
                "CA",
                "AA",
                "--window",
                "50",
                "--trials",
                "200",
                "--at",
                "100",
                "--docs",
                str(tmp_path / "docs"),
            ]
        )
        == 0
    )
    assert plt.imread(tmp_path / "docs" / "backends.png").shape[1] > 500
