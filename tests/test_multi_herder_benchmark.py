"""The multi-herder benchmark at a tiny budget: outputs, table contents and resuming."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")

from benchmarks import multi_herder

FLAGS = [
    "--herders", "2",
    "--seeds", "4",
    "--total-timesteps", "2048",
    "--eval-every", "1",
    "--eval-episodes", "2",
    "--final-episodes", "3",
]  # fmt: skip


def test_tiny_benchmark_writes_everything_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    out, docs = tmp_path / "out", tmp_path / "docs"
    options = multi_herder.parse_args([*FLAGS, "--out", str(out)])
    summary = multi_herder.run_benchmark(options)
    written = {p for p in tmp_path.rglob("*") if p.is_file()}
    assert written and all(out in p.parents for p in written)  # nothing outside --out

    runs = out / "runs"
    history = list(csv.DictReader((runs / "ippo_M2_seed4.csv").open()))
    assert [int(r["env_steps"]) for r in history] == [1024, 2048]  # 8 envs x 128 steps
    assert all(math.isfinite(float(r["eval_success_rate"])) for r in history)

    final = list(csv.DictReader((out / "final.csv").open()))
    assert [(r["policy"], r["num_herders"]) for r in final] == [
        ("heuristic", "2"),
        ("random", "2"),
        ("ippo", "2"),
    ]
    assert all(int(r["episodes"]) == 3 for r in final)
    heuristic = next(r for r in summary["table"] if r["policy"] == "heuristic")
    assert heuristic["success_mean"] == 1.0  # drive-from-behind herds every held-out start
    assert 0.0 < heuristic["time_to_goal_mean_s"] < 20.0
    table = (out / "multi_herder.md").read_text()
    assert "| 2 | drive-from-behind heuristic | 1.00 |" in table
    assert "2,048 env steps per seed" in table
    assert json.loads((out / "summary.json").read_text())["resumed_runs"] == []

    # resuming with --docs trains nothing again and publishes the figure and table
    published = multi_herder.parse_args([*FLAGS, "--out", str(out), "--docs", str(docs)])
    again = multi_herder.run_benchmark(published)
    assert again["resumed_runs"] == ["M2_seed4"]
    assert again["table"] == summary["table"]
    assert (docs / "multi_herder.md").read_text() == (out / "multi_herder.md").read_text()
    assert (docs / "multi_herder.png").read_bytes() == (out / "multi_herder.png").read_bytes()


def test_steps_to_reach_reads_the_first_evaluation_at_the_level() -> None:
    nan = math.nan
    rows = [
        {"env_steps": 10.0, "eval_success_rate": nan},
        {"env_steps": 20.0, "eval_success_rate": 0.5},
        {"env_steps": 30.0, "eval_success_rate": 0.95},
        {"env_steps": 40.0, "eval_success_rate": 0.8},
    ]
    assert multi_herder.steps_to_reach(rows, 0.9) == 30.0
    assert math.isnan(multi_herder.steps_to_reach(rows, 0.99))


def test_tiny_benchmark_trains_on_the_vector_env(tmp_path: Path) -> None:
    out = tmp_path / "out"
    options = multi_herder.parse_args([*FLAGS, "--backend", "vector", "--out", str(out)])
    summary = multi_herder.run_benchmark(options)
    history = list(csv.DictReader((out / "runs" / "ippo_M2_seed4.csv").open()))
    assert [int(r["env_steps"]) for r in history] == [1024, 2048]  # the same batches: 8 x 128
    assert all(math.isfinite(float(r["policy_loss"])) for r in history)
    assert json.loads((out / "runs" / "ippo_M2_seed4.json").read_text())["backend"] == "vector"
    assert summary["settings"]["backend"] == "vector"
    table = (out / "multi_herder.md").read_text()
    assert "IPPO trained on the vector env" in table
    assert "`python -m benchmarks.multi_herder --backend vector --herders 2" in table
    heuristic = next(r for r in summary["table"] if r["policy"] == "heuristic")
    assert heuristic["success_mean"] == 1.0  # baselines still run on the PettingZoo env


def test_a_saved_run_is_reused_only_for_its_backend() -> None:
    meta = {"args": {"seed": 1}, "backend": "vector"}
    assert multi_herder._same_run({"args": {"seed": 1}, "backend": "vector"}, meta)
    assert not multi_herder._same_run({"args": {"seed": 1}}, meta)  # saved before the option
    assert multi_herder._same_run({"args": {"seed": 1}}, {**meta, "backend": "pettingzoo"})
    assert not multi_herder._same_run({"args": {"seed": 2}, "backend": "vector"}, meta)
    assert multi_herder.load_trainer("vector").__name__ == "policies.ippo_vector"


def test_seed_runs_in_a_pool_give_the_rows_and_curves_of_one_process(tmp_path: Path) -> None:
    """The seed runs are independent: two local processes write every curve (but its wall
    seconds) and final row exactly as one process does."""
    flags = [*FLAGS, "--seeds", "4", "5"]
    one, pool = tmp_path / "one", tmp_path / "pool"
    multi_herder.run_benchmark(multi_herder.parse_args([*flags, "--out", str(one)]))
    multi_herder.run_benchmark(
        multi_herder.parse_args([*flags, "--workers", "2", "--out", str(pool)])
    )
    assert (pool / "final.csv").read_text() == (one / "final.csv").read_text()
    for seed in (4, 5):
        name = f"ippo_M2_seed{seed}.csv"
        curves = [list(csv.DictReader((run / "runs" / name).open())) for run in (one, pool)]
        for row in (row for curve in curves for row in curve):
            assert float(row.pop("seconds")) > 0
        assert curves[0] == curves[1] and len(curves[0]) == 2
