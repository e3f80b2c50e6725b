"""How the scripted herders scale with the number of herders M and sheep N.

Every (M, N) cell of ``--herders`` x ``--sheep`` (default M in {1, 2, 3, 5}, N in
{5, 10, 30, 100}) runs the same ``--episodes`` held-out starts (reset seeds ``--seed`` on) for
each policy:

* ``random``: uniform random continuous actions (one seeded Generator per cell);
* ``drive-from-behind``: :class:`policies.heuristic.DriveFromBehind`;
* ``strombom``: :class:`policies.heuristic.Strombom`, Strömbom et al.'s collect-and-drive;
* ``random@vector``, ``drive-from-behind@vector``, ``strombom@vector``: the same three on
  ``herding_v0.vector_env`` (numba physics, where the learned rows train), each sub-env from the
  pymunk row's start of the same reset seed (:mod:`benchmarks.scaling_vector`); the table puts
  them in a second table and names the cells where the two backends' success rates part beyond
  their intervals;
* ``aa-independent`` and ``aa-dtb-independent`` (learned, tabular): one AA Q-learner (the
  paper's grid) or one AA+DTB learner (its decision tree, literal Table I) per herder, with
  abstract actions and the single-herder benchmark's learner parameters, each on its own
  herder's ``(d1, d2, theta)`` and the team reward, trained in lockstep on
  ``herding_v0.vector_env`` for ``--learn-trials`` trials per seed (``--learn-seeds``), then
  run greedily; only in the cells of ``--learn-herders`` x ``--learn-sheep`` (AA) and
  ``--tree-herders`` x ``--tree-sheep`` (AA+DTB; others: ``-``). The trained learners are
  saved to ``policies/`` under ``--out``;
* ``aa-distilled-independent`` (learned, tabular): each herder's AA learner of the same seed
  distilled into its own CART tree (:mod:`benchmarks.tabular_learners`), in the cells of
  ``--distil-herders`` x ``--distil-sheep``;
* ``ippo-benchmarl``, ``mappo-benchmarl``, ``ippo-cleanrl`` (learned, deep):
  BenchMARL's IPPO and MAPPO (centralised critic on the env's global state) and the
  CleanRL-style IPPO of :mod:`policies.ippo_vector`, trained on the vector env with continuous
  actions for ``--deep-steps`` env steps per seed (``--learn-seeds``), then run with their
  deterministic (mean) actions; only in the cells of ``--deep-herders`` x ``--deep-sheep``
  (:mod:`benchmarks.deep_learners` gives their settings). Each seed's result is written to
  ``deep/`` as it finishes, so a killed cell resumes at its next seed.

on ``herding_v0.parallel_env`` (the reference pymunk dynamics, constrained starts, continuous
actions for the scripted herders and abstract ones for AA, episodes of at most
``--max-cycles`` steps). A learned row pools its seeds' episodes (``--episodes`` per seed). It
reports each cell's success rate with its 95% Wilson interval and the mean time to goal of the
successful episodes with a 95% normal interval, as a table (``scaling.md``) and one success
heat map per policy (``scaling.png``). Cells are written to ``cells.jsonl`` as they finish; a
rerun with the same settings continues after the last finished cell (a row with other settings
into the same ``--out`` is refused; a learned cell killed while training is trained again).
Each row keeps the settings it ran with (starts, episode length; a learned row also its seeds
and trials), so a later invocation into the same ``--out`` may ask for more policies or cells
and reuses the rows it shares, but a row run with other settings is refused. ``--table-only``
runs nothing and writes the table and figure of the rows finished so far (the table names the
cells still to run). The cells are independent (each a function of its policy, M, N and the
settings), so ``--workers K`` runs K at once in local processes and ``--ray-address ADDRESS``
runs them as Ray tasks on a cluster (the ``ray`` extra), with the same rows as one process.

    python -m benchmarks.scaling --docs docs
    python -m benchmarks.scaling --ray-address auto --docs docs   # on a running Ray cluster
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.deep_learners import DEEP, deep_settings, evaluation_returns, train_deep
from benchmarks.outputs import append_row, finished_rows
from benchmarks.processes import add_parallel_arguments, hold, run_each
from benchmarks.scaling_vector import HEURISTICS, SCRIPTED, VECTOR_SUFFIX, scripted_on_vector
from benchmarks.stats import mean_ci, wilson
from benchmarks.tabular_learners import (
    DISTILLED,
    TABULAR,
    distil_settings,
    distil_teams,
    greedy_team,
    save_teams,
    train_independent,
)
from herd_marl.envs import herding_v0

__all__ = ["CELL_GROUPS", "LEARNED", "POLICIES", "evaluate_cell", "main", "run"]

ON_VECTOR = tuple(f"{p}{VECTOR_SUFFIX}" for p in SCRIPTED)
"""The scripted rows again on the vector env (:mod:`benchmarks.scaling_vector`)."""
POLICIES = (*SCRIPTED, *ON_VECTOR, *TABULAR, DISTILLED, *DEEP)
LEARNED = (*TABULAR, DISTILLED, *DEEP)
NAN_KEYS = ("time_to_goal_s", "time_ci")
"""The row fields that are NaN when no episode reached the goal (``null`` in ``cells.jsonl``)."""
CELL_GROUPS = {
    "aa-independent": "learn",
    "aa-dtb-independent": "tree",
    DISTILLED: "distil",
    **dict.fromkeys(DEEP, "deep"),
}
"""Which ``--<group>-herders`` / ``--<group>-sheep`` flags choose a learned row's cells."""
Policy = Callable[[Any, dict[str, Any], dict[str, Any]], dict[str, Any]]
"""(env, observations, infos) -> the actions of every live herder."""


