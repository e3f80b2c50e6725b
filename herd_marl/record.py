"""Episode videos: run one episode of any herd_marl env under a policy and write a GIF or MP4.

``record_episode(env, policy, "episode.gif", seed=0)`` resets ``env``, steps it until every
agent is done (or ``max_steps``), draws a frame after the reset and after every ``every``-th
step with the env's own matplotlib drawing (:class:`herd_marl.render.Renderer`, whatever the
env's ``render_mode``), and writes the frames with imageio at ``1 / (dt * every)`` frames per
second, so the video plays in real time.

A policy has one shape, the one the benchmarks call: ``act(env, observations, infos) ->
{agent: action}``, given the env and the observations and infos of the live agents as
``env.reset`` and ``env.step`` returned them. ``policy=None`` records the env's scripted
baseline, the heuristic its module declares in ``ENTRY.heuristic``
(:func:`herd_marl.registry.discover`; :func:`baseline_policy`), as the interactive mode does.
Other forms are one lambda away: a heuristic ``h(env)`` is ``lambda env, observations, infos:
h(env)``, a forward pass on the observations ``lambda env, observations, infos:
fn(observations)``; a tabular learner acts greedily on each agent's info features
(``policies.info_features(infos[agent])``). This module never imports the ``policies``
package, so the envs and their videos work without the learners.

GIFs are quantised to a few colours (the drawing has flat colours, so this costs no detail and
keeps committed GIFs small). MP4 needs the ``video`` extra (imageio-ffmpeg).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from herd_marl.registry import discover
from herd_marl.render import Renderer

__all__ = ["Policy", "Recording", "baseline_policy", "record_episode", "write_video"]

Frame = NDArray[np.uint8]
Policy = Callable[[Any, dict[str, Any], dict[str, dict[str, Any]]], Mapping[str, Any]]
"""``act(env, observations, infos) -> {agent: action}``: the one policy shape of
:func:`record_episode` (and of the benchmarks' episode loops)."""


@dataclass(frozen=True)
class Recording:
    """What :func:`record_episode` wrote.

    Attributes:
        path: the video file.
        frames: frames drawn (the start, then one every ``every`` steps, and the last); a GIF
            holds as many unless two consecutive frames are identical (the GIF writer merges
            those into one longer frame).
        steps: control steps of the episode.
        fps: frames per second of the file, ``1 / (dt * every)``.
        size: frame side in pixels.
        returns: each agent's summed reward over the recorded steps.
        infos: the last infos the env returned (the task's metrics, e.g. ``success``).
    """

    path: Path
    frames: int
    steps: int
    fps: float
    size: int
    returns: dict[str, float]
    infos: dict[str, dict[str, Any]]


def baseline_policy(env: Any) -> Policy:
    """The scripted baseline of ``env``'s module as a :data:`Policy`: a new instance (its
    defaults) of the heuristic the module declares in ``ENTRY.heuristic``, found by the env's
    ``metadata["name"]`` among :func:`herd_marl.registry.discover`'s modules.

    Raises:
        ValueError: the env is not one of the registered env modules, its entry declares no
            heuristic, or it does not act through ``action_type="continuous"`` (the type every
            heuristic's actions are in).
    """
    base = env.unwrapped
    name = base.metadata.get("name")
    registered = discover()
    if name not in registered:
        raise ValueError(
            f"policy=None records the env's scripted baseline, but env {name!r} is not an env "
            f"module of herd_marl.envs (known: {sorted(registered)}); pass a policy"
        )
    heuristic_type = registered[name].entry.heuristic
    if heuristic_type is None:
        raise ValueError(
            f"policy=None records the env's scripted baseline, but env {name!r} declares no "
            "heuristic (ENTRY.heuristic is None); pass a policy"
        )
    action_type = getattr(base, "action_type", None)
    if action_type != "continuous":
        raise ValueError(
            f"policy=None records {name!r}'s scripted baseline, which acts through "
            f"action_type='continuous', but the env has action_type={action_type!r}; build it "
            "with action_type='continuous' or pass a policy"
        )
    heuristic = heuristic_type()
    return lambda env, _observations, _infos: heuristic(env)


def _quantise(frames: list[Frame], colours: int) -> list[Frame]:
    """Every frame mapped, without dithering, onto one palette of ``colours`` colours taken
    from the first and last frames (one palette: no flicker between frames)."""
    from PIL import Image

    sample = Image.fromarray(np.concatenate([frames[0], frames[-1]], axis=0))
    palette = sample.quantize(colours, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    return [
        np.asarray(
            Image.fromarray(frame)
            .quantize(palette=palette, dither=Image.Dither.NONE)
            .convert("RGB")
        )
        for frame in frames
    ]


def write_video(frames: list[Frame], path: str | Path, fps: float, colours: int = 16) -> Path:
    """Write H x W x 3 uint8 ``frames`` as a GIF (quantised to ``colours`` colours, looping) or
    an MP4 (H.264 through imageio-ffmpeg, the ``video`` extra), chosen by ``path``'s suffix."""
    import imageio.v3 as iio

    path = Path(path)
    suffix = _video_format(path)
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        iio.imwrite(
            path,
            np.stack(_quantise(frames, colours)),
            extension=".gif",
            duration=1000.0 / fps,
            loop=0,
        )
    elif suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401  (the writer's backend; checked for the message)
        except ImportError as error:
            raise ImportError(
                "writing MP4 needs imageio-ffmpeg: pip install -e '.[video]'"
            ) from error
        iio.imwrite(path, np.stack(frames), plugin="FFMPEG", fps=fps, codec="libx264")
    return path


def _video_format(path: Path) -> str:
    """``path``'s suffix, ".gif" or ".mp4", or ``ValueError`` (before any episode is run)."""
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"{path}: unknown video format {suffix!r}; expected .gif or .mp4")
    return suffix


def record_episode(
    env: Any,
    policy: Policy | None,
    path: str | Path,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
    every: int = 1,
    size: int = 400,
    colours: int = 16,
) -> Recording:
    """Run one episode of ``env`` under ``policy`` and write it to ``path`` (``.gif``/``.mp4``).

    Args:
        env: a herd_marl ParallelEnv (``herding_v0.parallel_env(...)`` etc.), any render_mode.
        policy: ``act(env, observations, infos) -> {agent: action}`` (:data:`Policy`), called
            once per step with the observations and infos of the live agents; None: the env's
            scripted baseline (:func:`baseline_policy`).
        path: the file to write; its suffix chooses the format.
        seed, options: passed to ``env.reset``.
        max_steps: stop after this many steps even if agents are live (short clips).
        every: keep one frame every ``every`` steps (the frame rate drops to match, so the clip
            still plays in real time); the episode's last state is always a frame.
        size: frame side in pixels.
        colours: palette size of a GIF.

    Raises:
        TypeError: ``policy`` is neither None nor callable.
        ValueError: a bad ``every``, ``max_steps`` or ``path`` suffix, or ``policy=None`` for
            an env without a usable baseline (:func:`baseline_policy`); all before any step.
    """
    if every < 1:
        raise ValueError(f"every={every!r} is invalid: expected an integer >= 1")
    if max_steps is not None and max_steps < 0:
        raise ValueError(f"max_steps={max_steps!r} is invalid: expected None or >= 0")
    _video_format(Path(path))
    if policy is None:
        act = baseline_policy(env)
    elif callable(policy):
        act = policy
    else:
        raise TypeError(
            f"policy={policy!r} is not valid; expected None (the env's scripted baseline) or a "
            "callable act(env, observations, infos) -> {agent: action}"
        )
    base = env.unwrapped
    renderer = Renderer("rgb_array", size)
    try:
        observations, infos = env.reset(seed=seed, options=options)
        frame = renderer.draw(base)
        assert frame is not None  # rgb_array mode always returns the frame
        frames = [frame]
        returns = dict.fromkeys(env.agents, 0.0)
        steps = 0
        drawn_at = 0
        while env.agents and (max_steps is None or steps < max_steps):
            observations, rewards, _, _, infos = env.step(dict(act(env, observations, infos)))
            steps += 1
            for agent, reward in rewards.items():
                returns[agent] = returns.get(agent, 0.0) + float(reward)
            if steps % every == 0 or not env.agents or steps == max_steps:
                frame = renderer.draw(base)
                assert frame is not None
                frames.append(frame)
                drawn_at = steps
        assert drawn_at == steps  # the last state is in the clip
    finally:
        renderer.close()
    fps = float(base.metadata["render_fps"]) / every
    written = write_video(frames, path, fps, colours)
    return Recording(written, len(frames), steps, fps, size, returns, dict(infos))
