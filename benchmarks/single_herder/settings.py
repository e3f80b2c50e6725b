"""Every parameter of a benchmark run, and the ``--set key=value`` overrides.

Keys are grouped: env keys go to ``herding_v0.parallel_env`` (any ``herd_marl.config`` field
plus ``num_sheep``, ``max_cycles``), learner keys to :class:`policies.QLearner`, ``grid_*``
keys to :class:`policies.GridRepresentation` and ``tree_*`` keys to
:class:`policies.TreeRepresentation`. An unknown key, or a value the env, learner or
representation rejects, is reported with its key before any work (:func:`check_settings`), for
every key whatever the methods of the run.
"""

from __future__ import annotations

import ast
import inspect
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from herd_marl.config import ActionParams, FlockParams, WorldParams
from herd_marl.envs import herding_v0
from herd_marl.tasks.herding import HerdingParams
from policies import GridRepresentation, QLearner, TreeRepresentation

from .cases import EVAL_SETS

__all__ = ["Settings", "check_settings", "parse_overrides"]

_ENV_EXTRA = {"num_sheep": 5, "max_cycles": 400}
_LEARNER = {"alpha": 0.1, "gamma": 0.99, "epsilon": 0.1}
_TREE = {"max_nodes": 1023}
"""The decided DTB defaults (docs/design.md, "Decided defaults") that differ from
TreeRepresentation's: the node guard."""


def _init_defaults(cls: type) -> dict[str, Any]:
    return {
        name: p.default
        for name, p in inspect.signature(cls.__init__).parameters.items()
        if name not in ("self", "seed") and p.default is not inspect.Parameter.empty
    }


def _config_keys() -> set[str]:
    return {
        f.name
        for cls in (WorldParams, FlockParams, ActionParams, HerdingParams)
        for f in fields(cls)
    }


@dataclass
class Settings:
    """Resolved parameters of a run (the decided defaults of docs/design.md, then the overrides)."""

    env: dict[str, Any] = field(default_factory=lambda: dict(_ENV_EXTRA))
    learner: dict[str, Any] = field(default_factory=lambda: dict(_LEARNER))
    grid: dict[str, Any] = field(default_factory=dict)
    tree: dict[str, Any] = field(default_factory=lambda: dict(_TREE))
    tree_overrides: dict[str, Any] = field(default_factory=dict)
    """The ``tree_*`` keys given with ``--set``: they win over a method's own options."""
    eval_episodes: int = 500
    checkpoint_every: int = 500
    distill_episodes: int = 300
    """``AA:distilled``: constrained starts whose rollouts give the labelled points."""
    distill_validation_episodes: int = 200
    """``AA:distilled``: validation starts of each kind on which the tree sizes compete."""
    distill_dagger_rounds: int = 3
    """``AA:distilled``: DAgger rounds after the teacher's own rollouts."""
    eval_set: str = "held_out"
    """Where the learned policies are evaluated: ``"held_out"`` (the reported numbers) or
    ``"validation"`` (other fixed starts, for choosing parameters without looking at the
    held-out ones; see :mod:`benchmarks.single_herder.cases`)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data for config.json (every default made explicit)."""
        grid_defaults = _init_defaults(GridRepresentation)
        tree_defaults = _init_defaults(TreeRepresentation)
        return {
            "env": self.env,
            "learner": self.learner,
            "grid": {**grid_defaults, **self.grid},
            "tree": {**tree_defaults, **self.tree},
            "tree_overrides": dict(self.tree_overrides),
            "eval_episodes": self.eval_episodes,
            "checkpoint_every": self.checkpoint_every,
            "distill_episodes": self.distill_episodes,
            "distill_validation_episodes": self.distill_validation_episodes,
            "distill_dagger_rounds": self.distill_dagger_rounds,
            "eval_set": self.eval_set,
        }


