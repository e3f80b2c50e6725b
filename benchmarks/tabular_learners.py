"""The scaling benchmark's tabular rows: the paper's learners per herder, and their trees.

* ``aa-independent``, ``aa-dtb-independent``: one AA (grid) or AA+DTB (literal Table I tree)
  Q-learner per herder, built by the single-herder benchmark's ``make_learner`` with its
  learner parameters, each on its own herder's ``(d1, d2, theta)`` and the team reward, all
  trained in lockstep on the vector env (:func:`train_independent`);
* ``aa-distilled-independent``: each herder's AA learner of the same seed distilled into its
  own CART tree (:func:`policies.distill.distil_team`: the team's greedy rollouts, DAgger
  rounds, the tree size chosen on validation starts), the compact-tree method that generalised
  best with one herder. :data:`DISTIL` gives its budget, smaller than the single-herder
  benchmark's (300 rollouts, 200 validation starts, 3 rounds, 9 sizes), because every rollout
  runs on the PettingZoo env with M herders.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from benchmarks.single_herder.lockstep_jobs import batch_of
from benchmarks.single_herder.methods import METHODS, make_learner
from benchmarks.single_herder.settings import Settings
from herd_marl.envs import herding_v0
from policies import IndependentLearners, QLearner, info_features, save
from policies.lockstep import TrialRecord, train_lockstep

__all__ = [
    "DISTIL",
    "DISTILLED",
    "TABULAR",
    "TRAINING_SEED",
    "distil_settings",
    "distil_teams",
    "greedy_team",
    "save_teams",
    "train_independent",
]

TABULAR = {"aa-independent": "AA", "aa-dtb-independent": "AA+DTB"}
"""The tabular rows trained per herder and the single-herder benchmark's method of each."""
DISTILLED = "aa-distilled-independent"
"""The row of AA teams distilled into one CART tree per herder."""
DISTIL: dict[str, Any] = {
    "episodes": 100,
    "validation_episodes": 50,
    "dagger_rounds": 2,
    "sizes": [2, 4, 8, 16, 32],
}
"""The distilled row's budget: teacher rollouts (constrained starts), validation starts of each
kind, DAgger rounds and candidate tree sizes."""
DISTIL_SEED = 40_000_000
"""Distillation rollout k of seed s resets from ``DISTIL_SEED + 100_000 s + k``, validation
start k from ``DISTIL_SEED + 100_000 s + 50_000 + k``: apart from the training and held-out
seeds."""


TRAINING_SEED = 50_000_000
"""Training trial t of seed s in a cell resets from ``TRAINING_SEED + 100_000 s + t``: far from
the held-out seeds (``--seed`` on)."""


def greedy_team(team: dict[str, QLearner]) -> Callable[[Any, Any, dict[str, Any]], dict]:
    """A team's greedy policy ``(env, observations, infos) -> actions``: each learner acts on its
    own herder's features in the env's infos."""
    return lambda env, observations, infos: {
        a: team[a].act(info_features(infos[a]), greedy=True) for a in env.agents
    }


def train_independent(
    policy: str, m: int, n: int, seeds: Sequence[int], trials: int, max_cycles: int
) -> tuple[list[dict[str, QLearner]], int]:
    """One learner of the tabular ``policy``'s method (:data:`TABULAR`) per herder for each
    seed, trained in lockstep on the vector env (one sub-env per seed; learner ``i * M + h``
    is herder h of seed i, seeded ``1000 * seed + h``); returns ``[{agent: learner}]`` per seed
    and the env steps taken."""
    settings = Settings().to_dict()
    env = herding_v0.vector_env(
        len(seeds),
        num_herders=m,
        num_sheep=n,
        action_type="abstract",
        backend="numba",
        seed=0,
        max_cycles=max_cycles,
    )
    method = METHODS[TABULAR[policy]]
    learners = [
        make_learner(method, 1_000 * s + h, settings["learner"], settings["grid"], settings["tree"])
        for s in seeds
        for h in range(m)
    ]
    batch = batch_of(learners)
    steps = [0]

    def count(record: TrialRecord) -> None:
        if record.learner % m == 0:
            steps[0] += record.steps

    train_lockstep(
        env,
        batch,
        trials,
        count,
        start_seeds=lambda b, t: TRAINING_SEED + 100_000 * seeds[b] + t,
    )
    env.close()
    trained = batch.to_learners()
    teams = [{f"herder_{h}": trained[i * m + h] for h in range(m)} for i in range(len(seeds))]
    return teams, steps[0]


def save_teams(
    folder: Path,
    policy: str,
    m: int,
    n: int,
    seeds: Sequence[int],
    teams: list[dict[str, QLearner]],
) -> None:
    """Each seed's team as one policy file, ``<policy>_M<m>_N<n>_seed<s>.npz``
    (``policies.load`` gives it back as ``IndependentLearners``)."""
    for seed, team in zip(seeds, teams, strict=True):
        save(IndependentLearners(team), folder / f"{policy}_M{m}_N{n}_seed{seed}.npz")


def distil_settings() -> dict[str, Any]:
    """What a distilled row records of its budget (a changed default refuses old rows)."""
    return {k: (list(v) if isinstance(v, list) else v) for k, v in DISTIL.items()}


def distil_teams(
    teams: list[dict[str, QLearner]], m: int, n: int, seeds: Sequence[int], max_cycles: int
) -> tuple[list[dict[str, QLearner]], list[dict[str, Any]]]:
    """Each seed's team of teachers distilled into one tree per herder (:data:`DISTIL`);
    returns the student teams and, per seed, the chosen size and every size's validation
    scores."""
    from policies.distill import distil_team

    env = herding_v0.parallel_env(
        num_herders=m, num_sheep=n, action_type="abstract", max_cycles=max_cycles
    )
    students: list[dict[str, QLearner]] = []
    notes: list[dict[str, Any]] = []
    for seed, team in zip(seeds, teams, strict=True):
        first = DISTIL_SEED + 100_000 * seed
        result = distil_team(
            team,
            env,
            DISTIL["sizes"],
            [first + k for k in range(DISTIL["episodes"])],
            [first + 50_000 + k for k in range(DISTIL["validation_episodes"])],
            dagger_rounds=DISTIL["dagger_rounds"],
            seed=seed,
        )
        students.append(result.learners)
        notes.append(
            {"size": result.leaves, "validation": {str(k): v for k, v in result.scores.items()}}
        )
    env.close()
    return students, notes
