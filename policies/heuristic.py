"""Scripted baselines that prove the tasks are solvable.

Herding: :class:`DriveFromBehind`, a drive-from-behind herder for any number of herders with the
continuous action type. Each herder is given a driving point behind the flock on the goal-to-COM
line (several herders fan out along an arc behind it) and steers to it, so the sheep's repulsion
from the herder (eq. 3) pushes the flock toward the goal. A herder on the wrong side of the flock
first goes around it at a safe radius instead of cutting through and scattering it.

Tracking: :class:`PursueAndSpread`, trackers that pursue the target's predicted position and
spread around it. Hunting: :class:`CutOffAgainstWall`, hunters that pick distinct prey and cut
them off against the wall.

Every policy here is a pure function of positions (usable without an env) plus a thin
``__call__(env)`` that reads the env's world and returns the env's action dict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["CutOffAgainstWall", "DriveFromBehind", "PursueAndSpread"]

FloatArray = NDArray[np.float64]


def _unit(v: FloatArray) -> FloatArray:
    norm = float(np.hypot(v[0], v[1]))
    return v / norm if norm > 0.0 else np.zeros(2)


def _rotate(v: FloatArray, angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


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
        behind = _unit(centre - np.asarray(goal, dtype=np.float64))
        if not behind.any():
            behind = np.array([0.0, 1.0])
        m = herders.shape[0]
        out = np.zeros((m, 2))
        for i in range(m):
            offset = (i - (m - 1) / 2.0) * self.fan_angle
            direction = _rotate(behind, offset)
            target = centre + drive_radius * direction
            radial = herders[i] - centre
            distance = float(np.hypot(*radial))
            bearing = _unit(radial)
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
                out[i] = _unit(heading)
            else:
                error = target - herders[i]
                out[i] = error * self.gain
                speed = float(np.hypot(*out[i]))
                if speed > 1.0:
                    out[i] /= speed
        return np.clip(out, -1.0, 1.0)

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """The action dict for the live herders of a herding env (continuous action type)."""
        base = env.unwrapped
        world = base.world
        actions = self.actions_for(world.herder_positions, world.sheep_positions, base.task.goal)
        return {
            agent: actions[base.task.agent_body(agent)[1]].astype(np.float32)
            for agent in base.agents
        }


# --------------------------------------------------------------------------- tracking, hunting
# Baselines of tracking_v0 and hunting_v0 (herd_marl.tasks.tracking / .hunting), in the same
# form: a pure ``actions_for`` over positions plus ``__call__(env)`` for the continuous action
# type.


def _wrap(angle: FloatArray) -> FloatArray:
    """Angles wrapped into [-pi, pi) (radians)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


_LEAD_STEP = 0.1
"""Spacing of the look-ahead times a tracker tries when intercepting (s)."""


def _heading(angle: FloatArray | float) -> FloatArray:
    """Unit vectors (..., 2) at ``angle`` (radians)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _cap(velocity: FloatArray, max_speed: float) -> FloatArray:
    """Velocities (k, 2) with their norm capped at ``max_speed``."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    return velocity * np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))[:, None]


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
        slots = self._inside(predicted + self.standoff * _heading(inward + offsets), arena_radius)
        desired = _cap(velocity + self.gain * (slots - trackers), max_speed)
        along = float(target[0] * velocity[1] - target[1] * velocity[0])
        target_radius = float(np.hypot(*target))
        if (
            target_radius > arena_radius - self.wall_band
            and abs(along) / target_radius > self.intercept_speed
        ):
            omega = along / target_radius**2  # the target's angular speed about the centre (rad/s)
            leads = np.arange(1, round(self.max_lead / _LEAD_STEP) + 1) * _LEAD_STEP
            angle = math.atan2(target[1], target[0]) + omega * leads
            ahead = target_radius * _heading(angle)
            for i in np.flatnonzero(np.hypot(*(slots - trackers).T) > self.far).tolist():
                # the slot keeps its bearing from the inward direction (angle + pi)
                meet = self._inside(
                    ahead + self.standoff * _heading(angle + math.pi + offsets[i]), arena_radius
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
        bearings = _wrap(np.arctan2(relative[:, 1], relative[:, 0]) - inward)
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
        return _unit(aim - hunter)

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