def _policy(name: str, seed: int) -> Policy:
    """The scripted policy called ``name``; ``random`` draws from ``seed``."""
    if name in HEURISTICS:
        heuristic = HEURISTICS[name]()
        return lambda env, observations, infos: heuristic(env)
    rng = np.random.default_rng(seed)
    return lambda env, observations, infos: {
        a: rng.uniform(-1.0, 1.0, 2).astype(np.float32) for a in env.agents
    }


def _random_seed(seed: int, m: int, n: int) -> int:
    """The seed of the ``random`` row's actions in cell (M, N): its own stream per cell."""
    return seed + 1_000_003 * m + 7_919 * n


def _episodes(env: Any, act: Policy, episodes: int, seed: int) -> tuple[int, list[float]]:
    """Successes and times to goal of ``act`` over the starts ``seed`` .. ``seed + episodes``."""
    dt = env.unwrapped.task.world_params.dt
    successes = 0
    times: list[float] = []
    for e in range(episodes):
        observations, infos = env.reset(seed=seed + e)
        steps = 0
        success = False
        while env.agents:
            observations, *_, infos = env.step(act(env, observations, infos))
            steps += 1
            success = bool(next(iter(infos.values()))["success"]) if infos else success
        successes += success
        if success:
            times.append(steps * dt)
    return successes, times


def _deep_seed(
    policy: str,
    m: int,
    n: int,
    seed: int,
    episodes: int,
    start: int,
    max_cycles: int,
    learn: dict[str, Any],
    folder: Path,
) -> dict[str, Any]:
    """One deep learner's seed in cell (M, N): trained and run on the held-out starts, or read
    back from ``folder/deep`` if an earlier invocation finished it with the same settings."""
    path = folder / "deep" / f"{policy}_M{m}_N{n}_seed{seed}.json"
    settings = {
        "deep_steps": learn["deep_steps"],
        "episodes": episodes,
        "start": start,
        "max_cycles": max_cycles,
        "hyperparameters": deep_settings(policy),
    }
    if path.exists():
        saved = json.loads(path.read_text())
        if saved["settings"] == settings:
            return saved
    act, info = train_deep(
        policy, m, n, seed, learn["deep_steps"], max_cycles, folder / "benchmarl"
    )
    env = herding_v0.parallel_env(
        num_herders=m, num_sheep=n, action_type="continuous", max_cycles=max_cycles
    )
    successes, times = _episodes(env, act, episodes, start)
    env.close()
    result = {"settings": settings, "successes": successes, "times": times, **info}
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".json.tmp")
    partial.write_text(json.dumps(result, indent=2))
    partial.replace(path)  # a kill leaves the old file or the new one, never half of one
    return result


