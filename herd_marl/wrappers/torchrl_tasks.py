"""Any task's vector env as a TorchRL ``EnvBase``: batch size [B], one agent group per role.

``tracking_v0.torchrl_env(num_envs=B, ...)`` and ``hunting_v0.torchrl_env(num_envs=B, ...)``
build :class:`TaskTorchRLEnv` on a :class:`herd_marl.task_vector_env.TaskVectorEnv`, laid out
as TorchRL's ``PettingZooWrapper`` lays out a parallel env with ``group_map`` by role:

========================================================  ================  =========
key                                                       shape             dtype
========================================================  ================  =========
``(role, "observation")``                                 [B, A, D]         float32
``(role, "action")``                                      [B, A] or [B, A,  int64 /
                                                          2] (continuous)   float32
``(role, "reward")``                                      [B, A, 1]         float32
``(role, "done" / "terminated" / "truncated")``           [B, A, 1]         bool
``"done"`` / ``"terminated"`` / ``"truncated"``           [B, 1]            bool
``"state"`` (only with ``state=True``)                    [B, S]            float32
========================================================  ================  =========

The roles are the task's (``"tracker"``; ``"hunter"`` and, with ``learnable_prey=True``,
``"prey"``). A sub-env's root flags are set when its episode ended (every agent terminated or
truncated: the vector env's ``_final``), so a captured prey is done in its group while its
sub-env runs on; its rows then read zeros. Partial resets follow TorchRL's ``"_reset"`` keys
(root or any group's); the vector env has already reset an ended sub-env in its step, so
``_reset`` hands out that new start.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded

from herd_marl.wrappers.torchrl_vector import VectorTorchRLEnv, box_spec

__all__ = ["TaskTorchRLEnv"]

_DONE_KEYS = ("done", "terminated", "truncated")


class TaskTorchRLEnv(VectorTorchRLEnv):
    """A :class:`herd_marl.task_vector_env.TaskVectorEnv` as a TorchRL env (module docstring).

    Args:
        vector_env: the vector env to wrap (it is closed with this env).
        device: where the tensordicts live; the simulation runs on the CPU either way.
        state: also give the global state under the root key ``"state"``.
    """

    def __init__(
        self, vector_env: Any, device: str | torch.device = "cpu", state: bool = False
    ) -> None:
        roles = list(vector_env.roles)
        super().__init__(vector_env, device, state, [r.prefix for r in roles])
        self.roles = roles
        self.group_map: dict[str, list[str]] = {r.prefix: list(r.agents) for r in self.roles}
        self._make_specs()
        self._obs = {
            r.prefix: np.zeros(
                (self.num_envs, r.count, *vector_env.single_observation_spaces[r.prefix].shape),
                dtype=np.float32,
            )
            for r in self.roles
        }

    def _make_specs(self) -> None:
        device = self.device
        observations: dict[str, Any] = {}
        actions: dict[str, Any] = {}
        rewards: dict[str, Any] = {}
        dones: dict[str, Any] = {
            k: Categorical(2, shape=(1,), dtype=torch.bool, device=device) for k in _DONE_KEYS
        }
        for role in self.roles:
            a = role.count
            obs_space = self._env.single_observation_spaces[role.prefix]
            act_space = self._env.single_action_spaces[role.prefix]
            observations[role.prefix] = Composite(
                {"observation": box_spec(obs_space, (a, *obs_space.shape), device)}, shape=(a,)
            )
            if isinstance(act_space, spaces.Discrete):
                action = Categorical(int(act_space.n), shape=(a,), dtype=torch.int64, device=device)
            elif isinstance(act_space, spaces.Box):
                action = box_spec(act_space, (a, *act_space.shape), device)
            else:
                raise TypeError(f"unsupported action space {act_space}")
            actions[role.prefix] = Composite({"action": action}, shape=(a,))
            rewards[role.prefix] = Composite(
                {"reward": Unbounded(shape=(a, 1), dtype=torch.float32, device=device)},
                shape=(a,),
            )
            dones[role.prefix] = Composite(
                {
                    k: Categorical(2, shape=(a, 1), dtype=torch.bool, device=device)
                    for k in _DONE_KEYS
                },
                shape=(a,),
            )
        if self._with_state:
            space = self._env.state_space
            observations["state"] = box_spec(space, space.shape, device)
        self.full_observation_spec_unbatched = Composite(observations)
        self.full_action_spec_unbatched = Composite(actions)
        self.full_reward_spec_unbatched = Composite(rewards)
        self.full_done_spec_unbatched = Composite(dones)

    # ------------------------------------------------------------------------ conversions
    def _by_role(self, values: Any) -> dict[str, NDArray[Any]]:
        """The vector env's per-role values as a dict (it returns a bare array for one role)."""
        return values if isinstance(values, dict) else {self.roles[0].prefix: values}

    def _groups(self, obs: dict[str, NDArray[np.float32]]) -> TensorDict:
        return TensorDict(
            {
                r.prefix: TensorDict(
                    {"observation": self._tensor(obs[r.prefix], torch.float32)},
                    batch_size=(self.num_envs, r.count),
                )
                for r in self.roles
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    # ------------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        fresh = mask & ~self._pending
        if fresh.any():
            options = None if fresh.all() else {"mask": fresh}
            obs, _ = self._env.reset(options=options)
            for prefix, rows in self._by_role(obs).items():
                self._obs[prefix][fresh] = rows[fresh]
        self._pending &= ~mask
        out = self._groups(self._obs)
        if self._with_state:
            out["state"] = self._tensor(self._env.state(), torch.float32)
        shape = {r.prefix: np.zeros((self.num_envs, r.count), dtype=bool) for r in self.roles}
        self._add_dones(out, shape, shape, np.zeros(self.num_envs, dtype=bool))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = {
            r.prefix: tensordict.get((r.prefix, "action")).detach().cpu().numpy()
            for r in self.roles
        }
        batch = actions if len(self.roles) > 1 else actions[self.roles[0].prefix]
        obs, rewards, terminations, truncations, infos = self._env.step(batch)
        final = np.asarray(infos["_final"], dtype=bool)
        obs, last = self._by_role(obs), self._by_role(infos["final_obs"])
        next_obs = {p: np.where(final[:, None, None], last[p], obs[p]) for p in obs}
        self._obs = {p: np.array(o, dtype=np.float32) for p, o in obs.items()}
        self._pending = final.copy()
        out = self._groups(next_obs)
        for prefix, reward in self._by_role(rewards).items():
            out[prefix, "reward"] = self._tensor(reward[..., None], torch.float32)
        if self._with_state:
            state = infos["final_state"]
            if final.any():
                state = np.where(final[:, None], state, self._env.state())
            out["state"] = self._tensor(state, torch.float32)
        self._add_dones(out, self._by_role(terminations), self._by_role(truncations), final)
        return out

    def _add_dones(
        self,
        out: TensorDictBase,
        terminated: dict[str, NDArray[np.bool_]],
        truncated: dict[str, NDArray[np.bool_]],
        ended: NDArray[np.bool_],
    ) -> None:
        """Each group's flags, and the root's: a sub-env is done when its episode ended;
        terminated when it ended with no agent truncated."""
        any_truncated = np.zeros(self.num_envs, dtype=bool)
        for role in self.roles:
            term, trunc = terminated[role.prefix], truncated[role.prefix]
            flags = {"terminated": term, "truncated": trunc, "done": term | trunc}
            for key, value in flags.items():
                out[role.prefix, key] = self._tensor(value[..., None], torch.bool)
            any_truncated |= trunc.any(axis=1)
        root = {
            "done": ended,
            "truncated": ended & any_truncated,
            "terminated": ended & ~any_truncated,
        }
        for key, value in root.items():
            out[key] = self._tensor(value[:, None], torch.bool)

    def _set_seed(self, seed: int | None) -> None:
        obs, _ = self._env.reset(seed=seed)
        self._obs = {p: np.array(o, dtype=np.float32) for p, o in self._by_role(obs).items()}
        self._pending[:] = True
