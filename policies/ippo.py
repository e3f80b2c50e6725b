"""IPPO with parameter sharing on multi-herder herding_v0, in one readable file (CleanRL style).

Independent PPO: every herder acts on its own observation through ONE shared actor-critic
network (the herders' spaces are identical, so their samples are pooled into one batch). The
critic sees the herder's own observation only (no centralised critic: that would be MAPPO). The
team reward of herding_v0 is shared, so every herder gets the same reward; advantages are computed
per herder from its own value estimates.

Details that matter here:

- ``num_envs`` copies of the PettingZoo ``ParallelEnv`` are stepped in a plain loop (no vector
  env library); all herders of an env terminate (success) or truncate (``max_cycles``) together,
  as herding_v0 specifies, and the env is reset at once.
- Observations are divided by the observation space's upper bounds, which puts every index in
  [-1, 1] (positions and offsets in metres up to 7, angles up to pi).
- A truncated episode is not a failure of the value function: its last reward is bootstrapped
  with gamma * V(final observation), so only success ends the return.
- The step size (1e-3) and the initial policy spread (log-std -1, std 0.37) were picked from
  a four-setting sweep on M = 2 (one seed, 100k steps): with log-std 0 (std 1, most actions
  clipped to the box) and 3e-4 the success rate stalled around 0.3-0.75; these reached 1.0.
- Success rate and time-to-goal are logged from the training episodes and from periodic
  deterministic evaluations (the policy's mean action) on fixed start seeds.

This module is the trainer (:class:`Args`, :func:`train`, :func:`evaluate` and the outputs); it
lives in the installed ``policies`` package so that ``benchmarks.multi_herder`` imports it as a
module. :mod:`policies.ippo_vector` runs the same algorithm (:func:`gae`, :func:`ppo_update`) on
the batched vector env instead of a loop of PettingZoo envs. Its command line is
``examples/cleanrl_ippo.py`` (one flag per field of :class:`Args`)::

    python examples/cleanrl_ippo.py --num-herders 3 --total-timesteps 150000

Needs the ``torch`` extra (``pip install -e '.[torch]'``); ``policies`` itself does not import
this module, so the core install stays torch-free.
"""

from __future__ import annotations

import csv
import math
import numbers
import platform
import random
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn
from torch.distributions import Normal

from herd_marl.env import HerdMarlEnv
from herd_marl.envs import herding_v0

FloatArray = NDArray[np.float32]
Policy = Callable[[HerdMarlEnv, Mapping[str, FloatArray]], dict[str, FloatArray]]
"""A herding policy: (env, observations of the live herders) -> action dict."""


@dataclass
class Args:
    """Every setting of a run; each field is a command-line flag (``--num-herders 2``)."""

    exp_name: str = "cleanrl_ippo"
    """name of the experiment; the run folder is named <exp_name>__<seed>__<unix time>"""
    seed: int = 1
    """seed of Python's, NumPy's and torch's generators and of the envs' starts"""
    torch_deterministic: bool = True
    """make torch choose deterministic algorithms (same seed, same run)"""
    num_threads: int = 1
    """torch intra-op threads; the network is small, so one thread is fastest"""
    output_dir: str = "results/cleanrl_ippo"
    """folder that receives one sub-folder per run (CSV, PNG, run.json)"""
    save: bool = True
    """write the CSV, the PNG and run.json; False only returns the history"""

    num_herders: int = 3
    """M, the number of herders (learning agents)"""
    num_sheep: int = 10
    """N, the number of sheep"""
    max_cycles: int = 400
    """episode limit in control steps (400 = the paper's 20 s at 20 Hz)"""
    start: str = "constrained"
    """start distribution of training and evaluation episodes: constrained or unconstrained"""

    total_timesteps: int = 150_000
    """environment steps to train for, summed over the envs (one step moves every herder)"""
    learning_rate: float = 1e-3
    """Adam step size"""
    anneal_lr: bool = True
    """decay the step size linearly to zero over the run"""
    num_envs: int = 8
    """envs stepped side by side"""
    num_steps: int = 128
    """steps per env in each rollout; a batch holds num_envs * num_steps * M samples"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """lambda of generalised advantage estimation"""
    num_minibatches: int = 4
    """minibatches per epoch"""
    update_epochs: int = 10
    """passes over each batch"""
    norm_adv: bool = True
    """normalise advantages within each minibatch"""
    clip_coef: float = 0.2
    """PPO's surrogate clipping coefficient"""
    clip_vloss: bool = True
    """clip the value loss like the policy ratio"""
    ent_coef: float = 0.0
    """entropy bonus weight"""
    vf_coef: float = 0.5
    """value loss weight"""
    max_grad_norm: float = 0.5
    """gradient norm clip"""
    target_kl: float | None = None
    """stop an update's epochs early once the approximate KL exceeds this (None: never)"""
    reward_scale: float = 0.1
    """factor on the rewards the learner sees (episode returns reach ~60; logs stay unscaled)"""
    hidden_size: int = 64
    """width of the two hidden layers of the actor and of the critic"""
    init_log_std: float = -1.0
    """initial log standard deviation of the Gaussian policy (actions live in [-1, 1])"""

    eval_every: int = 10
    """evaluate the deterministic policy every this many updates (and after the last); 0 never"""
    eval_episodes: int = 10
    """episodes per evaluation"""
    eval_seed: int = 10_000
    """evaluation episode k starts from reset(seed=eval_seed + k), the same at every evaluation"""

    @property
    def batch_size(self) -> int:
        """Env steps per update (num_envs * num_steps)."""
        return self.num_envs * self.num_steps

    def __post_init__(self) -> None:
        _check_args(self)

    @property
    def num_updates(self) -> int:
        """Updates in the run: whole batches within ``total_timesteps`` (at least one, since
        :class:`Args` requires ``total_timesteps >= batch_size``)."""
        return self.total_timesteps // self.batch_size