def evaluate_cell(
    policy: str,
    m: int,
    n: int,
    episodes: int,
    seed: int,
    max_cycles: int,
    learn: dict[str, Any] | None = None,
    folder: Path | None = None,
) -> dict[str, Any]:
    """Success and time to goal of ``policy`` over ``episodes`` starts of an (M, N) cell
    (a learned policy: trained first as ``learn`` says, its seeds' episodes pooled; a deep one
    keeps each seed's result in ``folder``)."""
    extra: dict[str, Any] = {}
    if policy in DEEP:
        if learn is None or folder is None:
            raise ValueError(f"policy={policy!r} needs learn= and folder=")
        runs = [
            _deep_seed(policy, m, n, s, episodes, seed, max_cycles, learn, folder)
            for s in learn["seeds"]
        ]
        results = [(r["successes"], r["times"]) for r in runs]
        extra = {
            "seeds": list(learn["seeds"]),
            "deep_steps": learn["deep_steps"],
            "training_env_steps": sum(r["env_steps"] for r in runs),
            "train_seconds": [r["train_seconds"] for r in runs],
        }
    elif policy in LEARNED:
        if learn is None:
            raise ValueError(f"policy={policy!r} needs learn=")
        method = "aa-independent" if policy == DISTILLED else policy
        teams, env_steps = train_independent(
            method, m, n, learn["seeds"], learn["trials"], max_cycles
        )
        if policy == DISTILLED:
            teams, notes = distil_teams(teams, m, n, learn["seeds"], max_cycles)
        if folder is not None:
            save_teams(folder / "policies", policy, m, n, learn["seeds"], teams)
        env = herding_v0.parallel_env(
            num_herders=m, num_sheep=n, action_type="abstract", max_cycles=max_cycles
        )
        results = [_episodes(env, greedy_team(team), episodes, seed) for team in teams]
        env.close()
        extra = {
            "seeds": list(learn["seeds"]),
            "trials": learn["trials"],
            "training_env_steps": env_steps,
        }
        if policy in TABULAR:
            extra["visited_states"] = [[team[a].visited for a in sorted(team)] for team in teams]
        if policy != "aa-independent":  # trees: their leaves (a grid's are all its cells)
            extra["leaves"] = [[team[a].n_states for a in sorted(team)] for team in teams]
        if policy == DISTILLED:
            extra["distillation"] = notes
    elif policy in ON_VECTOR:
        scripted = policy.removesuffix(VECTOR_SUFFIX)
        results = [
            scripted_on_vector(scripted, m, n, episodes, seed, max_cycles, _random_seed(seed, m, n))
        ]
    else:
        env = herding_v0.parallel_env(
            num_herders=m, num_sheep=n, action_type="continuous", max_cycles=max_cycles
        )
        act = _policy(policy, _random_seed(seed, m, n))
        results = [_episodes(env, act, episodes, seed)]
        env.close()
    if policy in LEARNED:
        extra["seed_success_rates"] = [k / episodes for k, _ in results]
    successes = sum(k for k, _ in results)
    times = [t for _, ts in results for t in ts]
    total = episodes * len(results)
    low, high = wilson(successes, total)
    t_low, t_high = mean_ci(np.asarray(times)) if times else (math.nan, math.nan)
    return {
        "policy": policy,
        "num_herders": m,
        "num_sheep": n,
        "episodes": total,
        "success_rate": successes / total,
        "success_ci": [low, high],
        "time_to_goal_s": float(np.mean(times)) if times else math.nan,
        "time_ci": [t_low, t_high],
        **extra,
    }


def _row_settings(policy: str, args: argparse.Namespace) -> dict[str, Any]:
    """What a row of ``policy`` depends on besides its (M, N): the starts and episode length,
    and for a learned policy its seeds and training trials."""
    settings: dict[str, Any] = {
        "episodes": args.episodes,
        "seed": args.seed,
        "max_cycles": args.max_cycles,
    }
    if policy in ON_VECTOR:
        settings["backend"] = "numba"
    if policy in DEEP:
        settings |= {
            "learn_seeds": list(args.learn_seeds),
            "deep_steps": args.deep_steps,
            "hyperparameters": deep_settings(policy),
        }
    elif policy in LEARNED:
        settings |= {"learn_seeds": list(args.learn_seeds), "learn_trials": args.learn_trials}
        if policy == DISTILLED:
            settings["distil"] = distil_settings()
    return settings


def _cells(policy: str, args: argparse.Namespace) -> tuple[list[int], list[int]]:
    """The (herders, sheep) a learned ``policy`` runs on: ``--<group>-herders`` and
    ``--<group>-sheep`` of its group in :data:`CELL_GROUPS`."""
    group = CELL_GROUPS[policy]
    return list(getattr(args, f"{group}_herders")), list(getattr(args, f"{group}_sheep"))


