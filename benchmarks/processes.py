"""One run per folder, and no worker outliving its run: for every benchmark.

Two things can make a job write the same trial rows twice: a second run on the same ``--out``
while the first is still running, and pool workers that keep training after their main process
was killed (a restart then replays the trials they also write). So:

- :class:`RunLock` is an exclusive lock on ``<out>/run.lock``, held for the whole run and
  removed when the run ends (normally or by an exception). The lock is the operating system's
  (``fcntl.flock`` on POSIX, ``msvcrt.locking`` on Windows), so it is released when its holder
  dies, however it dies: a lock file left by a killed process is simply taken over. The file
  names the holder's pid, so a refused run can say who holds the folder.
- :func:`hold` is how a benchmark's command takes it: the folder (or, for a benchmark that
  writes one file, ``<file>.lock`` beside that file) is created and held for the ``with``
  block, and a busy one ends the command at once with exit status 2 and the holder's name.
- :func:`run_each` and :func:`run_all` run a study's independent parts (cells, seeds, jobs):
  here, in a local process pool, or as Ray tasks on a cluster (``--ray-address``); a part is a
  function of its spec alone, so the three give the same results.
- :func:`end_with_parent` is the pool's initializer: on Linux the worker asks the kernel for
  SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and on every platform a daemon
  thread checks every half second that the parent is alive and ends the worker if not.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from types import TracebackType
from typing import IO, TypeVar

__all__ = [
    "LOCK_NAME",
    "RunLock",
    "RunLockedError",
    "add_parallel_arguments",
    "end_with_parent",
    "hold",
    "run_all",
    "run_each",
]

S = TypeVar("S")
R = TypeVar("R")

LOCK_NAME = "run.lock"
_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
_PARENT_POLL_SECONDS = 0.5


class RunLockedError(RuntimeError):
    """Another live process holds the run folder."""


def _try_lock(handle: IO[str]) -> bool:
    """Take the OS lock on ``handle`` without waiting; False if another process holds it."""
    if os.name == "nt":  # pragma: no cover - Windows
        import msvcrt

        try:
            msvcrt.locking(handle.fileno(), msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    import fcntl

    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


class RunLock:
    """Exclusive use of a run folder by this process (and the workers it starts).

    Use as a context manager; entering raises :class:`RunLockedError`, naming the holder, when
    another live process holds ``folder``. Leaving removes the lock file, while still holding
    its lock, so no run finds a lock file after a finished run. Removing a file that another
    run may have just opened would let the two lock two different files; so a run that gets
    the lock checks that the file it locked is still the one at the path, and if it was removed
    meanwhile, opens and locks the new one (or is refused, if a third run holds that).

    Args:
        folder: the run folder (``--out``); it must exist.
        name: the lock file's name in ``folder``.
    """

    def __init__(self, folder: Path, name: str = LOCK_NAME) -> None:
        self.path = Path(folder) / name
        self._handle: IO[str] | None = None

    def __enter__(self) -> RunLock:
        while True:
            handle = self.path.open("a+")
            if not _try_lock(handle):
                handle.seek(0)
                holder = handle.read().strip() or "an unknown process"
                handle.close()
                raise RunLockedError(
                    f"{self.path.parent} is in use by another run ({holder}); wait until it "
                    "ends or choose another --out"
                )
            if _is_at(handle, self.path):
                break
            handle.close()  # the run that held it removed it on leaving: lock the new file
        handle.seek(0)
        handle.truncate()
        started = time.strftime("%Y-%m-%d %H:%M:%S")
        handle.write(
            json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": started})
        )
        handle.flush()
        self._handle = handle
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        if self._handle is None:
            return
        handle, self._handle = self._handle, None
        if os.name == "nt":  # pragma: no cover - Windows
            # an open file cannot be removed there: release, then remove unless another run
            # has opened it meanwhile (then it stays, and that run locks it)
            handle.close()
            with contextlib.suppress(OSError):
                self.path.unlink()
            return
        try:
            self.path.unlink(missing_ok=True)  # while locked: a run that opened it retries
        finally:
            handle.close()  # closing releases the OS lock


@contextlib.contextmanager
def hold(out: Path | str, file: bool = False) -> Iterator[Path]:
    """Hold the run folder ``out`` (created if missing) for the ``with`` block; with ``file``,
    ``out`` is the one file a benchmark writes, and ``<out>.lock`` beside it is held instead.
    Another live run holding it ends this command before any work: ``error: ...`` naming the
    holder on stderr, exit status 2 (``SystemExit``)."""
    out = Path(out)
    folder, name = (out.parent, f"{out.name}.lock") if file else (out, LOCK_NAME)
    folder.mkdir(parents=True, exist_ok=True)
    lock = RunLock(folder, name)
    try:
        lock.__enter__()
    except RunLockedError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    try:
        yield out
    finally:
        lock.__exit__(None, None, None)


def _is_at(handle: IO[str], path: Path) -> bool:
    """Whether ``handle`` is the file now at ``path`` (not one removed since it was opened)."""
    try:
        here = os.stat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(handle.fileno())
    return (mine.st_dev, mine.st_ino) == (here.st_dev, here.st_ino)


def _parent_alive(parent: int) -> bool:
    """Whether the process that started this worker still runs."""
    if os.name == "posix":
        return os.getppid() == parent  # an orphan is re-parented (to init or a subreaper)
    process = multiprocessing.parent_process()  # pragma: no cover - Windows
    return process is None or process.is_alive()  # pragma: no cover


def _watch_parent(parent: int) -> None:
    while _parent_alive(parent):
        time.sleep(_PARENT_POLL_SECONDS)
    os._exit(1)  # the run is gone: stop writing into its folder at once


def end_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when process ``parent`` (the run) dies.

    ``parent`` is the run's pid, passed in by the run (``os.getppid()`` in the worker could
    already name a new parent if the run died during start-up).
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    if not _parent_alive(parent):
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


POOL_START_METHOD: str | None = None
"""The local pool's multiprocessing start method; None: the process-wide default (which some
libraries change on import: torchrl sets ``"spawn"``). The tests set ``"fork"``, so that a pool
worker sees the stand-ins they patch in."""


def run_each(
    work: Callable[[S], R], specs: Sequence[S], workers: int = 1, ray_address: str | None = None
) -> Iterator[tuple[int, R]]:
    """``(i, work(specs[i]))`` for every spec, as each finishes (so a study can write every
    result the moment it exists): as Ray tasks on the cluster at ``ray_address`` (``"auto"``:
    the one this machine has joined; ``"local"``: a new one on this machine), else in a pool of
    ``workers`` local processes (which end with this one), else here, in order."""
    if not specs:
        return
    if ray_address is not None:
        yield from _on_ray(work, specs, ray_address)
        return
    if workers <= 1 or len(specs) <= 1:
        for i, spec in enumerate(specs):
            yield i, work(spec)
        return
    with ProcessPoolExecutor(
        max_workers=min(workers, len(specs)),
        mp_context=multiprocessing.get_context(POOL_START_METHOD),
        initializer=end_with_parent,
        initargs=(os.getpid(),),
    ) as pool:
        futures = {pool.submit(work, spec): i for i, spec in enumerate(specs)}
        for future in as_completed(futures):
            yield futures[future], future.result()


def run_all(
    work: Callable[[S], R], specs: Sequence[S], workers: int = 1, ray_address: str | None = None
) -> list[R]:
    """``[work(spec) for spec in specs]``, the parts run as :func:`run_each` runs them."""
    results: dict[int, R] = dict(run_each(work, specs, workers, ray_address))
    return [results[i] for i in range(len(specs))]


def _on_ray(work: Callable[[S], R], specs: Sequence[S], address: str) -> Iterator[tuple[int, R]]:
    """:func:`run_each` on a Ray cluster (connected here, and left, unless already connected)."""
    try:
        import ray
    except ImportError as error:
        raise SystemExit(
            "--ray-address needs Ray: pip install -e '.[ray]' (or '.[rllib]')"
        ) from error
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address)
    try:
        remote = ray.remote(work)
        pending = {remote.remote(spec): i for i, spec in enumerate(specs)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            yield pending.pop(ready[0]), ray.get(ready[0])
    finally:
        if started_here:
            ray.shutdown()


def add_parallel_arguments(parser: argparse.ArgumentParser, parts: str) -> None:
    """Add a study's ``--workers`` (default 1) and ``--ray-address`` (default None), which
    :func:`run_each` takes, ``parts`` naming what runs at once ("cells", "comparisons")."""
    parser.add_argument(
        "--workers",
        type=_positive,
        default=1,
        help=f"{parts} run at once in local processes (an integer >= 1)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        help=f"run the {parts} as Ray tasks on this cluster ('auto': the one this machine has "
        "joined; 'local': a new one here); None: --workers local processes",
    )


def _positive(text: str) -> int:
    """An integer >= 1, for argparse (which names the flag in its error)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not valid; expected an integer >= 1")
    return value
