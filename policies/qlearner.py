"""Epsilon-greedy tabular Q-learning (paper eq. 5) over any state representation.

The agent combines three small pieces, as MushroomRL does: a state representation (grid or
decision tree, :mod:`policies.representation`), a growable Q table, and two schedules (learning
rate alpha and exploration rate epsilon, :mod:`policies.schedules`).

All randomness (exploration and tie breaking) comes from one ``numpy.random.Generator`` seeded by
the constructor. Drawing one uniform number from a Generator costs about a microsecond, so the
learner draws them in blocks of :data:`UNIFORM_BLOCK` and consumes a Python list; the sequence
is still a pure function of the seed, and the unconsumed part of the block is saved with the
learner so that a reloaded learner continues the same sequence.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from policies.representation import QTable, StateRepresentation, as_feature_tuple
from policies.schedules import Schedule, as_schedule

TRACE_CUTOFF = 1e-3
"""Eligibility traces below this are dropped (``trace_decay > 0``)."""
UNIFORM_BLOCK = 4096
"""Number of uniform variates drawn from the Generator at a time."""


class QLearner:
    """One Q-learning agent: epsilon-greedy action choice and the eq. 5 update.

    Eq. 5 of the paper, written as an increment::

        delta_q = alpha_t * (r + gamma * max_a' Q(s', a') - Q(s, a))
        Q(s, a) <- Q(s, a) + delta_q

    with no bootstrap from a terminal state (target ``r``) and a normal bootstrap on truncation
    (the time limit is not part of the state, so the next state still has a value).

    Args:
        representation: maps feature points to state ids (:class:`policies.GridRepresentation`,
            :class:`policies.TreeRepresentation`, or anything following
            :class:`policies.representation.StateRepresentation`).
        n_actions: size of the discrete action set (6 abstract, 33 concrete).
        alpha: learning rate, a number in (0, 1] or a :class:`~policies.schedules.Schedule`
            (default 0.1: docs/design.md, "Decided defaults").
        gamma: discount factor in [0, 1] (default 0.99).
        epsilon: exploration probability, a number in [0, 1] or a schedule (default 0.1).
        seed: seed of the learner's Generator; ``None`` draws fresh OS entropy (not
            reproducible).
        trace_decay: lambda of Q(lambda) eligibility traces (default 0: plain one-step
            Q-learning, eq. 5); see :meth:`_trace_update`.
        initial_q: initial value of every Q entry (default 0: docs/design.md, "Decided
            defaults"; ties are broken at random).

    Attributes:
        table: the :class:`~policies.representation.QTable`.
        updates: number of Q updates made.
        episodes: number of :meth:`end_episode` calls.
        alpha: the current value of the learning-rate schedule.
        epsilon: the current value of the exploration schedule.
        last_td_error: the TD error of the most recent update (0 before any).
        last_delta_q: the Q change of the most recent update (0 before any).
    """

    def __init__(
        self,
        representation: StateRepresentation,
        n_actions: int,
        alpha: float | Schedule = 0.1,
        gamma: float = 0.99,
        epsilon: float | Schedule = 0.1,
        seed: int | None = None,
        initial_q: float = 0.0,
        trace_decay: float = 0.0,
    ) -> None:
        if not isinstance(representation, StateRepresentation):
            raise ValueError(
                f"representation={representation!r} is not valid; expected an object with "
                "index(), observe(), size, n_states and visited (see StateRepresentation)"
            )
        if isinstance(n_actions, bool) or not isinstance(n_actions, (int, np.integer)):
            raise ValueError(f"n_actions={n_actions!r} is not valid; expected an integer >= 1")
        if n_actions < 1:
            raise ValueError(f"n_actions={n_actions!r} is not valid; expected an integer >= 1")
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0 <= gamma <= 1:
            raise ValueError(f"gamma={gamma!r} is not valid; expected a number in [0, 1]")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise ValueError(f"seed={seed!r} is not valid; expected an integer or None")
        if seed is not None and seed < 0:
            raise ValueError(f"seed={seed!r} is not valid; expected a non-negative integer")
        self.representation = representation
        self.n_actions = int(n_actions)
        self.gamma = float(gamma)
        self.seed = None if seed is None else int(seed)
        self.initial_q = float(initial_q)
        if (
            isinstance(trace_decay, bool)
            or not isinstance(trace_decay, (int, float))
            or not 0 <= trace_decay < 1
        ):
            raise ValueError(
                f"trace_decay={trace_decay!r} is not valid; expected a number in [0, 1)"
            )
        self.trace_decay = float(trace_decay)
        # eligibility traces {(state, action): e} of the current episode (trace_decay > 0)
        self.traces: dict[tuple[int, int], float] = {}
        self.alpha_schedule = as_schedule(alpha, "alpha")
        self.epsilon_schedule = as_schedule(epsilon, "epsilon")
        self.updates = 0
        self.episodes = 0
        self.alpha = self._checked_alpha(self.alpha_schedule(0))
        if self.alpha == 0.0:
            raise ValueError(f"alpha={alpha!r} is not valid; expected a learning rate in (0, 1]")
        self.epsilon = self._checked_epsilon(self.epsilon_schedule(0))
        self._alpha_per_update = (
            not self.alpha_schedule.constant and self.alpha_schedule.unit == "update"
        )
        self._epsilon_per_update = (
            not self.epsilon_schedule.constant and self.epsilon_schedule.unit == "update"
        )
        self.table = QTable(representation.size, self.n_actions, self.initial_q)
        # optional hooks of a representation (the tree's Monte Carlo returns, episode numbers)
        self._wants_transitions = bool(getattr(representation, "wants_transitions", False))
        self._end_episode_hook = getattr(representation, "end_episode", None)
        self._rng = np.random.default_rng(seed)
        self._uniforms: list[float] = []
        self.last_td_error = 0.0
        self.last_delta_q = 0.0

    # -- schedules ------------------------------------------------------------------------------

    @staticmethod
    def _checked_alpha(value: float) -> float:
        # eq. 5 asks for alpha in (0, 1]; a decaying schedule may reach 0 (learning stops).
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"alpha={value!r} is not valid; expected a learning rate in (0, 1]")
        return value

    @staticmethod
    def _checked_epsilon(value: float) -> float:
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"epsilon={value!r} is not valid; expected a probability in [0, 1]")
        return value

    def _trace_update(self, s: int, action: int, td: float, terminated: bool) -> None:
        """Q(lambda) without cutting traces at exploratory actions ("naive" Q(lambda), with
        replacing traces): every pair visited this episode moves by ``alpha * td * e`` and its
        trace decays by ``gamma * trace_decay``. In a coarse, aliased state set this credits
        the actions that led here, as Monte Carlo returns would (Loch & Singh, 1998)."""
        traces = self.traces
        for a in range(self.n_actions):
            traces.pop((s, a), None)
        traces[(s, action)] = 1.0
        step = self.alpha * td
        decay = self.gamma * self.trace_decay
        rows = self.table.rows
        for (state, a), e in list(traces.items()):
            rows[state][a] += step * e
            e *= decay
            if e < TRACE_CUTOFF:
                del traces[(state, a)]
            else:
                traces[(state, a)] = e
        if terminated:
            traces.clear()

    def end_episode(self) -> None:
        """Mark the end of an episode: advances episode-based schedules and tells the
        representation (a tree numbers its records by episode and joins Monte Carlo returns)."""
        self.episodes += 1
        self.traces.clear()
        if self._end_episode_hook is not None:
            self._end_episode_hook()
        if self.alpha_schedule.unit == "episode" and not self.alpha_schedule.constant:
            self.alpha = self._checked_alpha(self.alpha_schedule(self.episodes))
        if self.epsilon_schedule.unit == "episode" and not self.epsilon_schedule.constant:
            self.epsilon = self._checked_epsilon(self.epsilon_schedule(self.episodes))

    # -- acting ---------------------------------------------------------------------------------

    def _refill(self) -> None:
        # Reversed so that list.pop() (O(1) from the end) yields the block in draw order.
        self._uniforms.extend(self._rng.random(UNIFORM_BLOCK)[::-1].tolist())

    def act(self, features: Sequence[float], greedy: bool = False) -> int:
        """An action for the feature point ``features``.

        With probability ``epsilon`` (unless ``greedy``) a uniformly random action; otherwise an
        action of highest Q value in the point's state, ties broken uniformly at random.
        """
        s = self.representation.index(features)
        buf = self._uniforms
        if not greedy:
            if not buf:
                self._refill()
            if buf.pop() < self.epsilon:
                if not buf:
                    self._refill()
                return int(buf.pop() * self.n_actions)
        row = self.table.rows[s]
        best = max(row)
        ties = row.count(best)
        if ties == 1:
            return row.index(best)
        if not buf:
            self._refill()
        k = int(buf.pop() * ties)
        for a, v in enumerate(row):
            if v == best:
                if k == 0:
                    return a
                k -= 1
        return row.index(best)  # unreachable: k < ties

    def greedy_action(self, features: Sequence[float]) -> int:
        """``act(features, greedy=True)``: the paper's pi* (eq. 6) with random tie breaking."""
        return self.act(features, greedy=True)

    def q_values(self, features: Sequence[float]) -> np.ndarray:
        """The action values of the state of ``features`` (a copy, float64, length n_actions)."""
        point = as_feature_tuple(features, self.representation.n_features)
        return np.array(self.table.rows[self.representation.index(point)], dtype=np.float64)

    # -- learning -------------------------------------------------------------------------------

    def update(
        self,
        features: Sequence[float],
        action: int,
        reward: float,
        next_features: Sequence[float],
        terminated: bool,
    ) -> float:
        """Apply eq. 5 to ``(state(features), action)`` and return the TD error.

        Args:
            features: the point where ``action`` was taken.
            action: the action taken, ``0 <= action < n_actions``.
            reward: the reward received for it.
            next_features: the point reached (ignored when ``terminated``).
            terminated: True when the step ended the episode in a terminal state (success);
                False on an ordinary step and on truncation (then it bootstraps from
                ``next_features``).

        Returns:
            The TD error ``target - Q(s, a)`` before the update (``last_delta_q`` holds
            ``alpha`` times it, the change made).
        """
        if not 0 <= action < self.n_actions:
            raise ValueError(
                f"action={action!r} is not valid; expected an integer in [0, {self.n_actions})"
            )
        rep = self.representation
        rows = self.table.rows
        s = rep.index(features)
        reward = float(reward)
        if terminated:
            target = reward
        else:
            target = reward + self.gamma * max(rows[rep.index(next_features)])
        row = rows[s]
        td = target - row[action]
        dq = self.alpha * td
        if self.trace_decay:
            self._trace_update(s, action, td, terminated)
        else:
            row[action] += dq
        self.last_td_error = td
        self.last_delta_q = dq
        self.updates += 1
        if self._alpha_per_update:
            self.alpha = self._checked_alpha(self.alpha_schedule(self.updates))
        if self._epsilon_per_update:
            self.epsilon = self._checked_epsilon(self.epsilon_schedule(self.updates))
        rep.observe(s, features, action, dq, target, self.table)
        if self._wants_transitions:
            rep.observe_transition(  # type: ignore[attr-defined]
                reward, next_features, self.gamma, terminated
            )
        return td

    # -- random state ---------------------------------------------------------------------------

    def random_state(self) -> tuple[dict[str, Any], list[float]]:
        """The Generator's state and the unconsumed uniforms (for exact save/load)."""
        return self._rng.bit_generator.state, list(self._uniforms)

    def set_random_state(self, state: dict[str, Any], uniforms: Sequence[float]) -> None:
        """Restore what :meth:`random_state` returned; the learner continues that sequence."""
        self._rng.bit_generator.state = state
        self._uniforms = [float(u) for u in uniforms]

    # -- reporting ------------------------------------------------------------------------------

    @property
    def visited(self) -> int:
        """Distinct states updated at least once (the paper's "distinct states visited")."""
        return self.representation.visited

    @property
    def n_states(self) -> int:
        """States in use now (grid: all cells; tree: leaves)."""
        return self.representation.n_states

    def stats(self) -> dict[str, Any]:
        """Representation counters plus the learner's (updates, episodes, alpha, epsilon, ...)."""
        return {
            **self.representation.stats(),
            "updates": self.updates,
            "episodes": self.episodes,
            "alpha": self.alpha,
            "epsilon": self.epsilon,
            "last_td_error": self.last_td_error,
            "last_delta_q": self.last_delta_q,
        }

    def params(self) -> dict[str, Any]:
        """The constructor arguments as plain data (schedules as dicts)."""
        return {
            "n_actions": self.n_actions,
            "alpha": self.alpha_schedule.to_dict(),
            "gamma": self.gamma,
            "epsilon": self.epsilon_schedule.to_dict(),
            "seed": self.seed,
            "initial_q": self.initial_q,
            "trace_decay": self.trace_decay,
        }

    def __repr__(self) -> str:
        return (
            f"QLearner({self.representation!r}, n_actions={self.n_actions}, "
            f"alpha={self.alpha_schedule!r}, gamma={self.gamma}, "
            f"epsilon={self.epsilon_schedule!r}, seed={self.seed})"
        )
