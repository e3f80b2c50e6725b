"""The envs' vector envs as BenchMARL tasks, for BenchMARL's library-maintained learners.

BenchMARL (Bettini et al., 2024) builds an experiment from a *task*: a ``TaskClass``
(``benchmarl.environments.common``) that makes TorchRL envs and names their specs.
:class:`HerdMarlTaskClass` makes ``<env>.torchrl_env`` of the task it is named after
(``HerdMarlTask.HERDING``: ``herding_v0``, :mod:`herd_marl.wrappers.torchrl_vector`, one agent
group ``"herder"``; ``TRACKING``: ``tracking_v0``, group ``"tracker"``; ``HUNTING``:
``hunting_v0``, group ``"hunter"`` and, with ``learnable_prey=True``, ``"prey"``:
:mod:`herd_marl.wrappers.torchrl_tasks`): one batched vector env of ``num_envs`` sub-envs,
continuous actions (BenchMARL's ``prefer_continuous_actions``) or the 6 abstract actions, and,
with ``state=True`` in the config, the global state at the root, which BenchMARL's MAPPO gives
its centralised critic (without it, MAPPO's critic reads every agent's observation)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from herd_marl.wrappers.benchmarl_task import herding_task

    task = herding_task(num_herders=2, num_sheep=10, state=True)
    experiment = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=ExperimentConfig.get_from_yaml(),
    )
    experiment.run()

``tracking_task(num_trackers=2)`` and ``hunting_task(num_hunters=2, learnable_prey=True)`` are
the same for the follow-up tasks. The config holds the env's ``vector_env`` keyword arguments
(``num_herders``, ``num_sheep``, ``max_cycles``, ``backend``, ...), ``state`` and
``reward_scale`` (a factor on the rewards the learners see, every group's, through TorchRL's
``RewardScaling``; default 1); ``num_envs``, the action type and
the seed come from BenchMARL. BenchMARL's evaluation rollouts run on the same vector env
(``evaluation_episodes`` sub-envs), its ``create_json`` output is marl-eval's format.

Needs the ``benchmarl`` extra: ``pip install -e '.[benchmarl]'``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase, RewardScaling, Transform

from herd_marl.registry import discover

__all__ = [
    "HerdMarlTask",
    "HerdMarlTaskClass",
    "herding_task",
    "hunting_task",
    "tracking_task",
]

_ENVS = {registered.task_name: registered.module for registered in discover().values()}
"""The env module of each task of :class:`HerdMarlTask`, by member name (every env module
found by :func:`herd_marl.registry.discover`, so a new task's module is a task here too)."""

_RESERVED = ("num_envs", "action_type", "seed", "device")
"""Vector-env arguments BenchMARL sets itself, refused in a task config."""
_OWN = ("state", "reward_scale")
"""Config keys of the task itself (the rest go to ``herding_v0.vector_env``)."""


def _observations_without(env: EnvBase, entry: str) -> Composite:
    """The env's observation spec without every group's ``entry`` (``"info"`` or
    ``"observation"``) and the root ``"state"``: BenchMARL takes the observations, the infos
    and the state as three specs."""
    spec = env.full_observation_spec_unbatched.clone()
    for group in env.group_map:
        if entry in spec[group].keys():
            del spec[group, entry]
    if "state" in spec.keys():
        del spec["state"]
    return spec


class HerdMarlTaskClass(TaskClass):
    """BenchMARL's view of the ``torchrl_env`` of the task it is named after (module
    docstring)."""

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        config = dict(config or {})
        clash = sorted(set(config) & set(_RESERVED))
        if clash:
            raise ValueError(
                f"config keys {clash} are set by BenchMARL (num_envs, continuous actions, "
                "seed, device); leave them out of the task config"
            )
        scale = config.get("reward_scale", 1.0)
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not scale > 0:
            raise ValueError(f"reward_scale={scale!r} is not valid; expected a number > 0")
        super().__init__(name, config)

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        config = {k: v for k, v in self.config.items() if k not in _OWN}
        state = bool(self.config.get("state", False))
        action_type = "continuous" if continuous_actions else "abstract"
        module = _ENVS[self.name]
        return lambda: module.torchrl_env(
            num_envs=num_envs,
            device=device,
            state=state,
            action_type=action_type,
            seed=seed,
            **config,
        )

    def get_env_transforms(self, env: EnvBase) -> list[Transform]:
        scale = float(self.config.get("reward_scale", 1.0))
        if scale == 1.0:
            return []
        return [
            RewardScaling(
                loc=0.0, scale=scale, in_keys=[(group, "reward") for group in env.group_map]
            )
        ]

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return True

    def max_steps(self, env: EnvBase) -> int:
        return int(self.config.get("max_cycles", 400))

    def has_render(self, env: EnvBase) -> bool:
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return dict(env.group_map)

    def observation_spec(self, env: EnvBase) -> Composite:
        return _observations_without(env, "info")

    def info_spec(self, env: EnvBase) -> Composite | None:
        spec = _observations_without(env, "observation")
        return spec if any(spec[group].keys() for group in env.group_map) else None

    def state_spec(self, env: EnvBase) -> Composite | None:
        spec = env.full_observation_spec_unbatched
        if "state" not in spec.keys():
            return None
        return Composite({"state": spec["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "herd_marl"


class _HerdMarlTasks(Task):
    """The members' class: BenchMARL's task enum, its task class :class:`HerdMarlTaskClass`."""

    @staticmethod
    def associated_class() -> type[TaskClass]:
        return HerdMarlTaskClass


HerdMarlTask = _HerdMarlTasks("HerdMarlTask", list(_ENVS), module=__name__)  # type: ignore[call-overload]
"""The herd_marl tasks BenchMARL can run, one member per env module
(:attr:`herd_marl.registry.RegisteredEnv.task_name`): ``HERDING`` (herding_v0 on its vector
env), ``TRACKING`` (tracking_v0), ``HUNTING`` (hunting_v0), and a new task's module, found when
this module is imported."""


def herding_task(**config: Any) -> HerdMarlTaskClass:
    """The BenchMARL task of herding_v0 with ``config`` (vector-env keyword arguments,
    ``state`` and ``reward_scale``), e.g.
    ``herding_task(num_herders=2, num_sheep=30, state=True)``."""
    return HerdMarlTask.HERDING.get_task(config=config)  # type: ignore[return-value]


def tracking_task(**config: Any) -> HerdMarlTaskClass:
    """The BenchMARL task of tracking_v0 with ``config``, e.g. ``tracking_task(num_trackers=2)``."""
    return HerdMarlTask.TRACKING.get_task(config=config)  # type: ignore[return-value]


def hunting_task(**config: Any) -> HerdMarlTaskClass:
    """The BenchMARL task of hunting_v0 with ``config``, e.g.
    ``hunting_task(num_hunters=2, learnable_prey=True)`` (two agent groups)."""
    return HerdMarlTask.HUNTING.get_task(config=config)  # type: ignore[return-value]
