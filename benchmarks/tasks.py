"""Follow-up tasks benchmark: random vs heuristic on tracking_v0 and hunting_v0, M in {1, 2, 3}.

The tasks are the env modules whose ``ENTRY`` declares a ``benchmark``
(:class:`herd_marl.registry.TaskBenchmark`), found by :func:`herd_marl.registry.discover`: a new
task is benchmarked, tabled and plotted from its declaration, with no edit here. Every
configuration runs the same episode seeds (``--episodes`` of them, 0, 1, ...; an episode's
seed fixes its start and, for the random policies, their actions) with the envs' default
parameters (full-length episodes of 400 steps = 20 s unless all prey are caught):

- ``random``: every live agent's action uniform in ``Box(-1, 1, (2,))`` (continuous actions),
  from a Generator seeded with the episode seed: a jittering agent, the floor;
- ``random abstract``: a uniformly random sheepdog command of ``Discrete(6)`` per agent and step
  (abstract actions; the reference point is the target or the nearest prey), so random agents
  still head for what matters one step in six;
- ``heuristic``: the task's declared heuristic, :class:`policies.heuristic.PursueAndSpread`
  (tracking) and :class:`policies.heuristic.CutOffAgainstWall` (hunting), continuous actions.

Metrics per episode are the declared :class:`~herd_marl.registry.Metric` s: tracking, the
fraction of steps on which a tracker was within the tracking radius of the target (the env's
``tracked_fraction``); hunting (5 scripted prey), the number of prey captured, whether all were,
and the time of the last capture (s; undefined without a capture). The table gives means with
95% confidence intervals (normal approximation over episodes) and the range over episodes.

Outputs: ``<out>/cells.jsonl`` (a line per finished cell: a rerun into the same ``--out``
continues after the last one), ``<out>/episodes.json`` (one record per episode),
``<out>/summary.json`` (settings, versions, table rows) and the table and figure,
``<out>/tasks.md`` and ``<out>/tasks.png``. A run writes nothing outside ``--out``; ``--docs
DIR`` (no default) also writes the table and figure into DIR, which is how the README's copies
in ``docs/`` are published (``--docs docs``). The cells are independent: ``--workers K`` runs K
at once and ``--ray-address ADDRESS`` runs them as Ray tasks, with the same records.

Usage::

    python -m benchmarks.tasks                   # 30 episodes per configuration, ~1 min
    python -m benchmarks.tasks --docs docs       # the same, and publish to docs/
    python -m benchmarks.tasks --episodes 5      # quick look
    python -m benchmarks.tasks --ray-address auto  # the cells as tasks on a running Ray cluster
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

from benchmarks.outputs import append_row, finished_rows, unusable_folder
from benchmarks.processes import add_parallel_arguments, hold, run_each
from herd_marl.config import WorldParams
from herd_marl.env import HerdMarlEnv
from herd_marl.registry import Metric, RegisteredEnv, TaskBenchmark, discover

TEAM_SIZES = (1, 2, 3)
POLICIES = ("random", "random abstract", "heuristic")
MAX_CYCLES = 400
"""Steps of an episode that does not end earlier (every env's default ``max_cycles``)."""

Policy = Callable[[HerdMarlEnv], dict[str, Any]]


def benchmarked() -> dict[str, RegisteredEnv]:
    """The envs that declare a benchmark, by name, in their declared order."""
    return {name: env for name, env in discover().items() if env.entry.benchmark is not None}


def _benchmark(task: str) -> TaskBenchmark:
    declared = benchmarked()[task].entry.benchmark
    assert declared is not None  # benchmarked() keeps only these
    return declared


def make_env(task: str, m: int, action_type: str) -> HerdMarlEnv:
    """The env of ``task`` with ``m`` learnable agents (its declared team argument) and its
    declared benchmark arguments, else default parameters."""
    env = benchmarked()[task]
    return env.parallel_env(
        **{env.entry.team_argument: m},
        **_benchmark(task).arguments,
        action_type=action_type,
        max_cycles=MAX_CYCLES,
    )


def make_policy(task: str, name: str, seed: int) -> Policy:
    """Policy ``name`` for ``task``; random ones draw from a Generator seeded by ``seed``."""
    if name == "heuristic":
        heuristic = benchmarked()[task].entry.heuristic
        assert heuristic is not None  # an EnvEntry with a benchmark has one
        return heuristic()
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
    last: dict[str, dict[str, Any]] = {}  # each agent's infos after its last step
    steps = 0
    while env.agents:
        *_, infos = env.step(policy(env))
        last.update(infos)
        steps += 1
    info = last[env.possible_agents[0]]
    record: dict[str, Any] = {
        "task": task,
        "policy": policy_name,
        "m": m,
        "seed": seed,
        "steps": steps,
        "escapes": env.unwrapped.world.escapes,
    }
    for metric in _benchmark(task).metrics:
        record[metric.key] = metric.read(info, env)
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


def _summary(metric: Metric, records: list[dict[str, Any]]) -> Any:
    """``metric`` over ``records``: the share of true values, or :func:`_stats` of the defined
    ones."""
    values = [r[metric.key] for r in records]
    if metric.summary == "share":
        return float(np.mean(values))
    return _stats([v for v in values if v is not None])


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One table row per (task, policy, M)."""
    rows = []
    for task in benchmarked():
        for name in POLICIES:
            for m in TEAM_SIZES:
                mine = [r for r in records if (r["task"], r["policy"], r["m"]) == (task, name, m)]
                row: dict[str, Any] = {"task": task, "policy": name, "m": m}
                for metric in _benchmark(task).metrics:
                    row[metric.key] = _summary(metric, mine)
                rows.append(row)
    return rows


def _cell(stats: dict[str, Any], digits: int) -> str:
    if not stats["n"]:
        return "-"
    return (
        f"{stats['mean']:.{digits}f} ± {stats['ci95']:.{digits}f} "
        f"({stats['min']:.{digits}f}-{stats['max']:.{digits}f})"
    )


def _value(metric: Metric, summary: Any) -> str:
    """A table cell: a share as a fraction, else mean ± CI (range)."""
    return f"{summary:.2f}" if metric.summary == "share" else _cell(summary, 2)


def _table(task: str, rows: list[dict[str, Any]]) -> list[str]:
    """The lines of ``task``'s table: policies by team size for one metric, else a row per
    (policy, M) with a column per metric (shares right-aligned, as numbers)."""
    declared = _benchmark(task)
    mine = [r for r in rows if r["task"] == task]
    lines = [f"### {task}: {declared.title}", ""]
    if len(declared.metrics) == 1:
        (metric,) = declared.metrics
        lines += [
            "| policy | " + " | ".join(f"M = {m}" for m in TEAM_SIZES) + " |",
            "|---|" + "---|" * len(TEAM_SIZES),
        ]
        for name in POLICIES:
            cells = [_value(metric, r[metric.key]) for r in mine if r["policy"] == name]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        return lines
    lines += [
        "| policy | M | " + " | ".join(metric.column for metric in declared.metrics) + " |",
        "|---|---:|"
        + "".join("---:|" if metric.summary == "share" else "---|" for metric in declared.metrics),
    ]
    for r in mine:
        cells = [_value(metric, r[metric.key]) for metric in declared.metrics]
        lines.append(f"| {r['policy']} | {r['m']} | " + " | ".join(cells) + " |")
    return lines


def to_markdown(rows: list[dict[str, Any]], episodes: int) -> str:
    """One table per benchmarked task (tracking, hunting), then a caption."""
    lines: list[str] = []
    for task in benchmarked():
        lines += [*_table(task, rows), ""]
    declared = [_benchmark(task) for task in benchmarked()]
    ends = " or ".join(b.ends_early for b in declared if b.ends_early)
    notes = "".join(f" {b.note}" for b in declared if b.note)
    seconds = MAX_CYCLES * WorldParams().dt
    lines.append(
        f"Mean ± 95% confidence interval (range) over {episodes} episodes (seeds 0-"
        f"{episodes - 1}) per cell; default parameters; episodes of {MAX_CYCLES} steps "
        f"({seconds:g} s)" + (f" unless {ends}" if ends else "") + f".{notes} From "
        "`python -m benchmarks.tasks`."
    )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """A panel against M per drawn metric (:attr:`Metric.panel`) of every benchmarked task:
    tracked fraction, captures per episode, time to last capture."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        (task, metric, f"{task}: {metric.panel}")
        for task in benchmarked()
        for metric in _benchmark(task).metrics
        if metric.panel is not None
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.6), squeeze=False)
    for ax, (task, metric, title) in zip(axes[0], panels, strict=True):
        key = metric.key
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
        if metric.bounded:
            ax.set_ylim(-0.02, 1.02)
    axes[0][0].legend(loc="center right", fontsize=8)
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


