"""``njit``: numba's decorator for every compiled kernel of herd_marl, with a cache that cannot
go stale.

Numba's own on-disk cache (``cache=True``) checks only the source file of the cached function,
but a kernel also contains the compiled code of every jitted helper it calls or inlines from
other files (``_pymath.hypot``, ``actions.decode_discrete``, ``flock.field_into``,
``features.com_xy``, ``tasks/_kernels.py``): after an edit of such a helper numba would load
the old kernel. Here every herd_marl kernel's cache entry is stamped with one SHA-256 of all
Python sources of the package, so an edit of any of them recompiles every kernel on first use
(and only then: an installed, unedited package compiles once).

The cache lives outside the package: in ``NUMBA_CACHE_DIR`` when it is set (the tests set
it), else in numba's user-wide cache folder (``~/.cache/numba`` on Linux). Where numba's cache
machinery is not as expected (other numba versions), kernels are compiled without a cache.

Another package whose kernels call herd_marl's (``policies``: the lockstep training loop calls
the vector env's step) registers its folder with :func:`cache_sources_of` and decorates them
with this :func:`njit`: their entries are stamped with the sources of herd_marl and of that
package, so an edit of either recompiles them.

Compiling the vector env's kernels takes 30-60 s, once per edit of the sources: the README's
vector snippet (one action type, one batch size) takes 28 s from an empty cache on this
project's 2-core machine, against 1.1 s once cached (``python -m benchmarks.first_use``). So
that a first ``herding_v0.vector_env`` does not look hung, the first real compilation of a
kernel of one of :data:`VECTOR_MODULES` in a process logs :data:`VECTOR_NOTICE` (a warning of the
``herd_marl`` logger: on stderr unless logging is configured otherwise), before it compiles.
It is told by numba's ``numba:compile`` event, which numba sends only when it compiles, not
when it loads a kernel from the cache: with a warm cache nothing is logged.
:func:`notice_compiles` adds such a notice for other modules.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numba
from numba.core import caching, event

__all__ = [
    "CACHED",
    "VECTOR_MODULES",
    "VECTOR_NOTICE",
    "bound",
    "cache_sources_of",
    "njit",
    "njit_batched",
    "notice_compiles",
    "package_digest",
]

_PACKAGE = Path(__file__).resolve().parent


_OTHERS: list[Path] = []
"""Folders of other packages whose kernels use this cache (:func:`cache_sources_of`)."""


@cache
def _digest(roots: tuple[Path, ...]) -> str:
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()


def package_digest() -> str:
    """SHA-256 of every ``*.py`` file of the package (relative paths and contents): the source
    stamp of every cached kernel."""
    return _digest((_PACKAGE,))


def cache_sources_of(folder: str | Path) -> None:
    """Cache the kernels defined under ``folder`` (another package, decorated with
    :func:`njit`) here too, stamped with herd_marl's sources and the folder's."""
    root = Path(folder).resolve()
    if root not in _OTHERS:
        _OTHERS.append(root)


def _stamp(py_file: str) -> str | None:
    """The source stamp of a kernel defined in ``py_file``; None if it is not ours."""
    path = Path(py_file).resolve()
    if path.is_relative_to(_PACKAGE):
        return package_digest()
    for root in _OTHERS:
        if path.is_relative_to(root):
            return _digest((_PACKAGE, root))
    return None


def _cache_root() -> str:
    """``NUMBA_CACHE_DIR`` if set, else numba's user-wide cache folder."""
    if numba.config.CACHE_DIR:
        return str(numba.config.CACHE_DIR)
    from numba.misc.appdirs import AppDirs

    return str(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def _make_locator() -> type | None:
    """The cache locator class for herd_marl's kernels, or None if numba's differ."""
    base = getattr(caching, "_CacheLocator", None)
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if base is None or impl is None or not isinstance(impl._locator_classes, list):
        return None

    class PackageSourcesLocator(base):  # type: ignore[misc, valid-type]
        """Locates the cache of a herd_marl kernel (or a registered package's) outside the
        package and stamps it with the digest of its sources."""

        def __init__(self, py_func: Callable[..., Any], py_file: str, stamp: str) -> None:
            self._lineno = py_func.__code__.co_firstlineno
            self._stamp = stamp
            # one folder per source folder (named by its path, as numba does), so that two
            # checkouts of the package do not overwrite each other's entries
            subpath = self.get_suitable_cache_subpath(py_file)
            self._cache_path = os.path.join(_cache_root(), "herd_marl", subpath)

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self) -> str:
            return self._stamp

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func: Callable[..., Any], py_file: str) -> Any:
            stamp = _stamp(py_file)
            if stamp is None:
                return None  # not ours: numba's own locators decide
            locator = cls(py_func, py_file, stamp)
            locator.ensure_cache_path()  # the root was found writable at import
            return locator

    try:  # a cache folder we cannot write to: no cache (numba would fall back into the tree)
        root = os.path.join(_cache_root(), "herd_marl")
        os.makedirs(root, exist_ok=True)
        tempfile.TemporaryFile(dir=root).close()
    except OSError:
        return None
    impl._locator_classes.insert(0, PackageSourcesLocator)
    return PackageSourcesLocator


