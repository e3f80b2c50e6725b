"""The scripted drive-from-behind herder on seeded herding_v0 episodes: success rate + a PNG.

Usage::

    python examples/heuristic_demo.py [--episodes 20] [--herders 1] [--sheep 5]
                                      [--out results/demo/trajectories.png]

Prints the success rate and the mean time to the goal, and draws the herder and flock-COM paths
of the first episodes (square: goal; triangle: COM start; circle: herder start).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from herd_marl.envs import herding_v0
from policies.heuristic import DriveFromBehind


def run_episode(
    env, policy: DriveFromBehind, seed: int
) -> tuple[bool, int, np.ndarray, np.ndarray]:
    """One episode; returns (success, steps, herder path (T, M, 2), COM path (T, 2))."""
    env.reset(seed=seed)
    world = env.unwrapped.world
    herders = [world.herder_positions.copy()]
    com = [world.sheep_positions.mean(axis=0)]
    infos: dict = {}
    steps = 0
    while env.agents:
        *_, infos = env.step(policy(env))
        herders.append(world.herder_positions.copy())
        com.append(world.sheep_positions.mean(axis=0))
        steps += 1
    return bool(infos["herder_0"]["success"]), steps, np.array(herders), np.array(com)


def plot(
    paths: list[tuple[np.ndarray, np.ndarray]], goal: np.ndarray, radius: float, out: Path
) -> None:
    """Herder and COM paths of several episodes in the arena."""
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.add_patch(plt.Circle((0, 0), radius, fill=False, color="black"))
    for k, (herders, com) in enumerate(paths):
        colour = f"C{k % 10}"
        for i in range(herders.shape[1]):
            ax.plot(herders[:, i, 0], herders[:, i, 1], color=colour, lw=0.8, alpha=0.6)
            ax.plot(*herders[0, i], "o", color=colour, ms=5)
        ax.plot(com[:, 0], com[:, 1], color=colour, lw=2)
        ax.plot(*com[0], "^", color=colour, ms=7)
    ax.plot(*goal, "s", color="tab:green", ms=9)
    ax.set_aspect("equal")
    ax.set_xlim(-radius * 1.05, radius * 1.05)
    ax.set_ylim(-radius * 1.05, radius * 1.05)
    ax.set_title("drive-from-behind: herder (thin) and flock COM (thick)")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--episodes", type=int, default=20, help="episodes (reset seeds 0, 1, ...) to run"
    )
    parser.add_argument("--herders", type=int, default=1, help="M herders")
    parser.add_argument("--sheep", type=int, default=5, help="N sheep")
    parser.add_argument(
        "--plot-episodes", type=int, default=6, help="episodes drawn in the trajectory plot"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/demo/trajectories.png"),
        help="file of the trajectory plot",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    env = herding_v0.parallel_env(
        num_herders=args.herders, num_sheep=args.sheep, action_type="continuous"
    )
    policy = DriveFromBehind()
    results = []
    for seed in tqdm(range(args.episodes), desc="episodes"):
        results.append(run_episode(env, policy, seed))
    wins = [r for r in results if r[0]]
    rate = len(wins) / len(results)
    mean_time = np.mean([r[1] for r in wins]) * env.task.world_params.dt if wins else float("nan")
    print(
        f"success rate {rate:.2f} over {len(results)} episodes; mean time to goal {mean_time:.1f} s"
    )
    plot(
        [(r[2], r[3]) for r in results[: args.plot_episodes]],
        env.task.goal,
        env.world.arena_radius,
        args.out,
    )
    print(f"trajectories written to {args.out}")
    return rate


if __name__ == "__main__":
    main()
