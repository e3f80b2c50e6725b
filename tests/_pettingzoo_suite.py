"""PettingZoo's own test suite, run the same way on each of our env modules.

The task test files (herding in ``test_env_api.py``, ``test_tracking.py``, ``test_hunting.py``)
call these with their module and keyword arguments, so every env is held to the same checks:
PettingZoo's AEC and parallel API tests, its seed tests, the state test and the render test.
"""

from __future__ import annotations

import contextlib
import functools
import warnings
from collections.abc import Iterator, Mapping
from types import ModuleType
from typing import Any

from pettingzoo.test import (
    api_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)
from pettingzoo.test.state_test import state_test
from pettingzoo.utils.conversions import parallel_to_aec

__all__ = [
    "api_suite",
    "pettingzoo_suite",
    "quiet_suite_warnings",
    "seed_suite",
    "state_and_render_suite",
]


@contextlib.contextmanager
def quiet_suite_warnings(*messages: str) -> Iterator[None]:
    """Ignore the warning our envs give for PettingZoo's test reset options, and ``messages``.

    PettingZoo's tests pass ``reset(options={"options": 1})`` and our envs warn about unknown
    option keys; ``messages`` are further regexes of warnings a test file expects by design.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"reset\(options=\.\.\.\) ignores")
        for message in messages:
            warnings.filterwarnings("ignore", message=message)
        yield


def api_suite(module: ModuleType, kwargs: Mapping[str, Any], num_cycles: int) -> None:
    """PettingZoo's API test on the AEC view and its parallel API test, ``num_cycles`` each."""
    api_test(parallel_to_aec(module.parallel_env(**kwargs)), num_cycles=num_cycles)
    parallel_api_test(module.parallel_env(**kwargs), num_cycles=num_cycles)


def seed_suite(module: ModuleType, kwargs: Mapping[str, Any], num_cycles: int) -> None:
    """PettingZoo's seed tests on the AEC ``env`` and on ``parallel_env``, ``num_cycles`` each."""
    seed_test(functools.partial(module.env, **kwargs), num_cycles=num_cycles)
    parallel_seed_test(functools.partial(module.parallel_env, **kwargs), num_cycles=num_cycles)


def state_and_render_suite(module: ModuleType, kwargs: Mapping[str, Any]) -> None:
    """PettingZoo's state test (AEC and parallel) and its render test."""
    state_test(module.env(**kwargs), module.parallel_env(**kwargs))
    render_test(functools.partial(module.env, **kwargs))


def pettingzoo_suite(
    module: ModuleType, kwargs: Mapping[str, Any], api_cycles: int, seed_cycles: int
) -> None:
    """The whole suite in one test: API, seed, state and render tests, in that order."""
    api_suite(module, kwargs, api_cycles)
    seed_suite(module, kwargs, seed_cycles)
    state_and_render_suite(module, kwargs)
