"""A benchmark's outputs: checks of the paths it is given, made before any work, the rows it
appended to a JSON-lines file before a kill, and wall time summed over its invocations.

A benchmark that has run for minutes must not die at its first write because ``--out`` names an
existing file (a raw ``FileExistsError``) or sits below one; these return the reason instead, for
the command line to report at once.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any

__all__ = [
    "SummedSeconds",
    "append_row",
    "finished_rows",
    "unusable_file",
    "unusable_folder",
    "write_result",
]


class SummedSeconds:
    """Wall time summed over a run's invocations, in the JSON file ``path`` under ``key``.

    Used as a context manager around the timed work: the file holds the earlier invocations'
    sum plus this one's seconds so far, rewritten (atomically) every ``every`` seconds by a
    background thread and once more on exit, so an invocation killed at any moment loses at
    most ``every`` seconds of the sum, never all of it. ``fields`` are the file's other
    entries, kept from an existing file, which ``read`` reads (and may refuse, naming the
    damage). ``seconds`` is this invocation's time, after exit.
    """

    def __init__(
        self,
        path: Path,
        key: str,
        fields: Mapping[str, Any],
        every: float = 1.0,
        read: Callable[[Path], Mapping[str, Any]] = lambda path: json.loads(path.read_text()),
    ) -> None:
        self.path, self.key, self.every = path, key, every
        self._data: dict[str, Any] = {**fields, key: 0.0}
        if path.exists():
            self._data.update(read(path))
        self._before = float(self._data[key])
        self._started = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._tick, daemon=True)
        self.seconds = 0.0

    def __enter__(self) -> SummedSeconds:
        self._started = time.perf_counter()
        self._write()
        self._thread.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._stop.set()
        self._thread.join()
        self.seconds = time.perf_counter() - self._started
        self._write(self.seconds)

    @property
    def total(self) -> float:
        """The sum over the invocations, this one included (final after exit)."""
        return float(self._data[self.key])

    def _tick(self) -> None:
        while not self._stop.wait(self.every):
            self._write()

    def _write(self, seconds: float | None = None) -> None:
        """Write the sum with this invocation's ``seconds`` (None: its time so far)."""
        if seconds is None:
            seconds = time.perf_counter() - self._started
        self._data[self.key] = self._before + seconds
        tmp = self.path.with_name(f"{self.path.name}.{threading.get_ident()}.tmp")
        tmp.write_text(json.dumps(self._data, indent=1))
        os.replace(tmp, self.path)


def append_row(file: IO[str], row: Mapping[str, Any]) -> None:
    """Append ``row`` to an open JSON-lines file as one line of strict JSON (a NaN or infinity,
    which strict readers reject, is written as ``null``), flushed to disk before returning, so
    a kill afterwards never loses it."""
    file.write(json.dumps(_nulls(row), allow_nan=False) + "\n")
    file.flush()
    os.fsync(file.fileno())


def finished_rows(path: Path, nan_keys: Collection[str] = ()) -> list[dict[str, Any]]:
    """The rows of the JSON-lines file ``path`` (none if it does not exist), which a benchmark
    appends one finished part at a time (:func:`append_row`): a last line cut short by a kill
    is dropped from the file, so its part runs again; a bad line before it still raises. A
    ``null`` under one of ``nan_keys`` (at any depth, or in a list there) is read back as the
    NaN it was written from."""
    if not path.exists():
        return []
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    rows = []
    for i, line in enumerate(lines):
        try:
            rows.append(_nans(json.loads(line), frozenset(nan_keys)))
        except json.JSONDecodeError:
            if i < len(lines) - 1:
                raise
            path.write_text("".join(f"{kept}\n" for kept in lines[:-1]))
    return rows


def _nulls(value: Any) -> Any:
    """``value`` with every non-finite float, in dicts and lists at any depth, as None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _nulls(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_nulls(v) for v in value]
    return value


def _nans(value: Any, keys: frozenset[str], here: bool = False) -> Any:
    """``value`` with None as NaN wherever it sits under one of ``keys`` (``here``: it does)."""
    if value is None and here:
        return math.nan
    if isinstance(value, dict):
        return {k: _nans(v, keys, k in keys) for k, v in value.items()}
    if isinstance(value, list):
        return [_nans(v, keys, here) for v in value]
    return value


def unusable_folder(path: Path) -> str | None:
    """Why ``path`` cannot be, or become, an output folder; None if it can."""
    existing = next((p for p in (path, *path.parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        return f"{existing} is a file; expected a folder (a new one, or an earlier run's)"
    return None


def unusable_file(path: Path) -> str | None:
    """Why ``path`` cannot be written as an output file; None if it can."""
    if path.is_dir():
        return f"{path} is a folder; expected a file path"
    return unusable_folder(path.parent)


def write_result(
    out: Path, result: Mapping[str, Any], table: str, docs: str | Path | None, name: str
) -> None:
    """Write a one-file study's outputs: ``result`` as the JSON file ``out``, its Markdown
    ``table`` beside it (``out`` with ``.md``) and, with ``docs``, as ``docs/<name>``."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    out.with_suffix(".md").write_text(table)
    if docs:
        Path(docs).mkdir(parents=True, exist_ok=True)
        (Path(docs) / name).write_text(table)
