"""Smoke tests of the learner integrations: one short iteration per library.

Each library's tests run (a) the snippet of the site's tutorial page
``docs/site/tutorials/use_with_your_learner.md``, extracted from the Markdown and executed
exactly as written, and (b) the matching script in ``examples/`` with a
tiny budget. Both must produce finite losses and a finite episode return. A library whose extra
is not installed is skipped with the ``pip install`` line that brings it.
"""

from __future__ import annotations

import math
import re
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _examples import load_example

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "site" / "tutorials" / "use_with_your_learner.md"
README = ROOT / "README.md"

_BLOCK = re.compile(r"^## (?P<title>[^\n]+)\n(?P<body>.*?)(?=^## |\Z)", re.M | re.S)
_FENCE = re.compile(r"^```(?P<lang>\w+)\n(?P<code>.*?)^```$", re.M | re.S)


def snippets(text: str) -> dict[str, tuple[str, str]]:
    """Map each ``##`` heading's first word (RLlib, TorchRL, ...) to (language, code)."""
    found: dict[str, tuple[str, str]] = {}
    for block in _BLOCK.finditer(text):
        fence = _FENCE.search(block["body"])
        if fence is not None:
            found[block["title"].split(":")[0].split()[0]] = (fence["lang"], fence["code"])
    return found


SNIPPETS = snippets(DOC.read_text())


def _skip_without(module: str, extra: str) -> None:
    pytest.importorskip(
        module, reason=f"extra '{extra}' not installed: pip install -e '.[{extra}]'"
    )


def run_snippet(title: str) -> dict[str, Any]:
    """Execute the Python snippet under heading ``title``; return its namespace."""
    lang, code = SNIPPETS[title]
    assert lang == "python"
    namespace: dict[str, Any] = {"__name__": "__snippet__"}
    exec(compile(code, f"{DOC.name}:{title}", "exec"), namespace)
    return namespace


def assert_finite(*values: float) -> None:
    for value in values:
        assert isinstance(value, float | int), value
        assert math.isfinite(value), values


def test_doc_has_the_five_snippets() -> None:
    assert set(SNIPPETS) == {"RLlib", "TorchRL", "BenchMARL", "Stable-Baselines3", "CleanRL-style"}
    assert SNIPPETS["CleanRL-style"][0] == "bash"


def test_readme_links_the_tutorial() -> None:
    """The README keeps no copy of the snippets: it links the page that has them."""
    text = README.read_text()
    assert "tutorials/use_with_your_learner" in text
    assert "PPOConfig" not in text and "PettingZooWrapper" not in text


# ----------------------------------------------------------------------------- RLlib
@pytest.fixture(scope="module")
def ray_session() -> Iterator[None]:
    """One local Ray instance for the RLlib tests (starting Ray costs seconds)."""
    _skip_without("ray.rllib", "rllib")
    import ray

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_rllib_snippet(ray_session: None) -> None:
    ns = run_snippet("RLlib")
    assert_finite(float(ns["episode_return"]), float(ns["loss"]))
    assert set(ns["result"]["learners"]) >= {"shared"}


def test_rllib_example(ray_session: None) -> None:
    example = load_example("rllib_ppo")
    (summary,) = example.main(
        [
            "--iterations",
            "1",
            "--train-batch-size",
            "800",
            "--minibatch-size",
            "200",
            "--num-epochs",
            "1",
            "--num-herders",
            "3",
        ]
    )
    assert summary.env_steps >= 800
    assert_finite(summary.team_return, summary.total_loss, summary.policy_loss, summary.vf_loss)
    assert 0.0 <= summary.success_rate <= 1.0


# ----------------------------------------------------------------------------- TorchRL
def test_torchrl_snippet() -> None:
    _skip_without("torchrl", "torchrl")
    ns = run_snippet("TorchRL")
    assert_finite(ns["episode_return"], ns["loss"])
    assert ns["batch"]["next", "herder", "reward"].shape == (400, 3, 1)


def test_torchrl_example() -> None:
    _skip_without("torchrl", "torchrl")
    example = load_example("torchrl_ippo")
    (summary,) = example.train(
        iterations=1, frames_per_batch=400, minibatch_size=200, num_epochs=1, num_herders=2
    )
    assert summary.env_steps == 400
    assert summary.episodes >= 1
    assert_finite(
        summary.team_return, summary.loss_objective, summary.loss_critic, summary.loss_entropy
    )
    assert 0.0 <= summary.success_rate <= 1.0


# ----------------------------------------------------------------------------- SB3 + SuperSuit
def test_benchmarl_snippet(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _skip_without("benchmarl", "benchmarl")
    (tmp_path / "results" / "benchmarl").mkdir(parents=True)
    monkeypatch.chdir(tmp_path)  # the snippet writes BenchMARL's folder under results/
    experiment = run_snippet("BenchMARL")["experiment"]
    assert experiment.total_frames == 2_048 and experiment.n_iters_performed == 1
    assert experiment.state_spec is not None  # MAPPO's critic reads the global state
    (folder,) = (tmp_path / "results" / "benchmarl").glob("mappo_herding_mlp_*")
    assert list(folder.glob("*.json"))  # marl-eval's file
    (csv_folder,) = folder.glob("*/scalars")
    assert list(csv_folder.glob("*.csv"))


def test_sb3_snippet() -> None:
    _skip_without("stable_baselines3", "sb3")
    _skip_without("supersuit", "sb3")
    ns = run_snippet("Stable-Baselines3")
    assert_finite(float(ns["episode_return"]), float(ns["loss"]))
    assert ns["model"].num_timesteps == 2400


def test_sb3_example(tmp_path: Path) -> None:
    _skip_without("stable_baselines3", "sb3")
    _skip_without("supersuit", "sb3")
    example = load_example("sb3_supersuit")
    summary = example.train(
        total_timesteps=1200,
        n_steps=400,
        batch_size=400,
        n_epochs=1,
        num_vec_envs=1,
        num_herders=3,
        output_dir=str(tmp_path),
        verbose=0,
    )
    (rollout,) = summary.rollouts
    assert rollout["env_steps"] == 400
    assert rollout["episodes"] >= 1
    assert_finite(rollout["team_return"], rollout["success_rate"])
    assert_finite(summary.losses["loss"], summary.losses["value_loss"])
    assert (tmp_path / "progress.csv").exists()


def test_sb3_success_is_read_from_the_terminal_observation() -> None:
    """SuperSuit overwrites the last step's info with the reset's; d2 in the obs survives."""
    _skip_without("supersuit", "sb3")
    import numpy as np

    from herd_marl.envs import herding_v0

    example = load_example("sb3_supersuit")
    env = herding_v0.parallel_env(num_herders=2, num_sheep=10, action_type="continuous")
    obs, _ = env.reset(seed=0)
    assert float(obs["herder_0"][example.D2_INDEX]) == pytest.approx(
        np.hypot(*(env.world.sheep_positions.mean(axis=0) - env.task.goal)), abs=1e-5
    )


def test_sb3_time_limit_is_kept_apart_from_termination() -> None:
    """A truncated episode is done for SB3 and marked TimeLimit.truncated (so PPO bootstraps
    its value); an episode that ends by success is done and not marked."""
    _skip_without("stable_baselines3", "sb3")
    _skip_without("supersuit", "sb3")
    import numpy as np

    example = load_example("sb3_supersuit")
    vec = example.make_vec_env(num_herders=2, num_sheep=5, max_cycles=3, num_vec_envs=2)
    vec.reset()
    for step in range(3):
        _, _, dones, infos = vec.step(np.zeros((vec.num_envs, 2), dtype=np.float32))
        truncated = [info["TimeLimit.truncated"] for info in infos]
        if step < 2:
            assert not dones.any() and not any(truncated)
    assert dones.all() and all(truncated)
    assert all("terminal_observation" in info for info in infos)
    # a success: the flock placed on the goal terminates at the first step
    from herd_marl.envs import herding_v0

    env = herding_v0.parallel_env(num_herders=1, num_sheep=5, action_type="continuous")
    import supersuit as ss

    inner = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 1, num_cpus=0)
    vec = example.TimeLimitAwareVecEnv(inner)
    goal = env.unwrapped.task.goal
    par = inner.vec_envs[0].par_env
    par.reset(seed=0, options={"sheep_positions": goal + 0.05 * np.eye(5, 2)})
    _, _, dones, infos = vec.step(np.zeros((1, 2), dtype=np.float32))
    assert dones.all() and not infos[0]["TimeLimit.truncated"]


# ----------------------------------------------------------------------------- CleanRL-style
def test_cleanrl_snippet(tmp_path: Path) -> None:
    _skip_without("torch", "torch")
    _lang, code = SNIPPETS["CleanRL-style"]
    command = shlex.split(code.strip())
    assert command[:2] == ["python", "examples/cleanrl_ippo.py"]
    command = [sys.executable, str(ROOT / command[1]), *command[2:]]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (csv_path,) = (tmp_path / "results" / "cleanrl_ippo").glob("*/progress.csv")
    assert (csv_path.parent / "learning_curve.png").stat().st_size > 0
    assert (csv_path.parent / "run.json").exists()
    import csv

    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == 4  # 2048 steps / (2 envs x 256 steps)
    assert_finite(*(float(r[k]) for r in rows for k in ("policy_loss", "value_loss")))
    assert any(r["train_return"] and math.isfinite(float(r["train_return"])) for r in rows)
    assert math.isfinite(float(rows[-1]["eval_return"]))


def test_cleanrl_same_seed_same_run() -> None:
    _skip_without("torch", "torch")
    example = load_example("cleanrl_ippo")
    args = example.Args(
        num_herders=2,
        total_timesteps=512,
        num_envs=2,
        num_steps=256,
        update_epochs=1,
        eval_episodes=1,
        save=False,
    )
    first = example.train(args).history
    second = example.train(args).history
    keys = ("policy_loss", "value_loss", "train_return", "eval_return")
    assert [[r[k] for k in keys] for r in first] == [[r[k] for k in keys] for r in second]
    assert_finite(first[-1]["policy_loss"], first[-1]["value_loss"], first[-1]["eval_return"])


def test_cleanrl_args_flags_come_from_the_dataclass() -> None:
    _skip_without("torch", "torch")
    example = load_example("cleanrl_ippo")
    args = example.parse_args(["--num-herders", "2", "--anneal-lr", "false", "--target-kl", "0.02"])
    assert (args.num_herders, args.anneal_lr, args.target_kl) == (2, False, 0.02)
    docs = example.field_docs(example.Args)
    assert set(docs) == {f for f in example.Args.__dataclass_fields__}
    assert docs["num_herders"].startswith("M, the number of herders")
