"""Q-learning on the vector env in lockstep against the PettingZoo env, one learner at a time.

For each method (CA, AA, AA+DTB) the benchmark's learners (same parameters as
``benchmarks.single_herder``) train for ``--trials`` trials per seed twice in the same run:

* ``pymunk``: one ``QLearner`` per seed on ``herding_v0.parallel_env``, trial after trial, as a
  ``single_herder`` job does (``policies.run_episode``, the job's training starts);
* ``vector``: all seeds at once on ``herding_v0.vector_env`` (numba backend) with
  :func:`policies.lockstep.train_lockstep`: :class:`policies.batched.BatchedGridLearners` for
  the grid methods, :class:`policies.batched_tree.BatchedTreeLearners` for the tree.

It reports the training wall time and trials per second of both and their ratio, and as a
check that the two learn alike, the success rate over the last quarter of the trials (mean
over seeds with a 95% normal interval). The starts differ (the vector env's sub-envs draw their own
from the same distribution), so the successes agree in distribution, not trial by trial.

    python -m benchmarks.lockstep --trials 2000 --docs docs
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.outputs import write_result
from benchmarks.processes import hold
from benchmarks.single_herder.cases import training_seed
from benchmarks.single_herder.methods import METHODS, make_learner
from benchmarks.single_herder.settings import Settings
from benchmarks.stats import mean_ci
from herd_marl.envs import herding_v0
from policies import run_episode
from policies.batched import BatchedGridLearners
from policies.batched_tree import BatchedTreeLearners
from policies.lockstep import TrialRecord, train_lockstep

__all__ = ["main", "run"]

METHOD_NAMES = ("CA", "AA", "AA+DTB")


def _learners(method: str, seeds: Sequence[int], settings: dict[str, Any]) -> list[Any]:
    return [
        make_learner(METHODS[method], s, settings["learner"], settings["grid"], settings["tree"])
        for s in seeds
    ]


def _pymunk(method: str, seeds: Sequence[int], trials: int, settings: dict[str, Any]) -> Any:
    """Seconds and per-seed successes of sequential training on the PettingZoo env."""
    env = herding_v0.parallel_env(action_type=METHODS[method].action_type, **settings["env"])
    successes = np.zeros((len(seeds), trials), dtype=bool)
    start = time.perf_counter()
    with tqdm(total=len(seeds) * trials, desc=f"{method} pymunk", unit="trial") as bar:
        for i, (seed, learner) in enumerate(
            zip(seeds, _learners(method, seeds, settings), strict=True)
        ):
            for t in range(trials):
                successes[i, t] = run_episode(env, learner, seed=training_seed(seed, t)).success
                bar.update()
    return time.perf_counter() - start, successes


def _vector(method: str, seeds: Sequence[int], trials: int, settings: dict[str, Any]) -> Any:
    """Seconds and per-seed successes of lockstep training on the vector env."""
    env_settings = dict(settings["env"])
    env = herding_v0.vector_env(
        len(seeds),
        action_type=METHODS[method].action_type,
        seed=int(seeds[0]),
        num_sheep=env_settings.pop("num_sheep"),
        max_cycles=env_settings.pop("max_cycles"),
        **env_settings,
    )
    learners = _learners(method, seeds, settings)
    batch = (
        BatchedGridLearners.from_learners(learners)
        if METHODS[method].representation == "grid"
        else BatchedTreeLearners(learners)
    )
    successes = np.zeros((len(seeds), trials), dtype=bool)
    with tqdm(total=len(seeds) * trials, desc=f"{method} vector", unit="trial") as bar:

        def record(r: TrialRecord) -> None:
            successes[r.learner, r.trial] = r.success
            bar.update()

        start = time.perf_counter()
        train_lockstep(env, batch, trials, record)
        seconds = time.perf_counter() - start
    return seconds, successes


def _warm_up(methods: Sequence[str], settings: dict[str, Any]) -> None:
    """One short untimed run of each method on both backends: compiles the kernels first."""
    for method in methods:
        _pymunk(method, [0], 1, settings)
        _vector(method, [0, 1], 1, settings)


def run(methods: Sequence[str], seeds: Sequence[int], trials: int) -> dict[str, Any]:
    """Both backends for every method; the result rows and the run's parameters."""
    settings = Settings().to_dict()
    _warm_up(methods, settings)
    rows = []
    for method in methods:
        row: dict[str, Any] = {"method": method}
        for backend, train in (("pymunk", _pymunk), ("vector", _vector)):
            seconds, successes = train(method, seeds, trials, settings)
            tail = successes[:, -max(1, trials // 4) :].mean(axis=1)
            low, high = mean_ci(tail)
            mean = float(tail.mean())
            row[backend] = {
                "seconds": seconds,
                "trials_per_s": len(seeds) * trials / seconds,
                "last_quarter_success": [mean, low, high],
            }
        row["speedup"] = row["vector"]["trials_per_s"] / row["pymunk"]["trials_per_s"]
        rows.append(row)
    return {"trials": trials, "seeds": list(seeds), "rows": rows}


def to_markdown(result: dict[str, Any]) -> str:
    """The result as a Markdown table with a sentence on what was run."""
    lines = [
        "| method | backend | training time (s) | trials/s | success, last quarter [95% CI] |",
        "|---|---|---:|---:|---|",
    ]
    for row in result["rows"]:
        for backend in ("pymunk", "vector"):
            r = row[backend]
            mean, low, high = r["last_quarter_success"]
            lines.append(
                f"| {row['method']} | {backend} | {r['seconds']:.1f} | {r['trials_per_s']:.0f} "
                f"| {mean:.3f} [{low:.3f}, {high:.3f}] |"
            )
    speedups = ", ".join(f"{row['method']} {row['speedup']:.1f}x" for row in result["rows"])
    lines += [
        "",
        f"{len(result['seeds'])} seeds x {result['trials']} trials per method and backend, "
        f"the single-herder benchmark's learner and env settings, measured in one run; "
        f"vector over pymunk trials per second: {speedups}.",
        "",
        f"Regenerate: `python -m benchmarks.lockstep --trials {result['trials']} --seeds "
        f"{' '.join(str(s) for s in result['seeds'])} --docs docs`.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n", 1)[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        default=list(METHOD_NAMES),
        choices=list(METHOD_NAMES),
        help="methods to time",
    )
    parser.add_argument(
        "--seeds",
        nargs="+",
        type=int,
        default=[0, 1, 2, 3, 4],
        help="learner seeds (trained together on the vector env)",
    )
    parser.add_argument("--trials", type=int, default=2000, help="training trials per seed")
    parser.add_argument("--out", default="results/lockstep.json", help="JSON file of the results")
    parser.add_argument(
        "--docs",
        default=None,
        help="folder that also receives lockstep.md (the README's); None: not copied",
    )
    args = parser.parse_args(argv)
    if args.trials < 4:
        parser.error(f"--trials {args.trials} is too few; expected at least 4")
    with hold(args.out, file=True):
        result = run(args.methods, args.seeds, args.trials)
        text = to_markdown(result)
        write_result(Path(args.out), result, text, args.docs, "lockstep.md")
        print(text)


if __name__ == "__main__":
    main()
