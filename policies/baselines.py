"""The scripted baseline of each env module: which policy of ``policies.heuristic`` drives it.

``python -m benchmarks.env_gifs`` records each env's docs GIF with them (the interactive mode,
``python -m herd_marl.play``, takes the same heuristics straight from each env's ``ENTRY``).
Every baseline acts through the continuous action type (``action_type="continuous"``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from herd_marl.registry import discover

__all__ = ["BASELINES", "baseline_for"]

BASELINES: dict[str, Callable[[], Callable[[Any], Mapping[str, Any]]]] = {
    name: env.entry.heuristic for name, env in discover().items() if env.entry.heuristic is not None
}
"""Env module name -> the baseline's class (called with no arguments: its defaults): the
``heuristic`` each env module declares in its ``ENTRY``, so a new env brings its own."""


def baseline_for(env_name: str) -> Callable[[Any], Mapping[str, Any]]:
    """A new instance of the baseline of env module ``env_name`` (e.g. ``"herding_v0"``).

    Raises:
        KeyError: no baseline is known for ``env_name`` (the message lists the known ones).
    """
    if env_name not in BASELINES:
        raise KeyError(f"no scripted baseline for {env_name!r}; known: {sorted(BASELINES)}")
    return BASELINES[env_name]()
