r"""herding_v0: M herders drive a flock of N scripted sheep to a goal in a circular arena.

### Description
The task of Mao & Ray, *Hierarchical State Representation and Action Abstractions in
Q-Learning for Agent-Based Herding*. A circular arena of diameter $D = 7$ m is centred at the
origin; the goal is $P_G = (0, -2.8)$ m. Sheep are scripted: every control step each sheep $k$
takes the velocity of the potential field of eq. 1-4 (docs/design.md, "The flock model"),

$$
\begin{aligned}
v_k &= c_1 - c_2 - c_3, \\
c_1 &= \sum_i \left[ \frac{K_1}{(\lVert d_{A_i} \rVert + s)^2}
      - \frac{K_2}{\lVert d_{A_i} \rVert^2} \right] \hat d_{A_i}, \\
c_2 &= \sum_j \frac{K_3}{\lVert d_{H_j} \rVert^2} \, \hat d_{H_j}, \qquad
c_3 = \frac{K_4}{\lVert d_B \rVert^2} \, \hat d_B,
\end{aligned}
$$

with $d_{A_i}$ from sheep $k$ to sheep $i$, $d_{H_j}$ from sheep $k$ to herder $j$, $d_B$ from
sheep $k$ to the nearest point of the wall and $\hat d = d / \lVert d \rVert$; $K_1 = K_3 = 1$,
$K_2 = 0.8$, $K_4 = 0.02$, $s = 0.05$ m (attraction among sheep at long range, repulsion at
short range, repulsion from every herder and from the wall), the speed capped at
$v_m = 0.5$ m/s. Herders are the learnable agents `herder_0 ... herder_{M-1}` (top speed
1.5 m/s). pymunk resolves contacts between sheep (radius 0.1 m), herders (radius 0.15 m) and
the wall. Control runs at $f = 20$ Hz.

### Action Space
`action_type` chooses, for every herder:
- `"abstract"` (default): `Discrete(6)`, the paper's sheepdog commands: 0 go toward the flock
  COM, 1 approach from the left (+45 deg), 2 approach from the right (-45 deg), 3 go around
  from the left, 4 go around from the right (along the circle of radius $r_c = 1.5$ m about the
  COM), 5 stop.
- `"concrete"`: `Discrete(33)`: action $k < 32$ heads at top speed along the herder-to-COM
  bearing rotated by $2 \pi k / 32$ counter-clockwise; 32 stops.
- `"continuous"`: `Box(-1, 1, (2,), float32)`: velocity as a fraction of the top speed
  (clipped to the box, norm capped at 1).

### Observation Space
Each herder observes a `Box(float32)` vector of length $12 + 2 (M - 1) + 2 K$, with
$K = \min(k_o, N)$ ($k_o$ = `observed_sheep` = 5). Positions in metres, velocities in m/s,
angles in radians; $R = D / 2$, $v_h = 1.5$ m/s the herders' top speed; $p$ is the herder's
position and $\bar p$ the flock's centre of mass (COM). Values are clipped to the bounds.

{{observation table}}

All herders have identical observation and action spaces (parameter sharing works as is).
`state()` is a `Box(float32)` vector, clipped to its bounds ($v_m$ the sheep's top speed):

{{state table}}

### Rewards
One shared team reward per step, the same for every herder:

$$
r_t = -0.01 + 10 \, (d_{2,t-1} - d_{2,t}) + 10 \cdot \mathbb{1}[\text{success at } t]
$$

(step penalty, progress of the COM toward the goal, success bonus; defaults `step_penalty`,
`progress_weight`, `success_bonus` of docs/design.md, "Decided defaults").

### Starting State
`start="constrained"` (training, as in the paper): the flock is a settled formation (eq. 1-2 at
rest), randomly rotated, with its COM uniform in a disc of radius 2.5 m and >= 1 m from the
goal; each herder is uniform in a disc of radius 3.4 m, >= 1 m from the COM and within +/-45 deg
of the goal-to-COM direction behind the flock, so the flock lies between herder and goal.
`start="unconstrained"`: the same without the cone. `reset(options=...)` may fix
`"herder_positions"` (M x 2) and `"sheep_positions"` (N x 2) in metres and override `"start"`;
a wrong shape or a point outside the arena raises `ValueError`; unknown keys give a warning.

### Episode End
All herders terminate when the COM is within $d_G = 0.25$ m of the goal, $d_2 \le d_G$
(success). All are truncated after `max_cycles` steps (400 = $T_f$ of 20 s).

### Info
`infos[agent]`: `d1`, `d2`, `theta` (that herder's paper state), `success` (bool) and `escapes`
(bodies found outside the wall and projected back so far this episode; 0 in normal runs).

### Arguments
`herding_v0.parallel_env(num_herders=1, num_sheep=5, action_type="abstract", max_cycles=400,
start="constrained", render_mode=None, behaviour=None, **params)`; `env(...)` and `raw_env(...)`
take the same arguments and give the AEC API. `params` overrides any field of
`herd_marl.config.WorldParams`, `FlockParams`, `ActionParams` or `HerdingParams` (for example
`sheep_max_speed=0.4`, `goal_radius=0.3`, `around_radius=1.0`); an unknown key raises
`TypeError` listing the valid ones, a bad value raises `ValueError`. `behaviour` replaces the
sheep's potential field with any `herd_marl.flock.SheepBehaviour`. The world is
`env.unwrapped.world` (`sheep_positions` N x 2, `herder_positions` M x 2).

`herding_v0.vector_env(num_envs, num_herders=1, num_sheep=5, action_type="abstract",
backend="numba", seed=None, max_cycles=400, start="constrained", **params)` runs `num_envs` of
these envs per call as arrays (observations (B, M, D), actions (B, M) or (B, M, 2), same-step
autoreset), on compiled circle physics or on one pymunk world each (`backend="pymunk"`, the
dynamics above bit for bit); `herding_v0.torchrl_env(num_envs, ...)` wraps it as a TorchRL
`EnvBase` (the `torchrl` extra).

### Version History
- v0: initial release (herd_marl 0.1.0).
"""

