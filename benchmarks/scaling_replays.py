"""Why one herder's AA reaches the goal later than drive-from-behind: replays on held-out starts.

In the scaling study (:mod:`benchmarks.scaling`) one herder's AA learners succeed about as
often as drive-from-behind with 5 and 10 sheep but take longer (7.8 s against 6.1 s, 7.5 s
against 6.1 s). Two explanations compete: the paper's six commands (abstract actions) cannot
drive as directly as free steering, or the policy AA learned in 5,000 trials on its grid uses
them poorly. For each ``--sheep`` cell with one herder this command

1. trains the AA learner of each ``--learn-seeds`` seed exactly as the study does
   (:func:`benchmarks.tabular_learners.train_independent`, the same seeds and trials, so the
   same learners) and replays it greedily and drive-from-behind on the study's held-out starts
   (reset seeds ``--seed`` on): on the starts both solve, the paired time difference, split at
   the step the flock's centre is first 0.5 m nearer the goal than at the start (the approach
   before, the drive after), and AA's command shares in its successful episodes;
2. runs :class:`CommandDriver`, a scripted herder that plays only the six commands (go around
   the flock until within ``tolerance`` of the point behind it, then go toward the flock until
   ``standoff`` away, else stop). Its variant (:data:`VARIANTS`) is chosen in the first
   ``--sheep`` cell on validation starts (reset seeds ``--validation-seed`` on, never the
   held-out ones): the highest success, then the shortest time. The held-out table reports the
   chosen variant only; every variant's validation result is listed.

If the command driver herds about as fast as drive-from-behind, the commands are not what
slows AA. Outputs (``--out``, default ``results/scaling_replays``): ``cells.jsonl`` (one line
per finished part, so a killed run resumes after it) and ``scaling_replays.md``; ``--docs DIR``
copies the table there.

    python -m benchmarks.scaling_replays --docs docs
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.outputs import append_row, finished_rows
from benchmarks.processes import add_parallel_arguments, hold, run_each
from benchmarks.tabular_learners import greedy_team, train_independent
from herd_marl.actions import ABSTRACT_COMMANDS
from herd_marl.envs import herding_v0
from policies.heuristic import DriveFromBehind

__all__ = ["VARIANTS", "CommandDriver", "main", "replay_cell", "variant_outcomes"]

GO_TOWARD, AROUND_LEFT, AROUND_RIGHT, STOP = 0, 3, 4, 5
"""Indices of the commands :class:`CommandDriver` plays (:data:`ABSTRACT_COMMANDS`)."""
NEARER = 0.5
"""The drive starts when the flock's centre is first this much (m) nearer the goal."""


@dataclass(frozen=True)
class CommandDriver:
    """Drive-from-behind with the six abstract commands only, for each herder on its own.

    Attributes:
        tolerance_deg: how far (degrees, seen from the flock's centre) a herder may be from the
            point straight behind the flock before it goes around instead of toward it.
        standoff: distance (m) to the flock's centre within which a herder behind the flock
            stops instead of going toward it (0: never stops).
        sense: +1 goes around on the side that shortens the way behind, -1 on the other side
            (a variant that checks which command turns which way).
    """

    tolerance_deg: float
    standoff: float = 0.0
    sense: int = 1

    def command(self, herder: np.ndarray, centre: np.ndarray, goal: np.ndarray) -> int:
        """The command for one herder, from its position, the flock's centre and the goal."""
        behind = centre - goal
        out = herder - centre
        angle = math.atan2(behind[0] * out[1] - behind[1] * out[0], float(behind @ out))
        if abs(angle) < math.radians(self.tolerance_deg):
            return GO_TOWARD if float(np.hypot(*out)) > self.standoff else STOP
        return AROUND_LEFT if angle * self.sense > 0 else AROUND_RIGHT

    def __call__(self, env: Any) -> dict[str, int]:
        """The command of every live herder of a herding env (abstract action type)."""
        base = env.unwrapped
        world = base.world
        centre = world.sheep_positions.mean(axis=0)
        goal = np.asarray(base.task.goal, dtype=np.float64)
        return {
            agent: self.command(
                world.herder_positions[base.task.agent_body(agent)[1]], centre, goal
            )
            for agent in base.agents
        }


