"""The single-herder benchmark CLI: outputs, resumption after a kill, early rejection."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from benchmarks.processes import LOCK_NAME, RunLock
from benchmarks.single_herder.__main__ import main
from benchmarks.single_herder.cases import CASES, case_options
from benchmarks.single_herder.evaluation import case_trajectories, evaluate_starts
from benchmarks.single_herder.job import TRIAL_COLUMNS
from benchmarks.single_herder.report import last_window_label, last_window_trials
from herd_marl.config import FlockParams
from herd_marl.envs import herding_v0
from policies import GridRepresentation, QLearner, load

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


def test_smoke_run_writes_every_output(tmp_path, capsys):
    out = tmp_path / "run"
    shown = [flag for flag in TINY if flag != "--no-progress"]  # with its progress bars
    assert main(["--methods", "CA", "AA", "AA+DTB", "--out", str(out), *shown]) == 0
    printed = capsys.readouterr()
    # every phase has a bar: training, each job's greedy evaluation, the outputs after them
    for bar in ("AA+DTB seed 0: 100%", "AA+DTB seed 0 greedy evaluation: 100%",
                "writing outputs: 100%"):  # fmt: skip
        assert bar in printed.err, bar
    # 3 + 3 evaluation episodes (eval_episodes=3, both start kinds) and the six cases
    assert "| 12/12 [" in printed.err
    assert printed.out.splitlines()[-1] == f"results written to {out}{os.sep}"
    assert "the run so far: " in printed.out.splitlines()[-2]
    timing = json.loads((out / "timing.json").read_text())
    assert timing["backend"] == "pymunk" and timing["lockstep_training_seconds"] == 0.0
    assert timing["jobs_seconds"] > 0 and timing["outputs_seconds"] > 0
    assert timing["total_seconds"] == pytest.approx(
        timing["jobs_seconds"] + timing["outputs_seconds"]
    )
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
    assert not (out / LOCK_NAME).exists()  # a finished run leaves no lock behind
    # the greedy AA+DTB policy's episodes: case 1 and the first unconstrained held-out start
    for name in ("episode_case1.gif", "episode_unconstrained.gif"):
        frames = iio.imread(out / name, index=None)
        assert frames.shape[1:3] == (240, 240) and len(frames) >= 2, name
        assert (out / name).stat().st_size < 1_000_000, name


def test_the_evaluation_counts_its_episodes_and_computes_the_same():
    """The progress callback of the greedy evaluation sees each episode and changes nothing."""
    env = herding_v0.parallel_env(action_type="abstract")
    ticks = []
    counted = evaluate_starts(env, QLearner(GridRepresentation(), 6, seed=3), "constrained",
                              [0, 1], on_episode=lambda: ticks.append(1))  # fmt: skip
    assert len(ticks) == 2
    assert counted == evaluate_starts(env, QLearner(GridRepresentation(), 6, seed=3),
                                      "constrained", [0, 1])  # fmt: skip
    cases = case_trajectories(
        env, QLearner(GridRepresentation(), 6, seed=3), lambda: ticks.append(1)
    )
    assert len(cases) == len(CASES) and len(ticks) == 2 + len(CASES)


def test_bad_set_key_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["--set", "alpah=0.2", "--out", str(out), *TINY]) == 2
    message = capsys.readouterr().err
    assert "'alpah'" in message and "alpha" in message
    assert not out.exists()
    assert main(["--set", "alpha=-1", "--out", str(out), *TINY]) == 2
    assert main(["--methods", "AA+XYZ", "--out", str(out), *TINY]) == 2
    assert not out.exists()


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (["--set", "sheep_max_speed=abc"], "--set sheep_max_speed=abc is invalid (read as"),
        (["--set", "grid_bins=0"], "--set grid_bins=0 is invalid: bins=0 is not valid"),
        (["--methods", "AA", "--set", "tree_n_s=-5"], "--set tree_n_s=-5 is invalid"),
        (["--methods", "AA+DTB", "--set", "grid_bins=(4, 4)"], "--set grid_bins=(4, 4) is invalid"),
        (["--methods", "CA", "--set", "epsilon=2"], "--set epsilon=2 is invalid"),
        (["--set", "num_sheep=0"], "--set num_sheep=0 is invalid"),
    ],
    ids=["text-for-number", "grid-bins-0", "tree-key-without-tree", "grid-key-without-grid",
         "learner", "env-count"],
)  # fmt: skip
def test_every_set_value_is_checked_before_any_work(flags, expected, tmp_path, capsys):
    """Whatever the methods, each --set value is built once, and its key is named."""
    out = tmp_path / "never"
    assert main([*flags, "--out", str(out), *TINY]) == 2
    assert expected in capsys.readouterr().err
    assert not out.exists()


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("not a folder")
    assert main(["--methods", "AA", "--out", str(taken), *TINY]) == 2
    assert f"--out {taken} is not usable: {taken} is a file" in capsys.readouterr().err
    assert main(["--methods", "AA", "--out", str(taken / "run"), *TINY]) == 2
    assert taken.read_text() == "not a folder"


@pytest.mark.run_once
def test_a_busy_run_folder_is_refused_and_a_stale_lock_taken_over(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    with RunLock(out):  # another run holds the folder
        assert main(["--methods", "AA", "--out", str(out), *TINY]) == 2
    message = capsys.readouterr().err
    assert "is in use by another run" in message and f'"pid": {os.getpid()}' in message
    assert not (out / "config.json").exists()
    # a lock file left by a killed run names a holder that is gone: the next run takes it over
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    (out / LOCK_NAME).write_text(json.dumps({"pid": int(dead.stdout)}))
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    assert not (out / LOCK_NAME).exists()  # and removes it when it ends


@pytest.mark.run_once
def test_summary_names_the_window_it_averages(tmp_path):
    out = tmp_path / "run"
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    markdown = (out / "summary.md").read_text()
    # both tables of the training success name the 30 trials they average, none the 500
    assert markdown.count("| last 30 trials |") == 2 and "last 500 trials" not in markdown
    assert "- (needs 500 trials)" in markdown  # no 500-trial window to reach 0.9 in
    assert "over each job's last 30 trials (the run is shorter than 500 trials)" in markdown
    summary = json.loads((out / "summary.json").read_text())["methods"]["AA"]
    assert summary["last_window_trials"] == 30


@pytest.mark.parametrize(("trials", "window"), [(1, 1), (300, 300), (500, 500), (15_000, 500)])
def test_the_last_window_is_min_500_and_the_trials(trials, window):
    assert last_window_trials(trials) == window
    assert last_window_label(trials) == f"last {window:,} trials"


def test_the_last_window_of_no_trials_is_refused():
    with pytest.raises(ValueError, match="trials must be >= 1, got 0"):
        last_window_trials(0)


@pytest.mark.run_once
def test_damaged_checkpoint_is_named(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    job = out / "jobs" / "AA_seed0"
    (job / "result.json").unlink()  # as if killed before the end
    pointer = job / "checkpoint.json"
    pointer.write_text(pointer.read_text()[:20])
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 2
    message = capsys.readouterr().err
    assert f"{pointer} is unreadable (truncated or not JSON" in message
    assert f"delete {job}" in message
    assert not (out / LOCK_NAME).exists()  # the error that ended the run released the folder


@pytest.mark.run_once
@pytest.mark.parametrize("form", ["absolute", "parent"])
def test_a_checkpoint_naming_an_archive_outside_its_folder_is_refused(tmp_path, capsys, form):
    """A crafted ``checkpoint.json`` cannot make a resumed job read a policy file outside its
    folder, nor its next checkpoint delete one."""
    out = tmp_path / "run"
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    job = out / "jobs" / "AA_seed0"
    (job / "result.json").unlink()
    outside = tmp_path / "outside.npz"
    outside.write_bytes(next(job.glob("checkpoint_*.npz")).read_bytes())
    pointer = job / "checkpoint.json"
    state = json.loads(pointer.read_text())
    state["archive"] = str(outside) if form == "absolute" else "../../../outside.npz"
    assert (job / state["archive"]).resolve() == outside.resolve()
    pointer.write_text(json.dumps(state))
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 2
    message = capsys.readouterr().err
    assert f"{pointer} names the archive {state['archive']!r}" in message
    assert "expected a bare file name checkpoint_<trials>.npz" in message
    assert outside.exists()
    assert not (job / "result.json").exists()


def test_a_checkpoint_never_deletes_a_previous_archive_outside_its_folder(tmp_path):
    from benchmarks.single_herder.job import write_checkpoint

    folder = tmp_path / "job"
    folder.mkdir()
    outside = tmp_path / "keep.npz"
    outside.write_bytes(b"policy")
    state = {"trials": 0, "archive": "../keep.npz", "split_trials": [], "snapshots": []}
    state["seconds"] = 0.0
    with pytest.raises(ValueError, match=r"names the archive '\.\./keep\.npz'"):
        write_checkpoint(folder, lambda path: path.write_bytes(b"new"), state, 10, 1.0)
    assert outside.read_bytes() == b"policy"
    assert list(folder.iterdir()) == []  # refused before anything was written


def _result_without_timing(folder: Path) -> dict:
    result = json.loads((folder / "result.json").read_text())
    result.pop("train_seconds")
    return result


def _children(pid: int) -> list[int]:
    """Pids of the live (not zombie) child processes of ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.run_once
