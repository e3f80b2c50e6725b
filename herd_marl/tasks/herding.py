"""The herding task of Mao & Ray: M herders drive a flock of N scripted sheep to a goal.

See :mod:`herd_marl.envs.herding_v0` for the user-facing specification (observation indices,
actions, rewards, starts, episode end); this module implements it on the shared world.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces
from numba import prange
from numpy.typing import NDArray

from herd_marl._jit import njit, njit_batched
from herd_marl.actions import CONTINUOUS, ActionType, decode_continuous, decode_discrete
from herd_marl.config import (
    ActionParams,
    FlockParams,
    WorldParams,
    check_reward,
    check_types,
    non_negative,
    positive,
    require,
)
from herd_marl.features import com_rows, com_xy, signed_angle
from herd_marl.flock import FieldConstants, PotentialField, SheepBehaviour, field_with
from herd_marl.starts import (
    PlacementLog,
    check_room,
    flock_then_herders,
    place_bodies,
    sample_settled_flock,
)
from herd_marl.tasks._checks import check_count, herder_and_sheep_options
from herd_marl.tasks._geometry import rotate, unit
from herd_marl.tasks._kernels import (
    clip_row,
    fill_nearest_minus_own,
    fill_others_minus_own,
    fill_own_state,
    own_state_blocks,
)
from herd_marl.tasks.base import Role, Task
from herd_marl.tasks.batch import BatchRules
from herd_marl.tasks.layout import Block, Layout
from herd_marl.world import BodyGroup

__all__ = [
    "FEATURES",
    "OBSERVATION",
    "START_DISTRIBUTIONS",
    "STATE",
    "DriveFromBehind",
    "HerdingParams",
    "HerdingScore",
    "HerdingTask",
    "team_reward",
]

FloatArray = NDArray[np.float64]
START_DISTRIBUTIONS = ("constrained", "unconstrained")
"""``"constrained"``: the flock lies between herder and goal (training, as in the paper);
``"unconstrained"``: the same without the cone behind the flock (generalisation)."""

OBSERVATION = Layout(
    (
        *own_state_blocks("v_h"),
        Block("goal_offset", "goal minus own position, $P_G - p$ (m)", "-D", "D", width=2),
        Block("com_offset", r"flock COM minus own position, $\bar p - p$ (m)", "-D", "D", width=2),
        Block("spread", "flock spread, the mean sheep distance to the COM (m)", "0", "R"),
        Block("d1", r"$d_1 = \lVert P_G - p \rVert$, the herder-to-goal distance (m)", "0", "D"),
        Block("d2", r"$d_2 = \lVert P_G - \bar p \rVert$, the COM-to-goal distance (m)", "0", "D"),
        Block(
            "theta",
            r"$\theta$, the signed angle from $P_G - p$ to $P_G - \bar p$, in $[-\pi, \pi)$ (rad)",
            "-pi",
            "pi",
        ),
        Block(
            "other_herders",
            "other herders minus own position, in agent order, self skipped (m)",
            "-D",
            "D",
            width=2,
            repeat="M - 1",
        ),
        Block(
            "nearest_sheep",
            "the K nearest sheep minus own position, nearest first (m)",
            "-D",
            "D",
            width=2,
            repeat="K",
        ),
    )
)
"""A herder's observation. Symbols: R the arena radius, D its diameter, v_h the herders' top
speed (velocities are bounded by twice it: contacts can push a body faster than it drives
itself), M herders, K observed sheep."""

STATE = Layout(
    (
        Block("herder_positions", "herder positions x, y, in agent order (m)", "-R", "R", 2, "M"),
        Block("herder_velocities", "herder velocities x, y (m/s)", "-2 * v_h", "2 * v_h", 2, "M"),
        Block("sheep_positions", "sheep positions x, y (m)", "-R", "R", 2, "N"),
        Block("sheep_velocities", "sheep velocities x, y (m/s)", "-2 * v_f", "2 * v_f", 2, "N"),
        Block("goal", "the goal x, y (m)", "-R", "R", 2),
    ),
    notation={"v_f": r"\max(v_m, v_h)"},
)
"""The global state. Symbols as :data:`OBSERVATION`'s, N sheep and v_f the larger of the
sheep's top speed v_m and the herders' (a herder can push a sheep at its own speed)."""

FEATURES = slice(OBSERVATION.fixed_start("d1"), OBSERVATION.fixed_start("theta") + 1)
"""The paper's state (d1, d2, theta) in a herder's observation: the tabular learners' point."""
_D1, _D2, _THETA = (OBSERVATION.fixed_start(name) for name in ("d1", "d2", "theta"))
_GOAL, _COM, _SPREAD = (OBSERVATION.fixed_start(n) for n in ("goal_offset", "com_offset", "spread"))
_OTHERS = OBSERVATION.fixed_start("other_herders")