def run(
    episodes: int, out: Path, workers: int = 1, ray_address: str | None = None
) -> list[dict[str, Any]]:
    """Every (task, policy, M, seed) episode, in that order. A (task, policy, M) cell's
    episodes are one line of ``<out>/cells.jsonl``, appended as the cell finishes, so a killed
    run keeps its finished cells (a cell of another ``--episodes`` is refused); the cells run
    here, in ``workers`` local processes or as Ray tasks (:func:`benchmarks.processes.run_each`),
    with the same records."""
    cells = [(task, name, m) for task in benchmarked() for name in POLICIES for m in TEAM_SIZES]
    path = out / "cells.jsonl"
    done = {(r["task"], r["policy"], r["m"]): r for r in finished_rows(path)}
    for key, row in done.items():
        if row["episodes"] != episodes:
            raise SystemExit(
                f"{path} holds the cell {key} with {row['episodes']} episodes, not {episodes}; "
                "give another --out or remove it"
            )
    todo = [cell for cell in cells if cell not in done]
    parts = run_each(run_cell, [(cell, episodes) for cell in todo], workers, ray_address)
    with path.open("a") as f, tqdm(total=len(cells), initial=len(cells) - len(todo)) as bar:
        for i, records in parts:
            task, name, m = todo[i]
            row = {"task": task, "policy": name, "m": m, "episodes": episodes}
            done[todo[i]] = {**row, "records": records}
            append_row(f, done[todo[i]])
            bar.set_postfix_str(f"last: {task} {name} M={m}")
            bar.update()
    return [record for cell in cells for record in done[cell]["records"]]