VARIANTS = (
    *(CommandDriver(t, 0.0, s) for t in (15, 30, 45) for s in (1, -1)),
    *(CommandDriver(t, d) for t in (20, 40) for d in (0.8, 1.2, 1.6)),
)
"""Every command-driver variant tried, in the order they were tried: three tolerances with no
standoff and both senses (they mostly ran into the flock), then two tolerances with three
standoffs."""


def _episode(env: Any, act: Any, seed: int) -> tuple[bool, int, int | None, list[int]]:
    """(success, steps, steps until the flock is :data:`NEARER` m nearer the goal or None,
    the first herder's actions) of one episode of ``act(env, observations, infos)``."""
    observations, infos = env.reset(seed=seed)
    first = next(iter(infos.values()))["d2"]
    steps, success, nearer, actions = 0, False, None, []
    while env.agents:
        act_now = act(env, observations, infos)
        actions.append(act_now[env.agents[0]])
        observations, *_, infos = env.step(act_now)
        steps += 1
        if infos:
            info = next(iter(infos.values()))
            success = bool(info["success"])
            if nearer is None and info["d2"] <= first - NEARER:
                nearer = steps
    return success, steps, nearer, actions


def _rate_and_time(outcomes: list[tuple[bool, int, int | None, list[int]]], dt: float) -> dict:
    times = [steps * dt for ok, steps, *_ in outcomes if ok]
    return {
        "success_rate": sum(ok for ok, *_ in outcomes) / len(outcomes),
        "time_to_goal_s": float(np.mean(times)) if times else math.nan,
    }


def variant_outcomes(
    driver: CommandDriver, n: int, episodes: int, seed: int, max_cycles: int
) -> dict[str, Any]:
    """Success rate and mean time to goal (s) of ``driver`` with one herder and ``n`` sheep
    over the starts ``seed`` .. ``seed + episodes - 1``."""
    env = herding_v0.parallel_env(num_sheep=n, action_type="abstract", max_cycles=max_cycles)
    outcomes = [_episode(env, lambda e, *_: driver(e), seed + k) for k in range(episodes)]
    dt = env.unwrapped.task.world_params.dt
    env.close()
    return {"variant": asdict(driver), **_rate_and_time(outcomes, dt)}


def replay_cell(
    n: int,
    seeds: Sequence[int],
    trials: int,
    episodes: int,
    seed: int,
    max_cycles: int,
    driver: CommandDriver,
) -> dict[str, Any]:
    """AA (trained as the study trains it), drive-from-behind and ``driver`` on one herder and
    ``n`` sheep: each one's success and time, and AA's paired delay and command shares."""
    teams, _ = train_independent("aa-independent", 1, n, seeds, trials, max_cycles)
    kwargs = {"num_sheep": n, "max_cycles": max_cycles}
    continuous = herding_v0.parallel_env(action_type="continuous", **kwargs)
    abstract = herding_v0.parallel_env(action_type="abstract", **kwargs)
    dt = continuous.unwrapped.task.world_params.dt
    heuristic = DriveFromBehind()
    dfb = [_episode(continuous, lambda e, *_: heuristic(e), seed + k) for k in range(episodes)]
    aa = [_episode(abstract, greedy_team(t), seed + k) for t in teams for k in range(episodes)]
    rule = [_episode(abstract, lambda e, *_: driver(e), seed + k) for k in range(episodes)]
    continuous.close()
    abstract.close()
    pairs = [(a, d) for a, d in zip(aa, dfb * len(teams), strict=True) if a[0] and d[0]]
    delay = np.array([a[1] - d[1] for a, d in pairs], dtype=np.float64) * dt
    approach = np.array([(a[2] or 0) - (d[2] or 0) for a, d in pairs], dtype=np.float64) * dt
    counts = np.bincount(
        [c for ok, _, _, actions in aa if ok for c in actions], minlength=len(ABSTRACT_COMMANDS)
    )
    return {
        "part": "cell",
        "num_sheep": n,
        "drive-from-behind": _rate_and_time(dfb, dt),
        "aa-independent": _rate_and_time(aa, dt),
        "command-driver": {"variant": asdict(driver), **_rate_and_time(rule, dt)},
        "paired_starts": len(pairs),
        "delay_s": float(delay.mean()) if pairs else math.nan,
        "delay_approach_s": float(approach.mean()) if pairs else math.nan,
        "command_shares": dict(
            zip(ABSTRACT_COMMANDS, (counts / max(1, counts.sum())).tolist(), strict=True)
        ),
    }