_INTEGER_FIELDS: dict[str, int] = {
    "seed": 0,
    "num_threads": 1,
    "num_herders": 1,
    "num_sheep": 1,
    "max_cycles": 1,
    "total_timesteps": 1,
    "num_envs": 1,
    "num_steps": 1,
    "num_minibatches": 1,
    "update_epochs": 1,
    "hidden_size": 1,
    "eval_every": 0,
    "eval_episodes": 0,
    "eval_seed": 0,
}
"""Integer fields of :class:`Args` and the least value each may take."""

_POSITIVE_FIELDS = ("learning_rate", "clip_coef", "max_grad_norm", "reward_scale")
_NON_NEGATIVE_FIELDS = ("ent_coef", "vf_coef")
_UNIT_FIELDS = ("gamma", "gae_lambda")


class ArgsError(ValueError):
    """A field of :class:`Args` holds a value the trainer cannot run with.

    Attributes:
        field: the name of the offending field (the command line maps it to its flag).
    """

    def __init__(self, field: str, value: object, expected: str) -> None:
        super().__init__(f"{field}={value!r} is not valid; expected {expected}")
        self.field = field


def _check_args(args: Args) -> None:
    """Reject a setting that would crash the run midway or silently do something else (a zero
    batch, no update, a NaN step size), naming the field and what it must be."""

    def fail(name: str, expected: str) -> None:
        raise ArgsError(name, getattr(args, name), expected)

    for name, least in _INTEGER_FIELDS.items():
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
            fail(name, f"an integer >= {least}")
    real = (numbers.Real,)
    for name in (*_POSITIVE_FIELDS, *_NON_NEGATIVE_FIELDS, *_UNIT_FIELDS, "init_log_std"):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, real) or not math.isfinite(value):
            fail(name, "a finite real number")
    for name in _POSITIVE_FIELDS:
        if getattr(args, name) <= 0:
            fail(name, "a number > 0")
    for name in _NON_NEGATIVE_FIELDS:
        if getattr(args, name) < 0:
            fail(name, "a number >= 0")
    for name in _UNIT_FIELDS:
        if not 0 <= getattr(args, name) <= 1:
            fail(name, "a number in [0, 1]")
    if args.target_kl is not None and not (
        isinstance(args.target_kl, real) and math.isfinite(args.target_kl) and args.target_kl > 0
    ):
        fail("target_kl", "None or a finite number > 0")
    if args.start not in ("constrained", "unconstrained"):
        fail("start", "'constrained' or 'unconstrained'")
    if args.total_timesteps < args.batch_size:
        fail(
            "total_timesteps",
            f"at least one batch, num_envs * num_steps = {args.batch_size} env steps",
        )
    samples = args.batch_size * args.num_herders
    if args.num_minibatches > samples:
        fail(
            "num_minibatches",
            f"at most the {samples} samples of a batch (num_envs * num_steps * num_herders)",
        )


