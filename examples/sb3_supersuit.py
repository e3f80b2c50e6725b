"""Stable-Baselines3 PPO on herding_v0 through SuperSuit: parameter sharing by vectorisation.

SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns the PettingZoo ``ParallelEnv`` with M
herders into a vector env of M slots (one per herder; all herders have identical spaces, as it
requires), and ``concat_vec_envs_v1`` stacks several copies into one SB3 ``VecEnv``. SB3's PPO
then trains ONE policy on every herder's experience: parameter sharing with no glue code.

Three SuperSuit details are handled here, none needing a change to herding_v0:
- Seeding: SB3's ``PPO(seed=...)`` calls ``VecEnv.seed()``, which SuperSuit's concatenated env
  lacks. So torch/NumPy/Python are seeded with SB3's ``set_random_seed`` and the envs with one
  ``reset(seed=...)`` of SuperSuit's inner vector env (env copy k gets seed + k).
- Success: when an episode ends, SuperSuit resets the env at once and merges the new episode's
  reset infos over the last step's, so ``info["success"]`` of the last step is lost. The last
  observation survives as ``info["terminal_observation"]``; its index 10 is d2, the COM-to-goal
  distance, and the episode succeeded iff d2 < goal_radius.
- Time limits: SuperSuit's SB3 wrapper merges truncation into ``done`` and drops it, so PPO
  would treat the 400-step limit as a terminal state and never bootstrap its value.
  :class:`TimeLimitAwareVecEnv` marks truncated slots with ``info["TimeLimit.truncated"]``,
  which SB3 reads to bootstrap from ``info["terminal_observation"]``.

Logs (SB3's logger, stdout and ``<output-dir>/progress.csv``): SB3's ``train/*`` losses,
``rollout/ep_rew_mean`` (the team return, which every herder shares) and
``herding/success_rate`` over the episodes ended in each rollout.

Usage::

    python examples/sb3_supersuit.py --total-timesteps 100000

Install: ``pip install -e '.[sb3]'``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from herd_marl.extras import missing_extra

try:
    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper
except ModuleNotFoundError as error:
    raise SystemExit(missing_extra(error, "sb3", "examples/sb3_supersuit.py")) from error

from herd_marl.envs import herding_v0

D2_INDEX = 10
"""Index of d2 (COM-to-goal distance, m) in a herder's observation (herding_v0 docstring)."""


def make_vec_env(
    num_herders: int = 3,
    num_sheep: int = 10,
    max_cycles: int = 400,
    num_vec_envs: int = 4,
    seed: int = 0,
) -> VecEnv:
    """``num_vec_envs`` copies of herding_v0 as one SB3 VecEnv of num_vec_envs * M slots."""
    env = herding_v0.parallel_env(
        num_herders=num_herders,
        num_sheep=num_sheep,
        action_type="continuous",
        max_cycles=max_cycles,
    )
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = TimeLimitAwareVecEnv(ss.concat_vec_envs_v1(vec, num_vec_envs, num_cpus=0))
    vec.venv.reset(seed=seed)  # SuperSuit's ConcatVecEnv has no seed(); reset(seed) seeds it
    return VecMonitor(vec)


class TimeLimitAwareVecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper that keeps a time limit apart from a termination.

    ``done`` is still ``terminated or truncated`` (SB3's VecEnv contract), and a slot that was
    truncated without terminating carries ``info["TimeLimit.truncated"] = True``: SB3's
    on-policy algorithms then add ``gamma * V(info["terminal_observation"])`` to its reward
    instead of treating the time limit as the end of the task.
    """

    def step_wait(self):  # type: ignore[no-untyped-def]
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        for slot, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncations[slot] and not terminations[slot])
        return observations, rewards, np.logical_or(terminations, truncations), infos


class HerdingStats(BaseCallback):
    """Records ``herding/success_rate`` and ``herding/team_return`` for every rollout.

    Args:
        num_herders: M, the slots per env copy (each episode is counted once, at slot 0).
        goal_radius: success radius d_G (m).
    """

    def __init__(self, num_herders: int, goal_radius: float) -> None:
        super().__init__()
        self.num_herders = num_herders
        self.goal_radius = goal_radius
        self.successes: list[float] = []
        self.returns: list[float] = []
        self.history: list[dict[str, float]] = []

    def _on_rollout_start(self) -> None:
        self.successes, self.returns = [], []

    def _on_step(self) -> bool:
        for slot in np.flatnonzero(self.locals["dones"]):
            if slot % self.num_herders:
                continue
            info = self.locals["infos"][slot]
            d2 = float(info["terminal_observation"][D2_INDEX])
            self.successes.append(float(d2 < self.goal_radius))
            self.returns.append(float(info["episode"]["r"]))
        return True

    def _on_rollout_end(self) -> None:
        row = {
            "env_steps": float(self.num_timesteps // self.num_herders),
            "episodes": float(len(self.successes)),
            "success_rate": float(np.mean(self.successes)) if self.successes else math.nan,
            "team_return": float(np.mean(self.returns)) if self.returns else math.nan,
        }
        self.history.append(row)
        self.logger.record("herding/success_rate", row["success_rate"])
        self.logger.record("herding/team_return", row["team_return"])


@dataclass(frozen=True)
class RunSummary:
    """What a run produced.

    Attributes:
        model: the trained SB3 PPO model (one policy for all herders).
        rollouts: per rollout: env_steps, episodes, success_rate, team_return.
        losses: SB3's ``train/*`` values after the last update (loss, value_loss, ...).
    """

    model: PPO
    rollouts: list[dict[str, float]]
    losses: dict[str, float]


def train(
    total_timesteps: int = 100_000,
    n_steps: int = 512,
    batch_size: int = 512,
    n_epochs: int = 10,
    num_vec_envs: int = 4,
    num_herders: int = 3,
    num_sheep: int = 10,
    max_cycles: int = 400,
    seed: int = 0,
    output_dir: str | None = "results/sb3_supersuit",
    verbose: int = 1,
) -> RunSummary:
    """Train SB3 PPO with parameter sharing; ``total_timesteps`` counts herder steps (SB3's).

    Each rollout holds ``n_steps`` steps of every slot (``n_steps * num_vec_envs * M`` samples).
    ``output_dir=None`` logs to stdout only.
    """
    set_random_seed(seed)
    vec = make_vec_env(num_herders, num_sheep, max_cycles, num_vec_envs, seed)
    goal_radius = herding_v0.parallel_env(num_herders=num_herders).task.params.goal_radius
    model = PPO(
        "MlpPolicy",
        vec,
        n_steps=n_steps,
        batch_size=batch_size,
        n_epochs=n_epochs,
        learning_rate=3e-4,
        gamma=0.99,
        policy_kwargs={"net_arch": [64, 64]},
        verbose=verbose,
    )
    formats = (["stdout"] if verbose else []) + (["csv"] if output_dir else [])
    model.set_logger(configure(str(Path(output_dir)) if output_dir else None, formats))
    stats = HerdingStats(num_herders, goal_radius)
    model.learn(total_timesteps=total_timesteps, callback=stats)
    losses = {
        key.removeprefix("train/"): float(value)
        for key, value in model.logger.name_to_value.items()
        if key.startswith("train/")
    }
    vec.close()
    return RunSummary(model=model, rollouts=stats.history, losses=losses)


def main(argv: Sequence[str] | None = None) -> RunSummary:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--total-timesteps", type=int, default=100_000, help="herder steps (SB3 timesteps)"
    )
    parser.add_argument("--n-steps", type=int, default=512, help="rollout length per slot")
    parser.add_argument("--batch-size", type=int, default=512, help="SGD minibatch")
    parser.add_argument("--n-epochs", type=int, default=10, help="SGD passes per rollout")
    parser.add_argument("--num-vec-envs", type=int, default=4, help="env copies")
    parser.add_argument("--num-herders", type=int, default=3, help="M herders")
    parser.add_argument("--num-sheep", type=int, default=10, help="N sheep")
    parser.add_argument("--max-cycles", type=int, default=400, help="episode limit (steps)")
    parser.add_argument("--seed", type=int, default=0, help="seed of torch, NumPy and the envs")
    parser.add_argument(
        "--output-dir", default="results/sb3_supersuit", help="folder of SB3's progress.csv"
    )
    a = parser.parse_args(argv)
    summary = train(
        total_timesteps=a.total_timesteps,
        n_steps=a.n_steps,
        batch_size=a.batch_size,
        n_epochs=a.n_epochs,
        num_vec_envs=a.num_vec_envs,
        num_herders=a.num_herders,
        num_sheep=a.num_sheep,
        max_cycles=a.max_cycles,
        seed=a.seed,
        output_dir=a.output_dir,
    )
    for row in summary.rollouts:
        print(
            f"env steps {int(row['env_steps'])}: episodes {int(row['episodes'])}, "
            f"success rate {row['success_rate']:.2f}, team return {row['team_return']:.2f}"
        )
    return summary


if __name__ == "__main__":
    main()
