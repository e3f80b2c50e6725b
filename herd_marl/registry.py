"""Discovery of the env modules, and what each declares for the tests and the benchmarks.

A task is two files: its task file ``herd_marl/tasks/<task>.py`` (the rules as a
:class:`~herd_marl.tasks.base.Task`, its parameter dataclass, its scripted heuristic) and its
version module ``herd_marl/envs/<task>_v<k>.py`` (``parallel_env``, ``env``, ``raw_env``, the
specification as docstring, and an :class:`EnvEntry` named ``ENTRY``). Every module of
``herd_marl.envs`` whose name does not start with ``_`` is found with ``pkgutil``
(:func:`discover`), so no list of envs is kept anywhere: the all-env tests, the golden digests,
the tasks benchmark (``benchmarks.tasks``), the memory-growth figure of
``benchmarks.throughput``, the Gymnasium ids (:func:`register_gymnasium`) and the BenchMARL tasks
(:mod:`herd_marl.wrappers.benchmarl_task`) read the entries and cover a new module without an
edit.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType, ModuleType
from typing import TYPE_CHECKING, Any, Literal, Protocol

if TYPE_CHECKING:
    from herd_marl.env import HerdMarlEnv
    from herd_marl.tasks.base import Task

__all__ = [
    "ENV_PACKAGE",
    "Clip",
    "EnvEntry",
    "Heuristic",
    "Metric",
    "RegisteredEnv",
    "TaskBenchmark",
    "discover",
    "find",
    "first_info_with",
    "module_names",
    "register_gymnasium",
]

ENV_PACKAGE = "herd_marl.envs"
"""The package whose public modules are the envs."""


class Heuristic(Protocol):
    """A scripted policy: ``policy(env)`` returns one action per live agent it drives, for the
    continuous action type."""

    def __call__(self, env: Any) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Metric:
    """One number per episode that ``benchmarks.tasks`` reports for a task.

    Attributes:
        key: the name of the value in the episode records and table rows.
        read: the value from the first possible agent's infos after its last step of the
            episode and the env (e.g. its ``dt``); None where it is undefined for that episode.
        column: its table heading (tasks with several metrics get a column per metric).
        summary: ``"mean"``: mean, 95% CI and range over the episodes with a value;
            ``"share"``: the fraction of episodes where it is true.
        panel: title of its panel in the figure after the env's name; None: not drawn.
        bounded: the value lies in [0, 1], and its panel shows all of that range.
    """

    key: str
    read: Callable[[Mapping[str, Any], HerdMarlEnv], Any]
    column: str
    summary: Literal["mean", "share"] = "mean"
    panel: str | None = None
    bounded: bool = False


@dataclass(frozen=True)
class TaskBenchmark:
    """How ``benchmarks.tasks`` (random vs heuristic for M = 1, 2, 3) runs and reports a task.

    Attributes:
        title: what the task's table shows, after the env's name.
        metrics: the per-episode numbers, in table order; one metric makes a table of policies
            by team size, several make a row per (policy, M) with a column per metric.
        arguments: ``parallel_env`` arguments besides the team size and action type.
        ends_early: when an episode ends before ``max_cycles``, for the caption ("every prey is
            caught"); empty if it never does.
        note: a sentence for the caption about the metrics, empty if none is needed.
    """

    title: str
    metrics: tuple[Metric, ...]
    arguments: Mapping[str, Any] = field(default_factory=dict)
    ends_early: str = ""
    note: str = ""

    def __post_init__(self) -> None:
        if not self.metrics:
            raise ValueError("a TaskBenchmark needs at least one Metric")
        object.__setattr__(self, "arguments", MappingProxyType(dict(self.arguments)))


Infos = Mapping[str, Mapping[str, Any]]


def _no_outcome(infos: Infos) -> str:
    return ""


@dataclass(frozen=True)
class Clip:
    """The episode an env's docs GIF shows (``python -m benchmarks.env_gifs``): its
    ``parallel_env`` keywords, reset seed and step limit, and ``outcome(infos)``, the header's
    text on how the episode stands after a step (none by default)."""

    kwargs: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    max_steps: int = 200
    outcome: Callable[[Infos], str] = _no_outcome


def first_info_with(infos: Infos, key: str) -> Mapping[str, Any] | None:
    """The first agent's info that has ``key`` (None if no agent's has): what a clip's
    ``outcome`` reads."""
    return next((info for info in infos.values() if key in info), None)


@dataclass(frozen=True)
class EnvEntry:
    """What a version module declares about its env, as its ``ENTRY``.

    Attributes:
        task: the task class the module's ``parallel_env`` runs.
        params: the task's parameter dataclass (every field is a ``parallel_env`` keyword).
        team_argument: the ``parallel_env`` argument that sets the number of learnable agents
            of the main role (``"num_herders"``); benchmarks vary it, tests overfill it.
        heuristic: the task's scripted baseline, called with no arguments for its defaults;
            None if it has none (then it cannot declare a ``benchmark``).
        variants: ``parallel_env`` arguments beyond the defaults that every all-env check and
            golden digest also covers (the defaults always are): the roles, groups and sizes
            the defaults leave out.
        memory: configurations of the memory-growth figure of ``benchmarks.throughput``, by a
            label shown after the env's name (``""`` for none): small ones that reach every
            group, role, contact and removal of bodies.
        benchmark: how ``benchmarks.tasks`` runs the task; None leaves it out (herding_v0 has
            benchmarks of its own).
        order: position among the envs wherever they are listed (tables, figures): by order,
            then by name.
        clip: the episode of the env's docs GIF (:class:`Clip`; the defaults if not given).
    """

    task: type[Task]
    params: type
    team_argument: str
    heuristic: Callable[[], Heuristic] | None = None
    variants: tuple[Mapping[str, Any], ...] = ()
    memory: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: {"": {}})
    benchmark: TaskBenchmark | None = None
    order: int = 100
    clip: Clip = field(default_factory=Clip)

    def __post_init__(self) -> None:
        if self.benchmark is not None and self.heuristic is None:
            raise ValueError("an EnvEntry with a benchmark needs a heuristic to compare against")
        if any(not variant for variant in self.variants):
            raise ValueError("EnvEntry.variants lists arguments beyond the defaults: drop {}")


@dataclass(frozen=True)
class RegisteredEnv:
    """A discovered env: its module name, the module and the module's :class:`EnvEntry`."""

    name: str
    module: ModuleType
    entry: EnvEntry

    def parallel_env(self, **kwargs: Any) -> HerdMarlEnv:
        """``module.parallel_env(**kwargs)``."""
        return self.module.parallel_env(**kwargs)  # type: ignore[no-any-return]

    @property
    def gymnasium_id(self) -> str:
        """The id of its one-agent Gymnasium env: ``herd_marl/Single<Task>-v<k>`` for the module
        ``<task>_v<k>`` (``herding_v0``: ``herd_marl/SingleHerding-v0``)."""
        stem, _, version = self.name.rpartition("_v")
        title = "".join(part.capitalize() for part in stem.split("_"))
        return f"herd_marl/Single{title}-v{version}"

    @property
    def task_name(self) -> str:
        """Its member of the BenchMARL task enum: the task's name in capitals for a ``_v0``
        module (``HERDING``), the module's name in capitals for a later version
        (``HUNTING_V1``)."""
        stem, _, version = self.name.rpartition("_v")
        return (stem if version == "0" else self.name).upper()


