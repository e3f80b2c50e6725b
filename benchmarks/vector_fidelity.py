"""How closely the vector env's numba physics follows the pymunk world (the fidelity reference).

Four comparisons, each on common starts for both backends of ``herding_v0.vector_env``:

1. **No contact**: from starts where no bodies touch (settled flock, herder far off and still,
   then circling), the largest position gap between backends over 100 steps. Both integrate the
   same velocities, so it should be rounding (bound 1e-9 m).
2. **Drive-from-behind**: the scripted heuristic (``policies.heuristic.DriveFromBehind``, with
   continuous actions) from the same starts on both backends: success rate and mean time to goal
   with 95% CIs (bounds: success within 0.03, mean time within 5%).
3. **Flock spacing at rest**: flocks dropped as tight random clusters (so contacts push them
   apart first), left to settle with the herder far away: mean nearest-neighbour distance
   (bound 0.01 m).
4. **AA training**: tabular Q-learning with the paper's abstract actions, ``--trials`` trials
   from the same starts and learner seeds on each backend (the pymunk side is
   ``herding_v0.parallel_env`` itself): success rate per block of trials with 95% CIs; the curves
   agree when every block's difference lies inside the CI of that difference.

Outputs (``--out``, default ``results/vector_fidelity``): ``fidelity.json`` (every number,
written after each part so a run keeps what it finished and resumes after the last part done),
``fidelity.md`` and ``fidelity.png``; ``--docs DIR`` copies the table and figure there
(``--docs docs`` publishes ``docs/vector_fidelity.md`` and ``docs/vector_fidelity.png``).

Usage::

    python -m benchmarks.vector_fidelity                  # the full comparison, a few minutes
    python -m benchmarks.vector_fidelity --docs docs      # the same, and publish to docs/
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.outputs import unusable_folder
from benchmarks.processes import add_parallel_arguments, hold, run_each
from benchmarks.stats import mean_ci, t975, wilson
from benchmarks.task_fidelity import hunting_outcomes, tracking_outcomes
from herd_marl.envs import herding_v0
from herd_marl.wrappers.vector_parallel import VectorParallelEnv

__all__ = [
    "aa_curves",
    "common_starts",
    "first_episodes",
    "heuristic_actions",
    "main",
    "no_contact_gap",
    "policy_outcomes",
    "spacing_at_rest",
    "touching",
]

BACKENDS = ("numba", "pymunk")


def common_starts(num: int, seed: int, **kwargs: Any) -> tuple[np.ndarray, np.ndarray]:
    """(herders (num, M, 2), sheep (num, N, 2)) of ``num`` starts of the vector env's sampler."""
    env = herding_v0.vector_env(num, seed=seed, **kwargs)
    env.reset()
    return env.herder_positions, env.sheep_positions


def touching(env: Any) -> np.ndarray:
    """(B,) whether any two bodies of each sub-env of ``env``, or a body and the wall, touch."""
    wp = env.task.world_params
    m = env.num_herders
    pos = np.concatenate([env.herder_positions, env.sheep_positions], axis=1)
    radius = np.array([wp.herder_radius] * m + [wp.sheep_radius] * env.num_sheep)
    gap = np.hypot(*(pos[:, :, None] - pos[:, None]).transpose(3, 0, 1, 2))
    reach = radius[:, None] + radius[None]
    np.fill_diagonal(reach, 0.0)
    near_wall = np.hypot(*pos.transpose(2, 0, 1)) + radius > wp.arena_radius
    return np.any(gap < reach, axis=(1, 2)) | np.any(near_wall, axis=1)


