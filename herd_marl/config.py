"""Every parameter of herd_marl as frozen, typed dataclasses.

Defaults are the paper's values (Mao & Ray, Sec. IV) where it gives them and the decided
defaults of docs/design.md ("Decided defaults", with the reason for each) where it does not.
Each dataclass validates itself in ``__post_init__`` so that a bad value fails with a message
naming the field, the value and what was expected, before any simulation work is done.

Environments take their parameters as flat keyword arguments (``herding_v0.parallel_env(
sheep_max_speed=0.4)``); :func:`split_params` routes each key to the dataclass that owns it
and rejects unknown keys, listing the valid ones.

This module holds the parameters every task shares (world, flock, actions) and the checks that
every parameter dataclass uses. A task's own parameters live in its task file (for example
:class:`herd_marl.tasks.herding.HerdingParams`), so that a new task touches no shared file;
``from herd_marl.config import HerdingParams`` (and ``TrackingParams``, ``HuntingParams``)
still works, through a lazy import (see :func:`__getattr__`).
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
    "WorldParams",
    "as_dict",
    "at_most",
    "build",
    "check_reward",
    "check_types",
    "non_negative",
    "positive",
    "require",
    "split_params",
]

_MOVED = {
    "HerdingParams": "herd_marl.tasks.herding",
    "HuntingParams": "herd_marl.tasks.hunting",
    "TrackingParams": "herd_marl.tasks.tracking",
}
"""Task parameters that used to be defined here, by name -> the task module that holds them."""

T = TypeVar("T")


def require(condition: bool, name: str, value: object, expected: str) -> None:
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


def check_types(obj: object) -> None:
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
        require(
            isinstance(value, abstract) and not isinstance(value, bool),
            field.name,
            value,
            f"{what}, not {type(value).__name__}",
        )
        object.__setattr__(obj, field.name, concrete(value))


def check_reward(name: str, value: float) -> None:
    """A reward parameter: finite and small enough that rewards stay finite."""
    require(math.isfinite(value), name, value, "a finite number")
    at_most(name, value, MAX_REWARD, "rewards multiply it by distances and would overflow")


def at_most(name: str, value: float, limit: float, why: str) -> None:
    """Reject a finite but absurd ``value`` whose consequences would overflow (``why``)."""
    require(abs(value) <= limit, name, value, f"a magnitude <= {limit:.3g} ({why})")


def positive(name: str, value: float) -> None:
    """A finite number > 0 (a length, a speed, a time constant)."""
    require(math.isfinite(value) and value > 0, name, value, "a finite number > 0")


def non_negative(name: str, value: float) -> None:
    """A finite number >= 0 (a gain, a margin that may be switched off with 0)."""
    require(math.isfinite(value) and value >= 0, name, value, "a finite number >= 0")


SPEED_WHY = "velocity observations are bounded by twice it, as float32"
"""The reason :func:`at_most` gives for capping a speed at :data:`MAX_SPEED`."""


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
        check_types(self)
        for name in ("k1", "k2", "k3", "k4", "shift"):
            non_negative(name, getattr(self, name))
        for name in ("k1", "k2", "k3", "k4"):
            at_most(name, getattr(self, name), MAX_GAIN, "the field would overflow")
        positive("sheep_max_speed", self.sheep_max_speed)
        at_most("sheep_max_speed", self.sheep_max_speed, MAX_SPEED, SPEED_WHY)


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
        solver_iterations: contact solver sweeps per substep (Chipmunk's ``Space.iterations``,
            whose default is 10). The pymunk world starts each touching pair's impulse from
            the last step's; the numba backend starts from zero, so in dense piles (a large
            flock pressed by several herders) it needs about 100 sweeps to push as pymunk does
            with 10 (docs/vector_fidelity.md).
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
    solver_iterations: int = 10

    def __post_init__(self) -> None:
        check_types(self)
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
            positive(name, getattr(self, name))
        require(
            isinstance(self.substeps, int) and self.substeps >= 1,
            "substeps",
            self.substeps,
            "an integer >= 1",
        )
        require(
            isinstance(self.solver_iterations, int) and self.solver_iterations >= 1,
            "solver_iterations",
            self.solver_iterations,
            "an integer >= 1",
        )
        require(
            isinstance(self.wall_segments, int) and self.wall_segments >= 16,
            "wall_segments",
            self.wall_segments,
            "an integer >= 16",
        )
        at_most(
            "arena_diameter",
            self.arena_diameter,
            FLOAT32_MAX / 2,
            "observation bounds reach twice the arena radius, as float32",
        )
        at_most("herder_max_speed", self.herder_max_speed, MAX_SPEED, SPEED_WHY)
        for mass in ("herder_mass", "sheep_mass"):
            # the world drives a body with the force mass x speed / substep that reaches its
            # commanded speed in one substep; contacts can double the speed
            force = getattr(self, mass) * 2.0 * self.herder_max_speed * self.substeps / self.dt
            require(
                math.isfinite(force) and force <= 1e300,
                f"{mass}/herder_max_speed/dt",
                (getattr(self, mass), self.herder_max_speed, self.dt),
                "values whose driving force, mass x 2 x herder_max_speed x substeps / dt, stays "
                "<= 1e300 (it would overflow)",
            )
        largest = max(self.sheep_radius, self.herder_radius)
        require(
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
        check_types(self)
        require(
            math.isfinite(self.approach_angle) and 0 < self.approach_angle < math.pi,
            "approach_angle",
            self.approach_angle,
            "an angle in (0, pi) radians",
        )
        positive("around_radius", self.around_radius)
        non_negative("around_gain", self.around_gain)
        at_most("around_gain", self.around_gain, 1e300, "the heading would overflow")
        require(
            isinstance(self.concrete_headings, int) and self.concrete_headings >= 4,
            "concrete_headings",
            self.concrete_headings,
            "an integer >= 4",
        )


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


def __getattr__(name: str) -> Any:
    """``HerdingParams``, ``TrackingParams`` and ``HuntingParams`` from their task files.

    They moved there so that a task is self-contained; importing the task module lazily, on
    first access, avoids the import cycle (every task module imports this one).
    """
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
