"""One GIF per env module: an episode of its scripted baseline, for the env's docs page.

Usage::

    python -m benchmarks.env_gifs            # writes docs/envs/<env>.gif for every env module
    python -m benchmarks.env_gifs --out DIR

Every module of ``herd_marl.envs`` gets one seeded episode of its baseline
(:mod:`policies.baselines`) under the settings of :data:`CLIPS` (a few agents, an episode
short enough to show the task), drawn at 240 px, one frame every second step (10 frames/s,
real time) and 16 colours, so each committed GIF stays well under 1 MB. An env module without
an entry in :data:`CLIPS` is an error: its docs page would have no picture.
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from herd_marl.play import env_names
from herd_marl.record import Recording, record_episode
from policies.baselines import baseline_for

__all__ = ["CLIPS", "Clip", "record_env_gif"]


@dataclass(frozen=True)
class Clip:
    """The episode shown for one env: ``parallel_env`` keywords, reset seed, step limit."""

    kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    max_steps: int = 200


CLIPS: dict[str, Clip] = {
    "herding_v0": Clip({"num_herders": 2, "num_sheep": 10}, seed=0, max_steps=200),
    "tracking_v0": Clip({"num_trackers": 3}, seed=0, max_steps=160),
    "hunting_v0": Clip({"num_hunters": 2, "num_prey": 5}, seed=0, max_steps=200),
}
"""Env module -> the clip of its docs GIF (the herding clip is also the README's picture)."""

SIZE = 240
EVERY = 2
COLOURS = 16


def record_env_gif(name: str, out: Path) -> Recording:
    """Record env module ``name``'s clip under its baseline to ``out / f"{name}.gif"``."""
    if name not in CLIPS:
        raise KeyError(f"env module {name!r} has no clip in benchmarks.env_gifs.CLIPS")
    clip = CLIPS[name]
    module = importlib.import_module(f"herd_marl.envs.{name}")
    env = module.parallel_env(action_type="continuous", **clip.kwargs)
    return record_episode(
        env,
        baseline_for(name),
        out / f"{name}.gif",
        seed=clip.seed,
        max_steps=clip.max_steps,
        every=EVERY,
        size=SIZE,
        colours=COLOURS,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Record each env module's baseline GIF.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--out", type=Path, default=Path("docs/envs"), help="folder of the <env>.gif files"
    )
    args = parser.parse_args(argv)
    for name in env_names():
        rec = record_env_gif(name, args.out)
        kb = rec.path.stat().st_size / 1024
        print(f"{rec.path}: {rec.steps} steps, {rec.frames} frames at {rec.fps:g} fps, {kb:.0f} KB")


if __name__ == "__main__":
    main()
