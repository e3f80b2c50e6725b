"""The vector herding env as a TorchRL ``EnvBase``: batch size [B], one agent group "herder".

``herding_v0.torchrl_env(num_envs=B, ...)`` builds :class:`HerdingTorchRLEnv` on one
:class:`herd_marl.vector_env.HerdingVectorEnv`. Its tensordicts are laid out as TorchRL's
multi-agent wrappers lay theirs out (``PettingZooWrapper`` with
``group_map={"herder": [...]}``, ``VmasEnv``), so policies, losses and transforms written for
``PettingZooWrapper(herding_v0.parallel_env(...))`` work unchanged:

====================================================  =============================  ==========
key                                                   shape                          dtype
====================================================  =============================  ==========
``("herder", "observation")``                         [B, M, D]                      float32
``("herder", "action")``                              [B, M] (discrete: the index)   int64
                                                      or [B, M, 2] (continuous)      float32
``("herder", "reward")``                              [B, M, 1]                      float32
``("herder", "done" / "terminated" / "truncated")``   [B, M, 1]                      bool
``("herder", "info", k)``, k = d1, d2, theta,         [B, M]                         float32
success, escapes
``"done"`` / ``"terminated"`` / ``"truncated"``       [B, 1]                         bool
``"state"`` (only with ``state=True``)                [B, S]                         float32
====================================================  =============================  ==========

The team reward is the same for every herder, and all herders of a sub-env end together, so
the root done flags are those of any herder (``PettingZooWrapper``'s ``done_on_any`` for
parallel envs). ``group_map`` is ``{"herder": ["herder_0", ..., "herder_{M-1}"]}``. Infos are
float32, as ``PettingZooWrapper`` and ``VmasEnv`` store them; at a reset ``d1``, ``d2`` and
``theta`` are read from the observation (the columns of herding_v0's observation layout),
``success`` and ``escapes`` are 0.

``state=True`` adds the global state of every sub-env (laid out as
``herding_v0.parallel_env(...).state()``) at the root, as ``VmasEnv`` and ``PettingZooWrapper``
put theirs: the input of a centralised critic (MAPPO). Under ``"next"`` of a step that ends a
sub-env it is that sub-env's last state, not the state of the start that replaced it.

Partial resets: the vector env resets a sub-env in the step that ends it (Gymnasium's same-step
autoreset). The step returns its last observation under ``"next"``; TorchRL then calls
``reset`` with a ``"_reset"`` mask for the ended sub-envs, which hands out the first
observation the vector env already made for them, with no second reset. A ``"_reset"`` mask
that names a running sub-env (or a reset with no mask) resets it in the vector env
(``options={"mask": ...}``). Stepping a sub-env that ended without calling ``reset`` continues
its new episode from the start the vector env drew.

``set_seed(s)`` resets every sub-env with seed ``s`` (sub-env i of seed s starts as it would in
any batch size); the next ``reset`` returns those starts.

Needs the ``torchrl`` extra; ``herd_marl`` imports this module only when ``torchrl_env`` is
called, so the core install stays torch-free.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from herd_marl.tasks.herding import OBSERVATION

__all__ = ["GROUP", "INFO_KEYS", "HerdingTorchRLEnv", "VectorTorchRLEnv", "box_spec"]

GROUP = "herder"
"""The one agent group."""
INFO_KEYS = ("d1", "d2", "theta", "success", "escapes")
"""The entries of ``(GROUP, "info")``."""
_OBS_INFO_INDEX = {name: OBSERVATION.fixed_start(name) for name in ("d1", "d2", "theta")}
"""Where herding_v0's observation holds d1, d2 and theta (its module docstring's table)."""
_DONE_KEYS = ("done", "terminated", "truncated")


def box_spec(space: spaces.Box, shape: tuple[int, ...], device: torch.device) -> Bounded:
    """A Bounded spec of ``shape`` whose trailing dimensions are those of ``space``."""
    low = torch.as_tensor(space.low, dtype=torch.float32).expand(shape).clone()
    high = torch.as_tensor(space.high, dtype=torch.float32).expand(shape).clone()
    return Bounded(low=low, high=high, shape=shape, dtype=torch.float32, device=device)


class VectorTorchRLEnv(EnvBase):
    """What the TorchRL views of the vector envs share: batch size [B] over a vector env that
    is closed with them, ``state=True`` recording each step's last states, tensors on
    ``device``, and TorchRL's partial-reset keys (the root ``"_reset"`` or any group's).

    Args:
        vector_env: the vector env to wrap.
        device: where the tensordicts live; the simulation runs on the CPU either way.
        state: also give the global state under the root key ``"state"``.
        groups: the agent groups' names, whose ``(group, "_reset")`` keys ask for a reset.
    """

    def __init__(
        self,
        vector_env: Any,
        device: str | torch.device,
        state: bool,
        groups: list[str],
    ) -> None:
        batch = int(vector_env.num_envs)
        super().__init__(device=device, batch_size=torch.Size([batch]))
        self._env = vector_env
        self._with_state = bool(state)
        vector_env.record_final_state = self._with_state
        self.num_envs = batch
        self._groups_names = list(groups)
        self._pending = np.zeros(batch, dtype=bool)
        """Sub-envs the vector env already reset (autoreset, or set_seed) whose first
        observation the next ``reset`` hands out."""
        self.is_closed = False

    @property
    def vector_env(self) -> Any:
        """The wrapped vector env."""
        return self._env

    def _tensor(self, array: NDArray[Any], dtype: torch.dtype) -> torch.Tensor:
        return torch.tensor(np.ascontiguousarray(array), dtype=dtype, device=self.device)

    def _reset_mask(self, tensordict: TensorDictBase | None) -> NDArray[np.bool_]:
        """Sub-envs to reset: the root ``"_reset"`` or any group's (all when none is given)."""
        if tensordict is None:
            return np.ones(self.num_envs, dtype=bool)
        keys = ["_reset", *((g, "_reset") for g in self._groups_names)]
        found = [f for f in (tensordict.get(k, None) for k in keys) if f is not None]
        if not found:
            return np.ones(self.num_envs, dtype=bool)
        mask = np.zeros(self.num_envs, dtype=bool)
        for flags in found:
            mask |= flags.reshape(self.num_envs, -1).any(-1).cpu().numpy()
        return mask

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Close the vector env."""
        if not self.is_closed:
            self._env.close()
        self.is_closed = True


class HerdingTorchRLEnv(VectorTorchRLEnv):
    """A :class:`herd_marl.vector_env.HerdingVectorEnv` as a TorchRL env (see module docstring).

    Args:
        vector_env: the vector env to wrap (it is closed with this env).
        device: where the tensordicts live; the simulation runs on the CPU either way.
        state: also give the global state under the root key ``"state"``.
    """

    def __init__(
        self, vector_env: Any, device: str | torch.device = "cpu", state: bool = False
    ) -> None:
        super().__init__(vector_env, device, state, [GROUP])
        self.num_herders = int(vector_env.num_herders)
        self.group_map: dict[str, list[str]] = {
            GROUP: [f"herder_{j}" for j in range(self.num_herders)]
        }
        self._make_specs()
        self._obs = np.zeros(
            (self.num_envs, self.num_herders, int(vector_env.obs_size)), dtype=np.float32
        )

    def _make_specs(self) -> None:
        m = self.num_herders
        device = self.device
        obs_space = self._env.single_observation_space
        act_space = self._env.single_action_space
        d = int(obs_space.shape[0])
        info = Composite(
            {k: Unbounded(shape=(m,), dtype=torch.float32, device=device) for k in INFO_KEYS},
            shape=(m,),
        )
        group_obs = Composite(
            {"observation": box_spec(obs_space, (m, d), device), "info": info}, shape=(m,)
        )
        observations: dict[str, Any] = {GROUP: group_obs}
        if self._with_state:
            space = self._env.task.state_space()
            observations["state"] = box_spec(space, space.shape, device)
        self.full_observation_spec_unbatched = Composite(observations)
        if isinstance(act_space, spaces.Discrete):
            action = Categorical(int(act_space.n), shape=(m,), dtype=torch.int64, device=device)
        elif isinstance(act_space, spaces.Box):
            action = box_spec(act_space, (m, *act_space.shape), device)
        else:
            raise TypeError(f"unsupported action space {act_space}")
        self.full_action_spec_unbatched = Composite(
            {GROUP: Composite({"action": action}, shape=(m,))}
        )
        self.full_reward_spec_unbatched = Composite(
            {
                GROUP: Composite(
                    {"reward": Unbounded(shape=(m, 1), dtype=torch.float32, device=device)},
                    shape=(m,),
                )
            }
        )
        flags = {
            k: Categorical(2, shape=(m, 1), dtype=torch.bool, device=device) for k in _DONE_KEYS
        }
        root = {k: Categorical(2, shape=(1,), dtype=torch.bool, device=device) for k in _DONE_KEYS}
        self.full_done_spec_unbatched = Composite({**root, GROUP: Composite(flags, shape=(m,))})

    # ------------------------------------------------------------------------ conversions
    def _per_herder(self, array: NDArray[Any]) -> NDArray[Any]:
        """A per-env (B,) array repeated for each herder, (B, M); (B, M) as it is."""
        values = np.asarray(array)
        if values.ndim == 1:
            return np.repeat(values[:, None], self.num_herders, axis=1)
        return values

    def _group(self, obs: NDArray[np.float32], info: dict[str, NDArray[Any]]) -> TensorDict:
        m = self.num_herders
        return TensorDict(
            {
                "observation": self._tensor(obs, torch.float32),
                "info": TensorDict(
                    {k: self._tensor(self._per_herder(info[k]), torch.float32) for k in INFO_KEYS},
                    batch_size=(self.num_envs, m),
                ),
            },
            batch_size=(self.num_envs, m),
        )

    # ------------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        fresh = mask & ~self._pending
        if fresh.any():
            options = None if fresh.all() else {"mask": fresh}
            obs, _ = self._env.reset(options=options)
            self._obs[fresh] = obs[fresh]
        self._pending &= ~mask
        info = {k: self._obs[..., i] for k, i in _OBS_INFO_INDEX.items()}
        info["success"] = np.zeros(self.num_envs, dtype=np.float32)
        info["escapes"] = np.zeros(self.num_envs, dtype=np.float32)
        out = TensorDict(
            {GROUP: self._group(self._obs, info)}, batch_size=self.batch_size, device=self.device
        )
        if self._with_state:
            out["state"] = self._tensor(self._env.state(), torch.float32)
        self._add_dones(out, np.zeros((self.num_envs, self.num_herders), dtype=bool), None)
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        obs, rewards, terminations, truncations, infos = self._env.step(action)
        final = np.asarray(infos["_final"], dtype=bool)
        next_obs = np.where(final[:, None, None], infos["final_obs"], obs)
        self._obs = np.array(obs, dtype=np.float32)
        self._pending = final.copy()
        group = self._group(next_obs, infos)
        group["reward"] = self._tensor(np.asarray(rewards)[..., None], torch.float32)
        out = TensorDict({GROUP: group}, batch_size=self.batch_size, device=self.device)
        if self._with_state:
            state = infos["final_state"]  # the state now, where no sub-env was reset
            if final.any():
                state = np.where(final[:, None], state, self._env.state())
            out["state"] = self._tensor(state, torch.float32)
        self._add_dones(out, np.asarray(terminations, bool), np.asarray(truncations, bool))
        return out

    def _add_dones(
        self,
        out: TensorDictBase,
        terminated: NDArray[np.bool_],
        truncated: NDArray[np.bool_] | None,
    ) -> None:
        truncated = np.zeros_like(terminated) if truncated is None else truncated
        flags = {"terminated": terminated, "truncated": truncated, "done": terminated | truncated}
        for key, value in flags.items():
            out[GROUP, key] = self._tensor(value[..., None], torch.bool)
            out[key] = self._tensor(value.any(axis=1, keepdims=True), torch.bool)

    def _set_seed(self, seed: int | None) -> None:
        obs, _ = self._env.reset(seed=seed)
        self._obs = np.array(obs, dtype=np.float32)
        self._pending[:] = True
