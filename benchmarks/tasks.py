"""Follow-up tasks benchmark: random vs heuristic on tracking_v0 and hunting_v0, M in {1, 2, 3}.

Every configuration runs the same episode seeds (``--episodes`` of them, 0, 1, ...; an episode's
seed fixes its start and, for the random policies, their actions) with the envs' default
parameters (full-length episodes of 400 steps = 20 s unless all prey are caught):

- ``random``: every live agent's action uniform in ``Box(-1, 1, (2,))`` (continuous actions),
  from a Generator seeded with the episode seed: a jittering agent, the floor;
- ``random abstract``: a uniformly random sheepdog command of ``Discrete(6)`` per agent and step
  (abstract actions; the reference point is the target or the nearest prey), so random agents
  still head for what matters one step in six;
- ``heuristic``: :class:`policies.heuristic.PursueAndSpread` (tracking) and
  :class:`policies.heuristic.CutOffAgainstWall` (hunting), continuous actions.

Metrics per episode: tracking, the fraction of steps on which a tracker was within the tracking
radius of the target (the env's ``tracked_fraction``); hunting (5 scripted prey), the number of
prey captured, whether all were, and the time of the last capture (s; undefined without a
capture). The table gives means with 95% confidence intervals (normal approximation over
episodes) and the range over episodes.

Outputs: ``<out>/episodes.json`` (one record per episode), ``<out>/summary.json`` (settings,
versions, table rows) and the table and figure, ``<out>/tasks.md`` and ``<out>/tasks.png``. A run
writes nothing outside ``--out``; ``--docs DIR`` (no default) also writes the table and figure
into DIR, which is how the README's copies in ``docs/`` are published (``--docs docs``).

Usage::

    python -m benchmarks.tasks                   # 30 episodes per configuration, ~1 min
    python -m benchmarks.tasks --docs docs       # the same, and publish to docs/
    python -m benchmarks.tasks --episodes 5      # quick look
"""

from __future__ import annotations

import argparse
import json
import math
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.outputs import unusable_folder
from herd_marl.env import HerdMarlEnv
from herd_marl.envs import hunting_v0, tracking_v0
from policies.heuristic import CutOffAgainstWall, PursueAndSpread

TEAM_SIZES = (1, 2, 3)
POLICIES = ("random", "random abstract", "heuristic")
TASKS = ("tracking_v0", "hunting_v0")
NUM_PREY = 5

Policy = Callable[[HerdMarlEnv], dict[str, Any]]


def make_env(task: str, m: int, action_type: str) -> HerdMarlEnv:
    """The env of ``task`` with ``m`` learnable agents and default parameters."""
    if task == "tracking_v0":
        return tracking_v0.parallel_env(num_trackers=m, action_type=action_type)
    return hunting_v0.parallel_env(num_hunters=m, num_prey=NUM_PREY, action_type=action_type)


def make_policy(task: str, name: str, seed: int) -> Policy:
    """Policy ``name`` for ``task``; random ones draw from a Generator seeded by ``seed``."""
    if name == "heuristic":
        return PursueAndSpread() if task == "tracking_v0" else CutOffAgainstWall()
    rng = np.random.default_rng(seed)
    if name == "random abstract":

        def random_commands(env: HerdMarlEnv) -> dict[str, Any]:
            return {a: int(rng.integers(6)) for a in env.agents}

        return random_commands

    def random_actions(env: HerdMarlEnv) -> dict[str, Any]:
        return {a: rng.uniform(-1.0, 1.0, 2).astype(np.float32) for a in env.agents}

    return random_actions


def run_episode(task: str, m: int, policy_name: str, seed: int) -> dict[str, Any]:
    """One episode; returns its record (configuration, seed, steps and the task's metrics)."""
    env = make_env(task, m, "abstract" if policy_name == "random abstract" else "continuous")
    policy = make_policy(task, policy_name, seed)
    env.reset(seed=seed)
    infos: dict[str, dict[str, Any]] = {}
    steps = 0
    while env.agents:
        *_, infos = env.step(policy(env))
        steps += 1
    info = infos[env.possible_agents[0]]
    record: dict[str, Any] = {
        "task": task,
        "policy": policy_name,
        "m": m,
        "seed": seed,
        "steps": steps,
        "escapes": info["escapes"],
    }
    if task == "tracking_v0":
        record["tracked_fraction"] = info["tracked_fraction"]
    else:
        dt = env.unwrapped.task.world_params.dt
        last = info["last_capture_step"]
        record["captures"] = info["captured"]
        record["all_caught"] = info["remaining"] == 0
        record["time_to_last_capture_s"] = None if last is None else last * dt
    env.close()
    return record


