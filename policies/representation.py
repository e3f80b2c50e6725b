"""The protocol a state representation follows, and the growable Q table it indexes.

A *state representation* turns a feature point (for herding: ``[d1, d2, theta]`` in metres,
metres, radians) into an integer state id. The Q-learning agent (:class:`policies.QLearner`) only
ever sees these ids, so the fixed grid (CA, AA) and the growing decision tree (AA+DTB) are
interchangeable under the same agent, in the spirit of MushroomRL's table / policy / algorithm
split.

State ids are ``0 .. size - 1``. The grid allocates all of them up front. The tree allocates one
id per node it ever creates (the root is id 0) and uses only the leaves; when a leaf splits, the
tree appends one Q row per child to the table, copied from the parent (Table I: children inherit
the parent's values). The learner tells the representation about every update through
:meth:`StateRepresentation.observe`, which is how the tree gets its delta-Q records; the grid uses
it only to count distinct states visited.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np


class QTable:
    """Action values ``Q(s, a)`` as a list of Python lists, one row per state id.

    Python lists rather than a numpy array because the learner reads and writes single entries
    every step, and a scalar numpy access costs about ten times a list access. The table grows
    when the decision tree splits (:meth:`append_copy`).

    Args:
        n_states: number of rows to start with (>= 1).
        n_actions: number of actions, the row length (>= 1).
        initial: initial value of every entry (default 0: docs/design.md, "Decided defaults").
    """

    __slots__ = ("n_actions", "rows")

    def __init__(self, n_states: int, n_actions: int, initial: float = 0.0) -> None:
        if isinstance(n_states, bool) or not isinstance(n_states, int) or n_states < 1:
            raise ValueError(f"n_states={n_states!r} is not valid; expected an integer >= 1")
        if isinstance(n_actions, bool) or not isinstance(n_actions, int) or n_actions < 1:
            raise ValueError(f"n_actions={n_actions!r} is not valid; expected an integer >= 1")
        self.n_actions = n_actions
        self.rows: list[list[float]] = [[float(initial)] * n_actions for _ in range(n_states)]

    def __len__(self) -> int:
        return len(self.rows)

    def append_copy(self, state: int) -> int:
        """Append a copy of row ``state`` and return the new row's id."""
        self.rows.append(list(self.rows[state]))
        return len(self.rows) - 1

    def set_row(self, state: int, values: Sequence[float]) -> None:
        """Overwrite row ``state`` with ``values`` (length ``n_actions``)."""
        if len(values) != self.n_actions:
            raise ValueError(
                f"values has length {len(values)}; expected n_actions={self.n_actions}"
            )
        self.rows[state] = [float(v) for v in values]

    def to_array(self) -> np.ndarray:
        """The table as a float64 array of shape ``(len(self), n_actions)``."""
        return np.array(self.rows, dtype=np.float64).reshape(len(self.rows), self.n_actions)

    @classmethod
    def from_array(cls, values: np.ndarray) -> QTable:
        """A table holding exactly the float64 values of a 2-D array."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[0] < 1 or values.shape[1] < 1:
            raise ValueError(f"values has shape {values.shape}; expected (n_states, n_actions)")
        table = cls(1, int(values.shape[1]))
        table.rows = values.tolist()
        return table


@runtime_checkable
class StateRepresentation(Protocol):
    """What :class:`policies.QLearner` needs from a state representation.

    Attributes:
        size: number of state ids allocated (rows the Q table must have).
        n_states: number of states in use now (grid: all cells; tree: leaves).
        visited: number of distinct states updated at least once so far (the paper's "distinct
            states visited"; for the tree this includes leaves that have since split).
        n_features: length of a feature point.
    """

    @property
    def size(self) -> int: ...

    @property
    def n_states(self) -> int: ...

    @property
    def visited(self) -> int: ...

    @property
    def n_features(self) -> int: ...

    def index(self, features: Sequence[float]) -> int:
        """The state in use for the feature point ``features``."""
        ...

    def observe(
        self,
        state: int,
        features: Sequence[float],
        action: int,
        delta_q: float,
        target: float,
        table: QTable,
    ) -> None:
        """Hook called after every Q update of ``(state, action)`` at ``features``.

        ``delta_q`` is the change the update made (alpha times the TD error) and ``target`` the
        TD target ``r + gamma * max_a' Q(s', a')`` (``r`` on a terminal step). A representation
        that changes its states (the tree) edits ``table`` here.
        """
        ...

    def stats(self) -> dict[str, int]:
        """Counters for logging (states in use, visited, and representation-specific ones)."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-able) describing the representation."""
        ...


def as_feature_tuple(features: Any, n_features: int, name: str = "features") -> tuple[float, ...]:
    """``features`` as a tuple of Python floats, checking its length.

    Used off the hot path (tests, ``q_values``); the hot path accepts tuples, lists and numpy
    arrays directly.
    """
    if isinstance(features, np.ndarray):
        values = tuple(features.reshape(-1).tolist())
    else:
        values = tuple(float(v) for v in features)
    if len(values) != n_features:
        raise ValueError(f"{name} has length {len(values)}; expected {n_features}")
    return values
