"""Strömbom et al.'s collect-and-drive shepherd for herding_v0, for one or several herders.

Strömbom, Mann, Wilson, Hailes, Morton, Sumpter and King (2014), "Solving the shepherding
problem: heuristics for herding autonomous, interacting agents", J. R. Soc. Interface 11:
20140719. Their shepherd switches between two modes every step:

- **drive** when the flock is cohesive, i.e. every sheep lies within ``f_N = r_a N^(2/3)`` of
  the flock's global centre of mass (GCM): head for the driving point ``P_d = GCM +
  r_a sqrt(N) unit(GCM - goal)``, behind the flock on the goal-to-GCM line;
- **collect** otherwise: head for the collecting point ``P_c = A_f + r_a unit(A_f - GCM)``, just
  behind the sheep ``A_f`` furthest from the GCM, so that it is pushed back toward the flock;
- and, in both modes, stand still while any sheep is within ``3 r_a`` (the shepherd does not
  run into the flock and split it).

The paper's units are agent displacements per step: sheep repel each other within
``r_a = 2`` and the shepherd moves 1.5 per step to a sheep's 1. Here ``r_a`` is the distance at
which eq. 2's attraction and repulsion between two sheep cancel (about 0.42 m for the default
flock, :func:`repulsion_distance`), so ``f_N``, ``P_d`` and ``P_c`` keep their size relative to
the flock, and the herder moves at its top speed, three times a sheep's. Target points are kept
inside the arena (the paper's field has no wall).

Where the sheep differ from Strömbom's: theirs move by a weighted sum of unit vectors
(repulsion from neighbours within ``r_a``, attraction to the centre of their ``n`` nearest
neighbours, repulsion from a shepherd within ``r_s = 65``, inertia and angular noise, at a fixed
speed); ours follow eq. 1-4: attraction and repulsion to every other sheep by distance, repulsion
from every herder falling off as ``1/d^2`` with no detection radius, repulsion from the wall, no
noise, and a speed cap rather than a fixed speed, so a flock that feels no herder comes to rest.

Several herders (the paper has one): the strays (sheep beyond ``f_N`` of the GCM), furthest
first, each take the nearest herder not yet taken, which collects that stray; the herders left
over drive, their driving points fanned over an arc behind the flock (``fan_angle`` apart, as
:class:`~policies.heuristic.DriveFromBehind` does). With one herder this is the paper's rule
(collect the furthest sheep while any strays). Nearest-herder assignment rather than fixed
sectors, because strays leave the flock on whichever side a herder pushed them from: with
sectors most herders would idle while one chased every stray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from herd_marl.config import FlockParams
from herd_marl.tasks._geometry import rotate, unit

__all__ = ["Strombom", "repulsion_distance"]

FloatArray = NDArray[np.float64]

DRIVE = "drive"
COLLECT = "collect"
STOP = "stop"


def repulsion_distance(params: FlockParams) -> float:
    """The distance (m) at which eq. 2's bracket ``K1 / (d + shift)^2 - K2 / d^2`` is zero:
    closer sheep repel, farther ones attract (Strömbom's ``r_a``).

    Solving ``K1 d^2 = K2 (d + shift)^2``: ``d = shift sqrt(K2) / (sqrt(K1) - sqrt(K2))``.

    Raises:
        ValueError: ``K1 <= K2``: the sheep repel at every distance, there is no such point.
    """
    a, b = math.sqrt(params.k1), math.sqrt(params.k2)
    if a <= b:
        raise ValueError(
            f"k1={params.k1} <= k2={params.k2}: the sheep repel each other at every distance, so "
            "Strombom's r_a (where attraction and repulsion cancel) does not exist"
        )
    return params.shift * b / (a - b)


@dataclass(frozen=True)
class Strombom:
    """Collect-and-drive herders (module docstring), continuous actions.

    Attributes:
        agent_distance: ``r_a`` (m); None takes :func:`policies.strombom.repulsion_distance` of
            the env's flock.
        stop_factor: the herder stands still while a sheep is within ``stop_factor * r_a``
            (3 in the paper).
        fan_angle: angular spacing of several herders' driving points about the GCM (rad).
        gain: proportional gain from distance-to-target (m) to speed (fraction of the top
            speed, capped at 1): the herder slows on arrival instead of overshooting.
    """

    agent_distance: float | None = None
    stop_factor: float = 3.0
    fan_angle: float = math.pi / 6
    gain: float = 2.0

    def plan(
        self,
        herders: FloatArray,
        sheep: FloatArray,
        goal: FloatArray,
        agent_distance: float,
        arena_radius: float = math.inf,
    ) -> tuple[list[str], FloatArray]:
        """Each herder's mode (``"drive"``, ``"collect"`` or ``"stop"``) and target point (M, 2)
        for herders (M, 2), sheep (N, 2), the goal (2,) and ``r_a``; targets are kept within
        ``arena_radius`` of the origin."""
        herders = np.asarray(herders, dtype=np.float64)
        sheep = np.asarray(sheep, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        n, m = len(sheep), len(herders)
        centre = sheep.mean(axis=0)  # the GCM
        from_centre = np.hypot(*(sheep - centre).T)
        limit = agent_distance * n ** (2 / 3)  # f_N
        strays = [int(k) for k in np.argsort(-from_centre, kind="stable") if from_centre[k] > limit]
        behind = unit(centre - goal)
        if not behind.any():
            behind = np.array([0.0, 1.0])
        targets = np.zeros((m, 2))
        modes = [DRIVE] * m
        free = list(range(m))
        for k in strays:  # the furthest stray first: it takes the nearest herder still free
            if not free:
                break
            i = min(free, key=lambda j: float(np.hypot(*(sheep[k] - herders[j]))))
            free.remove(i)
            modes[i] = COLLECT
            targets[i] = sheep[k] + agent_distance * unit(sheep[k] - centre)
        drivers = [i for i in range(m) if modes[i] == DRIVE]
        for rank, i in enumerate(drivers):
            offset = (rank - (len(drivers) - 1) / 2.0) * self.fan_angle
            targets[i] = centre + agent_distance * math.sqrt(n) * rotate(behind, offset)
        reach = np.hypot(*targets.T)
        outside = reach > arena_radius
        targets[outside] *= (arena_radius / reach[outside])[:, None]
        near = np.min(np.hypot(*(sheep[None] - herders[:, None]).transpose(2, 0, 1)), axis=1)
        stop = self.stop_factor * agent_distance
        modes = [STOP if d < stop else mode for mode, d in zip(modes, near, strict=True)]
        return modes, targets

    def actions_for(
        self,
        herders: FloatArray,
        sheep: FloatArray,
        goal: FloatArray,
        agent_distance: float,
        arena_radius: float = math.inf,
    ) -> FloatArray:
        """Continuous actions (M, 2) in [-1, 1]: toward each herder's target (:meth:`plan`),
        zero for herders that stop."""
        herders = np.asarray(herders, dtype=np.float64)
        modes, targets = self.plan(herders, sheep, goal, agent_distance, arena_radius)
        out = np.zeros((len(herders), 2))
        for i, mode in enumerate(modes):
            if mode == STOP:
                continue
            move = (targets[i] - herders[i]) * self.gain
            speed = float(np.hypot(*move))
            out[i] = move / speed if speed > 1.0 else move
        return np.clip(out, -1.0, 1.0)

    def task_actions(self, task: Any, herders: FloatArray, sheep: FloatArray) -> FloatArray:
        """Continuous actions (M, 2) for herders (M, 2) and sheep (N, 2) of a herding task's
        world (its goal, flock and arena): what :meth:`__call__` plays, usable on one sub-env of
        the vector env."""
        r_a = self.agent_distance or repulsion_distance(task.flock_params)
        limit = task.world_params.arena_radius - task.world_params.herder_radius
        return self.actions_for(herders, sheep, task.goal, r_a, limit)

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """The action dict for the live herders of a herding env (continuous action type)."""
        base = env.unwrapped
        task = base.task
        world = base.world
        actions = self.task_actions(task, world.herder_positions, world.sheep_positions)
        return {
            agent: actions[task.agent_body(agent)[1]].astype(np.float32) for agent in base.agents
        }
