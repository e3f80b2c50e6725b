"""Episode videos: run one episode of any herd_marl env under any policy and write a GIF or MP4.

``record_episode(env, policy, "episode.gif", seed=0)`` resets ``env``, steps it until every
agent is done (or ``max_steps``), draws a frame after the reset and after every ``every``-th
step with the env's own matplotlib drawing (:class:`herd_marl.render.Renderer`, whatever the
env's ``render_mode``), and writes the frames with imageio at ``1 / (dt * every)`` frames per
second, so the video plays in real time. The policy may be

- a learned :class:`policies.QLearner` (single-agent env) or :class:`policies.IndependentLearners`,
  acting greedily on each agent's ``(d1, d2, theta)`` features, as the single-herder benchmark
  evaluates them;
- a callable on the env, ``policy(env) -> {agent: action}``: the scripted baselines of
  ``policies.heuristic`` (``DriveFromBehind()``, ...) and ``benchmarks.tasks``;
- :class:`ObservationPolicy` around a callable on the observations dict,
  ``fn(observations) -> {agent: action}`` (e.g. a trained network's forward pass).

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

from herd_marl.render import Renderer

__all__ = ["ObservationPolicy", "Recording", "record_episode", "write_video"]

Frame = NDArray[np.uint8]
EnvPolicy = Callable[[Any], Mapping[str, Any]]


@dataclass(frozen=True)
class ObservationPolicy:
    """A policy that sees only the observations: ``fn(observations) -> {agent: action}``.

    Wrapping says which of the two callable forms a policy has (a bare callable is called with
    the env, the form of the repository's scripted baselines); ``fn`` receives the observations
    of the live agents, as ``env.reset`` and ``env.step`` returned them.
    """

    fn: Callable[[dict[str, Any]], Mapping[str, Any]]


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


def _actor(
    env: Any, policy: Any
) -> Callable[[dict[str, Any], dict[str, dict[str, Any]]], Mapping[str, Any]]:
    """``act(observations, infos) -> actions`` for any accepted policy form."""
    # policies is part of this distribution; imported here so herd_marl's core stays free of it
    from policies import IndependentLearners, QLearner, features_by_agent

    if isinstance(policy, QLearner):
        agents = list(env.possible_agents)
        if len(agents) != 1:
            raise ValueError(
                f"policy is a single QLearner but the env has {len(agents)} agents {agents}; "
                "pass IndependentLearners"
            )
        policy = IndependentLearners({agents[0]: policy})
    if isinstance(policy, IndependentLearners):
        learners = policy

        def greedy(_: dict[str, Any], infos: dict[str, dict[str, Any]]) -> Mapping[str, Any]:
            features = features_by_agent(infos)
            return learners.act({agent: features[agent] for agent in env.agents}, greedy=True)

        return greedy
    if isinstance(policy, ObservationPolicy):
        fn = policy.fn
        return lambda observations, _: fn(observations)
    if callable(policy):
        return lambda _observations, _infos: policy(env)
    raise TypeError(
        f"policy={policy!r} is not valid; expected a QLearner, IndependentLearners, a callable "
        "policy(env) or an ObservationPolicy"
    )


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
    policy: Any,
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
        policy: a QLearner / IndependentLearners (greedy on the info features), a callable
            ``policy(env)``, or an :class:`ObservationPolicy` (module docstring).
        path: the file to write; its suffix chooses the format.
        seed, options: passed to ``env.reset``.
        max_steps: stop after this many steps even if agents are live (short clips).
        every: keep one frame every ``every`` steps (the frame rate drops to match, so the clip
            still plays in real time); the episode's last state is always a frame.
        size: frame side in pixels.
        colours: palette size of a GIF.
    """
    if every < 1:
        raise ValueError(f"every={every!r} is invalid: expected an integer >= 1")
    if max_steps is not None and max_steps < 0:
        raise ValueError(f"max_steps={max_steps!r} is invalid: expected None or >= 0")
    _video_format(Path(path))
    base = env.unwrapped
    act = _actor(env, policy)
    renderer = Renderer("rgb_array", size)
    try:
        observations, infos = env.reset(seed=seed, options=options)
        frame = renderer.draw(base.world, base.task)
        assert frame is not None  # rgb_array mode always returns the frame
        frames = [frame]
        returns = dict.fromkeys(env.agents, 0.0)
        steps = 0
        drawn_at = 0
        while env.agents and (max_steps is None or steps < max_steps):
            observations, rewards, _, _, infos = env.step(dict(act(observations, infos)))
            steps += 1
            for agent, reward in rewards.items():
                returns[agent] = returns.get(agent, 0.0) + float(reward)
            if steps % every == 0 or not env.agents or steps == max_steps:
                frame = renderer.draw(base.world, base.task)
                assert frame is not None
                frames.append(frame)
                drawn_at = steps
        assert drawn_at == steps  # the last state is in the clip
    finally:
        renderer.close()
    fps = float(base.metadata["render_fps"]) / every
    written = write_video(frames, path, fps, colours)
    return Recording(written, len(frames), steps, fps, size, returns, dict(infos))
