"""Helpers for the tests that run the scripts of ``examples/`` (a folder of scripts, not a
package): import one as a module, or run one in a fresh interpreter with chosen modules
hidden, as if their optional extra were not installed."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_example(name: str) -> ModuleType:
    """Import ``examples/<name>.py`` as a module."""
    spec = importlib.util.spec_from_file_location(
        f"example_{name}", ROOT / "examples" / f"{name}.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their module through sys.modules
    spec.loader.exec_module(module)
    return module


def run_without(
    hidden: Sequence[str], argv: Sequence[str], cwd: Path, timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    """Run ``argv`` (a script path or ``-m module``, then its arguments) in a new interpreter
    in which importing any module of ``hidden`` raises ``ModuleNotFoundError``."""
    target, *rest = argv
    runner = "runpy.run_module" if target == "-m" else "runpy.run_path"
    if target == "-m":
        target, *rest = rest
    code = (
        "import runpy, sys\n"
        f"sys.modules.update(dict.fromkeys({list(hidden)!r}))\n"
        f"sys.argv = [{target!r}, *{list(rest)!r}]\n"
        f"{runner}({target!r}, run_name='__main__')\n"
    )
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )
