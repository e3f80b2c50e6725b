"""IPPO with parameter sharing on the batched vector herding env, in one readable file.

The algorithm, the network, the arguments and the history columns are those of
:mod:`policies.ippo` (its :class:`~policies.ippo.Args`, :class:`~policies.ippo.Agent`,
:func:`~policies.ippo.gae` and :func:`~policies.ippo.ppo_update`); only the rollout differs.
Instead of ``num_envs`` PettingZoo envs stepped one by one in Python, one
``herding_v0.vector_env(num_envs, ...)`` steps all of them per call:

- observations arrive as one (B, M, D) array and go through the shared network as B * M rows;
  the actions go back as one (B, M, 2) array;
- sub-envs that end are reset by the vector env in the same step (Gymnasium's same-step
  autoreset): the returned observation already starts the next episode, the last one is in
  ``infos["final_obs"]`` for the ended rows (``infos["_final"]``). A truncated episode's last
  reward is bootstrapped with gamma * V(final observation), as in :mod:`policies.ippo`;
- episode returns, success and time-to-goal are tracked per sub-env with arrays.

Evaluation runs the deterministic policy on the PettingZoo env (:func:`policies.ippo.evaluate`),
on the same fixed start seeds as the PettingZoo trainer: a policy trained on the vector env's
``numba`` backend is scored on the reference (pymunk) dynamics, against the same starts as the
heuristic baselines of ``benchmarks.multi_herder``.

The command line is ``examples/cleanrl_ippo_vector.py``; ``python -m benchmarks.multi_herder
--backend vector`` trains with this module. Needs the ``torch`` extra.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from herd_marl.envs import herding_v0
from policies.ippo import (
    EVAL_COLUMNS,
    Agent,
    Args,
    ArgsError,
    Evaluation,
    TrainResult,
    agent_policy,
    evaluate,
    evaluate_if_due,
    gae,
    plot_learning_curve,
    ppo_update,
    seed_everything,
    update_row,
    versions,
    write_csv,
)

__all__ = [
    "BACKENDS",
    "EVAL_COLUMNS",
    "Agent",
    "Args",
    "ArgsError",
    "Evaluation",
    "TrainResult",
    "agent_policy",
    "evaluate",
    "make_vector_env",
    "plot_learning_curve",
    "train",
    "versions",
    "write_csv",
]

BACKENDS = ("numba", "pymunk")
"""Backends of the vector env: the compiled batched step, or B pymunk worlds in one loop."""


def make_vector_env(args: Args, backend: str = "numba") -> Any:
    """The vector env of a run: ``args.num_envs`` sub-envs, continuous actions, seeded by
    ``args.seed`` (sub-env i of seed s starts the same in any batch size)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is not one of {BACKENDS}")
    return herding_v0.vector_env(
        args.num_envs,
        num_herders=args.num_herders,
        num_sheep=args.num_sheep,
        action_type="continuous",
        backend=backend,
        seed=args.seed,
        max_cycles=args.max_cycles,
        start=args.start,
    )


def train(
    args: Args,
    on_update: Callable[[dict[str, float]], None] | None = None,
    backend: str = "numba",
) -> TrainResult:
    """Train IPPO as ``args`` say on the vector env; ``on_update(row)`` gets each history row.

    One update collects ``args.num_steps`` steps of all ``args.num_envs`` sub-envs
    (``args.batch_size`` env steps, times M herder samples), then runs
    :func:`policies.ippo.ppo_update`.
    """
    seed_everything(args.seed, args.torch_deterministic, args.num_threads)
    env = make_vector_env(args, backend)
    e, m, t_len = args.num_envs, args.num_herders, args.num_steps
    obs_space = env.single_observation_space
    act_dim = int(env.single_action_space.shape[0])
    obs_dim = int(obs_space.shape[0])
    dt = float(env.dt)
    agent = Agent(obs_space.high, act_dim, args.hidden_size, args.init_log_std)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    obs_buf = torch.zeros((t_len, e, m, obs_dim))
    act_buf = torch.zeros((t_len, e, m, act_dim))
    logp_buf = torch.zeros((t_len, e, m))
    val_buf = torch.zeros((t_len, e, m))
    rew_buf = torch.zeros((t_len, e, m))
    done_buf = torch.zeros((t_len, e))

    next_obs, _ = env.reset(seed=args.seed)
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
            obs_t = torch.as_tensor(np.asarray(next_obs, dtype=np.float32))
            with torch.no_grad():
                action, logp, _, value = agent.get_action_and_value(obs_t.reshape(e * m, obs_dim))
            obs_buf[t] = obs_t
            act_buf[t] = action.reshape(e, m, act_dim)
            logp_buf[t] = logp.reshape(e, m)
            val_buf[t] = value.reshape(e, m)
            env_actions = np.clip(action.numpy().reshape(e, m, act_dim), -1.0, 1.0)
            next_obs, rewards, terminations, truncations, infos = env.step(env_actions)
            reward = np.asarray(rewards, dtype=np.float64)[:, 0]  # the shared team reward
            episode_return += reward
            episode_steps += 1
            rew_buf[t] = torch.as_tensor(np.asarray(rewards, dtype=np.float32) * args.reward_scale)
            ended = np.asarray(infos["_final"], dtype=bool)
            if not ended.any():
                continue
            terminated = np.asarray(terminations, dtype=bool)[:, 0]
            truncated = ended & np.asarray(truncations, dtype=bool)[:, 0] & ~terminated
            if truncated.any():
                # bootstrap: the time limit is not part of the task's dynamics
                final = torch.as_tensor(np.asarray(infos["final_obs"], dtype=np.float32)[truncated])
                with torch.no_grad():
                    bootstrap = agent.get_value(final.reshape(-1, obs_dim)).reshape(-1, m)
                rew_buf[t, torch.as_tensor(truncated)] += args.gamma * bootstrap
            done_buf[t, torch.as_tensor(ended)] = 1.0
            success = np.asarray(infos["success"], dtype=bool)
            for i in np.flatnonzero(ended):
                ended_success.append(bool(success[i]))
                ended_return.append(float(episode_return[i]))
                if success[i]:
                    ended_duration.append(float(episode_steps[i]) * dt)
            episode_return[ended] = 0.0
            episode_steps[ended] = 0

        with torch.no_grad():
            next_value = agent.get_value(
                torch.as_tensor(np.asarray(next_obs, dtype=np.float32)).reshape(e * m, obs_dim)
            ).reshape(e, m)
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
    env.close()
    return TrainResult(agent=agent, history=history, seconds=time.time() - start)
