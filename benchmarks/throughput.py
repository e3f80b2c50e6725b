"""Env steps per second of herding_v0 (random actions, resets included), beside MPE2.

Measures ``herding_v0.parallel_env`` for num_sheep in {5, 10, 30, 100} and num_herders in {1, 3}
(abstract actions, plus continuous for the 10-sheep rows) and, when ``mpe2`` is installed (the
``bench`` extra), MPE2's predator-prey env in the same run (``simple_tag_v4``, called
``simple_tag_v3`` before mpe2 1.2; whichever the installed mpe2 has), so the ratio compares like
with like on the same machine at the same moment. Every configuration runs the same loop: sample
one action per live agent from its space, step, reset when the episode is over; every env,
MPE2's included, runs episodes of at most :data:`EPISODE_STEPS` steps, so resets weigh the same
in both sides of the ratio.

The vector rows time ``herding_v0.vector_env`` (numba backend, abstract actions from a seeded
Generator, same-step autoreset included) for B in :data:`VECTOR_BATCHES` sub-envs, N in
:data:`VECTOR_SHEEP` and M in :data:`VECTOR_HERDERS`, one env step per sub-env per call, and
VMAS's ``navigation`` scenario on the CPU (the ``bench`` extra; random continuous actions, done
sub-envs reset) at the same B in the same run. Two ratios are measured in alternating rounds
(medians, like the MPE2 one): the vector env at B = 1,024, N = 10, M = 1 over VMAS at
B = 1,024, and over the single PettingZoo herding_v0 (its 10-sheep, 1-herder row).
``--no-vector`` skips these rows; ``--quick`` measures B in {1, 64}, N = 10, M = 1 only (the
ratios then at B = 64).

It also times the first reset of herding_v0 with many sheep (``FORMATION_SHEEP``), which is
nearly all the computation of the settled flock formation (``herd_marl.starts``), and measures
the growth of peak memory per episode of every env (:func:`memory_envs`, the configurations each
env module declares in its ``ENTRY.memory``: resets, contacts, captures and removed bodies), each
in a fresh process.

Usage::

    python -m benchmarks.throughput [--seconds 3] [--rounds 3] [--out results/throughput.json]
    python -m benchmarks.throughput --seconds 4 --docs docs   # the README's table
    python -m benchmarks.throughput --quick --seconds 1      # a quick look at the vector rows

Writes the JSON file, a Markdown table (``.md``) and the plots (``.png`` against the number of
sheep, ``_vector.png`` against B) next to it and prints the table; with ``--docs`` also
``throughput.md``, ``throughput.png`` and ``throughput_vector.png`` in that folder.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import importlib.util
import json
import multiprocessing
import platform
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.outputs import unusable_file, unusable_folder
from benchmarks.processes import hold
from benchmarks.task_throughput import count_measurements, measure_tasks, task_markdown
from herd_marl.config import FlockParams
from herd_marl.envs import herding_v0
from herd_marl.flock import potential_field, potential_field_single
from herd_marl.registry import discover
from herd_marl.starts import EULER_MAX_SHEEP, forget_formations, settled_formation

SHEEP = (5, 10, 30, 100)
FORMATION_SHEEP = (300, 1000)
"""Flock sizes whose first reset (the settled formation's computation) is timed."""
HERDERS = (1, 3)
MPE2_GUIDE_RATIO = 15.0
"""A dotted guide line of the plot, at this multiple of MPE2's rate."""
REFERENCE = ("abstract", 10, 1)
"""(action type, sheep, herders) of the row compared with MPE2."""
EPISODE_STEPS = 400
"""``max_cycles`` of every measured env (herding_v0's default, the paper's 20 s), MPE2's too."""
MPE2_ENVS = ("simple_tag_v4", "simple_tag_v3")
"""MPE2's predator-prey env (1 prey, 3 adversaries, 2 obstacles), newest name first."""
MPE2_WORKLOAD = "1 prey, 3 adversaries, 2 obstacles, discrete actions"

VECTOR_BATCHES = (1, 64, 1024, 4096)
VECTOR_SHEEP = (10, 100)
VECTOR_HERDERS = (1, 3)
QUICK_BATCHES = (1, 64)
"""``--quick``: these B only, with N = 10 and M = 1."""
VECTOR_REFERENCE = (1024, 10, 1)
"""(B, sheep, herders) of the vector row compared with VMAS and with the PettingZoo env."""
VMAS_SCENARIO = "navigation"
VMAS_WORKLOAD = "4 agents with LIDAR, continuous actions, CPU"

BatchedStep = Callable[[], None]
"""One call: one env step of every sub-env (random actions, done sub-envs reset)."""
BatchedFactory = Callable[[int], BatchedStep]
"""Builds B sub-envs (reset, seeded) and returns their :data:`BatchedStep`."""


def batched_steps_per_second(make: BatchedFactory, batch: int, seconds: float) -> float:
    """Env steps per second (B per call) of ``make(batch)`` over ``seconds`` of wall time.

    One warm-up call runs first, so compilation and first-touch allocations are not timed.
    """
    step = make(batch)
    step()
    calls = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for _ in range(10):
            step()
        calls += 10
        now = time.perf_counter()
        if now >= deadline:
            return calls * batch / (now - start)


def herding_vector_factory(num_sheep: int, num_herders: int, seed: int = 0) -> BatchedFactory:
    """``herding_v0.vector_env`` (numba, abstract actions, episodes of :data:`EPISODE_STEPS`)
    stepped with uniform random actions from one seeded Generator; ends autoreset."""

    def build(batch: int) -> Any:
        return herding_v0.vector_env(
            batch,
            num_herders=num_herders,
            num_sheep=num_sheep,
            backend="numba",
            seed=seed,
            max_cycles=EPISODE_STEPS,
        )

    def make(batch: int) -> BatchedStep:
        # a whole episode of a 2-env batch first: it compiles the kernels of the step and of
        # the autoreset, so that no compilation falls into the timed window
        warm = build(2)
        warm.reset(seed=seed)
        for _ in range(EPISODE_STEPS + 1):
            warm.step(np.zeros((2, num_herders), dtype=np.int64))
        warm.close()
        env = build(batch)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        actions = int(env.single_action_space.n)
        shape = (batch, num_herders)
        return lambda: env.step(rng.integers(0, actions, size=shape))

    return make


def _vmas_factory() -> BatchedFactory | None:
    """VMAS's :data:`VMAS_SCENARIO` on the CPU as a :data:`BatchedFactory`; None without vmas.

    Random actions come from one seeded torch Generator, uniform in each agent's action box;
    episodes last at most :data:`EPISODE_STEPS` steps (``max_steps``) and sub-envs that are done
    are reset (all at once with ``reset()`` when all are, else one by one with ``reset_at``),
    since VMAS does not reset them itself.
    """
    if importlib.util.find_spec("vmas") is None:
        return None
    import torch
    import vmas

    def make(batch: int) -> BatchedStep:
        env = vmas.make_env(
            VMAS_SCENARIO,
            num_envs=batch,
            device="cpu",
            continuous_actions=True,
            seed=0,
            max_steps=EPISODE_STEPS,
        )
        env.reset()
        generator = torch.Generator().manual_seed(0)
        boxes = [
            (torch.as_tensor(space.low), torch.as_tensor(space.high)) for space in env.action_space
        ]

        def step() -> None:
            actions = [
                low + (high - low) * torch.rand((batch, *low.shape), generator=generator)
                for low, high in boxes
            ]
            _, _, dones, _ = env.step(actions)
            if dones.all():
                env.reset()
            elif dones.any():
                for index in torch.nonzero(dones).flatten().tolist():
                    env.reset_at(index)

        return step

    return make


def _vector_configs(quick: bool) -> list[tuple[int, int, int]]:
    """(B, sheep, herders) of every vector row."""
    if quick:
        return [(b, 10, 1) for b in QUICK_BATCHES]
    return [(b, n, m) for n in VECTOR_SHEEP for m in VECTOR_HERDERS for b in VECTOR_BATCHES]


def steps_per_second(make_env: Callable[[], Any], seconds: float, seed: int = 0) -> float:
    """Random-action env steps per second over ``seconds`` of wall time, resets included.

    A warm-up episode of up to :data:`EPISODE_STEPS` steps runs first (untimed), so the
    compilation of the env's kernels on their first use (after an edit of the package, or with
    an empty numba cache) never falls into the timed window.
    """
    env = make_env()
    env.reset(seed=seed)
    for agent in env.possible_agents:
        env.action_space(agent).seed(seed)
    for _ in range(EPISODE_STEPS):
        if not env.agents:
            break
        env.step({a: env.action_space(a).sample() for a in env.agents})
    env.reset(seed=seed)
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


def first_reset_seconds(num_sheep: int) -> float:
    """Wall time (s) of the first ``reset(seed=0)`` of a herding_v0 with ``num_sheep`` sheep.

    The first reset computes the settled formation (later ones reuse it): the formation's
    cache is emptied first and its compiled kernels are warmed up on a flock just above
    ``EULER_MAX_SHEEP`` (the smallest that takes the large-flock path), so the time is the
    computation's, not numba's compilation.
    """
    settled_formation(EULER_MAX_SHEEP + 1, FlockParams())
    forget_formations()
    env = herding_v0.parallel_env(num_sheep=num_sheep)
    start = time.perf_counter()
    env.reset(seed=0)
    return time.perf_counter() - start


def memory_envs() -> dict[str, Callable[[], Any]]:
    """The envs of the memory-growth figure, by the name its table shows: every discovered env
    module's ``ENTRY.memory`` configurations, in the envs' declared order (``"hunting_v0
    learnable_prey"`` for a labelled one)."""
    return {
        f"{name} {label}".strip(): functools.partial(env.module.parallel_env, **kwargs)
        for name, env in discover().items()
        for label, kwargs in env.entry.memory.items()
    }


MEMORY_EPISODES = 2_000
MEMORY_STEPS = 40
"""Episodes measured (after as many warm-up ones) and steps per episode of the figure."""


def episode_memory_growth(name: str, episodes: int, warm_up: int, steps: int) -> float | None:
    """Growth of this process's peak resident memory (bytes) per episode of
    ``memory_envs()[name]`` over ``episodes`` episodes after ``warm_up`` ones, or None where
    ``resource`` is missing.

    An episode is a reset and up to ``steps`` steps in which every agent takes action 0 (head
    for its reference point), so herders push sheep, trackers close in and hunters capture
    prey (learnable prey run into them): resets, contacts, captures and removed bodies all
    happen, and a leak in any of them shows up here.
    """
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    env = memory_envs()[name]()
    env.reset(seed=0)

    def run(count: int) -> None:
        for _ in range(count):
            env.reset()
            for _ in range(steps):
                if not env.agents:
                    break
                env.step(dict.fromkeys(env.agents, 0))

    run(warm_up)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    run(episodes)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return (after - before) * 1024.0 / episodes


def reset_memory_growth(
    episodes: int = MEMORY_EPISODES, warm_up: int | None = None, steps: int = MEMORY_STEPS
) -> dict[str, float | None]:
    """:func:`episode_memory_growth` of every env of :func:`memory_envs` (``warm_up``
    defaults to ``episodes``), each in a fresh process: the peak of one env cannot then hide
    the growth of the next, and what an earlier env left behind does not count for it.

    Every reset rebuilds the pymunk space; a leak there (or in contacts and removals) shows
    up here. pymunk never frees its batch Buffers, so the world keeps three for its life.
    """
    warm_up = episodes if warm_up is None else warm_up
    context = multiprocessing.get_context("spawn")
    growth: dict[str, float | None] = {}
    for name in memory_envs():
        with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
            growth[name] = pool.submit(
                episode_memory_growth, name, episodes, warm_up, steps
            ).result()
    return growth


def _mpe2_factory() -> tuple[str, Callable[[], Any]] | None:
    """(name, env factory) of the installed mpe2's predator-prey env; None without mpe2.

    An installed mpe2 that has none of :data:`MPE2_ENVS` raises instead of silently dropping
    the comparison (as happened when mpe2 1.2 renamed ``simple_tag_v3``).
    """
    if importlib.util.find_spec("mpe2") is None:
        return None
    for name in MPE2_ENVS:
        try:
            module = importlib.import_module(f"mpe2.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"mpe2.{name}":
                raise  # the env exists but needs something missing: say so
            continue
        return name, functools.partial(module.parallel_env, max_cycles=EPISODE_STEPS)
    raise ImportError(
        f"the installed mpe2 has none of {list(MPE2_ENVS)}; update MPE2_ENVS in "
        "benchmarks/throughput.py to its predator-prey env"
    )


def _configs() -> list[tuple[str, int, int, Callable[[], Any]]]:
    """(action type, sheep, herders, env factory) of every herding_v0 row."""
    configs: list[tuple[str, int, int, Callable[[], Any]]] = []
    for n in SHEEP:
        for m in HERDERS:
            configs.append(
                (
                    "abstract",
                    n,
                    m,
                    lambda n=n, m=m: herding_v0.parallel_env(
                        num_herders=m, num_sheep=n, max_cycles=EPISODE_STEPS
                    ),
                )
            )
    for m in HERDERS:
        configs.append(
            (
                "continuous",
                10,
                m,
                lambda m=m: herding_v0.parallel_env(
                    num_herders=m,
                    num_sheep=10,
                    action_type="continuous",
                    max_cycles=EPISODE_STEPS,
                ),
            )
        )
    return configs


def run(
    seconds: float, rounds: int = 3, vector: bool = True, quick: bool = False
) -> dict[str, Any]:
    """Measure every configuration; return the rows and the ratios to MPE2 (and VMAS).

    The ratio's two envs (herding_v0 with 10 sheep, 1 herder, abstract actions, and MPE2's
    predator-prey env) are measured in ``rounds`` alternating rounds and compared by their
    medians, so a slow spell of a shared machine hits both; each round's ratio is kept too.
    With ``vector``, the vector reference row and VMAS at its B join the same rounds, and the
    other vector and VMAS rows are measured once (``quick``: :func:`_vector_configs`).
    """
    configs = _configs()
    found = _mpe2_factory()
    mpe2_name, mpe2 = found if found is not None else (None, None)
    reference = next(c for c in configs if c[:3] == REFERENCE)
    vector_configs = _vector_configs(quick) if vector else []
    vmas = _vmas_factory() if vector else None
    vector_reference = (
        (VECTOR_REFERENCE if VECTOR_REFERENCE in vector_configs else max(vector_configs))
        if vector_configs
        else None
    )
    batches = sorted({b for b, _, _ in vector_configs})
    per_round = (2 if mpe2 else 1) + (1 if vector_reference else 0) + (1 if vmas else 0)
    jobs = len(configs) - 1 + rounds * per_round
    jobs += max(len(vector_configs) - 1, 0) + (max(len(batches) - 1, 0) if vmas else 0)
    jobs += count_measurements(rounds) if vector and not quick else 0
    reference_rates: list[float] = []
    mpe2_rates: list[float] = []
    vector_rates: list[float] = []
    vmas_reference_rates: list[float] = []
    rates: dict[tuple[str, int, int], float] = {}
    vector_row_rates: dict[tuple[int, int, int], float] = {}
    vmas_row_rates: dict[int, float] = {}
    with tqdm(total=jobs, desc="throughput", unit="run") as bar:
        for _ in range(rounds):
            if mpe2 is not None:
                mpe2_rates.append(steps_per_second(mpe2, seconds))
                bar.update()
            reference_rates.append(steps_per_second(reference[3], seconds))
            bar.update()
            if vector_reference is not None:
                b, n, m = vector_reference
                vector_rates.append(
                    batched_steps_per_second(herding_vector_factory(n, m), b, seconds)
                )
                bar.update()
                if vmas is not None:
                    vmas_reference_rates.append(batched_steps_per_second(vmas, b, seconds))
                    bar.update()
        rates[REFERENCE] = statistics.median(reference_rates)
        for action_type, n, m, make in configs:
            if (action_type, n, m) != REFERENCE:
                rates[(action_type, n, m)] = steps_per_second(make, seconds)
                bar.update()
        if vector_reference is not None:
            vector_row_rates[vector_reference] = statistics.median(vector_rates)
            if vmas is not None:
                vmas_row_rates[vector_reference[0]] = statistics.median(vmas_reference_rates)
        for b, n, m in vector_configs:
            if (b, n, m) != vector_reference:
                factory = herding_vector_factory(n, m)
                vector_row_rates[(b, n, m)] = batched_steps_per_second(factory, b, seconds)
                bar.update()
        if vmas is not None:
            for b in batches:
                if b not in vmas_row_rates:
                    vmas_row_rates[b] = batched_steps_per_second(vmas, b, seconds)
                    bar.update()
        task_rows = (
            measure_tasks(
                seconds,
                rounds,
                EPISODE_STEPS,
                steps_per_second,
                batched_steps_per_second,
                bar,
            )
            if vector and not quick
            else []
        )
    rows = [
        {
            "env": "herding_v0",
            "action_type": action_type,
            "num_sheep": n,
            "num_herders": m,
            "steps_per_s": rates[(action_type, n, m)],
        }
        for action_type, n, m, _ in configs
    ]
    mpe2_rate = statistics.median(mpe2_rates) if mpe2_rates else None
    vector_rows = [
        {
            "env": "herding_v0 vector (numba)",
            "action_type": "abstract",
            "num_envs": b,
            "num_sheep": n,
            "num_herders": m,
            "steps_per_s": vector_row_rates[(b, n, m)],
        }
        for b, n, m in vector_configs
    ]
    vmas_rows = [
        {"env": f"VMAS {VMAS_SCENARIO}", "num_envs": b, "steps_per_s": vmas_row_rates[b]}
        for b in batches
        if b in vmas_row_rates
    ]
    vector_rate = statistics.median(vector_rates) if vector_rates else None
    vmas_rate = statistics.median(vmas_reference_rates) if vmas_reference_rates else None
    vector_result = {
        "task_rows": task_rows,
        "vector_rows": vector_rows,
        "vmas_rows": vmas_rows,
        "vmas_scenario": VMAS_SCENARIO if vmas is not None else None,
        "vector_reference": (
            dict(zip(("num_envs", "num_sheep", "num_herders"), vector_reference, strict=True))
            if vector_reference
            else None
        ),
        "vector_steps_per_s_by_round": vector_rates,
        "vmas_steps_per_s_by_round": vmas_reference_rates,
        "vector_ratio_vs_vmas": vector_rate / vmas_rate if vector_rate and vmas_rate else None,
        "vector_ratio_vs_vmas_by_round": [
            v / w for v, w in zip(vector_rates, vmas_reference_rates, strict=False)
        ],
        "vector_ratio_vs_pettingzoo": (vector_rate / rates[REFERENCE] if vector_rate else None),
        "vector_ratio_vs_pettingzoo_by_round": [
            v / p for v, p in zip(vector_rates, reference_rates, strict=False)
        ],
    }
    result = {
        "seconds_per_config": seconds,
        "rounds": rounds,
        "machine": {"python": platform.python_version(), "processor": platform.processor()},
        "rows": rows,
        "flock_kernel_us": {n: kernel_microseconds(n) for n in SHEEP},
        "first_reset_s": {n: first_reset_seconds(n) for n in FORMATION_SHEEP},
        "memory_episodes": MEMORY_EPISODES,
        "memory_steps_per_episode": MEMORY_STEPS,
        "peak_memory_growth_bytes_per_episode": reset_memory_growth(),
        "reference_steps_per_s_by_round": reference_rates,
        "episode_steps": EPISODE_STEPS,
        "mpe2_env": mpe2_name,
        "mpe2_steps_per_s_by_round": mpe2_rates,
        "mpe2_steps_per_s": mpe2_rate,
        "ratio_by_round": [h / m for h, m in zip(reference_rates, mpe2_rates, strict=False)],
        "ratio_10_sheep_1_herder_abstract_vs_mpe2": (
            rates[REFERENCE] / mpe2_rate if mpe2_rate else None
        ),
    }
    return result | vector_result


def ratio_of_medians(result: dict[str, Any]) -> str:
    """How a published ratio is computed: the median rate of each side over the rounds, then
    their quotient (not the median of the rounds' own ratios, which are listed beside it)."""
    return (
        f"the ratio of the two sides' median rates over {result['rounds']} alternating rounds "
        f"of {result['seconds_per_config']:g} s each in the same run"
    )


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
    mpe2 = result["mpe2_steps_per_s"]
    if mpe2:
        name = f"MPE2 {result['mpe2_env']}"
        lines.append(f"| {name} | discrete | - | 4 agents | {mpe2:,.0f} |")
        ratio = result["ratio_10_sheep_1_herder_abstract_vs_mpe2"]
        by_round = ", ".join(f"{r:.1f}x" for r in result["ratio_by_round"])
        lines.append("")
        lines.append(
            f"herding_v0 (10 sheep, 1 herder, abstract actions) / {name} ({MPE2_WORKLOAD}) = "
            f"**{ratio:.1f}x**, both with random actions and episodes of at most "
            f"{result['episode_steps']} steps, resets included: {ratio_of_medians(result)} "
            f"(each round's own ratio: {by_round})."
        )
    else:
        lines.append("")
        lines.append("MPE2 not installed (`pip install -e .[bench]`): no comparison.")
    lines += vector_markdown(result)
    lines += task_markdown(
        result.get("task_rows") or [], result["rounds"], result["seconds_per_config"]
    )
    growth = result.get("peak_memory_growth_bytes_per_episode") or {}
    if any(value is not None for value in growth.values()):
        episodes = result["memory_episodes"]
        lines += [
            "",
            f"Peak memory growth per episode over {episodes:,} episodes (a reset and up to "
            f"{result['memory_steps_per_episode']} steps of action 0, after {episodes:,} "
            "warm-up episodes; each env in a fresh process):",
            "",
            "| env | bytes per episode |",
            "|---|---:|",
        ]
        lines += [f"| {name} | {value:,.0f} |" for name, value in growth.items()]
    lines += [
        "",
        "| sheep | eq. 1-4 numpy (us) | eq. 1-4 numba (us) | ratio |",
        "|---:|---:|---:|---:|",
    ]
    for n, k in result["flock_kernel_us"].items():
        lines.append(
            f"| {n} | {k['numpy']:.1f} | {k['numba']:.2f} | {k['numpy'] / k['numba']:.0f}x |"
        )
    lines += [
        "",
        "| sheep | first reset, settled formation included (s) |",
        "|---:|---:|",
    ]
    lines += [f"| {n} | {t:.2f} |" for n, t in result["first_reset_s"].items()]
    return "\n".join(lines) + "\n"


def vector_markdown(result: dict[str, Any]) -> list[str]:
    """The vector rows, the VMAS rows and the two ratios of the vector reference row (no
    lines when the run skipped them)."""
    rows = result.get("vector_rows") or []
    if not rows:
        return []
    vmas = {r["num_envs"]: r["steps_per_s"] for r in result.get("vmas_rows") or []}
    lines = [
        "",
        "Vector env (`herding_v0.vector_env`, numba backend, abstract actions; env steps per "
        "second count every sub-env's step):",
        "",
        "| env | sub-envs B | sheep | herders | env steps/s |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in sorted(rows, key=lambda r: (r["num_sheep"], r["num_herders"], r["num_envs"])):
        lines.append(
            f"| {r['env']} | {r['num_envs']:,} | {r['num_sheep']} | {r['num_herders']} | "
            f"{r['steps_per_s']:,.0f} |"
        )
    for b, rate in sorted(vmas.items()):
        lines.append(
            f"| VMAS {result['vmas_scenario']} (CPU) | {b:,} | - | 4 agents | {rate:,.0f} |"
        )
    ref = result["vector_reference"]
    label = (
        f"herding_v0 vector (B = {ref['num_envs']:,}, {ref['num_sheep']} sheep, "
        f"{ref['num_herders']} herder, abstract actions)"
    )
    common = (
        f"random actions, episodes of at most {result['episode_steps']} steps, resets "
        f"included: {ratio_of_medians(result)}"
    )
    lines.append("")
    ratio = result["vector_ratio_vs_pettingzoo"]
    by_round = ", ".join(f"{r:.1f}x" for r in result["vector_ratio_vs_pettingzoo_by_round"])
    lines.append(
        f"{label} / herding_v0 (PettingZoo, 10 sheep, 1 herder, abstract actions) = "
        f"**{ratio:.1f}x**, {common} (each round's own ratio: {by_round})."
    )
    if result["vector_ratio_vs_vmas"] is not None:
        ratio = result["vector_ratio_vs_vmas"]
        by_round = ", ".join(f"{r:.1f}x" for r in result["vector_ratio_vs_vmas_by_round"])
        lines += [
            "",
            f"{label} / VMAS {result['vmas_scenario']} (B = {ref['num_envs']:,}, "
            f"{VMAS_WORKLOAD}) = **{ratio:.1f}x**, {common} (each round's own ratio: {by_round}).",
        ]
    else:
        lines += ["", "VMAS not installed (`pip install -e .[bench]`): no VMAS comparison."]
    return lines


def plot_vector(result: dict[str, Any], path: Path) -> None:
    """Env steps per second against the number of sub-envs B (log-log): one line per
    (sheep, herders) of the vector env, VMAS's scenario, and the single PettingZoo env's
    10-sheep, 1-herder rate as a horizontal reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    rows = result["vector_rows"]
    series = sorted({(r["num_sheep"], r["num_herders"]) for r in rows})
    for k, (n, m) in enumerate(series):
        mine = sorted(
            (r["num_envs"], r["steps_per_s"])
            for r in rows
            if (r["num_sheep"], r["num_herders"]) == (n, m)
        )
        xs, ys = zip(*mine, strict=True)
        ax.plot(xs, ys, "o-", color=f"C{k}", label=f"herding_v0 vector, N = {n}, M = {m}")
    vmas = sorted((r["num_envs"], r["steps_per_s"]) for r in result.get("vmas_rows") or [])
    if vmas:
        xs, ys = zip(*vmas, strict=True)
        ax.plot(xs, ys, "s--", color="black", label=f"VMAS {result['vmas_scenario']} (CPU)")
    single = next(
        r["steps_per_s"]
        for r in result["rows"]
        if (r["action_type"], r["num_sheep"], r["num_herders"]) == REFERENCE
    )
    ax.axhline(single, color="grey", lw=1, ls=":", label="herding_v0 PettingZoo, N = 10, M = 1")
    batches = sorted({r["num_envs"] for r in rows})
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(batches, [f"{b:,}" for b in batches])
    ax.set_xlabel("sub-envs B")
    ax.set_ylabel("env steps per second")
    ax.set_title("random actions, resets included; one process", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot(result: dict[str, Any], path: Path) -> None:
    """Steps per second against the number of sheep, one line per (action type, herders),
    with MPE2's predator-prey env and 15x it as horizontal references (log-log axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    series = sorted({(r["action_type"], r["num_herders"]) for r in result["rows"]})
    for k, (action_type, m) in enumerate(series):
        mine = sorted(
            (r["num_sheep"], r["steps_per_s"])
            for r in result["rows"]
            if (r["action_type"], r["num_herders"]) == (action_type, m)
        )
        xs, ys = zip(*mine, strict=True)
        style = "o-" if action_type == "abstract" else "s--"
        ax.plot(xs, ys, style, color=f"C{k}", label=f"herding_v0, {action_type}, {m} herder(s)")
    mpe2 = result["mpe2_steps_per_s"]
    if mpe2:
        ax.axhline(mpe2, color="black", lw=1, label=f"MPE2 {result['mpe2_env']}")
        ax.axhline(
            MPE2_GUIDE_RATIO * mpe2,
            color="grey",
            lw=1,
            ls=":",
            label=f"{MPE2_GUIDE_RATIO:.0f}x MPE2",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(SHEEP, [str(n) for n in SHEEP])
    ax.set_xlabel("sheep")
    ax.set_ylabel("env steps per second")
    ax.set_title("random actions, resets included; one process", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="wall time per configuration")
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternating rounds of the MPE2 comparison"
    )
    parser.add_argument(
        "--no-vector",
        action="store_true",
        help="skip the vector env and VMAS rows (and their ratios and plot)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"vector rows at B in {list(QUICK_BATCHES)}, 10 sheep, 1 herder only",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results/throughput.json"), help="JSON file of the rates"
    )
    parser.add_argument(
        "--docs",
        default="",
        help="folder that also receives throughput.md and throughput.png (the README's) "
        "(default: %(default)r: not copied)",
    )
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    problems = {"--out": unusable_file(args.out)}
    problems["--docs"] = unusable_folder(Path(args.docs)) if args.docs else None
    for flag, problem in problems.items():
        if problem is not None:
            parser.error(f"{flag} {getattr(args, flag[2:])} is not usable: {problem}")
    with hold(args.out, file=True):
        result = run(args.seconds, args.rounds, vector=not args.no_vector, quick=args.quick)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2))
        table = to_markdown(result)
        targets = [args.out.with_suffix("")] + (
            [Path(args.docs) / "throughput"] if args.docs else []
        )
        for stem in targets:
            stem.parent.mkdir(parents=True, exist_ok=True)
            stem.with_suffix(".md").write_text(table)
            plot(result, stem.with_suffix(".png"))
            if result["vector_rows"]:
                plot_vector(result, stem.with_name(stem.name + "_vector.png"))
        print(table)


if __name__ == "__main__":
    main()
