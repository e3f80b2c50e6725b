"""``--backend vector``: a method's seed jobs trained together, in lockstep on one vector env.

The B seed jobs of a method train on the B sub-envs of one ``herding_v0.vector_env`` (numba
backend) with :func:`policies.lockstep.train_lockstep`: grid methods as a
:class:`~policies.batched.BatchedGridLearners`, tree methods as a
:class:`~policies.batched_tree.BatchedTreeLearners` (or, for the tree rules a batch does not
cover, :class:`~policies.lockstep.SequentialLearners`). Each job writes its own folder exactly
as a pymunk job does (:mod:`benchmarks.single_herder.job`): its ``trials.csv`` rows as its
trials end, a checkpoint every ``checkpoint_every`` of its trials. Trial ``t`` of seed ``s``
resets its sub-env with the job's training seed (:func:`~.cases.training_seed`), so a job's
trials depend on its own learner and seeds only, and a group resumed after a kill, every job
from its own checkpoint, ends with the results of an uninterrupted run.

Training only: the evaluation (greedy, on the pymunk env, so every method's reported success
is on the reference dynamics) is the ordinary job's, run afterwards by
:func:`~.job.run_job`, which finds the finished checkpoint and goes straight to it.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from tqdm import tqdm

from herd_marl.envs import herding_v0
from policies import QLearner, TreeRepresentation
from policies.batched import BatchedGridLearners, BatchedQLearners
from policies.batched_tree import BatchedTreeLearners
from policies.lockstep import SequentialLearners, TrialRecord, train_lockstep

from .cases import training_seed
from .job import (
    job_dir,
    read_json,
    start_job,
    tree_of,
    trial_row,
    uncompressed,
    write_checkpoint,
)
from .methods import METHODS

__all__ = ["GroupSpec", "batch_of", "train_group", "trained"]


@dataclass(frozen=True)
class GroupSpec:
    """The seed jobs of one method that train together."""

    method: str
    seeds: tuple[int, ...]
    trials: int
    settings: dict[str, Any]
    out: str
    position: int = 0
    progress: bool = True


def batch_of(learners: list[QLearner]) -> BatchedQLearners | SequentialLearners:
    """The fastest lockstep form of ``learners``: a grid or tree batch where one covers them,
    else the learners one after another."""
    if all(tree_of(lr) is None for lr in learners):
        return BatchedGridLearners.from_learners(learners)
    try:
        return BatchedTreeLearners(learners)
    except ValueError:
        return SequentialLearners(learners)


def _saver(batch: BatchedQLearners | SequentialLearners, b: int) -> Callable[[Path], Any]:
    """How learner b's checkpoint is written (a batch writes it from its arrays)."""
    if isinstance(batch, SequentialLearners):
        return uncompressed(batch.learners[b])
    return lambda path: batch.save(b, path, compress=False)


def _tree(batch: BatchedQLearners | SequentialLearners, b: int) -> TreeRepresentation | None:
    if isinstance(batch, BatchedTreeLearners):
        return batch.tree(b)
    if isinstance(batch, SequentialLearners):
        return tree_of(batch.learners[b])
    return None


def _vector_env(action_type: str, seeds: tuple[int, ...], settings: dict[str, Any]) -> Any:
    env = dict(settings["env"])
    return herding_v0.vector_env(
        len(seeds),
        action_type=action_type,
        seed=0,  # unused: every start is reset from its trial's seed
        backend="numba",
        num_sheep=env.pop("num_sheep"),
        max_cycles=env.pop("max_cycles"),
        **env,
    )


def train_group(spec: GroupSpec) -> float:
    """Train (or resume) every job of the group that has not finished training; returns the
    seconds this call spent training (0 if there was nothing left)."""
    method = METHODS[spec.method]
    todo = [i for i, seed in enumerate(spec.seeds) if pending(spec, seed)]
    if not todo:
        return 0.0
    seeds = tuple(spec.seeds[i] for i in todo)
    folders = [job_dir(spec.out, spec.method, seed) for seed in seeds]
    started = [
        start_job(f, method, seed, spec.settings) for f, seed in zip(folders, seeds, strict=True)
    ]
    states = [state for _, state in started]
    batch = batch_of([learner for learner, _ in started])
    for b, state in enumerate(states):
        tree = _tree(batch, b)
        state["_splits_seen"] = 0 if tree is None else len(tree.splits)
    env = _vector_env(method.action_type, seeds, spec.settings)
    every = int(spec.settings["checkpoint_every"])
    files: list[IO[str]] = [(f / "trials.csv").open("a", newline="") for f in folders]
    writers = [csv.writer(f) for f in files]
    done_before = sum(s["trials"] for s in states)
    bar = tqdm(
        total=len(seeds) * spec.trials,
        initial=done_before,
        desc=f"{spec.method} x {len(seeds)} seeds (vector)",
        position=spec.position,
        leave=True,
        disable=not spec.progress,
        unit="trial",
    )
    clock = time.perf_counter()
    since = [clock] * len(seeds)

    def on_trial(record: TrialRecord) -> None:
        b = record.learner
        state = states[b]
        outcome = (record.success, record.steps, record.returns, record.visited)
        row = trial_row(spec.method, seeds[b], record.trial, outcome, _tree(batch, b), state)
        writers[b].writerow(row)
        bar.update()
        done = record.trial + 1
        if done % every == 0 or done == spec.trials:
            files[b].flush()
            os.fsync(files[b].fileno())
            now = time.perf_counter()
            write_checkpoint(folders[b], _saver(batch, b), state, done, now - since[b])
            since[b] = now

    try:
        train_lockstep(
            env,
            batch,
            [spec.trials - s["trials"] for s in states],
            on_trial,
            [s["trials"] for s in states],
            lambda b, trial: training_seed(seeds[b], trial),
        )
    finally:
        bar.close()
        for f in files:
            f.close()
        env.close()
    return time.perf_counter() - clock


def pending(spec: GroupSpec, seed: int) -> bool:
    """True if the group's job of ``seed`` has training left (neither trained nor finished)."""
    return (
        not trained(spec.out, spec.method, seed, spec.trials)
        and not (job_dir(spec.out, spec.method, seed) / "result.json").exists()
    )


def trained(out: str | Path, method: str, seed: int, trials: int) -> bool:
    """True if the job's training is complete (its last checkpoint holds all ``trials``)."""
    pointer = job_dir(out, method, seed) / "checkpoint.json"
    return pointer.exists() and int(read_json(pointer, ("trials",))["trials"]) >= trials