def no_contact_gap(starts: int = 20, steps: int = 100, seed: int = 0) -> dict[str, Any]:
    """Largest position gap (m) between the backends over ``steps`` steps from contact-free
    starts: the flock settled near the centre, the herder 2 m off; it waits 30 steps, then
    goes around the flock (abstract action 3). Runs in which pymunk bodies touched are dropped
    (counted in ``touched``)."""
    rng = np.random.default_rng(seed)
    herders, sheep = common_starts(starts, seed)
    sheep = sheep - sheep.mean(axis=1, keepdims=True) + rng.uniform(-0.5, 0.5, (starts, 1, 2))
    angle = rng.uniform(0.0, 2.0 * math.pi, starts)
    herders = (
        sheep.mean(axis=1, keepdims=True)
        + 2.0 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)[:, None]
    )
    options = {"herder_positions": herders, "sheep_positions": sheep}
    envs = {b: herding_v0.vector_env(starts, backend=b, seed=seed) for b in BACKENDS}
    for env in envs.values():
        env.reset(options=options)
    touched = np.zeros(starts, dtype=bool)
    gap = np.zeros(starts)
    for t in range(steps):
        actions = np.full((starts, 1), 5 if t < 30 else 3)
        for env in envs.values():
            env.step(actions)
        touched |= touching(envs["pymunk"])
        both = [
            np.concatenate([e.herder_positions, e.sheep_positions], axis=1) for e in envs.values()
        ]
        gap = np.maximum(gap, np.max(np.abs(both[0] - both[1]), axis=(1, 2)))
    kept = ~touched
    return {
        "starts": starts,
        "steps": steps,
        "touched": int(touched.sum()),
        "max_gap_m": float(gap[kept].max()) if kept.any() else math.nan,
    }


POLICIES = {"drive-from-behind": 0.6, "push-from-behind": 0.0}
"""Scripted herders of :func:`policy_outcomes`: ``policies.heuristic.DriveFromBehind`` with its
default standoff of 0.6 m from the flock's edge (bodies seldom touch) and with none, so that the
herder drives at the flock's edge and pushes into sheep (contacts every few steps)."""


def policy_outcomes(
    policy: str,
    starts: int = 1000,
    seed: int = 1,
    start: str = "unconstrained",
    num_sheep: int = 5,
    num_herders: int = 1,
    numba_iterations: int | None = None,
) -> dict[str, Any]:
    """A scripted ``policy`` (a key of :data:`POLICIES`) on both backends from the same
    ``starts``: per backend the success rate (95% Wilson CI) and mean time to goal in steps
    (95% normal CI) of the first episode of every sub-env, and on the pymunk side the share of
    sub-env steps in which some bodies touched. ``numba_iterations`` sets the numba backend's
    ``solver_iterations`` (None: the default, as pymunk's)."""
    from policies.heuristic import DriveFromBehind

    heuristic = DriveFromBehind(standoff=POLICIES[policy])
    kwargs = {
        "num_sheep": num_sheep,
        "num_herders": num_herders,
        "start": start,
        "action_type": "continuous",
    }
    herders, sheep = common_starts(starts, seed, **kwargs)
    out: dict[str, Any] = {
        "policy": policy,
        "starts": starts,
        "start": start,
        "num_sheep": num_sheep,
    }
    if num_herders > 1 or numba_iterations is not None:  # the contact-heavy cells
        out |= {"num_herders": num_herders, "numba_iterations": numba_iterations}
    for backend in BACKENDS:
        physics = {}
        if backend == "numba" and numba_iterations is not None:
            physics = {"solver_iterations": numba_iterations}
        env = herding_v0.vector_env(starts, backend=backend, seed=seed, **kwargs, **physics)
        env.reset(options={"herder_positions": herders, "sheep_positions": sheep})
        contacts = [0]

        def count_contacts(env: Any, ended: np.ndarray, contacts: list[int] = contacts) -> None:
            contacts[0] += int(np.sum(touching(env) & ~ended))  # sub-env steps in contact

        success, steps = first_episodes(
            env,
            lambda env: heuristic_actions(heuristic, env),
            desc=f"{policy}, {backend}",
            after_step=count_contacts if backend == "pymunk" else None,
        )
        contact_steps = contacts[0]
        times = steps[success].astype(np.float64)
        out[backend] = {
            "success": float(success.mean()),
            "success_ci": list(wilson(int(success.sum()), starts)),
            "time_to_goal": float(times.mean()) if times.size else math.nan,
            "time_to_goal_ci": list(mean_ci(times)),
        }
        if backend == "pymunk":
            out["contact_share"] = contact_steps / max(1, int(steps.sum()))
    return out