def _chosen(variants: list[dict[str, Any]]) -> CommandDriver:
    """The validation winner: the highest success rate, then the shortest time."""
    best = min(variants, key=lambda v: (-v["success_rate"], v["time_to_goal_s"]))
    return CommandDriver(**best["variant"])


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The variants on validation starts, then every cell (they need the validation winner);
    finished parts are read back, and the missing ones of each phase run here, in
    ``--workers`` local processes or as Ray tasks, each appended as it finishes. Returns the
    rows in the order of :data:`VARIANTS`, then of ``--sheep``."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "cells.jsonl"
    settings = {
        k: v for k, v in vars(args).items() if k not in ("out", "docs", "workers", "ray_address")
    }
    rows = finished_rows(path, ("time_to_goal_s", "time_ci", "delay_s", "delay_approach_s"))
    if rows and rows[0]["settings"] != settings:
        raise SystemExit(f"{path} was run with other settings ({rows[0]['settings']})")
    done = {_part_of(row): row for row in rows}
    variants = [("variant", i) for i in range(len(VARIANTS))]
    cells = [("cell", n) for n in args.sheep]
    with path.open("a") as f, tqdm(total=len(variants) + len(cells), initial=len(done)) as bar:
        for phase in (variants, cells):
            todo = [part for part in phase if part not in done]
            driver = _chosen([done[v] for v in variants]) if phase is cells and todo else None
            specs = [(part, args, driver) for part in todo]
            for i, row in run_each(run_part, specs, args.workers, args.ray_address):
                row["settings"] = settings
                append_row(f, row)
                done[todo[i]] = row
                bar.update()
    return [done[part] for part in (*variants, *cells)]


def _part_of(row: dict[str, Any]) -> tuple[str, int]:
    """A row's part: ``("variant", index in VARIANTS)`` or ``("cell", N)``."""
    if row["part"] == "cell":
        return ("cell", row["num_sheep"])
    return ("variant", [asdict(v) for v in VARIANTS].index(row["variant"]))


def run_part(
    spec: tuple[tuple[str, int], argparse.Namespace, CommandDriver | None],
) -> dict[str, Any]:
    """The row of one part, ``spec = ((kind, key), args, driver)``: a variant's validation
    outcomes, or a cell's replays with the chosen ``driver`` (a function of the spec alone)."""
    (part, key), args, driver = spec
    if part == "variant":
        row = variant_outcomes(
            VARIANTS[key], args.sheep[0], args.episodes, args.validation_seed, args.max_cycles
        )
        row["part"] = "variant"
        return row
    assert driver is not None  # a cell runs once the variants have chosen it
    return replay_cell(
        key,
        args.learn_seeds,
        args.learn_trials,
        args.episodes,
        args.seed,
        args.max_cycles,
        driver,
    )


def _time(row: dict[str, Any]) -> str:
    t = row["time_to_goal_s"]
    return f"{row['success_rate']:.2f}" + ("" if math.isnan(t) else f", {t:.1f} s")


