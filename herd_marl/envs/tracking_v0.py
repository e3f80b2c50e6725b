r"""tracking_v0: M trackers keep a fast, fleeing, wandering target within a tracking radius.

## Description
The first follow-up task of Mao & Ray (multi-agent tracking), on the same world as `herding_v0`:
a circular arena of diameter $D = 7$ m centred at the origin, pymunk contacts between all
bodies and the wall, control at $f = 20$ Hz. The learnable agents `tracker_0 ... tracker_{M-1}`
are herder bodies (radius 0.15 m, top speed 1.5 m/s). The target is one scripted body (a sheep
body: radius 0.1 m, 1 kg). Each step its desired velocity is

$$
v = -\sum_j \frac{K_{3t}}{\lVert d_j \rVert^2} \, \hat d_j
    - \frac{K_4}{\lVert d_B \rVert^2} \, \hat p + w \, (\cos \phi, \sin \phi)
$$

(eq. 3 with the target's own gain $K_{3t}$ = `flee_gain` = 3.5 m³/s over $d_j$ from the target
to tracker $j$; eq. 4 with the flock's $K_4 = 0.02$ m³/s, $d_B$ from the target to the nearest
point of the wall and $\hat p$ the outward direction of the target's position; a wander of
speed $w$ = `wander_speed` = 0.5 m/s; $\hat d = d / \lVert d \rVert$), capped at
`target_max_speed` = 2.5 m/s. The wander heading $\phi$ turns at a rate that is an
Ornstein-Uhlenbeck process (mean 0, time constant `wander_tau` = 1 s, stationary standard
deviation `wander_turn_std` = 1.5 rad/s) drawn from the env's Generator. Within `slide_distance`
= 0.25 m of the wall, an outward push is turned along the wall at the same speed, the way the
tangential part points (a cornered target runs along the wall instead of being pinned).
Optionally `num_sheep` distractor sheep (default 0) move with the paper's flock (eq. 1-4),
fleeing the trackers; they get in the way but do not matter for the reward.

The default speeds make the task cooperative: the target is 5/3 as fast as a tracker and flees
at a tracker's top speed from 1.5 m away, so one tracker alone cannot stay within 1 m of it
once it runs along the wall, while several can box it in. Measured with the
`policies.heuristic.PursueAndSpread` baseline over 30 episodes (`benchmarks/tasks.py`,
`docs/tasks.md`): one tracker keeps the target 34% of the time (9-55% per episode), two 83%,
three 86% (80-91%); random trackers never do.

## Action Space
`action_type` chooses, for every tracker, exactly as in `herding_v0` but with the target as
the reference point: `"abstract"` (default) `Discrete(6)`: 0 go toward the target, 1/2
approach from the left/right (+/-45 deg), 3/4 go around it from the left/right (circle of
radius 1.5 m), 5 stop; `"concrete"` `Discrete(33)`: 32 headings relative to the
tracker-to-target bearing, then stop; `"continuous"` `Box(-1, 1, (2,), float32)`: velocity as
a fraction of the top speed (norm capped at 1).

## Observation Space
Each tracker observes a `Box(float32)` vector of length $11 + 2 (M - 1) + 2 K$, with
$K = \min(k_o, N)$ ($k_o$ = `observed_sheep` = 5; $K = 0$ without distractors). Positions in
metres, velocities in m/s; $R = D / 2$, $v_h = 1.5$ m/s, $v_t = 2.5$ m/s; $p$ is the tracker's
position and $p_t$ the target's. Values are clipped to the bounds.

{{observation table}}

All trackers have identical observation and action spaces (parameter sharing works as is).
`state()` is a `Box(float32)` vector, clipped to its bounds ($v_m$ the sheep's top speed):

{{state table}}

## Rewards
One shared team reward per step, the same for every tracker:

$$
r_t = \mathbb{1}[d_{\min} \le 1] - 0.01 \max(0, d_{\min} - 1),
$$

where $d_{\min}$ is the distance from the target to the nearest tracker (m): a point per
tracked step, and a small shaping term that leads the trackers in from afar (`tracked_reward`
= 1, `distance_penalty` = 0.01, `tracking_radius` = 1 m).

## Starting State
The target is uniform in a disc of radius 2.5 m. Distractor sheep form a settled flock
(eq. 1-2 at rest), randomly rotated, anywhere it fits inside the wall, no sheep within 0.5 m of
the target. Each tracker is uniform in a disc of radius 3.4 m (kept inside the wall), at least
1.5 m from the target (so no episode starts tracked) and not overlapping other bodies. The wander
heading is uniform and its turn rate drawn from its stationary distribution.
`reset(options=...)` may fix `"herder_positions"` (M x 2, the trackers), `"sheep_positions"`
(N x 2, the distractors) and `"target_position"` (2,) in metres; a wrong shape or a point
outside the arena raises `ValueError`; unknown keys give a warning.

## Episode End
The task never terminates. All trackers are truncated after `max_cycles` steps (400 = 20 s).

## Info
`infos[agent]`: `distance` (this tracker to the target, m), `nearest_distance` ($d_{\min}$, m),
`tracked` (bool, this step), `tracked_fraction` (tracked steps / steps so far this episode; the
task's metric, 0 right after reset) and `escapes` (bodies projected back inside the wall so far
this episode; 0 in normal runs).

## Arguments
`tracking_v0.parallel_env(num_trackers=1, num_sheep=0, action_type="abstract", max_cycles=400,
render_mode=None, behaviour=None, **params)`; `env(...)` and `raw_env(...)` take the same
arguments and give the AEC API. `params` overrides any field of `herd_marl.config.WorldParams`,
`FlockParams`, `ActionParams` or `TrackingParams` (for example `target_max_speed=2.0`,
`tracking_radius=1.5`, `herder_max_speed=2.0`); an unknown key raises `TypeError` listing the
valid ones, a bad value raises `ValueError`. `behaviour` replaces the distractor sheep's
potential field with any `herd_marl.flock.SheepBehaviour`. The world is `env.unwrapped.world`
(`herder_positions` M x 2, `sheep_positions` N x 2, `positions("target")` 1 x 2).

`tracking_v0.vector_env(num_envs, seed=None, backend="pymunk", max_cycles=400, **kwargs)` steps
`num_envs` of these envs (built with `kwargs`) together as arrays: observations (B, M, D),
actions (B, M) or (B, M, 2), rewards, terminations and truncations (B, M), same-step autoreset
(`infos["final_obs"]`, `infos["_final"]`), reset options `mask`, `seeds` (sub-env i starts as
`parallel_env(...).reset(seed=seeds[i])`) and the placement keys above with one row per
sub-env (`herd_marl.task_vector_env.TaskVectorEnv`). This env and both backends run one
simulator, the task's rules over B sub-envs (`herd_marl.tasks.tracking_batch`; this env is B = 1 on
pymunk). `backend="pymunk"`: one pymunk world per sub-env, bit for bit this env, a step costing
about B of its steps; `backend="numba"`: the sub-envs stepped on all cores on the compiled
circle physics: the same starts from the same seeds, the same trajectories until bodies
touch, the same behaviour in distribution after.
`tracking_v0.torchrl_env(num_envs, device="cpu", state=False, **kwargs)` wraps it as a TorchRL
`EnvBase`, one agent group per role (the `torchrl` extra; `herd_marl.wrappers.torchrl_tasks`).

## Version History
- v0: initial release (herd_marl 0.1.0).
"""

