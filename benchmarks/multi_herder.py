"""Multi-herder benchmark: IPPO (policies/ippo.py) vs the drive-from-behind heuristic.

For M = 2 and 3 herders and N = 10 sheep on herding_v0 (continuous actions, constrained starts):
- IPPO with parameter sharing, trained from several seeds by the CleanRL-style trainer's own
  ``train`` (:mod:`policies.ippo`, the trainer of ``examples/cleanrl_ippo.py``); every
  ``eval_every`` updates its deterministic policy (mean action) runs ``eval_episodes`` episodes
  from fixed start seeds: success rate and time-to-goal against environment steps;
- the scripted :class:`policies.heuristic.DriveFromBehind` with the same M and N, and uniformly
  random actions (the floor), on the same curve starts;
- after training, every policy runs ``final_episodes`` more episodes from held-out start seeds
  (never used during training or for the curves): the table's numbers.

Outputs (``--out``, default ``results/multi_herder``): ``runs/ippo_M<m>_seed<s>.csv`` (one row
per update, written as each run ends, so an interrupted benchmark resumes where it stopped),
``final.csv`` (one row per policy, M and seed), ``summary.json`` (settings, versions, table) and
the figure and table ``multi_herder.png`` and ``multi_herder.md``. A run writes nothing outside
``--out``; ``--docs DIR`` (no default) also copies the figure and table into DIR, which is how
the site's copies in ``docs/`` are published (``--docs docs``).

Usage::

    python -m benchmarks.multi_herder                     # default budget, ~12 min on 2 cores
    python -m benchmarks.multi_herder --docs docs         # the same, and publish to docs/
    python -m benchmarks.multi_herder --seeds 1 2 --total-timesteps 50000   # a quick look
    python -m benchmarks.multi_herder --backend vector    # train on the batched vector env

``--backend vector`` trains with :mod:`policies.ippo_vector`: the same algorithm, arguments and
batches (``num_envs`` envs x ``num_steps`` steps per update), with the ``num_envs`` envs stepped
by one ``herding_v0.vector_env`` (numba backend) instead of a loop of PettingZoo envs; the
curves and the held-out table still evaluate on the PettingZoo env, on the same starts.

Needs the ``torch`` extra: ``pip install -e '.[torch]'``.

The study over M in {1, 2, 3, 5} and N in {5, 10, 30, 100}, with the scripted, tabular and deep
learners (BenchMARL's IPPO and MAPPO among them) in every cell, is :mod:`benchmarks.scaling`.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.outputs import unusable_folder
from benchmarks.processes import add_parallel_arguments, hold, run_each
from herd_marl.extras import missing_extra
from policies.heuristic import DriveFromBehind

CURVE_COLUMNS = ("env_steps", "eval_success_rate", "eval_time_to_goal_s", "eval_return")


BACKENDS = ("pettingzoo", "vector")
"""Where IPPO trains: a loop of PettingZoo envs (:mod:`policies.ippo`) or the vector env
(:mod:`policies.ippo_vector`)."""


def load_trainer(backend: str = "pettingzoo") -> ModuleType:
    """The IPPO trainer of ``backend``, :mod:`policies.ippo` or :mod:`policies.ippo_vector`
    (imported here, not at the top, so that ``--help`` and the pure helpers work without torch;
    without it, exit naming the extra)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is not one of {BACKENDS}")
    try:
        if backend == "vector":
            from policies import ippo_vector as trainer
        else:
            from policies import ippo as trainer
    except ModuleNotFoundError as error:
        raise SystemExit(
            missing_extra(error, "torch", "python -m benchmarks.multi_herder")
        ) from error
    return trainer


def heuristic_policy() -> Callable[[Any, Mapping[str, Any]], dict[str, Any]]:
    """DriveFromBehind as an (env, observations) -> actions policy."""
    herders = DriveFromBehind()
    return lambda env, observations: herders(env)


def random_policy(seed: int) -> Callable[[Any, Mapping[str, Any]], dict[str, Any]]:
    """Uniform random actions in the box, from one seeded Generator."""
    rng = np.random.default_rng(seed)
    return lambda env, observations: {
        a: rng.uniform(-1.0, 1.0, size=2).astype(np.float32) for a in env.agents
    }


