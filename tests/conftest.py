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

matplotlib.use("Agg")

NUMBA_CACHE = Path(tempfile.gettempdir()) / "herd_marl-tests-numba"
os.environ["NUMBA_CACHE_DIR"] = str(NUMBA_CACHE)
if "numba" in sys.modules:  # a plugin imported numba before this file: tell its config too
    sys.modules["numba"].config.CACHE_DIR = str(NUMBA_CACHE)