from __future__ import annotations

from typing import Any

from herd_marl.config import ActionParams, FlockParams, WorldParams, split_params
from herd_marl.env import HerdMarlEnv
from herd_marl.envs._factory import aec_factories, torchrl_factory, vector_factory
from herd_marl.flock import SheepBehaviour
from herd_marl.registry import Clip, EnvEntry, Infos, Metric, TaskBenchmark, first_info_with
from herd_marl.tasks.layout import fill_tables
from herd_marl.tasks.tracking import (
    OBSERVATION,
    STATE,
    PursueAndSpread,
    TrackingParams,
    TrackingTask,
)

__all__ = [
    "ENTRY",
    "env",
    "parallel_env",
    "raw_env",
    "torchrl_env",
    "tracking_outcome",
    "vector_env",
]

NAME = "tracking_v0"

__doc__ = fill_tables(__doc__, {"observation": OBSERVATION, "state": STATE})


def parallel_env(
    num_trackers: int = 1,
    num_sheep: int = 0,
    action_type: str = "abstract",
    max_cycles: int | None = 400,
    render_mode: str | None = None,
    behaviour: SheepBehaviour | None = None,
    **params: Any,
) -> HerdMarlEnv:
    """The tracking task as a PettingZoo ``ParallelEnv`` (specification: module docstring)."""
    routed = split_params(params, WorldParams, FlockParams, ActionParams, TrackingParams)
    task = TrackingTask(
        num_trackers=num_trackers,
        num_sheep=num_sheep,
        world_params=WorldParams(**routed[WorldParams]),
        flock_params=FlockParams(**routed[FlockParams]),
        action_params=ActionParams(**routed[ActionParams]),
        params=TrackingParams(**routed[TrackingParams]),
        behaviour=behaviour,
    )
    return HerdMarlEnv(task, action_type, max_cycles, render_mode, name=NAME)


raw_env, env = aec_factories(parallel_env, __doc__)
vector_env = vector_factory(parallel_env, NAME)
torchrl_env = torchrl_factory(vector_env, NAME)


def tracking_outcome(infos: Infos) -> str:
    """``on target`` or ``off target`` now, and the share of the steps so far on target."""
    info = first_info_with(infos, "tracked")
    if info is None:
        return ""
    state = "on target" if info["tracked"] else "off target"
    return f"{state} ({info['tracked_fraction']:.0%} of steps)"


ENTRY = EnvEntry(
    task=TrackingTask,
    params=TrackingParams,
    team_argument="num_trackers",
    heuristic=PursueAndSpread,
    variants=({"num_trackers": 2, "num_sheep": 3},),
    memory={"": {"num_trackers": 2, "num_sheep": 3}},
    benchmark=TaskBenchmark(
        title="fraction of steps tracked",
        metrics=(
            Metric(
                "tracked_fraction",
                lambda info, env: info["tracked_fraction"],
                column="fraction of steps tracked",
                panel="fraction of steps tracked",
                bounded=True,
            ),
        ),
    ),
    order=1,
    clip=Clip({"num_trackers": 3}, 0, 160, tracking_outcome),
)
"""The first follow-up task; its variant and memory run add distractor sheep and a second
tracker, which the defaults leave out. The benchmark's metric is the task's own,
``tracked_fraction``."""
