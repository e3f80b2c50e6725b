"""benchmarks.before_after: published quantities before and after a change, side by side."""

import json

import pytest

from benchmarks import before_after, scaling
from benchmarks.backends import fmt_ci
from benchmarks.single_herder.__main__ import main as single_herder


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two identical tiny single-herder runs and one with other seeds."""
    root = tmp_path_factory.mktemp("runs")
    flags = ["--methods", "AA", "--trials", "60", "--set", "eval_episodes=4", "--no-progress"]
    flags += ["--backend", "vector", "--workers", "1"]
    for name, seeds in (("a", ["0", "1"]), ("b", ["0", "1"]), ("c", ["0", "2"])):
        assert single_herder([*flags, "--seeds", *seeds, "--out", str(root / name)]) == 0
    return root


def test_two_runs_of_one_seed_list_agree_to_the_digit(runs):
    rows = before_after.single_herder_rows(runs / "a", runs / "b", at=(30, 50), window=20)
    assert [r["quantity"] for r in rows] == [
        "train success @30",
        "train success @50",
        "last 20 trials",
        "greedy held-out constrained",
        "greedy held-out unconstrained",
    ]
    assert all(r["before"] == r["after"] and r["agree"] for r in rows)
    text = before_after.to_markdown("t", rows, None, "cmd")
    assert "5 of 5 quantities have overlapping intervals." in text
    with pytest.raises(ValueError, match="runs of different seeds"):
        before_after.single_herder_rows(runs / "a", runs / "c")
    with pytest.raises(ValueError, match="no config"):
        before_after.single_herder_rows(runs / "a", runs)


def test_a_published_backends_table_stands_in_for_a_lost_before_run(runs, tmp_path):
    """The before side read from a published backends.md (its vector column): a table written
    from run a, read against run b (the same seeds), agrees to its three decimals; a table
    without the quantity is refused by name."""
    rows = before_after.single_herder_rows(runs / "a", runs / "b", at=(30, 50), window=20)
    table = tmp_path / "backends.md"
    lines = [
        "| method | quantity | pymunk [95% CI] | vector [95% CI] | CIs overlap |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['method']} | {r['quantity']} | 0.1 [0.0, 0.2] | {fmt_ci(r['before'])} | yes |"
        for r in rows
    ]
    table.write_text("\n".join(lines) + "\n")
    again = before_after.single_herder_rows(table, runs / "b", at=(30, 50), window=20)
    assert [r["quantity"] for r in again] == [r["quantity"] for r in rows]
    for old, new in zip(rows, again, strict=True):
        assert new["agree"]
        assert new["before"] == [round(v, 3) for v in old["before"]]
        assert new["after"] == old["after"]
    table.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(ValueError, match="has no row for AA 'greedy held-out unconstrained'"):
        before_after.single_herder_rows(table, runs / "b", at=(30, 50), window=20)


def test_a_rerun_scaling_cell_is_set_beside_its_published_row(tmp_path, capsys):
    out = tmp_path / "scaling"
    scaling.main(
        [
            "--herders",
            "1",
            "--sheep",
            "5",
            "--episodes",
            "3",
            "--max-cycles",
            "20",
            "--policies",
            "random",
            "--out",
            str(out),
        ]
    )
    cells = out / "cells.jsonl"
    rows = before_after.scaling_rows(out / "scaling.md", cells)
    assert len(rows) == 1 and rows[0]["agree"] and rows[0]["episodes"] == 3
    assert rows[0]["before"][0] == pytest.approx(rows[0]["after"][0], abs=0.005)
    row = json.loads(cells.read_text())
    row |= {"success_rate": 1.0, "success_ci": [0.99, 1.0]}  # a rerun far from the table
    moved = tmp_path / "moved.jsonl"
    moved.write_text(json.dumps(row) + "\n")
    (apart,) = before_after.scaling_rows(out / "scaling.md", moved)
    assert not apart["agree"]
    doc = tmp_path / "docs" / "page.md"
    before_after.main(
        [
            "--title",
            "A change",
            "--scaling",
            str(out / "scaling.md"),
            str(moved),
            "--out",
            str(tmp_path / "page.md"),
            "--docs",
            str(doc),
        ]
    )
    text = doc.read_text()
    assert "| random | 1 | 5 |" in text and "| **no** |" in text
    assert "0 of 1 quantities have overlapping intervals." in text
    assert text.startswith("# A change") and "python -m benchmarks.before_after --title" in text
    row |= {"num_sheep": 7}
    moved.write_text(json.dumps(row) + "\n")
    with pytest.raises(SystemExit, match="has no row for the rerun cell"):
        before_after.main(
            [
                "--title",
                "x",
                "--scaling",
                str(out / "scaling.md"),
                str(moved),
                "--out",
                str(tmp_path / "p.md"),
            ]
        )


def test_it_asks_for_a_study_and_a_writable_file(tmp_path, capsys):
    with pytest.raises(SystemExit):
        before_after.parse_args(["--title", "x", "--out", str(tmp_path / "p.md")])
    assert "give --single-herder, --scaling or both" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        before_after.parse_args(["--title", "x", "--scaling", "a", "b", "--out", str(tmp_path)])
    assert "is a folder" in capsys.readouterr().err
