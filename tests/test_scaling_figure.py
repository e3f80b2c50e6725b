"""The scaling heat map (docs/scaling.png): grey cells are cells not run and the figure says
so, and the committed table holds every number the map shows (read back to the same rows)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _scaling_rows(args: Any) -> list[dict[str, Any]]:
    """Rows as the study writes them, some cells not run, one without a success."""
    rng = np.random.default_rng(3)
    rows = []
    for policy in args.policies:
        for m in args.herders:
            for n in args.sheep:
                if policy == "aa-independent" and m == 2:
                    continue  # not run in that cell: grey
                rate = float(rng.integers(0, 51)) / 50
                low, high = max(0.0, rate - rng.random() / 5), min(1.0, rate + rng.random() / 5)
                rows.append(
                    {
                        "policy": policy,
                        "num_herders": m,
                        "num_sheep": n,
                        "success_rate": rate,
                        "success_ci": [low, high],
                        "time_to_goal_s": math.nan if rate == 0 else float(rng.uniform(3, 19)),
                        "training_env_steps": 4096,
                        "seed_success_rates": [rate, rate],
                        "seeds": [0, 1],
                    }
                )
    rows[0]["success_rate"], rows[0]["success_ci"], rows[0]["time_to_goal_s"] = (
        0.0,
        [0.0, 0.07],
        math.nan,
    )
    return rows


def _scaling_args(tmp_path: Path) -> Any:
    from benchmarks.scaling import parse_args

    cells = ["--herders", "1", "2", "--sheep", "5", "10", "--episodes", "30"]
    policies = ["random", "drive-from-behind@vector", "aa-independent", "ippo-benchmarl"]
    learned = ["--learn-herders", "1", "--learn-sheep", "5", "10", "--learn-seeds", "0", "1"]
    deep = ["--deep-herders", "1", "2", "--deep-sheep", "5", "10"]
    return parse_args([*cells, "--out", str(tmp_path), "--policies", *policies, *learned, *deep])


def test_the_scaling_table_parses_back_to_its_rows(tmp_path):
    from benchmarks.scaling import to_markdown
    from benchmarks.scaling_figure import read_table

    args = _scaling_args(tmp_path)
    rows = _scaling_rows(args)
    table = tmp_path / "scaling.md"
    table.write_text(to_markdown(rows, args))
    parsed, parsed_args = read_table(table)
    for name in ("herders", "sheep", "episodes", "policies", "seed", "max_cycles"):
        assert getattr(parsed_args, name) == getattr(args, name), name
    key = lambda r: (r["policy"], r["num_herders"], r["num_sheep"])  # noqa: E731
    assert sorted(map(key, parsed)) == sorted(map(key, rows))
    by_key = {key(r): r for r in parsed}
    for row in rows:
        back = by_key[key(row)]
        assert back["success_rate"] == round(row["success_rate"], 2)
        assert back["success_ci"] == [round(v, 2) for v in row["success_ci"]]
        if math.isnan(row["time_to_goal_s"]):
            assert math.isnan(back["time_to_goal_s"])
        else:
            assert back["time_to_goal_s"] == round(row["time_to_goal_s"], 1)


def test_the_committed_scaling_table_parses():
    from benchmarks.scaling_figure import read_table

    rows, args = read_table(Path(__file__).resolve().parents[1] / "docs" / "scaling.md")
    assert {r["policy"] for r in rows} == set(args.policies)
    # every cell a policy ran is in [0, 1] within its interval
    assert all(r["success_ci"][0] <= r["success_rate"] <= r["success_ci"][1] for r in rows)


def test_a_damaged_scaling_table_is_refused_naming_the_cell(tmp_path):
    from benchmarks.scaling import to_markdown
    from benchmarks.scaling_figure import read_table

    args = _scaling_args(tmp_path)
    text = to_markdown(_scaling_rows(args), args)
    table = tmp_path / "scaling.md"
    table.write_text(text.replace("| 1 | 5 | 0.00 [0.00, 0.07] |", "| 1 | 5 | zero |", 1))
    with pytest.raises(ValueError, match="random at M = 1, N = 5 reads 'zero'"):
        read_table(table)
    table.write_text(text.split("Regenerate")[0])
    with pytest.raises(ValueError, match="no 'Regenerate"):
        read_table(table)


def test_the_scaling_heat_map_greys_cells_not_run_and_says_so(tmp_path):
    from benchmarks.scaling import main, plot, to_markdown
    from benchmarks.scaling_figure import NOT_RUN, draw_heatmap

    args = _scaling_args(tmp_path)
    rows = _scaling_rows(args)
    fig = draw_heatmap(rows, args.policies, args.herders, args.sheep, args.episodes)
    panels = {ax.get_title().split("\n")[0]: ax for ax in fig.axes if ax.images}
    assert list(panels) == args.policies
    aa = panels["aa-independent"].images[0]
    assert aa.get_array().mask.tolist() == [[False, False], [True, True]]  # M = 2: not run
    assert matplotlib.colors.same_color(aa.cmap.get_bad(), NOT_RUN)
    grid = panels["random"].images[0].get_array()
    drawn = {
        (m, n): grid[i, j] for i, m in enumerate(args.herders) for j, n in enumerate(args.sheep)
    }
    expected = {
        (r["num_herders"], r["num_sheep"]): r["success_rate"]
        for r in rows
        if r["policy"] == "random"
    }
    assert drawn == expected
    legend = [ax.get_legend() for sub in fig.subfigs for ax in sub.axes if ax.get_legend()]
    assert [t.get_text() for t in legend[0].get_texts()] == ["grey: not run in that cell"]
    assert matplotlib.colors.same_color(legend[0].get_patches()[0].get_facecolor(), NOT_RUN)
    # one line per kind of policy, titled
    titles = [sub._suptitle.get_text() for sub in fig.subfigs if sub._suptitle is not None]
    assert [t.split(" ")[0] for t in titles] == ["scripted", "the", "learned,", "learned,"]
    # the CLI redraws it from a written table alone, pixel for pixel as from the rows (every
    # rate here has two decimals, as the table prints them)
    (tmp_path / "scaling.md").write_text(to_markdown(rows, args))
    main(["--figure-from", str(tmp_path / "scaling.md"), "--docs", str(tmp_path / "docs")])
    plot(rows, args, tmp_path / "from_rows.png")
    from_table = plt.imread(tmp_path / "docs" / "scaling.png")
    assert from_table.shape[1] > 400
    np.testing.assert_array_equal(from_table, plt.imread(tmp_path / "from_rows.png"))
