"""Herder policies: the paper's tabular Q-learners as small, swappable pieces.

CA, AA and AA+DTB (Mao & Ray) are one :class:`QLearner` with a different state representation
and action count:

- CA: ``QLearner(GridRepresentation(), 33)`` on ``action_type="concrete"``;
- AA: ``QLearner(GridRepresentation(), 6)`` on ``action_type="abstract"``;
- AA+DTB: ``QLearner(TreeRepresentation(seed=...), 6)``.

Features are the point ``(d1, d2, theta)`` (metres, metres, radians in [-pi, pi)), read from the
herding env by :func:`info_features`. :class:`IndependentLearners` holds one learner per herder;
:func:`save` / :func:`load` write and read them exactly. Scripted baselines live in
``policies.heuristic`` (not imported here).
"""

from policies.adapters import (
    FEATURE_NAMES,
    OBSERVATION_FEATURE_INDICES,
    EpisodeResult,
    features_by_agent,
    info_features,
    observation_features,
    run_episode,
)
from policies.dtb import MergeEvent, SplitEvent, TreeRepresentation
from policies.independent import IndependentLearners
from policies.io import FORMAT_VERSION, PolicyFileError, PolicyVersionError, load, save
from policies.qlearner import QLearner
from policies.representation import QTable, StateRepresentation
from policies.schedules import (
    ConstantSchedule,
    ExponentialDecay,
    InverseTimeDecay,
    LinearDecay,
    Schedule,
)
from policies.similarity import histogram_intersection
from policies.tabular import GridRepresentation

__all__ = [
    "FEATURE_NAMES",
    "FORMAT_VERSION",
    "OBSERVATION_FEATURE_INDICES",
    "ConstantSchedule",
    "EpisodeResult",
    "ExponentialDecay",
    "GridRepresentation",
    "IndependentLearners",
    "InverseTimeDecay",
    "LinearDecay",
    "MergeEvent",
    "PolicyFileError",
    "PolicyVersionError",
    "QLearner",
    "QTable",
    "Schedule",
    "SplitEvent",
    "StateRepresentation",
    "TreeRepresentation",
    "features_by_agent",
    "histogram_intersection",
    "info_features",
    "load",
    "observation_features",
    "run_episode",
    "save",
]
