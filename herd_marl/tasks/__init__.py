"""Tasks: one file per task on the shared world (see :mod:`herd_marl.tasks.base`)."""

from herd_marl.tasks.base import Outcome, Role, Task
from herd_marl.tasks.herding import HerdingTask
from herd_marl.tasks.hunting import HuntingTask
from herd_marl.tasks.tracking import TrackingTask

__all__ = ["HerdingTask", "HuntingTask", "Outcome", "Role", "Task", "TrackingTask"]
