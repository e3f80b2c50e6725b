"""The optional extras of pyproject.toml, and the message a script gives when one is missing.

The learner integrations (examples/, the multi-herder benchmark, Ray sweeps) import libraries
that the core install leaves out. A bare ``ModuleNotFoundError: No module named 'torch'`` does
not say what to do, so those scripts catch it and exit with :func:`missing_extra`'s sentence,
which names the extra and the pip command that installs it.
"""

from __future__ import annotations

__all__ = ["EXTRAS", "missing_extra"]

EXTRAS: dict[str, str] = {
    "bench": "MPE2, for the throughput comparison",
    "ray": "Ray, for sweeps of benchmarks.single_herder on a cluster",
    "torch": "torch (CPU build), for the CleanRL-style IPPO and the multi-herder benchmark",
    "rllib": "RLlib with torch",
    "torchrl": "TorchRL and tensordict with torch",
    "sb3": "Stable-Baselines3 and SuperSuit with torch",
    "benchmarl": "BenchMARL's IPPO and MAPPO with TorchRL and torch",
}
"""Every optional extra of pyproject.toml that a script can ask for, with what it brings."""


def missing_extra(error: ModuleNotFoundError, extra: str, what: str) -> str:
    """The sentence to exit with when ``what`` (a script or option) lacks ``extra``.

    ``error`` is the caught ``ModuleNotFoundError``; its module name is quoted so that a
    missing module outside the extra is not mistaken for it.
    """
    if extra not in EXTRAS:
        raise ValueError(f"extra={extra!r} is not valid; expected one of {sorted(EXTRAS)}")
    return (
        f"{what} needs the '{extra}' extra ({EXTRAS[extra]}); module {error.name!r} is not "
        f"installed. Install it with: pip install -e '.[{extra}]' (from a clone) or "
        f"pip install 'herd_marl[{extra}]'"
    )
