"""The interactive mode without a display: key handling, the session loop, and the window's
event wiring under matplotlib's Agg backend with synthetic key events."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.backend_bases import KeyEvent

from herd_marl.actions import make_action_type
from herd_marl.config import ActionParams
from herd_marl.play import KeyControl, PlaySession, PlayWindow, env_names, main


def test_every_env_module_can_be_played():
    assert set(env_names()) >= {"herding_v0", "tracking_v0", "hunting_v0"}
    for name in env_names():
        session = PlaySession(name)
        session.step()
        assert session.steps == 1 and session.agent == session.env.possible_agents[0]


def test_held_arrows_and_wasd_move_and_combine():
    keys = KeyControl(ActionParams())
    here, ref = np.zeros(2), np.array([1.0, 0.0])
    np.testing.assert_array_equal(keys.action(here, ref), [0, 0])
    keys.press("up")
    np.testing.assert_allclose(keys.action(here, ref), [0, 1])
    keys.press("a")  # plus left: diagonal, unit length
    np.testing.assert_allclose(keys.action(here, ref), [-(0.5**0.5), 0.5**0.5], rtol=1e-6)
    keys.release("up")
    np.testing.assert_allclose(keys.action(here, ref), [-1, 0])
    keys.release("A")
    np.testing.assert_array_equal(keys.action(here, ref), [0, 0])
    keys.press("shift+D")
    np.testing.assert_allclose(keys.action(here, ref), [1, 0])
    assert not keys.press("x") and keys.action(here, ref).dtype == np.float32


def test_number_keys_are_the_abstract_commands():
    params = ActionParams()
    keys = KeyControl(params)
    abstract = make_action_type("abstract", 1.5, params)
    here, ref = np.array([0.3, 2.0]), np.array([-0.5, 0.4])
    for k in range(6):
        keys.press(str(k))
        expected = abstract.velocities([k], here[None], ref[None])[0] / 1.5
        np.testing.assert_allclose(keys.action(here, ref), expected, rtol=1e-6, atol=1e-7)
        assert keys.describe().startswith(f"command {k}")
    keys.press("3")
    keys.press("left")  # a movement key leaves command mode
    assert keys.command is None
    np.testing.assert_allclose(keys.action(here, ref), [-1, 0])
    keys.press("space")
    np.testing.assert_array_equal(keys.action(here, ref), [0, 0])
    assert not keys.press("6") and not keys.press("9")


def test_session_steps_the_human_agent_by_the_keys():
    session = PlaySession("herding_v0", seed=4, num_herders=2)
    world = session.env.world
    start = world.herder_positions[0].copy()
    session.keys.press("right")
    for _ in range(10):
        session.step()
    moved = world.herder_positions[0] - start
    assert moved[0] > 0.5 and abs(moved[1]) < 0.2  # 10 steps at 1.5 m/s is 0.75 m
    assert session.steps == 10
    text = session.status()
    assert "herding_v0" in text and "step 10/400" in text and "moving right" in text
    assert "d2" in text and "return" in text
    assert math.isfinite(session.total) and session.total != 0.0  # the flock moved


def test_session_restarts_a_finished_episode_with_the_next_seed():
    session = PlaySession("tracking_v0", seed=7, max_cycles=3)
    for _ in range(3):
        session.step()
    assert not session.env.agents and "episode over" in session.status()
    session.step()
    assert session.episode == 2 and session.steps == 0 and session.env.agents
    assert session.env.np_random_seed == 8


def test_learnable_prey_stand_still_and_action_type_is_fixed():
    session = PlaySession("hunting_v0", learnable_prey=True, num_prey=2)
    session.step()
    with pytest.raises(ValueError, match="continuous"):
        PlaySession("herding_v0", action_type="abstract")
    with pytest.raises(ValueError, match="unknown env"):
        PlaySession("nope_v0")


def _key(window: PlayWindow, name: str, kind: str = "key_press_event") -> None:
    canvas = window.figure.canvas
    canvas.callbacks.process(kind, KeyEvent(kind, canvas, name))


def test_window_routes_synthetic_key_events():
    window = PlayWindow(PlaySession("herding_v0"), size=200)
    session = window.session
    _key(window, "w")
    assert session.keys.held == {"w"}
    _key(window, "w", "key_release_event")
    _key(window, "4")
    assert session.keys.command == 4
    start = session.env.world.herder_positions[0].copy()
    window.tick()
    window.tick()
    assert session.steps == 2 and not np.allclose(session.env.world.herder_positions[0], start)
    assert "command 4: go around from the right" in window.text.get_text()
    _key(window, "r")
    assert session.episode == 2 and session.steps == 0
    _key(window, "q")
    assert window.closed


def test_command_line_rejects_bad_settings(capsys):
    with pytest.raises(SystemExit):
        main(["herding_v0", "--set", "num_herders"])
    assert "KEY=VALUE" in capsys.readouterr().err
