"""RLlib PPO on herding_v0: three herders, continuous actions, one policy shared by all herders.

The PettingZoo ``ParallelEnv`` goes to RLlib through RLlib's own ``ParallelPettingZooEnv``
wrapper, with no glue code: every herder maps to the single policy ``"shared"`` (parameter
sharing works because herding_v0 gives all herders identical spaces). RLlib's new API stack
(RLModule, Learner, EnvRunner) is used, as is the default in Ray 2.x.

Every iteration prints the mean team return per episode (the reward every herder shares; RLlib's
own ``episode_return_mean`` sums it over the M herders), the success rate of the episodes that
ended in that iteration's sampling (from ``infos[agent]["success"]`` through a callback) and
the learner's losses.

Usage::

    python examples/rllib_ppo.py --iterations 20
    python examples/rllib_ppo.py --num-env-runners 2            # sample in 2 worker processes
    python examples/rllib_ppo.py --address 10.0.0.5:6379         # join an existing Ray cluster

Install: ``pip install -e '.[rllib]'`` (Ray pins gymnasium 1.2.x; herd_marl works with it).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from herd_marl.extras import missing_extra

try:
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env
except ModuleNotFoundError as error:
    raise SystemExit(missing_extra(error, "rllib", "examples/rllib_ppo.py")) from error

from herd_marl.envs import herding_v0

ENV_NAME = "herd_marl_herding_v0"
POLICY = "shared"


def env_creator(config: dict[str, Any]) -> ParallelPettingZooEnv:
    """RLlib env factory: herding_v0 with continuous actions, wrapped for RLlib.

    ``config`` (RLlib's ``env_config``) may set num_herders, num_sheep and max_cycles.
    """
    return ParallelPettingZooEnv(
        herding_v0.parallel_env(
            num_herders=int(config.get("num_herders", 3)),
            num_sheep=int(config.get("num_sheep", 10)),
            action_type="continuous",
            max_cycles=int(config.get("max_cycles", 400)),
        )
    )


class SuccessRate(RLlibCallback):
    """Logs ``success_rate``: the fraction of ended episodes whose last info says success."""

    def on_episode_end(self, *, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
        """Read the last step's infos (the success flag is the same for every herder)."""
        infos = episode.get_infos(-1)
        success = any(bool(info.get("success", False)) for info in infos.values())
        if metrics_logger is not None:
            metrics_logger.log_value("success_rate", float(success), reduce="mean", window=100)


def build_config(
    num_herders: int = 3,
    num_sheep: int = 10,
    max_cycles: int = 400,
    num_env_runners: int = 0,
    train_batch_size: int = 4000,
    minibatch_size: int = 500,
    num_epochs: int = 10,
    seed: int = 0,
) -> PPOConfig:
    """PPO for herding_v0 with one policy shared by every herder.

    ``num_env_runners=0`` samples in the driver process; ``train_batch_size`` counts env steps.
    """
    register_env(ENV_NAME, env_creator)
    return (
        PPOConfig()
        .environment(
            ENV_NAME,
            env_config={
                "num_herders": num_herders,
                "num_sheep": num_sheep,
                "max_cycles": max_cycles,
            },
        )
        .multi_agent(
            policies={POLICY},
            policy_mapping_fn=lambda agent_id, episode, **kwargs: POLICY,
        )
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={POLICY: RLModuleSpec(model_config={"fcnet_hiddens": [64, 64]})}
            )
        )
        .env_runners(num_env_runners=num_env_runners)
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=minibatch_size,
            num_epochs=num_epochs,
            lr=3e-4,
            gamma=0.99,
        )
        .callbacks(SuccessRate)
        .debugging(seed=seed)
    )


@dataclass(frozen=True)
class IterationSummary:
    """What one ``algo.train()`` reported.

    Attributes:
        iteration: 1-based iteration number.
        env_steps: environment steps sampled so far.
        team_return: mean return per episode of one herder (= the shared team return).
        success_rate: fraction of recent ended episodes that succeeded (NaN if none ended).
        total_loss, policy_loss, vf_loss: the shared policy's learner losses.
    """

    iteration: int
    env_steps: int
    team_return: float
    success_rate: float
    total_loss: float
    policy_loss: float
    vf_loss: float


def summarize(result: dict[str, Any], iteration: int) -> IterationSummary:
    """Pick the numbers this example reports out of an RLlib result dict."""
    runners = result["env_runners"]
    learner = result["learners"][POLICY]
    per_agent = runners.get("agent_episode_returns_mean", {})
    team_return = float(sum(per_agent.values()) / len(per_agent)) if per_agent else math.nan
    return IterationSummary(
        iteration=iteration,
        env_steps=int(runners.get("num_env_steps_sampled_lifetime", 0)),
        team_return=team_return,
        success_rate=float(runners.get("success_rate", math.nan)),
        total_loss=float(learner["total_loss"]),
        policy_loss=float(learner["policy_loss"]),
        vf_loss=float(learner["vf_loss"]),
    )


def run(args: argparse.Namespace) -> list[IterationSummary]:
    """Train for ``args.iterations`` iterations and print one line per iteration.

    Starts a local Ray instance unless Ray is already initialised or ``args.address`` names a
    cluster to join; shuts down only what it started.
    """
    started = False
    if not ray.is_initialized():
        if args.address:
            ray.init(address=args.address)
        else:
            ray.init(num_cpus=max(1, args.num_env_runners + 1), include_dashboard=False)
        started = True
    algo = build_config(
        num_herders=args.num_herders,
        num_sheep=args.num_sheep,
        max_cycles=args.max_cycles,
        num_env_runners=args.num_env_runners,
        train_batch_size=args.train_batch_size,
        minibatch_size=args.minibatch_size,
        num_epochs=args.num_epochs,
        seed=args.seed,
    ).build_algo()
    summaries: list[IterationSummary] = []
    try:
        for i in range(1, args.iterations + 1):
            s = summarize(algo.train(), i)
            summaries.append(s)
            print(
                f"iteration {s.iteration}: env steps {s.env_steps}, mean team return "
                f"{s.team_return:.2f}, success rate {s.success_rate:.2f}, "
                f"loss {s.total_loss:.3f} (policy {s.policy_loss:.3f}, value {s.vf_loss:.3f})",
                flush=True,
            )
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    return summaries


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Command-line flags of this example."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--iterations", type=int, default=10, help="algo.train() calls")
    parser.add_argument(
        "--num-env-runners",
        type=int,
        default=0,
        help="sampling worker processes (0: sample in the driver)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="address of a running Ray cluster to join; None: start a local Ray",
    )
    parser.add_argument("--num-herders", type=int, default=3, help="M herders")
    parser.add_argument("--num-sheep", type=int, default=10, help="N sheep")
    parser.add_argument("--max-cycles", type=int, default=400, help="episode limit (steps)")
    parser.add_argument(
        "--train-batch-size", type=int, default=4000, help="env steps per iteration"
    )
    parser.add_argument("--minibatch-size", type=int, default=500, help="SGD minibatch")
    parser.add_argument("--num-epochs", type=int, default=10, help="SGD passes per batch")
    parser.add_argument("--seed", type=int, default=0, help="RLlib's seed")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> list[IterationSummary]:
    """Entry point: parse flags and train."""
    return run(parse_args(argv))


if __name__ == "__main__":
    main()
