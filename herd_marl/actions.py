"""How a herder's action becomes a velocity: continuous, concrete (32 headings + stop), abstract.

Every action type has a Gymnasium ``space``, a :meth:`validate` that turns one agent's raw action
into a canonical value or raises ``ValueError`` naming the agent and the expected space, and a
:meth:`velocities` that maps the canonical actions of all agents of a role to velocities (m/s)
given each agent's position and its *reference point* (the flock COM for herding; the task says
which point for its agents). Headings of the discrete actions are relative to the bearing from the
agent to its reference point, which keeps them meaningful under the rotation-invariant state
{d1, d2, theta}.

Abstract actions (the paper's sheepdog commands, geometry from docs/design.md, "Decided defaults"):

====== ======================= ====================================================
index  command                 heading
====== ======================= ====================================================
0      go toward               unit(ref - p)
1      approach from the left  "go toward" rotated by +approach_angle (counter-clockwise)
2      approach from the right "go toward" rotated by -approach_angle
3      go around from the left tangent t = rot(+90 deg) unit(ref - p), plus radial pull
4      go around from the right tangent rot(-90 deg) unit(ref - p), plus radial pull
5      stop                    zero velocity
====== ======================= ====================================================

"Go around" moves along the circle of radius r_c about the reference point: heading
``unit(t + g (d - r_c) / r_c * unit(ref - p))`` with d = |ref - p| and g = ``around_gain``
(2 by default), so a herder farther than r_c is pulled in and a nearer one pushed out.
Moving commands run at the herder's top speed.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from herd_marl._jit import njit
from herd_marl._pymath import hypot
from herd_marl.config import ActionParams

__all__ = [
    "ABSTRACT",
    "ABSTRACT_COMMANDS",
    "CONCRETE",
    "CONTINUOUS",
    "AbstractActions",
    "ActionType",
    "ConcreteActions",
    "ContinuousActions",
    "decode_action",
    "decode_continuous",
    "decode_discrete",
    "make_action_type",
]

FloatArray = NDArray[np.float64]

ABSTRACT_COMMANDS = (
    "go toward",
    "approach from the left",
    "approach from the right",
    "go around from the left",
    "go around from the right",
    "stop",
)
"""Names of the abstract actions, by index."""


CONCRETE = 0
"""``kind`` of :class:`ConcreteActions` for :func:`decode_discrete`."""
ABSTRACT = 1
"""``kind`` of :class:`AbstractActions` for :func:`decode_discrete`."""
CONTINUOUS = 2
"""``kind`` of :class:`ContinuousActions` (decoded by :func:`decode_continuous`)."""

_PLAIN_INTEGERS = frozenset({int, np.int64, np.int32, np.int16, np.int8, np.uint8, np.uint16})
"""Integer scalar types whose every value is an integer action (``bool`` is not one)."""


class ActionType(ABC):
    """One way of turning agents' actions into velocities.

    ``kind`` (:data:`CONCRETE`, :data:`ABSTRACT` or :data:`CONTINUOUS`), ``table`` (the
    concrete headings' cosines and sines; empty otherwise) and ``coefficients`` (speed first)
    tell compiled code how to decode the actions (:func:`decode_discrete`,
    :func:`decode_continuous`), in an action type's own kernel or in a task's batched step.
    """

    name: str
    kind: int
    space: spaces.Space
    table: FloatArray = np.zeros((2, 0))
    coefficients: FloatArray

    def __init__(self, max_speed: float, params: ActionParams) -> None:
        self.max_speed = float(max_speed)
        self.params = params

    @abstractmethod
    def validate(self, agent: str, action: Any) -> Any:
        """Check one agent's action; return it in canonical form or raise ``ValueError``."""

    @abstractmethod
    def velocities(
        self, actions: list[Any], positions: FloatArray, reference: FloatArray
    ) -> FloatArray:
        """Velocities (k, 2) in m/s for canonical ``actions`` of k agents at ``positions``."""

    def batch(self, num_envs: int, agents: int) -> NDArray[Any]:
        """Zeroed actions of ``agents`` agents in ``num_envs`` sub-envs as batched rules take
        them: (B, A) int64 indices, or (B, A, 2) float64 moves for :data:`CONTINUOUS`."""
        if self.kind == CONTINUOUS:
            return np.zeros((num_envs, agents, 2))
        return np.zeros((num_envs, agents), dtype=np.int64)

    def _reject(self, agent: str, action: Any, why: str) -> ValueError:
        return ValueError(
            f"invalid action for agent {agent!r}: {action!r} ({why}); expected an element of "
            f"{self.space}"
        )


class _DiscreteActions(ActionType):
    """Discrete(n) actions: validation (an integer scalar in [0, n)) and decoding by the
    compiled :func:`decode_discrete`, configured by ``kind``, ``table`` and ``coefficients``."""

    n: int

    def velocities(
        self, actions: list[Any], positions: FloatArray, reference: FloatArray
    ) -> FloatArray:
        k = len(actions)
        # the kernel indexes without bounds checks
        if positions.shape != (k, 2) or reference.shape != (k, 2):
            raise ValueError(
                f"{k} actions need positions and reference points of shape ({k}, 2), got "
                f"{positions.shape} and {reference.shape}"
            )
        indices = np.array(actions) if k else np.zeros(0, dtype=np.int64)
        return _discrete_kernel(
            self.kind, indices, positions, reference, self.table, self.coefficients
        )

    def validate(self, agent: str, action: Any) -> int:
        if type(action) in _PLAIN_INTEGERS:  # the common case, checked first
            value = int(action)
            if 0 <= value < self.n:
                return value
        if isinstance(action, np.ndarray):
            if action.ndim != 0:
                raise self._reject(agent, action, f"shape {action.shape}, expected a scalar")
            action = action[()]
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise self._reject(agent, action, f"type {type(action).__name__}, expected an integer")
        value = int(action)
        if not 0 <= value < self.n:
            raise self._reject(agent, action, f"out of range [0, {self.n})")
        return value


class ContinuousActions(ActionType):
    """``Box(-1, 1, (2,))``: a velocity as a fraction of the herder's top speed.

    Finite values outside the box are clipped to it; the resulting vector is then scaled to
    ``max_speed`` with its norm capped at ``max_speed`` (so diagonal actions are not faster).
    """

    name = "continuous"
    kind = CONTINUOUS

    def __init__(self, max_speed: float, params: ActionParams) -> None:
        super().__init__(max_speed, params)
        self.space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.coefficients = np.array([self.max_speed, 0.0, 0.0, 0.0, 0.0])

    def validate(self, agent: str, action: Any) -> tuple[float, float]:
        try:
            array = np.asarray(action)
        except (TypeError, ValueError) as error:
            raise self._reject(agent, action, f"not array-like: {error}") from None
        if array.dtype.kind not in "fiu":
            raise self._reject(agent, action, f"dtype {array.dtype}, expected a real number dtype")
        if array.shape != (2,):
            raise self._reject(agent, action, f"shape {array.shape}, expected (2,)")
        x, y = (float(v) for v in array.tolist())  # plain floats: no numpy scalar overhead
        if not (math.isfinite(x) and math.isfinite(y)):
            raise self._reject(agent, action, "contains NaN or inf")
        return (min(max(x, -1.0), 1.0), min(max(y, -1.0), 1.0))

    def velocities(
        self, actions: list[Any], positions: FloatArray, reference: FloatArray
    ) -> FloatArray:
        moves = np.array(actions) if actions else np.zeros((0, 2))
        return _continuous_kernel(moves, self.max_speed)


class ConcreteActions(_DiscreteActions):
    """``Discrete(K + 1)``: K headings relative to the agent-to-reference bearing, then stop.

    Action ``k < K`` moves at top speed along the bearing rotated by ``2 pi k / K``
    counter-clockwise (k = 0 heads straight at the reference point); action ``K`` stops.
    """

    name = "concrete"
    kind = CONCRETE

    def __init__(self, max_speed: float, params: ActionParams) -> None:
        super().__init__(max_speed, params)
        self.n = params.concrete_headings + 1
        self.space = spaces.Discrete(self.n)
        k = np.arange(params.concrete_headings)
        angles = 2.0 * math.pi * k / params.concrete_headings
        # cosines and sines of the headings; the last column is "stop"
        self.table = np.array([[*np.cos(angles).tolist(), 0.0], [*np.sin(angles).tolist(), 0.0]])
        self.coefficients = np.array([self.max_speed, 0.0, 0.0, 0.0, 0.0])


class AbstractActions(_DiscreteActions):
    """``Discrete(6)``: the paper's sheepdog commands (table in the module docstring)."""

    name = "abstract"
    kind = ABSTRACT
    n = len(ABSTRACT_COMMANDS)

    def __init__(self, max_speed: float, params: ActionParams) -> None:
        super().__init__(max_speed, params)
        self.space = spaces.Discrete(self.n)
        self.coefficients = np.array(
            [
                self.max_speed,
                math.cos(params.approach_angle),
                math.sin(params.approach_angle),
                params.around_gain,
                params.around_radius,
            ]
        )


@njit(inline="always")
def decode_discrete(
    kind: int,
    a: int,
    x: float,
    y: float,
    rx: float,
    ry: float,
    table: FloatArray,
    coefficients: FloatArray,
    exact: bool,
) -> tuple[float, float]:  # pragma: no cover - compiled; pinned to a Python reference by a test
    """The velocity of discrete action ``a`` of an agent at (x, y) whose reference point is
    (rx, ry), for ``kind`` :data:`CONCRETE` or :data:`ABSTRACT` (an action type's ``kind``,
    ``table`` and ``coefficients``: speed, cos and sin of the approach angle, the "go around"
    gain g and radius r_c). Compiled code that decodes actions (the action types' kernels, a
    task's batched step) calls this one function, so all give the same bits.

    The bearing is the unit vector towards the reference point (zero if they coincide). With
    ``exact`` its length is taken with CPython's ``hypot``, bit for bit (the PettingZoo env:
    its trajectories are those of the Python reference); without, as ``sqrt(dx^2 + dy^2)``,
    about 40 ns faster and equal to rounding (the vector env's numba backend, which follows
    the PettingZoo env to rounding anyway).
    """
    dx = rx - x
    dy = ry - y
    dist = hypot(dx, dy) if exact else np.sqrt(dx * dx + dy * dy)
    if dist > 0.0:
        ux = dx / dist
        uy = dy / dist
    else:
        ux = 0.0
        uy = 0.0
        dist = 0.0
    speed = coefficients[0]
    if kind == CONCRETE:
        c = table[0, a]
        s = table[1, a]
        return (c * ux - s * uy) * speed, (s * ux + c * uy) * speed
    ca = coefficients[1]
    sa = coefficients[2]
    if a == 0:
        hx, hy = ux, uy
    elif a == 1:
        hx, hy = ca * ux - sa * uy, sa * ux + ca * uy
    elif a == 2:
        hx, hy = ca * ux + sa * uy, -sa * ux + ca * uy
    elif a == 3 or a == 4:
        gain = coefficients[3]
        radius = coefficients[4]
        pull = gain * (dist - radius) / radius
        side = 1.0 if a == 3 else -1.0  # +90 deg for left, -90 deg for right
        hx, hy = -side * uy + pull * ux, side * ux + pull * uy
    else:  # stop
        return 0.0, 0.0
    norm = hypot(hx, hy) if exact else np.sqrt(hx * hx + hy * hy)
    scale = speed / norm if norm > 0.0 else 0.0
    return hx * scale, hy * scale


@njit(inline="always")
def decode_continuous(
    x: float, y: float, speed: float
) -> tuple[float, float]:  # pragma: no cover - compiled; pinned to a Python reference by a test
    """The velocity of a canonical continuous action (x, y) (already clipped to the box):
    scaled to ``speed``, its norm capped at ``speed`` (class :class:`ContinuousActions`)."""
    d = max(math.sqrt(x * x + y * y), 1.0)
    return x / d * speed, y / d * speed


@njit(inline="always")
def decode_action(
    kind: int,
    index: int,
    move_x: float,
    move_y: float,
    x: float,
    y: float,
    rx: float,
    ry: float,
    table: FloatArray,
    coefficients: FloatArray,
    exact: bool,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """One agent's velocity for an action type of ``kind``: its continuous move
    (``move_x``, ``move_y``; :func:`decode_continuous`) or its discrete action ``index`` at
    (x, y) about the reference point (rx, ry) (:func:`decode_discrete`); the other pair is
    ignored. The one switch every batched step uses."""
    if kind == CONTINUOUS:
        return decode_continuous(move_x, move_y, coefficients[0])
    return decode_discrete(kind, index, x, y, rx, ry, table, coefficients, exact)


@njit
def _continuous_kernel(
    moves: FloatArray, speed: float
) -> FloatArray:  # pragma: no cover - compiled
    """Velocities (k, 2) of k agents' canonical continuous actions ``moves`` (k, 2)."""
    out = np.empty((moves.shape[0], 2))
    for i in range(moves.shape[0]):
        out[i, 0], out[i, 1] = decode_continuous(moves[i, 0], moves[i, 1], speed)
    return out


@njit
def _discrete_kernel(
    kind: int,
    actions: NDArray[np.int64],
    positions: FloatArray,
    reference: FloatArray,
    table: FloatArray,
    coefficients: FloatArray,
) -> FloatArray:  # pragma: no cover - compiled
    """Velocities (k, 2) of k agents' discrete actions, one compiled pass."""
    out = np.empty((actions.shape[0], 2))
    for i in range(actions.shape[0]):
        out[i, 0], out[i, 1] = decode_discrete(
            kind,
            actions[i],
            positions[i, 0],
            positions[i, 1],
            reference[i, 0],
            reference[i, 1],
            table,
            coefficients,
            True,
        )
    return out


_ACTION_TYPES: dict[str, type[ActionType]] = {
    "continuous": ContinuousActions,
    "concrete": ConcreteActions,
    "abstract": AbstractActions,
}


def make_action_type(name: str, max_speed: float, params: ActionParams) -> ActionType:
    """The action type called ``name`` ("continuous", "concrete" or "abstract")."""
    if name not in _ACTION_TYPES:
        raise ValueError(f"action_type={name!r} is invalid: expected one of {list(_ACTION_TYPES)}")
    return _ACTION_TYPES[name](max_speed, params)
