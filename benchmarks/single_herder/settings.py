"""Every parameter of a benchmark run, and the ``--set key=value`` overrides.

Keys are grouped: env keys go to ``herding_v0.parallel_env`` (any ``herd_marl.config`` field
plus ``num_sheep``, ``max_cycles``), learner keys to :class:`policies.QLearner`, ``grid_*``
keys to :class:`policies.GridRepresentation` and ``tree_*`` keys to
:class:`policies.TreeRepresentation`. An unknown key is rejected before any work.
"""

from __future__ import annotations

import ast
import inspect
from dataclasses import dataclass, field, fields
from typing import Any

from herd_marl.config import ActionParams, FlockParams, HerdingParams, WorldParams
from policies import GridRepresentation, TreeRepresentation

from .cases import EVAL_SETS

__all__ = ["Settings", "parse_overrides"]

_ENV_EXTRA = {"num_sheep": 5, "max_cycles": 400}
_LEARNER = {"alpha": 0.1, "gamma": 0.99, "epsilon": 0.1}
_TREE = {"max_nodes": 1023}
"""DESIGN.md's decided DTB defaults that differ from TreeRepresentation's: the node guard."""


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
    """Resolved parameters of a run (defaults from DESIGN.md, then the overrides)."""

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


def parse_overrides(items: list[str]) -> Settings:
    """Settings with ``key=value`` overrides applied; raises ``ValueError`` on a bad item."""
    settings = Settings()
    env_keys = _config_keys() | set(_ENV_EXTRA)
    grid_keys = {f"grid_{k}" for k in _init_defaults(GridRepresentation)}
    tree_keys = {f"tree_{k}" for k in _init_defaults(TreeRepresentation)}
    run_keys = {
        "eval_episodes",
        "checkpoint_every",
        "distill_episodes",
        "distill_validation_episodes",
        "distill_dagger_rounds",
    }
    valid = sorted(env_keys | set(_LEARNER) | grid_keys | tree_keys | run_keys | {"eval_set"})
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r} is invalid: expected key=value")
        value = _parse_value(text)
        if key in env_keys:
            settings.env[key] = value
        elif key in _LEARNER:
            settings.learner[key] = value
        elif key in grid_keys:
            settings.grid[key[len("grid_") :]] = value
        elif key in tree_keys:
            settings.tree[key[len("tree_") :]] = value
            settings.tree_overrides[key[len("tree_") :]] = value
        elif key == "eval_set":
            if text not in EVAL_SETS:
                raise ValueError(
                    f"--set eval_set={text} is invalid: expected one of {list(EVAL_SETS)}"
                )
            settings.eval_set = text
        elif key in run_keys:
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"--set {key}={text} is invalid: expected an integer >= 1")
            setattr(settings, key, value)
        else:
            raise ValueError(f"--set: unknown key {key!r}; valid keys: {', '.join(valid)}")
    return settings
