"""Independent learners: one :class:`~policies.QLearner` per agent of a PettingZoo ParallelEnv.

Each herder learns on its own features with its own Q table and Generator; the wrapper only
routes the env's per-agent dicts, so M herders learn with the same classes as one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from policies.qlearner import QLearner
from policies.representation import StateRepresentation


class IndependentLearners:
    """A dict of learners keyed by agent name, taking and returning the env's dicts.

    Args:
        learners: ``{agent: QLearner}``; at least one.
    """

    def __init__(self, learners: Mapping[str, QLearner]) -> None:
        if not learners:
            raise ValueError(f"learners={learners!r} is not valid; expected at least one agent")
        for agent, learner in learners.items():
            if not isinstance(learner, QLearner):
                raise ValueError(
                    f"learners[{agent!r}]={learner!r} is not valid; expected a QLearner"
                )
        self.learners: dict[str, QLearner] = dict(learners)

    @classmethod
    def for_env(
        cls,
        env: Any,
        make_representation: Callable[[int], StateRepresentation],
        seed: int = 0,
        **learner_kwargs: Any,
    ) -> IndependentLearners:
        """One learner per ``env.possible_agents``, sized by each agent's Discrete action space.

        Args:
            env: a PettingZoo ParallelEnv with Discrete action spaces.
            make_representation: called with a per-agent seed, returns that agent's
                representation (e.g. ``lambda s: TreeRepresentation(seed=s)`` or
                ``lambda _: GridRepresentation()``).
            seed: root seed; each agent's learner and representation seeds are drawn from
                ``numpy.random.SeedSequence(seed)`` so agents explore independently.
            learner_kwargs: passed to every :class:`QLearner` (alpha, gamma, epsilon, ...).
        """
        agents = list(env.possible_agents)
        children = np.random.SeedSequence(seed).spawn(len(agents))
        learners = {}
        for agent, child in zip(agents, children, strict=True):
            space = env.action_space(agent)
            n = getattr(space, "n", None)
            if n is None:
                raise ValueError(
                    f"env.action_space({agent!r})={space!r} is not valid; expected a Discrete "
                    "space (use action_type='abstract' or 'concrete')"
                )
            learner_seed, rep_seed = (int(v) for v in child.generate_state(2))
            learners[agent] = QLearner(
                make_representation(rep_seed), int(n), seed=learner_seed, **learner_kwargs
            )
        return cls(learners)

    @property
    def agents(self) -> list[str]:
        """Agent names, in construction order."""
        return list(self.learners)

    def __getitem__(self, agent: str) -> QLearner:
        return self.learners[agent]

    def __iter__(self) -> Iterator[str]:
        return iter(self.learners)

    def __len__(self) -> int:
        return len(self.learners)

    def act(self, features: Mapping[str, Sequence[float]], greedy: bool = False) -> dict[str, int]:
        """``{agent: action}`` for every agent in ``features``."""
        learners = self.learners
        return {agent: learners[agent].act(f, greedy) for agent, f in features.items()}

    def update(
        self,
        features: Mapping[str, Sequence[float]],
        actions: Mapping[str, int],
        rewards: Mapping[str, float],
        next_features: Mapping[str, Sequence[float]],
        terminations: Mapping[str, bool],
    ) -> dict[str, float]:
        """Eq. 5 for every agent in ``actions``; returns ``{agent: TD error}``.

        The dicts are the env's: ``rewards`` and ``terminations`` as returned by
        ``env.step(actions)``; truncated agents bootstrap (pass ``terminations``, not
        truncations).
        """
        learners = self.learners
        return {
            agent: learners[agent].update(
                features[agent], a, rewards[agent], next_features[agent], terminations[agent]
            )
            for agent, a in actions.items()
        }

    def end_episode(self) -> None:
        """Advance every learner's episode-based schedules."""
        for learner in self.learners.values():
            learner.end_episode()

    def stats(self) -> dict[str, dict[str, Any]]:
        """``{agent: learner.stats()}``."""
        return {agent: learner.stats() for agent, learner in self.learners.items()}

    def __repr__(self) -> str:
        return f"IndependentLearners({self.learners!r})"
