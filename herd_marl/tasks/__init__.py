"""Tasks: one file per task on the shared world (see :mod:`herd_marl.tasks.base`)."""

from herd_marl.tasks.base import Outcome, Role, Task
from herd_marl.tasks.herding import HerdingTask

__all__ = ["HerdingTask", "Outcome", "Role", "Task"]
