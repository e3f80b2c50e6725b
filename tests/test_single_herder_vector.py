"""``single_herder --backend vector``: the job folders of the pymunk backend, resumption after a
crash to identical results, and the evaluation on the pymunk env."""

import csv
import json

import pytest

from benchmarks.single_herder import lockstep_jobs
from benchmarks.single_herder.__main__ import main
from benchmarks.single_herder.cases import evaluation_sets
from benchmarks.single_herder.evaluation import evaluate_starts
from benchmarks.single_herder.job import TRIAL_COLUMNS
from herd_marl.envs import herding_v0
from policies import load

ARGS = [
    "--backend",
    "vector",
    "--methods",
    "AA",
    "AA+DTB",
    "--seeds",
    "0",
    "1",
    "2",
    "--trials",
    "60",
    "--set",
    "eval_episodes=3",
    "--set",
    "checkpoint_every=10",
    "--set",
    "tree_n_s=100",
    "--workers",
    "1",
    "--no-progress",
]
JOBS = [f"{m}_seed{s}" for m in ("AA", "AA_DTB") for s in (0, 1, 2)]


def _result(folder):
    result = json.loads((folder / "result.json").read_text())
    result.pop("train_seconds")
    return result


class _Crash(RuntimeError):
    pass


@pytest.mark.run_once
def test_a_crashed_vector_run_resumes_to_identical_results(tmp_path, monkeypatch):
    straight = tmp_path / "straight"
    assert main([*ARGS, "--out", str(straight)]) == 0
    summary = json.loads((straight / "summary.json").read_text())
    assert summary["backend"] == "vector" and summary["training_wall_seconds"] > 0
    with (straight / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == TRIAL_COLUMNS and len(rows) == 6 * 60
    assert all(r["leaves"] != "" for r in rows if r["method"] == "AA+DTB")

    # crash at the 9th checkpoint of the run: the learners stand at different trials, and some
    # have trial rows past their last checkpoint (as after a kill)
    real = lockstep_jobs.write_checkpoint
    calls = []

    def crashing(*args, **kwargs):
        calls.append(args[3])
        if len(calls) == 9:
            raise _Crash
        return real(*args, **kwargs)

    crashed = tmp_path / "crashed"
    monkeypatch.setattr(lockstep_jobs, "write_checkpoint", crashing)
    with pytest.raises(_Crash):
        main([*ARGS, "--out", str(crashed)])
    monkeypatch.setattr(lockstep_jobs, "write_checkpoint", real)
    assert not (crashed / "summary.json").exists()
    first = json.loads((crashed / "training.json").read_text())["training_wall_seconds"]
    assert first > 0  # the crashed invocation's training time is kept
    assert main([*ARGS, "--out", str(crashed)]) == 0
    # the wall time summed over both invocations covers every job's own training time
    total = json.loads((crashed / "training.json").read_text())["training_wall_seconds"]
    job_seconds = [
        json.loads((crashed / "jobs" / job / "checkpoint.json").read_text())["seconds"]
        for job in JOBS
    ]
    assert total > first and total >= max(job_seconds)
    for job in JOBS:
        a, b = straight / "jobs" / job, crashed / "jobs" / job
        assert (a / "trials.csv").read_bytes() == (b / "trials.csv").read_bytes(), job
        assert _result(a) == _result(b), job
    assert (straight / "trials.csv").read_bytes() == (crashed / "trials.csv").read_bytes()
    # a rerun of a finished run re-renders its outputs: no training time is added, and the
    # command's own timing sums every invocation
    before = json.loads((straight / "timing.json").read_text())
    assert before["lockstep_training_seconds"] == summary["training_wall_seconds"]
    assert main([*ARGS, "--out", str(straight)]) == 0
    after = json.loads((straight / "timing.json").read_text())
    assert after["lockstep_training_seconds"] == before["lockstep_training_seconds"]
    assert after["outputs_seconds"] > before["outputs_seconds"]
    assert after["total_seconds"] == pytest.approx(
        after["lockstep_training_seconds"] + after["jobs_seconds"] + after["outputs_seconds"]
    )
    # a vector run folder is not resumed as a pymunk run
    assert main([*ARGS[2:], "--out", str(crashed)]) == 2


@pytest.mark.run_once
def test_vector_jobs_are_evaluated_on_the_pymunk_env(tmp_path):
    out = tmp_path / "run"
    args = [*ARGS]
    args[args.index("AA+DTB")] = "CA"
    assert main([*args, "--out", str(out)]) == 0
    for method, action_type in (("AA", "abstract"), ("CA", "concrete")):
        result = json.loads((out / "jobs" / f"{method}_seed1" / "result.json").read_text())
        learner = load(out / "policies" / f"{method}_seed1.npz")
        env = herding_v0.parallel_env(action_type=action_type, num_sheep=5, max_cycles=400)
        for name, (start, seeds) in evaluation_sets(3).items():
            assert result["evaluation"][name] == evaluate_starts(env, learner, start, seeds)