_LOCATOR = _make_locator()
CACHED = _LOCATOR is not None
"""True if herd_marl's kernels are cached (stamped with :func:`package_digest`)."""


VECTOR_MODULES = ("herd_marl.vector_env", "herd_marl.vector_starts")
"""The modules of the vector env's kernels (its step and score kernels, its start sampler);
the lockstep loop of ``policies`` compiles the step kernel as its callee, so it is noticed too."""

VECTOR_NOTICE = (
    "herd_marl: compiling the vector env's numba kernels; on first use this takes 30-60 s "
    "(about 30 s for one action type on a 2-core machine), "
    + (
        f"and they are cached afterwards (in {os.path.join(_cache_root(), 'herd_marl')}; only "
        "an edit of herd_marl's sources compiles them again)"
        if CACHED
        else "in every new process (numba's on-disk cache is not usable here)"
    )
)
"""What :func:`notice_compiles` logs for :data:`VECTOR_MODULES` (module docstring)."""

_LOG = logging.getLogger("herd_marl")


class _CompileNotices(event.Listener):
    """Listener of numba's ``numba:compile`` events: logs the notice of a kernel's module the
    first time a kernel of that module really compiles, before it compiles (once per notice)."""

    def __init__(self) -> None:
        super().__init__()
        self.notices: dict[str, str] = {}
        """Module name -> notice."""
        self.logged: set[str] = set()

    def on_start(self, fired: Any) -> None:
        """A compilation starts: log its module's notice if this is the first."""
        func = getattr(fired.data.get("dispatcher"), "py_func", None)
        notice = self.notices.get(getattr(func, "__module__", None) or "")
        if notice is not None and notice not in self.logged:
            self.logged.add(notice)
            _LOG.warning(notice)

    def on_end(self, fired: Any) -> None:
        """Nothing to do when a compilation ends."""


_NOTICES = _CompileNotices()
event.register("numba:compile", _NOTICES)


def notice_compiles(modules: Sequence[str], notice: str) -> None:
    """Log ``notice`` (a warning of the ``herd_marl`` logger) once per process, the first time
    a kernel defined in one of ``modules`` (module names, as ``__name__``) really compiles:
    not when numba loads it from its cache."""
    if isinstance(modules, str):
        raise TypeError(f"modules must be a sequence of module names, got the string {modules!r}")
    if not notice:
        raise ValueError("notice must be a non-empty message")
    _NOTICES.notices.update(dict.fromkeys(modules, notice))


notice_compiles(VECTOR_MODULES, VECTOR_NOTICE)


def njit(*args: Any, **kwargs: Any) -> Any:
    """``numba.njit`` with the package's cache (:data:`CACHED`); takes numba's options, except
    ``cache``, which this module decides."""
    if "cache" in kwargs:
        raise TypeError("njit() decides the cache itself; do not pass cache=")
    return numba.njit(*args, cache=CACHED, **kwargs)


def njit_batched(func: Callable[..., Any]) -> tuple[Any, Any]:
    """``func`` (a loop over envs written with ``numba.prange``) compiled twice: serially and
    with ``parallel=True`` over all cores.

    One source serves every batch size: a single env (B = 1) calls the serial build, which has
    no thread start-up cost (a parallel launch costs microseconds, a fifth of a whole env step),
    and a vector env of many sub-envs calls the parallel one. The parallel build compiles a copy
    of the function under another qualified name, because numba's cache index tells entries
    apart by signature, not by compile flags: both builds then have cache entries of their own.
    """
    import types

    twin = types.FunctionType(
        func.__code__, func.__globals__, func.__name__, func.__defaults__, func.__closure__
    )
    twin.__qualname__ = func.__qualname__ + "__parallel"
    twin.__doc__ = func.__doc__
    twin.__module__ = func.__module__
    return njit(func), njit(parallel=True)(twin)


def bound(dispatcher: Any, *args: Any) -> Callable[..., Any]:
    """The compiled function ``dispatcher`` runs for arguments of the types of ``args``
    (compiled or loaded from the cache now), to be called without numba's dispatch.

    A call through the dispatcher first types every argument (a named bundle costs about a
    microsecond) and looks the signature up; where a kernel runs once per step of one env with
    the same arrays every time (the PettingZoo env), that is a large part of the step. The
    returned function skips it, so every later call must pass arguments of exactly these types
    (the same arrays, or arrays of the same dtype, dimensions and layout): it does not check.
    """
    signature = tuple(dispatcher.typeof_pyval(value) for value in args)
    dispatcher.compile(signature)
    return dispatcher.overloads[signature].entry_point  # type: ignore[no-any-return]
