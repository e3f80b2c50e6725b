"""One training job (a method and a seed): trials, checkpoints, resumption, evaluation.

Layout of a job folder ``<out>/jobs/<method>_seed<seed>/``:

- ``trials.csv``: one row per finished trial (method, seed, trial, success, steps, return,
  distinct_states, leaves, nodes, depth), appended as the job runs;
- ``checkpoint.json`` + ``checkpoint_<trials>.npz``: every ``checkpoint_every`` trials, the
  learner (:func:`policies.save`, which keeps Q values, the tree and every Generator state) and
  the bookkeeping; the JSON names the archive and is replaced atomically *after* the archive is
  written, so a job killed at any moment restarts from a consistent pair;
- ``result.json``: written last, with the evaluation; a job that has it is not run again.

Every training trial resets the env with its own seed (:func:`cases.training_seed`), so a
resumed job replays exactly what an uninterrupted one would have done.
"""

from __future__ import annotations

import csv
import json
import os
import re
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from herd_marl.envs import herding_v0
from policies import PolicyFileError, QLearner, TreeRepresentation, load, run_episode, save

from .cases import CASES, distillation_seeds, evaluation_sets, training_seed, validation_seeds
from .evaluation import case_trajectories, evaluate_starts
from .methods import METHODS, Method, make_learner

__all__ = [
    "DISTILL_SIZES",
    "TRIAL_COLUMNS",
    "JobSpec",
    "job_dir",
    "policy_path",
    "read_json",
    "run_job",
    "start_job",
    "tree_of",
    "trial_row",
    "uncompressed",
    "write_checkpoint",
]

DISTILL_SIZES = (2, 3, 4, 6, 8, 11, 16, 24, 32)
"""Candidate ``max_leaf_nodes`` of ``AA:distilled``; the best on the validation starts wins."""


TRIAL_COLUMNS = (
    "method",
    "seed",
    "trial",
    "success",
    "steps",
    "return",
    "distinct_states",
    "leaves",
    "nodes",
    "depth",
)


@dataclass(frozen=True)
class JobSpec:
    """What one job trains and where it writes."""

    method: str
    seed: int
    trials: int
    settings: dict[str, Any]
    out: str
    position: int = 0
    progress: bool = True


def job_dir(out: str | Path, method: str, seed: int) -> Path:
    """The folder of the job ``method`` x ``seed`` inside run folder ``out``."""
    safe = method.replace("+", "_").replace(":", "-")
    return Path(out) / "jobs" / f"{safe}_seed{seed}"


def policy_path(out: str | Path, method: str, seed: int) -> Path:
    """Where the job ``method`` x ``seed`` saves its final learner."""
    return Path(out) / "policies" / f"{job_dir(out, method, seed).name}.npz"


def read_json(path: Path, required: tuple[str, ...] = ()) -> dict[str, Any]:
    """A run's JSON file (config, checkpoint pointer, result) as a dict with ``required`` keys.

    These files are replaced atomically, so only outside damage truncates them; a damaged one
    raises :class:`policies.PolicyFileError` naming the file, what is wrong and what to do,
    instead of a bare ``JSONDecodeError``.
    """
    advice = f"delete {path.parent} to redo that part of the run, or choose another --out"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise PolicyFileError(
            f"{path} is unreadable (truncated or not JSON: {error}); {advice}"
        ) from error
    missing = [key for key in required if not isinstance(data, dict) or key not in data]
    if missing:
        raise PolicyFileError(f"{path} lacks {missing}; {advice}")
    return data


def _write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def _tree_snapshot(tree: TreeRepresentation) -> list[list[list[float]]]:
    """The leaves in use as [low, high] boxes (for the colourwheel snapshots of Fig. 4)."""
    return [[list(lo), list(hi)] for lo, hi in (tree.bounds(n) for n in tree.leaf_ids())]


def _make_env(method: Method, settings: dict[str, Any]) -> Any:
    return herding_v0.parallel_env(action_type=method.action_type, **settings["env"])


def _new_learner(method: Method, seed: int, settings: dict[str, Any]) -> QLearner:
    return make_learner(
        method,
        seed,
        settings["learner"],
        settings["grid"],
        settings["tree"],
        settings.get("tree_overrides"),
    )


_ARCHIVE = re.compile(r"checkpoint_[0-9]+\.npz")
"""The only archive names a checkpoint pointer may hold: a bare file in its job folder."""


def _archive_name(pointer: Path, name: Any) -> str:
    """``checkpoint.json``'s ``"archive"``, checked to be a file name this module writes
    (``checkpoint_<trials>.npz``), so that a resumed job never reads, and its next checkpoint
    never deletes, a file outside its own folder (an absolute or ``../`` path is refused)."""
    if not isinstance(name, str) or _ARCHIVE.fullmatch(name) is None:
        raise PolicyFileError(
            f"{pointer} names the archive {name!r}; expected a bare file name "
            f"checkpoint_<trials>.npz in {pointer.parent}; delete {pointer.parent} to redo "
            "that job, or choose another --out"
        )
    return name