@dataclass(frozen=True)
class HerdingParams:
    """The herding task: goal, reward, start distribution, observation size.

    Attributes:
        goal_x, goal_y: the goal P_G (m).
        goal_radius: d_G; success when the flock COM is within it of the goal (m).
        step_penalty: reward subtracted every step.
        progress_weight: reward per metre the COM moved toward the goal, w (d2_prev - d2).
        success_bonus: reward on the step that reaches the goal.
        start_com_radius: the start COM is uniform in a disc of this radius (m).
        start_min_goal_distance: minimal start distance from the COM to the goal (m).
        start_herder_radius: the start herder position is uniform in a disc of this radius (m).
        start_min_herder_com_distance: minimal start distance from herder to COM (m).
        start_cone_half_angle: constrained starts put the herder within this angle of the
            goal-to-COM direction, behind the flock (rad).
        observed_sheep: how many nearest sheep each herder observes (capped at num_sheep).
    """

    goal_x: float = 0.0
    goal_y: float = -2.8
    goal_radius: float = 0.25
    step_penalty: float = 0.01
    progress_weight: float = 10.0
    success_bonus: float = 10.0
    start_com_radius: float = 2.5
    start_min_goal_distance: float = 1.0
    start_herder_radius: float = 3.4
    start_min_herder_com_distance: float = 1.0
    start_cone_half_angle: float = math.pi / 4
    observed_sheep: int = 5

    def __post_init__(self) -> None:
        check_types(self)
        positive("goal_radius", self.goal_radius)
        for name in ("goal_x", "goal_y"):
            value = getattr(self, name)
            require(math.isfinite(value), name, value, "a finite number")
        for name in ("step_penalty", "progress_weight", "success_bonus"):
            check_reward(name, getattr(self, name))
        for name in ("start_com_radius", "start_herder_radius"):
            positive(name, getattr(self, name))
        for name in ("start_min_goal_distance", "start_min_herder_com_distance"):
            non_negative(name, getattr(self, name))
        require(
            math.isfinite(self.start_cone_half_angle) and 0 < self.start_cone_half_angle <= math.pi,
            "start_cone_half_angle",
            self.start_cone_half_angle,
            "an angle in (0, pi] radians",
        )
        require(
            isinstance(self.observed_sheep, int) and self.observed_sheep >= 1,
            "observed_sheep",
            self.observed_sheep,
            "an integer >= 1",
        )

    @property
    def goal(self) -> tuple[float, float]:
        """The goal P_G as (x, y) in metres."""
        return (self.goal_x, self.goal_y)


class HerdingScore(NamedTuple):
    """The numbers of herding's reward and success, as the compiled kernels take them (a named
    bundle: :func:`team_reward` reads ``score.goal_radius``, not ``score[0]``)."""

    goal_radius: float
    step_penalty: float
    progress_weight: float
    success_bonus: float

    @classmethod
    def of(cls, params: HerdingParams) -> HerdingScore:
        return cls(
            params.goal_radius, params.step_penalty, params.progress_weight, params.success_bonus
        )


@njit(inline="always")
def team_reward(prev_d2: float, d2: float, score: HerdingScore) -> tuple[float, bool]:
    """The team reward of a step that moved the flock's COM from ``prev_d2`` to ``d2`` metres
    from the goal, and whether it reached the goal (d2 < goal radius):
    ``-step_penalty + progress_weight (d2_prev - d2) + success_bonus [success]``, in float64.

    The one statement of herding's reward: every kernel that scores a herding step (the
    batched rules of the PettingZoo env and the pymunk backend, the numba backend's fused
    step) inlines it.
    """
    hit = d2 < score.goal_radius
    reward = -score.step_penalty + score.progress_weight * (prev_d2 - d2)
    if hit:
        reward += score.success_bonus
    return reward, hit


