"""Episode videos (herd_marl.record), the frame rate that follows dt, and human rendering on
reset."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import matplotlib
import numpy as np
import pytest

import herd_marl.record as record
from herd_marl.envs import herding_v0, hunting_v0, tracking_v0
from herd_marl.record import baseline_policy, record_episode
from herd_marl.registry import discover
from policies import GridRepresentation, QLearner, info_features
from policies.heuristic import DriveFromBehind, PursueAndSpread

ROOT = Path(__file__).resolve().parents[1]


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


def test_gif_of_a_seeded_baseline_episode_has_every_frame(tmp_path):
    env = herding_v0.parallel_env(action_type="continuous")
    rec = record_episode(env, None, tmp_path / "e.gif", seed=3, max_steps=30, size=96)
    assert rec.steps == 30 and rec.frames == 31 and rec.fps == pytest.approx(20.0)
    frames = iio.imread(rec.path, index=None)
    assert frames.shape[:3] == (31, 96, 96)
    meta = iio.immeta(rec.path, index=0)
    assert meta["duration"] == pytest.approx(50, abs=1)  # ms: 1 / 20 Hz, real time
    # a seeded episode is the same video every time
    again = record_episode(env, None, tmp_path / "f.gif", seed=3, max_steps=30, size=96)
    np.testing.assert_array_equal(iio.imread(again.path, index=None), frames)
    assert not np.array_equal(frames[0], frames[-1])  # and the herder moved


def test_no_policy_is_the_heuristic_of_the_envs_entry(tmp_path):
    """policy=None records exactly what the entry's heuristic, passed explicitly, records."""
    assert discover()["herding_v0"].entry.heuristic is DriveFromBehind
    env = herding_v0.parallel_env(num_herders=2, action_type="continuous")
    heuristic = DriveFromBehind()
    explicit = record_episode(
        env, lambda env, _o, _i: heuristic(env), tmp_path / "a.gif", seed=5, max_steps=20, size=64
    )
    default = record_episode(env, None, tmp_path / "b.gif", seed=5, max_steps=20, size=64)
    np.testing.assert_array_equal(
        iio.imread(default.path, index=None), iio.imread(explicit.path, index=None)
    )
    assert default.returns == explicit.returns and default.steps == explicit.steps == 20


def test_every_drops_frames_and_the_rate_with_them(tmp_path):
    env = tracking_v0.parallel_env(action_type="continuous")
    heuristic = PursueAndSpread()
    rec = record_episode(
        env,
        lambda env, _o, _i: heuristic(env),
        tmp_path / "t.gif",
        seed=1,
        max_steps=25,
        every=10,
        size=64,
    )
    # start, steps 10 and 20, and the last step (25)
    assert rec.frames == 4 and rec.fps == pytest.approx(2.0)
    assert iio.imread(rec.path, index=None).shape[:3] == (4, 64, 64)


def test_greedy_qlearner_episode_until_the_end(tmp_path):
    env = herding_v0.parallel_env(max_cycles=12)
    learner = QLearner(GridRepresentation(), n_actions=6, seed=0)

    def greedy(env, _observations, infos):
        return {a: learner.act(info_features(infos[a]), greedy=True) for a in env.agents}

    rec = record_episode(env, greedy, tmp_path / "q.gif", seed=0, size=64, every=4)
    assert rec.steps == 12 and rec.frames == 4  # truncated after 12 steps: 0, 4, 8, 12
    assert set(rec.infos["herder_0"]) >= {"d1", "d2", "theta", "success"}


def test_the_policy_sees_the_env_and_what_it_returned(tmp_path):
    env = hunting_v0.parallel_env(num_hunters=2, max_cycles=5)
    seen = []

    def stop(given, observations, infos):
        assert given is env
        # the observations and infos env.reset / env.step just returned, of the live agents
        assert sorted(observations) == sorted(infos) == sorted(env.agents)
        seen.append(sorted(observations))
        return {agent: 5 for agent in observations}

    rec = record_episode(env, stop, tmp_path / "h.gif", seed=0, size=48)
    assert rec.steps == 5 and seen == [["hunter_0", "hunter_1"]] * 5
    assert rec.returns == {"hunter_0": 0.0, "hunter_1": 0.0}


def test_bad_policy_and_format_are_refused(tmp_path):
    with pytest.raises(TypeError, match="policy=3 is not valid"):
        record_episode(herding_v0.parallel_env(), 3, tmp_path / "x.gif")
    with pytest.raises(ValueError, match="unknown video format"):
        record_episode(
            herding_v0.parallel_env(max_cycles=2),
            lambda e, _o, _i: {"herder_0": 5},
            tmp_path / "x.avi",
        )
    # the baselines act through continuous actions: an abstract env is refused before a step
    abstract = herding_v0.parallel_env()
    with pytest.raises(ValueError, match="action_type='abstract'"):
        record_episode(abstract, None, tmp_path / "x.gif")
    assert not (tmp_path / "x.gif").exists()


def test_no_policy_needs_a_registered_env_with_a_heuristic(monkeypatch, tmp_path):
    registered = discover()
    herding = registered["herding_v0"]
    bare = dataclasses.replace(herding, entry=dataclasses.replace(herding.entry, heuristic=None))
    monkeypatch.setattr(record, "discover", lambda: {**registered, "herding_v0": bare})
    env = herding_v0.parallel_env(action_type="continuous")
    with pytest.raises(ValueError, match="declares no heuristic"):
        record_episode(env, None, tmp_path / "x.gif")
    monkeypatch.setattr(record, "discover", lambda: {"tracking_v0": registered["tracking_v0"]})
    with pytest.raises(ValueError, match="'herding_v0' is not an env module"):
        baseline_policy(env)


def test_record_does_not_import_the_policies_package(tmp_path):
    """herd_marl never imports policies: every env's video under its entry's baseline."""
    code = (
        "import sys\n"
        "from pathlib import Path\n"
        "from herd_marl.record import record_episode\n"
        "from herd_marl.registry import discover\n"
        "for name, registered in discover().items():\n"
        "    env = registered.parallel_env(action_type='continuous')\n"
        "    rec = record_episode(env, None, Path(sys.argv[1]) / f'{name}.gif', seed=0,\n"
        "                         max_steps=3, size=32)\n"
        "    assert rec.steps == 3 and rec.frames == 4, (name, rec)\n"
        "    print(name)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'policies'))\n"
    )
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    *recorded, modules = done.stdout.strip().splitlines()
    assert recorded == list(discover()) and len(recorded) >= 3
    assert modules == "[]"
    assert sorted(p.stem for p in tmp_path.glob("*.gif")) == sorted(recorded)
    source = (ROOT / "herd_marl" / "record.py").read_text()
    assert "import policies" not in source and "from policies" not in source


def test_mp4(tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="extra 'video': pip install -e '.[video]'")
    env = herding_v0.parallel_env(max_cycles=10)
    rec = record_episode(
        env, lambda e, _o, _i: {"herder_0": 0}, tmp_path / "e.mp4", seed=0, size=96
    )
    assert rec.path.stat().st_size > 0 and rec.frames == 11
