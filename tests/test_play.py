"""The interactive mode without a display: key handling, the session loop, the rate meter, the
window's event wiring and drawing under matplotlib's Agg backend with synthetic key events and
clocks, and the refusal to start without a display."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.patches as mpatches
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.backend_bases import KeyEvent

import herd_marl.play as play
from herd_marl.actions import ABSTRACT_COMMANDS, make_action_type
from herd_marl.config import ActionParams
from herd_marl.play import (
    EXIT_NO_WINDOW,
    HELP,
    PLAYER_COLOUR,
    KeyControl,
    PlaySession,
    PlayWindow,
    RateMeter,
    env_names,
    main,
    window_problem,
)
from herd_marl.registry import discover

ROOT = Path(__file__).resolve().parents[1]


class FakeClock:
    """A clock that returns the given times in order (then keeps the last one)."""

    def __init__(self, *times: float) -> None:
        self.times = list(times)

    def __call__(self) -> float:
        return self.times.pop(0) if len(self.times) > 1 else self.times[0]


def test_every_env_module_can_be_played_with_its_entrys_heuristic():
    assert set(env_names()) >= {"herding_v0", "tracking_v0", "hunting_v0"}
    registered = discover()
    assert set(env_names()) == set(registered)
    for name in env_names():
        session = PlaySession(name)
        session.step()
        assert session.steps == 1 and session.agent == session.env.possible_agents[0]
        # the other agents follow the heuristic the env module declares, with its defaults
        assert type(session.baseline) is registered[name].entry.heuristic
        assert vars(session.baseline) == vars(registered[name].entry.heuristic())


def test_play_does_not_import_the_policies_package():
    """herd_marl never imports policies: the heuristics come from the env entries."""
    code = (
        "import sys, herd_marl.play as p\n"
        "for name in p.env_names():\n"
        "    p.PlaySession(name).step()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'policies'))\n"
    )
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    source = (ROOT / "herd_marl" / "play.py").read_text()
    assert "import policies" not in source and "from policies" not in source


def test_an_env_without_a_heuristic_is_refused(monkeypatch):
    registered = discover()
    herding = registered["herding_v0"]
    bare = dataclasses.replace(herding, entry=dataclasses.replace(herding.entry, heuristic=None))
    monkeypatch.setattr(play, "discover", lambda: {**registered, "herding_v0": bare})
    with pytest.raises(ValueError, match="declares no scripted heuristic"):
        PlaySession("herding_v0")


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


def test_restart_drops_the_chosen_command():
    session = PlaySession("herding_v0", seed=2)
    session.keys.press("0")  # go toward the flock
    for _ in range(3):
        session.step()
    assert session.keys.command == 0 and np.hypot(*session.action) > 0.9
    session.reset()  # what r does
    assert session.keys.command is None and session.episode == 2
    assert session.keys.describe().startswith("standing still")
    np.testing.assert_array_equal(session.human_action(), [0, 0])
    start = session.env.world.herder_positions[0].copy()
    for _ in range(5):
        session.step()
    # the agent is not driven (it may only be nudged by contacts): it stays where it started
    assert np.hypot(*(session.env.world.herder_positions[0] - start)) < 0.05
    np.testing.assert_array_equal(session.action, [0, 0])


def test_restart_key_in_the_window_stops_the_agent_but_keeps_held_keys():
    window = PlayWindow(PlaySession("tracking_v0", max_cycles=3), size=200)
    session = window.session
    _key(window, "3")
    window.tick()
    _key(window, "r")
    assert session.keys.command is None and session.episode == 2
    assert "standing still" in window.text.get_text()
    _key(window, "right")  # a key still down when r is pressed keeps moving the agent
    _key(window, "r")
    assert session.keys.held == {"right"}
    np.testing.assert_allclose(session.human_action(), [1, 0])
    # an episode that ends by itself does not carry a command over either
    assert session.episode == 3
    _key(window, "5")
    for _ in range(3):
        window.tick()
    assert not session.env.agents and session.keys.command == 5
    window.tick()  # the finished episode restarts
    assert session.episode == 4 and session.keys.command is None
    window.close()


def test_pause_key_stops_and_resumes_the_steps():
    window = PlayWindow(PlaySession("herding_v0"), size=200)
    session = window.session
    window.tick()
    _key(window, "p")
    assert session.paused
    positions = session.env.world.herder_positions.copy()
    for _ in range(3):
        window.tick()
    assert session.steps == 1
    np.testing.assert_array_equal(session.env.world.herder_positions, positions)
    assert "PAUSED" in window.rate_text.get_text() and "p resumes" in window.rate_text.get_text()
    _key(window, "P")  # shift+p, caps lock: the same key
    assert not session.paused
    window.tick()
    assert session.steps == 2 and "PAUSED" not in window.rate_text.get_text()
    window.close()


def test_rate_meter_against_real_time():
    times = [0.1 * k for k in range(11)]  # 10 steps/s
    meter = RateMeter(20.0, clock=FakeClock(*times))
    assert meter.rate is None and "measuring" in meter.describe() and not meter.slow
    for _ in times:
        meter.mark()
    assert meter.rate == pytest.approx(10.0)
    assert meter.slow and "10.0 steps/s" in meter.describe()
    assert "real time 20 Hz" in meter.describe() and "x0.50" in meter.describe()
    assert "SLOWER THAN REAL TIME" in meter.describe()
    meter.clear()
    assert meter.rate is None


def test_rate_meter_follows_a_slowdown_within_its_span():
    fast = [0.05 * k for k in range(41)]  # 2 s at 20 steps/s
    slow = [fast[-1] + 0.25 * k for k in range(1, 13)]  # then 3 s at 4 steps/s
    meter = RateMeter(20.0, span=2.0, clock=FakeClock(*fast, *slow))
    for _ in fast:
        meter.mark()
    assert meter.rate == pytest.approx(20.0) and not meter.slow
    assert "SLOWER" not in meter.describe() and "x1.00" in meter.describe()
    for _ in slow:
        meter.mark()
    assert meter.rate == pytest.approx(4.0) and meter.slow
    with pytest.raises(ValueError, match="nominal"):
        RateMeter(0.0)
    with pytest.raises(ValueError, match="span"):
        RateMeter(20.0, span=-1.0)


def test_session_measures_its_step_rate_against_the_control_rate():
    clock = FakeClock(*(0.2 * k for k in range(6)))  # a step every 0.2 s: 5 steps/s
    session = PlaySession("herding_v0", clock=clock)
    assert session.meter.nominal == pytest.approx(20.0)  # 1 / dt
    for _ in range(6):
        session.step()
    assert session.meter.rate == pytest.approx(5.0)
    assert "5.0 steps/s" in session.rate_line() and "SLOWER THAN REAL TIME" in session.rate_line()
    session.toggle_pause()
    assert session.meter.rate is None and "PAUSED" in session.rate_line()


def test_window_marks_the_rate_red_when_slower_than_real_time():
    clock = FakeClock(*(0.2 * k for k in range(4)))
    window = PlayWindow(PlaySession("herding_v0", clock=clock), size=200)
    for _ in range(4):
        window.tick()
    assert "SLOWER THAN REAL TIME" in window.rate_text.get_text()
    assert window.rate_text.get_color() == "tab:red"
    window.close()


def test_timer_is_paced_by_deadlines():
    # tick starts and ends: 30 ms of work, a late start, then a tick longer than dt
    clock = FakeClock(10.00, 10.02, 10.06, 10.08, 10.11, 10.30, 10.301, 10.31)
    window = PlayWindow(PlaySession("herding_v0"), size=200, clock=clock)
    assert window.dt == pytest.approx(0.05)
    window.tick()  # due 10.00, next due 10.05
    assert window.timer.interval == 30
    window.tick()  # started 10 ms late; next due 10.10
    assert window.timer.interval == 20
    window.tick()  # ends at 10.30, past 10.15: the next tick follows at once
    assert window.timer.interval == 1 and window.due == pytest.approx(10.30)
    window.tick()  # back on the grid from there
    assert window.timer.interval == 40
    window.close()


def test_the_users_agent_is_marked_and_labelled():
    window = PlayWindow(PlaySession("herding_v0", seed=3, num_herders=3), size=200)
    session = window.session
    _key(window, "d")
    window.tick()
    world = session.env.world
    radius = world.groups["herder"].radius
    rings = [
        p
        for p in window.ax.patches
        if isinstance(p, mpatches.Circle) and not p.get_fill() and p.get_radius() < 1.0
    ]
    assert len(rings) == 1
    ring = rings[0]
    np.testing.assert_allclose(ring.center, world.herder_positions[0])
    assert ring.get_radius() == pytest.approx(1.8 * radius)
    player = matplotlib.colors.to_rgba(PLAYER_COLOUR)
    assert ring.get_edgecolor() == player
    # no other body is drawn in the player's colour
    others = [p for p in window.ax.patches if p is not ring and isinstance(p, mpatches.Circle)]
    assert len(others) >= 3 + 5 and all(p.get_facecolor() != player for p in others)
    labels = [t for t in window.ax.texts if t.get_text() == "you"]
    assert len(labels) == 1 and labels[0].get_position()[1] > world.herder_positions[0][1]
    arrows = [p for p in window.ax.patches if isinstance(p, mpatches.FancyArrow)]
    assert len(arrows) == 1  # along the action: to the right
    xs = arrows[0].get_xy()[:, 0]
    assert xs.max() == pytest.approx(world.herder_positions[0][0] + 3 * radius, abs=1e-6)
    _key(window, "d", "key_release_event")
    window.tick()
    assert not [p for p in window.ax.patches if isinstance(p, mpatches.FancyArrow)]
    assert "herder_0 (you)" in window.text.get_text()
    window.close()


def test_help_names_every_key_and_is_drawn():
    for key in ("arrows/WASD", "0-5", "space stop", "p pause", "r restart", "q/Esc quit"):
        assert key in HELP
    for k, name in enumerate(ABSTRACT_COMMANDS):
        assert f"{k} {name}" in HELP
    window = PlayWindow(PlaySession("herding_v0"), size=640)
    image = window.help_image.get_array()
    # three lines of 8 pt text, about 600 px wide, with ink in it
    assert image.shape[0] > 30 and 400 < image.shape[1] <= 640
    assert float(np.asarray(image)[..., 3].max()) > 0.5
    window.figure.canvas.draw()
    help_box = window.help_image.get_window_extent()
    text_box = window.rate_text.get_window_extent()
    arena_box = window.ax.get_window_extent()
    # from the top: arena, status, rate, help, without overlaps
    assert window.text.get_window_extent().y1 <= arena_box.y0 + 1
    assert text_box.y1 <= window.text.get_window_extent().y0 + 1
    assert help_box.y1 <= text_box.y0 + 1 and help_box.y0 >= 0
    window.close()


def _headless(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setattr(sys, "platform", "linux")


def test_no_display_exits_nonzero_with_the_cause_and_remedy_before_any_work(monkeypatch, capsys):
    _headless(monkeypatch)

    def no_work(*args, **kwargs):
        raise AssertionError("the env was built without a display")

    monkeypatch.setattr(play, "PlaySession", no_work)
    assert main(["herding_v0"]) == EXIT_NO_WINDOW != 0
    out, err = capsys.readouterr()
    assert out == ""
    assert "cannot open a window" in err and "DISPLAY is not set" in err
    assert "MPLBACKEND=Agg selects a backend that draws no window" in err
    assert "MPLBACKEND=TkAgg" in err and "tkinter" in err and "ssh -X" in err


def test_no_display_from_the_command_line():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MPLBACKEND"] = "Agg"
    done = subprocess.run(
        [sys.executable, "-m", "herd_marl.play", "herding_v0"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    if sys.platform.startswith("linux"):
        assert "DISPLAY is not set" in done.stderr
    assert done.returncode == EXIT_NO_WINDOW and done.stdout == ""
    assert "cannot open a window" in done.stderr and "MPLBACKEND=TkAgg" in done.stderr


def test_window_problem_names_a_backend_that_draws_no_window(monkeypatch):
    # a display, but the Agg backend (this module selected it)
    problem = window_problem({"DISPLAY": ":0", "MPLBACKEND": "Agg"}, "linux")
    assert problem is not None and "'agg'" in problem.lower()
    assert "draws no window" in problem and "MPLBACKEND=Agg selects it" in problem
    assert "MPLBACKEND=TkAgg" in problem
    problem = window_problem({"DISPLAY": ":0"}, "linux")
    assert problem is not None and "matplotlibrc" in problem and "':0'" in problem
    # an interactive backend asked for, and matplotlib fell back to Agg
    problem = window_problem({"DISPLAY": ":7", "MPLBACKEND": "TkAgg"}, "linux")
    assert problem is not None and "MPLBACKEND=TkAgg was asked for" in problem
    # other platforms need no DISPLAY, only the backend
    problem = window_problem({}, "darwin")
    assert problem is not None and "DISPLAY is not set" not in problem
    assert "draws no window" in problem


def test_window_problem_accepts_an_interactive_backend_and_reports_a_failing_one(monkeypatch):
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "TkAgg")
    started = []
    monkeypatch.setattr(plt, "switch_backend", started.append)
    assert window_problem({"DISPLAY": ":0"}, "linux") is None
    assert window_problem({}, "win32") is None
    assert started == ["TkAgg", "TkAgg"]

    def fails(name):
        raise ImportError(f"Cannot load backend {name!r}: no module named '_tkinter'")

    monkeypatch.setattr(plt, "switch_backend", fails)
    problem = window_problem({"DISPLAY": ":0", "MPLBACKEND": "TkAgg"}, "linux")
    assert problem is not None and "cannot start its backend" in problem
    assert "_tkinter" in problem and "python3-tk" in problem


def test_tutorial_shows_the_messages_as_printed():
    page = (ROOT / "docs" / "site" / "tutorials" / "play.md").read_text()
    blocks = re.findall(r"^```text\n(.*?)\n^```$", page, re.M | re.S)
    assert len(blocks) == 2
    meter = RateMeter(20.0, clock=FakeClock(*(0.125 * k for k in range(9))))  # 8 steps/s
    for _ in range(9):
        meter.mark()
    assert blocks[0] == meter.describe()
    assert blocks[1] == window_problem({}, "linux")
    assert f"exits with status {EXIT_NO_WINDOW}" in " ".join(page.split())


def test_command_line_rejects_bad_settings(capsys):
    with pytest.raises(SystemExit):
        main(["herding_v0", "--set", "num_herders"])
    assert "KEY=VALUE" in capsys.readouterr().err
