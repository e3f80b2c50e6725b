"""The one-agent envs as Gymnasium ``VectorEnv`` s on the batched backend.

``gymnasium.make_vec("herd_marl/SingleHerding-v0", num_envs=B,
vectorization_mode="vector_entry_point")`` builds :class:`SingleHerdingVectorEnv`: one
:class:`herd_marl.vector_env.HerdingVectorEnv` with one herder and ``B`` sub-envs, stepped by
one compiled call (``backend="numba"`` unless a ``backend`` keyword says otherwise), instead of
``B`` copies of :class:`herd_marl.wrappers.SingleHerdingEnv` stepped in a Python loop by
Gymnasium's ``SyncVectorEnv``. ``"herd_marl/SingleTracking-v0"`` and
``"herd_marl/SingleHunting-v0"`` do the same over ``tracking_v0.vector_env`` (one tracker) and
``hunting_v0.vector_env`` (one hunter, scripted prey) (:class:`SingleTrackingVectorEnv`,
:class:`SingleHuntingVectorEnv`; their vector envs report no per-step infos besides the
autoreset's).

It keeps the single-env registration's conventions so that code written for
``make_vec(..., vectorization_mode="sync")`` runs unchanged:

- the spaces are ``SingleHerdingEnv``'s, batched with ``gymnasium.vector.utils.batch_space``;
- rewards are float64 (``SyncVectorEnv``'s dtype), terminations and truncations bool;
- sub-envs that end are reset in the same step (``metadata["autoreset_mode"]`` is
  ``AutoresetMode.SAME_STEP`` on Gymnasium >= 1.1, which has the enum): the returned observation
  is the new episode's first one, the last one is in ``infos["final_obs"]`` and the ended envs
  are marked in ``infos["_final_obs"]`` (also ``infos["_final"]``); ``infos["final_info"]``
  holds the ended step's ``d1``, ``d2``, ``theta``, ``success`` and ``escapes``;
- the episode limit is the registration's ``max_episode_steps`` (400), or the smaller of
  ``max_episode_steps`` and ``max_cycles`` when given, as ``gymnasium.make`` with both would do.

Unlike ``SyncVectorEnv``, ``infos["final_obs"]`` is one float32 array of shape (B, D), not an
object array: rows of envs that did not end hold their current observation, so
``np.where(infos["_final_obs"][:, None], infos["final_obs"], obs)`` is the batch of next
observations for bootstrapping. Every other info key (``d1``, ``d2``, ``theta``, ``success``,
``escapes``) describes the step just taken (before any reset), with the ``_key`` mask
Gymnasium's vector infos carry (all True: every sub-env reports them).
"""

from __future__ import annotations

import numbers
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from herd_marl.registry import find

__all__ = [
    "AUTORESET_MODE",
    "SingleAgentVectorEnv",
    "SingleHerdingVectorEnv",
    "SingleHuntingVectorEnv",
    "SingleTrackingVectorEnv",
]

_AUTORESET = getattr(gymnasium.vector, "AutoresetMode", None)
AUTORESET_MODE: Any = _AUTORESET.SAME_STEP if _AUTORESET is not None else None
"""``gymnasium.vector.AutoresetMode.SAME_STEP`` where Gymnasium has it (>= 1.1), else None."""

_STEP_INFO_KEYS = ("d1", "d2", "theta", "success", "escapes")
"""Keys of the vector env's step infos that describe the step (the final_info of ended envs)."""


def _limit(max_episode_steps: int | None, max_cycles: int | None) -> int | None:
    """The episode limit when both the registration's and the env's limit may be given."""
    limits = [v for v in (max_episode_steps, max_cycles) if v is not None]
    return min(limits) if limits else None


class SingleAgentVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` one-agent envs of a module batched on its ``vector_env`` (what every
    registered id's ``make_vec`` builds).

    Args:
        num_envs: B, the number of sub-envs.
        max_episode_steps: the time limit (``make_vec`` passes the registration's 400).
        render_mode: must be None: the batched backend does not render; render one env with
            ``gymnasium.make(<the single env's id>, render_mode=...)``.
        env_module: the env module, e.g. ``"tracking_v0"`` (the registration sets it).
        **kwargs: passed to the module's ``vector_env`` (``action_type``, ``backend``,
            ``seed``, ``max_cycles``, any parameter override); the team size is fixed to 1,
            and the env must then have one learnable agent.

    Attributes:
        vector: the underlying vector env (its ``state()``; herding's also has
            ``sheep_positions`` and ``herder_positions``).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []} | (
        {"autoreset_mode": AUTORESET_MODE} if AUTORESET_MODE is not None else {}
    )
    default_module: ClassVar[str] = "herding_v0"

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        env_module: str | None = None,
        **kwargs: Any,
    ) -> None:
        registered = find(env_module or self.default_module)
        self.team = registered.entry.team_argument
        if self.team in kwargs:
            raise TypeError(f"{type(self).__name__} has exactly one agent; do not pass {self.team}")
        if render_mode is not None:
            raise ValueError(
                f"render_mode={render_mode!r}: the batched backend does not render; use "
                f"gymnasium.make({registered.gymnasium_id!r}, render_mode=...) for one env"
            )
        kwargs.setdefault("backend", "numba")
        kwargs["max_cycles"] = _limit(max_episode_steps, kwargs.get("max_cycles"))
        self.vector = registered.module.vector_env(num_envs, **{self.team: 1}, **kwargs)
        agents = [agent for role in self.vector.roles for agent in role.agents]
        if len(agents) != 1:
            raise TypeError(
                f"{registered.name} with {self.team}=1 and {kwargs} has the learnable agents "
                f"{agents}: a one-agent Gymnasium env needs exactly one"
            )
        self.num_envs = int(self.vector.num_envs)
        self.render_mode = None
        self.single_observation_space = self.vector.single_observation_space
        self.single_action_space = self.vector.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._continuous = isinstance(self.single_action_space, gymnasium.spaces.Box)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env (or those of ``options["mask"]``); see the module's
        ``vector_env``.

        ``seed`` is one integer: sub-env i of seed s starts as it would in any batch size.
        ``options`` are the vector env's (``mask`` (B,), ``seeds`` (B,), the placement keys
        with one row per sub-env, e.g. ``herder_positions`` (B, 1, 2)).
        """
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)):
            raise ValueError(
                f"seed={seed!r}: {type(self).__name__} takes one integer seed for the batch "
                "(sub-env i of seed s is reproducible on its own), not one seed per sub-env"
            )
        super().reset(seed=seed)
        obs, infos = self.vector.reset(seed=seed, options=options)
        mask = None if options is None else options.get("mask")
        reported = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, bool)
        return obs[:, 0].copy(), self._with_masks(self._squeeze(infos), reported)

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Step every sub-env: ``actions`` (B,) integers, or (B, 2) floats if continuous."""
        batch = np.asarray(actions)
        expected = (self.num_envs, 2) if self._continuous else (self.num_envs,)
        kinds = "fiu" if self._continuous else "iu"
        if batch.shape != expected or batch.dtype.kind not in kinds:
            # checked here, so the message quotes the array the caller passed, not the (B, 1)
            # batch the vector env is handed
            raise ValueError(
                f"actions of shape {batch.shape} and dtype {batch.dtype} given; expected "
                f"{'real numbers' if self._continuous else 'integers'} of shape {expected} "
                f"(one action per sub-env of {self.single_action_space})"
            )
        obs, rewards, terminations, truncations, infos = self.vector.step(batch[:, None])
        observations = obs[:, 0].copy()
        final = np.asarray(infos["_final"], dtype=bool).copy()
        out = self._with_masks(
            self._squeeze({k: v for k, v in infos.items() if k not in ("final_obs", "_final")}),
            np.ones(self.num_envs, dtype=bool),
        )
        out["final_obs"] = np.where(final[:, None], infos["final_obs"][:, 0], observations)
        out["_final_obs"] = final
        out["_final"] = final.copy()
        out["final_info"] = {k: out[k].copy() for k in _STEP_INFO_KEYS if k in out}
        out["_final_info"] = final.copy()
        return (
            observations,
            rewards[:, 0].astype(np.float64),
            terminations[:, 0].copy(),
            truncations[:, 0].copy(),
            out,
        )

    @staticmethod
    def _squeeze(infos: dict[str, Any]) -> dict[str, Any]:
        """Per-herder (B, 1) info arrays as (B,); per-env ones as they are."""
        return {
            k: v[:, 0].copy()
            if isinstance(v, np.ndarray) and v.ndim == 2 and v.shape[1] == 1
            else v
            for k, v in infos.items()
        }

    @staticmethod
    def _with_masks(infos: dict[str, Any], reported: NDArray[np.bool_]) -> dict[str, Any]:
        """Gymnasium's vector-info layout: each key ``k`` beside a bool mask ``_k``."""
        out = dict(infos)
        for key in infos:
            if not key.startswith("_"):
                out[f"_{key}"] = reported.copy()
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """Close the underlying vector env (none if the constructor refused its arguments:
        Gymnasium's ``__del__`` still calls this)."""
        vector = getattr(self, "vector", None)
        if vector is not None:
            vector.close()


class SingleHerdingVectorEnv(SingleAgentVectorEnv):
    """``num_envs`` one-herder herding_v0 envs batched on
    :class:`herd_marl.vector_env.HerdingVectorEnv` (``make_vec("herd_marl/SingleHerding-v0")``);
    keyword arguments go to ``herding_v0.vector_env`` (``num_sheep``, ``start``, ...)."""


class SingleTrackingVectorEnv(SingleAgentVectorEnv):
    """``num_envs`` one-tracker tracking_v0 envs batched on ``tracking_v0.vector_env``
    (``make_vec("herd_marl/SingleTracking-v0")``)."""

    default_module = "tracking_v0"


class SingleHuntingVectorEnv(SingleAgentVectorEnv):
    """``num_envs`` one-hunter hunting_v0 envs (scripted prey) batched on
    ``hunting_v0.vector_env`` (``make_vec("herd_marl/SingleHunting-v0")``)."""

    default_module = "hunting_v0"
