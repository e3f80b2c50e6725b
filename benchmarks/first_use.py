"""What the first use of herd_marl costs: the README's snippets timed in fresh processes.

Usage::

    python -m benchmarks.first_use [--warm-rounds 3] [--out results/first_use.json] [--docs docs]

Each of the README's Python snippets (the PettingZoo quickstart and the vector env) runs in a
new Python process, first with an empty numba cache (``NUMBA_CACHE_DIR`` set to a new temporary
folder: what a user sees on first use, every compiled kernel the snippet needs compiled), then
``--warm-rounds`` times with the cache that first run filled (what every later run costs). The
times are wall-clock seconds of the whole process: interpreter start, imports, compiling or
loading kernels, and the snippet's own work. ``import herd_marl`` alone is timed the same way,
as the floor under both. Writes ``--out`` (JSON) and a Markdown table beside it, and copies the
table to ``--docs``/first_use.md when given.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from benchmarks.outputs import unusable_file, write_result
from benchmarks.processes import hold

__all__ = ["SNIPPETS", "main", "run", "time_process", "to_markdown"]

SNIPPETS: dict[str, str] = {
    "import herd_marl": "import herd_marl\n",
    "PettingZoo quickstart": """from herd_marl.envs import herding_v0

env = herding_v0.parallel_env(num_herders=2, num_sheep=10, action_type="abstract")
observations, infos = env.reset(seed=42)
while env.agents:
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)
print(infos["herder_0"]["success"], env.unwrapped.world.sheep_positions.shape)
""",
    "vector env": """import numpy as np
from herd_marl.envs import herding_v0

env = herding_v0.vector_env(1024, num_herders=1, num_sheep=10, backend="numba", seed=0)
obs, infos = env.reset()  # (B, M, D) float32
actions = np.zeros((env.num_envs, env.num_herders), dtype=np.int64)
obs, rewards, terminations, truncations, infos = env.step(actions)  # rewards (B, M)
""",
}
"""The README's snippets (tests/test_first_use.py checks they are the README's blocks), and
the bare import."""


def time_process(code: str, cache_dir: Path) -> float:
    """Wall-clock seconds of ``python -c code`` with numba's cache in ``cache_dir``.

    Raises:
        RuntimeError: the snippet failed; the message holds its stderr.
    """
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"snippet failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    return seconds


def run(warm_rounds: int, progress: bool = True) -> dict[str, Any]:
    """Cold and warm wall times of every snippet, each with a cache of its own."""
    rows = []
    steps = tqdm(total=len(SNIPPETS) * (1 + warm_rounds), desc="first use", disable=not progress)
    for name, code in SNIPPETS.items():
        with tempfile.TemporaryDirectory(prefix="herd_marl_first_use_") as folder:
            cache = Path(folder)
            cold = time_process(code, cache)
            steps.update()
            warm = []
            for _ in range(warm_rounds):
                warm.append(time_process(code, cache))
                steps.update()
        rows.append(
            {
                "snippet": name,
                "cold_s": cold,
                "warm_s_by_round": warm,
                "warm_s": statistics.median(warm) if warm else None,
            }
        )
    steps.close()
    return {
        "python": sys.version.split()[0],
        "cpus": os.cpu_count(),
        "warm_rounds": warm_rounds,
        "rows": rows,
    }


def to_markdown(result: dict[str, Any]) -> str:
    """The times as a Markdown table with a note on what each column is."""
    lines = [
        "| snippet | first use, empty numba cache (s) | later runs, cache filled (s) |",
        "|---|---:|---:|",
    ]
    for row in result["rows"]:
        warm = "-" if row["warm_s"] is None else f"{row['warm_s']:.1f}"
        lines.append(f"| {row['snippet']} | {row['cold_s']:.1f} | {warm} |")
    lines += [
        "",
        "Wall-clock seconds of a new Python process running the README's snippet (interpreter "
        "start, imports, compiling or loading the numba kernels, the snippet's work): first "
        "with an empty numba cache, then the median of "
        f"{result['warm_rounds']} runs with the cache the first run filled; Python "
        f"{result['python']}, {result['cpus']} CPUs. Regenerate: "
        f"`python -m benchmarks.first_use --warm-rounds {result['warm_rounds']} --docs docs`.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n", 1)[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--warm-rounds", type=int, default=3, help="runs with the filled cache (median kept)"
    )
    parser.add_argument("--out", default="results/first_use.json", help="JSON file of the times")
    parser.add_argument(
        "--docs", default=None, help="folder that also receives first_use.md; None: not copied"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = parser.parse_args(argv)
    if args.warm_rounds < 1:
        parser.error(f"--warm-rounds {args.warm_rounds} is invalid: expected an integer >= 1")
    out = Path(args.out)
    problem = unusable_file(out) or (unusable_file(Path(args.docs) / "x.md") if args.docs else None)
    if problem:
        parser.error(problem)
    with hold(out, file=True):
        result = run(args.warm_rounds, progress=not args.no_progress)
        text = to_markdown(result)
        write_result(out, result, text, args.docs, "first_use.md")
        print(text)
        print(f"results written to {out}")


if __name__ == "__main__":
    main()
