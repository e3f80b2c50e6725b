"""Checks of the output paths a benchmark is given, made before any work.

A benchmark that has run for minutes must not die at its first write because ``--out`` names an
existing file (a raw ``FileExistsError``) or sits below one; these return the reason instead, for
the command line to report at once.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["unusable_file", "unusable_folder"]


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
