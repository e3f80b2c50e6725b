"""Env steps per second of herding_v0 (random actions, resets included), beside MPE2.

Measures ``herding_v0.parallel_env`` for num_sheep in {5, 10, 30, 100} and num_herders in {1, 3}
(abstract actions, plus continuous for the 10-sheep rows) and, when ``mpe2`` is installed (the
``bench`` extra), MPE2's ``simple_tag_v3`` in the same run, so the ratio compares like with like
on the same machine at the same moment. Every configuration runs the same loop: sample one action
per live agent from its space, step, reset when the episode is over.

Usage::

    python -m benchmarks.throughput [--seconds 3] [--out results/throughput.json]

Writes the JSON file and a Markdown table next to it (``.md``) and prints the table.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from herd_marl.config import FlockParams
from herd_marl.envs import herding_v0
from herd_marl.flock import potential_field, potential_field_single

SHEEP = (5, 10, 30, 100)
HERDERS = (1, 3)
TARGET_RATIO = 15.0


def steps_per_second(make_env: Callable[[], Any], seconds: float, seed: int = 0) -> float:
    """Random-action env steps per second over ``seconds`` of wall time, resets included."""
    env = make_env()
    env.reset(seed=seed)
    for agent in env.possible_agents:
        env.action_space(agent).seed(seed)
    steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for _ in range(100):
            if not env.agents:
                env.reset()
            env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 100
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start)


def kernel_microseconds(num_sheep: int, repeats: int = 2000) -> dict[str, float]:
    """Cost of one eq. 1-4 evaluation (us): the numpy reference vs the compiled kernel.

    This is the measurement behind numba being a core dependency.
    """
    rng = np.random.default_rng(0)
    sheep = rng.uniform(-2, 2, (num_sheep, 2))
    herders = rng.uniform(-2, 2, (1, 2))
    params = FlockParams()
    out = {}
    for name, fn in (("numpy", potential_field), ("numba", potential_field_single)):
        fn(sheep, herders, params, 3.5)
        start = time.perf_counter()
        for _ in range(repeats):
            fn(sheep, herders, params, 3.5)
        out[name] = (time.perf_counter() - start) / repeats * 1e6
    return out


def _mpe2_factory() -> Callable[[], Any] | None:
    try:
        from mpe2 import simple_tag_v3
    except ImportError:
        return None
    return lambda: simple_tag_v3.parallel_env(max_cycles=25)


def run(seconds: float) -> dict[str, Any]:
    """Measure every configuration; return the rows and the ratio to MPE2."""
    configs: list[tuple[str, int, int, Callable[[], Any]]] = []
    for n in SHEEP:
        for m in HERDERS:
            configs.append(
                (
                    "abstract",
                    n,
                    m,
                    lambda n=n, m=m: herding_v0.parallel_env(num_herders=m, num_sheep=n),
                )
            )
    for m in HERDERS:
        configs.append(
            (
                "continuous",
                10,
                m,
                lambda m=m: herding_v0.parallel_env(
                    num_herders=m, num_sheep=10, action_type="continuous"
                ),
            )
        )
    mpe2 = _mpe2_factory()
    rows = []
    mpe2_rate = None
    jobs = len(configs) + (1 if mpe2 else 0)
    with tqdm(total=jobs, desc="throughput", unit="config") as bar:
        if mpe2 is not None:
            mpe2_rate = steps_per_second(mpe2, seconds)
            bar.update()
        for action_type, n, m, make in configs:
            rate = steps_per_second(make, seconds)
            rows.append(
                {
                    "env": "herding_v0",
                    "action_type": action_type,
                    "num_sheep": n,
                    "num_herders": m,
                    "steps_per_s": rate,
                }
            )
            bar.update()
    kernels = {n: kernel_microseconds(n) for n in SHEEP}
    reference = next(
        r["steps_per_s"]
        for r in rows
        if (r["action_type"], r["num_sheep"], r["num_herders"]) == ("abstract", 10, 1)
    )
    return {
        "seconds_per_config": seconds,
        "machine": {"python": platform.python_version(), "processor": platform.processor()},
        "rows": rows,
        "flock_kernel_us": kernels,
        "mpe2_simple_tag_v3_steps_per_s": mpe2_rate,
        "ratio_10_sheep_1_herder_abstract_vs_mpe2": (reference / mpe2_rate) if mpe2_rate else None,
        "target_ratio": TARGET_RATIO,
    }


def to_markdown(result: dict[str, Any]) -> str:
    """The result as a Markdown table plus the MPE2 comparison line."""
    lines = [
        "| env | action type | sheep | herders | steps/s |",
        "|---|---|---:|---:|---:|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['env']} | {r['action_type']} | {r['num_sheep']} | {r['num_herders']} | "
            f"{r['steps_per_s']:,.0f} |"
        )
    mpe2 = result["mpe2_simple_tag_v3_steps_per_s"]
    if mpe2:
        lines.append(f"| MPE2 simple_tag_v3 | discrete | - | 4 agents | {mpe2:,.0f} |")
        ratio = result["ratio_10_sheep_1_herder_abstract_vs_mpe2"]
        lines.append("")
        lines.append(
            f"herding_v0 (10 sheep, 1 herder, abstract) / MPE2 simple_tag_v3 = **{ratio:.1f}x** "
            f"in the same run (target {result['target_ratio']:.0f}x)."
        )
    else:
        lines.append("")
        lines.append("MPE2 not installed (`pip install -e .[bench]`): no comparison.")
    lines += [
        "",
        "| sheep | eq. 1-4 numpy (us) | eq. 1-4 numba (us) | ratio |",
        "|---:|---:|---:|---:|",
    ]
    for n, k in result["flock_kernel_us"].items():
        lines.append(
            f"| {n} | {k['numpy']:.1f} | {k['numba']:.2f} | {k['numpy'] / k['numba']:.0f}x |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="wall time per configuration")
    parser.add_argument("--out", type=Path, default=Path("results/throughput.json"))
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    result = run(args.seconds)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    table = to_markdown(result)
    args.out.with_suffix(".md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
