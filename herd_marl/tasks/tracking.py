"""The tracking task: M trackers keep a fleeing, wandering target within a tracking radius.

See :mod:`herd_marl.envs.tracking_v0` for the user-facing specification (observation indices,
actions, rewards, starts, episode end); this module implements it on the shared world.

The target is scripted. Each control step its desired velocity is

    v = - sum_j flee_gain / |d_j|^2 * unit(d_j)     (eq. 3, d_j from the target to tracker j)
        - K4 / |d_B|^2 * unit(p)                     (eq. 4, the flock's wall term)
        + wander_speed * (cos phi, sin phi)          (random wander)

capped at ``target_max_speed``. The wander heading phi turns at a rate omega that is an
Ornstein-Uhlenbeck process (mean 0, time constant ``wander_tau``, stationary standard deviation
``wander_turn_std``), sampled exactly over each step from the env's Generator, so the wander is
smooth (no jitter from step to step) and reproducible from the seed.

Within ``slide_distance`` of the wall, an outward part of v is turned along the wall: the
tangential speed becomes ``t + outward * tanh(t / SLIDE_SOFTNESS)`` (t the tangential part), so a
cornered target runs along the wall the way it already leans instead of pressing into it. Without
this a single tracker could pin the target against the wall for the rest of the episode (the
repulsion of a tracker straight inside it points into the wall, which absorbs it), and tracking
would not need a team.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from herd_marl._jit import njit
from herd_marl._pymath import hypot
from herd_marl.actions import ActionType
from herd_marl.config import (
    MAX_GAIN,
    MAX_SPEED,
    SPEED_WHY,
    ActionParams,
    FlockParams,
    WorldParams,
    at_most,
    check_reward,
    check_types,
    non_negative,
    positive,
    require,
)
from herd_marl.features import wrap_angle
from herd_marl.flock import EPS, PotentialField, SheepBehaviour
from herd_marl.starts import (
    PlacementLog,
    check_room,
    place_bodies,
    retry_start,
    sample_in_disc,
    sample_settled_flock,
)
from herd_marl.tasks._checks import check_count, check_point, option_positions
from herd_marl.tasks._geometry import cap, heading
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
    "OBSERVATION",
    "STATE",
    "PursueAndSpread",
    "TrackingConstants",
    "TrackingParams",
    "TrackingTask",
    "nearest_distance",
    "target_velocity",
    "tracking_observation",
    "tracking_reward",
    "wander_step",
]

OBSERVATION = Layout(
    (
        *own_state_blocks("v_h"),
        Block("target_offset", "target minus own position, $p_t - p$ (m)", "-D", "D", width=2),
        Block("target_velocity", "target velocity x, y (m/s)", "-2 * v_t", "2 * v_t", width=2),
        Block(
            "target_distance",
            r"distance from this tracker to the target, $\lVert p_t - p \rVert$ (m)",
            "0",
            "D",
        ),
        Block(
            "target_wall",
            r"the target's distance to the wall, $R - \lVert p_t \rVert$ (m)",
            "0",
            "R",
        ),
        Block(
            "tracked",
            "1 if the target is tracked (any tracker within the radius), else 0",
            "0",
            "1",
        ),
        Block(
            "other_trackers",
            "other trackers minus own position, in agent order, self skipped (m)",
            "-D",
            "D",
            width=2,
            repeat="M - 1",
        ),
        Block(
            "nearest_sheep",
            "the K nearest distractor sheep minus own position, nearest first (m)",
            "-D",
            "D",
            width=2,
            repeat="K",
        ),
    )
)
"""A tracker's observation. Symbols: R the arena radius, D its diameter, v_h the trackers' and
v_t the target's top speed (velocities are bounded by twice them), M trackers, K observed
distractor sheep."""

STATE = Layout(
    (
        Block("tracker_positions", "tracker positions x, y, in agent order (m)", "-R", "R", 2, "M"),
        Block("tracker_velocities", "tracker velocities x, y (m/s)", "-2 * v_h", "2 * v_h", 2, "M"),
        Block("target_position", "target position x, y (m)", "-R", "R", 2),
        Block("target_velocity", "target velocity x, y (m/s)", "-2 * v_t", "2 * v_t", 2),
        Block("heading", r"the wander heading $(\cos \phi, \sin \phi)$", "-1", "1", 2),
        Block("sheep_positions", "distractor sheep positions x, y (m)", "-R", "R", 2, "N"),
        Block(
            "sheep_velocities",
            "distractor sheep velocities x, y (m/s)",
            "-2 * v_f",
            "2 * v_f",
            2,
            "N",
        ),
    ),
    notation={"v_f": r"\max(v_m, v_h)"},
)
"""The global state. Symbols as :data:`OBSERVATION`'s, N distractor sheep and v_f the larger of
the sheep's top speed v_m and the trackers'."""

FloatArray = NDArray[np.float64]

SLIDE_SOFTNESS = 0.25
"""Tangential speed (m/s) over which a cornered target commits to one way along the wall."""
_SHEEP_TARGET_GAP = 0.5
"""Minimal start distance between the target and any distractor sheep (m)."""


@dataclass(frozen=True)
class TrackingParams:
    """The tracking task: the scripted target, the reward and the start distribution.

    The target flees the trackers with the repulsion of eq. 3 (gain ``flee_gain``), is pushed
    off the wall by eq. 4 (the flock's K4), and wanders along a heading that turns at an
    Ornstein-Uhlenbeck angular rate; the sum is capped at ``target_max_speed``.

    Attributes:
        tracking_radius: the target is tracked while a tracker's centre is within this
            distance of the target's centre (m).
        target_max_speed: speed cap of the target (m/s).
        flee_gain: K3 of the target's eq. 3 repulsion from every tracker (m^3/s).
        wander_speed: speed of the random wander term (m/s).
        wander_tau: time constant of the Ornstein-Uhlenbeck turn rate (s).
        wander_turn_std: stationary standard deviation of the turn rate (rad/s).
        slide_distance: within this gap between the target's surface and the wall, the
            outward part of its desired velocity is turned along the wall at the same speed (m).
        tracked_reward: shared reward of a step on which the target is tracked.
        distance_penalty: shaping, subtracted per metre that the nearest tracker is beyond
            the tracking radius, every step.
        start_target_radius: the start target position is uniform in a disc of this radius (m).
        start_tracker_radius: start tracker positions are uniform in a disc of this radius (m).
        start_min_distance: minimal start distance from every tracker to the target (m).
        observed_sheep: how many nearest distractor sheep each tracker observes (capped at
            num_sheep).
    """

    tracking_radius: float = 1.0
    target_max_speed: float = 2.5
    flee_gain: float = 3.5
    wander_speed: float = 0.5
    wander_tau: float = 1.0
    wander_turn_std: float = 1.5
    slide_distance: float = 0.25
    tracked_reward: float = 1.0
    distance_penalty: float = 0.01
    start_target_radius: float = 2.5
    start_tracker_radius: float = 3.4
    start_min_distance: float = 1.5
    observed_sheep: int = 5

    def __post_init__(self) -> None:
        check_types(self)
        for name in (
            "tracking_radius",
            "target_max_speed",
            "wander_tau",
            "start_target_radius",
            "start_tracker_radius",
        ):
            positive(name, getattr(self, name))
        for name in (
            "flee_gain",
            "wander_speed",
            "wander_turn_std",
            "slide_distance",
            "start_min_distance",
        ):
            non_negative(name, getattr(self, name))
        for name in ("target_max_speed", "wander_speed"):
            at_most(name, getattr(self, name), MAX_SPEED, SPEED_WHY)
        at_most("flee_gain", self.flee_gain, MAX_GAIN, "the target's flight would overflow")
        for name in ("tracked_reward", "distance_penalty"):
            check_reward(name, getattr(self, name))
        require(
            isinstance(self.observed_sheep, int) and self.observed_sheep >= 1,
            "observed_sheep",
            self.observed_sheep,
            "an integer >= 1",
        )


class TrackingTask(Task):
    """M trackers (learnable herder bodies), one scripted target and N distractor sheep.

    Args:
        num_trackers: M >= 1.
        num_sheep: N >= 0 distractor sheep (the flock of eq. 1-4, fleeing the trackers).
        world_params, flock_params, action_params, params: the parameters.
        behaviour: how distractor sheep move; the paper's potential field if None.
    """

    name = "tracking"
    option_keys = frozenset({"herder_positions", "sheep_positions", "target_position"})

    def __init__(
        self,
        num_trackers: int,
        num_sheep: int,
        world_params: WorldParams,
        flock_params: FlockParams,
        action_params: ActionParams,
        params: TrackingParams,
        behaviour: SheepBehaviour | None = None,
    ) -> None:
        super().__init__(world_params, flock_params, action_params)
        check_count("num_trackers", num_trackers)
        check_count("num_sheep", num_sheep, minimum=0)
        self.num_trackers = int(num_trackers)
        self.num_sheep = int(num_sheep)
        self.params = params
        check_room(
            self.num_trackers,
            world_params.herder_radius,
            self._tracker_limit(),
            "num_trackers",
            "the trackers' start disc (start_tracker_radius, inside the wall)",
        )
        self.behaviour: SheepBehaviour = behaviour or PotentialField(
            flock_params, world_params.arena_radius
        )
        self.observed_sheep = min(params.observed_sheep, self.num_sheep)
        self._role = Role("tracker", "herder", self.num_trackers, world_params.herder_max_speed)
        self.agent_index = {agent: i for i, agent in enumerate(self._role.agents)}
        speed = world_params.herder_max_speed
        r = world_params.arena_radius
        symbols = {"R": r, "D": 2.0 * r, "v_h": speed, "v_t": params.target_max_speed}
        symbols |= {"M": self.num_trackers, "K": self.observed_sheep, "N": self.num_sheep}
        self.observation_columns = OBSERVATION.resolve(symbols)
        """The tracker's observation layout with this task's bounds and sizes."""
        fastest = max(flock_params.sheep_max_speed, speed)
        self.state_columns = STATE.resolve(symbols | {"v_f": fastest})
        """The global state's layout with this task's bounds and sizes."""
        self._obs_space = self.observation_columns.box()
        self._state_space = self.state_columns.box()
        # OU decay of the turn rate over one control step, and the matching noise scale
        decay = math.exp(-world_params.dt / params.wander_tau)
        self.constants = TrackingConstants(
            params.wander_speed,
            params.flee_gain,
            flock_params.k4,
            world_params.arena_radius,
            world_params.sheep_radius,
            params.slide_distance,
            params.target_max_speed,
            world_params.dt,
            decay,
            params.wander_turn_std * math.sqrt(1.0 - decay * decay),
            params.tracking_radius,
            params.tracked_reward,
            params.distance_penalty,
        )
        """The scalars of the compiled rules (:class:`TrackingConstants`)."""

    # --------------------------------------------------------------- declarations
    def body_groups(self) -> list[BodyGroup]:
        wp = self.world_params
        return [
            BodyGroup("herder", wp.herder_radius, wp.herder_mass),
            BodyGroup("target", wp.sheep_radius, wp.sheep_mass),
            BodyGroup("sheep", wp.sheep_radius, wp.sheep_mass),
        ]

    def roles(self) -> list[Role]:
        return [self._role]

    @property
    def obs_size(self) -> int:
        """Length of a tracker's observation vector."""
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
        wp = self.world_params
        r = wp.arena_radius
        target = None
        if "target_position" in options:
            target = check_point("target_position", options["target_position"], r, wp.sheep_radius)
        sheep = option_positions(options, "sheep_positions", self.num_sheep, r, wp.sheep_radius)
        trackers = option_positions(
            options, "herder_positions", self.num_trackers, r, wp.herder_radius
        )

        log = PlacementLog("trackers", self.num_trackers)

        def attempt() -> dict[str, FloatArray] | None:
            point = target if target is not None else self._sample_target(rng)
            flock = sheep if sheep is not None else self._sample_sheep(rng, point)
            if flock is None:
                return None
            placed = trackers
            if placed is None:
                placed = self._sample_trackers(rng, point, flock, log)
            if placed is None:
                return None
            return {"herder": placed, "target": point[None, :].copy(), "sheep": flock}

        return retry_start(attempt, "tracking", "num_sheep", log=log)

    def _sample_target(self, rng: np.random.Generator) -> FloatArray:
        wp = self.world_params
        return sample_in_disc(
            rng, min(self.params.start_target_radius, wp.arena_radius - wp.sheep_radius)
        )

    def _sample_sheep(self, rng: np.random.Generator, target: FloatArray) -> FloatArray | None:
        """The distractor flock anywhere inside the wall; None if it starts too close to the
        target (the caller redraws the whole start)."""
        if self.num_sheep == 0:
            return np.zeros((0, 2))
        flock = sample_settled_flock(rng, self.num_sheep, self.flock_params, self.world_params)
        if np.min(np.hypot(*(flock - target).T)) < _SHEEP_TARGET_GAP:
            return None
        return flock

    def _tracker_limit(self) -> float:
        """Radius (m) of the disc the trackers' start positions are drawn in."""
        wp = self.world_params
        return min(self.params.start_tracker_radius, wp.arena_radius - wp.herder_radius)

    def _sample_trackers(
        self, rng: np.random.Generator, target: FloatArray, flock: FloatArray, log: PlacementLog
    ) -> FloatArray | None:
        """Trackers at least ``start_min_distance`` from the target, not touching a sheep or
        each other; None if one finds no room."""
        wp = self.world_params

        def free(h: FloatArray, placed: list[FloatArray]) -> str | None:
            if math.hypot(*(h - target)) < self.params.start_min_distance:
                return "start_min_distance (to the target)"
            if len(flock) and np.min(np.hypot(*(flock - h).T)) < (
                wp.sheep_radius + wp.herder_radius
            ):
                return "touching a sheep"
            if any(math.hypot(*(h - q)) < 2 * wp.herder_radius for q in placed):
                return "touching another tracker (num_trackers, herder_radius)"
            return None

        return place_bodies(rng, self.num_trackers, self._tracker_limit(), free, log=log)

    def agent_body(self, agent: str) -> tuple[str, int]:
        return "herder", self.agent_index[agent]

    def initial_wander(self, rng: np.random.Generator) -> tuple[float, float]:
        """A new episode's wander heading (uniform) and turn rate (stationary normal), drawn in
        this order from ``rng`` after the start positions."""
        phi = 2.0 * math.pi * rng.random()
        return phi, self.params.wander_turn_std * float(rng.standard_normal())

    # --------------------------------------------------------------- stepping
    def reference_points(
        self, positions: Mapping[str, FloatArray], agents: Sequence[str]
    ) -> FloatArray:
        return np.repeat(positions["target"], len(agents), axis=0)

    def batched_state(
        self, pos: FloatArray, vel: FloatArray, phi: FloatArray
    ) -> NDArray[np.float32]:
        """(B, S) states of B sub-envs from their bodies' positions and velocities (B, n, 2),
        trackers, target and sheep in this order, and wander headings ``phi`` (B,)."""
        m = self.num_trackers
        b = pos.shape[0]
        angles = phi.tolist()  # math's cos and sin: the C library's, whatever numpy's SIMD does
        heading = np.array([[math.cos(a), math.sin(a)] for a in angles]).reshape(b, 2)
        state = np.concatenate(
            [
                pos[:, :m].reshape(b, -1),
                vel[:, :m].reshape(b, -1),
                pos[:, m],
                vel[:, m],
                heading,
                pos[:, m + 1 :].reshape(b, -1),
                vel[:, m + 1 :].reshape(b, -1),
            ],
            axis=1,
        )
        columns = self.state_columns
        return np.clip(state, columns.low, columns.high).astype(np.float32)

    def batch_rules(
        self,
        num_envs: int,
        action_types: Mapping[str, ActionType],
        max_cycles: int,
        physics: str = "numba",
    ) -> BatchRules:
        """The task's rules over B sub-envs on ``physics``
        (:class:`~herd_marl.tasks.tracking_batch.TrackingBatch`): they run this task's
        PettingZoo env (B = 1 on pymunk) and both backends of its vector env. Distractor
        sheep of another behaviour than the compiled potential field are moved by it per
        sub-env (slower)."""
        from herd_marl.tasks.tracking_batch import TrackingBatch  # it imports this module

        return TrackingBatch(self, num_envs, action_types, max_cycles, physics)

    def draw(self, ax: Any, env: Any) -> None:
        import matplotlib.patches as mpatches

        colour = "tab:green" if env.episode.tracked[0] else "tab:orange"
        ax.add_patch(
            mpatches.Circle(
                tuple(env.world.positions("target")[0]),
                self.params.tracking_radius,
                fill=False,
                linestyle="--",
                color=colour,
            )
        )


@njit
def tracking_observation(
    trackers: FloatArray,
    tracker_velocities: FloatArray,
    target: FloatArray,
    target_velocity: FloatArray,
    sheep: FloatArray,
    k: int,
    arena_radius: float,
    tracked: float,
    low: FloatArray,
    high: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; checked against numpy in the tests
    """Fill ``out`` (M, obs_size) with the documented observation, clipped to its bounds.

    One compiled pass instead of ~20 numpy calls. The K nearest sheep are chosen by repeated
    minimum (ties: lower index first), O(k N).
    """
    m = trackers.shape[0]
    n = sheep.shape[0]
    tx = target[0, 0]
    ty = target[0, 1]
    wall_gap = arena_radius - np.sqrt(tx * tx + ty * ty)
    dist = np.empty(n)
    for i in range(m):
        row = out[i]
        hx, hy = fill_own_state(row, trackers, tracker_velocities, i)
        row[4] = tx - hx
        row[5] = ty - hy
        row[6] = target_velocity[0, 0]
        row[7] = target_velocity[0, 1]
        row[8] = np.sqrt((tx - hx) ** 2 + (ty - hy) ** 2)
        row[9] = wall_gap
        row[10] = tracked
        c = fill_others_minus_own(row, 11, trackers, i, hx, hy)
        fill_nearest_minus_own(row, c, sheep, k, hx, hy, dist)
        clip_row(row, low, high)


# --------------------------------------------------------------------------- compiled rules
# The target's motion, the tracking test and the reward, once, for one sub-env. The batched
# kernels (:mod:`herd_marl.tasks.tracking_batch`) call them for every sub-env, on either
# physics, so the PettingZoo env and both vector backends run the same bits.


class TrackingConstants(NamedTuple):
    """The scalars of the compiled tracking rules, by name (built by the task from its
    parameters: :attr:`TrackingTask.constants`)."""

    wander_speed: float
    flee_gain: float
    k4: float
    """The flock's wall gain (eq. 4), which pushes the target off the wall too."""
    arena_radius: float
    sheep_radius: float
    """The target's body radius (a sheep's)."""
    slide_distance: float
    target_max_speed: float
    dt: float
    """The control step (s)."""
    ou_decay: float
    """exp(-dt / wander_tau): the turn rate's decay over one control step."""
    ou_noise: float
    """The turn rate's noise scale per step, wander_turn_std * sqrt(1 - ou_decay^2)."""
    tracking_radius: float
    tracked_reward: float
    distance_penalty: float
    flee_power: float = 2.0
    """The exponent of the flight's distance (eq. 3: inverse square). A run-time value, not a
    literal, so that compiled code takes the C library's ``pow`` as CPython's ``**`` does
    (with a literal 2 the compiler squares by one multiplication, which differs in the last
    bit about once in a thousand)."""


@njit(inline="always")
def wander_step(
    phi: float, omega: float, noise: float, c: TrackingConstants
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The wander heading and turn rate one step on, from one standard normal ``noise``: the
    exact Ornstein-Uhlenbeck update of the turn rate, then the heading turned by it."""
    omega = omega * c.ou_decay + c.ou_noise * noise
    phi = (phi + omega * c.dt) % (2.0 * math.pi)
    return phi, omega


@njit(inline="always")
def target_velocity(
    x: float, y: float, trackers: FloatArray, phi: float, c: TrackingConstants
) -> tuple[float, float]:  # pragma: no cover - compiled; golden digests pin it
    """The target's desired velocity (m/s) at (x, y), fleeing ``trackers`` (M, 2), along the
    wander heading ``phi`` (module docstring: eq. 3, eq. 4, the wander, the slide along the
    wall, the speed cap). Distances are CPython's ``hypot`` (:func:`herd_marl._pymath.hypot`)."""
    vx = c.wander_speed * math.cos(phi)
    vy = c.wander_speed * math.sin(phi)
    # eq. 3: d from the target to each tracker; subtracting it pushes the target away
    for j in range(trackers.shape[0]):
        dx = trackers[j, 0] - x
        dy = trackers[j, 1] - y
        dist = hypot(dx, dy)
        if dist > 0.0:
            gain = c.flee_gain / max(dist, EPS) ** c.flee_power / dist
            vx -= gain * dx
            vy -= gain * dy
    # eq. 4: the nearest wall point lies along the outward radial
    radius = hypot(x, y)
    if radius > 0.0:
        gap = max(c.arena_radius - radius, EPS)
        gain = c.k4 / (gap * gap) / radius
        vx -= gain * x
        vy -= gain * y
        outward = (vx * x + vy * y) / radius
        gap = c.arena_radius - c.sheep_radius - radius
        if outward > 0.0 and gap < c.slide_distance:
            # a cornered target turns the push into the wall into running along it, the way
            # its tangential part already points (smoothly: tanh, not a sign flip)
            along = (x * vy - y * vx) / radius
            along += outward * math.tanh(along / SLIDE_SOFTNESS)
            vx, vy = -y / radius * along, x / radius * along
    speed = hypot(vx, vy)
    if speed > c.target_max_speed:
        scale = c.target_max_speed / speed
        vx *= scale
        vy *= scale
    return vx, vy


@njit(inline="always")
def nearest_distance(x: float, y: float, trackers: FloatArray) -> float:  # pragma: no cover
    """The distance (m) from (x, y) to the nearest of ``trackers`` (M, 2), M >= 1."""
    nearest = math.inf
    for j in range(trackers.shape[0]):
        nearest = min(nearest, hypot(trackers[j, 0] - x, trackers[j, 1] - y))
    return nearest


@njit(inline="always")
def tracking_reward(
    tracked: bool, nearest: float, c: TrackingConstants
) -> float:  # pragma: no cover - compiled
    """The shared reward of a step: ``tracked_reward`` while tracked, less the shaping
    ``distance_penalty`` per metre the nearest tracker is beyond the tracking radius."""
    return c.tracked_reward * (1.0 if tracked else 0.0) - c.distance_penalty * max(
        0.0, nearest - c.tracking_radius
    )


# --------------------------------------------------------------------------- heuristic
# The scripted baseline of tracking_v0 (policies.heuristic re-exports it).
# A pure ``actions_for`` over positions plus ``__call__(env)`` for the continuous action type.


_LEAD_STEP = 0.1
"""Spacing of the look-ahead times a tracker tries when intercepting (s)."""


@dataclass(frozen=True)
class PursueAndSpread:
    """Tracking for M >= 1 trackers (continuous actions): pursue the target's predicted
    position and spread around it.

    The target's position ``horizon`` seconds ahead (linear in its current velocity) is the
    centre of a ring of slots at ``standoff`` metres. Slot bearings are centred on the
    direction from the target toward the arena centre (one tracker alone sits on the inside,
    driving the target to the wall) and spaced 2 pi / M apart; near the wall they close into the
    arc of bearings whose slots stay ``margin`` metres inside it, so the trackers box the target
    against the wall from both sides instead of leaving it a free way along it. Trackers keep
    their angular order around the target (the one furthest clockwise of the inward bearing
    takes the most clockwise slot), so they spread without crossing. Each tracker moves with the
    target's velocity plus ``gain`` times its error to its slot.

    A target running along the wall faster than a tracker cannot be caught from behind. So
    while the target is within ``wall_band`` of the wall and moves along it faster than
    ``intercept_speed``, a tracker more than ``far`` metres from its slot intercepts instead:
    it predicts the target around its circle at its current angular speed and heads at top
    speed for the earliest point (every 0.1 s up to ``max_lead`` s ahead) where its slot will be
    when it can get there, cutting across the arena to meet the target.

    Attributes:
        horizon: prediction time of the target's position (s).
        standoff: radius of the ring of slots about the predicted target (m); below the default
            tracking radius of 1 m.
        margin: slots are kept at least this far inside the wall (m).
        gain: proportional gain from slot error (m) to speed (m/s per m).
        far: distance from its slot beyond which a tracker intercepts (m).
        wall_band: the target is "along the wall" within this distance of it (m).
        intercept_speed: tangential target speed above which trackers intercept (m/s).
        max_lead: furthest look-ahead of an interception (s).
    """

    horizon: float = 0.3
    standoff: float = 0.7
    margin: float = 0.3
    gain: float = 3.0
    far: float = 1.5
    wall_band: float = 0.5
    intercept_speed: float = 1.0
    max_lead: float = 4.0

    def actions_for(
        self,
        trackers: FloatArray,
        target: FloatArray,
        target_velocity: FloatArray,
        max_speed: float = 1.5,
        arena_radius: float = 3.5,
    ) -> FloatArray:
        """Continuous actions (M, 2) in [-1, 1].

        Args:
            trackers: tracker positions (M, 2), metres.
            target: the target's position (2,), metres.
            target_velocity: the target's velocity (2,), m/s.
            max_speed: the trackers' top speed, which an action of norm 1 means (m/s).
            arena_radius: radius of the circular wall about the origin (m).
        """
        trackers = np.asarray(trackers, dtype=np.float64).reshape(-1, 2)
        target = np.asarray(target, dtype=np.float64).reshape(2)
        velocity = np.asarray(target_velocity, dtype=np.float64).reshape(2)
        predicted = self._inside(target + self.horizon * velocity, arena_radius)
        radius = float(np.hypot(*predicted))
        inward = math.atan2(-predicted[1], -predicted[0]) if radius > 0.0 else 0.0
        offsets = self._slot_offsets(trackers, predicted, inward, arena_radius)
        slots = self._inside(predicted + self.standoff * heading(inward + offsets), arena_radius)
        desired = cap(velocity + self.gain * (slots - trackers), max_speed)
        along = float(target[0] * velocity[1] - target[1] * velocity[0])
        target_radius = float(np.hypot(*target))
        if (
            target_radius > arena_radius - self.wall_band
            and abs(along) / target_radius > self.intercept_speed
        ):
            omega = along / target_radius**2  # the target's angular speed about the centre (rad/s)
            leads = np.arange(1, round(self.max_lead / _LEAD_STEP) + 1) * _LEAD_STEP
            angle = math.atan2(target[1], target[0]) + omega * leads
            ahead = target_radius * heading(angle)
            for i in np.flatnonzero(np.hypot(*(slots - trackers).T) > self.far).tolist():
                # the slot keeps its bearing from the inward direction (angle + pi)
                meet = self._inside(
                    ahead + self.standoff * heading(angle + math.pi + offsets[i]), arena_radius
                )
                reachable = np.flatnonzero(np.hypot(*(meet - trackers[i]).T) <= max_speed * leads)
                if reachable.size:
                    way = meet[reachable[0]] - trackers[i]
                    desired[i] = way / max(float(np.hypot(*way)), 1e-12) * max_speed
        return np.clip(desired / max_speed, -1.0, 1.0)

    def _slot_offsets(
        self, trackers: FloatArray, predicted: FloatArray, inward: float, arena_radius: float
    ) -> FloatArray:
        """Each tracker's slot bearing relative to ``inward`` (rad), in their angular order."""
        m = trackers.shape[0]
        # a slot at bearing psi from "inward" lies at about radius - standoff cos(psi) from the
        # centre; keeping that inside the wall's margin bounds |psi|
        inner = arena_radius - self.margin
        cos_limit = (float(np.hypot(*predicted)) - inner) / self.standoff
        half_arc = math.acos(min(1.0, max(-1.0, cos_limit)))
        spacing = 0.0 if m == 1 else min(2.0 * math.pi / m, 2.0 * half_arc / (m - 1))
        relative = trackers - predicted
        bearings = wrap_angle(np.arctan2(relative[:, 1], relative[:, 0]) - inward)
        offsets = np.empty(m)
        offsets[np.argsort(bearings, kind="stable")] = (np.arange(m) - (m - 1) / 2.0) * spacing
        return offsets

    def _inside(self, points: FloatArray, arena_radius: float) -> FloatArray:
        """``points`` (..., 2) pulled in to at most ``margin`` inside the wall."""
        inner = arena_radius - self.margin
        radius = np.hypot(points[..., 0], points[..., 1])
        return points * np.minimum(1.0, inner / np.maximum(radius, 1e-12))[..., None]

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """The action dict for the live trackers of a tracking env (continuous action type)."""
        base = env.unwrapped
        world = base.world
        actions = self.actions_for(
            world.herder_positions,
            world.positions("target")[0],
            world.velocities("target")[0],
            base.task.world_params.herder_max_speed,
            world.arena_radius,
        )
        return {
            agent: actions[base.task.agent_body(agent)[1]].astype(np.float32)
            for agent in base.agents
        }
