"""Shared test setup: headless matplotlib, and no stale compiled kernels.

Numba's on-disk cache of a kernel is invalidated only by edits of the kernel's own file, not of
the compiled helpers it inlines from other files (``_pymath.hypot``, ``actions.decode_discrete``,
``flock.field_into``, ``features.com_xy``, ``tasks/_kernels.py``). So that the tests never run
a kernel compiled from an older helper, the package's cache files are deleted whenever any of
its sources changed since the last test session (a stamp of their contents is kept beside them).
"""

import hashlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")


def _drop_stale_numba_caches() -> None:
    package = Path(__file__).resolve().parents[1] / "herd_marl"
    sources = sorted(package.rglob("*.py"))
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    stamp = package / "__pycache__" / "numba-sources.sha256"
    if stamp.exists() and stamp.read_text() == digest.hexdigest():
        return
    try:
        for cached in [*package.rglob("*.nbi"), *package.rglob("*.nbc")]:
            cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: its caches were built from its own sources
        pass


_drop_stale_numba_caches()
