"""The single-herder benchmark on both backends: do ``--backend vector`` and ``--backend pymunk``
learn alike, and how much faster is the vector one?

Runs ``python -m benchmarks.single_herder`` twice with the same methods, seeds, trials and
settings, into ``<out>/vector`` and ``<out>/pymunk`` (each resumable: a rerun with the same
``--out`` finishes what a killed one left), then compares, per method and over the seeds:

* the training success over the ``--window`` trials before each of the ``--at`` trial counts
  (default 2,000 and 5,000) and over the last ``--window`` trials;
* the greedy success on the held-out constrained and unconstrained starts, which both backends
  evaluate on the pymunk env.

Each is a mean over seeds with a 95% Student-t interval; the backends *agree* on a quantity
when their intervals overlap. Trial t of a seed starts alike on both (the vector env's sub-env
reset with the trial's seed starts as the PettingZoo env does, bit for bit), but the contact
solvers differ, and two learning runs part at their first different greedy choice, so agreement
is in distribution, not trial by trial.

Timing, from the same invocation: the vector run's training wall time (every method's seeds in
lockstep, the methods in parallel over ``--workers``), and the pymunk run's training seconds
summed over its jobs and divided by the workers (its jobs train and evaluate in one pass, so
training alone has no wall clock of its own; this is the wall time of a perfect split). Both
are summed over the invocations that trained (a resumed run reports its whole training).

    python -m benchmarks.backends --docs docs
    python -m benchmarks.backends --figure-only --docs docs   # redraw backends.png only
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from benchmarks.curves import window_curve, window_label
from benchmarks.outputs import unusable_folder
from benchmarks.processes import hold
from benchmarks.single_herder.__main__ import main as single_herder
from benchmarks.single_herder.figures import read_trials
from benchmarks.single_herder.job import job_dir
from benchmarks.stats import student_ci

__all__ = ["compare", "compare_runs", "main", "per_seed"]

BACKENDS = ("pymunk", "vector")
HELD_OUT = ("held_out_constrained", "held_out_unconstrained")


def per_seed(
    out: Path, methods: Sequence[str], seeds: Sequence[int], at: Sequence[int], window: int
) -> dict[str, dict[str, list[float]]]:
    """``{method: {quantity: one value per seed}}`` of a finished single-herder run folder."""
    trials = read_trials(out)
    table: dict[str, dict[str, list[float]]] = {}
    for method in methods:
        rows: dict[str, list[float]] = {}
        for seed in seeds:
            success = trials[method][seed]["success"]
            for end in at:
                rows.setdefault(f"train success @{end}", []).append(
                    float(success[max(0, end - window) : end].mean())
                )
            rows.setdefault(f"last {window} trials", []).append(float(success[-window:].mean()))
            result = json.loads((job_dir(out, method, seed) / "result.json").read_text())
            for name in HELD_OUT:
                label = "greedy " + name.replace("held_out_", "held-out ")
                rows.setdefault(label, []).append(result["evaluation"][name]["success_rate"])
        table[method] = rows
    return table


def compare_runs(
    folders: dict[str, Path],
    methods: Sequence[str],
    seeds: Sequence[int],
    at: Sequence[int],
    window: int,
) -> list[dict[str, Any]]:
    """One row per method and quantity: each of the two labelled run folders' mean and 95%
    Student-t interval over the seeds (``row[label]``, and ``row[label + "_seeds"]``), and
    whether the two intervals overlap (``row["agree"]``)."""
    if len(folders) != 2:
        raise ValueError(f"folders={list(folders)}: expected two labelled run folders")
    values = {label: per_seed(f, methods, seeds, at, window) for label, f in folders.items()}
    first, second = folders
    rows = []
    for method in methods:
        for quantity in values[first][method]:
            row: dict[str, Any] = {"method": method, "quantity": quantity}
            for label in folders:
                row[label] = student_ci(values[label][method][quantity])
                row[f"{label}_seeds"] = values[label][method][quantity]
            (_, lo_a, hi_a), (_, lo_b, hi_b) = row[first], row[second]
            row["agree"] = bool(max(lo_a, lo_b) <= min(hi_a, hi_b))
            rows.append(row)
    return rows


def compare(
    out: Path, methods: Sequence[str], seeds: Sequence[int], at: Sequence[int], window: int
) -> list[dict[str, Any]]:
    """:func:`compare_runs` of the two backends' runs under ``out``."""
    return compare_runs({b: out / b for b in BACKENDS}, methods, seeds, at, window)


