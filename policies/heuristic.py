"""Scripted baselines that prove the tasks are solvable.

Herding: :class:`DriveFromBehind`, a drive-from-behind herder for any number of herders with the
continuous action type. Each herder is given a driving point behind the flock on the goal-to-COM
line (several herders fan out along an arc behind it) and steers to it, so the sheep's repulsion
from the herder (eq. 3) pushes the flock toward the goal. A herder on the wrong side of the flock
first goes around it at a safe radius instead of cutting through and scattering it.

Every policy here is a pure function of positions (usable without an env) plus a thin
``__call__(env)`` that reads the env's world and returns the env's action dict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["DriveFromBehind"]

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
