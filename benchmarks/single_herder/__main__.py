"""``python -m benchmarks.single_herder``: the paper's single-herder benchmark, end to end.

Trains every method x seed job (local process pool, or Ray with ``--ray-address``; with
``--backend vector`` each method's seeds train together in lockstep on one vector env,
:mod:`.lockstep_jobs`), evaluates the learned policies greedily on the pymunk env, and writes
into the run folder ``--out``: ``config.json``, ``trials.csv``, ``summary.json``,
``summary.md``, ``policies/*.npz`` and the figures ``fig3_learning.png``,
``fig4_colorwheel.png`` (+ ``fig4_snapshots.png``, every split), ``fig5_trajectories.png``,
``fig6_state_trajectories.png``, and two GIFs of the greedy AA+DTB
policy, ``episode_case1.gif`` and ``episode_unconstrained.gif`` (``videos.py``). Jobs
checkpoint every 500 trials; rerunning with the same ``--out`` resumes where a killed run
stopped and ends with identical results.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from tqdm import tqdm

from benchmarks.outputs import SummedSeconds, unusable_folder
from benchmarks.processes import RunLock, RunLockedError, run_all
from herd_marl.envs import herding_v0
from policies import PolicyFileError

from .job import TRIAL_COLUMNS, JobSpec, job_dir, read_json, run_job
from .methods import DEFAULT_METHODS, METHODS, make_learner, parse_methods
from .settings import check_settings

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.single_herder",
        description="Reproduce Mao & Ray's single-herder result (Fig. 3-6) on herding_v0.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--methods",
        nargs="+",
        default=list(DEFAULT_METHODS),
        help=f"methods to run; valid: {' '.join(METHODS)}",
    )
    p.add_argument("--trials", type=int, default=15_000, help="training trials per job")
    p.add_argument(
        "--seeds", type=int, nargs="+", default=[0], help="seeds (one job per method and seed)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="local processes (default: the number of CPUs, %(default)s here)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run folder; None: results/single_herder/<UTC date-time>",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="run jobs on this Ray cluster ('auto': the one this machine has joined); "
        "None: local processes",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a parameter (env, learner alpha/gamma/epsilon, grid_*, tree_*, "
        "eval_episodes, checkpoint_every, eval_set=held_out|validation); repeat for more",
    )
    p.add_argument(
        "--backend",
        choices=("pymunk", "vector"),
        default="pymunk",
        help="train on the PettingZoo env, job after job (pymunk, the reference), or each "
        "method's seeds in lockstep on one vector env (vector, numba); the greedy evaluation "
        "runs on the pymunk env either way",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    return p


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("herd_marl", "numpy", "pymunk", "pettingzoo", "gymnasium", "numba", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git_commit() -> str | None:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _validate(args: argparse.Namespace) -> tuple[list[Any], dict[str, Any]]:
    """Check every argument and parameter before any work (builds each env and learner once)."""
    methods = parse_methods(args.methods)
    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if any(s < 0 for s in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        raise ValueError(f"--seeds must be distinct non-negative integers, got {args.seeds}")
    problem = unusable_folder(args.out) if args.out is not None else None
    if problem is not None:
        raise ValueError(f"--out {args.out} is not usable: {problem}")
    action_types = sorted({m.action_type for m in methods})
    settings = check_settings(args.overrides, action_types).to_dict()
    from benchmarks.stats import require_rliable

    require_rliable()
    if any(m.teacher is not None for m in methods):
        from policies.distill import require_sklearn

        require_sklearn()
    for method in methods:
        herding_v0.parallel_env(action_type=method.action_type, **settings["env"])
        make_learner(
            method,
            0,
            settings["learner"],
            settings["grid"],
            settings["tree"],
            settings["tree_overrides"],
        )
    return methods, settings


def _write_config(
    out: Path, args: argparse.Namespace, settings: dict[str, Any], argv: list[str]
) -> None:
    config = {
        "methods": args.methods,
        "trials": args.trials,
        "seeds": args.seeds,
        "backend": args.backend,
        "settings": settings,
        "versions": _versions(),
        "git_commit": _git_commit(),
        "command": ["benchmarks.single_herder", *argv],  # what this run was given
    }
    path = out / "config.json"
    if path.exists():
        previous = read_json(path, ("methods", "trials", "seeds", "settings"))
        # run folders from before the eval_set and backend options: held-out starts, pymunk
        previous["settings"].setdefault("eval_set", "held_out")
        previous.setdefault("backend", "pymunk")
        keys = ("methods", "trials", "seeds", "backend", "settings")
        # compare as JSON would store them (tuples become lists)
        current = json.loads(json.dumps({k: config[k] for k in keys}))
        if any(previous[k] != current[k] for k in keys):
            raise ValueError(
                f"{out} holds a run with other arguments ({ {k: previous[k] for k in keys} }); "
                "resume it with the same arguments or choose another --out"
            )
        return
    path.write_text(json.dumps(config, indent=2))


def _train_vector(
    args: argparse.Namespace, methods: list[Any], settings: dict[str, Any]
) -> dict[str, Any]:
    """``--backend vector``: train every method's seeds in lockstep (one vector env per
    method, the methods in parallel); returns ``training.json``: the training's wall time
    summed over the invocations that trained, kept current as it runs, so a killed invocation's
    time is not lost (a rerun that only re-renders adds none)."""
    from .lockstep_jobs import GroupSpec, pending, train_group

    groups = [
        GroupSpec(
            m.name,
            tuple(args.seeds),
            args.trials,
            settings,
            str(args.out),
            position=k,
            progress=not args.no_progress,
        )
        for k, m in enumerate(m for m in methods if m.teacher is None)
    ]
    # the slowest groups first, so that a pool of two is not left waiting on one of them
    groups.sort(key=lambda g: METHODS[g.method].representation != "tree")
    path = args.out / "training.json"
    key = "training_wall_seconds"
    groups = [g for g in groups if any(pending(g, seed) for seed in g.seeds)]
    if groups:
        with SummedSeconds(path, key, {"backend": "vector"}, read=_reader(key)):
            run_all(train_group, groups, args.workers, args.ray_address)
    return read_json(path, (key,)) if path.exists() else {key: 0.0}


def _reader(*keys: str) -> Callable[[Path], dict[str, Any]]:
    """``read_json`` of a run's summed-time file, which must hold ``keys``."""
    return lambda path: read_json(path, ("backend", *keys))


def _merge_trials(out: Path, specs: list[JobSpec]) -> None:
    with (out / "trials.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(TRIAL_COLUMNS)
        for spec in specs:
            with (job_dir(out, spec.method, spec.seed) / "trials.csv").open(newline="") as g:
                rows = csv.reader(g)
                next(rows)
                writer.writerows(rows)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        methods, settings = _validate(args)
    except (ValueError, TypeError, ImportError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.out is None:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
        args.out = Path("results/single_herder") / stamp
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        with RunLock(args.out):
            given = sys.argv[1:] if argv is None else list(argv)
            return _run(args, methods, settings, given)
    except (RunLockedError, PolicyFileError) as error:  # a busy folder, a damaged checkpoint
        print(f"error: {error}", file=sys.stderr)
        return 2


def _run(
    args: argparse.Namespace, methods: list[Any], settings: dict[str, Any], argv: list[str]
) -> int:
    """Train, evaluate and report, holding the run folder's lock (``argv``: the arguments
    the run was given, recorded in its config)."""
    try:
        _write_config(args.out, args, settings, argv)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    specs = [
        JobSpec(
            m.name,
            seed,
            args.trials,
            settings,
            str(args.out),
            position=k,
            progress=not args.no_progress,
        )
        for k, (m, seed) in enumerate((m, s) for m in methods for s in args.seeds)
    ]
    finished_before = sum(
        (job_dir(args.out, spec.method, spec.seed) / "result.json").exists() for spec in specs
    )
    started = time.perf_counter()
    training = None
    if args.backend == "vector":
        training = _train_vector(args, methods, settings)
    ras = args.ray_address
    # distilled methods reuse their teacher's job, so they run once every other job has ended
    # (never beside the teacher's job, which would write the same folder)
    first = [s for s in specs if METHODS[s.method].teacher is None]
    second = [s for s in specs if METHODS[s.method].teacher is not None]
    timing = {"backend": args.backend, "outputs_seconds": 0.0}
    keys = ("jobs_seconds", "outputs_seconds")
    with SummedSeconds(args.out / "timing.json", keys[0], timing, read=_reader(*keys)):
        done = {
            (s.method, s.seed): r
            for phase in (first, second)
            for s, r in zip(phase, run_all(run_job, phase, args.workers, ras), strict=True)
        }
    results = [done[(s.method, s.seed)] for s in specs]
    elapsed = time.perf_counter() - started
    _merge_trials(args.out, specs)
    from .figures import make_figures
    from .report import eval_set, write_summary
    from .trees import export_trees, smallest_tree_markdown
    from .videos import GIFS, write_episode_gifs

    with _Steps(3 + len(GIFS), disable=args.no_progress) as steps:
        steps.start("summary (IQMs, bootstrap CIs)")
        summary = write_summary(args.out, results, elapsed, len(specs) - finished_before, training)
        steps.start("figures")
        make_figures(args.out, results)
        write_episode_gifs(args.out, results, settings, on_gif=steps.start)
        steps.start("tree exports")
        trees = export_trees(args.out, results)
        smallest = smallest_tree_markdown(results, trees, eval_set(results))
        if smallest is not None:
            (args.out / "smallest_tree.md").write_text(smallest)
    timing = _add_timing(args.out, time.perf_counter() - started - elapsed)
    print(summary)
    print(
        f"this invocation: {time.perf_counter() - started:.0f} s; the run so far: "
        f"{timing['total_seconds']:.0f} s (timing.json)"
    )
    print(f"results written to {args.out}{os.sep}")
    return 0


def _add_timing(out: Path, outputs: float) -> dict[str, Any]:
    """Complete the run folder's ``timing.json`` (sums over the invocations): beside the jobs'
    time (training on pymunk, the greedy evaluation; kept current as they run), this
    invocation's outputs (summary, figures, GIFs, tree exports), ``--backend vector``'s
    lockstep training (from ``training.json``) and their total: what the whole command costs,
    resumed or not."""
    path = out / "timing.json"
    timing = _reader("jobs_seconds", "outputs_seconds")(path)
    timing["outputs_seconds"] += outputs
    lockstep = out / "training.json"
    timing["lockstep_training_seconds"] = (
        read_json(lockstep, ("training_wall_seconds",))["training_wall_seconds"]
        if lockstep.exists()
        else 0.0
    )
    timing["total_seconds"] = (
        timing["lockstep_training_seconds"] + timing["jobs_seconds"] + timing["outputs_seconds"]
    )
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(timing, indent=1))
    os.replace(tmp, path)
    return timing


class _Steps:
    """One progress bar over the outputs written after the jobs (summary, figures, GIFs, tree
    exports), naming the step under way: a step can take tens of seconds."""

    def __init__(self, total: int, disable: bool) -> None:
        self._bar = tqdm(total=total, desc="writing outputs", unit="step", disable=disable)
        self._started = False

    def start(self, name: str) -> None:
        """The previous step is done; ``name`` begins."""
        if self._started:
            self._bar.update()
        self._started = True
        self._bar.set_postfix_str(name, refresh=True)

    def __enter__(self) -> _Steps:
        return self

    def __exit__(self, kind: type[BaseException] | None, *rest: object) -> None:
        if self._started and kind is None:
            self._bar.update()
            self._bar.set_postfix_str("done", refresh=False)
        self._bar.close()


if __name__ == "__main__":
    raise SystemExit(main())
