"""GIFs of a learned policy herding: the greedy AA+DTB policy on case 1 and on an unconstrained
start, written into the run folder beside the figures.

The policy is the first seed's final AA+DTB learner (``policies/<job>.npz``); a run without
AA+DTB shows the policy of Fig. 5 instead (its first tree method, else its first method). The
unconstrained start is the first of the run's evaluation set (held-out, or validation with
``--set eval_set=validation``), so the clip is one of the episodes its summary counts. Frames are
240 px, one every second step (10 frames/s, real time), 16 colours: two short episodes cost a
few seconds and well under 1 MB each.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from herd_marl.record import Policy, Recording, record_episode
from policies import IndependentLearners, QLearner, features_by_agent, load

from .cases import CASES, case_options, evaluation_sets
from .job import _make_env, policy_path
from .methods import METHODS
from .report import eval_set

__all__ = ["GIFS", "write_episode_gifs"]

GIFS = ("episode_case1.gif", "episode_unconstrained.gif")
"""The files :func:`write_episode_gifs` writes, in order."""

SHOWN = "AA+DTB"


def _shown_result(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The job whose policy the GIFs show (module docstring)."""
    for r in results:
        if r["method"] == SHOWN:
            return r
    trees = [r for r in results if METHODS[r["method"]].representation == "tree"]
    return (trees or results)[0]


def _greedy(learner: QLearner | IndependentLearners) -> Policy:
    """``learner``'s greedy actions on each live herder's ``(d1, d2, theta)`` from the infos,
    as the evaluation acts, in :func:`herd_marl.record.record_episode`'s policy shape; a single
    :class:`QLearner` drives the env's only agent."""

    def act(env: Any, _observations: dict[str, Any], infos: dict[str, Any]) -> dict[str, int]:
        features = features_by_agent({agent: infos[agent] for agent in env.agents})
        if isinstance(learner, IndependentLearners):
            return learner.act(features, greedy=True)
        if len(env.possible_agents) != 1:
            raise ValueError(
                f"learner is a single QLearner but the env has agents {env.possible_agents}; "
                "expected IndependentLearners"
            )
        return {agent: learner.act(f, greedy=True) for agent, f in features.items()}

    return act


def write_episode_gifs(
    out: Path,
    results: list[dict[str, Any]],
    settings: dict[str, Any],
    on_gif: Callable[[str], None] | None = None,
) -> list[Recording]:
    """Record the greedy policy of :func:`_shown_result` on case 1 and on the first
    unconstrained evaluation start; write ``GIFS`` into ``out``. ``on_gif(name)`` is called
    before each file is recorded (a progress bar naming it)."""
    shown = _shown_result(results)
    method = METHODS[shown["method"]]
    act = _greedy(load(policy_path(out, shown["method"], shown["seed"])))
    env = _make_env(method, settings)
    which = eval_set(results)
    start, seeds = evaluation_sets(1, which)[f"{which}_unconstrained"]
    episodes = [
        (GIFS[0], None, case_options(CASES[0], env.task.num_sheep, env.task.flock_params)),
        (GIFS[1], seeds[0], {"start": start}),
    ]
    recordings = []
    for name, seed, options in episodes:
        if on_gif is not None:
            on_gif(name)
        recordings.append(
            record_episode(env, act, out / name, seed=seed, options=options, every=2, size=240)
        )
    return recordings
