"""benchmarks.scaling: cells, their intervals, the resume after a kill, the outputs."""

import json

import pytest

from benchmarks.scaling import evaluate_cell, main


def test_a_cell_counts_successes_and_times_with_their_intervals():
    row = evaluate_cell("drive-from-behind", 1, 5, 4, 30_000, 400)
    assert row["episodes"] == 4 and 0.0 <= row["success_rate"] <= 1.0
    low, high = row["success_ci"]
    assert low <= row["success_rate"] <= high
    # drive-from-behind herds five sheep from these starts: times are real and in range
    assert row["success_rate"] == 1.0 and 0.0 < row["time_to_goal_s"] <= 400 * 0.05
    again = evaluate_cell("drive-from-behind", 1, 5, 4, 30_000, 400)
    assert again == row  # the same starts, the same outcome


def test_the_benchmark_resumes_from_its_finished_cells_and_refuses_other_settings(tmp_path):
    out = tmp_path / "run"
    flags = ["--herders", "1", "--sheep", "5", "--episodes", "2", "--out", str(out)]
    flags += ["--policies", "random", "drive-from-behind"]
    main([*flags, "--docs", str(tmp_path / "docs")])
    lines = (out / "cells.jsonl").read_text().splitlines()
    assert len(lines) == 2
    # a finished cell is read back, not run again (as after a kill): mark one and rerun
    marked = json.loads(lines[0])
    marked["success_rate"] = 0.123
    (out / "cells.jsonl").write_text(json.dumps(marked) + "\n")
    main(flags)
    text = (out / "scaling.md").read_text()
    assert "0.12 [" in text and len((out / "cells.jsonl").read_text().splitlines()) == 2
    assert (tmp_path / "docs" / "scaling.png").stat().st_size > 1000
    assert "python -m benchmarks.scaling" in (tmp_path / "docs" / "scaling.md").read_text()
    with pytest.raises(SystemExit, match="other settings"):
        main([*flags, "--max-cycles", "50"])


def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--herders", "0", "--out", str(tmp_path)])
    assert "--herders [0] is not valid" in capsys.readouterr().err
