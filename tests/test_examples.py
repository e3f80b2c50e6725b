"""The example scripts and the installed benchmarks as a user runs them: bad flags are refused
before any work, a trained policy is never lost at its last step, a missing extra is named, and
the benchmarks run from any directory."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest
from _examples import ROOT, load_example, run_without

from policies import TreeRepresentation, load

EXTRAS = [
    ("examples/cleanrl_ippo.py", ["torch"], "torch"),
    ("examples/cleanrl_ippo_vector.py", ["torch"], "torch"),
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


# ----------------------------------------------------------------------------- IPPO, vector env
VECTOR_FLAGS = [
    "--num-herders", "2",
    "--num-sheep", "5",
    "--num-envs", "4",
    "--num-steps", "32",
    "--total-timesteps", "256",
    "--max-cycles", "16",
    "--update-epochs", "1",
    "--eval-every", "1",
    "--eval-episodes", "1",
]  # fmt: skip


def test_cleanrl_vector_runs_and_writes_its_outputs(tmp_path, monkeypatch, capsys):
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    import csv
    import json
    import math

    monkeypatch.chdir(tmp_path)
    example = load_example("cleanrl_ippo_vector")
    out = example.main(VECTOR_FLAGS)
    assert out.parent == Path("results/cleanrl_ippo_vector")
    rows = list(csv.DictReader((out / "progress.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [128, 256]  # 4 envs x 32 steps per update
    # episodes of 16 steps: each of the 4 envs ends two per update (none succeeds so soon)
    assert [int(r["episodes"]) for r in rows] == [8, 8]
    assert all(math.isfinite(float(r["policy_loss"])) for r in rows)
    assert all(math.isfinite(float(r["eval_success_rate"])) for r in rows)
    meta = json.loads((out / "run.json").read_text())
    assert meta["backend"] == "numba" and meta["args"]["num_envs"] == 4
    assert meta["seconds"] > 0 and meta["env_steps_per_second"] > 0
    assert (out / "learning_curve.png").stat().st_size > 0
    assert "256 env steps" in capsys.readouterr().out


def test_cleanrl_vector_writes_each_update_as_it_ends(tmp_path, monkeypatch):
    """An interrupted run keeps run.json and the rows of the updates it finished."""
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    monkeypatch.chdir(tmp_path)
    example = load_example("cleanrl_ippo_vector")
    real_train = example.train

    def interrupted(args, on_update, backend):
        def stop_after_first(row):
            on_update(row)
            raise KeyboardInterrupt

        return real_train(args, on_update=stop_after_first, backend=backend)

    monkeypatch.setattr(example, "train", interrupted)
    with pytest.raises(KeyboardInterrupt):
        example.main(VECTOR_FLAGS)
    (run,) = (tmp_path / "results" / "cleanrl_ippo_vector").iterdir()
    assert (run / "run.json").exists()
    lines = (run / "progress.csv").read_text().splitlines()
    assert len(lines) == 2 and lines[0].startswith("update,env_steps")  # header and one row


def test_cleanrl_vector_same_seed_same_run():
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    example = load_example("cleanrl_ippo_vector")
    parsed = example.parse_args([*VECTOR_FLAGS, "--save", "false", "--eval-episodes", "0"])
    first, _ = example.run(parsed.args, parsed.backend, progress=False)
    second, _ = example.run(parsed.args, parsed.backend, progress=False)
    keys = ("policy_loss", "value_loss", "train_return", "episodes")
    assert [[r[k] for k in keys] for r in first.history] == [
        [r[k] for k in keys] for r in second.history
    ]


def test_cleanrl_vector_flags_are_the_pettingzoo_examples_with_vector_defaults(capsys):
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    example = load_example("cleanrl_ippo_vector")
    parsed = example.parse_args([])
    assert parsed.backend == "numba"
    assert (parsed.args.num_envs, parsed.args.num_steps) == (64, 32)
    assert parsed.args.output_dir == "results/cleanrl_ippo_vector"
    pettingzoo = load_example("cleanrl_ippo").parse_args([])
    assert parsed.args.num_updates == pettingzoo.num_updates
    assert example.parse_args(["--backend", "pymunk", "--num-herders", "2"]).backend == "pymunk"
    for flags in (["--backend", "jax"], ["--num-envs", "0"]):
        with pytest.raises(SystemExit) as exit_info:
            example.parse_args(flags)
        assert exit_info.value.code == 2
    assert "--num-envs: " in capsys.readouterr().err


def test_torchrl_env_without_its_extra_names_it(tmp_path):
    code = (
        "import sys\n"
        "sys.modules.update(dict.fromkeys(['torch', 'torchrl', 'tensordict']))\n"
        "from herd_marl.envs import herding_v0\n"
        "herding_v0.torchrl_env(num_envs=2)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 1
    assert "herding_v0.torchrl_env needs the 'torchrl' extra" in done.stderr
    assert "pip install -e '.[torchrl]'" in done.stderr