def test_killed_multi_worker_run_resumes_to_identical_results(tmp_path):
    """SIGKILL of a two-worker run: its workers end with it, and the restart finishes with
    every job's trials.csv byte-identical to an uninterrupted run (no row twice, one line
    ending) and the same results and policies."""
    args = [
        "--methods",
        "AA",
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
        "2",
        "--no-progress",
    ]
    straight = tmp_path / "straight"
    assert main([*args, "--out", str(straight)]) == 0

    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "benchmarks.single_herder", *args, "--out", str(killed)]
    process = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    jobs = [Path("jobs") / "AA_seed0", Path("jobs") / "AA_DTB_seed0"]
    pointers = [killed / job / "checkpoint.json" for job in jobs]
    deadline = time.time() + 120
    while time.time() < deadline:
        if all(p.exists() and json.loads(p.read_text())["trials"] >= 20 for p in pointers):
            break
        time.sleep(0.05)
    assert process.poll() is None, "the run ended before it could be killed"
    workers = _children(process.pid) if Path("/proc/self/stat").exists() else []
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    if workers:
        assert len(workers) == 2
        deadline = time.time() + 10
        while any(map(_alive, workers)) and time.time() < deadline:
            time.sleep(0.05)
        survivors = [pid for pid in workers if _alive(pid)]
        for pid in survivors:  # never leave them training after a failed test
            os.kill(pid, signal.SIGKILL)
        assert not survivors, "pool workers outlived their run"
    assert not (killed / "summary.json").exists()
    assert main([*args, "--out", str(killed)]) == 0

    for job in jobs:
        assert (straight / job / "trials.csv").read_bytes() == (
            killed / job / "trials.csv"
        ).read_bytes()
        assert _result_without_timing(straight / job) == _result_without_timing(killed / job)
    merged = (killed / "trials.csv").read_bytes()
    assert merged == (straight / "trials.csv").read_bytes()
    with (killed / "trials.csv").open(newline="") as f:
        keys = [(r["method"], r["seed"], r["trial"]) for r in csv.DictReader(f)]
    assert len(keys) == len(set(keys)) == 400
    a = load(straight / "policies" / "AA_DTB_seed0.npz")
    b = load(killed / "policies" / "AA_DTB_seed0.npz")
    assert np.array_equal(a.table.to_array(), b.table.to_array())


@pytest.mark.run_once
def test_resuming_with_other_arguments_is_refused(tmp_path):
    out = tmp_path / "run"
    assert main(["--methods", "AA", "--out", str(out), *TINY]) == 0
    assert main(["--methods", "AA", "--out", str(out), *TINY[:-1], "--set", "alpha=0.2"]) == 2
    assert not (out / LOCK_NAME).exists()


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


@pytest.mark.run_once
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


@pytest.mark.run_once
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
