"""``python -m benchmarks.single_herder.sweep_table RUN [RUN ...] --out FILE``: one table row per
job of the given run folders, for recording a parameter search.

Each row names the run's methods, its ``--set`` overrides, the seed, the trials, the tree size
(leaves in use, and grown before pruning) and the greedy success on the start set the run was
evaluated on (``--set eval_set=validation`` for a search), so every variant tried, failures
included, is kept in one committed Markdown file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .report import eval_set

__all__ = ["main", "rows", "to_markdown"]


def _overrides(config: dict[str, Any]) -> str:
    command = config.get("command", [])
    sets = [command[i + 1] for i, arg in enumerate(command[:-1]) if arg == "--set"]
    shown = [s for s in sets if not s.startswith(("eval_set=", "eval_episodes="))]
    return " ".join(shown) or "(method defaults)"


def rows(runs: list[Path]) -> list[dict[str, Any]]:
    """One dict per finished job of ``runs``, in the order given."""
    out = []
    for run in runs:
        config = json.loads((run / "config.json").read_text())
        for result_path in sorted((run / "jobs").glob("*/result.json")):
            r = json.loads(result_path.read_text())
            ev = r["evaluation"]
            which = eval_set([r])
            rep = r["representation"]
            out.append(
                {
                    "run": run.name,
                    "method": r["method"],
                    "overrides": _overrides(config),
                    "seed": r["seed"],
                    "trials": r["trials"],
                    "leaves": rep.get("leaves"),
                    "grown": r.get("leaves_grown", rep.get("leaves")),
                    "eval_set": which,
                    "constrained": ev[f"{which}_constrained"]["success_rate"],
                    "unconstrained": ev[f"{which}_unconstrained"]["success_rate"],
                    "cases": sum(c["success"] for c in r["cases"]),
                }
            )
    return out


def to_markdown(table: list[dict[str, Any]]) -> str:
    lines = [
        "| method | overrides | seed | trials | leaves (grown) | eval set | greedy constrained "
        "| greedy unconstrained | six cases |",
        "|---|---|---:|---:|---|---|---:|---:|---:|",
    ]
    for r in table:
        size = "-" if r["leaves"] is None else f"{r['leaves']} ({r['grown']})"
        lines.append(
            f"| {r['method']} | {r['overrides']} | {r['seed']} | {r['trials']:,} | {size} "
            f"| {r['eval_set']} | {r['constrained']:.3f} | {r['unconstrained']:.3f} "
            f"| {r['cases']} / 6 |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Tabulate the jobs of parameter-search runs.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("runs", type=Path, nargs="+", help="run folders of the search")
    parser.add_argument("--out", type=Path, required=True, help="Markdown file of the table")
    args = parser.parse_args(argv)
    missing = [str(r) for r in args.runs if not (r / "config.json").exists()]
    if missing:
        raise SystemExit(f"not run folders (no config.json): {missing}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_markdown(rows(args.runs)))
    print(args.out)


if __name__ == "__main__":
    main()
