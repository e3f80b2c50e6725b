"""Tabular Q-learning on herding_v0: one herder, abstract actions (AA), 2,000 trials.

The paper's three learners are one ``QLearner`` with a swappable state representation:
``--method AA`` (16 x 16 x 32 grid, 6 abstract actions, default), ``CA`` (grid, 33 concrete
actions) or ``AA+DTB`` (decision tree grown by Table I, 6 abstract actions). Prints the success
rate every 200 trials and, with ``--save``, writes the learned policy with ``policies.save``
(which creates missing folders; a ``--save`` path that cannot be written is refused before
training starts).

    python examples/q_learning.py                 # AA, 2,000 trials, seed 0
    python examples/q_learning.py --method AA+DTB --trials 5000 --save results/dtb.npz
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from herd_marl.envs import herding_v0
from policies import GridRepresentation, QLearner, TreeRepresentation, info_features, save

METHODS = {"AA": "abstract", "CA": "concrete", "AA+DTB": "abstract"}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--method",
        choices=sorted(METHODS),
        default="AA",
        help="AA: grid, abstract actions; CA: grid, concrete actions; AA+DTB: decision tree",
    )
    parser.add_argument("--trials", type=int, default=2000, help="training trials (episodes)")
    parser.add_argument("--sheep", type=int, default=5, help="N sheep")
    parser.add_argument("--seed", type=int, default=0, help="learner seed; trial t uses env seed t")
    parser.add_argument("--report-every", type=int, default=200, help="trials per progress line")
    parser.add_argument(
        "--save",
        type=Path,
        default=None,
        help="write the learned policy to this path; None: not saved",
    )
    args = parser.parse_args(argv)
    for flag, value in (("--trials", args.trials), ("--report-every", args.report_every)):
        if value < 1:
            parser.error(f"{flag} must be an integer >= 1, got {value}")
    if args.save is not None:
        # fail now, not after training: a folder in the way, or a parent that is a file
        blocked = next((p for p in args.save.parents if p.exists() and not p.is_dir()), None)
        if args.save.is_dir() or blocked is not None:
            parser.error(
                f"--save {args.save} is not usable: {blocked or args.save} is "
                f"{'a file' if blocked else 'a folder'}; expected a file path"
            )

    env = herding_v0.parallel_env(
        num_sheep=args.sheep, action_type=METHODS[args.method], start="constrained"
    )
    agent = env.possible_agents[0]
    if args.method == "AA+DTB":
        representation = TreeRepresentation(seed=args.seed)
    else:
        representation = GridRepresentation()
    learner = QLearner(representation, env.action_space(agent).n, seed=args.seed)

    successes: list[bool] = []
    start = time.perf_counter()
    for trial in range(args.trials):
        # The training loop: features from infos, act, step, eq. 5 update.
        _, infos = env.reset(seed=trial)
        f = info_features(infos[agent])
        while env.agents:
            a = learner.act(f)
            _, rewards, terms, _, infos = env.step({agent: a})
            f2 = info_features(infos[agent])
            learner.update(f, a, rewards[agent], f2, terms[agent])
            f = f2
        learner.end_episode()
        successes.append(bool(infos[agent]["success"]))
        if (trial + 1) % args.report_every == 0 or trial + 1 == args.trials:
            window = successes[-args.report_every :]
            stats = learner.stats()
            extra = (
                f", leaves {stats['leaves']}, nodes {stats['nodes_created']}, "
                f"depth {stats['depth']}"
                if "leaves" in stats
                else ""
            )
            print(
                f"trials {trial + 1:6d}: success {sum(window) / len(window):.3f} over the last "
                f"{len(window)}, distinct states visited {learner.visited}{extra} "
                f"({time.perf_counter() - start:.0f} s)",
                flush=True,
            )
    if args.save:
        print(f"saved {save(learner, args.save)}")


if __name__ == "__main__":
    main()
