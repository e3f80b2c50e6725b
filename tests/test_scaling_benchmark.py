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


def test_independent_aa_learners_train_and_run_only_in_their_cells(tmp_path):
    out = tmp_path / "run"
    flags = ["--herders", "1", "2", "--sheep", "5", "--episodes", "3", "--out", str(out)]
    flags += ["--policies", "drive-from-behind", "aa-independent", "--learn-herders", "2"]
    flags += ["--learn-sheep", "5", "--learn-seeds", "0", "1", "--learn-trials", "4"]
    main(flags)
    rows = [json.loads(line) for line in (out / "cells.jsonl").read_text().splitlines()]
    learned = [r for r in rows if r["policy"] == "aa-independent"]
    assert [(r["num_herders"], r["num_sheep"]) for r in learned] == [(2, 5)]
    (row,) = learned
    assert row["episodes"] == 2 * 3 and row["seeds"] == [0, 1] and row["trials"] == 4
    assert len(row["seed_success_rates"]) == 2
    assert row["success_rate"] == pytest.approx(sum(row["seed_success_rates"]) / 2)
    assert 4 * 1 <= row["training_env_steps"] <= 4 * 2 * 400  # both seeds' trials, env steps
    text = (out / "scaling.md").read_text()
    assert "| 1 | 5 | " in text and text.split("| 1 | 5 | ")[1].split("\n")[0].endswith("| - |")
    assert "--learn-trials 4" in text
    # the same seeds train the same learners: the row is reproduced exactly
    again = evaluate_cell("aa-independent", 2, 5, 3, 30_000, 400, {"seeds": [0, 1], "trials": 4})
    assert again == row
