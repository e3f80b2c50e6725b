r"""hunting_v0: M hunters capture K fleeing prey by touching them; captured prey leave the world.

## Description
The second follow-up task of Mao & Ray (multi-agent hunting), on the same world as `herding_v0`:
a circular arena of diameter $D = 7$ m centred at the origin, pymunk contacts between all
bodies and the wall, control at $f = 20$ Hz. The learnable agents `hunter_0 ... hunter_{M-1}`
are herder bodies (radius 0.15 m, top speed 1.5 m/s). The K prey are sheep bodies (radius
0.1 m) that by default move with the paper's flock model (eq. 1-4: they keep together and flee
every hunter, speed capped at $v_m = 0.5$ m/s). A **capture** is a pymunk contact between a
hunter and a prey during the step, reported by a collision handler (not a distance check): a
hunter placed touching a prey and moving into it captures it on the next step, one 0.5 m away
does not. A captured prey is removed from the world at the end of the step.

With `learnable_prey=True` the prey are agents too, `prey_0 ... prey_{K-1}`, with their own
observation space and the same action type (heterogeneous roles, as in MPE's `simple_tag`);
their top speed is $v_m$. A captured prey agent terminates and leaves `env.agents`.

## Action Space
`action_type` chooses, for every agent, exactly as in `herding_v0` but with a per-agent reference
point: the nearest live prey for a hunter, the nearest hunter for a prey. `"abstract"` (default)
`Discrete(6)`: 0 go toward the reference point, 1/2 approach from the left/right (+/-45 deg),
3/4 go around it from the left/right (circle of radius 1.5 m), 5 stop; `"concrete"`
`Discrete(33)`: 32 headings relative to the bearing to the reference point, then stop;
`"continuous"` `Box(-1, 1, (2,), float32)`: velocity as a fraction of the agent's top speed
(norm capped at 1).

## Observation Space
Positions in metres, velocities in m/s; $R = D / 2$, $v_h = 1.5$ m/s (hunters),
$v_p = \max(v_m, v_h)$ (prey can be pushed); $p$ is the observing agent's position. Values
are clipped to the bounds. Prey keep their slot (their index k) for the whole episode; the slot
of a captured prey is all zeros, so sizes never change.

Each hunter observes a `Box(float32)` vector of length $5 + 2 (M - 1) + 5 K$:

{{hunter observation table}}

Each learnable prey observes a `Box(float32)` vector of length $5 + 4 M + 3 (K - 1)$:

{{prey observation table}}

A captured prey's last observation is taken from where it was captured, with zero velocity.
`state()` is a `Box(float32)` vector, clipped to its bounds (captured prey read zero):

{{state table}}

## Rewards
Every hunter gets `capture_reward` $c = 1$ per prey captured on the step (a team reward;
several captures on one step add up), 0 otherwise; a learnable prey gets $-c$ on the step it is
captured and 0 otherwise:

$$
r^{\text{hunter}}_t = c \, n_t, \qquad
r^{\text{prey } k}_t = -c \cdot \mathbb{1}[\text{prey } k \text{ captured at } t],
$$

with $n_t$ the number of prey captured on step $t$. There is no shaping.

## Starting State
The prey form a settled flock (eq. 1-2 at rest), randomly rotated, with its COM uniform in a
disc of radius 2 m (kept inside the wall). Each hunter is uniform in a disc of radius 3.4 m
(kept inside the wall), at least 1.5 m from every prey and not overlapping another hunter.
`reset(options=...)` may fix `"herder_positions"` (M x 2, the hunters) and `"sheep_positions"`
(K x 2, the prey) in metres; a wrong shape or a point outside the arena raises `ValueError`;
unknown keys give a warning.

## Episode End
Every hunter terminates when the last prey is captured; a learnable prey terminates when it is
captured. All live agents are truncated after `max_cycles` steps (400 = 20 s).

## Info
Hunters: `captures` (prey captured this step), `captured` (so far this episode), `remaining`
(prey still free), `last_capture_step` (the step count at the latest capture, None before the
first; times 0.05 s for seconds) and `escapes` (bodies projected back inside the wall so far this
episode; 0 in normal runs). Learnable prey: `captured` (bool) and `escapes`.

## Arguments
`hunting_v0.parallel_env(num_hunters=1, num_prey=5, learnable_prey=False,
action_type="abstract", max_cycles=400, render_mode=None, behaviour=None, **params)`; `env(...)`
and `raw_env(...)` take the same arguments and give the AEC API. `params` overrides any field of
`herd_marl.config.WorldParams`, `FlockParams`, `ActionParams` or `HuntingParams` (for example
`sheep_max_speed=1.0` for faster prey, `capture_reward=10.0`); an unknown key raises
`TypeError` listing the valid ones, a bad value raises `ValueError`. `behaviour` replaces the
scripted prey's potential field with any `herd_marl.flock.SheepBehaviour`. The world is
`env.unwrapped.world` (`herder_positions` M x 2; `sheep_positions` the free prey, n x 2 with
$n \le K$ shrinking as prey are captured).

`hunting_v0.vector_env(num_envs, seed=None, backend="pymunk", max_cycles=400, **kwargs)` steps
`num_envs` of these envs (built with `kwargs`) together as arrays, (B, A, ...) per role: with
scripted prey the hunters' arrays themselves, with `learnable_prey=True` dicts keyed `"hunter"`
and `"prey"` (actions too). A captured prey keeps its row: terminated, reward 0 and zeros
observed after the step it was captured in. Same-step autoreset (`infos["final_obs"]`,
`infos["_final"]`), reset options `mask`, `seeds` (sub-env i starts as
`parallel_env(...).reset(seed=seeds[i])`) and the placement keys above with one row per
sub-env (`herd_marl.task_vector_env.TaskVectorEnv`). This env and both backends run one
simulator, the task's rules over B sub-envs (`herd_marl.tasks.hunting_batch`; this env is B = 1 on
pymunk). `backend="pymunk"`: one pymunk world per sub-env, bit for bit this env, a step costing
about B of its steps; `backend="numba"`: the sub-envs stepped on all cores on the compiled
circle physics, a capture being a hunter-prey contact in any substep as here: the same
starts from the same seeds, the same trajectories until bodies touch, the same behaviour in
distribution after.
`hunting_v0.torchrl_env(num_envs, device="cpu", state=False, **kwargs)` wraps it as a TorchRL
`EnvBase`, one agent group per role (the `torchrl` extra; `herd_marl.wrappers.torchrl_tasks`).

## Version History
- v0: initial release (herd_marl 0.1.0).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from herd_marl.config import ActionParams, FlockParams, WorldParams, split_params
from herd_marl.env import HerdMarlEnv
from herd_marl.envs._factory import aec_factories, torchrl_factory, vector_factory
from herd_marl.flock import SheepBehaviour
from herd_marl.registry import Clip, EnvEntry, Infos, Metric, TaskBenchmark, first_info_with
from herd_marl.tasks.hunting import (
    HUNTER_OBSERVATION,
    PREY_OBSERVATION,
    STATE,
    CutOffAgainstWall,
    HuntingParams,
    HuntingTask,
)
from herd_marl.tasks.layout import fill_tables

__all__ = [
    "ENTRY",
    "env",
    "hunting_outcome",
    "parallel_env",
    "raw_env",
    "torchrl_env",
    "vector_env",
]

NAME = "hunting_v0"

__doc__ = fill_tables(
    __doc__,
    {
        "hunter observation": HUNTER_OBSERVATION,
        "prey observation": PREY_OBSERVATION,
        "state": STATE,
    },
)


def parallel_env(
    num_hunters: int = 1,
    num_prey: int = 5,
    learnable_prey: bool = False,
    action_type: str = "abstract",
    max_cycles: int | None = 400,
    render_mode: str | None = None,
    behaviour: SheepBehaviour | None = None,
    **params: Any,
) -> HerdMarlEnv:
    """The hunting task as a PettingZoo ``ParallelEnv`` (specification: module docstring)."""
    routed = split_params(params, WorldParams, FlockParams, ActionParams, HuntingParams)
    task = HuntingTask(
        num_hunters=num_hunters,
        num_prey=num_prey,
        learnable_prey=learnable_prey,
        world_params=WorldParams(**routed[WorldParams]),
        flock_params=FlockParams(**routed[FlockParams]),
        action_params=ActionParams(**routed[ActionParams]),
        params=HuntingParams(**routed[HuntingParams]),
        behaviour=behaviour,
    )
    return HerdMarlEnv(task, action_type, max_cycles, render_mode, name=NAME)


raw_env, env = aec_factories(parallel_env, __doc__)
vector_env = vector_factory(parallel_env, NAME)
torchrl_env = torchrl_factory(vector_env, NAME)

_BENCHMARK_PREY = 5
"""Scripted prey of every ``benchmarks.tasks`` episode."""


def _time_to_last_capture(info: Mapping[str, Any], env: HerdMarlEnv) -> float | None:
    """Seconds from reset to the latest capture, None if nothing was captured."""
    last = info["last_capture_step"]
    return None if last is None else last * env.unwrapped.task.world_params.dt


def hunting_outcome(infos: Infos) -> str:
    """``captured k/K``: the prey captured so far, of all prey."""
    info = first_info_with(infos, "remaining")
    if info is None:
        return ""
    return f"captured {info['captured']}/{info['captured'] + info['remaining']}"


ENTRY = EnvEntry(
    task=HuntingTask,
    params=HuntingParams,
    team_argument="num_hunters",
    heuristic=CutOffAgainstWall,
    variants=({"learnable_prey": True, "num_hunters": 2, "num_prey": 3},),
    memory={
        "": {"num_hunters": 2, "num_prey": 3},
        "learnable_prey": {"num_hunters": 2, "num_prey": 3, "learnable_prey": True},
    },
    benchmark=TaskBenchmark(
        title=f"{_BENCHMARK_PREY} scripted prey",
        metrics=(
            Metric(
                "captures",
                lambda info, env: info["captured"],
                column="captures per episode",
                panel=f"prey captured (of {_BENCHMARK_PREY})",
            ),
            Metric(
                "all_caught",
                lambda info, env: info["remaining"] == 0,
                column="all caught",
                summary="share",
            ),
            Metric(
                "time_to_last_capture_s",
                _time_to_last_capture,
                column="time to last capture (s)",
                panel="time to last capture (s)",
            ),
        ),
        arguments={"num_prey": _BENCHMARK_PREY},
        ends_early="every prey is caught",
        note="Time to last capture is over the episodes with at least one capture ('-': none "
        "had one).",
    ),
    order=2,
    clip=Clip({"num_hunters": 2, "num_prey": 5}, 0, 200, hunting_outcome),
)
"""The second follow-up task; its variant adds learnable prey (a second role) and a second
hunter, and the memory runs capture and remove prey with and without them."""
