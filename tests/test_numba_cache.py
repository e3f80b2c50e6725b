"""herd_marl's numba cache: an edited helper is never run from an older kernel, and compiling
never writes into the package."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import herd_marl
from herd_marl import _jit

# tracking's observation kernel inlines clip_row from tasks/_kernels.py, another file
PROBE = """
import numpy as np
from herd_marl.tasks.tracking import tracking_observation
out = np.zeros((1, 11))
one = np.array([[0.5, 0.0]])
tracking_observation(one, one, one, one, np.zeros((0, 2)), 0, 3.5, 0.0,
                      np.full(11, -9.0), np.full(11, 9.0), out)
print(out[0, 0])
"""


def _probe(root: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "NUMBA_CACHE_DIR": str(root / "cache")}
    done = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, cwd=root, check=True
    )
    return done.stdout.strip()


def test_an_edited_helper_in_another_file_recompiles_its_callers(tmp_path):
    package = tmp_path / "src" / "herd_marl"
    shutil.copytree(
        Path(herd_marl.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    assert _probe(tmp_path) == "0.5"  # compiles and caches
    assert list((tmp_path / "cache").rglob("*.nbi"))
    kernels = package / "tasks" / "_kernels.py"
    source = kernels.read_text()
    clip = "        row[c] = min(max(row[c], low[c]), high[c])"
    assert clip in source
    kernels.write_text(source.replace(clip, "        row[c] = 7.0"))
    assert _probe(tmp_path) == "7.0"  # not the cached kernel of the old helper
    assert not [p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")]


def test_kernels_are_cached_outside_the_package_and_stamped_with_every_source():
    from herd_marl.tasks.tracking import tracking_observation

    locator = tracking_observation._cache._impl.locator
    package = Path(herd_marl.__file__).resolve().parent
    assert _jit.CACHED
    assert not Path(locator.get_cache_path()).resolve().is_relative_to(package)
    assert locator.get_source_stamp() == _jit.package_digest()


def test_policies_kernels_are_stamped_with_both_packages_sources():
    """The lockstep loop calls the vector env's step kernel: an edit of herd_marl must
    recompile it as an edit of policies does."""
    import policies
    from policies.lockstep import _run

    locator = _run._cache._impl.locator
    roots = (Path(herd_marl.__file__).resolve().parent, Path(policies.__file__).resolve().parent)
    assert locator.get_source_stamp() == _jit._digest(roots)
    assert locator.get_source_stamp() != _jit.package_digest()