def _stats(values: list[float]) -> dict[str, float | int | None]:
    """Mean, 95% CI half-width (normal approximation), min, max and count of ``values``."""
    if not values:
        return {"mean": None, "ci95": None, "min": None, "max": None, "n": 0}
    array = np.asarray(values, dtype=np.float64)
    half = 1.96 * float(array.std(ddof=1)) / math.sqrt(len(array)) if len(array) > 1 else 0.0
    return {
        "mean": float(array.mean()),
        "ci95": half,
        "min": float(array.min()),
        "max": float(array.max()),
        "n": len(array),
    }


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One table row per (task, policy, M)."""
    rows = []
    for task in TASKS:
        for name in POLICIES:
            for m in TEAM_SIZES:
                mine = [r for r in records if (r["task"], r["policy"], r["m"]) == (task, name, m)]
                row: dict[str, Any] = {"task": task, "policy": name, "m": m}
                if task == "tracking_v0":
                    row["tracked_fraction"] = _stats([r["tracked_fraction"] for r in mine])
                else:
                    row["captures"] = _stats([r["captures"] for r in mine])
                    row["all_caught"] = float(np.mean([r["all_caught"] for r in mine]))
                    row["time_to_last_capture_s"] = _stats(
                        [
                            r["time_to_last_capture_s"]
                            for r in mine
                            if r["time_to_last_capture_s"] is not None
                        ]
                    )
                rows.append(row)
    return rows


def _cell(stats: dict[str, Any], digits: int) -> str:
    if not stats["n"]:
        return "-"
    return (
        f"{stats['mean']:.{digits}f} ± {stats['ci95']:.{digits}f} "
        f"({stats['min']:.{digits}f}-{stats['max']:.{digits}f})"
    )


def to_markdown(rows: list[dict[str, Any]], episodes: int) -> str:
    """The benchmark's two tables (tracking, hunting) with a caption."""
    lines = [
        "### tracking_v0: fraction of steps tracked",
        "",
        "| policy | M = 1 | M = 2 | M = 3 |",
        "|---|---|---|---|",
    ]
    for name in POLICIES:
        cells = [
            _cell(r["tracked_fraction"], 2)
            for r in rows
            if (r["task"], r["policy"]) == ("tracking_v0", name)
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"### hunting_v0: {NUM_PREY} scripted prey",
        "",
        "| policy | M | captures per episode | all caught | time to last capture (s) |",
        "|---|---:|---|---:|---|",
    ]
    for r in rows:
        if r["task"] != "hunting_v0":
            continue
        lines.append(
            f"| {r['policy']} | {r['m']} | {_cell(r['captures'], 2)} | {r['all_caught']:.2f} | "
            f"{_cell(r['time_to_last_capture_s'], 2)} |"
        )
    lines += [
        "",
        f"Mean ± 95% confidence interval (range) over {episodes} episodes (seeds 0-"
        f"{episodes - 1}) per cell; default parameters; episodes of 400 steps "
        "(20 s) unless every prey is caught. Time to last capture is over the episodes with at "
        "least one capture ('-': none had one). From `python -m benchmarks.tasks`.",
    ]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Three panels against M: tracked fraction, captures per episode, time to last capture."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("tracking_v0", "tracked_fraction", "tracking_v0: fraction of steps tracked"),
        ("hunting_v0", "captures", f"hunting_v0: prey captured (of {NUM_PREY})"),
        ("hunting_v0", "time_to_last_capture_s", "hunting_v0: time to last capture (s)"),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, (task, key, title) in zip(axes, panels, strict=True):
        for k, name in enumerate(POLICIES):
            mine = [r for r in rows if (r["task"], r["policy"]) == (task, name)]
            xs = [r["m"] + (k - 1) * 0.12 for r in mine if r[key]["n"]]
            means = [r[key]["mean"] for r in mine if r[key]["n"]]
            errors = [r[key]["ci95"] for r in mine if r[key]["n"]]
            lows = [r[key]["mean"] - r[key]["min"] for r in mine if r[key]["n"]]
            highs = [r[key]["max"] - r[key]["mean"] for r in mine if r[key]["n"]]
            colour = f"C{k}"
            ax.errorbar(xs, means, yerr=[lows, highs], fmt="none", ecolor=colour, alpha=0.35)
            ax.errorbar(xs, means, yerr=errors, fmt="o-", color=colour, capsize=3, label=name)
        ax.set_xticks(TEAM_SIZES)
        ax.set_xlabel("M (agents)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(loc="center right", fontsize=8)
    fig.text(
        0.5,
        0.005,
        "dots: mean with 95% CI; faint bars: range over episodes",
        ha="center",
        fontsize=8,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(episodes: int) -> list[dict[str, Any]]:
    """Every (task, policy, M, seed) episode, with a progress bar."""
    jobs = [
        (task, m, name, seed)
        for task in TASKS
        for name in POLICIES
        for m in TEAM_SIZES
        for seed in range(episodes)
    ]
    return [run_episode(*job) for job in tqdm(jobs, desc="tasks", unit="episode")]


def _versions() -> dict[str, str]:
    import gymnasium
    import pettingzoo
    import pymunk

    import herd_marl

    return {
        "python": platform.python_version(),
        "herd_marl": herd_marl.__version__,
        "numpy": np.__version__,
        "pettingzoo": pettingzoo.__version__,
        "gymnasium": gymnasium.__version__,
        "pymunk": pymunk.version,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=30, help="episodes (seeds) per cell")
    parser.add_argument("--out", type=Path, default=Path("results/tasks"))
    parser.add_argument(
        "--docs",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write tasks.md and tasks.png into DIR (the README's copies are in docs/: "
        "--docs docs); without it a run writes only into --out",
    )
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error(f"--episodes must be >= 2 (confidence intervals), got {args.episodes}")
    for flag, folder in (("--out", args.out), ("--docs", args.docs)):
        problem = unusable_folder(folder) if folder is not None else None
        if problem is not None:
            parser.error(f"{flag} {folder} is not usable: {problem}")
    records = run(args.episodes)
    rows = summarise(records)
    table = to_markdown(rows, args.episodes)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "episodes.json").write_text(json.dumps(records, indent=1))
    summary = {
        "episodes_per_cell": args.episodes,
        "team_sizes": list(TEAM_SIZES),
        "num_prey": NUM_PREY,
        "action_types": {
            "random": "continuous",
            "random abstract": "abstract",
            "heuristic": "continuous",
        },
        "heuristics": {
            "tracking_v0": repr(PursueAndSpread()),
            "hunting_v0": repr(CutOffAgainstWall()),
        },
        "versions": _versions(),
        "rows": rows,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    targets = [args.out] + ([args.docs] if args.docs is not None else [])
    for folder in targets:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "tasks.md").write_text(table)
        plot(rows, folder / "tasks.png")
    print(table)


if __name__ == "__main__":
    main()
