"""The scaling study's heat map (``scaling.png``): from its rows, or from its committed table.

One success-rate heat map per policy (M herders down, N sheep across, the value written in each
cell), the policies in one line per kind (scripted on pymunk, scripted on the vector env,
tabular learners, deep learners), each titled by its name and what it is; a cell the study did
not run is grey, and the figure's legend says so beside the colour scale.

Every number the heat map shows is in the study's table (``docs/scaling.md``, written by
:func:`benchmarks.scaling.to_markdown`), so :func:`read_table` rebuilds the figure's rows and
settings from that file alone; ``python -m benchmarks.scaling --figure-from docs/scaling.md
--docs docs`` redraws ``docs/scaling.png`` without the study's raw rows.
"""

from __future__ import annotations

import argparse
import math
import re
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from benchmarks.deep_learners import DEEP
from benchmarks.scaling_vector import SCRIPTED, VECTOR_SUFFIX
from benchmarks.tabular_learners import DISTILLED, TABULAR

__all__ = ["DESCRIPTIONS", "KINDS", "NOT_RUN", "draw_heatmap", "read_table"]

NOT_RUN = "lightgrey"
"""The colour of a cell the study did not run."""

KINDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("scripted herders on the PettingZoo env (pymunk)", SCRIPTED),
    (
        "the same scripted herders on the vector env (numba)",
        tuple(p + VECTOR_SUFFIX for p in SCRIPTED),
    ),
    ("learned, tabular: one learner per herder, abstract actions", (*TABULAR, DISTILLED)),
    ("learned, deep: continuous actions", DEEP),
)
"""The lines of the figure: a title and the policies it holds, in order."""

DESCRIPTIONS = {
    "random": "uniform random actions",
    "drive-from-behind": "scripted driver",
    "strombom": "Strömbom's collect-and-drive",
    "aa-independent": "AA Q-learner (grid)",
    "aa-dtb-independent": "AA+DTB (decision tree)",
    DISTILLED: "AA distilled into CART trees",
    "ippo-benchmarl": "BenchMARL IPPO",
    "mappo-benchmarl": "BenchMARL MAPPO",
    "ippo-cleanrl": "CleanRL-style IPPO",
}
"""The second line of a panel's title: what the policy is."""

_CELL = re.compile(
    r"^(?P<rate>\d+\.\d+) \[(?P<low>\d+\.\d+), (?P<high>\d+\.\d+)\](?:, (?P<time>\d+\.\d+) s)?$"
)
_COMMAND = re.compile(r"Regenerate: `(python -m benchmarks\.scaling\b[^`]*)`")
_HEADER = "| M herders | N sheep |"


def _description(policy: str) -> str:
    base = policy.removesuffix(VECTOR_SUFFIX)
    return DESCRIPTIONS.get(base, "")


def _lines(policies: Sequence[str]) -> list[tuple[str, list[str]]]:
    """The asked-for policies in the figure's lines (:data:`KINDS`; others in a last line)."""
    lines = [(title, [p for p in members if p in policies]) for title, members in KINDS]
    known = {p for _, members in KINDS for p in members}
    lines.append(("other policies", [p for p in policies if p not in known]))
    return [(title, members) for title, members in lines if members]


def _grid(
    rows: Sequence[dict[str, Any]], policy: str, herders: Sequence[int], sheep: Sequence[int]
) -> np.ndarray:
    """The success rates of ``policy``, M down and N across; NaN where it did not run."""
    by_key = {(r["policy"], r["num_herders"], r["num_sheep"]): r for r in rows}
    return np.array(
        [
            [
                by_key[(policy, m, n)]["success_rate"] if (policy, m, n) in by_key else np.nan
                for n in sheep
            ]
            for m in herders
        ],
        dtype=np.float64,
    )