class HerdingTask(Task):
    """M herders (learnable) and N sheep (scripted by ``behaviour``, eq. 1-4 by default).

    Args:
        num_herders: M >= 1.
        num_sheep: N >= 1.
        start: the start distribution, one of :data:`START_DISTRIBUTIONS`.
        world_params, flock_params, action_params, params: the parameters.
        behaviour: how sheep move; the paper's potential field if None.
    """

    name = "herding"
    option_keys = frozenset({"herder_positions", "sheep_positions", "start"})

    def __init__(
        self,
        num_herders: int,
        num_sheep: int,
        start: str,
        world_params: WorldParams,
        flock_params: FlockParams,
        action_params: ActionParams,
        params: HerdingParams,
        behaviour: SheepBehaviour | None = None,
    ) -> None:
        super().__init__(world_params, flock_params, action_params)
        check_count("num_herders", num_herders)
        check_count("num_sheep", num_sheep)
        _check_start(start)
        goal_distance = math.hypot(*params.goal)
        if goal_distance > world_params.arena_radius - params.goal_radius:
            raise ValueError(
                f"goal=({params.goal_x}, {params.goal_y}) is invalid: expected a goal whose "
                f"circle of radius goal_radius={params.goal_radius} lies inside the arena "
                f"(distance from the origin <= {world_params.arena_radius - params.goal_radius})"
            )
        self.num_herders = int(num_herders)
        self.num_sheep = int(num_sheep)
        self.start = start
        self.params = params
        self.behaviour: SheepBehaviour = behaviour or PotentialField(
            flock_params, world_params.arena_radius
        )
        self.goal = np.array(params.goal, dtype=np.float64)
        self.observed_sheep = min(params.observed_sheep, num_sheep)
        check_room(
            self.num_herders,
            world_params.herder_radius,
            self.herder_start_radius,
            "num_herders",
            "the herders' start disc (start_herder_radius, inside the wall)",
        )
        self._role = Role("herder", "herder", num_herders, world_params.herder_max_speed)
        speed = world_params.herder_max_speed
        r = world_params.arena_radius
        symbols = {"R": r, "D": 2.0 * r, "v_h": speed, "M": num_herders}
        self.observation_columns = OBSERVATION.resolve(symbols | {"K": self.observed_sheep})
        """The herder's observation layout with this task's bounds and sizes."""
        fastest = max(flock_params.sheep_max_speed, speed)
        self.state_columns = STATE.resolve(symbols | {"N": num_sheep, "v_f": fastest})
        """The global state's layout with this task's bounds and sizes."""
        self.score = HerdingScore.of(params)
        """The reward's and success's numbers (:func:`team_reward`)."""
        self._obs_space = self.observation_columns.box()
        high = self.state_columns.high
        self._state_space = spaces.Box(-high.astype(np.float32), high.astype(np.float32))
        self.agent_index = {agent: i for i, agent in enumerate(self._role.agents)}
        """Each herder's row in the arrays, by agent name."""

    # --------------------------------------------------------------- declarations
    def body_groups(self) -> list[BodyGroup]:
        wp = self.world_params
        return [
            BodyGroup("herder", wp.herder_radius, wp.herder_mass),
            BodyGroup("sheep", wp.sheep_radius, wp.sheep_mass),
        ]

    def roles(self) -> list[Role]:
        return [self._role]

    @property
    def obs_size(self) -> int:
        """Length of a herder's observation vector."""
        return self.observation_columns.size

    def observation_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Per-index (low, high) of the observation (:data:`OBSERVATION`)."""
        return self.observation_columns.low, self.observation_columns.high

    def observation_space(self, role: Role) -> spaces.Box:
        return self._obs_space

    def state_space(self) -> spaces.Box:
        return self._state_space

    # --------------------------------------------------------------- starts
    def start_positions(
        self, rng: np.random.Generator, options: Mapping[str, Any]
    ) -> dict[str, FloatArray]:
        start = options.get("start", self.start)
        _check_start(start, "options['start']")
        herders, sheep = herder_and_sheep_options(
            options, self.world_params, self.num_herders, self.num_sheep
        )
        log = PlacementLog("herders", self.num_herders)
        return flock_then_herders(
            rng,
            sheep,
            herders,
            self._sample_flock,
            lambda rng, flock: self._sample_herders(rng, flock, start, log),
            repr(start),
            "num_sheep",
            log,
        )

    def _sample_flock(self, rng: np.random.Generator) -> FloatArray:
        """A settled flock with its COM at least ``start_min_goal_distance`` from the goal."""
        p = self.params

        def far_from_goal(centre: FloatArray) -> bool:
            return bool(np.hypot(*(centre - self.goal)) >= p.start_min_goal_distance)

        return sample_settled_flock(
            rng,
            self.num_sheep,
            self.flock_params,
            self.world_params,
            p.start_com_radius,
            accept=far_from_goal,
            reason="away from the goal",
        )

    @property
    def herder_start_radius(self) -> float:
        """Radius (m) of the disc the herders' start positions are drawn in."""
        wp = self.world_params
        return min(self.params.start_herder_radius, wp.arena_radius - wp.herder_radius)

    def _sample_herders(
        self, rng: np.random.Generator, flock: FloatArray, start: str, log: PlacementLog
    ) -> FloatArray | None:
        """Herders away from the flock's COM (behind it, in the cone, if ``"constrained"``),
        not touching a sheep or each other; None if one finds no room."""
        p = self.params
        wp = self.world_params
        centre = flock.mean(axis=0)
        behind = centre - self.goal

        def free(h: FloatArray, placed: list[FloatArray]) -> str | None:
            away = h - centre
            if np.hypot(*away) < p.start_min_herder_com_distance:
                return "start_min_herder_com_distance (to the flock's COM)"
            if start == "constrained":
                angle = abs(float(signed_angle(behind, away)))
                if angle > p.start_cone_half_angle:
                    return "start_cone_half_angle (the cone behind the flock)"
            if np.min(np.hypot(*(flock - h).T)) < wp.sheep_radius + wp.herder_radius:
                return "touching a sheep"
            if any(np.hypot(*(h - q)) < 2 * wp.herder_radius for q in placed):
                return "touching another herder (num_herders, herder_radius)"
            return None

        return place_bodies(rng, self.num_herders, self.herder_start_radius, free, log=log)

    def agent_body(self, agent: str) -> tuple[str, int]:
        return "herder", self.agent_index[agent]

    # --------------------------------------------------------------- stepping
    def reference_points(
        self, positions: Mapping[str, FloatArray], agents: Sequence[str]
    ) -> FloatArray:
        return com_rows(positions["sheep"], len(agents))

    def batch_rules(
        self,
        num_envs: int,
        action_types: Mapping[str, ActionType],
        max_cycles: int,
        physics: str = "numba",
    ) -> BatchRules:
        """The task's rules over B sub-envs on ``physics``
        (:class:`~herd_marl.tasks.herding_batch.HerdingBatch`): they run this task's PettingZoo
        env (B = 1 on pymunk) and the pymunk backend of its vector env. Sheep of another
        behaviour than the compiled potential field are moved by it per sub-env (slower)."""
        from herd_marl.tasks.herding_batch import HerdingBatch  # it imports this module

        return HerdingBatch(self, num_envs, action_types, max_cycles, physics)

    def batched_state(
        self,
        herders: FloatArray,
        herder_velocities: FloatArray,
        sheep: FloatArray,
        sheep_velocities: FloatArray,
    ) -> NDArray[np.float32]:
        """The global states (B, S) of B envs from their (B, bodies, 2) arrays: herder
        positions and velocities, sheep positions and velocities, the goal, clipped to
        :meth:`state_space` (the layout of the env's ``state()``, which is this with B = 1)."""
        b = herders.shape[0]
        state = np.concatenate(
            [
                herders.reshape(b, -1),
                herder_velocities.reshape(b, -1),
                sheep.reshape(b, -1),
                sheep_velocities.reshape(b, -1),
                np.broadcast_to(self.goal, (b, 2)),
            ],
            axis=1,
        )
        high = self.state_columns.high
        return np.clip(state, -high, high).astype(np.float32)

    def draw(self, ax: Any, env: Any) -> None:
        import matplotlib.patches as mpatches

        ax.add_patch(
            mpatches.Circle(tuple(self.goal), self.params.goal_radius, color="tab:green", alpha=0.4)
        )
        ax.plot(*self.goal, marker="s", color="tab:green", markersize=6)
        centre = env.body_positions()["sheep"].mean(axis=0)
        ax.plot(*centre, marker="^", color="black", markersize=6)


