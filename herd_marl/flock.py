"""The sheep's potential field (paper eq. 1-4) and the pluggable sheep-behaviour protocol.

For sheep k (docs/design.md, "The flock model")::

    v_k = c1 - c2 - c3                                                        (eq. 1)
    c1  = sum_i [K1 / (|d_Ai| + shift)^2 - K2 / |d_Ai|^2] * unit(d_Ai)          (eq. 2)
    c2  = sum_j  K3 / |d_Hj|^2 * unit(d_Hj)                                     (eq. 3)
    c3  = K4 / |d_B|^2 * unit(d_B)                                              (eq. 4)

with ``d_Ai`` from sheep k to neighbour i, ``d_Hj`` from sheep k to herder j (summed over
herders) and ``d_B`` from sheep k to the nearest wall point, whose direction is the outward
radial ``unit(p_k)`` and whose length is the gap ``R - |p_k|``. The speed is then capped at
``v_m``. The bracket of eq. 2 vanishes at ~0.42 m for the paper's constants: closer sheep repel,
farther ones attract.

Coincident points never produce NaN: distances are floored at ``EPS`` before any division,
and the unit vector of a zero vector is defined as zero, so a neighbour (or herder) exactly on
top of a sheep contributes nothing (pymunk's contact solver separates overlapping bodies
anyway). A sheep at the centre feels no wall term (every wall point is equally far); a sheep
on or outside the wall is pushed inward with the gap floored at ``EPS``. The sum is finite, so
the speed cap maps it to a finite velocity.

:func:`potential_field` is the pure, batched numpy reference over arrays shaped
``(..., n, 2)``; :func:`potential_field_single` is a compiled (numba) kernel for one world that
the simulation uses every step and that a test pins to the reference.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from herd_marl._jit import njit
from herd_marl.config import FlockParams

__all__ = [
    "EPS",
    "LANES",
    "FieldConstants",
    "PotentialField",
    "SheepBehaviour",
    "cap_speed",
    "field_into",
    "field_lanes",
    "field_with",
    "potential_field",
    "potential_field_single",
]

EPS = 1e-6
"""Floor on every distance used as a divisor (m)."""

FloatArray = NDArray[np.float64]
_FLOAT64 = np.dtype(np.float64)


def _unit_and_norm(vectors: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors (zero for zero vectors) and their norms, over the last axis."""
    norm = np.sqrt(np.sum(vectors * vectors, axis=-1))
    safe = np.where(norm > 0.0, norm, 1.0)
    return vectors / safe[..., None], norm


def cap_speed(velocities: FloatArray, max_speed: float) -> FloatArray:
    """Scale every velocity whose norm exceeds ``max_speed`` down to it (over the last axis)."""
    speed = np.sqrt(np.sum(velocities * velocities, axis=-1))
    scale = np.where(speed > max_speed, max_speed / np.maximum(speed, EPS), 1.0)
    return velocities * scale[..., None]


def potential_field(
    sheep: FloatArray,
    herders: FloatArray,
    params: FlockParams,
    arena_radius: float,
) -> FloatArray:
    """Desired sheep velocities of eq. 1-4, capped at ``params.sheep_max_speed``.

    Args:
        sheep: positions, shape ``(..., n, 2)`` (m).
        herders: positions, shape ``(..., m, 2)`` (m); ``m`` may be 0.
        params: the field's gains and the speed cap.
        arena_radius: radius R of the circular wall centred at the origin (m).

    Returns:
        Velocities, shape ``(..., n, 2)`` (m/s), never NaN.
    """
    sheep = np.asarray(sheep, dtype=np.float64)
    herders = np.asarray(herders, dtype=np.float64)
    # eq. 2: d_Ai from sheep k (axis -3) to neighbour i (axis -2)
    d_a = sheep[..., None, :, :] - sheep[..., :, None, :]
    unit_a, dist_a = _unit_and_norm(d_a)
    dist_a = np.maximum(dist_a, EPS)
    bracket = params.k1 / (dist_a + params.shift) ** 2 - params.k2 / dist_a**2
    n = sheep.shape[-2]
    bracket = bracket * (1.0 - np.eye(n))  # i != k
    c1 = np.sum(bracket[..., None] * unit_a, axis=-2)
    # eq. 3: d_H from sheep k to each herder, summed over herders
    d_h = herders[..., None, :, :] - sheep[..., :, None, :]
    unit_h, dist_h = _unit_and_norm(d_h)
    c2 = np.sum((params.k3 / np.maximum(dist_h, EPS) ** 2)[..., None] * unit_h, axis=-2)
    # eq. 4: the nearest wall point lies along the outward radial
    unit_r, radius = _unit_and_norm(sheep)
    gap = np.maximum(arena_radius - radius, EPS)
    c3 = (params.k4 / gap**2)[..., None] * unit_r
    return cap_speed(c1 - c2 - c3, params.sheep_max_speed)


