"""Episode videos (herd_marl.record), the frame rate that follows dt, and human rendering on
reset."""

from __future__ import annotations

import imageio.v3 as iio
import matplotlib
import numpy as np
import pytest

from herd_marl.envs import herding_v0, hunting_v0, tracking_v0
from herd_marl.record import ObservationPolicy, record_episode
from policies import GridRepresentation, QLearner
from policies.heuristic import DriveFromBehind


def test_render_fps_follows_dt():
    assert herding_v0.parallel_env().metadata["render_fps"] == pytest.approx(20.0)
    assert herding_v0.parallel_env(dt=0.1, substeps=5).metadata["render_fps"] == pytest.approx(10)
    assert tracking_v0.parallel_env(dt=0.025).metadata["render_fps"] == pytest.approx(40.0)


def test_single_agent_wrapper_reports_the_same_fps():
    from herd_marl.wrappers.single_agent import SingleHerdingEnv

    assert SingleHerdingEnv(dt=0.1, substeps=5).metadata["render_fps"] == pytest.approx(10.0)


def test_human_mode_draws_on_reset(monkeypatch):
    matplotlib.use("Agg")
    env = herding_v0.parallel_env(render_mode="human")
    drawn = []
    monkeypatch.setattr(type(env), "render", lambda self: drawn.append(self._cycles))
    env.reset(seed=0)
    assert drawn == [0]
    env.step({"herder_0": 5})
    assert drawn == [0, 1]


def test_gif_of_a_seeded_heuristic_episode_has_every_frame(tmp_path):
    env = herding_v0.parallel_env(action_type="continuous")
    rec = record_episode(env, DriveFromBehind(), tmp_path / "e.gif", seed=3, max_steps=30, size=96)
    assert rec.steps == 30 and rec.frames == 31 and rec.fps == pytest.approx(20.0)
    frames = iio.imread(rec.path, index=None)
    assert frames.shape[:3] == (31, 96, 96)
    meta = iio.immeta(rec.path, index=0)
    assert meta["duration"] == pytest.approx(50, abs=1)  # ms: 1 / 20 Hz, real time
    # a seeded episode is the same video every time
    again = record_episode(
        env, DriveFromBehind(), tmp_path / "f.gif", seed=3, max_steps=30, size=96
    )
    np.testing.assert_array_equal(iio.imread(again.path, index=None), frames)
    assert not np.array_equal(frames[0], frames[-1])  # and the herder moved


def test_every_drops_frames_and_the_rate_with_them(tmp_path):
    env = tracking_v0.parallel_env(action_type="continuous")
    from policies.heuristic import PursueAndSpread

    rec = record_episode(
        env, PursueAndSpread(), tmp_path / "t.gif", seed=1, max_steps=25, every=10, size=64
    )
    # start, steps 10 and 20, and the last step (25)
    assert rec.frames == 4 and rec.fps == pytest.approx(2.0)
    assert iio.imread(rec.path, index=None).shape[:3] == (4, 64, 64)


def test_greedy_qlearner_episode_until_the_end(tmp_path):
    env = herding_v0.parallel_env(max_cycles=12)
    learner = QLearner(GridRepresentation(), n_actions=6, seed=0)
    rec = record_episode(env, learner, tmp_path / "q.gif", seed=0, size=64, every=4)
    assert rec.steps == 12 and rec.frames == 4  # truncated after 12 steps: 0, 4, 8, 12
    assert set(rec.infos["herder_0"]) >= {"d1", "d2", "theta", "success"}


def test_observation_policy_sees_the_observations(tmp_path):
    env = hunting_v0.parallel_env(num_hunters=2, max_cycles=5)
    seen = []

    def stop(observations):
        seen.append(sorted(observations))
        return {agent: 5 for agent in observations}

    rec = record_episode(env, ObservationPolicy(stop), tmp_path / "h.gif", seed=0, size=48)
    assert rec.steps == 5 and seen == [["hunter_0", "hunter_1"]] * 5
    assert rec.returns == {"hunter_0": 0.0, "hunter_1": 0.0}


def test_bad_policy_and_format_are_refused(tmp_path):
    env = herding_v0.parallel_env(num_herders=2)
    with pytest.raises(ValueError, match="IndependentLearners"):
        record_episode(env, QLearner(GridRepresentation(), 6), tmp_path / "x.gif")
    with pytest.raises(TypeError, match="not valid"):
        record_episode(env, 3, tmp_path / "x.gif")
    with pytest.raises(ValueError, match="unknown video format"):
        record_episode(
            herding_v0.parallel_env(max_cycles=2), lambda e: {"herder_0": 5}, tmp_path / "x.avi"
        )


def test_mp4(tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="extra 'video': pip install -e '.[video]'")
    env = herding_v0.parallel_env(max_cycles=10)
    rec = record_episode(env, lambda e: {"herder_0": 0}, tmp_path / "e.mp4", seed=0, size=96)
    assert rec.path.stat().st_size > 0 and rec.frames == 11