# ----------------------------------------------------------------------------- env and seeding
def make_env(args: Args) -> HerdMarlEnv:
    """One herding_v0 ParallelEnv with continuous actions, as ``args`` describe it."""
    return herding_v0.parallel_env(
        num_herders=args.num_herders,
        num_sheep=args.num_sheep,
        action_type="continuous",
        max_cycles=args.max_cycles,
        start=args.start,
    )


def seed_everything(seed: int, torch_deterministic: bool = True, num_threads: int = 1) -> None:
    """Seed Python's, NumPy's global and torch's generators; choose deterministic kernels."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - legacy global state some libraries still draw from
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(torch_deterministic)
    torch.set_num_threads(num_threads)


def env_seeds(seed: int, count: int) -> list[int]:
    """Distinct start seeds for ``count`` training envs, disjoint across run seeds in practice."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(count)]


# ----------------------------------------------------------------------------- the network
def layer_init(layer: nn.Linear, std: float = math.sqrt(2.0), bias: float = 0.0) -> nn.Linear:
    """Orthogonal weights and constant bias, as in CleanRL's PPO."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


class Agent(nn.Module):
    """Shared actor-critic for every herder: Gaussian policy with a learned log-std per action.

    Args:
        obs_high: the observation space's upper bounds; observations are divided by them.
        action_dim: size of the continuous action (2 for herding_v0).
        hidden_size: width of the hidden layers.
        init_log_std: initial log standard deviation of every action component.
    """

    def __init__(
        self,
        obs_high: NDArray[np.floating],
        action_dim: int,
        hidden_size: int,
        init_log_std: float = 0.0,
    ) -> None:
        super().__init__()
        high = np.asarray(obs_high, dtype=np.float32)
        if np.any(high <= 0) or not np.all(np.isfinite(high)):
            raise ValueError("obs_high must be finite and positive to scale observations")
        self.register_buffer("obs_scale", torch.as_tensor(1.0 / high))
        obs_dim = high.shape[0]
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden_size)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden_size, hidden_size)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden_size, 1), std=1.0),
        )
        self.actor_mean = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden_size)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden_size, hidden_size)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden_size, action_dim), std=0.01),
        )
        self.actor_logstd = nn.Parameter(torch.full((1, action_dim), float(init_log_std)))

    def get_value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(o) for a batch of raw observations, shape (B,)."""
        return self.critic(obs * self.obs_scale).squeeze(-1)

    def get_action_and_value(
        self, obs: torch.Tensor, action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample (or score) actions: (action, log-prob, entropy, value), batch first."""
        x = obs * self.obs_scale
        mean = self.actor_mean(x)
        std = torch.exp(self.actor_logstd.expand_as(mean))
        dist = Normal(mean, std)
        if action is None:
            action = dist.sample()
        return (
            action,
            dist.log_prob(action).sum(-1),
            dist.entropy().sum(-1),
            self.critic(x).squeeze(-1),
        )

    def deterministic_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The policy's mean action (used for evaluation)."""
        return self.actor_mean(obs * self.obs_scale)


def stack_obs(observations: Mapping[str, FloatArray], agents: Sequence[str]) -> FloatArray:
    """Observations of ``agents`` stacked in agent order, shape (M, obs_dim)."""
    return np.stack([observations[a] for a in agents]).astype(np.float32)


def agent_policy(agent: Agent) -> Policy:
    """The deterministic policy of ``agent`` as a ``Policy`` (mean action, clipped)."""

    def act(env: HerdMarlEnv, observations: Mapping[str, FloatArray]) -> dict[str, FloatArray]:
        with torch.no_grad():
            mean = agent.deterministic_action(
                torch.as_tensor(stack_obs(observations, env.agents))
            ).numpy()
        return {a: np.clip(mean[i], -1.0, 1.0) for i, a in enumerate(env.agents)}

    return act


# ----------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class Evaluation:
    """Outcome of a batch of evaluation episodes.

    Attributes:
        success_rate: fraction of episodes that ended in success.
        time_to_goal_s: mean duration of the successful episodes (s); NaN if none succeeded.
        mean_return: mean team return (the reward every herder shares), unscaled.
        episodes: number of episodes.
    """

    success_rate: float
    time_to_goal_s: float
    mean_return: float
    episodes: int


def evaluate(policy: Policy, args: Args, episodes: int, seed: int) -> Evaluation:
    """Run ``policy`` for ``episodes`` episodes; episode k starts from ``reset(seed=seed + k)``."""
    env = make_env(args)
    dt = env.task.world_params.dt
    successes: list[bool] = []
    durations: list[float] = []
    returns: list[float] = []
    for k in range(episodes):
        observations, _ = env.reset(seed=seed + k)
        total, steps, success = 0.0, 0, False
        while env.agents:
            observations, rewards, _, _, infos = env.step(policy(env, observations))
            steps += 1
            total += float(next(iter(rewards.values())))
            success = bool(next(iter(infos.values()))["success"])
        successes.append(success)
        returns.append(total)
        if success:
            durations.append(steps * dt)
    env.close()
    return Evaluation(
        success_rate=float(np.mean(successes)),
        time_to_goal_s=float(np.mean(durations)) if durations else math.nan,
        mean_return=float(np.mean(returns)),
        episodes=episodes,
    )


# ----------------------------------------------------------------------------- training
@dataclass
class TrainResult:
    """What a run produced.

    Attributes:
        agent: the trained shared network.
        history: one dict per update (the CSV's rows).
        seconds: wall-clock time of the run (s).
    """

    agent: Agent
    history: list[dict[str, float]]
    seconds: float


def train(args: Args, on_update: Callable[[dict[str, float]], None] | None = None) -> TrainResult:
    """Train IPPO as ``args`` say; ``on_update(row)`` gets each update's history row."""
    seed_everything(args.seed, args.torch_deterministic, args.num_threads)
    envs = [make_env(args) for _ in range(args.num_envs)]
    agents = envs[0].possible_agents
    m = len(agents)
    obs_space = envs[0].observation_space(agents[0])
    act_space = envs[0].action_space(agents[0])
    obs_dim, act_dim = obs_space.shape[0], act_space.shape[0]
    dt = envs[0].task.world_params.dt
    agent = Agent(obs_space.high, act_dim, args.hidden_size, args.init_log_std)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    e, t_len = args.num_envs, args.num_steps
    obs_buf = torch.zeros((t_len, e, m, obs_dim))
    act_buf = torch.zeros((t_len, e, m, act_dim))
    logp_buf = torch.zeros((t_len, e, m))
    val_buf = torch.zeros((t_len, e, m))
    rew_buf = torch.zeros((t_len, e, m))
    done_buf = torch.zeros((t_len, e))

    seeds = env_seeds(args.seed, e)
    next_obs = np.stack(
        [stack_obs(env.reset(seed=s)[0], agents) for env, s in zip(envs, seeds, strict=True)]
    )
    episode_return = np.zeros(e)
    episode_steps = np.zeros(e, dtype=np.int64)
    history: list[dict[str, float]] = []
    global_step = 0
    start = time.time()

    for update in range(1, args.num_updates + 1):
        if args.anneal_lr:
            frac = 1.0 - (update - 1.0) / args.num_updates
            optimizer.param_groups[0]["lr"] = frac * args.learning_rate
        ended_success: list[bool] = []
        ended_return: list[float] = []
        ended_duration: list[float] = []
        done_buf.zero_()

        for t in range(t_len):
            global_step += e
            obs_t = torch.as_tensor(next_obs)
            with torch.no_grad():
                action, logp, _, value = agent.get_action_and_value(obs_t.reshape(e * m, obs_dim))
            obs_buf[t] = obs_t
            act_buf[t] = action.reshape(e, m, act_dim)
            logp_buf[t] = logp.reshape(e, m)
            val_buf[t] = value.reshape(e, m)
            env_actions = np.clip(action.numpy().reshape(e, m, act_dim), -1.0, 1.0)
            for i, env in enumerate(envs):
                observations, rewards, terms, truncs, infos = env.step(
                    {a: env_actions[i, j] for j, a in enumerate(agents)}
                )
                reward = float(rewards[agents[0]])
                episode_return[i] += reward
                episode_steps[i] += 1
                rew_buf[t, i] = reward * args.reward_scale
                if len(env.agents) == m:
                    next_obs[i] = stack_obs(observations, agents)
                    continue
                if env.agents:
                    raise RuntimeError(
                        f"herders {sorted(set(agents) - set(env.agents))} ended alone; this "
                        "script needs all herders to terminate or truncate together"
                    )
                terminated = bool(terms[agents[0]])
                truncated = bool(truncs[agents[0]]) and not terminated
                if truncated:
                    # bootstrap: the time limit is not part of the task's dynamics
                    with torch.no_grad():
                        rew_buf[t, i] += args.gamma * agent.get_value(
                            torch.as_tensor(stack_obs(observations, agents))
                        )
                done_buf[t, i] = 1.0
                success = bool(infos[agents[0]]["success"])
                ended_success.append(success)
                ended_return.append(float(episode_return[i]))
                if success:
                    ended_duration.append(float(episode_steps[i]) * dt)
                episode_return[i] = 0.0
                episode_steps[i] = 0
                next_obs[i] = stack_obs(env.reset()[0], agents)

        with torch.no_grad():
            next_value = agent.get_value(torch.as_tensor(next_obs).reshape(e * m, obs_dim)).reshape(
                e, m
            )
        advantages, returns = gae(rew_buf, val_buf, done_buf, next_value, args)
        stats = ppo_update(
            agent, optimizer, args, obs_buf, act_buf, logp_buf, val_buf, advantages, returns
        )
        row = update_row(
            update,
            global_step,
            ended_success,
            ended_return,
            ended_duration,
            stats,
            float(optimizer.param_groups[0]["lr"]),
            time.time() - start,
        )
        evaluate_if_due(row, agent, args, update)
        history.append(row)
        if on_update is not None:
            on_update(row)
    for env in envs:
        env.close()
    return TrainResult(agent=agent, history=history, seconds=time.time() - start)


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    next_value: torch.Tensor,
    args: Args,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation per herder, with the shared reward.

    Args:
        rewards: (T, E, M) rewards (truncated steps already include gamma * V(final obs)).
        values: (T, E, M) value estimates of the observations the actions were taken in.
        dones: (T, E) 1 where the env's episode ended at that step (success or time limit).
        next_value: (E, M) value of the observations after the last step.
        args: ``gamma`` and ``gae_lambda``.

    Returns:
        (advantages, returns), both (T, E, M); returns = advantages + values.
    """
    t_len, e, m = rewards.shape
    with torch.no_grad():
        advantages = torch.zeros((t_len, e, m))
        last_gae = torch.zeros((e, m))
        for t in reversed(range(t_len)):
            following = next_value if t == t_len - 1 else values[t + 1]
            not_done = (1.0 - dones[t]).unsqueeze(-1)
            delta = rewards[t] + args.gamma * following * not_done - values[t]
            last_gae = delta + args.gamma * args.gae_lambda * not_done * last_gae
            advantages[t] = last_gae
        returns = advantages + values
    return advantages, returns


def ppo_update(
    agent: Agent,
    optimizer: torch.optim.Optimizer,
    args: Args,
    obs: torch.Tensor,
    actions: torch.Tensor,
    log_probs: torch.Tensor,
    values: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
) -> dict[str, float]:
    """The clipped PPO update on one batch: ``update_epochs`` passes of shuffled minibatches.

    Every herder's sample (a row of the flattened (T, E, M) batch) is one sample of the shared
    network. Returns the last minibatch's losses, the mean clip fraction and the explained
    variance of the value estimates (the history columns of an update).
    """
    obs_dim, act_dim = obs.shape[-1], actions.shape[-1]
    b_obs = obs.reshape(-1, obs_dim)
    b_act = actions.reshape(-1, act_dim)
    b_logp = log_probs.reshape(-1)
    b_adv = advantages.reshape(-1)
    b_ret = returns.reshape(-1)
    b_val = values.reshape(-1)
    n_samples = b_obs.shape[0]
    minibatch = max(1, n_samples // args.num_minibatches)
    clipfracs: list[float] = []
    pg_loss = v_loss = entropy_loss = approx_kl = torch.tensor(0.0)
    for _epoch in range(args.update_epochs):
        order = torch.randperm(n_samples)
        for lo in range(0, n_samples, minibatch):
            idx = order[lo : lo + minibatch]
            _, new_logp, entropy, new_value = agent.get_action_and_value(b_obs[idx], b_act[idx])
            log_ratio = new_logp - b_logp[idx]
            ratio = log_ratio.exp()
            with torch.no_grad():
                approx_kl = ((ratio - 1.0) - log_ratio).mean()
                clipfracs.append(float(((ratio - 1.0).abs() > args.clip_coef).float().mean()))
            mb_adv = b_adv[idx]
            if args.norm_adv and mb_adv.numel() > 1:
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
            pg_loss = torch.max(
                -mb_adv * ratio,
                -mb_adv * torch.clamp(ratio, 1.0 - args.clip_coef, 1.0 + args.clip_coef),
            ).mean()
            if args.clip_vloss:
                v_unclipped = (new_value - b_ret[idx]) ** 2
                v_clipped = b_val[idx] + torch.clamp(
                    new_value - b_val[idx], -args.clip_coef, args.clip_coef
                )
                v_loss = 0.5 * torch.max(v_unclipped, (v_clipped - b_ret[idx]) ** 2).mean()
            else:
                v_loss = 0.5 * ((new_value - b_ret[idx]) ** 2).mean()
            entropy_loss = entropy.mean()
            loss = pg_loss - args.ent_coef * entropy_loss + args.vf_coef * v_loss
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
            optimizer.step()
        if args.target_kl is not None and float(approx_kl) > args.target_kl:
            break
    variance = float(b_ret.var())
    explained = math.nan if variance == 0 else 1.0 - float((b_ret - b_val).var()) / variance
    return {
        "policy_loss": float(pg_loss.detach()),
        "value_loss": float(v_loss.detach()),
        "entropy": float(entropy_loss.detach()),
        "approx_kl": float(approx_kl),
        "clipfrac": _mean_or_nan(clipfracs),
        "explained_variance": explained,
    }


def update_row(
    update: int,
    env_steps: int,
    ended_success: Sequence[bool],
    ended_return: Sequence[float],
    ended_duration: Sequence[float],
    stats: Mapping[str, float],
    learning_rate: float,
    seconds: float,
) -> dict[str, float]:
    """One update's history row (the CSV's columns), evaluation columns NaN until filled."""
    row: dict[str, float] = {
        "update": float(update),
        "env_steps": float(env_steps),
        "episodes": float(len(ended_success)),
        "train_success_rate": _mean_or_nan([float(s) for s in ended_success]),
        "train_return": _mean_or_nan(ended_return),
        "train_time_to_goal_s": _mean_or_nan(ended_duration),
        **stats,
        "learning_rate": learning_rate,
        "seconds": seconds,
    }
    row.update(dict.fromkeys(EVAL_COLUMNS, math.nan))
    return row


def evaluate_if_due(row: dict[str, float], agent: Agent, args: Args, update: int) -> None:
    """Fill ``row``'s evaluation columns when ``update`` is an evaluation update."""
    due = update % args.eval_every == 0 or update == args.num_updates if args.eval_every else False
    if due and args.eval_episodes > 0:
        result = evaluate(agent_policy(agent), args, args.eval_episodes, args.eval_seed)
        row.update(
            eval_success_rate=result.success_rate,
            eval_time_to_goal_s=result.time_to_goal_s,
            eval_return=result.mean_return,
        )


