"""The hunting task: M hunters capture K prey by touching them; a captured prey leaves the world.

See :mod:`herd_marl.envs.hunting_v0` for the user-facing specification (observation indices,
actions, rewards, starts, episode end); this module implements it on the shared world.

A capture is a pymunk contact between a hunter and a prey body, reported by the world's
collision handler (:meth:`herd_marl.world.World.record_contacts`) during any substep of the
control step, never a distance check. Captured prey are removed from the world after the step,
so the world's ``"sheep"`` group (the prey) shrinks; the task keeps the mapping from each prey's
original index (its agent name ``prey_k`` and its slot in observations and state) to its
current body index.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from herd_marl._jit import njit
from herd_marl.actions import ActionType
from herd_marl.circle_physics import PARKED
from herd_marl.config import (
    ActionParams,
    FlockParams,
    WorldParams,
    check_reward,
    check_types,
    non_negative,
    positive,
)
from herd_marl.flock import PotentialField, SheepBehaviour
from herd_marl.starts import (
    PlacementLog,
    check_room,
    flock_then_herders,
    place_bodies,
    sample_settled_flock,
)
from herd_marl.tasks._checks import check_count, herder_and_sheep_options
from herd_marl.tasks._geometry import unit
from herd_marl.tasks._kernels import (
    clip_row,
    fill_others_minus_own,
    fill_own_state,
    own_state_blocks,
)
from herd_marl.tasks.base import Role, Task
from herd_marl.tasks.batch import BatchRules
from herd_marl.tasks.layout import Block, Layout, Record
from herd_marl.world import BodyGroup

__all__ = [
    "HUNTER_OBSERVATION",
    "PREY_OBSERVATION",
    "STATE",
    "CutOffAgainstWall",
    "HuntingParams",
    "HuntingTask",
    "hunter_observation",
    "nearest_points",
    "prey_observation",
]

FloatArray = NDArray[np.float64]

_OWN = own_state_blocks("v")
_OFFSET = "-D", "D"
HUNTER_OBSERVATION = Layout(
    (
        *_OWN,
        Block("free_fraction", "fraction of the prey still free", "0", "1"),
        Block(
            "other_hunters",
            "other hunters minus own position, in agent order, self skipped (m)",
            *_OFFSET,
            width=2,
            repeat="M - 1",
        ),
        Record(
            "prey",
            "one record per prey k, in index order (zeros once captured)",
            (
                Block("offset", "prey k minus own position (m)", *_OFFSET, width=2),
                Block("velocity", "prey k's velocity x, y (m/s)", "-2 * v_p", "2 * v_p", 2),
                Block("free", "1 if prey k is free, else 0", "0", "1"),
            ),
            repeat="K",
        ),
    ),
    notation={"v": "v_h"},
)
"""A hunter's observation. Symbols: R the arena radius, D its diameter, v = v_h the hunters'
top speed, v_p the larger of the prey's and the hunters' (a hunter can push a prey; velocities
are bounded by twice them), M hunters, K prey."""

PREY_OBSERVATION = Layout(
    (
        *_OWN,
        Block("wall", r"own distance to the wall, $R - \lVert p \rVert$ (m)", "0", "R"),
        Record(
            "hunters",
            "one record per hunter j, in agent order",
            (
                Block("offset", "hunter j minus own position (m)", *_OFFSET, width=2),
                Block("velocity", "hunter j's velocity x, y (m/s)", "-2 * v_h", "2 * v_h", 2),
            ),
            repeat="M",
        ),
        Record(
            "other_prey",
            "one record per other prey, in index order, self skipped (zeros once captured)",
            (
                Block("offset", "that prey minus own position (m)", *_OFFSET, width=2),
                Block("free", "1 if that prey is free, else 0", "0", "1"),
            ),
            repeat="K - 1",
        ),
    ),
    notation={"v": "v_p"},
)
"""A learnable prey's observation; symbols as :data:`HUNTER_OBSERVATION`'s (v = v_p here)."""

STATE = Layout(
    (
        Block("hunter_positions", "hunter positions x, y, in agent order (m)", "-R", "R", 2, "M"),
        Block("hunter_velocities", "hunter velocities x, y (m/s)", "-2 * v_h", "2 * v_h", 2, "M"),
        Block(
            "prey_positions",
            "prey positions x, y, by index (zeros once captured) (m)",
            "-R",
            "R",
            2,
            "K",
        ),
        Block("prey_velocities", "prey velocities x, y (m/s)", "-2 * v_p", "2 * v_p", 2, "K"),
        Block("alive", "1 for each prey still free, else 0", "0", "1", 1, "K"),
    )
)
"""The global state; symbols as :data:`HUNTER_OBSERVATION`'s."""

HUNTER_PREY_SLOT = HUNTER_OBSERVATION.part("prey").width
"""Entries per prey in a hunter's observation: dx, dy, vx, vy, free."""
PREY_HUNTER_SLOT = PREY_OBSERVATION.part("hunters").width
"""Entries per hunter in a prey's observation: dx, dy, vx, vy."""
PREY_PREY_SLOT = PREY_OBSERVATION.part("other_prey").width
"""Entries per other prey in a prey's observation: dx, dy, free."""
_FREE = HUNTER_OBSERVATION.fixed_start("free_fraction")
_HUNTERS = PREY_OBSERVATION.fixed_start("hunters")


@dataclass(frozen=True)
class HuntingParams:
    """The hunting task: the capture reward and the start distribution.

    Prey move with the flock's own parameters (:class:`FlockParams`, speed cap ``v_m``), so
    they are not repeated here.

    Attributes:
        capture_reward: reward to every hunter per prey captured on a step; a learnable prey
            receives minus this on the step it is captured.
        start_prey_radius: the start flock COM of the prey is uniform in a disc of this
            radius (m).
        start_hunter_radius: start hunter positions are uniform in a disc of this radius (m).
        start_min_distance: minimal start distance from every hunter to every prey (m).
    """

    capture_reward: float = 1.0
    start_prey_radius: float = 2.0
    start_hunter_radius: float = 3.4
    start_min_distance: float = 1.5

    def __post_init__(self) -> None:
        check_types(self)
        check_reward("capture_reward", self.capture_reward)
        for name in ("start_prey_radius", "start_hunter_radius"):
            positive(name, getattr(self, name))
        non_negative("start_min_distance", self.start_min_distance)