def run_cell(spec: tuple[tuple[str, str, int], int]) -> list[dict[str, Any]]:
    """The records of one cell's episodes (seeds 0 to ``episodes`` - 1): ``spec`` is
    ``((task, policy, M), episodes)``."""
    (task, name, m), episodes = spec
    return [run_episode(task, m, name, seed) for seed in range(episodes)]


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
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--episodes", type=int, default=30, help="episodes (seeds) per cell")
    parser.add_argument(
        "--out", type=Path, default=Path("results/tasks"), help="folder of the results"
    )
    parser.add_argument(
        "--docs",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write tasks.md and tasks.png into DIR (the README's copies are in docs/: "
        "--docs docs); None: a run writes only into --out",
    )
    add_parallel_arguments(parser, "cells")
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error(f"--episodes must be >= 2 (confidence intervals), got {args.episodes}")
    for flag, folder in (("--out", args.out), ("--docs", args.docs)):
        problem = unusable_folder(folder) if folder is not None else None
        if problem is not None:
            parser.error(f"{flag} {folder} is not usable: {problem}")
    with hold(args.out):
        records = run(args.episodes, args.out, args.workers, args.ray_address)
        rows = summarise(records)
        table = to_markdown(rows, args.episodes)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "episodes.json").write_text(json.dumps(records, indent=1))
        summary = {
            "episodes_per_cell": args.episodes,
            "team_sizes": list(TEAM_SIZES),
            "max_cycles": MAX_CYCLES,
            "env_arguments": {task: dict(_benchmark(task).arguments) for task in benchmarked()},
            "action_types": {
                "random": "continuous",
                "random abstract": "abstract",
                "heuristic": "continuous",
            },
            "heuristics": {task: repr(make_policy(task, "heuristic", 0)) for task in benchmarked()},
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