def draw_heatmap(
    rows: Sequence[dict[str, Any]],
    policies: Sequence[str],
    herders: Sequence[int],
    sheep: Sequence[int],
    episodes: int,
) -> Figure:
    """The heat maps of ``policies`` (module docstring) from the study's ``rows``."""
    lines = _lines(policies)
    cols = min(4, max(len(members) for _, members in lines))
    panel_lines = [
        (title if k == 0 else None, members[k : k + cols])
        for title, members in lines
        for k in range(0, len(members), cols)
    ]
    cmap = plt.get_cmap("viridis").with_extremes(bad=NOT_RUN)
    fig = plt.figure(
        figsize=(3.6 * cols + 0.6, 3.55 * len(panel_lines) + 1.3), layout="constrained"
    )
    subfigs = fig.subfigures(
        len(panel_lines) + 1, 1, height_ratios=[*[1.0] * len(panel_lines), 0.2]
    )
    for sub, (title, members) in zip(subfigs[:-1], panel_lines, strict=True):
        if title is not None:
            sub.suptitle(title, x=0.01, ha="left", fontsize=12, fontweight="bold")
        axes = sub.subplots(1, cols, squeeze=False)[0]
        for ax in axes[len(members) :]:
            ax.set_visible(False)
        for ax, policy in zip(axes, members, strict=False):
            grid = _grid(rows, policy, herders, sheep)
            ax.imshow(np.ma.masked_invalid(grid), vmin=0.0, vmax=1.0, cmap=cmap, origin="upper")
            for i, j in zip(*np.nonzero(~np.isnan(grid)), strict=True):
                value = grid[i, j]
                colour = "black" if value > 0.6 else "white"
                ax.text(j, i, f"{value:.2f}", ha="center", va="center", color=colour, fontsize=10)
            ax.set_xticks(range(len(sheep)), [str(n) for n in sheep], fontsize=10)
            ax.set_yticks(range(len(herders)), [str(m) for m in herders], fontsize=10)
            ax.set_xlabel("N sheep", fontsize=10)
            ax.set_ylabel("M herders", fontsize=10)
            description = _description(policy)
            ax.set_title(policy + (f"\n{description}" if description else ""), fontsize=11)
    key = subfigs[-1]
    bar_ax, legend_ax = key.subplots(1, 2, width_ratios=[3, 1])
    key.colorbar(
        ScalarMappable(Normalize(0.0, 1.0), plt.get_cmap("viridis")),
        cax=bar_ax,
        orientation="horizontal",
        label=f"success rate over {episodes} held-out starts per cell",
    )
    legend_ax.set_axis_off()
    legend_ax.legend(
        [Patch(facecolor=NOT_RUN, edgecolor="0.5")],
        ["grey: not run in that cell"],
        loc="center left",
        fontsize=10,
        frameon=False,
    )
    return fig


def _cell_row(policy: str, m: int, n: int, text: str, path: Path) -> dict[str, Any] | None:
    """One table cell as the figure's row (None for ``-``, a cell not run)."""
    text = text.strip()
    if text == "-":
        return None
    match = _CELL.match(text)
    if match is None:
        raise ValueError(
            f"{path}: the cell of {policy} at M = {m}, N = {n} reads {text!r}; expected "
            "'rate [low, high]', optionally ', time s', or '-'"
        )
    time = match["time"]
    return {
        "policy": policy,
        "num_herders": m,
        "num_sheep": n,
        "success_rate": float(match["rate"]),
        "success_ci": [float(match["low"]), float(match["high"])],
        "time_to_goal_s": float(time) if time is not None else math.nan,
    }


def _split(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def read_table(path: str | Path) -> tuple[list[dict[str, Any]], argparse.Namespace]:
    """The rows and settings of a table written by :func:`benchmarks.scaling.to_markdown`.

    Rows carry what the heat map and the table show: ``policy``, ``num_herders``,
    ``num_sheep``, ``success_rate``, ``success_ci`` and ``time_to_goal_s`` (NaN when no
    episode succeeded), at the table's precision; the settings are the table's ``Regenerate``
    command parsed by :func:`benchmarks.scaling.parse_args`.

    Raises:
        ValueError: the file has no table or no ``Regenerate`` command, a cell is not in the
            table's format, or a column or line is not one the command asks for.
    """
    from benchmarks.scaling import parse_args

    path = Path(path)
    text = path.read_text(encoding="utf-8")
    command = _COMMAND.search(text)
    if command is None:
        raise ValueError(f"{path} has no 'Regenerate: `python -m benchmarks.scaling ...`' line")
    words = shlex.split(command[1])[3:]
    try:
        args = parse_args(words)
    except SystemExit as error:
        raise ValueError(f"{path}: its Regenerate command does not parse ({words})") from error
    rows: list[dict[str, Any]] = []
    columns: list[str] | None = None
    tables = 0
    for line in text.splitlines():
        if line.startswith(_HEADER):
            columns = _split(line)[2:]
            tables += 1
            unknown = [p for p in columns if p not in args.policies]
            if unknown:
                raise ValueError(f"{path}: columns {unknown} are not in its command's --policies")
            continue
        if not line.startswith("|"):
            columns = None  # a table ends at its first line that is not a table line
            continue
        if columns is None:
            continue
        cells = _split(line)
        if set(cells[0]) <= set("-:"):
            continue  # the alignment line
        if len(cells) != len(columns) + 2:
            raise ValueError(
                f"{path}: {line!r} has {len(cells)} cells, expected {len(columns) + 2}"
            )
        m, n = int(cells[0]), int(cells[1])
        if m not in args.herders or n not in args.sheep:
            raise ValueError(f"{path}: line M = {m}, N = {n} is outside its command's cells")
        for policy, cell in zip(columns, cells[2:], strict=True):
            row = _cell_row(policy, m, n, cell, path)
            if row is not None:
                rows.append(row)
    if tables == 0:
        raise ValueError(f"{path} has no table starting with {_HEADER!r}")
    return rows, args