def _resume(folder: Path) -> tuple[QLearner, dict[str, Any]] | None:
    pointer = folder / "checkpoint.json"
    if not pointer.exists():
        return None
    state = read_json(pointer, ("trials", "archive", "split_trials", "snapshots", "seconds"))
    return load(folder / _archive_name(pointer, state["archive"])), state


def _truncate_trials(path: Path, rows: int) -> None:
    """Keep the header and the first ``rows`` data rows (rows written after the checkpoint
    belong to trials that will be replayed). Line endings are kept as the csv module wrote
    them (``\\r\\n``): the file is read and written untranslated (``newline=""``)."""
    with path.open(newline="") as f:
        lines = f.readlines()
    with path.open("w", newline="") as f:
        f.writelines(lines[: rows + 1])


def start_job(
    folder: Path, method: Method, seed: int, settings: dict[str, Any]
) -> tuple[QLearner, dict[str, Any]]:
    """The job's learner and bookkeeping: from its checkpoint (``trials.csv`` cut back to the
    checkpointed trials), or fresh (``trials.csv`` with its header only)."""
    folder.mkdir(parents=True, exist_ok=True)
    trials_path = folder / "trials.csv"
    resumed = _resume(folder)
    if resumed is None:
        with trials_path.open("w", newline="") as f:
            csv.writer(f).writerow(TRIAL_COLUMNS)
        state = {"trials": 0, "split_trials": [], "snapshots": [], "seconds": 0.0}
        return _new_learner(method, seed, settings), state
    learner, state = resumed
    _truncate_trials(trials_path, state["trials"])
    return learner, state


def tree_of(learner: QLearner) -> TreeRepresentation | None:
    """The learner's tree, or None for a grid learner."""
    rep = learner.representation
    return rep if isinstance(rep, TreeRepresentation) else None


def trial_row(
    method: str,
    seed: int,
    trial: int,
    outcome: tuple[bool, int, float, int],
    tree: TreeRepresentation | None,
    state: dict[str, Any],
) -> tuple[Any, ...]:
    """The ``trials.csv`` row of a finished trial (``outcome``: success, steps, return,
    distinct states); a tree that split during the trial is noted in ``state`` (the trial
    and a snapshot of its leaves, for Fig. 4)."""
    success, steps, returns, visited = outcome
    leaves = nodes = depth = ""
    if tree is not None:
        leaves, nodes, depth = tree.leaves, tree.nodes_created, tree.depth
        splits = tree.stats()["splits"]
        if splits != state.setdefault("_splits_seen", 0):
            state["_splits_seen"] = splits
            state["split_trials"].append(trial)
            state["snapshots"].append({"trial": trial, "leaves": _tree_snapshot(tree)})
    return (
        method,
        seed,
        trial,
        int(success),
        steps,
        round(returns, 6),
        visited,
        leaves,
        nodes,
        depth,
    )


def uncompressed(learner: QLearner) -> Callable[[Path], Any]:
    """``save_to`` of :func:`write_checkpoint` for an ordinary learner."""
    return lambda path: save(learner, path, compress=False)


def write_checkpoint(
    folder: Path,
    save_to: Callable[[Path], Any],
    state: dict[str, Any],
    done: int,
    seconds: float,
) -> None:
    """Save the learner after ``done`` trials (``save_to(path)`` writes it, uncompressed: it
    is replaced soon) and point ``checkpoint.json`` at it (atomically, after the archive is
    written), adding ``seconds`` of training to the job's time."""
    pointer = folder / "checkpoint.json"
    previous = state.get("archive")
    if previous:
        _archive_name(pointer, previous)
    archive = f"checkpoint_{done}.npz"
    save_to(folder / archive)
    state["trials"] = done
    state["archive"] = archive
    state["seconds"] += seconds
    _write_json_atomic(pointer, {k: v for k, v in state.items() if k[0] != "_"})
    if previous and previous != archive:
        (folder / previous).unlink(missing_ok=True)


