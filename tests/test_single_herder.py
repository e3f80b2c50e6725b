"""The single-herder benchmark CLI: outputs, resumption after a kill, early rejection."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from benchmarks.single_herder.__main__ import main
from benchmarks.single_herder.cases import CASES, case_options
from benchmarks.single_herder.job import TRIAL_COLUMNS
from herd_marl.config import FlockParams
from herd_marl.envs import herding_v0
from policies import load

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "--trials",
    "30",
    "--set",
    "eval_episodes=3",
    "--set",
    "checkpoint_every=10",
    "--workers",
    "1",
    "--no-progress",
]


def test_smoke_run_writes_every_output(tmp_path):
    out = tmp_path / "run"
    assert main(["--methods", "CA", "AA", "AA+DTB", "--out", str(out), *TINY]) == 0
    for name in (
        "config.json",
        "trials.csv",
        "summary.json",
        "summary.md",
        "fig3_learning.png",
        "fig4_colorwheel.png",
        "fig4_snapshots.png",
        "fig5_trajectories.png",
        "fig6_state_trajectories.png",
    ):
        assert (out / name).stat().st_size > 0, name
    with (out / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == TRIAL_COLUMNS
    assert len(rows) == 90 and {r["method"] for r in rows} == {"CA", "AA", "AA+DTB"}
    assert all(r["leaves"] != "" for r in rows if r["method"] == "AA+DTB")
    assert all(r["leaves"] == "" for r in rows if r["method"] != "AA+DTB")
    config = json.loads((out / "config.json").read_text())
    assert config["settings"]["learner"] == {"alpha": 0.1, "gamma": 0.99, "epsilon": 0.1}
    assert "numpy" in config["versions"]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["methods"]) == {"CA", "AA", "AA+DTB"}
    assert summary["methods"]["AA+DTB"]["paper"]["leaves"] == 11
    for policy in sorted((out / "policies").glob("*.npz")):
        learner = load(policy)
        assert learner.n_actions in (6, 33)
    assert len(list((out / "policies").glob("*.npz"))) == 3


def test_bad_set_key_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["--set", "alpah=0.2", "--out", str(out), *TINY]) == 2
    message = capsys.readouterr().err
    assert "'alpah'" in message and "alpha" in message
    assert not out.exists()
    assert main(["--set", "alpha=-1", "--out", str(out), *TINY]) == 2
    assert main(["--methods", "AA+XYZ", "--out", str(out), *TINY]) == 2
    assert not out.exists()


def _result_without_timing(folder: Path) -> dict:
    result = json.loads((folder / "result.json").read_text())
    result.pop("train_seconds")
    return result


def test_killed_run_resumes_to_identical_results(tmp_path):
    args = [
        "--methods",
        "AA+DTB",
        "--trials",
        "200",  # killed after 20: a long tail, so a fast machine cannot finish first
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
    straight = tmp_path / "straight"
    assert main([*args, "--out", str(straight)]) == 0

    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "benchmarks.single_herder", *args, "--out", str(killed)]
    process = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    pointer = killed / "jobs" / "AA_DTB_seed0" / "checkpoint.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if pointer.exists() and json.loads(pointer.read_text())["trials"] >= 20:
            break
        time.sleep(0.05)
    assert process.poll() is None, "the run ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (killed / "summary.json").exists()
    assert main([*args, "--out", str(killed)]) == 0

    job = Path("jobs") / "AA_DTB_seed0"
    assert (straight / job / "trials.csv").read_text() == (killed / job / "trials.csv").read_text()
    assert _result_without_timing(straight / job) == _result_without_timing(killed / job)
    a = load(straight / "policies" / "AA_DTB_seed0.npz")
    b = load(killed / "policies" / "AA_DTB_seed0.npz")
    assert np.array_equal(a.table.to_array(), b.table.to_array())


def test_resuming_with_other_arguments_is_refused(tmp_path):
    out = tmp_path / "run"
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    assert main(["--methods", "AA", "--out", str(out), *TINY[:-1], "--set", "alpha=0.2"]) == 2


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"case{c.number}")
def test_cases_are_valid_starts(case):
    env = herding_v0.parallel_env()
    options = case_options(case, 5, FlockParams())
    _, infos = env.reset(seed=0, options=options)
    assert np.allclose(env.unwrapped.world.herder_positions[0], case.herder)
    assert np.allclose(env.unwrapped.world.sheep_positions.mean(axis=0), case.com)
    assert not infos["herder_0"]["success"]


def test_ray_gives_the_same_results_as_the_local_pool(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    args = [
        "--methods",
        "AA",
        "AA+DTB",
        "--trials",
        "20",
        "--set",
        "eval_episodes=2",
        "--no-progress",
    ]
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert main([*args, "--workers", "2", "--out", str(local)]) == 0
    assert main([*args, "--ray-address", "local", "--out", str(remote)]) == 0
    assert (local / "trials.csv").read_text() == (remote / "trials.csv").read_text()
    for job in ("AA_seed0", "AA_DTB_seed0"):
        a = _result_without_timing(local / "jobs" / job)
        b = _result_without_timing(remote / "jobs" / job)
        assert a == b


def test_validation_set_is_a_third_set_of_starts(tmp_path):
    """``eval_set=validation`` evaluates on the validation seeds, never the held-out ones, and
    says so in the summary; a held-out run keeps its keys."""
    from benchmarks.single_herder.cases import (
        HELD_OUT_CONSTRAINED,
        HELD_OUT_UNCONSTRAINED,
        VALIDATION,
        evaluation_sets,
    )

    held_out, validation = evaluation_sets(3), evaluation_sets(3, "validation")
    assert held_out["held_out_constrained"] == (
        "constrained",
        [HELD_OUT_CONSTRAINED + k for k in range(3)],
    )
    assert held_out["held_out_unconstrained"][1][0] == HELD_OUT_UNCONSTRAINED
    assert validation == {
        "validation_constrained": ("constrained", [VALIDATION, VALIDATION + 1, VALIDATION + 2]),
        "validation_unconstrained": ("unconstrained", [VALIDATION, VALIDATION + 1, VALIDATION + 2]),
    }
    with pytest.raises(ValueError, match="which='test'"):
        evaluation_sets(3, "test")

    out = tmp_path / "validation"
    assert main(["--methods", "AA", "--out", str(out), "--set", "eval_set=validation", *TINY]) == 0
    result = json.loads((out / "jobs" / "AA_seed0" / "result.json").read_text())
    assert set(result["evaluation"]) == {"validation_constrained", "validation_unconstrained"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["eval_set"] == "validation"
    assert "greedy_validation_constrained" in summary["methods"]["AA"]
    assert "greedy validation constrained" in (out / "summary.md").read_text()
    assert main(["--set", "eval_set=test", "--out", str(tmp_path / "bad"), *TINY]) == 2


def test_run_folders_from_before_eval_set_resume(tmp_path):
    """A config.json written before the eval_set option (held-out evaluation) still resumes."""
    out = tmp_path / "run"
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    config = json.loads((out / "config.json").read_text())
    del config["settings"]["eval_set"]
    (out / "config.json").write_text(json.dumps(config))
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "eval_set" not in summary and "greedy_held_out_constrained" in summary["methods"]["AA"]
