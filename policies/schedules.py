"""Learning-rate and exploration schedules for the tabular learners.

A schedule maps a counter ``t`` (0, 1, 2, ...) to a value. It says which counter it follows with
``unit``: ``"update"`` (the learner's number of Q updates so far) or ``"episode"`` (the number of
finished episodes, advanced by :meth:`policies.QLearner.end_episode`). The learner caches the
current value and only calls the schedule when its counter moves, so a constant schedule costs
nothing per step.

The paper writes its learning rate as ``alpha_t`` (eq. 5), and its convergence argument needs
eq. 7 (``sum alpha_t = inf`` and ``sum alpha_t^2 < inf``): a decaying rate. It gives no value.
:class:`InverseTimeDecay` with ``0.5 < power <= 1`` satisfies eq. 7. The project's default is a
constant rate of 0.1, our choice and not the paper's (docs/design.md, "Decided defaults"): it
does not satisfy eq. 7 but keeps tracking values that change, which is what a growing decision
tree needs.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Literal

Unit = Literal["update", "episode"]
_UNITS = ("update", "episode")


def _check_unit(unit: str) -> None:
    if unit not in _UNITS:
        raise ValueError(f"unit={unit!r} is not valid; expected one of {_UNITS}")


def _check_finite(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name}={value!r} is not valid; expected a finite number")
    return float(value)


class Schedule(ABC):
    """Base class: a value as a function of a counter.

    Subclasses implement :meth:`__call__` and list their constructor arguments in ``_fields`` so
    that :meth:`to_dict` / :func:`schedule_from_dict` round-trip them exactly.
    """

    _fields: ClassVar[tuple[str, ...]] = ()
    unit: Unit = "update"

    @property
    def constant(self) -> bool:
        """True when the value never changes (the learner then never calls the schedule)."""
        return False

    @abstractmethod
    def __call__(self, t: int) -> float:
        """The value at counter ``t`` (``t >= 0``)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the class name and the constructor arguments."""
        return {"type": type(self).__name__, **{f: getattr(self, f) for f in self._fields}}

    def __repr__(self) -> str:
        args = ", ".join(f"{f}={getattr(self, f)!r}" for f in self._fields)
        return f"{type(self).__name__}({args})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self.to_dict() == other.to_dict()  # type: ignore[union-attr]

    def __hash__(self) -> int:
        return hash(repr(self))


class ConstantSchedule(Schedule):
    """The same value at every ``t`` (the defaults alpha 0.1 and epsilon 0.1: docs/design.md,
    "Decided defaults")."""

    _fields = ("value",)

    def __init__(self, value: float) -> None:
        self.value = _check_finite("value", value)

    @property
    def constant(self) -> bool:
        return True

    def __call__(self, t: int) -> float:
        return self.value


class ExponentialDecay(Schedule):
    """``max(minimum, initial * rate**t)``: geometric decay to a floor.

    Args:
        initial: value at ``t = 0``.
        rate: factor per unit of ``t``, in (0, 1].
        minimum: floor, in [0, initial].
        unit: ``"update"`` or ``"episode"``.
    """

    _fields = ("initial", "rate", "minimum", "unit")

    def __init__(
        self, initial: float, rate: float, minimum: float = 0.0, unit: Unit = "episode"
    ) -> None:
        self.initial = _check_finite("initial", initial)
        self.rate = _check_finite("rate", rate)
        self.minimum = _check_finite("minimum", minimum)
        if not 0.0 < self.rate <= 1.0:
            raise ValueError(f"rate={rate!r} is not valid; expected 0 < rate <= 1")
        if not 0.0 <= self.minimum <= self.initial:
            raise ValueError(f"minimum={minimum!r} is not valid; expected 0 <= minimum <= initial")
        _check_unit(unit)
        self.unit = unit

    def __call__(self, t: int) -> float:
        return max(self.minimum, self.initial * self.rate**t)


class LinearDecay(Schedule):
    """Straight line from ``initial`` at ``t = 0`` to ``final`` at ``t = steps``, then flat.

    Args:
        initial: value at ``t = 0``.
        final: value from ``t = steps`` on.
        steps: length of the ramp in units of ``t`` (>= 1).
        unit: ``"update"`` or ``"episode"``.
    """

    _fields = ("initial", "final", "steps", "unit")

    def __init__(self, initial: float, final: float, steps: int, unit: Unit = "episode") -> None:
        self.initial = _check_finite("initial", initial)
        self.final = _check_finite("final", final)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ValueError(f"steps={steps!r} is not valid; expected an integer >= 1")
        self.steps = steps
        _check_unit(unit)
        self.unit = unit

    def __call__(self, t: int) -> float:
        if t >= self.steps:
            return self.final
        return self.initial + (self.final - self.initial) * (t / self.steps)


class InverseTimeDecay(Schedule):
    """``initial / (1 + t / scale)**power``; satisfies the paper's eq. 7 for 0.5 < power <= 1.

    Args:
        initial: value at ``t = 0``.
        scale: ``t`` at which the value has dropped by ``2**power`` (> 0).
        power: decay exponent (> 0).
        unit: ``"update"`` or ``"episode"``.
    """

    _fields = ("initial", "scale", "power", "unit")

    def __init__(
        self, initial: float, scale: float, power: float = 1.0, unit: Unit = "update"
    ) -> None:
        self.initial = _check_finite("initial", initial)
        self.scale = _check_finite("scale", scale)
        self.power = _check_finite("power", power)
        if self.scale <= 0.0:
            raise ValueError(f"scale={scale!r} is not valid; expected scale > 0")
        if self.power <= 0.0:
            raise ValueError(f"power={power!r} is not valid; expected power > 0")
        _check_unit(unit)
        self.unit = unit

    def __call__(self, t: int) -> float:
        return self.initial / (1.0 + t / self.scale) ** self.power


SCHEDULES: dict[str, type[Schedule]] = {
    cls.__name__: cls for cls in (ConstantSchedule, ExponentialDecay, LinearDecay, InverseTimeDecay)
}


def as_schedule(value: float | Schedule, name: str) -> Schedule:
    """A schedule from a number (constant) or a schedule; ``name`` is used in error messages."""
    if isinstance(value, Schedule):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}={value!r} is not valid; expected a number or a Schedule")
    return ConstantSchedule(float(value))


def schedule_from_dict(data: dict[str, Any]) -> Schedule:
    """Rebuild a schedule written by :meth:`Schedule.to_dict`."""
    kind = data.get("type")
    if kind not in SCHEDULES:
        raise ValueError(
            f"schedule type {kind!r} is not known; expected one of {sorted(SCHEDULES)}"
        )
    kwargs = {k: v for k, v in data.items() if k != "type"}
    return SCHEDULES[kind](**kwargs)