@njit(inline="always")
def observe_one(
    herders: FloatArray,
    herder_velocities: FloatArray,
    sheep: FloatArray,
    goal_x: float,
    goal_y: float,
    k: int,
    low: FloatArray,
    high: FloatArray,
    out: FloatArray,
    out32: NDArray[np.float32],
    dist: FloatArray,
) -> float:  # pragma: no cover - compiled; checked against numpy in the tests
    """Fill ``out`` (M, obs_size) with one env's documented observation and ``out32`` with it
    as float32 (rounded as ``astype`` rounds); return d2.

    Nearest sheep are chosen by repeated minimum (ties: lower index first), O(k N), in the
    scratch row ``dist`` (N,).
    """
    m = herders.shape[0]
    n = sheep.shape[0]
    cx, cy = com_xy(sheep)
    spread = 0.0
    for j in range(n):
        spread += np.sqrt((sheep[j, 0] - cx) ** 2 + (sheep[j, 1] - cy) ** 2)
    spread /= n
    gcx = goal_x - cx
    gcy = goal_y - cy
    d2 = np.sqrt(gcx * gcx + gcy * gcy)
    for i in range(m):
        row = out[i]
        hx, hy = fill_own_state(row, herders, herder_velocities, i)
        ghx = goal_x - hx
        ghy = goal_y - hy
        theta = np.arctan2(ghx * gcy - ghy * gcx, ghx * gcx + ghy * gcy)
        if theta >= np.pi:
            theta -= 2.0 * np.pi
        row[_GOAL] = ghx
        row[_GOAL + 1] = ghy
        row[_COM] = cx - hx
        row[_COM + 1] = cy - hy
        row[_SPREAD] = spread
        row[_D1] = np.sqrt(ghx * ghx + ghy * ghy)
        row[_D2] = d2
        row[_THETA] = theta
        c = fill_others_minus_own(row, _OTHERS, herders, i, hx, hy)
        fill_nearest_minus_own(row, c, sheep, k, hx, hy, dist)
        clip_row(row, low, high)
        for c in range(row.shape[0]):
            out32[i, c] = row[c]
    return d2