def _read_rows(path: Path) -> list[dict[str, float]]:
    with path.open() as handle:
        return [
            {k: float(v) if v != "" else math.nan for k, v in row.items()}
            for row in csv.DictReader(handle)
        ]


def _evaluation_row(policy: str, m: int, seed: int | None, result: Any) -> dict[str, Any]:
    return {
        "policy": policy,
        "num_herders": m,
        "seed": "" if seed is None else seed,
        "success_rate": result.success_rate,
        "time_to_goal_s": result.time_to_goal_s,
        "mean_return": result.mean_return,
        "episodes": result.episodes,
    }


def run_benchmark(options: argparse.Namespace) -> dict[str, Any]:
    """Train and evaluate everything ``options`` ask for; write the outputs; return the summary."""
    ippo = load_trainer(options.backend)
    out = Path(options.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)

    def args_for(m: int, seed: int) -> Any:
        return ippo.Args(
            seed=seed,
            num_herders=m,
            num_sheep=options.sheep,
            total_timesteps=options.total_timesteps,
            eval_every=options.eval_every,
            eval_episodes=options.eval_episodes,
            eval_seed=options.curve_seed,
            save=False,
        )

    curves: dict[tuple[int, int], list[dict[str, float]]] = {}
    baselines: dict[tuple[str, int], Any] = {}
    final_rows: list[dict[str, Any]] = []
    train_seconds: dict[tuple[int, int], float] = {}
    resumed: list[tuple[int, int]] = []
    started = time.time()
    runs = []
    for m in options.herders:
        base = args_for(m, options.seeds[0])
        for name, policy in (("heuristic", heuristic_policy()), ("random", random_policy(0))):
            baselines[(name, m)] = ippo.evaluate(
                policy, base, options.eval_episodes, options.curve_seed
            )
            final = ippo.evaluate(policy, base, options.final_episodes, options.final_seed)
            final_rows.append(_evaluation_row(name, m, None, final))
        for seed in options.seeds:
            args = args_for(m, seed)
            csv_path = out / "runs" / f"ippo_M{m}_seed{seed}.csv"
            meta_path = csv_path.with_suffix(".json")
            meta = {"args": dataclasses.asdict(args), "backend": options.backend}
            if (
                csv_path.exists()
                and meta_path.exists()
                and _same_run(json.loads(meta_path.read_text()), meta)
            ):
                resumed.append((m, seed))
            else:
                place = len(runs) % options.workers + 1  # a line under the runs' bar
                runs.append(SeedRun(options.backend, args, str(csv_path), options.final_episodes,
                                    options.final_seed, meta, place))  # fmt: skip
    # the seeds train here, in --workers local processes or as Ray tasks; each writes its own
    # curve and metadata as it finishes, and a rerun reuses them
    with tqdm(total=len(runs), unit="run", desc="IPPO seed runs") as bar:
        for _ in run_each(train_seed, runs, options.workers, options.ray_address):
            bar.update()
    for m in options.herders:
        for seed in options.seeds:
            csv_path = out / "runs" / f"ippo_M{m}_seed{seed}.csv"
            saved = json.loads(csv_path.with_suffix(".json").read_text())
            curves[(m, seed)] = _read_rows(csv_path)
            final_rows.append(saved["final"])
            train_seconds[(m, seed)] = saved["seconds"]
    final_rows.sort(key=lambda r: (r["num_herders"], r["policy"] == "ippo"))

    _write_final_csv(out / "final.csv", final_rows)
    table = summarise(final_rows, curves, options)
    figure = out / "multi_herder.png"
    plot(figure, curves, baselines, options)
    markdown = out / "multi_herder.md"
    wall = time.time() - started
    markdown.write_text(render_markdown(table, options, curves, wall, train_seconds, len(resumed)))
    summary = {
        "settings": vars(options),
        "versions": ippo.versions() | {"platform": platform.platform()},
        "table": table,
        "train_seconds": {f"M{m}_seed{s}": v for (m, s), v in train_seconds.items()},
        "wall_seconds": wall,
        "resumed_runs": [f"M{m}_seed{s}" for m, s in resumed],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    if options.docs is not None:
        docs = Path(options.docs)
        docs.mkdir(parents=True, exist_ok=True)
        (docs / "multi_herder.png").write_bytes(figure.read_bytes())
        (docs / "multi_herder.md").write_text(markdown.read_text())
    return summary


@dataclasses.dataclass(frozen=True)
class SeedRun:
    """One IPPO seed run, as :func:`train_seed` takes it (here, in a pool or on Ray)."""

    backend: str
    args: Any
    csv_path: str
    final_episodes: int
    final_seed: int
    meta: dict[str, Any]
    position: int = 1


def train_seed(run: SeedRun) -> float:
    """Train one seed (a progress bar of its env steps), evaluate it on the held-out starts
    and write its curve (``.csv``) and metadata with the final row (``.json``, last: its
    presence marks the run finished); returns its training seconds."""
    ippo = load_trainer(run.backend)
    steps = run.args.num_updates * run.args.batch_size
    label = f"IPPO M={run.args.num_herders} seed {run.args.seed}"
    with tqdm(total=steps, unit="step", desc=label, position=run.position, leave=False) as bar:
        result = ippo.train(run.args, on_update=lambda _row: bar.update(run.args.batch_size))
    final = ippo.evaluate(
        ippo.agent_policy(result.agent), run.args, run.final_episodes, run.final_seed
    )
    row = _evaluation_row("ippo", run.args.num_herders, run.args.seed, final)
    csv_path = Path(run.csv_path)
    ippo.write_csv(csv_path, result.history)
    csv_path.with_suffix(".json").write_text(
        json.dumps({**run.meta, "final": row, "seconds": result.seconds}, indent=2)
    )
    return float(result.seconds)


def _same_run(saved: Mapping[str, Any], meta: Mapping[str, Any]) -> bool:
    """Whether a saved run's metadata is the run ``meta`` asks for (runs saved before the
    backend option trained on PettingZoo envs)."""
    return saved["args"] == meta["args"] and saved.get("backend", "pettingzoo") == meta["backend"]


def _write_final_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def steps_to_reach(history: Sequence[Mapping[str, float]], level: float) -> float:
    """First env step at which the curve's evaluation success rate is >= ``level`` (NaN: never)."""
    for row in history:
        if not math.isnan(row["eval_success_rate"]) and row["eval_success_rate"] >= level:
            return row["env_steps"]
    return math.nan


def summarise(
    final_rows: Sequence[Mapping[str, Any]],
    curves: Mapping[tuple[int, int], Sequence[Mapping[str, float]]],
    options: argparse.Namespace,
) -> list[dict[str, Any]]:
    """One table row per (M, policy): held-out success and time-to-goal, seed ranges for IPPO."""
    table: list[dict[str, Any]] = []
    for m in options.herders:
        for policy in ("heuristic", "random", "ippo"):
            rows = [r for r in final_rows if r["policy"] == policy and r["num_herders"] == m]
            success = [float(r["success_rate"]) for r in rows]
            times = [float(r["time_to_goal_s"]) for r in rows]
            finite_times = [t for t in times if not math.isnan(t)]
            entry: dict[str, Any] = {
                "num_herders": m,
                "policy": policy,
                "seeds": len(rows),
                "success_mean": float(np.mean(success)),
                "success_min": float(np.min(success)),
                "success_max": float(np.max(success)),
                "time_to_goal_mean_s": float(np.mean(finite_times)) if finite_times else math.nan,
                "time_to_goal_min_s": float(np.min(finite_times)) if finite_times else math.nan,
                "time_to_goal_max_s": float(np.max(finite_times)) if finite_times else math.nan,
            }
            if policy == "ippo":
                reach = [steps_to_reach(curves[(m, s)], 0.9) for s in options.seeds]
                entry["steps_to_0.9"] = reach
            table.append(entry)
    return table


def _fmt_range(mean: float, low: float, high: float, digits: int, seeds: int) -> str:
    if math.isnan(mean):
        return "-"
    if seeds <= 1 or low == high:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ({low:.{digits}f}-{high:.{digits}f})"


def render_markdown(
    table: Sequence[Mapping[str, Any]],
    options: argparse.Namespace,
    curves: Mapping[tuple[int, int], Sequence[Mapping[str, float]]],
    wall_seconds: float,
    train_seconds: Mapping[tuple[int, int], float],
    resumed: int = 0,
) -> str:
    """The table for the docs site, with the settings that produced it."""
    lines = [
        "| M herders | policy | success rate | time-to-goal (s) | IPPO env steps to 0.9 "
        "(per seed) |",
        "|---|---|---|---|---|",
    ]
    names = {
        "heuristic": "drive-from-behind heuristic",
        "random": "random actions",
        "ippo": f"IPPO, {len(options.seeds)} seeds",
    }
    for row in table:
        reach = row.get("steps_to_0.9")
        reach_text = (
            ", ".join("never" if math.isnan(s) else f"{int(s):,}" for s in reach)
            if reach is not None
            else ""
        )
        success = _fmt_range(
            row["success_mean"], row["success_min"], row["success_max"], 2, row["seeds"]
        )
        duration = _fmt_range(
            row["time_to_goal_mean_s"],
            row["time_to_goal_min_s"],
            row["time_to_goal_max_s"],
            1,
            row["seeds"],
        )
        lines.append(
            f"| {row['num_herders']} | {names[row['policy']]} | {success} | {duration} | "
            f"{reach_text} |"
        )
    per_run = list(train_seconds.values())
    trained_steps = sorted({int(rows[-1]["env_steps"]) for rows in curves.values() if rows})
    steps_text = ", ".join(f"{n:,}" for n in trained_steps) or f"{options.total_timesteps:,}"
    timing = (
        f"IPPO training took {min(per_run):.0f}-{max(per_run):.0f} s per seed "
        f"({sum(per_run) / 60:.1f} min for all {len(per_run)} runs); "
        if per_run
        else ""
    )
    if options.backend == "vector":
        timing = (
            "IPPO trained on the vector env (numba backend, evaluated on PettingZoo). " + timing
        )
    timing += f"this invocation took {wall_seconds / 60:.1f} min on a 2-core CPU machine" + (
        f" ({resumed} of {len(per_run)} runs loaded from an earlier invocation)."
        if resumed
        else "."
    )
    lines += [
        "",
        f"N = {options.sheep} sheep, constrained starts, continuous actions, episodes of at most "
        f"400 steps (20 s). Success rate and time-to-goal (mean duration of the successful "
        f"episodes) over {options.final_episodes} held-out starts (reset seeds "
        f"{options.final_seed}-{options.final_seed + options.final_episodes - 1}, the same for "
        "every policy); for IPPO the mean over seeds with the seed range in brackets. IPPO: "
        f"{steps_text} env steps per seed (each step moves every herder), "
        f"seeds {', '.join(map(str, options.seeds))}, deterministic (mean) actions at "
        f"evaluation; steps to 0.9 are read off the {options.eval_episodes}-episode curve "
        "evaluations. " + timing,
        "",
        "Reproduce: `python -m benchmarks.multi_herder " + _command_flags(options) + "`.",
        "",
    ]
    return "\n".join(lines)


def _command_flags(options: argparse.Namespace) -> str:
    backend = "" if options.backend == "pettingzoo" else f"--backend {options.backend} "
    return backend + (
        f"--herders {' '.join(map(str, options.herders))} --sheep {options.sheep} "
        f"--seeds {' '.join(map(str, options.seeds))} "
        f"--total-timesteps {options.total_timesteps} --eval-every {options.eval_every} "
        f"--eval-episodes {options.eval_episodes} --curve-seed {options.curve_seed} "
        f"--final-episodes {options.final_episodes} --final-seed {options.final_seed}"
    )


def plot(
    path: Path,
    curves: Mapping[tuple[int, int], Sequence[Mapping[str, float]]],
    baselines: Mapping[tuple[str, int], Any],
    options: argparse.Namespace,
) -> None:
    """Success rate and time-to-goal vs env steps: IPPO seed mean with its range, baselines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    herders = list(options.herders)
    fig, axes = plt.subplots(
        2, len(herders), figsize=(5.2 * len(herders), 7.0), squeeze=False, sharex=True
    )
    for col, m in enumerate(herders):
        ax_s, ax_t = axes[0, col], axes[1, col]
        per_seed = []
        for seed in options.seeds:
            rows = [r for r in curves[(m, seed)] if not math.isnan(r["eval_success_rate"])]
            per_seed.append(
                (
                    np.array([r["env_steps"] for r in rows]),
                    np.array([r["eval_success_rate"] for r in rows]),
                    np.array([r["eval_time_to_goal_s"] for r in rows]),
                )
            )
        steps = per_seed[0][0]
        success = np.stack([s for _, s, _ in per_seed])
        times = np.stack([t for _, _, t in per_seed])
        ax_s.fill_between(steps, success.min(0), success.max(0), color="tab:blue", alpha=0.2, lw=0)
        ax_s.plot(steps, success.mean(0), color="tab:blue", label=f"IPPO ({len(per_seed)} seeds)")
        with np.errstate(all="ignore"):
            valid = ~np.isnan(times)
            counts = valid.sum(0)
            mean_t = np.where(counts > 0, np.nansum(times, 0) / np.maximum(counts, 1), np.nan)
            low_t = np.where(counts > 0, np.nanmin(np.where(valid, times, np.inf), 0), np.nan)
            high_t = np.where(counts > 0, np.nanmax(np.where(valid, times, -np.inf), 0), np.nan)
        ax_t.fill_between(steps, low_t, high_t, color="tab:blue", alpha=0.2, lw=0)
        ax_t.plot(steps, mean_t, color="tab:blue", label="IPPO")
        for name, style in (("heuristic", "--"), ("random", ":")):
            result = baselines[(name, m)]
            label = "drive-from-behind" if name == "heuristic" else "random actions"
            ax_s.axhline(result.success_rate, color="black", ls=style, lw=1.2, label=label)
            if not math.isnan(result.time_to_goal_s):
                ax_t.axhline(result.time_to_goal_s, color="black", ls=style, lw=1.2, label=label)
        ax_s.set(title=f"M = {m} herders, N = {options.sheep} sheep", ylim=(-0.03, 1.03))
        ax_s.set_ylabel("success rate")
        ax_t.set(xlabel="environment steps", ylabel="time-to-goal of successes (s)")
        ax_t.xaxis.set_major_formatter(
            matplotlib.ticker.FuncFormatter(lambda x, _pos: f"{x / 1000:.0f}k")
        )
        ax_t.set_ylim(bottom=0)
        ax_s.legend(loc="lower right", fontsize=8)
        ax_t.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        f"IPPO vs scripted herding on {options.eval_episodes} fixed starts (band: range over seeds)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Command-line flags."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--herders", type=int, nargs="+", default=[2, 3], help="values of M")
    parser.add_argument("--sheep", type=int, default=10, help="N sheep")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="IPPO seeds")
    parser.add_argument(
        "--total-timesteps", type=int, default=200_000, help="IPPO env steps per seed"
    )
    parser.add_argument("--eval-every", type=int, default=10, help="updates between curve points")
    parser.add_argument("--eval-episodes", type=int, default=20, help="episodes per curve point")
    parser.add_argument(
        "--curve-seed", type=int, default=10_000, help="first reset seed of curve evaluations"
    )
    parser.add_argument(
        "--final-episodes", type=int, default=50, help="held-out episodes per final evaluation"
    )
    parser.add_argument(
        "--final-seed", type=int, default=20_000, help="first reset seed of final evaluations"
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="pettingzoo",
        help="train IPPO on a loop of PettingZoo envs or on the batched vector env (numba)",
    )
    parser.add_argument("--out", default="results/multi_herder", help="output folder")
    add_parallel_arguments(parser, "seed runs")
    parser.add_argument(
        "--docs",
        type=Path,
        default=None,
        metavar="DIR",
        help="also copy multi_herder.md and multi_herder.png into DIR (the site's copies are "
        "in docs/: --docs docs); without it a run writes only into --out",
    )
    options = parser.parse_args(argv)
    for flag, folder in (("--out", Path(options.out)), ("--docs", options.docs)):
        problem = unusable_folder(folder) if folder is not None else None
        if problem is not None:
            parser.error(f"{flag} {folder} is not usable: {problem}")
    return options


def main(argv: Sequence[str] | None = None) -> None:
    """Run the benchmark and print the table."""
    options = parse_args(argv)
    load_trainer(options.backend)  # a missing torch is named before --out is made
    with hold(options.out):
        run_benchmark(options)
        print((Path(options.out) / "multi_herder.md").read_text())


if __name__ == "__main__":
    main()
