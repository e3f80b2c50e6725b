"""The example scripts and the installed benchmarks as a user runs them: bad flags are refused
before any work, a trained policy is never lost at its last step, a missing extra is named, and
the benchmarks run from any directory."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest
from _examples import ROOT, load_example, run_without

from policies import TreeRepresentation, load

EXTRAS = [
    ("examples/cleanrl_ippo.py", ["torch"], "torch"),
    ("examples/torchrl_ippo.py", ["torch", "torchrl", "tensordict"], "torchrl"),
    ("examples/rllib_ppo.py", ["ray"], "rllib"),
    ("examples/sb3_supersuit.py", ["supersuit", "stable_baselines3"], "sb3"),
]


@pytest.mark.parametrize(("script", "hidden", "extra"), EXTRAS, ids=[e[2] for e in EXTRAS])
def test_learner_example_without_its_extra_names_it(script, hidden, extra, tmp_path):
    done = run_without(hidden, [str(ROOT / script), "--help"], cwd=tmp_path)
    assert done.returncode == 1
    assert f"needs the '{extra}' extra" in done.stderr
    assert f"pip install -e '.[{extra}]'" in done.stderr
    assert "Traceback" not in done.stderr


def test_multi_herder_without_torch_names_the_extra(tmp_path):
    done = run_without(["torch"], ["-m", "benchmarks.multi_herder", "--out", "x"], cwd=tmp_path)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "pip install -e '.[torch]'" in done.stderr
    assert not (tmp_path / "x").exists()


def test_multi_herder_imports_the_trainer_as_a_module():
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    from benchmarks import multi_herder

    assert multi_herder.load_trainer() is importlib.import_module("policies.ippo")


@pytest.mark.parametrize(
    "module", ["benchmarks.single_herder", "benchmarks.tasks", "benchmarks.throughput"]
)
def test_benchmarks_run_from_any_directory(module, tmp_path):
    """They are installed with the package (pip install -e .), not found through the clone."""
    done = subprocess.run(
        [sys.executable, "-m", module, "--help"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "usage:" in done.stdout


def test_q_learning_saves_into_a_missing_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    example = load_example("q_learning")
    flags = ["--method", "AA+DTB", "--trials", "2", "--report-every", "5"]
    example.main([*flags, "--save", "results/dtb.npz"])
    printed = capsys.readouterr().out
    assert "trials      2: success" in printed  # the last trial reports, even off the period
    learner = load(tmp_path / "results" / "dtb.npz")
    assert isinstance(learner.representation, TreeRepresentation)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--trials", "0"], "--trials must be an integer >= 1, got 0"),
        (["--report-every", "0"], "--report-every must be an integer >= 1, got 0"),
        (["--save", "."], "--save . is not usable: . is a folder"),
        (["--save", "file/policy.npz"], "file is a file"),
    ],
)
def test_q_learning_refuses_bad_flags_before_training(flags, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("")
    example = load_example("q_learning")
    with pytest.raises(SystemExit) as exit_info:
        example.main(flags)
    assert exit_info.value.code == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing trained or written


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--num-envs", "0"),
        ("--num-minibatches", "0"),
        ("--total-timesteps", "0"),
        ("--num-steps", "0"),
        ("--learning-rate", "nan"),
    ],
)
def test_cleanrl_refuses_sizes_that_cannot_train(flag, value, capsys):
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    example = load_example("cleanrl_ippo")
    with pytest.raises(SystemExit) as exit_info:
        example.parse_args([flag, value])
    assert exit_info.value.code == 2
    assert f"{flag}: " in capsys.readouterr().err


def test_cleanrl_args_validate_in_code_too():
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    from policies.ippo import Args, ArgsError

    with pytest.raises(ArgsError, match=r"total_timesteps=100 .* at least one batch") as info:
        Args(total_timesteps=100)
    assert info.value.field == "total_timesteps"
    assert Args(num_envs=2, num_steps=8, total_timesteps=16).num_updates == 1