def _runs(policy: str, m: int, n: int, args: argparse.Namespace) -> bool:
    """True if the cell (M, N) has a row for ``policy`` (learned ones: their cells only)."""
    if policy not in LEARNED:
        return True
    herders, sheep = _cells(policy, args)
    return m in herders and n in sheep


def _keys(args: argparse.Namespace) -> list[tuple[str, int, int]]:
    """The (policy, M, N) rows ``args`` ask for, in the order they run."""
    return [
        (p, m, n)
        for m in args.herders
        for n in args.sheep
        for p in args.policies
        if _runs(p, m, n, args)
    ]


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Every cell (reading the finished ones from ``--out``); the rows in cell order. With
    ``--table-only`` nothing runs: the rows already in ``--out``."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cells = out / "cells.jsonl"
    keys = _keys(args)
    rows = finished_rows(cells, NAN_KEYS)
    done = {(r["policy"], r["num_herders"], r["num_sheep"]): r for r in rows}
    for key in keys:
        if key in done and done[key].get("settings") != _row_settings(key[0], args):
            raise SystemExit(
                f"{cells} holds the cell {key} run with other settings "
                f"({done[key].get('settings')}); give another --out or remove it"
            )
    learn = {
        "seeds": list(args.learn_seeds),
        "trials": args.learn_trials,
        "deep_steps": args.deep_steps,
    }
    if args.table_only:
        return [done[key] for key in keys if key in done]
    todo = [key for key in keys if key not in done]
    specs = [
        CellSpec(key, args.episodes, args.seed, args.max_cycles, learn, str(out)) for key in todo
    ]
    parts = run_each(run_cell, specs, args.workers, args.ray_address)
    with cells.open("a") as f, tqdm(total=len(keys), initial=len(keys) - len(todo)) as bar:
        for i, row in parts:
            row["settings"] = _row_settings(todo[i][0], args)
            append_row(f, row)
            done[todo[i]] = row
            bar.set_postfix_str(f"last: {todo[i][0]} M={todo[i][1]} N={todo[i][2]}")
            bar.update()
    return [done[key] for key in keys]


@dataclass(frozen=True)
class CellSpec:
    """One cell of the study, as :func:`run_cell` takes it (here, in a pool or on Ray)."""

    key: tuple[str, int, int]
    episodes: int
    seed: int
    max_cycles: int
    learn: dict[str, Any]
    folder: str


def run_cell(spec: CellSpec) -> dict[str, Any]:
    """The row of ``spec``'s cell: :func:`evaluate_cell`, a function of the spec alone."""
    policy, m, n = spec.key
    return evaluate_cell(
        policy, m, n, spec.episodes, spec.seed, spec.max_cycles, spec.learn, Path(spec.folder)
    )


def _cell(row: dict[str, Any]) -> str:
    low, high = row["success_ci"]
    text = f"{row['success_rate']:.2f} [{low:.2f}, {high:.2f}]"
    if not math.isnan(row["time_to_goal_s"]):
        text += f", {row['time_to_goal_s']:.1f} s"
    return text


def _ints(values: Sequence[int]) -> str:
    return " ".join(map(str, values))


_LEARNED_TEXT = {
    "aa-independent": "M independent AA learners, {trials} training trials per seed on the "
    "vector env",
    "aa-dtb-independent": "M independent AA+DTB learners (literal Table I), {trials} training "
    "trials per seed on the vector env",
    DISTILLED: "each herder's AA learner ({trials} training trials per seed on the vector env) "
    "distilled into its own CART tree on the PettingZoo env, the size chosen on validation starts",
    "ippo-benchmarl": "BenchMARL's IPPO (shared actor and critic), {budget} on the vector env",
    "mappo-benchmarl": "BenchMARL's MAPPO (critic on the global state), {budget} on the vector env",
    "ippo-cleanrl": "the CleanRL-style IPPO (policies.ippo_vector), {budget} on the vector env",
}
"""What each learned row is, for the table's notes."""


