"""The follow-up tasks in ``benchmarks.vector_fidelity``: tracking_v0's and hunting_v0's numba
backends against their pymunk backends under the scripted baselines.

Every sub-env i of both backends is reset from the seed ``seed + i`` (so both start from the
start of ``tracking_v0.parallel_env().reset(seed=seed + i)``: the same positions, headings and
turn rates) and the scripted baseline (:class:`~herd_marl.tasks.tracking.PursueAndSpread`,
continuous actions, reading the bodies from the vector env's global state) runs one whole
episode. Per backend: the mean fraction of steps on which the target was tracked, with a 95%
normal interval over episodes, and on the pymunk side the share of sub-env steps in which two
bodies (trackers, target, distractor sheep) or a body and the wall touched.

Hunting likewise (:func:`hunting_outcomes`): the scripted hunters
(:class:`~herd_marl.tasks.hunting.CutOffAgainstWall`) against scripted prey, one episode per
seed on each backend; per backend the share of episodes in which every prey was caught and the
mean captures per episode, with 95% intervals.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from tqdm import tqdm

__all__ = [
    "BACKENDS",
    "HUNTING_CONFIG",
    "TRACKING_CONFIG",
    "hunting_outcomes",
    "tracking_outcomes",
]

BACKENDS = ("numba", "pymunk")


def _bodies(state: np.ndarray, columns: Any) -> dict[str, np.ndarray]:
    """The bodies' positions and velocities (B, k, 2) by block name, from global states."""
    names = (
        "tracker_positions",
        "tracker_velocities",
        "target_position",
        "target_velocity",
        "sheep_positions",
    )
    return {
        name: state[:, columns.slice(name)].astype(np.float64).reshape(len(state), -1, 2)
        for name in names
    }


def _touching(bodies: dict[str, np.ndarray], radius: np.ndarray, arena_radius: float) -> np.ndarray:
    """(B,) whether two bodies, or a body and the wall, touch in each sub-env."""
    pos = np.concatenate(
        [bodies["tracker_positions"], bodies["target_position"], bodies["sheep_positions"]], axis=1
    )
    gaps = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
    reach = radius[:, None] + radius[None]
    np.fill_diagonal(reach, 0.0)
    wall = np.linalg.norm(pos, axis=-1) + radius > arena_radius
    return np.any(gaps < reach, axis=(1, 2)) | np.any(wall, axis=1)


def _header(episodes: int, seed: int, max_cycles: int, config: dict[str, Any]) -> dict[str, Any]:
    """The settings every comparison records beside its numbers."""
    return {"episodes": episodes, "seed": seed, "max_cycles": max_cycles, "config": config}


def _backends(
    module: Any, episodes: int, seed: int, max_cycles: int, kwargs: dict[str, Any]
) -> Iterator[tuple[str, Any, Any]]:
    """(backend, vector env, task) for each backend: ``module.vector_env`` with continuous
    actions, sub-env i reset from the seed ``seed + i`` and recording each step's final state
    (the bodies before any autoreset); closed when the caller moves on."""
    task = module.parallel_env(**kwargs).unwrapped.task
    for backend in BACKENDS:
        env = module.vector_env(
            episodes, backend=backend, max_cycles=max_cycles, action_type="continuous", **kwargs
        )
        env.record_final_state = True
        env.reset(options={"seeds": np.arange(seed, seed + episodes)})
        yield backend, env, task
        env.close()


TRACKING_CONFIG = {"num_trackers": 3, "num_sheep": 5}
"""The team whose contacts the comparison exercises: three trackers among five distractor
sheep (tracking_v0's default is one tracker alone)."""


