"""The follow-up tasks' vector envs against their PettingZoo envs: the rows of
``benchmarks.throughput`` for tracking_v0 and hunting_v0.

For every task module with a ``vector_env`` other than herding_v0 (whose rows are
:mod:`benchmarks.throughput`'s own) and every backend it has, the vector env at
:data:`TASK_BATCH` sub-envs (the module's default configuration, random actions from one seeded
Generator for every role, same-step autoreset included) and the module's PettingZoo env (the
same configuration, random actions from its spaces, resets included) run in alternating rounds;
the ratio is the quotient of the two sides' median rates, each round's own ratio kept beside it.
Episodes last at most ``EPISODE_STEPS`` steps on both sides.
"""

from __future__ import annotations

import functools
import importlib
import statistics
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = ["TASK_BATCH", "TASK_MODULES", "measure_tasks", "task_markdown"]

TASK_BATCH = 1024
"""Sub-envs of every follow-up task's vector row."""
TASK_MODULES = ("tracking_v0", "hunting_v0")
"""The env modules measured here (herding_v0 has rows of its own)."""


def task_vector_factory(
    module: Any, backend: str, episode_steps: int, seed: int = 0
) -> Callable[[int], Callable[[], None]]:
    """``module.vector_env`` on ``backend`` as a batched factory (a call builds B sub-envs,
    reset and seeded, and returns one step of all of them with random actions per role)."""

    def make(batch: int) -> Callable[[], None]:
        warm = module.vector_env(2, seed=seed, backend=backend, max_cycles=episode_steps)
        warm.reset()
        rng = np.random.default_rng(seed)
        for _ in range(episode_steps + 1):  # compiles the step and the autoreset, untimed
            warm.step(_random(warm, 2, rng))
        warm.close()
        env = module.vector_env(batch, seed=seed, backend=backend, max_cycles=episode_steps)
        env.reset()
        return lambda: env.step(_random(env, batch, rng))

    return make


def _random(env: Any, batch: int, rng: np.random.Generator) -> Any:
    """Uniform random actions for every role of ``env`` (an array for one role)."""
    out = {}
    for role in env.roles:
        space = env.single_action_spaces[role.prefix]
        if isinstance(space, spaces.Discrete):
            out[role.prefix] = rng.integers(0, int(space.n), (batch, role.count))
        else:
            out[role.prefix] = rng.uniform(-1.0, 1.0, (batch, role.count, *space.shape))
    return out if len(env.roles) > 1 else out[env.roles[0].prefix]


def measure_tasks(
    seconds: float,
    rounds: int,
    episode_steps: int,
    steps_per_second: Callable[..., float],
    batched_steps_per_second: Callable[..., float],
    bar: Any,
) -> list[dict[str, Any]]:
    """One row per (task module, backend): the vector and PettingZoo rates by round, their
    medians and the ratio of the medians (``bar`` is updated once per measurement)."""
    from herd_marl.task_vector_env import BACKENDS

    rows = []
    for name in TASK_MODULES:
        module = importlib.import_module(f"herd_marl.envs.{name}")
        for backend in BACKENDS:
            try:
                module.vector_env(1, backend=backend).close()
            except ValueError:  # the task has no batched rules for this backend
                continue
            factory = task_vector_factory(module, backend, episode_steps)
            vector, single = [], []
            for _ in range(rounds):
                vector.append(batched_steps_per_second(factory, TASK_BATCH, seconds))
                make = functools.partial(module.parallel_env, max_cycles=episode_steps)
                single.append(steps_per_second(make, seconds))
                bar.update(2)
            rows.append(
                {
                    "env": name,
                    "backend": backend,
                    "num_envs": TASK_BATCH,
                    "episode_steps": episode_steps,
                    "vector_steps_per_s_by_round": vector,
                    "pettingzoo_steps_per_s_by_round": single,
                    "vector_steps_per_s": statistics.median(vector),
                    "pettingzoo_steps_per_s": statistics.median(single),
                    "ratio": statistics.median(vector) / statistics.median(single),
                    "ratio_by_round": [v / p for v, p in zip(vector, single, strict=True)],
                }
            )
    return rows


def count_measurements(rounds: int) -> int:
    """Progress-bar units of :func:`measure_tasks` (an upper bound: two per round and backend)."""
    from herd_marl.task_vector_env import BACKENDS

    return 2 * rounds * len(TASK_MODULES) * len(BACKENDS)


def task_markdown(rows: list[dict[str, Any]], rounds: int, seconds: float) -> list[str]:
    """The follow-up tasks' table and how its ratios were computed (no lines without rows)."""
    if not rows:
        return []
    lines = [
        "",
        f"Follow-up tasks (`<task>.vector_env` at B = {TASK_BATCH:,} against "
        "`<task>.parallel_env`, each with its default configuration and random actions, "
        f"episodes of at most {rows[0]['episode_steps']} steps, resets included):",
        "",
        "| env | vector backend | vector env steps/s | PettingZoo steps/s | ratio | each round |",
        "|---|---|---:|---:|---:|---|",
    ]
    for r in rows:
        rounds_text = ", ".join(f"{v:.1f}x" for v in r["ratio_by_round"])
        lines.append(
            f"| {r['env']} | {r['backend']} | {r['vector_steps_per_s']:,.0f} | "
            f"{r['pettingzoo_steps_per_s']:,.0f} | **{r['ratio']:.1f}x** | {rounds_text} |"
        )
    lines += [
        "",
        f"A ratio is the quotient of the two sides' median rates over {rounds} alternating "
        f"rounds of {seconds:g} s each in the same run. Both backends and the PettingZoo env run "
        "the task's batched rules: the pymunk backend on B pymunk worlds, at about the "
        "PettingZoo env's speed per sub-env, the numba backend on the compiled circle physics.",
    ]
    return lines