def _learned_note(rows: list[dict[str, Any]], policy: str, args: argparse.Namespace) -> str:
    """The note under the table on a learned row: what trained, its budget, its cells and its
    success by seed."""
    mine = [r for r in rows if r["policy"] == policy]
    deep = policy in DEEP
    herders, sheep = _cells(policy, args)
    what = _LEARNED_TEXT[policy].format(
        trials=args.learn_trials,
        budget=f"a budget of {args.deep_steps:,} env steps per seed (whole batches)",
    )
    steps = sorted(r["training_env_steps"] for r in mine)
    budget = "no cell run yet"
    if steps:
        span = f"{steps[0]:,}" if steps[0] == steps[-1] else f"{steps[0]:,} to {steps[-1]:,}"
        budget = f"{span} env steps per cell, its seeds together"
    acting = "deterministic (mean) actions" if deep else "greedy"
    seeds = "; ".join(
        f"M = {r['num_herders']}, N = {r['num_sheep']}: "
        + " ".join(f"{v:.2f}" for v in r["seed_success_rates"])
        for r in mine
    )
    return (
        f"{policy}: {what} (seeds {_ints(args.learn_seeds)}; {budget}), "
        f"{acting} on the same starts, {len(args.learn_seeds)} x {args.episodes} episodes "
        f"pooled; run in the cells M in {{{', '.join(map(str, herders))}}} x N in "
        f"{{{', '.join(map(str, sheep))}}} only. Success by seed: {seeds}."
        + _last_evaluations(mine, policy, args)
    )


def _last_evaluations(rows: list[dict[str, Any]], policy: str, args: argparse.Namespace) -> str:
    """For a BenchMARL row, the mean return of BenchMARL's last own evaluation of each seed
    (from its marl-eval JSON under ``--out``), a sign of whether a seed had converged."""
    found, counts = [], set()
    for r in rows:
        m, n = r["num_herders"], r["num_sheep"]
        last = []
        for seed in r["seeds"]:
            path = Path(args.out) / "deep" / f"{policy}_M{m}_N{n}_seed{seed}.json"
            saved = json.loads(path.read_text()) if path.exists() else {}
            returns = evaluation_returns(Path(args.out), saved)
            counts.add(len(returns))
            last.append(f"{returns[-1]:.1f}" if returns else "-")
        if any(v != "-" for v in last):
            found.append(f"M = {m}, N = {n}: " + " ".join(last))
    if not found:
        return ""
    settings = deep_settings(policy)
    runs = "/".join(str(k) for k in sorted(counts - {0}))
    return (
        f" Return of BenchMARL's last own evaluation by seed ({settings['evaluation_episodes']} "
        f"episodes, the last of {runs} over the run, rewards scaled by "
        f"{settings['reward_scale']}): " + "; ".join(found) + "."
    )


def _table(rows: list[dict[str, Any]], policies: list[str], args: argparse.Namespace) -> list[str]:
    """One line per (M, N), one column per policy: success [95% CI], mean time to goal."""
    lines = [
        "| M herders | N sheep | " + " | ".join(policies) + " |",
        "|---:|---:|" + "---|" * len(policies),
    ]
    by_key = {(r["policy"], r["num_herders"], r["num_sheep"]): r for r in rows}
    for m in args.herders:
        for n in args.sheep:
            cells = [_cell(by_key[(p, m, n)]) if (p, m, n) in by_key else "-" for p in policies]
            lines.append(f"| {m} | {n} | " + " | ".join(cells) + " |")
    return lines


def _pairs(rows: list[dict[str, Any]], policy: str) -> list[tuple[dict, dict]]:
    """(pymunk row, vector row) of every cell where both ``policy`` (a vector row) and its
    scripted twin ran."""
    base = policy.removesuffix(VECTOR_SUFFIX)
    by_key = {(r["policy"], r["num_herders"], r["num_sheep"]): r for r in rows}
    return [
        (by_key[(base, m, n)], row)
        for (p, m, n), row in by_key.items()
        if p == policy and (base, m, n) in by_key
    ]


def _vector_note(rows: list[dict[str, Any]], policies: list[str]) -> str:
    """The note under the vector-env table: what it is and where the backends part."""
    pairs = [(p, pair) for p in policies for pair in _pairs(rows, p)]
    apart = [
        f"{p.removesuffix(VECTOR_SUFFIX)} at M = {v['num_herders']}, N = {v['num_sheep']} "
        f"({b['success_rate']:.2f} on pymunk, {v['success_rate']:.2f} on the vector env)"
        for p, (b, v) in pairs
        if v["success_ci"][1] < b["success_ci"][0] or b["success_ci"][1] < v["success_ci"][0]
    ]
    if not pairs:
        verdict = "No cell has its pymunk row yet to compare with."
    elif apart:
        verdict = (
            f"Of the {len(pairs)} (policy, cell) pairs run on both backends, the success rates "
            f"have disjoint 95% intervals in {len(apart)}: " + "; ".join(apart) + "."
        )
    else:
        verdict = (
            f"In none of the {len(pairs)} (policy, cell) pairs run on both backends do the "
            "success rates have disjoint 95% intervals."
        )
    return (
        "The same scripted herders on herding_v0.vector_env (numba physics, where the learned "
        "rows train), each sub-env started from the positions of the held-out start above "
        "(the same reset seeds), its first episode counted. " + verdict
    )