def heuristic_actions(heuristic: Any, env: Any) -> np.ndarray:
    """The continuous actions (B, M, 2) of a scripted herder (``DriveFromBehind``, ``Strombom``:
    anything with ``task_actions``) in every sub-env of the vector env ``env``."""
    pairs = zip(env.herder_positions, env.sheep_positions, strict=True)
    return np.stack([heuristic.task_actions(env.task, h, s) for h, s in pairs])


def first_episodes(
    env: Any,
    actions_of: Callable[[Any], np.ndarray],
    desc: str | None = None,
    after_step: Callable[[Any, np.ndarray], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(success (B,) bool, steps (B,) int) of the first episode of every sub-env of the reset
    vector env ``env``, each step playing ``actions_of(env)``; later episodes (a sub-env that
    ends is reset at once) are ignored, and stepping stops once every sub-env has ended.
    ``after_step(env, ended)`` runs after each step, with the sub-envs ended before it."""
    ended = np.zeros(env.num_envs, dtype=bool)
    success = np.zeros(env.num_envs, dtype=bool)
    steps = np.zeros(env.num_envs, dtype=np.int64)
    for t in tqdm(range(env.max_cycles), desc=desc, leave=False, disable=desc is None):
        infos = env.step(actions_of(env))[-1]
        if after_step is not None:
            after_step(env, ended)
        new = infos["_final"] & ~ended
        success[new] = infos["success"][new]
        steps[new] = t + 1
        ended |= infos["_final"]
        if ended.all():
            break
    return success, steps


def spacing_at_rest(
    flocks: int = 100, num_sheep: int = 30, steps: int = 300, seed: int = 2
) -> dict[str, Any]:
    """Mean nearest-neighbour distance (m) of flocks dropped as tight clusters (uniform in a
    disc of radius 0.5 m about a random centre) and left ``steps`` steps with the herder
    still, 3 m from the arena centre on the side away from the flock."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.8, 0.8, (flocks, 1, 2))
    r = 0.5 * np.sqrt(rng.random((flocks, num_sheep, 1)))
    a = rng.uniform(0.0, 2.0 * math.pi, (flocks, num_sheep, 1))
    sheep = centre + np.concatenate([r * np.cos(a), r * np.sin(a)], axis=-1)
    away = -centre / np.maximum(np.hypot(*centre.transpose(2, 0, 1))[..., None], 1e-9)
    herders = 3.0 * away
    out: dict[str, Any] = {"flocks": flocks, "num_sheep": num_sheep, "steps": steps}
    for backend in BACKENDS:
        env = herding_v0.vector_env(flocks, num_sheep=num_sheep, backend=backend, seed=seed)
        env.reset(options={"herder_positions": herders, "sheep_positions": sheep})
        for _ in range(steps):
            env.step(np.full((flocks, 1), 5))
        out[backend] = float(np.mean(nearest_neighbour(env.sheep_positions)))
    out["difference_m"] = abs(out["numba"] - out["pymunk"])
    return out


def nearest_neighbour(sheep: np.ndarray) -> np.ndarray:
    """Per flock (B, N, 2), the mean distance of each sheep to its nearest neighbour (B,)."""
    d = np.hypot(*(sheep[:, :, None] - sheep[:, None]).transpose(3, 0, 1, 2))
    n = sheep.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=2).mean(axis=1)


def aa_curves(
    trials: int = 2000,
    seeds: tuple[int, ...] = (0, 1, 2, 3),
    block: int = 250,
    progress: bool = True,
) -> dict[str, Any]:
    """AA Q-learning for ``trials`` trials on each backend from the same starts and learner
    seeds: the training success per block of ``block`` trials, per seed, and its mean over
    seeds with a 95% t-interval.

    Two learning runs diverge whatever the physics (any rounding difference changes a greedy
    choice some time, and the runs part from there), and a run's success is correlated from
    block to block, so the spread that matters is the one between seeds: the curves agree in
    a block when the difference of the means lies inside the 95% interval of that difference
    (Welch's standard error, t with seeds - 1 degrees of freedom).
    """
    from benchmarks.single_herder.cases import training_seed
    from benchmarks.single_herder.methods import METHODS, make_learner
    from benchmarks.single_herder.settings import Settings
    from policies import run_episode

    if not 2 <= len(seeds) <= 9:
        raise ValueError(f"seeds={seeds!r}: expected 2 to 9 seeds")
    settings = Settings()
    env_kwargs = dict(settings.env)
    reference = herding_v0.parallel_env(action_type="abstract", **env_kwargs)
    max_cycles = env_kwargs.pop("max_cycles")
    vector = VectorParallelEnv(
        herding_v0.vector_env(1, backend="numba", max_cycles=max_cycles, **env_kwargs)
    )

    def start(seed: int, trial: int) -> dict[str, np.ndarray]:
        reference.reset(seed=training_seed(seed, trial))
        world = reference.unwrapped.world
        return {
            "herder_positions": world.herder_positions,
            "sheep_positions": world.sheep_positions,
        }

    envs = {"pymunk": reference, "numba": vector}
    out: dict[str, Any] = {"trials": trials, "block": block, "seeds": list(seeds)}
    t = t975(len(seeds) - 1)
    for backend, env in envs.items():
        per_seed = []
        for seed in seeds:
            q = make_learner(METHODS["AA"], seed, settings.learner, settings.grid, settings.tree)
            bar = tqdm(
                range(trials), desc=f"AA seed {seed}, {backend}", disable=not progress, leave=False
            )
            wins = [run_episode(env, q, options=start(seed, k)).success for k in bar]
            per_seed.append(np.array(wins).reshape(-1, block).mean(axis=1))
        runs = np.array(per_seed)
        mean = runs.mean(axis=0)
        sd = runs.std(axis=0, ddof=1)
        half = t * sd / math.sqrt(len(seeds))
        out[backend] = {
            "per_seed": runs.tolist(),
            "block_success": mean.tolist(),
            "block_ci": np.stack([mean - half, mean + half], axis=1).tolist(),
            "block_sd": sd.tolist(),
        }
    a, b = out["numba"], out["pymunk"]
    out["blocks_agree"] = [
        abs(a["block_success"][k] - b["block_success"][k])
        <= t * math.sqrt((a["block_sd"][k] ** 2 + b["block_sd"][k] ** 2) / len(seeds))
        for k in range(trials // block)
    ]
    return out


def to_markdown(result: dict[str, Any]) -> str:
    """The fidelity table (docs/vector_fidelity.md)."""
    lines = [
        "# Vector env fidelity: numba circle physics vs the pymunk world",
        "",
        "Regenerate: `python -m benchmarks.vector_fidelity --docs docs`.",
        "",
        "| comparison | numba | pymunk | difference | bound |",
        "|---|---|---|---|---|",
    ]
    nc = result.get("no_contact")
    if nc:
        lines.append(
            f"| no contact: largest position gap over {nc['steps']} steps "
            f"({nc['starts'] - nc['touched']} contact-free starts) | | | "
            f"{nc['max_gap_m']:.1e} m | <= 1e-9 m |"
        )
    for key in PARTS:
        h = result.get(key)
        if not key.startswith("policy") or not h:
            continue
        if "num_herders" in h:
            lines += _dense_lines(h)
            continue
        a, b = h["numba"], h["pymunk"]
        label = (
            f"{h['policy']}, {h['start']} starts ({h['starts']}, N = {h['num_sheep']}; bodies "
            f"touch in {100 * h['contact_share']:.0f}% of steps)"
        )
        lines.append(
            f"| {label}: success | {a['success']:.3f} [{a['success_ci'][0]:.3f}, "
            f"{a['success_ci'][1]:.3f}] | {b['success']:.3f} [{b['success_ci'][0]:.3f}, "
            f"{b['success_ci'][1]:.3f}] | {abs(a['success'] - b['success']):.3f} | <= 0.03 |"
        )
        rel = abs(a["time_to_goal"] - b["time_to_goal"]) / b["time_to_goal"]
        lines.append(
            f"| {label}: mean time to goal (steps) | {a['time_to_goal']:.1f} "
            f"[{a['time_to_goal_ci'][0]:.1f}, {a['time_to_goal_ci'][1]:.1f}] | "
            f"{b['time_to_goal']:.1f} [{b['time_to_goal_ci'][0]:.1f}, "
            f"{b['time_to_goal_ci'][1]:.1f}] | {100 * rel:.1f}% | <= 5% |"
        )
    sp = result.get("spacing")
    if sp:
        lines.append(
            f"| flock spacing at rest ({sp['flocks']} flocks of {sp['num_sheep']}): mean "
            f"nearest-neighbour distance | {sp['numba']:.4f} m | {sp['pymunk']:.4f} m | "
            f"{sp['difference_m']:.4f} m | <= 0.01 m |"
        )
    aa = result.get("aa")
    if aa:
        blocks = len(aa["blocks_agree"])
        for k in range(blocks):
            a, b = aa["numba"], aa["pymunk"]
            lo, hi = k * aa["block"] + 1, (k + 1) * aa["block"]
            lines.append(
                f"| AA training success, trials {lo}-{hi} (mean of {len(aa['seeds'])} seeds) | "
                f"{a['block_success'][k]:.3f} "
                f"[{a['block_ci'][k][0]:.3f}, {a['block_ci'][k][1]:.3f}] | "
                f"{b['block_success'][k]:.3f} [{b['block_ci'][k][0]:.3f}, "
                f"{b['block_ci'][k][1]:.3f}] | "
                f"{abs(a['block_success'][k] - b['block_success'][k]):.3f} "
                f"({'inside' if aa['blocks_agree'][k] else 'OUTSIDE'} its CI) | inside the CI |"
            )
    tr = result.get("tracking")
    if tr:
        a, b = tr["numba"], tr["pymunk"]
        overlap = a["tracked_fraction_ci"][0] <= b["tracked_fraction_ci"][1] and (
            b["tracked_fraction_ci"][0] <= a["tracked_fraction_ci"][1]
        )
        lines.append(
            f"| tracking_v0, {tr['config']['num_trackers']} scripted trackers, "
            f"{tr['config']['num_sheep']} sheep ({tr['episodes']} episodes of "
            f"{tr['max_cycles']} steps; bodies touch in {100 * tr['contact_share']:.0f}% of "
            f"steps): tracked fraction | {a['tracked_fraction']:.3f} "
            f"[{a['tracked_fraction_ci'][0]:.3f}, {a['tracked_fraction_ci'][1]:.3f}] | "
            f"{b['tracked_fraction']:.3f} [{b['tracked_fraction_ci'][0]:.3f}, "
            f"{b['tracked_fraction_ci'][1]:.3f}] | "
            f"{abs(a['tracked_fraction'] - b['tracked_fraction']):.3f} "
            f"(CIs {'overlap' if overlap else 'DO NOT overlap'}) | CIs overlap |"
        )
    hu = result.get("hunting")
    if hu:
        label = (
            f"hunting_v0, {hu['config']['num_hunters']} scripted hunters, "
            f"{hu['config']['num_prey']} scripted prey ({hu['episodes']} episodes of at most "
            f"{hu['max_cycles']} steps)"
        )
        for key, what in (
            ("all_caught", "every prey caught"),
            ("captures", "captures per episode"),
        ):
            a, b = hu["numba"], hu["pymunk"]
            ca, cb = a[key + "_ci"], b[key + "_ci"]
            overlap = ca[0] <= cb[1] and cb[0] <= ca[1]
            lines.append(
                f"| {label}: {what} | {a[key]:.3f} [{ca[0]:.3f}, {ca[1]:.3f}] | {b[key]:.3f} "
                f"[{cb[0]:.3f}, {cb[1]:.3f}] | {abs(a[key] - b[key]):.3f} "
                f"(CIs {'overlap' if overlap else 'DO NOT overlap'}) | CIs overlap |"
            )
    lines.append("")
    return "\n".join(lines)


def _overlap(a: Sequence[float], b: Sequence[float]) -> str:
    return "CIs overlap" if a[0] <= b[1] and b[0] <= a[1] else "CIs DO NOT overlap"


def _dense_lines(h: dict[str, Any]) -> list[str]:
    """The two rows of a contact-heavy comparison (several herders, a large flock): judged by
    whether the 95% intervals overlap, the bound of every comparison between learning runs."""
    a, b = h["numba"], h["pymunk"]
    sweeps = h["numba_iterations"]
    solver = f"numba solver_iterations = {sweeps}" if sweeps is not None else "default solvers"
    label = (
        f"{h['policy']}, M = {h['num_herders']}, N = {h['num_sheep']}, {h['start']} starts "
        f"({h['starts']}; {solver}; bodies touch in {100 * h['contact_share']:.0f}% of steps)"
    )
    return [
        f"| {label}: success | {a['success']:.3f} [{a['success_ci'][0]:.3f}, "
        f"{a['success_ci'][1]:.3f}] | {b['success']:.3f} [{b['success_ci'][0]:.3f}, "
        f"{b['success_ci'][1]:.3f}] | {abs(a['success'] - b['success']):.3f} "
        f"({_overlap(a['success_ci'], b['success_ci'])}) | CIs overlap |",
        f"| {label}: mean time to goal (steps) | {a['time_to_goal']:.1f} "
        f"[{a['time_to_goal_ci'][0]:.1f}, {a['time_to_goal_ci'][1]:.1f}] | "
        f"{b['time_to_goal']:.1f} [{b['time_to_goal_ci'][0]:.1f}, "
        f"{b['time_to_goal_ci'][1]:.1f}] | {abs(a['time_to_goal'] - b['time_to_goal']):.1f} "
        f"({_overlap(a['time_to_goal_ci'], b['time_to_goal_ci'])}) | CIs overlap |",
    ]


def plot(result: dict[str, Any], path: Path) -> None:
    """AA training curves of both backends with their CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    aa = result["aa"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    x = (np.arange(len(aa["blocks_agree"])) + 1) * aa["block"]
    for backend, colour in (("pymunk", "tab:blue"), ("numba", "tab:orange")):
        ci = np.array(aa[backend]["block_ci"])
        ax.plot(x, aa[backend]["block_success"], marker="o", color=colour, label=backend)
        ax.fill_between(x, ci[:, 0], ci[:, 1], color=colour, alpha=0.2)
    ax.set_xlabel("trial")
    ax.set_ylabel(f"training success per {aa['block']} trials")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.set_title(f"AA Q-learning, {len(aa['seeds'])} seeds per backend (95% CIs)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


DENSE_SWEEPS = 100
"""The numba backend's ``solver_iterations`` in the last contact-heavy comparison: enough for
its solve from zero impulses to push a pile as pymunk's warm-started 10 sweeps do."""

PARTS: dict[str, Callable[[argparse.Namespace], dict[str, Any]]] = {
    "no_contact": lambda a: no_contact_gap(seed=a.seed),
    "policy_drive_unconstrained": lambda a: policy_outcomes(
        "drive-from-behind", a.starts, a.seed + 1
    ),
    "policy_drive_constrained": lambda a: policy_outcomes(
        "drive-from-behind", a.starts, a.seed + 1, "constrained"
    ),
    "policy_push_constrained": lambda a: policy_outcomes(
        "push-from-behind", a.starts, a.seed + 1, "constrained"
    ),
    "policy_drive_dense_n30": lambda a: policy_outcomes(
        "drive-from-behind", a.dense_starts, a.seed + 5, "constrained", 30, 5
    ),
    "policy_drive_dense_n100": lambda a: policy_outcomes(
        "drive-from-behind", a.dense_starts, a.seed + 5, "constrained", 100, 5
    ),
    "policy_drive_dense_n100_sweeps": lambda a: policy_outcomes(
        "drive-from-behind", a.dense_starts, a.seed + 5, "constrained", 100, 5, DENSE_SWEEPS
    ),
    "spacing": lambda a: spacing_at_rest(seed=a.seed + 2),
    "aa": lambda a: aa_curves(a.trials, tuple(range(a.seed, a.seed + a.aa_seeds))),
    "tracking": lambda a: tracking_outcomes(a.tracking_episodes, a.seed + 3),
    "hunting": lambda a: hunting_outcomes(a.tracking_episodes, a.seed + 4),
}
"""The comparisons, in the order they are tabled; each result is saved as soon as it is done."""


def run_part(spec: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    """The comparison ``spec = (name, settings)`` of :data:`PARTS` (a function of the two
    alone, so it can run in another process or on Ray)."""
    name, settings = spec
    return PARTS[name](argparse.Namespace(**settings))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.vector_fidelity",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/vector_fidelity"),
        help="folder of fidelity.json, fidelity.md and fidelity.png",
    )
    parser.add_argument(
        "--docs",
        type=Path,
        default=None,
        help="also copy the table and figure here (--docs docs publishes them); None: not copied",
    )
    parser.add_argument(
        "--starts", type=int, default=1000, help="common starts of each scripted-herder comparison"
    )
    parser.add_argument(
        "--dense-starts",
        type=int,
        default=200,
        help="common starts of each contact-heavy comparison (five herders, 30 or 100 sheep)",
    )
    parser.add_argument(
        "--trials", type=int, default=2000, help="AA training trials per seed (a multiple of 250)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="base seed of every comparison's starts and learners"
    )
    parser.add_argument("--aa-seeds", type=int, default=4, help="learner seeds per backend")
    parser.add_argument(
        "--tracking-episodes",
        type=int,
        default=200,
        help="tracking_v0 and hunting_v0 episodes per backend under the scripted baselines",
    )
    add_parallel_arguments(parser, "comparisons")
    args = parser.parse_args(argv)
    for name, folder in (("--out", args.out), ("--docs", args.docs)):
        why = unusable_folder(folder) if folder is not None else None
        if why:
            parser.error(f"{name}: {why}")
    if args.tracking_episodes < 2:
        parser.error(f"--tracking-episodes must be >= 2, got {args.tracking_episodes}")
    if args.starts < 1 or args.dense_starts < 1 or args.trials < 250 or args.trials % 250:
        parser.error(
            "--starts and --dense-starts must be >= 1 and --trials a positive multiple of 250"
        )
    if not 2 <= args.aa_seeds <= 9:
        parser.error("--aa-seeds must be 2 to 9 (the t quantiles tabled)")
    with hold(args.out):
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / "fidelity.json"
        settings = {
            "starts": args.starts,
            "dense_starts": args.dense_starts,
            "trials": args.trials,
            "seed": args.seed,
            "aa_seeds": args.aa_seeds,
            "tracking_episodes": args.tracking_episodes,
        }
        result: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
        if result.get("settings", settings) != settings:
            parser.error(
                f"{path} holds a run with other settings {result['settings']}; use a new --out"
            )
        result["settings"] = settings
        todo = [name for name in PARTS if name not in result]  # others: an earlier run's
        specs = [(name, settings) for name in todo]
        print(f"running {', '.join(todo) or 'nothing'} ...", flush=True)
        for i, value in run_each(run_part, specs, args.workers, args.ray_address):
            result[todo[i]] = value
            order = ["settings", *PARTS]
            result = {key: result[key] for key in sorted(result, key=order.index)}
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(result, indent=2))
            tmp.replace(path)  # a kill leaves the last finished parts, never half a file
            print(f"finished {todo[i]}", flush=True)
        table = to_markdown(result)
        (args.out / "fidelity.md").write_text(table)
        plot(result, args.out / "fidelity.png")
        print(table)
        if args.docs is not None:
            args.docs.mkdir(parents=True, exist_ok=True)
            shutil.copy(args.out / "fidelity.md", args.docs / "vector_fidelity.md")
            shutil.copy(args.out / "fidelity.png", args.docs / "vector_fidelity.png")


if __name__ == "__main__":
    main()
