"""The env GIFs (docs/envs/*.gif): a header with the time and the outcome above the arena,
the task's own text moved there, and a view wide enough for the circles the task draws."""

from __future__ import annotations

from typing import Any

import pytest


def test_each_env_clip_states_its_outcome():
    from herd_marl.envs.herding_v0 import herding_outcome
    from herd_marl.envs.hunting_v0 import hunting_outcome
    from herd_marl.envs.tracking_v0 import tracking_outcome

    assert herding_outcome({"herder_0": {"success": False, "d2": 2.345}}) == "flock 2.3 m from goal"
    assert herding_outcome({"herder_0": {"success": True, "d2": 0.1}}) == "success"
    info = {"tracked": True, "tracked_fraction": 0.5}
    assert tracking_outcome({"tracker_0": info}) == "on target (50% of steps)"
    info = {"captured": 2, "remaining": 3}
    assert hunting_outcome({"prey_0": {"captured": True}, "hunter_0": info}) == "captured 2/5"


def _drawn(name: str) -> tuple[Any, Any]:
    """A FrameDrawer after drawing the first frame of ``name``'s clip, and the env."""
    import importlib

    from benchmarks.env_gifs import FrameDrawer

    module = importlib.import_module(f"herd_marl.envs.{name}")
    clip = module.ENTRY.clip
    env = module.parallel_env(action_type="continuous", **clip.kwargs)
    _, infos = env.reset(seed=clip.seed)
    drawer = FrameDrawer()
    frame = drawer.draw(env.unwrapped, 3.2, clip.outcome(infos))
    assert frame.shape == (266, 240, 3)
    return drawer, env


def test_the_view_holds_a_tracking_circle_around_a_target_at_the_wall():
    drawer, env = _drawn("tracking_v0")
    r = env.unwrapped.world.arena_radius
    reach = env.unwrapped.task.params.tracking_radius
    assert drawer.ax.get_xlim() == (-drawer.half_width, drawer.half_width)
    assert drawer.half_width >= r + reach  # a target on the wall: its circle stays in view
    assert drawer.time_text.get_text() == "t = 3.2 s"
    assert drawer.outcome_text.get_text().endswith("target (0% of steps)")


def test_the_hunting_count_is_moved_above_the_arena_and_shown_once():
    drawer, _ = _drawn("hunting_v0")
    assert len(drawer.ax.texts) == 0  # nothing written over the arena
    assert drawer.outcome_text.get_text() == "captured 0/5"
    renderer = drawer.figure.canvas.get_renderer()
    header = drawer.outcome_text.get_window_extent(renderer)
    assert header.y0 > drawer.ax.get_window_extent(renderer).y1


def test_a_short_clip_is_written_frame_by_frame(tmp_path):
    import importlib

    import imageio.v3 as iio

    from benchmarks.env_gifs import record_clip
    from herd_marl.envs import hunting_v0
    from herd_marl.registry import Clip
    from policies.baselines import baseline_for

    clip = hunting_v0.ENTRY.clip
    short = Clip(clip.kwargs, clip.seed, 7, clip.outcome)
    env = importlib.import_module("herd_marl.envs.hunting_v0").parallel_env(
        action_type="continuous", **clip.kwargs
    )
    rec = record_clip(env, baseline_for("hunting_v0"), tmp_path / "clip.gif", short)
    frames = iio.imread(rec.path, index=None)
    assert rec.steps == 7 and rec.frames == 1 + 3 + 1  # the reset, steps 2, 4, 6, and 7
    assert frames.shape[1:3] == (266, 240) and len(frames) <= rec.frames
    assert rec.fps == pytest.approx(10.0) and rec.path.stat().st_size < 2_000_000