def timing(out: Path, workers: int) -> dict[str, Any]:
    """Training and whole-run seconds of both runs (see the module docstring)."""
    vector = json.loads((out / "vector" / "summary.json").read_text())
    config = json.loads((out / "pymunk" / "config.json").read_text())
    jobs = [
        json.loads((job_dir(out / "pymunk", m, s) / "result.json").read_text())
        for m in config["methods"]
        for s in config["seeds"]
    ]
    pymunk_training = sum(j["train_seconds"] for j in jobs) / min(workers, len(jobs))
    vector_training = vector["training_wall_seconds"]
    return {
        "workers": workers,
        "trials": len(jobs) * config["trials"],
        "pymunk_training_seconds": pymunk_training,
        "vector_training_seconds": vector_training,
        "training_speedup": pymunk_training / vector_training,
    }


def fmt_ci(ci: Sequence[float]) -> str:
    """``mean [low, high]`` to three decimals."""
    mean, low, high = ci
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def to_markdown(result: dict[str, Any]) -> str:
    """The agreement table and the timing, with the command that regenerates them."""
    t = result["timing"]
    lines = [
        "| method | quantity | pymunk [95% CI] | vector [95% CI] | CIs overlap |",
        "|---|---|---|---|---|",
    ]
    for row in result["rows"]:
        lines.append(
            f"| {row['method']} | {row['quantity']} | {fmt_ci(row['pymunk'])} | "
            f"{fmt_ci(row['vector'])} | {'yes' if row['agree'] else '**no**'} |"
        )
    agree = sum(r["agree"] for r in result["rows"])
    lines += [
        "",
        f"{len(result['seeds'])} seeds x {result['trials']:,} trials per method; mean over seeds "
        f"with a 95% Student-t interval; {agree} of {len(result['rows'])} quantities overlap. "
        "Greedy success is measured on the pymunk env for both backends.",
        "",
        f"Training time of all {t['trials']:,} trials ({t['workers']} workers): "
        f"vector {t['vector_training_seconds']:.1f} s (wall), pymunk "
        f"{t['pymunk_training_seconds']:.1f} s (the jobs' training seconds / workers), "
        f"{t['training_speedup']:.1f}x (both summed over the invocations that trained).",
        "",
        f"Regenerate: `{result['command']}` (figure: backends.png).",
    ]
    return "\n".join(lines) + "\n"