def tracking_outcomes(
    episodes: int = 200, seed: int = 3, max_cycles: int = 400, **kwargs: Any
) -> dict[str, Any]:
    """The scripted trackers on both backends from the same ``episodes`` seeds (module
    docstring); ``kwargs`` configure ``tracking_v0`` (:data:`TRACKING_CONFIG` otherwise)."""
    from benchmarks.stats import mean_ci
    from herd_marl.envs import tracking_v0
    from herd_marl.tasks.tracking import PursueAndSpread

    kwargs = kwargs or dict(TRACKING_CONFIG)
    heuristic = PursueAndSpread()
    out = _header(episodes, seed, max_cycles, kwargs)
    for backend, env, task in _backends(tracking_v0, episodes, seed, max_cycles, kwargs):
        wp = task.world_params
        m = task.num_trackers
        radius = np.array([wp.herder_radius] * m + [wp.sheep_radius] * (1 + task.num_sheep))
        tracked_column = task.observation_columns.start("tracked")
        tracked = np.zeros(episodes)
        contacts = 0
        for _ in tqdm(range(max_cycles), desc=f"tracking fidelity, {backend}", leave=False):
            bodies = _bodies(env.state(), task.state_columns)
            actions = np.stack(
                [
                    heuristic.actions_for(
                        bodies["tracker_positions"][b],
                        bodies["target_position"][b, 0],
                        bodies["target_velocity"][b, 0],
                        wp.herder_max_speed,
                        wp.arena_radius,
                    )
                    for b in range(episodes)
                ]
            )
            *_, infos = env.step(actions)
            tracked += infos["final_obs"][:, 0, tracked_column]
            if backend == "pymunk":
                after = _bodies(infos["final_state"], task.state_columns)
                contacts += int(_touching(after, radius, wp.arena_radius).sum())
        fraction = tracked / max_cycles
        out[backend] = {
            "tracked_fraction": float(fraction.mean()),
            "tracked_fraction_ci": list(mean_ci(fraction)),
        }
        if backend == "pymunk":
            out["contact_share"] = contacts / (episodes * max_cycles)
    return out


HUNTING_CONFIG = {"num_hunters": 2, "num_prey": 5}
"""Two hunters after five scripted prey: every capture is a contact, and the prey crowd."""


def hunting_outcomes(
    episodes: int = 200, seed: int = 4, max_cycles: int = 400, **kwargs: Any
) -> dict[str, Any]:
    """The scripted hunters on both backends from the same ``episodes`` seeds (module
    docstring); ``kwargs`` configure ``hunting_v0`` (:data:`HUNTING_CONFIG` otherwise)."""
    from benchmarks.stats import mean_ci, wilson
    from herd_marl.envs import hunting_v0
    from herd_marl.tasks.hunting import CutOffAgainstWall

    kwargs = kwargs or dict(HUNTING_CONFIG)
    heuristic = CutOffAgainstWall()
    out = _header(episodes, seed, max_cycles, kwargs)
    for backend, env, task in _backends(hunting_v0, episodes, seed, max_cycles, kwargs):
        columns = task.state_columns
        m, k = task.num_hunters, task.num_prey
        captures = np.zeros(episodes)
        running = np.ones(episodes, dtype=bool)  # still in its first episode
        for _ in tqdm(range(max_cycles), desc=f"hunting fidelity, {backend}", leave=False):
            state = env.state().astype(np.float64)
            hunters = state[:, columns.slice("hunter_positions")].reshape(episodes, m, 2)
            prey = state[:, columns.slice("prey_positions")].reshape(episodes, k, 2)
            velocities = state[:, columns.slice("prey_velocities")].reshape(episodes, k, 2)
            alive = state[:, columns.slice("alive")] > 0.5
            actions = np.stack(
                [
                    heuristic.actions_for(
                        hunters[b],
                        prey[b][alive[b]],
                        velocities[b][alive[b]],
                        task.world_params.arena_radius,
                    )
                    for b in range(episodes)
                ]
            )
            _, rewards, _, _, infos = env.step(actions)
            captures += np.where(running, rewards[:, 0] / task.params.capture_reward, 0.0)
            running &= ~infos["_final"]
            if not running.any():
                break
        caught_all = captures >= k
        out[backend] = {
            "all_caught": float(caught_all.mean()),
            "all_caught_ci": list(wilson(int(caught_all.sum()), episodes)),
            "captures": float(captures.mean()),
            "captures_ci": list(mean_ci(captures)),
        }
    return out
