"""The six cases of Fig. 5-6 and the fixed evaluation start sets, defined once.

Start sets are reset seeds of herding_v0, disjoint from every training seed:

- training trial ``t`` of job seed ``s`` resets with seed ``10_000_000 (s + 1) + t``;
- held-out constrained starts: seeds ``1_000_000 + k`` (``start="constrained"``);
- held-out unconstrained starts: seeds ``2_000_000 + k`` (``start="unconstrained"``);
- validation starts (for tuning parameters, never the held-out ones): ``3_000_000 + k`` (both);
- distillation rollouts of ``AA:distilled`` (constrained): ``4_000_000 + k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from herd_marl.config import FlockParams
from herd_marl.starts import settled_formation

__all__ = [
    "CASES",
    "EVAL_SETS",
    "Case",
    "case_options",
    "distillation_seeds",
    "evaluation_sets",
    "training_seed",
    "validation_seeds",
]

HELD_OUT_CONSTRAINED = 1_000_000
HELD_OUT_UNCONSTRAINED = 2_000_000
VALIDATION = 3_000_000
DISTILLATION = 4_000_000

EVAL_SETS = ("held_out", "validation")
"""The evaluation start sets a run can use (``--set eval_set=...``)."""


@dataclass(frozen=True)
class Case:
    """One hand-placed start: herder position and flock COM (metres); the flock is the settled
    formation (unrotated) moved to the COM."""

    number: int
    herder: tuple[float, float]
    com: tuple[float, float]
    description: str


CASES: tuple[Case, ...] = (
    Case(1, (0.3, 3.0), (0.0, 1.5), "herder behind the flock, flock on the goal line"),
    Case(2, (-0.2, 3.1), (0.2, 1.4), "similar to case 1"),
    Case(3, (0.3, 3.0), (1.5, 0.8), "herder as in case 1, flock to the side"),
    Case(4, (-0.3, 3.0), (-1.5, 0.8), "near mirror image of case 3"),
    Case(5, (-2.6, 1.8), (2.0, -0.4), "herder and flock far apart"),
    Case(6, (0.4, -1.6), (0.0, 0.9), "herder between flock and goal (violates the constraint)"),
)


def case_options(case: Case, num_sheep: int, flock: FlockParams) -> dict[str, Any]:
    """``reset(options=...)`` placing the bodies of ``case``."""
    sheep = settled_formation(num_sheep, flock) + np.asarray(case.com)
    return {"herder_positions": [case.herder], "sheep_positions": sheep}


def training_seed(job_seed: int, trial: int) -> int:
    """The reset seed of training trial ``trial`` of a job seeded ``job_seed``."""
    return 10_000_000 * (job_seed + 1) + trial


def evaluation_sets(episodes: int, which: str = "held_out") -> dict[str, tuple[str, list[int]]]:
    """Named start sets: ``{name: (start distribution, reset seeds)}``.

    ``which`` is ``"held_out"`` (the reported evaluation) or ``"validation"`` (for choosing
    parameters); the names are ``<which>_constrained`` and ``<which>_unconstrained``.
    """
    if which not in EVAL_SETS:
        raise ValueError(f"which={which!r} is invalid: expected one of {list(EVAL_SETS)}")
    first = {
        "held_out": (HELD_OUT_CONSTRAINED, HELD_OUT_UNCONSTRAINED),
        "validation": (VALIDATION, VALIDATION),
    }[which]
    return {
        f"{which}_{start}": (start, [base + k for k in range(episodes)])
        for start, base in zip(("constrained", "unconstrained"), first, strict=True)
    }


def validation_seeds(episodes: int) -> list[int]:
    """Reset seeds of the first ``episodes`` validation starts (either start distribution)."""
    return [VALIDATION + k for k in range(episodes)]


def distillation_seeds(episodes: int) -> list[int]:
    """Reset seeds of the constrained starts whose rollouts train ``AA:distilled``."""
    return [DISTILLATION + k for k in range(episodes)]