def _parse_value(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def _valid_keys() -> dict[str, str]:
    """Every ``--set`` key and its group: env, learner, grid, tree or run."""
    groups = dict.fromkeys(_config_keys() | set(_ENV_EXTRA), "env")
    groups |= dict.fromkeys(_LEARNER, "learner")
    groups |= {f"grid_{k}": "grid" for k in _init_defaults(GridRepresentation)}
    groups |= {f"tree_{k}": "tree" for k in _init_defaults(TreeRepresentation)}
    groups |= dict.fromkeys(
        (
            "eval_episodes",
            "checkpoint_every",
            "eval_set",
            "distill_episodes",
            "distill_validation_episodes",
            "distill_dagger_rounds",
        ),
        "run",
    )
    return groups


def parse_overrides(items: list[str]) -> Settings:
    """Settings with ``key=value`` overrides applied; raises ``ValueError`` on a bad item.

    Only the syntax, the key and the run keys are checked here; :func:`check_settings` builds
    the env, learner and representations to check every value.
    """
    settings = Settings()
    groups = _valid_keys()
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r} is invalid: expected key=value")
        group = groups.get(key)
        if group is None:
            raise ValueError(f"--set: unknown key {key!r}; valid keys: {', '.join(sorted(groups))}")
        value = _parse_value(text)
        if group == "env":
            settings.env[key] = value
        elif group == "learner":
            settings.learner[key] = value
        elif group == "grid":
            settings.grid[key[len("grid_") :]] = value
        elif group == "tree":
            settings.tree[key[len("tree_") :]] = value
            settings.tree_overrides[key[len("tree_") :]] = value
        elif key == "eval_set":
            if text not in EVAL_SETS:
                raise ValueError(
                    f"--set eval_set={text} is invalid: expected one of {list(EVAL_SETS)}"
                )
            settings.eval_set = text
        else:
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"--set {key}={text} is invalid: expected an integer >= 1")
            setattr(settings, key, value)
    return settings


def _build(group: str, values: dict[str, Any], action_type: str) -> None:
    """Build what a run builds from ``values`` of ``group`` (raises on a bad value)."""
    if group == "env":
        herding_v0.parallel_env(action_type=action_type, **values)
    elif group == "grid":
        GridRepresentation(**values)
    elif group == "tree":
        TreeRepresentation(seed=0, **values)
    else:
        QLearner(GridRepresentation(), 6, seed=0, **values)


def check_settings(items: list[str], action_types: Sequence[str] = ("abstract",)) -> Settings:
    """Parse ``items`` and check every value before any work, whatever the methods.

    Each override is first built alone on top of the defaults (the env with every action type
    in ``action_types``, the learner, the grid and the tree, even when no method of the run
    uses a grid or a tree), so a bad value is reported with its key; then each group is built
    with all its overrides together, for constraints between keys. Raises ``ValueError``.
    """
    settings = parse_overrides(items)
    groups = _valid_keys()
    resolved = {"env": settings.env, "learner": settings.learner}
    resolved |= {"grid": settings.grid, "tree": settings.tree}
    for item in items:
        key, _, text = item.partition("=")
        group = groups[key]
        if group == "run":
            continue
        name = key.split("_", 1)[1] if group in ("grid", "tree") else key
        value = _parse_value(text)
        alone = dict(_TREE) if group == "tree" else {}
        alone[name] = value
        for action_type in action_types if group == "env" else action_types[:1]:
            try:
                _build(group, alone, action_type)
            except (ValueError, TypeError) as error:
                read_as = (
                    f" (read as the text {value!r}: numbers, True, False, None and tuples are "
                    "read as Python literals)"
                    if isinstance(value, str)
                    else ""
                )
                raise ValueError(f"--set {key}={text} is invalid{read_as}: {error}") from error
    for group, values in resolved.items():
        keys = [item.partition("=")[0] for item in items if groups[item.partition("=")[0]] == group]
        for action_type in action_types if group == "env" else action_types[:1]:
            try:
                _build(group, values, action_type)
            except (ValueError, TypeError) as error:
                raise ValueError(
                    f"--set {', '.join(keys) or '(defaults)'} are invalid together: {error}"
                ) from error
    return settings
