"""The notice that the vector env's kernels are compiling: logged once, before numba really
compiles a kernel of a noticed module, and not when the kernel loads from a warm cache.

A tiny kernel in a temporary folder (registered with ``cache_sources_of``, so it is cached as
herd_marl's kernels are) stands in for the vector env's, whose compilation takes 30-60 s;
each run is a new interpreter with its own ``NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from herd_marl import _jit

ROOT = Path(__file__).resolve().parents[1]
NOTICE = "compiling the tiny kernels"
KERNELS = "from herd_marl._jit import njit\n\n\n@njit\ndef add(a, b):\n    return a + b\n"
RUN = f"""
import sys
from herd_marl import _jit

folder = sys.argv[1]
_jit.cache_sources_of(folder)
_jit.notice_compiles(["tiny_kernels"], {NOTICE!r})
sys.path.insert(0, folder)
import tiny_kernels

print(tiny_kernels.add(1, 2), flush=True)
print(tiny_kernels.add(1.5, 2.0), flush=True)  # a second signature: compiled, no new notice
"""


def _run(folder: Path, cache: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", RUN, str(folder)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
        timeout=300,
        check=True,
    )


def test_the_notice_is_logged_when_compiling_and_not_from_a_warm_cache(tmp_path):
    folder, cache = tmp_path / "kernels", tmp_path / "cache"
    folder.mkdir()
    (folder / "tiny_kernels.py").write_text(KERNELS)
    cold = _run(folder, cache)
    assert cold.stdout.split() == ["3", "3.5"]
    assert cold.stderr.count(NOTICE) == 1, cold.stderr  # once, for two compilations
    assert _jit.VECTOR_NOTICE not in cold.stderr  # only the noticed modules' own
    assert list((cache / "herd_marl").rglob("*.nbi"))  # compiled into the cache
    warm = _run(folder, cache)
    assert warm.stdout.split() == ["3", "3.5"]
    assert NOTICE not in warm.stderr, warm.stderr  # loaded, not compiled


def test_the_vector_env_modules_carry_the_notice():
    assert set(_jit.VECTOR_MODULES) <= set(_jit._NOTICES.notices)
    assert all(_jit._NOTICES.notices[m] == _jit.VECTOR_NOTICE for m in _jit.VECTOR_MODULES)
    assert "on first use this takes 30-60 s" in _jit.VECTOR_NOTICE
    assert ("cached afterwards" in _jit.VECTOR_NOTICE) == _jit.CACHED
    for name in _jit.VECTOR_MODULES:  # the names are the kernels' real modules
        assert (ROOT / Path(*name.split("."))).with_suffix(".py").exists(), name


def test_bad_notices_are_refused():
    with pytest.raises(TypeError, match="sequence of module names, got the string 'abc'"):
        _jit.notice_compiles("abc", "text")
    with pytest.raises(ValueError, match="notice must be a non-empty message"):
        _jit.notice_compiles(["abc"], "")
