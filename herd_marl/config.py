"""Every parameter of herd_marl as frozen, typed dataclasses.

Defaults are the paper's values (Mao & Ray, Sec. IV) where it gives them and the decided
defaults of docs/design.md ("Decided defaults", with the reason for each) where it does not.
Each dataclass validates itself in ``__post_init__`` so that a bad value fails with a message
naming the field, the value and what was expected, before any simulation work is done.

Environments take their parameters as flat keyword arguments (``herding_v0.parallel_env(
sheep_max_speed=0.4)``); :func:`split_params` routes each key to the dataclass that owns it
and rejects unknown keys, listing the valid ones.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, TypeVar

__all__ = [
    "ActionParams",
    "FlockParams",
    "HerdingParams",
    "HuntingParams",
    "TrackingParams",
    "WorldParams",
    "build",
    "split_params",
]

T = TypeVar("T")


def _require(condition: bool, name: str, value: object, expected: str) -> None:
    """Raise ``ValueError`` naming the field, its value and what was expected."""
    if not condition:
        raise ValueError(f"{name}={value!r} is invalid: expected {expected}")


FLOAT32_MAX = 3.4028234663852886e38
"""Largest finite float32: observation and state bounds are float32, so every bound derived
from a parameter must stay below it."""
MAX_GAIN = 1e290
"""Largest potential-field gain: the field divides gains by squared distances floored at
1e-6 m (a factor 1e12) and sums up to a million such terms, which must stay finite."""
MAX_SPEED = FLOAT32_MAX / 2
"""Largest speed: velocity observations are bounded by twice a top speed, as float32."""
MAX_REWARD = FLOAT32_MAX
"""Largest reward parameter: rewards multiply them by distances up to the arena diameter."""


_NUMBER_KINDS: dict[str, tuple[type, type, str]] = {
    "float": (numbers.Real, float, "a real number"),
    "int": (numbers.Integral, int, "an integer"),
}
"""Declared field type -> (accepted abstract type, stored type, name in messages)."""


def _check_types(obj: object) -> None:
    """Check that every field holds a number of its declared kind, then store it as a plain
    ``float`` or ``int``.

    A ``float`` field takes any real number (``numbers.Real``: int, float, numpy floats and
    integers), an ``int`` field any integer (``numbers.Integral``, numpy integers included);
    a bool is neither, and a string is rejected here, naming the field, instead of failing
    later inside a comparison.
    """
    for field in fields(obj):  # type: ignore[arg-type]
        kind = _NUMBER_KINDS.get(str(field.type))
        if kind is None:
            continue
        abstract, concrete, what = kind
        value = getattr(obj, field.name)
        _require(
            isinstance(value, abstract) and not isinstance(value, bool),
            field.name,
            value,
            f"{what}, not {type(value).__name__}",
        )
        object.__setattr__(obj, field.name, concrete(value))


def _reward(name: str, value: float) -> None:
    """A reward parameter: finite and small enough that rewards stay finite."""
    _require(math.isfinite(value), name, value, "a finite number")
    _at_most(name, value, MAX_REWARD, "rewards multiply it by distances and would overflow")


def _at_most(name: str, value: float, limit: float, why: str) -> None:
    """Reject a finite but absurd ``value`` whose consequences would overflow (``why``)."""
    _require(abs(value) <= limit, name, value, f"a magnitude <= {limit:.3g} ({why})")


def _positive(name: str, value: float) -> None:
    _require(math.isfinite(value) and value > 0, name, value, "a finite number > 0")


def _non_negative(name: str, value: float) -> None:
    _require(math.isfinite(value) and value >= 0, name, value, "a finite number >= 0")


_SPEED_WHY = "velocity observations are bounded by twice it, as float32"


@dataclass(frozen=True)
class FlockParams:
    """The sheep's potential field, paper eq. 1-4.

    Attributes:
        k1: long-range attraction gain K1 (m^3/s).
        k2: short-range repulsion gain K2 (m^3/s).
        k3: herder repulsion gain K3 (m^3/s).
        k4: wall repulsion gain K4 (m^3/s).
        shift: softening of the attraction term, |d| + shift (m).
        sheep_max_speed: speed cap v_m of every sheep (m/s).
    """

    k1: float = 1.0
    k2: float = 0.8
    k3: float = 1.0
    k4: float = 0.02
    shift: float = 0.05
    sheep_max_speed: float = 0.5

    def __post_init__(self) -> None:
        _check_types(self)
        for name in ("k1", "k2", "k3", "k4", "shift"):
            _non_negative(name, getattr(self, name))
        for name in ("k1", "k2", "k3", "k4"):
            _at_most(name, getattr(self, name), MAX_GAIN, "the field would overflow")
        _positive("sheep_max_speed", self.sheep_max_speed)
        _at_most("sheep_max_speed", self.sheep_max_speed, MAX_SPEED, _SPEED_WHY)


@dataclass(frozen=True)
class WorldParams:
    """The pymunk world: arena, bodies, integration.

    Attributes:
        arena_diameter: diameter D of the circular arena centred at the origin (m).
        sheep_radius: radius of a sheep's circle body (m).
        herder_radius: radius of a herder's circle body (m).
        herder_max_speed: top speed of a herder (m/s); actions are scaled to it.
        dt: control step, 1/f (s).
        substeps: pymunk steps per control step; desired velocities are re-applied before each.
        wall_segments: number of straight segments approximating the circular wall.
        wall_thickness: radius of each wall segment (m); thick walls stop tunnelling.
        sheep_mass: mass of a sheep body (kg).
        herder_mass: mass of a herder body (kg); heavier than a sheep so it can push through.
    """

    arena_diameter: float = 7.0
    sheep_radius: float = 0.1
    herder_radius: float = 0.15
    herder_max_speed: float = 1.5
    dt: float = 0.05
    substeps: int = 2
    wall_segments: int = 64
    wall_thickness: float = 0.2
    sheep_mass: float = 1.0
    herder_mass: float = 5.0

    def __post_init__(self) -> None:
        _check_types(self)
        for name in (
            "arena_diameter",
            "sheep_radius",
            "herder_radius",
            "herder_max_speed",
            "dt",
            "wall_thickness",
            "sheep_mass",
            "herder_mass",
        ):
            _positive(name, getattr(self, name))
        _require(
            isinstance(self.substeps, int) and self.substeps >= 1,
            "substeps",
            self.substeps,
            "an integer >= 1",
        )
        _require(
            isinstance(self.wall_segments, int) and self.wall_segments >= 16,
            "wall_segments",
            self.wall_segments,
            "an integer >= 16",
        )
        _at_most(
            "arena_diameter",
            self.arena_diameter,
            FLOAT32_MAX / 2,
            "observation bounds reach twice the arena radius, as float32",
        )
        _at_most("herder_max_speed", self.herder_max_speed, MAX_SPEED, _SPEED_WHY)
        for mass in ("herder_mass", "sheep_mass"):
            # the world drives a body with the force mass x speed / substep that reaches its
            # commanded speed in one substep; contacts can double the speed
            force = getattr(self, mass) * 2.0 * self.herder_max_speed * self.substeps / self.dt
            _require(
                math.isfinite(force) and force <= 1e300,
                f"{mass}/herder_max_speed/dt",
                (getattr(self, mass), self.herder_max_speed, self.dt),
                "values whose driving force, mass x 2 x herder_max_speed x substeps / dt, stays "
                "<= 1e300 (it would overflow)",
            )
        largest = max(self.sheep_radius, self.herder_radius)
        _require(
            largest < self.arena_radius / 2,
            "sheep_radius/herder_radius",
            largest,
            f"a body radius < half the arena radius ({self.arena_radius / 2} m)",
        )

    @property
    def arena_radius(self) -> float:
        """Radius of the arena, D / 2 (m)."""
        return self.arena_diameter / 2.0


@dataclass(frozen=True)
class ActionParams:
    """Geometry of the discrete actions (docs/design.md, "Decided defaults").

    Attributes:
        approach_angle: rotation of "approach left/right" from "go toward" (rad).
        around_radius: r_c, the circle around the reference point that "go around" follows (m).
        around_gain: gain of the radial pull 2 (d - r_c) / r_c of "go around".
        concrete_headings: number of headings of the concrete action set (plus one "stop").
    """

    approach_angle: float = math.pi / 4
    around_radius: float = 1.5
    around_gain: float = 2.0
    concrete_headings: int = 32

    def __post_init__(self) -> None:
        _check_types(self)
        _require(
            math.isfinite(self.approach_angle) and 0 < self.approach_angle < math.pi,
            "approach_angle",
            self.approach_angle,
            "an angle in (0, pi) radians",
        )
        _positive("around_radius", self.around_radius)
        _non_negative("around_gain", self.around_gain)
        _at_most("around_gain", self.around_gain, 1e300, "the heading would overflow")
        _require(
            isinstance(self.concrete_headings, int) and self.concrete_headings >= 4,
            "concrete_headings",
            self.concrete_headings,
            "an integer >= 4",
        )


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
        _check_types(self)
        _positive("goal_radius", self.goal_radius)
        for name in ("goal_x", "goal_y"):
            value = getattr(self, name)
            _require(math.isfinite(value), name, value, "a finite number")
        for name in ("step_penalty", "progress_weight", "success_bonus"):
            _reward(name, getattr(self, name))
        for name in ("start_com_radius", "start_herder_radius"):
            _positive(name, getattr(self, name))
        for name in ("start_min_goal_distance", "start_min_herder_com_distance"):
            _non_negative(name, getattr(self, name))
        _require(
            math.isfinite(self.start_cone_half_angle) and 0 < self.start_cone_half_angle <= math.pi,
            "start_cone_half_angle",
            self.start_cone_half_angle,
            "an angle in (0, pi] radians",
        )
        _require(
            isinstance(self.observed_sheep, int) and self.observed_sheep >= 1,
            "observed_sheep",
            self.observed_sheep,
            "an integer >= 1",
        )

    @property
    def goal(self) -> tuple[float, float]:
        """The goal P_G as (x, y) in metres."""
        return (self.goal_x, self.goal_y)


def _field_names(cls: type) -> list[str]:
    return [f.name for f in fields(cls)]


def split_params(params: Mapping[str, Any], *classes: type) -> dict[type, dict[str, Any]]:
    """Route flat keyword parameters to the dataclasses that own them.

    Raises:
        TypeError: a key no class owns; the message names it and lists every valid key.
    """
    owners: dict[str, type] = {}
    for cls in classes:
        for name in _field_names(cls):
            owners.setdefault(name, cls)
    routed: dict[type, dict[str, Any]] = {cls: {} for cls in classes}
    unknown = [key for key in params if key not in owners]
    if unknown:
        valid = ", ".join(sorted(owners))
        raise TypeError(f"unknown parameter(s) {', '.join(map(repr, unknown))}; valid: {valid}")
    for key, value in params.items():
        routed[owners[key]][key] = value
    return routed


def build(cls: type[T], values: Mapping[str, Any] | None = None) -> T:
    """Build dataclass ``cls`` from a mapping, rejecting unknown keys with the valid list."""
    values = dict(values or {})
    split_params(values, cls)
    return cls(**values)


def as_dict(obj: object) -> dict[str, Any]:
    """A dataclass instance as a plain dict (for config.json files)."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"expected a dataclass instance, got {type(obj).__name__}")
    return dataclasses.asdict(obj)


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
        _check_types(self)
        for name in (
            "tracking_radius",
            "target_max_speed",
            "wander_tau",
            "start_target_radius",
            "start_tracker_radius",
        ):
            _positive(name, getattr(self, name))
        for name in (
            "flee_gain",
            "wander_speed",
            "wander_turn_std",
            "slide_distance",
            "start_min_distance",
        ):
            _non_negative(name, getattr(self, name))
        for name in ("target_max_speed", "wander_speed"):
            _at_most(name, getattr(self, name), MAX_SPEED, _SPEED_WHY)
        _at_most("flee_gain", self.flee_gain, MAX_GAIN, "the target's flight would overflow")
        for name in ("tracked_reward", "distance_penalty"):
            _reward(name, getattr(self, name))
        _require(
            isinstance(self.observed_sheep, int) and self.observed_sheep >= 1,
            "observed_sheep",
            self.observed_sheep,
            "an integer >= 1",
        )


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
        _check_types(self)
        _reward("capture_reward", self.capture_reward)
        for name in ("start_prey_radius", "start_hunter_radius"):
            _positive(name, getattr(self, name))
        _non_negative("start_min_distance", self.start_min_distance)
