"""One GIF per env module: an episode of its scripted baseline, for the env's docs page.

Usage::

    python -m benchmarks.env_gifs            # writes docs/envs/<env>.gif for every env module
    python -m benchmarks.env_gifs --out DIR

Every module of ``herd_marl.envs`` gets one seeded episode of its baseline
(:mod:`policies.baselines`) under the clip its ``ENTRY`` declares
(:class:`herd_marl.registry.Clip`: a few agents, an episode short enough to show the task),
one frame every second step (10 frames/s, real time), 32 colours (:func:`write_gif`), so each
committed GIF stays well under 1 MB. Each frame is the env's own drawing
(:func:`herd_marl.render.draw_scene`: the arena, the task's overlay and the bodies) in a 240 px
square, under a header strip that gives the episode time and its outcome so far (the clip's
``outcome``: ``success``, ``captured 2/5``, ``on target``); text the task writes inside the
arena is moved into that strip, and the view is widened past the arena wall by the largest
circle the task draws (a tracking radius around a target at the wall stays whole). A new env
module needs nothing here: its entry's clip (the defaults unless it declares one) is recorded
like the others'.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from herd_marl.play import env_names
from herd_marl.record import Recording
from herd_marl.registry import Clip, discover
from herd_marl.render import draw_scene
from policies.baselines import baseline_for

__all__ = [
    "FrameDrawer",
    "record_env_gif",
    "write_gif",
]

SIZE = 240
HEADER = 26
EVERY = 2
COLOURS = 32
PALETTE_FRAMES = 8


def write_gif(frames: list[NDArray[np.uint8]], path: Path, fps: float, colours: int) -> Path:
    """Write ``frames`` as a looping GIF of ``fps`` frames per second, every frame mapped
    (without dithering) onto one palette of ``colours`` colours.

    The palette is an octree's over :data:`PALETTE_FRAMES` frames spread over the clip: a colour
    shown only for part of the episode (a tracking circle turning green) keeps its own entry,
    where a median cut over the first and last frames gives it to the many greys of the
    anti-aliased text and outlines.
    """
    import imageio.v3 as iio
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    if not 2 <= colours <= 256:
        raise ValueError(f"colours={colours} is not valid; expected 2 to 256")
    picks = np.unique(np.linspace(0, len(frames) - 1, PALETTE_FRAMES).astype(int))
    sample = Image.fromarray(np.concatenate([frames[k] for k in picks], axis=0))
    palette = sample.quantize(colours, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    mapped = [
        np.asarray(
            Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE).convert("RGB")
        )
        for f in frames
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, np.stack(mapped), extension=".gif", duration=1000.0 / fps, loop=0)
    return path


class FrameDrawer:
    """Draws an env's frames: its scene in a ``size`` px square under a ``header`` px strip.

    The view reaches past the arena wall by the radius of the largest circle the task draws
    (measured on the first frame), the same for every frame; the task's texts drawn inside the
    arena are moved into the header, after ``t = ... s`` and the outcome (a text equal to the
    outcome is shown once).
    """

    def __init__(self, size: int = SIZE, header: int = HEADER) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if size < 16 or header < 0:
            raise ValueError(f"size={size} and header={header}: expected size >= 16, header >= 0")
        self.figure = Figure(figsize=(size / 100, (size + header) / 100), dpi=100)
        FigureCanvasAgg(self.figure)
        self.ax = self.figure.add_axes((0, 0, 1, size / (size + header)))
        top = 1 - 0.5 * header / (size + header)
        self.time_text = self.figure.text(0.03, top, "", va="center", fontsize=8)
        self.outcome_text = self.figure.text(0.97, top, "", va="center", ha="right", fontsize=8)
        self.half_width: float | None = None

    def _view(self, arena_radius: float) -> float:
        """The view's half width: the arena and the largest task circle around a point in it."""
        from matplotlib.patches import Circle

        radii = [
            p.radius
            for p in self.ax.patches
            if isinstance(p, Circle) and not np.isclose(p.radius, arena_radius)
        ]
        return (arena_radius + max(radii, default=0.0)) * 1.04

    def draw(self, base: Any, seconds: float, outcome: str) -> NDArray[np.uint8]:
        """The frame of ``base`` (an env's ``unwrapped``) at episode time ``seconds``."""
        draw_scene(self.ax, base)
        if self.half_width is None:
            self.half_width = self._view(base.world.arena_radius)
        self.ax.set_xlim(-self.half_width, self.half_width)
        self.ax.set_ylim(-self.half_width, self.half_width)
        moved = []
        for text in list(self.ax.texts):
            content = text.get_text().strip()
            text.remove()
            if content and content != outcome:
                moved.append(content)
        self.time_text.set_text(f"t = {seconds:.1f} s")
        self.outcome_text.set_text(" · ".join([p for p in (outcome, *moved) if p]))
        self.figure.canvas.draw()
        buffer = np.asarray(self.figure.canvas.buffer_rgba())
        return np.ascontiguousarray(buffer[:, :, :3])


def record_clip(
    env: Any,
    policy: Callable[[Any], Mapping[str, Any]],
    path: Path,
    clip: Clip,
    every: int = EVERY,
    size: int = SIZE,
    colours: int = COLOURS,
) -> Recording:
    """Run ``clip``'s episode of ``env`` under ``policy(env)`` and write it to ``path``: a
    frame after the reset and after every ``every``-th step (and the last), at ``1 / (dt *
    every)`` frames per second, so the GIF plays in real time."""
    if every < 1:
        raise ValueError(f"every={every!r} is invalid: expected an integer >= 1")
    base = env.unwrapped
    dt = 1.0 / float(base.metadata["render_fps"])
    drawer = FrameDrawer(size)
    _, infos = env.reset(seed=clip.seed)
    frames = [drawer.draw(base, 0.0, clip.outcome(infos))]
    returns = dict.fromkeys(env.agents, 0.0)
    steps = 0
    while env.agents and steps < clip.max_steps:
        _, rewards, _, _, infos = env.step(dict(policy(env)))
        steps += 1
        for agent, reward in rewards.items():
            returns[agent] = returns.get(agent, 0.0) + float(reward)
        if steps % every == 0 or not env.agents or steps == clip.max_steps:
            frames.append(drawer.draw(base, steps * dt, clip.outcome(infos)))
    fps = 1.0 / (dt * every)
    written = write_gif(frames, path, fps, colours)
    return Recording(written, len(frames), steps, fps, size, returns, dict(infos))


def record_env_gif(name: str, out: Path) -> Recording:
    """Record env module ``name``'s clip under its baseline to ``out / f"{name}.gif"``."""
    found = discover()
    if name not in found:
        raise KeyError(f"{name!r} is not an env module; env modules: {sorted(found)}")
    clip = found[name].entry.clip
    env = found[name].parallel_env(action_type="continuous", **clip.kwargs)
    try:
        return record_clip(env, baseline_for(name), out / f"{name}.gif", clip)
    finally:
        env.close()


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
