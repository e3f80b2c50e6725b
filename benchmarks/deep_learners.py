"""The scaling benchmark's deep rows: BenchMARL's IPPO and MAPPO, and the CleanRL-style IPPO.

Each is trained for one (M, N) cell and one seed on ``herding_v0``'s vector env (continuous
actions, the team reward) for a budget of env steps (one env step moves every herder of one
sub-env), then handed back as its deterministic policy for the PettingZoo env, where the
benchmark runs every policy on the same held-out starts.

* ``ippo-benchmarl`` and ``mappo-benchmarl``: BenchMARL's own algorithms (library-maintained) on
  :mod:`herd_marl.wrappers.benchmarl_task`; MAPPO's centralised critic reads the env's global
  ``state()``. BenchMARL's defaults, except the values of :data:`BENCHMARL`, which follow the
  CleanRL reference below (its batch, epochs, step size, network width, GAE lambda and reward
  scale) so the two IPPO rows differ in their implementation, not their budget; the batch is
  collected from 64 sub-envs x 64 steps, not 8 x 128, because BenchMARL's cost is per call.
  BenchMARL's marl-eval JSON and CSV logs go to the cell's folder under ``--out``.
* ``ippo-cleanrl``: :mod:`policies.ippo_vector` (``examples/cleanrl_ippo_vector.py``'s
  trainer) with its defaults: the readable one-file reference.

Needs the ``benchmarl`` extra (``pip install -e '.[benchmarl]'``) for the BenchMARL rows and the
``torch`` extra for the CleanRL one.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from herd_marl.extras import missing_extra

__all__ = ["BENCHMARL", "DEEP", "Policy", "deep_settings", "evaluation_returns", "train_deep"]

DEEP = ("ippo-benchmarl", "mappo-benchmarl", "ippo-cleanrl")
"""The deep rows, by name."""
Policy = Callable[[Any, Mapping[str, Any], Mapping[str, Any]], dict[str, Any]]
"""(env, observations, infos) -> actions, as the scaling benchmark calls its policies."""

BENCHMARL: dict[str, Any] = {
    "on_policy_n_envs_per_worker": 64,
    "on_policy_collected_frames_per_batch": 4096,
    "on_policy_n_minibatch_iters": 10,
    "on_policy_minibatch_size": 1024,
    "lr": 1e-3,
    "gamma": 0.99,
    "lmbda": 0.95,
    "num_cells": [64, 64],
    "reward_scale": 0.1,
    "evaluation_episodes": 10,
    "evaluations": 4,
}
"""What the BenchMARL rows change from BenchMARL's defaults: the experiment's batch (4,096 env
steps, 4 minibatches, 10 epochs), step size and discount, the algorithm's GAE lambda, the actor's
and critic's MLP widths, the task's reward scale, and BenchMARL's own evaluation (this many
episodes, this many times over the run, into its marl-eval JSON)."""


def deep_settings(policy: str) -> dict[str, Any]:
    """The hyperparameters a row of ``policy`` records (a changed default refuses old rows)."""
    if policy not in DEEP:
        raise ValueError(f"policy={policy!r} is not one of {DEEP}")
    if policy == "ippo-cleanrl":
        import dataclasses

        from policies.ippo import Args

        fields = {f.name: f.default for f in dataclasses.fields(Args)}
        keep = ("learning_rate", "num_envs", "num_steps", "update_epochs", "num_minibatches")
        return {k: fields[k] for k in (*keep, "hidden_size", "reward_scale", "gae_lambda")}
    return dict(BENCHMARL)


def train_deep(
    policy: str, m: int, n: int, seed: int, steps: int, max_cycles: int, folder: Path
) -> tuple[Policy, dict[str, Any]]:
    """Train ``policy`` for ``steps`` env steps in cell (M, N) from ``seed``; returns its
    deterministic policy and ``{"env_steps", "train_seconds"}`` (steps actually collected:
    whole batches)."""
    if policy not in DEEP:
        raise ValueError(f"policy={policy!r} is not one of {DEEP}")
    if policy == "ippo-cleanrl":
        return _train_cleanrl(m, n, seed, steps, max_cycles)
    return _train_benchmarl(policy.split("-")[0], m, n, seed, steps, max_cycles, folder)


def _train_cleanrl(
    m: int, n: int, seed: int, steps: int, max_cycles: int
) -> tuple[Policy, dict[str, Any]]:
    try:
        from policies import ippo, ippo_vector
    except ModuleNotFoundError as error:
        raise SystemExit(missing_extra(error, "torch", "the ippo-cleanrl row")) from error
    args = ippo.Args(
        seed=seed,
        num_herders=m,
        num_sheep=n,
        max_cycles=max_cycles,
        total_timesteps=steps,
        eval_every=0,
        save=False,
    )
    if args.num_updates < 1:
        raise ValueError(f"steps={steps} is less than one batch ({args.batch_size} env steps)")
    result = ippo_vector.train(args)
    act = ippo.agent_policy(result.agent)
    info = {"env_steps": args.num_updates * args.batch_size, "train_seconds": result.seconds}
    return (lambda env, observations, infos: act(env, observations)), info


def _train_benchmarl(
    algorithm: str, m: int, n: int, seed: int, steps: int, max_cycles: int, folder: Path
) -> tuple[Policy, dict[str, Any]]:
    try:
        import torch
        from benchmarl.algorithms import IppoConfig, MappoConfig
        from benchmarl.experiment import Experiment, ExperimentConfig
        from benchmarl.models.mlp import MlpConfig

        from herd_marl.wrappers.benchmarl_task import herding_task
    except ModuleNotFoundError as error:
        what = f"the {algorithm}-benchmarl row"
        raise SystemExit(missing_extra(error, "benchmarl", what)) from error
    s = BENCHMARL
    batch = int(s["on_policy_collected_frames_per_batch"])
    batches = steps // batch
    if batches < 1:
        raise ValueError(f"steps={steps} is less than one batch ({batch} env steps)")
    torch.set_num_threads(1)
    config = ExperimentConfig.get_from_yaml()
    for key in (
        "on_policy_n_envs_per_worker",
        "on_policy_collected_frames_per_batch",
        "on_policy_n_minibatch_iters",
        "on_policy_minibatch_size",
        "lr",
        "gamma",
        "evaluation_episodes",
    ):
        setattr(config, key, s[key])
    config.max_n_frames = batches * batch
    config.evaluation_interval = batch * max(1, batches // int(s["evaluations"]))
    config.loggers = ["csv"]
    config.render = False
    config.create_json = True
    config.checkpoint_at_end = False
    folder.mkdir(parents=True, exist_ok=True)
    config.save_folder = str(folder)
    algo = (IppoConfig if algorithm == "ippo" else MappoConfig).get_from_yaml()
    algo.lmbda = s["lmbda"]
    model = MlpConfig.get_from_yaml()
    model.num_cells = list(s["num_cells"])
    task = herding_task(
        num_herders=m,
        num_sheep=n,
        max_cycles=max_cycles,
        state=algorithm == "mappo",
        reward_scale=s["reward_scale"],
    )
    started = time.perf_counter()
    experiment = Experiment(
        task=task,
        algorithm_config=algo,
        model_config=model,
        critic_model_config=model,
        seed=seed,
        config=config,
    )
    experiment.run()
    info = {
        "env_steps": batches * batch,
        "train_seconds": time.perf_counter() - started,
        "benchmarl_folder": str(Path(experiment.folder_name).relative_to(folder.parent)),
    }
    return _tensordict_policy(experiment.policy), info


def evaluation_returns(out: Path, saved: Mapping[str, Any]) -> list[float]:
    """The mean (scaled) return of each of BenchMARL's own evaluations over one seed's training,
    in order, from the marl-eval JSON of a BenchMARL row's seed result ``saved`` (its
    ``benchmarl_folder`` is relative to the benchmark's ``out``); [] for other rows or if the
    JSON is gone."""
    if "benchmarl_folder" not in saved:
        return []
    folder = out / saved["benchmarl_folder"]
    path = folder / f"{folder.name}.json"
    if not path.exists():
        return []
    env = json.loads(path.read_text())["herd_marl"]["herding"]
    (seeds,) = env.values()  # one algorithm
    (run,) = seeds.values()  # one seed
    steps = sorted((k for k in run if k.startswith("step_")), key=lambda k: int(k[5:]))
    return [float(np.mean(run[k]["return"])) for k in steps]


def _tensordict_policy(module: Any) -> Policy:
    """A BenchMARL (TensorDict) policy as a deterministic policy for the PettingZoo env: the
    herders' observations stacked under ``("herder", "observation")`` with batch [1]."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    def act(env: Any, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict:
        agents = list(env.agents)
        obs = np.stack([observations[a] for a in agents]).astype(np.float32)[None]
        td = TensorDict({("herder", "observation"): torch.as_tensor(obs)}, batch_size=[1])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            action = module(td)["herder", "action"][0].numpy()
        return {a: np.clip(action[i], -1.0, 1.0).astype(np.float32) for i, a in enumerate(agents)}

    return act
