"""``njit`` for policies' kernels: herd_marl's cached numba decorator, with this package
registered so that the cache entries are stamped with both packages' sources.

The lockstep training loop calls the vector env's step kernel, so an edit of herd_marl must
recompile policies' kernels as an edit of policies does (see :mod:`herd_marl._jit`). Every
kernel module imports :func:`njit` from here, which registers the package first.
"""

from __future__ import annotations

from pathlib import Path

from herd_marl._jit import cache_sources_of, njit

__all__ = ["njit"]

cache_sources_of(Path(__file__).resolve().parent)
