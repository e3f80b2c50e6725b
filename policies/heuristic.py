"""Scripted baselines that prove the tasks are solvable, one per task.

Each lives in its task file, next to the rules it plays (a new task brings its own, declared in
its env module's ``ENTRY``, see :mod:`herd_marl.registry`); this module re-exports them under
the names users import:

- :class:`DriveFromBehind` (herding, :mod:`herd_marl.tasks.herding`): a drive-from-behind
  herder for any number of herders. Each herder is given a driving point behind the flock on
  the goal-to-COM line (several herders fan out along an arc behind it) and steers to it, so
  the sheep's repulsion from the herder (eq. 3) pushes the flock toward the goal. A herder on
  the wrong side of the flock first goes around it at a safe radius instead of cutting through
  and scattering it.
- :class:`Strombom` (herding, :mod:`policies.strombom`): Strömbom et al.'s (2014)
  collect-and-drive shepherd, for any number of herders: drive from behind while the flock is
  cohesive, otherwise collect the sheep furthest from it.
- :class:`PursueAndSpread` (tracking, :mod:`herd_marl.tasks.tracking`): trackers that pursue
  the target's predicted position and spread around it.
- :class:`CutOffAgainstWall` (hunting, :mod:`herd_marl.tasks.hunting`): hunters that pick
  distinct prey and cut them off against the wall.

Every policy is a pure function of positions (usable without an env) plus a thin
``__call__(env)`` that reads the env's world and returns the env's action dict (continuous
action type).
"""

from herd_marl.tasks.herding import DriveFromBehind
from herd_marl.tasks.hunting import CutOffAgainstWall
from herd_marl.tasks.tracking import PursueAndSpread
from policies.strombom import Strombom

__all__ = ["CutOffAgainstWall", "DriveFromBehind", "PursueAndSpread", "Strombom"]