@njit(inline="always")
def herder_velocities_one(
    herders: FloatArray,
    sheep: FloatArray,
    kind: int,
    indices: NDArray[np.int64],
    moves: FloatArray,
    table: FloatArray,
    coefficients: FloatArray,
    exact: bool,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to the numpy references by tests
    """Write one env's herder velocities into ``out[:M]``: ``moves`` (M, 2) if ``kind`` is
    continuous, else the actions ``indices`` (M,) decoded about the flock's COM
    (:func:`~herd_marl.features.com_xy`; ``exact``: as
    :func:`~herd_marl.actions.decode_discrete`)."""
    rx, ry = com_xy(sheep)
    for i in range(herders.shape[0]):
        if kind == CONTINUOUS:
            out[i, 0], out[i, 1] = decode_continuous(moves[i, 0], moves[i, 1], coefficients[0])
        else:
            out[i, 0], out[i, 1] = decode_discrete(
                kind, indices[i], herders[i, 0], herders[i, 1], rx, ry, table, coefficients, exact
            )


@njit(inline="always")
def velocities_one(
    herders: FloatArray,
    sheep: FloatArray,
    kind: int,
    indices: NDArray[np.int64],
    moves: FloatArray,
    table: FloatArray,
    coefficients: FloatArray,
    field: FieldConstants,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to the numpy references by tests
    """Write one env's desired velocities into ``out`` (M + N, 2): the herders'
    (:func:`herder_velocities_one`), then the sheep's (eq. 1-4 with ``field`` =
    :attr:`PotentialField.kernel_args`, a :class:`~herd_marl.flock.FieldConstants`)."""
    herder_velocities_one(herders, sheep, kind, indices, moves, table, coefficients, True, out)
    field_with(sheep, herders, field, out[herders.shape[0] :])


def _velocities(
    herders: FloatArray,
    sheep: FloatArray,
    kind: int,
    indices: NDArray[np.int64],
    moves: FloatArray,
    table: FloatArray,
    coefficients: FloatArray,
    field: FieldConstants,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:func:`velocities_one` for every env of a batch: positions (B, bodies, 2), ``indices``
    (B, M) or ``moves`` (B, M, 2) (the one the action type does not use may be (B, 0) or
    (B, 0, 2)), ``out`` (B, M + N, 2)."""
    for b in prange(herders.shape[0]):
        velocities_one(
            herders[b],
            sheep[b],
            kind,
            indices[b],
            moves[b],
            table,
            coefficients,
            field,
            out[b],
        )


herding_velocities, herding_velocities_parallel = njit_batched(_velocities)
"""Desired velocities of every body of a batch of envs (serial and parallel builds)."""


def _check_start(start: Any, name: str = "start") -> None:
    if start not in START_DISTRIBUTIONS:
        raise ValueError(
            f"{name}={start!r} is invalid: expected one of {list(START_DISTRIBUTIONS)}"
        )


# --------------------------------------------------------------------------- heuristic
# The scripted baseline that shows the task is solvable (policies.heuristic re-exports it).
# A pure ``actions_for`` over positions plus ``__call__(env)`` for the continuous action type.


@dataclass(frozen=True)
class DriveFromBehind:
    """Drive-from-behind herding for M >= 1 herders (continuous actions).

    Attributes:
        standoff: distance kept between the driving point and the flock's edge (m); the sheep
            feel the herder strongly (eq. 3 reaches v_m) within about 1.4 m.
        fan_angle: angular spacing of the herders' driving points about the COM (rad).
        around_margin: extra radius beyond the driving radius used when going around (m).
        wrong_side_angle: a herder whose bearing from the COM is more than this far from its
            driving bearing goes around the flock first (rad).
        gain: proportional gain from distance-to-driving-point (m) to speed (fraction of max).
    """

    standoff: float = 0.6
    fan_angle: float = math.pi / 6
    around_margin: float = 0.5
    wrong_side_angle: float = math.pi / 2
    gain: float = 2.0

    def actions_for(self, herders: FloatArray, sheep: FloatArray, goal: FloatArray) -> FloatArray:
        """Continuous actions (M, 2) in [-1, 1] for herders (M, 2), sheep (N, 2), goal (2,)."""
        herders = np.asarray(herders, dtype=np.float64)
        sheep = np.asarray(sheep, dtype=np.float64)
        centre = sheep.mean(axis=0)
        extent = float(np.max(np.hypot(*(sheep - centre).T)))
        drive_radius = extent + self.standoff
        behind = unit(centre - np.asarray(goal, dtype=np.float64))
        if not behind.any():
            behind = np.array([0.0, 1.0])
        m = herders.shape[0]
        out = np.zeros((m, 2))
        for i in range(m):
            offset = (i - (m - 1) / 2.0) * self.fan_angle
            direction = rotate(behind, offset)
            target = centre + drive_radius * direction
            radial = herders[i] - centre
            distance = float(np.hypot(*radial))
            bearing = unit(radial)
            off_angle = math.atan2(
                direction[0] * bearing[1] - direction[1] * bearing[0],
                direction[0] * bearing[0] + direction[1] * bearing[1],
            )
            if abs(off_angle) > self.wrong_side_angle:
                # go around: move toward the driving bearing the short way, at a safe radius
                side = -1.0 if off_angle > 0 else 1.0
                tangent = side * np.array([-bearing[1], bearing[0]])
                safe = drive_radius + self.around_margin
                heading = tangent + 2.0 * (safe - distance) / safe * bearing
                out[i] = unit(heading)
            else:
                error = target - herders[i]
                out[i] = error * self.gain
                speed = float(np.hypot(*out[i]))
                if speed > 1.0:
                    out[i] /= speed
        return np.clip(out, -1.0, 1.0)

    def task_actions(self, task: Any, herders: FloatArray, sheep: FloatArray) -> FloatArray:
        """Continuous actions (M, 2) for herders (M, 2) and sheep (N, 2) of a herding task's
        world (its goal): what :meth:`__call__` plays, usable on one sub-env of the vector env."""
        return self.actions_for(herders, sheep, task.goal)

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """The action dict for the live herders of a herding env (continuous action type)."""
        base = env.unwrapped
        bodies = base.body_positions()
        actions = self.task_actions(base.task, bodies["herder"], bodies["sheep"])
        return {
            agent: actions[base.task.agent_body(agent)[1]].astype(np.float32)
            for agent in base.agents
        }
