"""Shared test setup: headless matplotlib, and numba's cache outside the package.

The tests (and the processes they start, which inherit the environment) cache compiled kernels
in a folder of the system's temp directory, not in the package nor in the user's cache. It can
stay between sessions: :mod:`herd_marl._jit` stamps every entry with all sources of the
package, so an edited source is never run from an older kernel.
"""

import os
import sys
import tempfile
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

NUMBA_CACHE = Path(tempfile.gettempdir()) / "herd_marl-tests-numba"
os.environ["NUMBA_CACHE_DIR"] = str(NUMBA_CACHE)
if "numba" in sys.modules:  # a plugin imported numba before this file: tell its config too
    sys.modules["numba"].config.CACHE_DIR = str(NUMBA_CACHE)


@pytest.fixture(autouse=True)
def _forked_pools(monkeypatch: pytest.MonkeyPatch) -> None:
    """Study pools fork (a worker sees what a test patched in), whatever start method an
    earlier test's imports chose process-wide (importing torchrl sets "spawn")."""
    from benchmarks import processes

    monkeypatch.setattr(processes, "POOL_START_METHOD", "fork")


SKIPPED_TO = os.environ.get("HERD_MARL_SKIPPED_TO")
"""If set, a file that receives the node id of every test (or test module) this run skipped,
one per line: CI's extras pass reruns exactly those once the optional extras are installed."""


def _record_skip(report: pytest.CollectReport | pytest.TestReport) -> None:
    if SKIPPED_TO and report.skipped:
        with open(SKIPPED_TO, "a") as f:
            f.write(report.nodeid + "\n")


def pytest_collectreport(report: pytest.CollectReport) -> None:
    """A module skipped at import (a module-level ``pytest.importorskip``)."""
    _record_skip(report)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """A test skipped in its setup or its call."""
    _record_skip(report)