def to_markdown(rows: list[dict[str, Any]], args: argparse.Namespace) -> str:
    """The held-out table, AA's delay and commands, and every variant's validation result."""
    lines = [
        "| N sheep | drive-from-behind | aa-independent | command driver | AA's delay "
        "(approach + drive) | AA's commands in its successes |",
        "|---:|---|---|---|---|---|",
    ]
    for r in (r for r in rows if r["part"] == "cell"):
        shares = ", ".join(f"{c} {v:.2f}" for c, v in r["command_shares"].items())
        approach = r["delay_approach_s"]
        delay = "-"
        if r["paired_starts"]:
            delay = (
                f"{r['delay_s']:.2f} s ({approach:.2f} + {r['delay_s'] - approach:.2f}) over "
                f"{r['paired_starts']} starts"
            )
        lines.append(
            f"| {r['num_sheep']} | {_time(r['drive-from-behind'])} | {_time(r['aa-independent'])}"
            f" | {_time(r['command-driver'])} | {delay} | {shares} |"
        )
    variants = [r for r in rows if r["part"] == "variant"]
    chosen = asdict(_chosen(variants)) if len(variants) == len(VARIANTS) else None
    tried = "; ".join(
        f"tolerance {v['variant']['tolerance_deg']:g} deg, standoff {v['variant']['standoff']:g} m,"
        f" sense {v['variant']['sense']:+d}: {_time(v)}"
        + (" (chosen)" if v["variant"] == chosen else "")
        for v in variants
    )
    first, last = args.seed, args.seed + args.episodes - 1
    v_first, v_last = args.validation_seed, args.validation_seed + args.episodes - 1
    lines += [
        "",
        f"One herder, success rate and mean time to goal over {args.episodes} held-out starts "
        f"(reset seeds {first}-{last}; AA: {len(args.learn_seeds)} seeds x {args.episodes} "
        f"episodes, trained {args.learn_trials} trials per seed as in the scaling study). AA's "
        f"delay: its time minus drive-from-behind's on the starts both solve, the approach "
        f"being the steps until the flock's centre is {NEARER} m nearer the goal.",
        "",
        f"Command-driver variants on validation starts (N = {args.sheep[0]}, reset seeds "
        f"{v_first}-{v_last}): {tried}.",
        "",
        "Regenerate: `python -m benchmarks.scaling_replays --sheep "
        + " ".join(map(str, args.sheep))
        + f" --episodes {args.episodes} --seed {args.seed} --validation-seed "
        f"{args.validation_seed} --max-cycles {args.max_cycles} --learn-seeds "
        + " ".join(map(str, args.learn_seeds))
        + f" --learn-trials {args.learn_trials} --docs docs`.",
    ]
    return "\n".join(lines) + "\n"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n", 1)[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--sheep", type=int, nargs="+", default=[5, 10], help="flock sizes N (one herder each)"
    )
    parser.add_argument("--episodes", type=int, default=50, help="starts per cell and set")
    parser.add_argument("--seed", type=int, default=30_000, help="first held-out reset seed")
    parser.add_argument(
        "--validation-seed",
        type=int,
        default=40_000,
        help="first reset seed of the validation starts that choose the command driver",
    )
    parser.add_argument("--max-cycles", type=int, default=400, help="steps per episode at most")
    parser.add_argument(
        "--learn-seeds", type=int, nargs="+", default=[0, 1, 2], help="AA learner seeds"
    )
    parser.add_argument(
        "--learn-trials", type=int, default=5000, help="AA training trials per seed"
    )
    parser.add_argument(
        "--out", default="results/scaling_replays", help="folder of cells.jsonl and the table"
    )
    parser.add_argument(
        "--docs", default=None, help="also write scaling_replays.md here; None: not copied"
    )
    add_parallel_arguments(parser, "parts (the variants, then the cells)")
    args = parser.parse_args(argv)
    for name in ("sheep", "learn_seeds"):
        if any(v < (1 if name == "sheep" else 0) for v in getattr(args, name)):
            parser.error(f"--{name.replace('_', '-')} {getattr(args, name)} is not valid")
    if min(args.episodes, args.max_cycles, args.learn_trials) < 1:
        parser.error("--episodes, --max-cycles and --learn-trials must be >= 1")
    overlap = abs(args.validation_seed - args.seed) < args.episodes
    if overlap:
        parser.error(
            f"--validation-seed {args.validation_seed} overlaps the held-out starts "
            f"{args.seed}-{args.seed + args.episodes - 1}"
        )
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    with hold(args.out):
        text = to_markdown(run(args), args)
        (Path(args.out) / "scaling_replays.md").write_text(text)
        if args.docs:
            Path(args.docs).mkdir(parents=True, exist_ok=True)
            (Path(args.docs) / "scaling_replays.md").write_text(text)
        print(text)


if __name__ == "__main__":
    main()
