"""benchmarks.scaling_vector: the scripted rows on the vector env, from the pymunk rows' starts."""

import json

import numpy as np
import pytest

from benchmarks.scaling import evaluate_cell, main, parse_args, to_markdown
from benchmarks.scaling_vector import scripted_on_vector
from herd_marl.envs import herding_v0


def test_the_vector_rows_start_from_the_pettingzoo_rows_starts(monkeypatch):
    """Each sub-env of a vector row starts as the PettingZoo row's reset of its seed."""
    started = []
    make = herding_v0.vector_env

    def watched(*args, **kwargs):
        env = make(*args, **kwargs)
        reset = env.reset

        def reset_and_record(**options):
            out = reset(**options)
            started.append((env.herder_positions, env.sheep_positions))
            return out

        env.reset = reset_and_record
        return env

    monkeypatch.setattr(herding_v0, "vector_env", watched)
    scripted_on_vector("random", 2, 5, 3, 30_000, 5, random_seed=0)
    herders, sheep = started[0]
    env = herding_v0.parallel_env(num_herders=2, num_sheep=5, action_type="continuous")
    for k in range(3):
        env.reset(seed=30_000 + k)
        assert np.array_equal(env.unwrapped.world.herder_positions, herders[k])
        assert np.array_equal(env.unwrapped.world.sheep_positions, sheep[k])


def test_drive_from_behind_scores_alike_on_both_backends_from_the_same_starts():
    pymunk = evaluate_cell("drive-from-behind", 1, 5, 4, 30_000, 400)
    vector = evaluate_cell("drive-from-behind@vector", 1, 5, 4, 30_000, 400)
    assert vector["policy"] == "drive-from-behind@vector" and vector["episodes"] == 4
    assert vector["success_rate"] == pymunk["success_rate"] == 1.0
    assert vector["time_to_goal_s"] == pytest.approx(pymunk["time_to_goal_s"], rel=0.05)


def test_a_random_row_on_the_vector_env_repeats_and_fails_to_herd():
    first = scripted_on_vector("random", 2, 10, 3, 30_000, 60, random_seed=7)
    assert first == scripted_on_vector("random", 2, 10, 3, 30_000, 60, random_seed=7)
    assert first[0] <= 3 and all(0.0 < t <= 60 * 0.05 for t in first[1])
    with pytest.raises(ValueError, match="policy='ippo' is not a scripted policy"):
        scripted_on_vector("ippo", 1, 5, 1, 30_000, 10, random_seed=0)


def _row(policy, rate, low, high):
    return {
        "policy": policy,
        "num_herders": 1,
        "num_sheep": 5,
        "episodes": 50,
        "success_rate": rate,
        "success_ci": [low, high],
        "time_to_goal_s": 6.0,
        "time_ci": [5.5, 6.5],
    }


def test_the_second_table_names_the_cells_where_the_backends_part(tmp_path):
    args_list = ["--herders", "1", "--sheep", "5", "--out", str(tmp_path)]
    args_list += ["--policies", "strombom", "strombom@vector", "random", "random@vector"]
    args = parse_args(args_list)
    rows = [
        _row("strombom", 0.90, 0.79, 0.96),
        _row("strombom@vector", 0.40, 0.28, 0.54),  # disjoint from the pymunk interval
        _row("random", 0.02, 0.00, 0.10),
        _row("random@vector", 0.04, 0.01, 0.13),  # overlapping: not named
    ]
    text = to_markdown(rows, args)
    first, second = (t for t in text.split("\n\n") if t.startswith("| M herders"))
    assert "| strombom | random |" in first and "@vector" not in first
    assert "| strombom@vector | random@vector |" in second
    assert "0.40 [0.28, 0.54], 6.0 s" in second
    assert "Of the 2 (policy, cell) pairs run on both backends" in text
    assert "disjoint 95% intervals in 1: strombom at M = 1, N = 5 (0.90 on pymunk, 0.40" in text
    assert "random at" not in text
    rows[1] = _row("strombom@vector", 0.85, 0.73, 0.93)
    assert "In none of the 2 (policy, cell) pairs" in to_markdown(rows, args)
    alone = to_markdown(rows[1::2], args)  # the vector rows without their pymunk twins
    assert "No cell has its pymunk row yet" in alone


def test_a_vector_row_runs_in_the_benchmark_with_its_backend_in_its_settings(tmp_path):
    out = tmp_path / "run"
    flags = ["--herders", "1", "--sheep", "5", "--episodes", "2", "--max-cycles", "30"]
    main([*flags, "--policies", "random@vector", "--out", str(out)])
    (row,) = [json.loads(line) for line in (out / "cells.jsonl").read_text().splitlines()]
    assert row["policy"] == "random@vector" and row["settings"]["backend"] == "numba"
    assert "| random@vector |" in (out / "scaling.md").read_text()