from __future__ import annotations

from typing import Any

from herd_marl.config import ActionParams, FlockParams, WorldParams, split_params
from herd_marl.env import HerdMarlEnv
from herd_marl.envs._factory import aec_factories
from herd_marl.flock import SheepBehaviour
from herd_marl.registry import Clip, EnvEntry, Infos, first_info_with
from herd_marl.tasks.herding import OBSERVATION, STATE, DriveFromBehind, HerdingParams, HerdingTask
from herd_marl.tasks.layout import fill_tables
from herd_marl.vector_env import HerdingVectorEnv

__all__ = [
    "ENTRY",
    "env",
    "herding_outcome",
    "make_task",
    "parallel_env",
    "raw_env",
    "torchrl_env",
    "vector_env",
]

NAME = "herding_v0"

__doc__ = fill_tables(__doc__, {"observation": OBSERVATION, "state": STATE})


def parallel_env(
    num_herders: int = 1,
    num_sheep: int = 5,
    action_type: str = "abstract",
    max_cycles: int | None = 400,
    start: str = "constrained",
    render_mode: str | None = None,
    behaviour: SheepBehaviour | None = None,
    **params: Any,
) -> HerdMarlEnv:
    """The herding task as a PettingZoo ``ParallelEnv`` (specification: module docstring)."""
    task = make_task(num_herders, num_sheep, start, behaviour, **params)
    return HerdMarlEnv(task, action_type, max_cycles, render_mode, name=NAME)


def make_task(
    num_herders: int = 1,
    num_sheep: int = 5,
    start: str = "constrained",
    behaviour: SheepBehaviour | None = None,
    **params: Any,
) -> HerdingTask:
    """The herding task with ``params`` routed to the parameter dataclasses (checked there)."""
    routed = split_params(params, WorldParams, FlockParams, ActionParams, HerdingParams)
    return HerdingTask(
        num_herders=num_herders,
        num_sheep=num_sheep,
        start=start,
        world_params=WorldParams(**routed[WorldParams]),
        flock_params=FlockParams(**routed[FlockParams]),
        action_params=ActionParams(**routed[ActionParams]),
        params=HerdingParams(**routed[HerdingParams]),
        behaviour=behaviour,
    )


def vector_env(
    num_envs: int,
    num_herders: int = 1,
    num_sheep: int = 5,
    action_type: str = "abstract",
    backend: str = "numba",
    seed: int | None = None,
    max_cycles: int = 400,
    start: str = "constrained",
    **params: Any,
) -> HerdingVectorEnv:
    """``num_envs`` herding envs stepped together (:class:`herd_marl.vector_env.HerdingVectorEnv`):
    arrays in, arrays out, sub-envs reset in the same step they end. ``backend="numba"`` runs
    the compiled circle physics on all cores, ``"pymunk"`` one pymunk world per sub-env (the
    exact dynamics of :func:`parallel_env`)."""
    task = make_task(num_herders, num_sheep, start, None, **params)
    return HerdingVectorEnv(task, num_envs, action_type, backend, seed, max_cycles)


raw_env, env = aec_factories(parallel_env, __doc__)


def herding_outcome(infos: Infos) -> str:
    """``success`` once the flock's centre is in the goal, else its distance to the goal."""
    info = first_info_with(infos, "success")
    if info is None:
        return ""
    return "success" if info["success"] else f"flock {info['d2']:.1f} m from goal"


ENTRY = EnvEntry(
    task=HerdingTask,
    params=HerdingParams,
    team_argument="num_herders",
    heuristic=DriveFromBehind,
    variants=(
        {"num_herders": 3, "num_sheep": 10},
        {"num_sheep": 30},
        {"num_herders": 3, "num_sheep": 100},
    ),
    memory={"": {"num_herders": 1, "num_sheep": 10}},
    order=0,
    clip=Clip({"num_herders": 2, "num_sheep": 10}, 0, 200, herding_outcome),
)
"""The paper's task, first wherever envs are listed; the variants are the throughput
benchmark's flock sizes and several herders. No ``TaskBenchmark``: herding has benchmarks of its
own (``benchmarks.single_herder``, ``benchmarks.multi_herder``)."""


def torchrl_env(
    num_envs: int, device: str = "cpu", state: bool = False, **vector_env_kwargs: Any
) -> Any:
    """The vector env as a TorchRL ``EnvBase``: batch size [num_envs], agent group "herder".

    ``state=True`` also gives every sub-env's global state under the root key ``"state"`` (the
    input of a centralised critic).

    ``vector_env_kwargs`` go to :func:`vector_env` (``num_herders``, ``num_sheep``,
    ``action_type``, ``backend``, ``seed``, ...); the layout of the tensordicts is documented in
    :mod:`herd_marl.wrappers.torchrl_vector`. Needs the ``torchrl`` extra (imported here, so
    the core install stays torch-free).
    """
    try:
        from herd_marl.wrappers.torchrl_vector import HerdingTorchRLEnv
    except ModuleNotFoundError as error:
        from herd_marl.extras import missing_extra

        raise ModuleNotFoundError(
            missing_extra(error, "torchrl", "herding_v0.torchrl_env"), name=error.name
        ) from error
    return HerdingTorchRLEnv(vector_env(num_envs, **vector_env_kwargs), device=device, state=state)