def run_job(spec: JobSpec) -> dict[str, Any]:
    """Train (or resume, or just read) the job; return its result dict."""
    folder = job_dir(spec.out, spec.method, spec.seed)
    result_path = folder / "result.json"
    if result_path.exists():
        return read_json(result_path, ("method", "seed", "evaluation"))
    folder.mkdir(parents=True, exist_ok=True)
    method = METHODS[spec.method]
    if method.teacher is not None:
        return _run_distilled(spec, method, folder)
    settings = spec.settings
    env = _make_env(method, settings)
    learner, state = start_job(folder, method, spec.seed, settings)
    tree = tree_of(learner)
    if tree is not None:
        state["_splits_seen"] = len(tree.splits)
    every = int(settings["checkpoint_every"])
    recent: deque[bool] = deque(maxlen=500)
    started = time.perf_counter()
    bar = tqdm(
        total=spec.trials,
        initial=state["trials"],
        desc=f"{spec.method} seed {spec.seed}",
        position=spec.position,
        leave=True,
        disable=not spec.progress,
        unit="trial",
    )
    with (folder / "trials.csv").open("a", newline="") as f:
        writer = csv.writer(f)
        for trial in range(state["trials"], spec.trials):
            outcome = run_episode(env, learner, seed=training_seed(spec.seed, trial))
            recent.append(outcome.success)
            result = (outcome.success, outcome.steps, outcome.returns["herder_0"], learner.visited)
            writer.writerow(trial_row(spec.method, spec.seed, trial, result, tree, state))
            bar.update()
            if trial % 50 == 0:
                bar.set_postfix(success=f"{sum(recent) / len(recent):.2f}")
            done = trial + 1
            if done % every == 0 or done == spec.trials:
                f.flush()
                os.fsync(f.fileno())
                seconds = time.perf_counter() - started
                write_checkpoint(folder, uncompressed(learner), state, done, seconds)
                started = time.perf_counter()
    bar.close()
    return _finish(spec, method, env, learner, state, folder)


def _run_distilled(spec: JobSpec, method: Method, folder: Path) -> dict[str, Any]:
    """Train (or load) the teacher's job, distil its greedy policy, evaluate the tree.

    The teacher is the ordinary job of ``method.teacher`` with the same seed and settings (run
    here if no earlier job finished it), so ``AA:distilled`` and ``AA`` share one AA. The
    distilled job's trials.csv repeats the teacher's (its only training); its train time is the
    teacher's plus the distillation's.
    """
    assert method.teacher is not None
    teacher_result = run_job(replace(spec, method=method.teacher))
    teacher = load(policy_path(spec.out, method.teacher, spec.seed))
    if not isinstance(teacher, QLearner):
        raise TypeError(f"the {method.teacher} policy of seed {spec.seed} is not a QLearner")
    from policies.distill import distil

    env = _make_env(method, spec.settings)
    started = time.perf_counter()
    settings = spec.settings
    distilled = distil(
        teacher,
        env,
        DISTILL_SIZES,
        distillation_seeds(int(settings["distill_episodes"])),
        validation_seeds(int(settings["distill_validation_episodes"])),
        dagger_rounds=int(settings["distill_dagger_rounds"]),
        seed=spec.seed,
    )
    seconds = time.perf_counter() - started
    teacher_rows = job_dir(spec.out, method.teacher, spec.seed) / "trials.csv"
    with teacher_rows.open(newline="") as f, (folder / "trials.csv").open("w", newline="") as g:
        reader = csv.reader(f)
        writer = csv.writer(g)
        writer.writerow(next(reader))
        writer.writerows([spec.method, *row[1:]] for row in reader)
    state = {
        "trials": spec.trials,
        "split_trials": [],
        "snapshots": [],
        "seconds": float(teacher_result["train_seconds"]) + seconds,
    }
    extra = {
        "distillation": {
            "teacher": method.teacher,
            "chosen_size": distilled.leaves,
            "validation": {str(k): v for k, v in distilled.scores.items()},
            "points": {str(k): v for k, v in distilled.points.items()},
            "seconds": seconds,
        }
    }
    return _finish(spec, method, env, distilled.learner, state, folder, extra)


def _finish(
    spec: JobSpec,
    method: Method,
    env: Any,
    learner: QLearner,
    state: dict[str, Any],
    folder: Path,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    tree = learner.representation
    grown = tree.leaves if isinstance(tree, TreeRepresentation) else None
    if method.prune and isinstance(tree, TreeRepresentation):
        tree.prune_agreeing(learner.table)
    target = policy_path(spec.out, spec.method, spec.seed)
    target.parent.mkdir(parents=True, exist_ok=True)
    save(learner, target)
    sets = evaluation_sets(
        int(spec.settings["eval_episodes"]), spec.settings.get("eval_set", "held_out")
    )
    bar = tqdm(
        total=sum(len(seeds) for _, seeds in sets.values()) + len(CASES),
        desc=f"{spec.method} seed {spec.seed} greedy evaluation",
        position=spec.position,
        leave=True,
        disable=not spec.progress,
        unit="episode",
    )
    with bar:
        evaluation = {
            name: evaluate_starts(env, learner, start, seeds, bar.update)
            for name, (start, seeds) in sets.items()
        }
        cases = case_trajectories(env, learner, bar.update)
    stats = learner.representation.stats()
    result = {
        "method": spec.method,
        "seed": spec.seed,
        "trials": spec.trials,
        "train_seconds": state["seconds"],
        "distinct_states": learner.visited,
        "representation": stats,
        "leaves_grown": grown,
        "split_trials": state["split_trials"],
        "snapshots": state["snapshots"],
        "tree": learner.representation.to_dict()
        if isinstance(learner.representation, TreeRepresentation)
        else None,
        "evaluation": evaluation,
        "cases": cases,
        **(extra or {}),
    }
    _write_json_atomic(folder / "result.json", result)
    return result