def draw(out: Path, methods: Sequence[str], window: int) -> Figure:
    """Training success of both backends, one panel per method: the moving mean over
    ``window`` trials (mean over seeds, band: the seeds' range), from trial ``window`` on, the
    first full window (earlier points would average fewer trials)."""
    fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 3.5), squeeze=False)
    for backend, colour in zip(BACKENDS, ("tab:blue", "tab:orange"), strict=True):
        trials = read_trials(out / backend)
        for ax, method in zip(axes[0], methods, strict=True):
            curves = [window_curve(j["success"], window) for j in trials[method].values()]
            x = curves[0][0]
            values = np.array([c[1] for c in curves])
            ax.plot(x, values.mean(axis=0), color=colour, label=f"{backend} (mean over seeds)")
            ax.fill_between(x, values.min(axis=0), values.max(axis=0), color=colour, alpha=0.2)
            ax.set_title(method)
            ax.set_xlabel("trial")
            ax.set_xlim(0, x[-1])
            ax.set_ylim(0, 1)
    axes[0][0].set_ylabel(f"training success\n(moving {window:,}-trial window)")
    axes[0][0].legend(loc="lower right", fontsize=8)
    fig.suptitle(
        f"Training success on both backends; {window_label(window)}; band: range over seeds",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot(out: Path, methods: Sequence[str], window: int, path: Path) -> None:
    """Write :func:`draw`'s figure to ``path``."""
    fig = draw(out, methods, window)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _command(args: argparse.Namespace) -> str:
    """The command that regenerates this result into docs/."""
    words = ["python -m benchmarks.backends", "--methods", *args.methods]
    words += ["--seeds", *map(str, args.seeds), "--trials", str(args.trials)]
    words += ["--at", *map(str, args.at), "--window", str(args.window)]
    words += ["--eval-episodes", str(args.eval_episodes), "--docs docs"]
    return " ".join(words)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n", 1)[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--methods", nargs="+", default=["CA", "AA", "AA+DTB"], help="methods of both runs"
    )
    parser.add_argument(
        "--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4], help="seeds of both runs"
    )
    parser.add_argument("--trials", type=int, default=15_000, help="training trials per job")
    parser.add_argument(
        "--at",
        nargs="+",
        type=int,
        default=[2000, 5000],
        help="trial counts at which the training success over --window trials is compared",
    )
    parser.add_argument(
        "--window", type=int, default=500, help="trials each training success rate averages"
    )
    parser.add_argument(
        "--eval-episodes", type=int, default=500, help="greedy evaluation episodes per start kind"
    )
    parser.add_argument("--workers", type=int, default=2, help="local processes of each run")
    parser.add_argument(
        "--ray-address",
        default=None,
        help="run both runs' jobs on this Ray cluster (their timing is then the cluster's); "
        "None: --workers local processes",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/backends"),
        help="folder of the two runs (<out>/vector, <out>/pymunk) and the comparison",
    )
    parser.add_argument(
        "--docs", type=Path, default=None, help="folder for backends.md/.png; None: not copied"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    parser.add_argument(
        "--figure-only",
        action="store_true",
        help="run nothing: redraw backends.png (in --out, and in --docs if given) from the "
        "finished runs in --out/pymunk and --out/vector",
    )
    args = parser.parse_args(argv)
    if not 1 <= args.window <= args.trials or any(
        not args.window <= a <= args.trials for a in args.at
    ):
        parser.error(
            f"--window {args.window} and --at {args.at} must satisfy 1 <= window <= at <= "
            f"trials ({args.trials})"
        )
    for folder in (args.out, args.docs):
        problem = None if folder is None else unusable_folder(folder)
        if problem is not None:
            parser.error(f"{folder} is not usable: {problem}")
    if args.figure_only:
        missing = [b for b in BACKENDS if not (args.out / b / "trials.csv").exists()]
        if missing:
            parser.error(
                f"--figure-only: no finished run in {[str(args.out / b) for b in missing]}"
            )
        for folder in (args.out, args.docs):
            if folder is not None:
                folder.mkdir(parents=True, exist_ok=True)
                plot(args.out, args.methods, args.window, folder / "backends.png")
        return 0
    with hold(args.out):
        common = [
            "--methods",
            *args.methods,
            "--seeds",
            *map(str, args.seeds),
            "--trials",
            str(args.trials),
            "--set",
            f"eval_episodes={args.eval_episodes}",
            "--workers",
            str(args.workers),
            *(["--no-progress"] if args.no_progress else []),
            *(["--ray-address", args.ray_address] if args.ray_address else []),
        ]
        # the vector run first: it is short, and a long pymunk run after it cannot slow it down
        for backend in ("vector", "pymunk"):
            code = single_herder([*common, "--backend", backend, "--out", str(args.out / backend)])
            if code != 0:
                return code
        result = {
            "command": _command(args),
            "methods": args.methods,
            "seeds": args.seeds,
            "trials": args.trials,
            "rows": compare(args.out, args.methods, args.seeds, args.at, args.window),
            "timing": timing(args.out, args.workers),
        }
        (args.out / "backends.json").write_text(json.dumps(result, indent=2))
        text = to_markdown(result)
        (args.out / "backends.md").write_text(text)
        plot(args.out, args.methods, args.window, args.out / "backends.png")
        if args.docs is not None:
            args.docs.mkdir(parents=True, exist_ok=True)
            (args.docs / "backends.md").write_text(text)
            plot(args.out, args.methods, args.window, args.docs / "backends.png")
        print(text)
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
