"""Published numbers before and after a change of random streams, side by side.

A change that alters which random numbers a run draws, but not the rules, changes every learned
number while leaving what the numbers estimate alone (two learning runs part at their first
different choice). Its record is this table: every published quantity before and after, each
with its 95% interval. The change is harmless where the intervals overlap.

Two studies can be compared:

* ``--single-herder BEFORE AFTER``: two finished run folders of
  :mod:`benchmarks.single_herder` with the same methods, seeds and settings: per method, the
  training success over the 500 trials before trial 2,000 and 5,000 and over the last 500, and
  the greedy held-out success, as a mean over the seeds with a 95% Student-t interval. BEFORE
  may instead be a published ``backends.md`` (its ``vector`` column, at its three decimals),
  when the raw runs behind it are gone;
* ``--scaling TABLE CELLS``: a published ``scaling.md`` (the before) and the ``cells.jsonl`` of
  a rerun of some of its policies: per (policy, M, N) cell of the rerun, the success rate with
  its 95% Wilson interval.

    python -m benchmarks.before_after --title "..." --single-herder OLD NEW \\
        --scaling docs/scaling.md results/scaling/cells.jsonl --out results/before_after.md
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.backends import compare_runs, fmt_ci, per_seed
from benchmarks.outputs import finished_rows, unusable_file
from benchmarks.scaling import NAN_KEYS
from benchmarks.scaling_figure import read_table
from benchmarks.stats import student_ci

__all__ = ["main", "scaling_rows", "single_herder_rows"]

AT = (2000, 5000)
"""Trial counts whose preceding :data:`WINDOW` training trials are compared."""
WINDOW = 500


def single_herder_rows(
    before: Path, after: Path, at: Sequence[int] = AT, window: int = WINDOW
) -> list[dict[str, Any]]:
    """The single-herder comparison (``row["before"]``, ``row["after"]``: mean, low, high) of
    the training success over the ``window`` trials before each of ``at`` and over the last
    ``window``, and of the greedy held-out success.

    Raises:
        ValueError: a folder has no ``config.json``, or the two runs differ in methods, seeds,
            trials or settings.
    """
    if before.is_file():
        return _against_published(before, after, at, window)
    configs = []
    for folder in (before, after):
        path = folder / "config.json"
        if not path.exists():
            raise ValueError(f"{folder} is not a single-herder run folder: no config.json")
        configs.append(json.loads(path.read_text()))
    keys = ("methods", "seeds", "trials", "settings")
    differ = [k for k in keys if configs[0].get(k) != configs[1].get(k)]
    if differ:
        raise ValueError(f"{before} and {after} are runs of different {', '.join(differ)}")
    config = configs[0]
    folders = {"before": before, "after": after}
    return compare_runs(folders, config["methods"], config["seeds"], at, window)


def _against_published(
    table: Path, after: Path, at: Sequence[int], window: int
) -> list[dict[str, Any]]:
    """:func:`single_herder_rows` with the before side read from the ``vector`` column of a
    published ``backends.md``."""
    published = {}
    for line in table.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[3][:1].isdigit():
            mean, interval = cells[3].split(" ", 1)
            low, high = interval.strip("[]").split(", ")
            published[(cells[0], cells[1])] = [float(mean), float(low), float(high)]
    if not published:
        raise ValueError(f"{table} holds no backends table (method | quantity | pymunk | vector)")
    config = json.loads((after / "config.json").read_text())
    values = per_seed(after, config["methods"], config["seeds"], at, window)
    rows = []
    for method, quantities in values.items():
        for quantity, seeds in quantities.items():
            if (method, quantity) not in published:
                raise ValueError(f"{table} has no row for {method} {quantity!r}")
            before, now = published[(method, quantity)], student_ci(seeds)
            rows.append(
                {
                    "method": method,
                    "quantity": quantity,
                    "before": before,
                    "after": now,
                    "before_seeds": seeds,
                    "agree": bool(max(before[1], now[1]) <= min(before[2], now[2])),
                }
            )
    return rows


def scaling_rows(table: Path, cells: Path) -> list[dict[str, Any]]:
    """Per cell of the rerun ``cells``: the published row of ``table`` and the rerun's.

    Raises:
        ValueError: the table does not parse, or a rerun cell has no published row.
    """
    published = {(r["policy"], r["num_herders"], r["num_sheep"]): r for r in read_table(table)[0]}
    rows = []
    for new in finished_rows(cells, NAN_KEYS):
        key = (new["policy"], new["num_herders"], new["num_sheep"])
        if key not in published:
            raise ValueError(f"{table} has no row for the rerun cell {key}")
        old = published[key]
        (lo_a, hi_a), (lo_b, hi_b) = old["success_ci"], new["success_ci"]
        rows.append(
            {
                "policy": key[0],
                "num_herders": key[1],
                "num_sheep": key[2],
                "before": [old["success_rate"], lo_a, hi_a],
                "after": [new["success_rate"], lo_b, hi_b],
                "episodes": new["episodes"],
                "agree": bool(max(lo_a, lo_b) <= min(hi_a, hi_b)),
            }
        )
    return rows


def _verdict(rows: list[dict[str, Any]]) -> str:
    apart = [r for r in rows if not r["agree"]]
    return f"{len(rows) - len(apart)} of {len(rows)} quantities have overlapping intervals."


def to_markdown(
    title: str,
    single: list[dict[str, Any]] | None,
    scaling: list[dict[str, Any]] | None,
    command: str,
    note: str = "",
) -> str:
    """The tables, each with its verdict, and the command that wrote them (``note``: a
    paragraph under the title, e.g. what changed and where the before side comes from)."""
    lines = [f"# {title}", ""] + ([note, ""] if note else [])
    if single is not None:
        lines += [
            "## Single-herder benchmark (vector backend)",
            "",
            "| method | quantity | before [95% CI] | after [95% CI] | CIs overlap |",
            "|---|---|---|---|---|",
        ]
        for r in single:
            lines.append(
                f"| {r['method']} | {r['quantity']} | {fmt_ci(r['before'])} | "
                f"{fmt_ci(r['after'])} | {'yes' if r['agree'] else '**no**'} |"
            )
        seeds = len(single[0]["before_seeds"]) if single else 0
        lines += [
            "",
            f"Mean over {seeds} seeds with a 95% Student-t interval. " + _verdict(single),
            "",
        ]
    if scaling is not None:
        lines += [
            "## Scaling study (rerun rows)",
            "",
            "| policy | M herders | N sheep | before [95% CI] | after [95% CI] | CIs overlap |",
            "|---|---:|---:|---|---|---|",
        ]
        for r in scaling:
            lines.append(
                f"| {r['policy']} | {r['num_herders']} | {r['num_sheep']} | "
                f"{fmt_ci(r['before'])} | {fmt_ci(r['after'])} | "
                f"{'yes' if r['agree'] else '**no**'} |"
            )
        lines += [
            "",
            "Success rate over the held-out starts with a 95% Wilson interval (before: the "
            "published table, at its two decimals). " + _verdict(scaling),
            "",
        ]
    lines += [f"Written by: `{command}`", ""]
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n", 1)[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--title", required=True, help="the page's heading: what changed")
    parser.add_argument("--note", default="", help="a paragraph under the heading")
    for flag, metavar, what in (
        (
            "--single-herder",
            ("BEFORE", "AFTER"),
            "two finished benchmarks.single_herder run folders",
        ),
        (
            "--scaling",
            ("TABLE", "CELLS"),
            "a published scaling.md and the cells.jsonl of a rerun of some of its rows",
        ),
    ):
        parser.add_argument(flag, nargs=2, type=Path, metavar=metavar, help=what)
    parser.add_argument("--out", type=Path, required=True, help="the Markdown file to write")
    parser.add_argument("--docs", type=Path, default=None, help="also write it here")
    args = parser.parse_args(argv)
    if args.single_herder is None and args.scaling is None:
        parser.error("give --single-herder, --scaling or both")
    for flag in ("out", "docs"):
        path = getattr(args, flag)
        if path is not None and (problem := unusable_file(path)):
            parser.error(f"--{flag} {path} is not usable: {problem}")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    words = sys.argv[1:] if argv is None else list(argv)
    command = "python -m benchmarks.before_after " + shlex.join(words)
    try:
        single = None if args.single_herder is None else single_herder_rows(*args.single_herder)
        scaling = None if args.scaling is None else scaling_rows(*args.scaling)
    except (OSError, ValueError) as error:
        raise SystemExit(f"before_after: {error}") from error
    text = to_markdown(args.title, single, scaling, command, args.note)
    for path in (args.out, args.docs):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