EVAL_COLUMNS = ("eval_success_rate", "eval_time_to_goal_s", "eval_return")
"""The history columns filled at evaluation updates (NaN elsewhere)."""


def _mean_or_nan(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


# ----------------------------------------------------------------------------- outputs
def versions() -> dict[str, str]:
    """Versions of Python and of the libraries a run depends on."""
    import gymnasium
    import pettingzoo
    import pymunk

    import herd_marl

    return {
        "python": platform.python_version(),
        "herd_marl": herd_marl.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "pettingzoo": pettingzoo.__version__,
        "gymnasium": gymnasium.__version__,
        "pymunk": pymunk.version,
    }


def write_csv(path: Path, rows: Sequence[Mapping[str, float]]) -> None:
    """Write ``rows`` (same keys each) as CSV; NaN becomes an empty cell."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if math.isnan(v) else f"{v:.6g}" for k, v in row.items()})


def plot_learning_curve(path: Path, history: Sequence[Mapping[str, float]], title: str) -> None:
    """Success rate and team return vs environment steps (training episodes and evaluations)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["env_steps"] for r in history])
    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8))
    train_success = np.array([r["train_success_rate"] for r in history])
    ax_s.plot(steps, train_success, ".", color="tab:blue", alpha=0.35, label="training episodes")
    evaluated = np.array([not math.isnan(r["eval_success_rate"]) for r in history])
    if evaluated.any():
        ax_s.plot(
            steps[evaluated],
            [r["eval_success_rate"] for r, ok in zip(history, evaluated, strict=True) if ok],
            "o-",
            color="tab:orange",
            label="deterministic evaluation",
        )
    ax_s.set(xlabel="environment steps", ylabel="success rate", ylim=(-0.05, 1.05))
    ax_s.legend(loc="lower right")
    ax_r.plot(steps, [r["train_return"] for r in history], ".", color="tab:blue", alpha=0.35)
    ax_r.set(xlabel="environment steps", ylabel="team return per episode")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