def to_markdown(rows: list[dict[str, Any]], args: argparse.Namespace) -> str:
    """The table on pymunk (one line per (M, N), one column per policy), the scripted rows on
    the vector env in a second table, the notes on the learned rows and the command."""
    policies = list(args.policies)
    on_pymunk = [p for p in policies if p not in ON_VECTOR]
    on_vector = [p for p in policies if p in ON_VECTOR]
    lines = _table(rows, on_pymunk, args)
    herders = " ".join(str(m) for m in args.herders)
    sheep = " ".join(str(n) for n in args.sheep)
    lines += [
        "",
        f"Success rate [95% Wilson interval] and mean time to goal of the successful episodes "
        f"over {args.episodes} held-out starts per cell (reset seeds {args.seed}-"
        f"{args.seed + args.episodes - 1}, the same for every policy), herding_v0 on the pymunk "
        f"world, constrained starts, episodes of at most {args.max_cycles} steps; continuous "
        f"actions, but abstract ones (the paper's six commands) for the tabular rows.",
    ]
    if on_vector:
        lines += ["", *_table(rows, on_vector, args), "", _vector_note(rows, on_vector)]
    command = (
        f"python -m benchmarks.scaling --herders {herders} --sheep {sheep} "
        f"--episodes {args.episodes} --seed {args.seed} --max-cycles {args.max_cycles} "
        f"--policies {' '.join(policies)}"
    )
    if any(p in LEARNED for p in policies):
        command += f" --learn-seeds {_ints(args.learn_seeds)}"
    lines += [line for p in policies if p in LEARNED for line in ("", _learned_note(rows, p, args))]
    for group in dict.fromkeys(CELL_GROUPS[p] for p in policies if p in LEARNED):
        herders_of, sheep_of = getattr(args, f"{group}_herders"), getattr(args, f"{group}_sheep")
        command += f" --{group}-herders {_ints(herders_of)} --{group}-sheep {_ints(sheep_of)}"
    if any(p in TABULAR or p == DISTILLED for p in policies):
        command += f" --learn-trials {args.learn_trials}"
    if any(p in DEEP for p in policies):
        command += f" --deep-steps {args.deep_steps}"
    have = {(r["policy"], r["num_herders"], r["num_sheep"]) for r in rows}
    missing = [key for key in _keys(args) if key not in have]
    if missing:
        lines += [
            "",
            "Not run yet (the command below runs them, keeping the rows above): "
            + ", ".join(f"{p} at M = {m}, N = {n}" for p, m, n in missing)
            + ".",
        ]
    lines += ["", f"Regenerate: `{command} --docs docs`."]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], args: argparse.Namespace, path: Path) -> None:
    """One heat map of the success rate per policy, M down and N across, values written in, a
    grey cell where the policy did not run (:func:`benchmarks.scaling_figure.draw_heatmap`)."""
    import matplotlib.pyplot as plt

    from benchmarks.scaling_figure import draw_heatmap

    fig = draw_heatmap(rows, args.policies, args.herders, args.sheep, args.episodes)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_from_table(table: Path, path: Path) -> list[dict[str, Any]]:
    """Draw ``path`` (``scaling.png``) from a table this module wrote (``scaling.md``), which
    holds every number the heat map shows; returns the rows read back."""
    from benchmarks.scaling_figure import read_table

    rows, table_args = read_table(table)
    plot(rows, table_args, path)
    return rows


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n", 1)[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--herders", type=int, nargs="+", default=[1, 2, 3, 5], help="values of M (herders)"
    )
    parser.add_argument(
        "--sheep", type=int, nargs="+", default=[5, 10, 30, 100], help="values of N (sheep)"
    )
    parser.add_argument(
        "--policies",
        nargs="+",
        default=[p for p in POLICIES if p not in LEARNED],
        choices=POLICIES,
        help="policies to run in every cell (the learned ones only in their own cells)",
    )
    parser.add_argument("--episodes", type=int, default=50, help="held-out starts per cell")
    parser.add_argument("--seed", type=int, default=30_000, help="first reset seed")
    parser.add_argument("--max-cycles", type=int, default=400, help="steps per episode at most")
    parser.add_argument("--out", default="results/scaling", help="output folder")
    add_parallel_arguments(parser, "cells")
    parser.add_argument(
        "--docs", default=None, help="also write scaling.md and scaling.png here; None: not copied"
    )
    parser.add_argument(
        "--figure-from",
        type=Path,
        default=None,
        metavar="TABLE",
        help="run nothing: redraw scaling.png (into --docs, else --out) from a table this "
        "benchmark wrote (e.g. docs/scaling.md), with the cells and policies of its command",
    )
    parser.add_argument(
        "--table-only",
        action="store_true",
        help="run nothing: write the table and figure of the rows already in --out",
    )
    parser.add_argument(
        "--learn-herders", type=int, nargs="+", default=[2, 3], help="M of the AA learners' cells"
    )
    parser.add_argument(
        "--learn-sheep",
        type=int,
        nargs="+",
        default=[5, 10, 30],
        help="N of the AA learners' cells",
    )
    parser.add_argument(
        "--learn-seeds",
        type=int,
        nargs="+",
        default=[0, 1, 2],
        help="seeds of every learned policy (tabular and deep)",
    )
    parser.add_argument("--learn-trials", type=int, default=5000, help="training trials per seed")
    parser.add_argument(
        "--tree-herders", type=int, nargs="+", default=[2, 3], help="M of the AA+DTB cells"
    )
    parser.add_argument(
        "--tree-sheep", type=int, nargs="+", default=[5, 10, 30], help="N of the AA+DTB cells"
    )
    parser.add_argument(
        "--distil-herders", type=int, nargs="+", default=[2, 3], help="M of the distilled cells"
    )
    parser.add_argument(
        "--distil-sheep",
        type=int,
        nargs="+",
        default=[5, 10, 30],
        help="N of the distilled cells",
    )
    parser.add_argument(
        "--deep-herders", type=int, nargs="+", default=[2, 3], help="M of the deep learners' cells"
    )
    parser.add_argument(
        "--deep-sheep", type=int, nargs="+", default=[30], help="N of the deep learners' cells"
    )
    parser.add_argument(
        "--deep-steps", type=int, default=200_000, help="env steps per seed of a deep learner"
    )
    args = parser.parse_args(argv)
    if args.learn_trials < 1 or any(s < 0 for s in args.learn_seeds):
        parser.error("--learn-trials must be >= 1 and --learn-seeds non-negative")
    if args.deep_steps < 4096:
        parser.error(f"--deep-steps {args.deep_steps} is not valid; expected >= 4096 (a batch)")
    if len(set(args.learn_seeds)) != len(args.learn_seeds):
        parser.error(f"--learn-seeds {args.learn_seeds} repeats a seed")
    groups = dict.fromkeys(CELL_GROUPS.values())
    cell_flags = [f"{g}_{k}" for g in groups for k in ("herders", "sheep")]
    for name in ("herders", "sheep", *cell_flags):
        bad = [v for v in getattr(args, name) if v < 1]
        if bad:
            flag = name.replace("_", "-")
            parser.error(f"--{flag} {bad} is not valid; expected integers >= 1")
    if args.episodes < 1 or args.max_cycles < 1:
        parser.error("--episodes and --max-cycles must be >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    if args.figure_from is not None:
        folder = Path(args.docs or args.out)
        folder.mkdir(parents=True, exist_ok=True)
        try:
            rows = figure_from_table(args.figure_from, folder / "scaling.png")
        except (OSError, ValueError) as error:
            raise SystemExit(f"--figure-from {args.figure_from}: {error}") from error
        print(f"{folder / 'scaling.png'}: {len(rows)} cells from {args.figure_from}")
        return
    with hold(args.out):
        rows = run(args)
        text = to_markdown(rows, args)
        out = Path(args.out)
        (out / "scaling.md").write_text(text)
        plot(rows, args, out / "scaling.png")
        if args.docs:
            docs = Path(args.docs)
            docs.mkdir(parents=True, exist_ok=True)
            (docs / "scaling.md").write_text(text)
            plot(rows, args, docs / "scaling.png")
        print(text)


if __name__ == "__main__":
    main()
