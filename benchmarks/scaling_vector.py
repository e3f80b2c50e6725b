"""The scaling study's scripted herders on the vector env, from the pymunk rows' own starts.

The learned rows of :mod:`benchmarks.scaling` train on ``herding_v0.vector_env`` (numba
physics) and every row is judged on ``herding_v0.parallel_env`` (pymunk, the reference). The
rows ``random@vector``, ``drive-from-behind@vector`` and ``strombom@vector`` run the scripted
herders on the vector env instead, one sub-env per held-out start: each sub-env is reset with
that start's seed, which gives it the start of the PettingZoo env's ``reset(seed=...)`` bit for
bit, so a pair of rows (``strombom`` and ``strombom@vector``) differs in the physics only.
Where a pair differs beyond its intervals, the world the learners trained in is not the one
they are judged in.

Each sub-env's first episode counts (the vector env resets a finished sub-env at once; later
episodes are ignored), with the same success flag and step count as the PettingZoo rows.
"""

from __future__ import annotations

import numpy as np

from benchmarks.vector_fidelity import first_episodes, heuristic_actions
from herd_marl.envs import herding_v0
from policies.heuristic import DriveFromBehind, Strombom

__all__ = ["HEURISTICS", "SCRIPTED", "VECTOR_SUFFIX", "scripted_on_vector"]

HEURISTICS = {"drive-from-behind": DriveFromBehind, "strombom": Strombom}
"""The scaling study's scripted herders by row name (each row makes its own, default one)."""
SCRIPTED = ("random", *HEURISTICS)
"""The scripted rows: the heuristics and uniformly random continuous actions."""

VECTOR_SUFFIX = "@vector"
"""Appended to a scripted policy's name for its row on the vector env."""


def scripted_on_vector(
    policy: str, m: int, n: int, episodes: int, seed: int, max_cycles: int, random_seed: int
) -> tuple[int, list[float]]:
    """Successes and times to goal (s) of the scripted ``policy`` (``random``,
    ``drive-from-behind`` or ``strombom``) on the vector env from the held-out starts (reset
    seeds ``seed`` .. ``seed + episodes - 1``, as the PettingZoo rows run them);
    ``random`` draws its actions from ``numpy.random.default_rng(random_seed)``."""
    if policy not in SCRIPTED:
        raise ValueError(
            f"policy={policy!r} is not a scripted policy; expected one of {list(SCRIPTED)}"
        )
    env = herding_v0.vector_env(
        episodes,
        num_herders=m,
        num_sheep=n,
        action_type="continuous",
        max_cycles=max_cycles,
        seed=seed,
    )
    env.reset(options={"seeds": np.arange(seed, seed + episodes)})
    if policy == "random":
        rng = np.random.default_rng(random_seed)
        success, steps = first_episodes(env, lambda env: rng.uniform(-1.0, 1.0, (episodes, m, 2)))
    else:
        heuristic = HEURISTICS[policy]()
        success, steps = first_episodes(env, lambda env: heuristic_actions(heuristic, env))
    dt = env.task.world_params.dt
    env.close()
    return int(success.sum()), [float(k * dt) for k in steps[success]]