@njit(inline="always")
def _unit_norm(dx: float, dy: float) -> tuple[float, float, float]:  # pragma: no cover
    """Unit vector (zero for the zero vector) and norm of (dx, dy)."""
    d = np.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        return dx / d, dy / d, d
    return 0.0, 0.0, d


@njit(inline="always")
def field_into(
    sheep: FloatArray,
    herders: FloatArray,
    k1: float,
    k2: float,
    k3: float,
    k4: float,
    shift: float,
    max_speed: float,
    arena_radius: float,
    eps: float,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to potential_field by a test
    """Write eq. 1-4 for ``sheep`` (n, 2) into ``out`` (n, 2): the compiled field, callable
    from other compiled code (a task's batched step) with the same bits as
    :func:`potential_field_single`; the scalars are :attr:`PotentialField.kernel_args`.

    Each pair of sheep is evaluated once: the pair term seen from sheep i is exactly the
    negation of the one seen from sheep k (the offset flips sign, its norm and the bracket are
    the same floats), and visiting pairs (k, i > k) with k outer adds the terms of every sheep
    in neighbour index order, the order of eq. 2's sum, so halving the work changes no bit.
    """
    n = sheep.shape[0]
    m = herders.shape[0]
    for k in range(n):
        out[k, 0] = 0.0
        out[k, 1] = 0.0
    for k in range(n):  # eq. 2, pair by pair
        xk = sheep[k, 0]
        yk = sheep[k, 1]
        ax = out[k, 0]  # the terms of the pairs (j < k, k), added when j was visited
        ay = out[k, 1]
        for i in range(k + 1, n):
            ux, uy, d = _unit_norm(sheep[i, 0] - xk, sheep[i, 1] - yk)
            d = max(d, eps)
            t = d + shift
            b = k1 / (t * t) - k2 / (d * d)
            ax += b * ux
            ay += b * uy
            out[i, 0] -= b * ux
            out[i, 1] -= b * uy
        out[k, 0] = ax
        out[k, 1] = ay
    for k in range(n):
        xk = sheep[k, 0]
        yk = sheep[k, 1]
        vx = out[k, 0]
        vy = out[k, 1]
        for j in range(m):  # eq. 3, summed over herders
            ux, uy, d = _unit_norm(herders[j, 0] - xk, herders[j, 1] - yk)
            d = max(d, eps)
            c = k3 / (d * d)
            vx -= c * ux
            vy -= c * uy
        ux, uy, r = _unit_norm(xk, yk)  # eq. 4 along the outward radial
        gap = max(arena_radius - r, eps)
        c = k4 / (gap * gap)
        vx -= c * ux
        vy -= c * uy
        speed = np.sqrt(vx * vx + vy * vy)
        if speed > max_speed:
            s = max_speed / max(speed, eps)
            vx *= s
            vy *= s
        out[k, 0] = vx
        out[k, 1] = vy


@njit
def _field_kernel(
    sheep: FloatArray,
    herders: FloatArray,
    k1: float,
    k2: float,
    k3: float,
    k4: float,
    shift: float,
    max_speed: float,
    arena_radius: float,
    eps: float,
) -> FloatArray:  # pragma: no cover - compiled; pinned to potential_field by a test
    out = np.empty((sheep.shape[0], 2))
    field_into(sheep, herders, k1, k2, k3, k4, shift, max_speed, arena_radius, eps, out)
    return out


LANES = 8
"""Worlds per call of :func:`field_lanes`: one AVX-512 register of doubles, two AVX2 ones."""


@njit(error_model="numpy")
def _pair_terms(
    bodies: FloatArray,
    k: int,
    k1: float,
    k2: float,
    shift: float,
    eps: float,
    terms: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to potential_field by a test
    """``terms[:, i]`` = the eq. 2 term of the pair of sheep rows (k, i) seen from row k, for
    every sheep row i > k and world (innermost axis), with one division: ``[K1/(d+s)^2 -
    K2/d^2] (dx, dy)/d`` = ``(dx, dy) (K1 d^2 - K2 (d+s)^2) / ((d+s)^2 d^3)``, d floored at
    ``eps``."""
    for i in range(k + 1, bodies.shape[1]):
        for w in range(bodies.shape[2]):
            dx = bodies[0, i, w] - bodies[0, k, w]
            dy = bodies[1, i, w] - bodies[1, k, w]
            d = max(np.sqrt(dx * dx + dy * dy), eps)
            t2 = (d + shift) * (d + shift)
            d2 = d * d
            q = (k1 * d2 - k2 * t2) / (t2 * d2 * d)
            terms[0, i, w] = q * dx
            terms[1, i, w] = q * dy


@njit(error_model="numpy")
def _herders_wall_cap(
    bodies: FloatArray,
    m: int,
    k3: float,
    k4: float,
    max_speed: float,
    arena_radius: float,
    eps: float,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to potential_field by a test
    """Subtract eq. 3 and eq. 4 from the eq. 2 sums in the sheep rows of ``out``, one division
    per term, and cap the speed."""
    worlds = bodies.shape[2]
    for k in range(m, bodies.shape[1]):
        for j in range(m):  # eq. 3: K3 (dx, dy) / d^3
            for w in range(worlds):
                dx = bodies[0, j, w] - bodies[0, k, w]
                dy = bodies[1, j, w] - bodies[1, k, w]
                d = max(np.sqrt(dx * dx + dy * dy), eps)
                q = k3 / (d * d * d)
                out[0, k, w] -= q * dx
                out[1, k, w] -= q * dy
        for w in range(worlds):  # eq. 4: K4 (x, y) / (gap^2 r), then the cap
            x = bodies[0, k, w]
            y = bodies[1, k, w]
            r = np.sqrt(x * x + y * y)
            gap = max(arena_radius - r, eps)
            q = k4 / (gap * gap * max(r, eps))
            vx = out[0, k, w] - q * x
            vy = out[1, k, w] - q * y
            speed = np.sqrt(vx * vx + vy * vy)
            s = max_speed / max(speed, eps) if speed > max_speed else 1.0
            out[0, k, w] = vx * s
            out[1, k, w] = vy * s


@njit(error_model="numpy")
def field_lanes(
    bodies: FloatArray,
    m: int,
    k1: float,
    k2: float,
    k3: float,
    k4: float,
    shift: float,
    max_speed: float,
    arena_radius: float,
    eps: float,
    out: FloatArray,
    terms: FloatArray,
) -> None:  # pragma: no cover - compiled; pinned to potential_field by a test
    """Eq. 1-4 for several worlds at once, laid out world-innermost: ``bodies`` (2, M + N, W)
    holds the x and y of every body, herders in rows < ``m``, sheep after; the sheep's
    velocities go into the same rows of ``out`` (2, M + N, W) (its herder rows are left
    alone); ``terms`` (2, M + N, W) is scratch. W is usually :data:`LANES`.

    The vector env's field. With the worlds innermost every loop runs over W independent
    worlds, which the compiler turns into SIMD instructions (a division or square root of four
    or eight doubles at once), and each term is rearranged to one division (a pair's
    ``[K1/(d+s)^2 - K2/d^2] (dx, dy)/d`` becomes ``(dx, dy) (K1 d^2 - K2 (d+s)^2) /
    ((d+s)^2 d^3)``): together about twice as fast as :func:`field_into` per world. The
    rearrangement changes the last bits, so this is not bit-identical to :func:`field_into`
    (a test holds the two within 1e-12 m/s); below ``eps`` (1 um, far inside two bodies'
    radii, where contacts never let centres come) a term's direction shrinks linearly to zero
    instead of keeping unit length. Pairs are visited as in :func:`field_into`, once each.
    """
    n = bodies.shape[1]
    worlds = bodies.shape[2]
    for k in range(m, n):
        for w in range(worlds):
            out[0, k, w] = 0.0
            out[1, k, w] = 0.0
    for k in range(m, n):  # eq. 2
        _pair_terms(bodies, k, k1, k2, shift, eps, terms)
        for i in range(k + 1, n):
            for w in range(worlds):
                out[0, k, w] += terms[0, i, w]
                out[1, k, w] += terms[1, i, w]
                out[0, i, w] -= terms[0, i, w]
                out[1, i, w] -= terms[1, i, w]
    _herders_wall_cap(bodies, m, k3, k4, max_speed, arena_radius, eps, out)


class FieldConstants(NamedTuple):
    """The constants of eq. 1-4 as the compiled field takes them: a named bundle, so a kernel
    reads ``field.k3``, not ``field[2]``; in this order they are also the scalar arguments of
    :func:`field_into`, :func:`field_lanes` and :func:`_field_kernel` (``*field``)."""

    k1: float
    k2: float
    k3: float
    k4: float
    shift: float
    max_speed: float
    """The sheep's top speed v_m (m/s)."""
    arena_radius: float
    eps: float
    """The floor under distances that divide (m)."""


@njit(inline="always")
def field_with(
    sheep: FloatArray, herders: FloatArray, field: FieldConstants, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """:func:`field_into` with its scalars taken from one :class:`FieldConstants` bundle (what
    a task's compiled step holds)."""
    field_into(
        sheep,
        herders,
        field.k1,
        field.k2,
        field.k3,
        field.k4,
        field.shift,
        field.max_speed,
        field.arena_radius,
        field.eps,
        out,
    )


def _kernel_args(params: FlockParams, arena_radius: float) -> FieldConstants:
    """The scalar arguments of :func:`_field_kernel` after the two position arrays."""
    return FieldConstants(
        params.k1,
        params.k2,
        params.k3,
        params.k4,
        params.shift,
        params.sheep_max_speed,
        float(arena_radius),
        EPS,
    )


def _as_float64(points: FloatArray) -> FloatArray:
    return points if points.dtype is _FLOAT64 else np.asarray(points, dtype=np.float64)


def potential_field_single(
    sheep: FloatArray, herders: FloatArray, params: FlockParams, arena_radius: float
) -> FloatArray:
    """Compiled eq. 1-4 for one world: ``sheep`` (n, 2), ``herders`` (m, 2) -> (n, 2) m/s.

    Identical (to rounding) to :func:`potential_field` on unbatched input; about 50x faster
    for 10 sheep, which is what lets one env step stay in the tens of microseconds.
    """
    return _field_kernel(
        _as_float64(sheep), _as_float64(herders), *_kernel_args(params, arena_radius)
    )


@runtime_checkable
class SheepBehaviour(Protocol):
    """How scripted sheep choose their desired velocity each control step.

    A behaviour is called with the sheep positions and velocities ``(n, 2)``, the positions of
    the bodies they react to ("herders": herders, trackers or hunters) ``(m, 2)`` and the env's
    Generator (the only source of randomness allowed), and returns velocities ``(n, 2)`` in m/s.
    """

    def __call__(
        self,
        sheep: FloatArray,
        sheep_velocities: FloatArray,
        herders: FloatArray,
        rng: np.random.Generator,
    ) -> FloatArray: ...


class PotentialField:
    """The paper's flock (eq. 1-4) as a :class:`SheepBehaviour`; deterministic, ignores rng."""

    def __init__(self, params: FlockParams, arena_radius: float) -> None:
        self._params = params
        self._arena_radius = float(arena_radius)
        self._args = _kernel_args(params, self._arena_radius)  # read once, not every step

    @property
    def params(self) -> FlockParams:
        """The field's gains and speed cap (read-only: make a new field to change them)."""
        return self._params

    @property
    def arena_radius(self) -> float:
        """Radius R of the wall the field repels from (m; read-only)."""
        return self._arena_radius

    @property
    def kernel_args(self) -> FieldConstants:
        """The scalars :func:`field_into` takes after the two position arrays, by name."""
        return self._args

    def __call__(
        self,
        sheep: FloatArray,
        sheep_velocities: FloatArray,
        herders: FloatArray,
        rng: np.random.Generator,
    ) -> FloatArray:
        return _field_kernel(_as_float64(sheep), _as_float64(herders), *self._args)