def module_names(path: Iterable[str]) -> list[str]:
    """The public modules (names not starting with ``_``) in the package folders ``path``,
    sorted."""
    names = {info.name for info in pkgutil.iter_modules(path)}
    return sorted(name for name in names if not name.startswith("_"))


def discover() -> dict[str, RegisteredEnv]:
    """Every env module of :data:`ENV_PACKAGE` with its entry, by name, in (order, name) order.

    Found anew on every call (``pkgutil`` over the package's ``__path__``; imports are cached),
    so a module added to the package's folders later is found too.

    Raises:
        TypeError: a module has no ``parallel_env`` or no ``ENTRY`` of type :class:`EnvEntry`.
    """
    package = importlib.import_module(ENV_PACKAGE)
    found = []
    for name in module_names(package.__path__):
        module = importlib.import_module(f"{ENV_PACKAGE}.{name}")
        entry = getattr(module, "ENTRY", None)
        if not callable(getattr(module, "parallel_env", None)) or not isinstance(entry, EnvEntry):
            raise TypeError(
                f"{module.__name__} is public in {ENV_PACKAGE}, so it must define "
                "parallel_env() and ENTRY = herd_marl.registry.EnvEntry(...) (see "
                "herd_marl.registry); rename it with a leading '_' if it is not an env"
            )
        found.append(RegisteredEnv(name, module, entry))
    found.sort(key=lambda env: (env.entry.order, env.name))
    return {env.name: env for env in found}


def find(name: str) -> RegisteredEnv:
    """The discovered env module called ``name`` (``"herding_v0"``).

    Raises:
        ValueError: no env module has that name; the message lists those that do.
    """
    found = discover()
    if name not in found:
        raise ValueError(f"env_module={name!r} is not an env module: expected one of {list(found)}")
    return found[name]


def register_gymnasium() -> list[str]:
    """Register every discovered env's one-agent Gymnasium env under its
    :attr:`RegisteredEnv.gymnasium_id` (``gymnasium.make``: one env on its PettingZoo env;
    ``gymnasium.make_vec``: a batch on its vector env; episodes of 400 steps), skipping ids
    already registered; returns the ids. Importing :mod:`herd_marl` calls it; call it again
    after adding an env module at run time."""
    import gymnasium

    ids = []
    for registered in discover().values():
        ids.append(registered.gymnasium_id)
        if registered.gymnasium_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=registered.gymnasium_id,
            entry_point="herd_marl.wrappers.single_agent:SingleAgentEnv",
            vector_entry_point="herd_marl.wrappers.vector:SingleAgentVectorEnv",
            max_episode_steps=400,
            kwargs={"env_module": registered.name},
        )
    return ids
