"""TorchRL IPPO on herding_v0: herders grouped in one tensordict, one shared policy and critic.

TorchRL's ``PettingZooWrapper`` takes the PettingZoo ``ParallelEnv`` as it is; with
``--num-envs B`` the env is instead ``herding_v0.torchrl_env(num_envs=B, ...)``, B herding envs
batched on the vector backend (batch size [B], the same keys). All herders go
into one group, ``"herder"``, so their observations, actions, rewards and done flags are stacked
along an agent dimension and pass through one network with shared parameters
(``MultiAgentMLP(share_params=True, centralised=False)``: independent PPO). No mask is needed
(``use_mask=False``): herding_v0's herders all terminate or truncate together.

The loop is TorchRL's usual one: a ``Collector`` gathers ``frames_per_batch`` env steps, GAE
writes advantages and value targets, and ``ClipPPOLoss`` is minimised over a few epochs of
minibatches. ``check_env_specs`` runs on the transformed env before training.

Usage::

    python examples/torchrl_ippo.py --iterations 20
    python examples/torchrl_ippo.py --iterations 20 --num-envs 16   # the vector env

Install: ``pip install -e '.[torchrl]'``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from herd_marl.extras import missing_extra

try:
    import torch
    from tensordict import TensorDictBase
    from tensordict.nn import TensorDictModule
    from tensordict.nn.distributions import NormalParamExtractor
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.data import TensorDictReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
    from torchrl.data.replay_buffers.storages import LazyTensorStorage
    from torchrl.envs import Compose, EnvBase, ObservationNorm, RewardSum, TransformedEnv
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal, ValueOperator
    from torchrl.objectives import ClipPPOLoss, ValueEstimators
except ModuleNotFoundError as error:
    raise SystemExit(missing_extra(error, "torchrl", "examples/torchrl_ippo.py")) from error

from herd_marl.envs import herding_v0

GROUP = "herder"


def make_env(
    num_herders: int = 3,
    num_sheep: int = 10,
    max_cycles: int = 400,
    seed: int = 0,
    num_envs: int | None = None,
) -> TransformedEnv:
    """herding_v0 in TorchRL: all herders in group ``"herder"``, observations scaled to [-1, 1].

    ``num_envs=None`` wraps one PettingZoo env with ``PettingZooWrapper``; an integer B builds
    ``herding_v0.torchrl_env(num_envs=B, ...)`` (batch size [B], same keys). The observation is
    multiplied by 1 / (the space's upper bounds); the episode's summed reward is kept under
    ``("herder", "episode_reward")``.
    """
    env: EnvBase
    if num_envs is None:
        base = herding_v0.parallel_env(
            num_herders=num_herders,
            num_sheep=num_sheep,
            action_type="continuous",
            max_cycles=max_cycles,
        )
        high = base.observation_space(base.possible_agents[0]).high
        env = PettingZooWrapper(
            env=base,
            group_map={GROUP: list(base.possible_agents)},
            use_mask=False,
            seed=seed,
        )
    else:
        env = herding_v0.torchrl_env(
            num_envs=num_envs,
            num_herders=num_herders,
            num_sheep=num_sheep,
            action_type="continuous",
            max_cycles=max_cycles,
            seed=seed,
        )
        high = env.vector_env.single_observation_space.high
    return TransformedEnv(
        env,
        Compose(
            ObservationNorm(
                in_keys=[(GROUP, "observation")],
                loc=torch.zeros(high.shape[0]),
                scale=torch.as_tensor(1.0 / high, dtype=torch.float32),
                standard_normal=False,
            ),
            RewardSum(in_keys=[env.reward_key], out_keys=[(GROUP, "episode_reward")]),
        ),
    )


def make_actor_critic(
    env: TransformedEnv, hidden: int = 64
) -> tuple[ProbabilisticActor, ValueOperator]:
    """Shared-parameter Gaussian (tanh-squashed) policy and critic over the herder group."""
    obs_dim = env.observation_spec[GROUP, "observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched[GROUP, "action"]
    n_agents = env.observation_spec[GROUP, "observation"].shape[-2]
    actor_net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=2 * action_spec.shape[-1],
            n_agents=n_agents,
            centralised=False,
            share_params=True,
            depth=2,
            num_cells=hidden,
            activation_class=nn.Tanh,
        ),
        NormalParamExtractor(),
    )
    policy = ProbabilisticActor(
        module=TensorDictModule(
            actor_net,
            in_keys=[(GROUP, "observation")],
            out_keys=[(GROUP, "loc"), (GROUP, "scale")],
        ),
        spec=env.full_action_spec_unbatched,
        in_keys=[(GROUP, "loc"), (GROUP, "scale")],
        out_keys=[(GROUP, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )
    critic = ValueOperator(
        module=MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralised=False,
            share_params=True,
            depth=2,
            num_cells=hidden,
            activation_class=nn.Tanh,
        ),
        in_keys=[(GROUP, "observation")],
        out_keys=[(GROUP, "state_value")],
    )
    return policy, critic


@dataclass(frozen=True)
class IterationSummary:
    """One collector batch and the PPO epochs on it.

    Attributes:
        iteration: 1-based iteration.
        env_steps: environment steps collected so far.
        episodes: episodes that ended in this batch.
        team_return: mean return of the ended episodes (the reward every herder shares; NaN if
            none ended).
        success_rate: fraction of ended episodes that succeeded (NaN if none ended).
        loss_objective, loss_critic, loss_entropy: mean ClipPPOLoss terms over the minibatches.
    """

    iteration: int
    env_steps: int
    episodes: int
    team_return: float
    success_rate: float
    loss_objective: float
    loss_critic: float
    loss_entropy: float


def episode_stats(batch: TensorDictBase) -> tuple[int, float, float]:
    """(episodes ended, mean team return, success rate) of a collected batch."""
    done = batch["next", "done"].squeeze(-1)
    episodes = int(done.sum())
    if episodes == 0:
        return 0, math.nan, math.nan
    returns = batch["next", GROUP, "episode_reward"][done].mean(dim=(-2, -1))
    success = batch["next", GROUP, "info", "success"][done].amax(dim=-1)
    return episodes, float(returns.mean()), float(success.mean())


def train(
    iterations: int = 10,
    frames_per_batch: int = 4000,
    minibatch_size: int = 500,
    num_epochs: int = 10,
    num_herders: int = 3,
    num_sheep: int = 10,
    max_cycles: int = 400,
    lr: float = 3e-4,
    seed: int = 0,
    num_envs: int | None = None,
) -> list[IterationSummary]:
    """Run IPPO for ``iterations`` collector batches; print and return one summary per batch.

    ``num_envs`` (None: one PettingZoo env) batches that many envs on the vector backend; a
    batch then holds ``frames_per_batch / num_envs`` steps of each, so it must divide evenly.
    """
    if num_envs is not None and (num_envs < 1 or frames_per_batch % num_envs):
        raise ValueError(
            f"frames_per_batch={frames_per_batch} must be a multiple of num_envs={num_envs}"
        )
    torch.manual_seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - legacy global state some libraries still draw from
    env = make_env(num_herders, num_sheep, max_cycles, seed, num_envs)
    check_env_specs(env)
    policy, critic = make_actor_critic(env)
    collector = Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch * iterations,
    )
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(frames_per_batch),
        sampler=SamplerWithoutReplacement(),
        batch_size=minibatch_size,
    )
    loss_module = ClipPPOLoss(
        actor_network=policy,
        critic_network=critic,
        clip_epsilon=0.2,
        entropy_coeff=0.0,
        normalize_advantage=True,
    )
    loss_module.set_keys(
        reward=(GROUP, "reward"),
        action=(GROUP, "action"),
        value=(GROUP, "state_value"),
        done=(GROUP, "done"),
        terminated=(GROUP, "terminated"),
    )
    loss_module.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optimizer = torch.optim.Adam(loss_module.parameters(), lr)

    summaries: list[IterationSummary] = []
    env_steps = 0
    for i, batch in enumerate(collector, start=1):
        env_steps += batch.numel()
        with torch.no_grad():
            loss_module.value_estimator(
                batch,
                params=loss_module.critic_network_params,
                target_params=loss_module.target_critic_network_params,
            )
        buffer.extend(batch.reshape(-1))
        terms: dict[str, list[float]] = {
            "loss_objective": [],
            "loss_critic": [],
            "loss_entropy": [],
        }
        for _ in range(num_epochs):
            for _ in range(max(1, frames_per_batch // minibatch_size)):
                losses = loss_module(buffer.sample())
                total = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
                optimizer.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss_module.parameters(), 0.5)
                optimizer.step()
                for key, values in terms.items():
                    values.append(float(losses[key].detach()))
        collector.update_policy_weights_()
        episodes, team_return, success_rate = episode_stats(batch)
        summary = IterationSummary(
            iteration=i,
            env_steps=env_steps,
            episodes=episodes,
            team_return=team_return,
            success_rate=success_rate,
            loss_objective=float(np.mean(terms["loss_objective"])),
            loss_critic=float(np.mean(terms["loss_critic"])),
            loss_entropy=float(np.mean(terms["loss_entropy"])),
        )
        summaries.append(summary)
        print(
            f"iteration {i}: env steps {env_steps}, episodes {episodes}, mean team return "
            f"{team_return:.2f}, success rate {success_rate:.2f}, loss objective "
            f"{summary.loss_objective:.3f} critic {summary.loss_critic:.3f}",
            flush=True,
        )
    collector.shutdown()
    if not env.is_closed:
        env.close()
    return summaries


def main(argv: Sequence[str] | None = None) -> list[IterationSummary]:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--iterations", type=int, default=10, help="collector batches")
    parser.add_argument("--frames-per-batch", type=int, default=4000, help="env steps per batch")
    parser.add_argument("--minibatch-size", type=int, default=500, help="SGD minibatch")
    parser.add_argument("--num-epochs", type=int, default=10, help="SGD passes per batch")
    parser.add_argument("--num-herders", type=int, default=3, help="M herders")
    parser.add_argument("--num-sheep", type=int, default=10, help="N sheep")
    parser.add_argument("--max-cycles", type=int, default=400, help="episode limit (steps)")
    parser.add_argument("--lr", type=float, default=3e-4, help="Adam step size")
    parser.add_argument("--seed", type=int, default=0, help="torch and env seed")
    parser.add_argument(
        "--num-envs",
        type=int,
        default=None,
        help="batch this many envs on the vector backend; None: one PettingZoo env",
    )
    a = parser.parse_args(argv)
    return train(
        iterations=a.iterations,
        frames_per_batch=a.frames_per_batch,
        minibatch_size=a.minibatch_size,
        num_epochs=a.num_epochs,
        num_herders=a.num_herders,
        num_sheep=a.num_sheep,
        max_cycles=a.max_cycles,
        lr=a.lr,
        seed=a.seed,
        num_envs=a.num_envs,
    )


if __name__ == "__main__":
    main()
