"""Copy a finished run's figures and summary into ``docs/`` for the documentation site.

Usage::

    python -m benchmarks.single_herder.publish results/single_herder/RUN [--docs DIR]

Re-renders nothing: it copies ``fig3``-``fig7``, ``summary.md``, the episode GIFs and the tree
policies as text (``trees/``; fig7 and trees only when the run has a tree method; the site's
benchmark page shows these), so the committed files always come from a run anyone can repeat
with the command in the run's ``config.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

FILES = (
    "fig3_learning.png",
    "fig4_colorwheel.png",
    "fig4_snapshots.png",
    "fig5_trajectories.png",
    "fig6_state_trajectories.png",
    "summary.md",
    "summary.json",
)
OPTIONAL = (
    "fig7_compactness.png",
    "smallest_tree.md",
    "episode_case1.gif",
    "episode_unconstrained.gif",
    "timing.json",
)
"""Written only by runs with a tree method (the GIFs and timing.json: by runs since they were
added)."""


def publish(run: Path, docs: Path) -> list[Path]:
    """Copy the run's published files into ``docs``; return the written paths."""
    missing = [name for name in FILES if not (run / name).exists()]
    if missing:
        raise FileNotFoundError(f"{run} is not a finished run: missing {missing}")
    docs.mkdir(parents=True, exist_ok=True)
    written = []
    for name in FILES + tuple(n for n in OPTIONAL if (run / n).exists()):
        shutil.copyfile(run / name, docs / name)
        written.append(docs / name)
    trees = sorted((run / "policies").glob("tree_*.txt"))
    if trees:
        (docs / "trees").mkdir(exist_ok=True)
        for path in trees:
            shutil.copyfile(path, docs / "trees" / path.name)
            written.append(docs / "trees" / path.name)
    config = json.loads((run / "config.json").read_text())
    command = " ".join(["python -m benchmarks.single_herder", *config["command"][1:]])
    (docs / "command.txt").write_text(command + "\n")
    written.append(docs / "command.txt")
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Copy a run's figures and summary to docs/.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("run", type=Path, help="the run folder (--out of the benchmark)")
    parser.add_argument(
        "--docs", type=Path, default=Path("docs/single_herder"), help="folder to copy them into"
    )
    args = parser.parse_args(argv)
    for path in publish(args.run, args.docs):
        print(path)


if __name__ == "__main__":
    main()