class HuntingTask(Task):
    """M hunters (learnable herder bodies) and K prey (scripted flock, or learnable agents).

    Args:
        num_hunters: M >= 1.
        num_prey: K >= 1.
        learnable_prey: if True the prey are agents ``prey_0 ...`` with their own spaces;
            otherwise they are scripted by ``behaviour``.
        world_params, flock_params, action_params, params: the parameters.
        behaviour: how scripted prey move; the paper's potential field (fleeing the hunters)
            if None.
    """

    name = "hunting"
    option_keys = frozenset({"herder_positions", "sheep_positions"})

    def __init__(
        self,
        num_hunters: int,
        num_prey: int,
        learnable_prey: bool,
        world_params: WorldParams,
        flock_params: FlockParams,
        action_params: ActionParams,
        params: HuntingParams,
        behaviour: SheepBehaviour | None = None,
    ) -> None:
        super().__init__(world_params, flock_params, action_params)
        check_count("num_hunters", num_hunters)
        check_count("num_prey", num_prey)
        if not isinstance(learnable_prey, (bool, np.bool_)):
            raise ValueError(f"learnable_prey={learnable_prey!r} is invalid: expected a bool")
        self.num_hunters = int(num_hunters)
        self.num_prey = int(num_prey)
        self.learnable_prey = bool(learnable_prey)
        self.params = params
        check_room(
            self.num_hunters,
            world_params.herder_radius,
            self._hunter_limit(),
            "num_hunters",
            "the hunters' start disc (start_hunter_radius, inside the wall)",
        )
        self.behaviour: SheepBehaviour = behaviour or PotentialField(
            flock_params, world_params.arena_radius
        )
        self._hunter_role = Role(
            "hunter", "herder", self.num_hunters, world_params.herder_max_speed
        )
        self._prey_role = Role("prey", "sheep", self.num_prey, flock_params.sheep_max_speed)
        self._roles = [self._hunter_role] + ([self._prey_role] if self.learnable_prey else [])
        self._hunter_index = {a: i for i, a in enumerate(self._hunter_role.agents)}
        self.prey_index = {a: k for k, a in enumerate(self._prey_role.agents)}
        r = world_params.arena_radius
        vh, vp = (
            world_params.herder_max_speed,
            max(flock_params.sheep_max_speed, world_params.herder_max_speed),
        )
        symbols = {"R": r, "D": 2.0 * r, "v_h": vh, "v_p": vp, "M": num_hunters, "K": num_prey}
        self.hunter_columns = HUNTER_OBSERVATION.resolve(symbols | {"v": vh})
        """A hunter's observation layout with this task's bounds and sizes."""
        self.prey_columns = PREY_OBSERVATION.resolve(symbols | {"v": vp})
        """A learnable prey's observation layout with this task's bounds and sizes."""
        self.state_columns = STATE.resolve(symbols)
        """The global state's layout with this task's bounds and sizes."""
        self._spaces = {"hunter": self.hunter_columns.box(), "prey": self.prey_columns.box()}
        self._state_space = self.state_columns.box()

    # --------------------------------------------------------------- declarations
    def body_groups(self) -> list[BodyGroup]:
        wp = self.world_params
        return [
            BodyGroup("herder", wp.herder_radius, wp.herder_mass),
            BodyGroup("sheep", wp.sheep_radius, wp.sheep_mass),
        ]

    def roles(self) -> list[Role]:
        return list(self._roles)

    @property
    def hunter_obs_size(self) -> int:
        """Length of a hunter's observation vector."""
        return self.hunter_columns.size

    @property
    def prey_obs_size(self) -> int:
        """Length of a learnable prey's observation vector."""
        return self.prey_columns.size

    def observation_space(self, role: Role) -> spaces.Box:
        return self._spaces[role.prefix]

    def state_space(self) -> spaces.Box:
        return self._state_space

    # --------------------------------------------------------------- starts
    def start_positions(
        self, rng: np.random.Generator, options: Mapping[str, Any]
    ) -> dict[str, FloatArray]:
        hunters, prey = herder_and_sheep_options(
            options, self.world_params, self.num_hunters, self.num_prey
        )
        log = PlacementLog("hunters", self.num_hunters)
        return flock_then_herders(
            rng,
            prey,
            hunters,
            self._sample_prey,
            lambda rng, flock: self._sample_hunters(rng, flock, log),
            "hunting",
            "num_prey",
            log,
        )

    def _sample_prey(self, rng: np.random.Generator) -> FloatArray:
        """The prey as a settled flock with its COM within ``start_prey_radius``."""
        return sample_settled_flock(
            rng,
            self.num_prey,
            self.flock_params,
            self.world_params,
            self.params.start_prey_radius,
            name="num_prey",
        )

    def _hunter_limit(self) -> float:
        """Radius (m) of the disc the hunters' start positions are drawn in."""
        wp = self.world_params
        return min(self.params.start_hunter_radius, wp.arena_radius - wp.herder_radius)

    def _sample_hunters(
        self, rng: np.random.Generator, prey: FloatArray, log: PlacementLog
    ) -> FloatArray | None:
        """Hunters at least ``start_min_distance`` from every prey (and never touching one),
        not touching each other; None if one finds no room."""
        wp = self.world_params
        gap = max(self.params.start_min_distance, wp.sheep_radius + wp.herder_radius)

        def free(h: FloatArray, placed: list[FloatArray]) -> str | None:
            if np.min(np.hypot(*(prey - h).T)) < gap:
                return "start_min_distance (to every prey)"
            if any(math.hypot(*(h - q)) < 2 * wp.herder_radius for q in placed):
                return "touching another hunter (num_hunters, herder_radius)"
            return None

        return place_bodies(rng, self.num_hunters, self._hunter_limit(), free, log=log)

    # --------------------------------------------------------------- stepping
    def agent_body(self, agent: str) -> tuple[str, int]:
        if agent in self._hunter_index:
            return "herder", self._hunter_index[agent]
        return "sheep", self.prey_index[agent]

    def reference_points(
        self, positions: Mapping[str, FloatArray], agents: Sequence[str]
    ) -> FloatArray:
        """The nearest free prey for a hunter; the nearest hunter for a prey (m)."""
        hunters, prey = positions["herder"], positions["sheep"]
        free = prey[prey[:, 0] < PARKED]
        out = np.empty((len(agents), 2))
        for row, agent in enumerate(agents):
            group, k = self.agent_body(agent)
            own, others = (hunters, free) if group == "herder" else (prey, hunters)
            out[row] = nearest_points(own[k : k + 1], others)[0]
        return out

    def batched_state(
        self,
        hunters: FloatArray,
        hunter_velocities: FloatArray,
        prey: FloatArray,
        prey_velocities: FloatArray,
        alive: NDArray[np.bool_],
    ) -> NDArray[np.float32]:
        """(B, S) states of B sub-envs: hunters (B, M, 2), the prey's slots by original index
        (B, K, 2) (a captured prey's position is zeroed here, its velocity is zero) and their
        alive masks (B, K)."""
        b = hunters.shape[0]
        state = np.concatenate(
            [
                hunters.reshape(b, -1),
                hunter_velocities.reshape(b, -1),
                np.where(alive[:, :, None], prey, 0.0).reshape(b, -1),
                prey_velocities.reshape(b, -1),
                alive.astype(np.float64),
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
        (:class:`~herd_marl.tasks.hunting_batch.HuntingBatch`): they run this task's PettingZoo env
        (B = 1 on pymunk) and both backends of its vector env. Scripted prey of another
        behaviour than the compiled potential field are moved by it per sub-env (slower)."""
        from herd_marl.tasks.hunting_batch import HuntingBatch  # it imports this module

        return HuntingBatch(self, num_envs, action_types, max_cycles, physics)

    def draw(self, ax: Any, env: Any) -> None:
        episode = env.episode
        for k in np.flatnonzero(~episode.alive[0]).tolist():
            ax.plot(*episode.last[0, k], marker="x", color="tab:gray", markersize=6)
        ax.text(
            0.02,
            0.98,
            f"captured {int(episode.captured[0])}/{self.num_prey}",
            transform=ax.transAxes,
            va="top",
            fontsize=8,
        )


@njit
def nearest_points(points: FloatArray, others: FloatArray) -> FloatArray:  # pragma: no cover
    """For each row of ``points`` (k, 2), the nearest row of ``others`` (n, 2) (ties: lower
    index); the point itself when ``others`` is empty (discrete actions then stand still)."""
    k = points.shape[0]
    out = np.empty((k, 2))
    for i in range(k):
        best = -1
        best_d = 0.0
        for j in range(others.shape[0]):
            d = (others[j, 0] - points[i, 0]) ** 2 + (others[j, 1] - points[i, 1]) ** 2
            if best < 0 or d < best_d:
                best = j
                best_d = d
        if best < 0:
            out[i, 0] = points[i, 0]
            out[i, 1] = points[i, 1]
        else:
            out[i, 0] = others[best, 0]
            out[i, 1] = others[best, 1]
    return out


@njit
def hunter_observation(
    hunters: FloatArray,
    hunter_velocities: FloatArray,
    prey: FloatArray,
    prey_velocities: FloatArray,
    alive: NDArray[np.bool_],
    remaining: float,
    low: FloatArray,
    high: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; checked against numpy in the tests
    """Fill ``out`` (M, size) with the hunters' documented observation, clipped.

    ``prey`` and ``prey_velocities`` hold all K prey by original index; captured prey
    (``alive`` False) fill their slot with zeros.
    """
    m = hunters.shape[0]
    n = prey.shape[0]
    for i in range(m):
        row = out[i]
        hx, hy = fill_own_state(row, hunters, hunter_velocities, i)
        row[_FREE] = remaining
        c = fill_others_minus_own(row, _FREE + 1, hunters, i, hx, hy)
        for k in range(n):
            if alive[k]:
                row[c] = prey[k, 0] - hx
                row[c + 1] = prey[k, 1] - hy
                row[c + 2] = prey_velocities[k, 0]
                row[c + 3] = prey_velocities[k, 1]
                row[c + 4] = 1.0
            else:
                for e in range(HUNTER_PREY_SLOT):
                    row[c + e] = 0.0
            c += HUNTER_PREY_SLOT
        clip_row(row, low, high)


@njit
def prey_observation(
    hunters: FloatArray,
    hunter_velocities: FloatArray,
    prey: FloatArray,
    prey_velocities: FloatArray,
    alive: NDArray[np.bool_],
    arena_radius: float,
    low: FloatArray,
    high: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; checked against numpy in the tests
    """Fill ``out`` (K, size) with the prey's documented observation, clipped.

    Row k is prey k's view from ``prey[k]`` (its capture position once captured); other
    captured prey fill their slot with zeros.
    """
    m = hunters.shape[0]
    n = prey.shape[0]
    for k in range(n):
        row = out[k]
        px, py = fill_own_state(row, prey, prey_velocities, k)
        row[_HUNTERS - 1] = arena_radius - np.sqrt(px * px + py * py)
        c = _HUNTERS
        for j in range(m):
            row[c] = hunters[j, 0] - px
            row[c + 1] = hunters[j, 1] - py
            row[c + 2] = hunter_velocities[j, 0]
            row[c + 3] = hunter_velocities[j, 1]
            c += PREY_HUNTER_SLOT
        for j in range(n):
            if j == k:
                continue
            if alive[j]:
                row[c] = prey[j, 0] - px
                row[c + 1] = prey[j, 1] - py
                row[c + 2] = 1.0
            else:
                row[c] = 0.0
                row[c + 1] = 0.0
                row[c + 2] = 0.0
            c += PREY_PREY_SLOT
        clip_row(row, low, high)


# --------------------------------------------------------------------------- heuristic
# The scripted baseline of hunting_v0 (policies.heuristic re-exports it).
# A pure ``actions_for`` over positions plus ``__call__(env)`` for the continuous action type.


@dataclass(frozen=True)
class CutOffAgainstWall:
    """Hunting for M >= 1 hunters (continuous actions): pick distinct prey and cut them off
    against the wall.

    Hunters and live prey are paired greedily, closest pair first, so no two hunters chase the
    same prey while another is free (hunters left over once every prey is taken join their
    nearest prey). Each hunter heads for an interception point: where its prey will be after the
    time the hunter needs to get there at ``intercept_speed`` (its velocity held, the point kept
    inside the wall), moved toward the arena centre by ``cut_fraction`` of the hunter's distance
    (at most ``cut_distance``). The hunter therefore closes in from the centre side: the prey's
    flight from it (eq. 3) runs into the wall, where the contact that captures it cannot be
    avoided, and a prey running along the wall is met ahead rather than chased.

    The shift toward the centre pays off against fast prey: with prey at 1.3 m/s (12 episodes,
    5 prey) one hunter caught all of them in 11.9 s on average, against 15.8 s without the shift
    and 17.4 s by plain pursuit of the prey's present position. Against the default prey
    (v_m = 0.5 m/s, a third of a hunter's speed) plain pursuit is about 5% faster.

    Attributes:
        intercept_speed: closing speed assumed for the interception time (m/s); the default
            hunters' top speed.
        max_lead: longest interception time used (s).
        cut_fraction: fraction of the hunter-prey distance by which the aim point is moved
            toward the centre.
        cut_distance: the largest such shift (m).
        inner_radius: prey closer than this to the centre are met without a shift, since "the
            wall side" is then undefined (m).
    """

    intercept_speed: float = 1.5
    max_lead: float = 1.0
    cut_fraction: float = 0.5
    cut_distance: float = 0.8
    inner_radius: float = 0.5

    def assign(self, hunters: FloatArray, prey: FloatArray) -> NDArray[np.intp]:
        """Index of the prey (into ``prey`` (n, 2)) that each hunter (M, 2) chases."""
        hunters = np.asarray(hunters, dtype=np.float64).reshape(-1, 2)
        prey = np.asarray(prey, dtype=np.float64).reshape(-1, 2)
        distance = np.hypot(*(hunters[:, None, :] - prey[None, :, :]).transpose(2, 0, 1))
        choice = np.full(hunters.shape[0], -1, dtype=np.intp)
        free = distance.copy()
        for _ in range(min(hunters.shape[0], prey.shape[0])):
            i, k = np.unravel_index(int(np.argmin(free)), free.shape)
            choice[i] = k
            free[i, :] = np.inf
            free[:, k] = np.inf
        left = choice < 0
        choice[left] = np.argmin(distance[left], axis=1)
        return choice

    def actions_for(
        self,
        hunters: FloatArray,
        prey: FloatArray,
        prey_velocities: FloatArray,
        arena_radius: float = 3.5,
    ) -> FloatArray:
        """Continuous actions (M, 2) in [-1, 1]; zero when no prey is left.

        Args:
            hunters: hunter positions (M, 2), metres.
            prey: live prey positions (n, 2), metres.
            prey_velocities: their velocities (n, 2), m/s.
            arena_radius: radius of the circular wall about the origin (m).
        """
        hunters = np.asarray(hunters, dtype=np.float64).reshape(-1, 2)
        prey = np.asarray(prey, dtype=np.float64).reshape(-1, 2)
        prey_velocities = np.asarray(prey_velocities, dtype=np.float64).reshape(-1, 2)
        out = np.zeros((hunters.shape[0], 2))
        if prey.shape[0] == 0:
            return out
        for i, k in enumerate(self.assign(hunters, prey).tolist()):
            out[i] = self._heading(hunters[i], prey[k], prey_velocities[k], arena_radius)
        return np.clip(out, -1.0, 1.0)

    def _heading(
        self, hunter: FloatArray, prey: FloatArray, velocity: FloatArray, arena_radius: float
    ) -> FloatArray:
        """Unit heading of one hunter toward the cut-off point of its prey."""
        distance = float(np.hypot(*(prey - hunter)))
        lead = min(self.max_lead, distance / self.intercept_speed)
        aim = prey + lead * velocity
        radius = float(np.hypot(*aim))
        if radius > arena_radius:
            aim *= arena_radius / radius
            radius = arena_radius
        if radius > self.inner_radius:
            aim -= min(self.cut_distance, self.cut_fraction * distance) * aim / radius
        return unit(aim - hunter)

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """The action dict for the live hunters of a hunting env (continuous action type);
        learnable prey, if any, are not driven by this policy."""
        base = env.unwrapped
        world = base.world
        actions = self.actions_for(
            world.herder_positions,
            world.sheep_positions,
            world.sheep_velocities,
            world.arena_radius,
        )
        return {
            agent: actions[base.task.agent_body(agent)[1]].astype(np.float32)
            for agent in base.agents
            if agent.startswith("hunter_")
        }
