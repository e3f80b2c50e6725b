"""A benchmark's outputs: checks of the paths it is given, made before any work, and the rows
it appended to a JSON-lines file before a kill.

A benchmark that has run for minutes must not die at its first write because ``--out`` names an
existing file (a raw ``FileExistsError``) or sits below one; these return the reason instead, for
the command line to report at once.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["finished_rows", "unusable_file", "unusable_folder"]


def finished_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of the JSON-lines file ``path`` (none if it does not exist), which a benchmark
    appends one finished part at a time: a last line cut short by a kill is dropped from the
    file, so its part runs again; a bad line before it still raises."""
    if not path.exists():
        return []
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    rows = []
    for i, line in enumerate(lines):
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if i < len(lines) - 1:
                raise
            path.write_text("".join(f"{kept}\n" for kept in lines[:-1]))
    return rows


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
