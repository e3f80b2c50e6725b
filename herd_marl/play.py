"""Interactive mode: drive the first agent of an env with the keyboard, the others scripted.

Usage::

    python -m herd_marl.play herding_v0 [--seed 0] [--set key=value ...]
    python -m herd_marl.play tracking_v0 --set num_trackers=2
    python -m herd_marl.play hunting_v0

A matplotlib window shows the arena; the user drives ``herder_0`` (the env's first agent:
``tracker_0``, ``hunter_0``), drawn with a purple ring, the label "you" and an arrow along its
action, and every other agent follows the scripted heuristic its env module declares in its
``ENTRY`` (:attr:`herd_marl.registry.EnvEntry.heuristic`). Below the arena: the episode, step,
the user's reward this step and the return so far, the active control, the agent's info
(``d1``, ``d2``, ``theta``, ``success`` for herding; the task's metrics otherwise), the measured
step rate against the env's control rate 1 / dt (20 Hz by default) and a line of help for
every key.

Keys (:data:`HELP`):

- arrow keys or W A S D, held: move in that direction (two together: diagonally) at top speed;
- 0-5: one of the six abstract commands (0 go toward the reference point, 1/2 approach from the
  left/right, 3/4 go around it from the left/right, 5 stop), kept until another key or the
  next episode;
- space: stop; p: pause / resume; r: restart the episode (the control goes back to "stop");
  q or escape: quit.

Without a display (``DISPLAY`` unset on Linux, or a matplotlib backend that draws no window,
such as Agg) :func:`main` says so and how to get a window on stderr and exits with status
:data:`EXIT_NO_WINDOW` before building the env (:func:`window_problem`).

Design: the env is always built with ``action_type="continuous"`` (the heuristics act through
it), and an abstract command is decoded into the same continuous action by
:mod:`herd_marl.actions` at unit speed: the heading of command k about the agent's reference
point (the flock COM, the target, the nearest prey), exactly as an abstract-action env would
move the agent. The key handling (:class:`KeyControl`), the episode loop (:class:`PlaySession`)
and the rate measurement (:class:`RateMeter`) need no window, so tests drive them with
synthetic key events and a synthetic clock. The window's timer is paced by deadlines, so the
time a step and its redraw take is not added to every tick's interval.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

import herd_marl.envs
from herd_marl.actions import ABSTRACT_COMMANDS, make_action_type
from herd_marl.registry import discover, module_names
from herd_marl.render import draw_scene

__all__ = [
    "EXIT_NO_WINDOW",
    "HELP",
    "MOVES",
    "PANEL_PIXELS",
    "PLAYER_COLOUR",
    "SLOW_FRACTION",
    "KeyControl",
    "PlaySession",
    "PlayWindow",
    "RateMeter",
    "draw_player",
    "env_names",
    "main",
    "window_problem",
]

MOVES: dict[str, tuple[float, float]] = {
    "up": (0.0, 1.0),
    "w": (0.0, 1.0),
    "down": (0.0, -1.0),
    "s": (0.0, -1.0),
    "left": (-1.0, 0.0),
    "a": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "d": (1.0, 0.0),
}
"""Movement keys (matplotlib key names) and the direction each adds while held."""

_COMMANDS = [f"{k} {name}" for k, name in enumerate(ABSTRACT_COMMANDS)]
HELP = "\n".join(
    [
        "keys: arrows/WASD (hold) move   space stop   p pause/resume   r restart   q/Esc quit",
        "0-5 commands: " + ", ".join(_COMMANDS[:3]) + ",",
        "              " + ", ".join(_COMMANDS[3:]),
    ]
)
"""The window's help text: every key and what it does."""

PLAYER_COLOUR = "tab:purple"
"""Colour of the ring, label and action arrow that mark the user's agent (nothing else in the
scenes uses it: herders are red, sheep and prey grey, targets blue, the herding goal green, the
tracking ring green or orange)."""

EXIT_NO_WINDOW = 3
"""Exit status of :func:`main` when no window can be opened (see :func:`window_problem`)."""

PANEL_PIXELS = 135
"""Height of the window's text panel below the arena (status, rate and help), in pixels."""

SLOW_FRACTION = 0.9
"""A measured step rate below this fraction of the control rate is flagged as slower than real
time."""


def env_names() -> list[str]:
    """The public env modules of :mod:`herd_marl.envs` (``herding_v0``, ...), sorted; found
    without importing them."""
    return module_names(herd_marl.envs.__path__)


def _key(name: str | None) -> str:
    """A matplotlib key name without modifiers, lower case ("shift+W" -> "w")."""
    return (name or "").rsplit("+", 1)[-1].lower()


_REMEDY = (
    "To get a window: run it on a machine with a display (a desktop session), or log in with "
    "X forwarding (ssh -X) so that DISPLAY is set, and use an interactive matplotlib backend, "
    "e.g. MPLBACKEND=TkAgg with tkinter installed (Debian/Ubuntu: apt-get install python3-tk) "
    "or MPLBACKEND=QtAgg with PyQt6 (pip install PyQt6)."
)


def _non_interactive_backends() -> set[str]:
    """Lower-case names of matplotlib's built-in backends that draw no window (agg, pdf, ...)."""
    try:
        from matplotlib.backends import BackendFilter, backend_registry
    except ImportError:  # matplotlib < 3.9
        from matplotlib import rcsetup

        return {name.lower() for name in rcsetup.non_interactive_bk}
    return {name.lower() for name in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)}


def window_problem(
    environ: Mapping[str, str] | None = None, platform: str | None = None
) -> str | None:
    """Why the interactive mode cannot open a window here, with how to get one; None if it can.

    Checked before any env is built, so a machine without a display fails at once with a reason
    instead of running an episode nobody sees. On Linux a window needs ``DISPLAY`` (X11, also
    set by ``ssh -X``) or ``WAYLAND_DISPLAY``; everywhere it needs an interactive matplotlib
    backend, which is resolved (and, if named explicitly, started) here: a backend such as Agg,
    PDF or SVG draws no window, and one whose toolkit is missing or cannot reach the display
    raises ImportError when started.

    Args:
        environ: the environment variables; None: ``os.environ``.
        platform: ``sys.platform``'s value; None: this machine's.
    """
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    requested = environ.get("MPLBACKEND", "")
    silent = _non_interactive_backends()
    if platform.startswith("linux") and not (
        environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")
    ):
        cause = "there is no display (DISPLAY is not set, nor WAYLAND_DISPLAY)"
        if requested.lower() in silent:
            cause += f", and MPLBACKEND={requested} selects a backend that draws no window"
    else:
        import matplotlib

        try:
            import matplotlib.pyplot as plt

            backend = str(matplotlib.get_backend())
            plt.switch_backend(backend)  # starts an explicitly named backend's toolkit
        except ImportError as error:
            cause = f"matplotlib cannot start its backend: {error}"
        else:
            if backend.lower() not in silent:
                return None
            cause = f"matplotlib's backend is {backend!r}, which draws no window"
            display = environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY") or ""
            if requested.lower() in silent:
                cause += f" (MPLBACKEND={requested} selects it)"
            elif requested:
                cause += (
                    f" (MPLBACKEND={requested} was asked for, but matplotlib fell back to"
                    f" {backend!r}: the display {display!r} could not be opened, or"
                    f" {requested}'s GUI toolkit could not be imported)"
                )
            else:
                cause += (
                    " (set by a matplotlibrc, or no GUI toolkit such as tkinter or Qt could"
                    f" be imported, or the display {display!r} could not be opened)"
                )
    return f"herd_marl.play cannot open a window: {cause}.\n{_REMEDY}"


class RateMeter:
    """The measured rate of steps per second of wall-clock time, against a nominal rate.

    The rate is taken over the steps of the last ``span`` seconds (at least the last two), so
    it follows a slowdown within about ``span`` seconds.

    Args:
        nominal: the real-time rate in steps per second (the env's 1 / dt).
        span: the averaging window in seconds.
        clock: the time in seconds (monotonic); tests pass a synthetic one.
    """

    def __init__(
        self, nominal: float, span: float = 2.0, clock: Callable[[], float] = time.perf_counter
    ) -> None:
        if not nominal > 0.0:
            raise ValueError(f"nominal must be a positive rate in steps/s, got {nominal!r}")
        if not span > 0.0:
            raise ValueError(f"span must be a positive duration in seconds, got {span!r}")
        self.nominal = float(nominal)
        self.span = float(span)
        self.clock = clock
        self._times: deque[float] = deque()

    def mark(self) -> None:
        """Record that a step happened now."""
        now = self.clock()
        self._times.append(now)
        while len(self._times) > 2 and self._times[0] < now - self.span:
            self._times.popleft()

    def clear(self) -> None:
        """Forget the recorded steps (after a pause, so the pause is not counted)."""
        self._times.clear()

    @property
    def rate(self) -> float | None:
        """Steps per second over the window; None until two steps are recorded."""
        if len(self._times) < 2 or self._times[-1] <= self._times[0]:
            return None
        return (len(self._times) - 1) / (self._times[-1] - self._times[0])

    @property
    def slow(self) -> bool:
        """Whether the measured rate is below :data:`SLOW_FRACTION` of the nominal rate."""
        rate = self.rate
        return rate is not None and rate < SLOW_FRACTION * self.nominal

    def describe(self) -> str:
        """The rate against the nominal rate, in words."""
        nominal = f"{self.nominal:g} Hz"
        rate = self.rate
        if rate is None:
            return f"rate: measuring (real time is {nominal}, the control rate 1/dt)"
        text = f"rate {rate:.1f} steps/s, real time {nominal} (1/dt): x{rate / self.nominal:.2f}"
        return text + ("  SLOWER THAN REAL TIME" if self.slow else "")


class KeyControl:
    """The human agent's continuous action, from key presses and releases.

    Held movement keys add their directions (the sum is scaled to unit length); a number key
    selects an abstract command, which stays active until another key is pressed or
    :meth:`cancel_command` is called (every new episode does). Pressing a movement key leaves
    command mode; space stops.

    Args:
        action_params: the env's ``ActionParams`` (approach angle, "go around" radius and gain).
    """

    def __init__(self, action_params: Any) -> None:
        # unit speed: the decoded velocity is already a continuous action (a fraction of top speed)
        self._abstract = make_action_type("abstract", 1.0, action_params)
        self.held: set[str] = set()
        self.command: int | None = None

    def press(self, name: str | None) -> bool:
        """Handle a key press; return whether the key is one of the control keys."""
        key = _key(name)
        if key in MOVES:
            self.held.add(key)
            self.command = None
        elif key.isdigit() and int(key) < len(ABSTRACT_COMMANDS):
            self.held.clear()
            self.command = int(key)
        elif key == " " or key == "space":
            self.held.clear()
            self.command = None
        else:
            return False
        return True

    def release(self, name: str | None) -> None:
        """Handle a key release (only movement keys act while held)."""
        self.held.discard(_key(name))

    def cancel_command(self) -> None:
        """Drop the active abstract command, so the agent stands still unless a movement key is
        held (movement keys still down stay in effect: their releases are still to come)."""
        self.command = None

    def action(self, position: NDArray[np.float64], reference: NDArray[np.float64]) -> Any:
        """The continuous action (2,) float32 in [-1, 1]^2 of an agent at ``position`` whose
        abstract commands refer to ``reference`` (both in metres)."""
        if self.command is not None:
            velocity = self._abstract.velocities(
                [self.command],
                np.asarray(position, float)[None],
                np.asarray(reference, float)[None],
            )[0]
        else:
            velocity = np.sum([MOVES[k] for k in self.held], axis=0) if self.held else np.zeros(2)
            norm = float(np.hypot(*velocity))
            velocity = velocity / norm if norm > 0.0 else np.zeros(2)
        return np.clip(velocity, -1.0, 1.0).astype(np.float32)

    def describe(self) -> str:
        """The active control, in words."""
        if self.command is not None:
            return f"command {self.command}: {ABSTRACT_COMMANDS[self.command]}"
        if self.held:
            return "moving " + "+".join(sorted(self.held))
        return "standing still (arrows/WASD move, 0-5 commands)"


class PlaySession:
    """An env whose first agent follows :class:`KeyControl` and the rest its scripted heuristic.

    The heuristic is the one the env module declares as ``ENTRY.heuristic``
    (:func:`herd_marl.registry.discover`), instantiated with its defaults.

    Args:
        env_name: a module of :mod:`herd_marl.envs` (``herding_v0``, ``tracking_v0``, ...).
        seed: the first episode's reset seed; each later episode uses the next one.
        clock: the time in seconds for the step-rate measurement (:class:`RateMeter`).
        env_kwargs: passed to the module's ``parallel_env`` (``action_type`` is "continuous").

    Raises:
        ValueError: ``env_name`` is not an env module, its entry declares no heuristic, or
            ``action_type`` is given other than "continuous".
    """

    def __init__(
        self,
        env_name: str,
        seed: int = 0,
        clock: Callable[[], float] = time.perf_counter,
        **env_kwargs: Any,
    ) -> None:
        if env_name not in env_names():
            raise ValueError(f"unknown env {env_name!r}; expected one of {env_names()}")
        if env_kwargs.get("action_type", "continuous") != "continuous":
            raise ValueError(
                "the interactive mode drives a continuous env (abstract commands "
                "are decoded to continuous actions); do not pass action_type"
            )
        registered = discover()[env_name]
        if registered.entry.heuristic is None:
            raise ValueError(
                f"env {env_name!r} declares no scripted heuristic (ENTRY.heuristic is None), "
                "so its other agents have no policy to follow in the interactive mode"
            )
        env_kwargs["action_type"] = "continuous"
        self.name = env_name
        self.env = registered.parallel_env(**env_kwargs)
        self.agent = self.env.possible_agents[0]
        self.baseline = registered.entry.heuristic()
        self.keys = KeyControl(self.env.task.action_params)
        self.meter = RateMeter(1.0 / self.env.task.world_params.dt, clock=clock)
        self.paused = False
        self.seed = seed
        self.episode = 0
        self.action = np.zeros(2, np.float32)
        self.reset()

    def reset(self) -> None:
        """Start the next episode (the first with ``seed``); an abstract command chosen in the
        last one does not carry over (:meth:`KeyControl.cancel_command`)."""
        _, self.infos = self.env.reset(seed=self.seed + self.episode)
        self.episode += 1
        self.steps = 0
        self.reward = 0.0
        self.total = 0.0
        self.keys.cancel_command()
        self.action = np.zeros(2, np.float32)
        self.meter.clear()

    def toggle_pause(self) -> None:
        """Pause or resume :meth:`tick` (the step-rate measurement starts anew either way)."""
        self.paused = not self.paused
        self.meter.clear()

    def human_action(self) -> Any:
        """The user's agent's action from the keys, about its position and reference point."""
        task = self.env.task
        positions = self.env.body_positions()
        group, row = task.agent_body(self.agent)
        reference = task.reference_points(positions, [self.agent])[0]
        return self.keys.action(positions[group][row], reference)

    def tick(self) -> bool:
        """One timer tick: a :meth:`step` unless paused; return whether it stepped."""
        if self.paused:
            return False
        self.step()
        return True

    def step(self) -> None:
        """One control step (a finished episode restarts instead)."""
        env = self.env
        if not env.agents:
            self.reset()
            return
        scripted: Mapping[str, Any] = self.baseline(env)
        # agents the heuristic does not drive (learnable prey) stand still
        actions = {a: scripted.get(a, np.zeros(2, np.float32)) for a in env.agents}
        if self.agent in env.agents:
            self.action = self.human_action()
            actions[self.agent] = self.action
        _, rewards, _, _, infos = env.step(actions)
        self.steps += 1
        self.reward = float(rewards.get(self.agent, 0.0))
        self.total += self.reward
        self.infos = infos or self.infos
        self.meter.mark()

    def status(self) -> str:
        """Four lines of text: the episode's progress, the user's reward and return, the
        control, the agent's info."""
        env = self.env
        done = (
            ""
            if env.agents
            else f"  (episode over: the next step starts episode {self.episode + 1})"
        )
        info = self.infos.get(self.agent, {})
        shown = ", ".join(
            f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}"
            for k, v in info.items()
            if k != "escapes"
        )
        return (
            f"{self.name}, episode {self.episode}, step {self.steps}/{env.max_cycles}{done}\n"
            f"{self.agent} (you): reward {self.reward:+.3f}, return {self.total:+.2f}\n"
            f"{self.keys.describe()}\n{shown}"
        )

    def rate_line(self) -> str:
        """The step rate against real time, or that the session is paused."""
        if self.paused:
            return f"PAUSED (p resumes); real time is {self.meter.nominal:g} Hz"
        return self.meter.describe()


def draw_player(ax: Any, session: PlaySession) -> None:
    """Mark the user's agent over the scene of :func:`herd_marl.render.draw_scene` on ``ax``: a
    ring in :data:`PLAYER_COLOUR`, the label "you" and an arrow along its last action (length:
    the action's magnitude times three body radii)."""
    import matplotlib.patches as mpatches

    world, task = session.env.world, session.env.task
    group, row = task.agent_body(session.agent)
    positions = world.positions(group)
    if row >= len(positions):  # the body was removed
        return
    x, y = (float(v) for v in positions[row])
    radius = world.groups[group].radius
    ring = 1.8 * radius
    ax.add_patch(
        mpatches.Circle((x, y), ring, fill=False, linewidth=2.5, color=PLAYER_COLOUR, zorder=5)
    )
    ax.text(
        x,
        y + ring,
        "you",
        color=PLAYER_COLOUR,
        fontweight="bold",
        fontsize=10,
        ha="center",
        va="bottom",
        zorder=6,
    )
    dx, dy = (3.0 * radius * float(v) for v in session.action)
    if dx or dy:
        ax.add_patch(
            mpatches.FancyArrow(
                x,
                y,
                dx,
                dy,
                width=0.25 * radius,
                head_width=0.8 * radius,
                length_includes_head=True,
                color=PLAYER_COLOUR,
                zorder=6,
            )
        )


def _text_image(text: str, dpi: float, **style: Any) -> NDArray[np.float32]:
    """``text`` drawn with matplotlib text ``style`` on a transparent background: an RGBA image
    (rows, columns, 4) in [0, 1], cropped to the text, at ``dpi``."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    figure = Figure(dpi=dpi)
    FigureCanvasAgg(figure)
    figure.text(0.0, 0.0, text, **style)
    buffer = io.BytesIO()
    figure.savefig(
        buffer, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.02, transparent=True
    )
    buffer.seek(0)
    return np.asarray(imread(buffer, format="png"), np.float32)


class PlayWindow:
    """The matplotlib window of a :class:`PlaySession`: the arena above; below it the status,
    the step rate against real time and the help; a timer steps the session every dt seconds.

    The timer is paced by deadlines: after each tick its next interval is the time left until
    the next multiple of dt, so the step and redraw are not added to every period (a tick that
    ends past its deadline is followed at once, without a burst of catch-up steps).

    Args:
        session: the session to show and drive.
        size: window width in pixels (the arena's side; the text panel below adds
            :data:`PANEL_PIXELS`).
        clock: the time in seconds for the pacing.
    """

    def __init__(
        self, session: PlaySession, size: int = 640, clock: Callable[[], float] = time.perf_counter
    ) -> None:
        import matplotlib.pyplot as plt

        self.session = session
        self.clock = clock
        from matplotlib.transforms import ScaledTranslation

        if size < 200:
            raise ValueError(f"size must be at least 200 pixels, got {size!r}")
        height = size + PANEL_PIXELS
        self.figure = plt.figure(figsize=(size / 100, height / 100), dpi=100)
        manager = self.figure.canvas.manager
        if manager is not None:
            manager.set_window_title(f"herd_marl.play {session.name}")
            if getattr(manager, "key_press_handler_id", None) is not None:
                # matplotlib's own shortcuts (s saves, left/right navigate, q quits) would fire
                self.figure.canvas.mpl_disconnect(manager.key_press_handler_id)
        self.ax = self.figure.add_axes((0.0, PANEL_PIXELS / height, 1.0, size / height))

        def below_arena(points: float) -> Any:
            """``points`` below the arena's bottom edge (x in the arena's width fraction), so
            the text keeps its place under the arena when the window is resized."""
            shift = ScaledTranslation(0.0, -points / 72, self.figure.dpi_scale_trans)
            return self.ax.transAxes + shift

        mono = {"fontsize": 9, "family": "monospace", "va": "top"}
        line = 9 * 1.2  # points per line of 9 pt text at matplotlib's line spacing
        self.text = self.figure.text(0.02, 0.0, "", transform=below_arena(3), **mono)
        self.rate_text = self.figure.text(
            0.02, 0.0, "", transform=below_arena(3 + 4 * line + 4), **mono
        )
        # the help never changes: drawn once into an image, so frames do not re-render its glyphs
        help_image = _text_image(
            HELP, self.figure.dpi, fontsize=8, family="monospace", color="dimgray"
        )
        self.help_image = self.figure.figimage(
            help_image, xo=round(0.02 * size), yo=4, origin="upper"
        )
        self.figure.canvas.mpl_connect("key_press_event", self.on_press)
        self.figure.canvas.mpl_connect("key_release_event", self.on_release)
        self.dt = session.env.task.world_params.dt
        self.timer = self.figure.canvas.new_timer(interval=max(1, round(1000 * self.dt)))
        self.timer.add_callback(self.tick)
        self.due: float | None = None
        self.closed = False
        self.draw()

    def on_press(self, event: Any) -> None:
        """A key press: r restarts, p pauses, q and escape quit; the rest go to the session's
        :class:`KeyControl`."""
        key = _key(event.key)
        if key in ("q", "escape"):
            self.close()
        elif key == "r":
            self.session.reset()
            self.draw()
        elif key == "p":
            self.session.toggle_pause()
            self.draw()
        else:
            self.session.keys.press(event.key)

    def on_release(self, event: Any) -> None:
        """A key release."""
        self.session.keys.release(event.key)

    def tick(self) -> None:
        """One timer tick: a step of the session (unless paused), a redraw, the next interval.

        ``due`` is when this tick should have started (the first tick's start, then one dt
        after the previous deadline, or now if that has passed)."""
        start = self.clock()
        if self.due is None:
            self.due = start
        self.session.tick()
        self.draw()
        now = self.clock()
        self.due = max(self.due + self.dt, now)
        self.timer.interval = max(1, round(1000 * (self.due - now)))

    def draw(self) -> None:
        """Redraw the arena with the user's agent marked, the status and the rate."""
        draw_scene(self.ax, self.session.env)
        draw_player(self.ax, self.session)
        self.text.set_text(self.session.status())
        self.rate_text.set_text(self.session.rate_line())
        slow = self.session.meter.slow and not self.session.paused
        self.rate_text.set_color("tab:red" if slow else "black")
        self.rate_text.set_fontweight("bold" if slow or self.session.paused else "normal")
        self.figure.canvas.draw_idle()

    def close(self) -> None:
        """Stop the timer and close the window."""
        import matplotlib.pyplot as plt

        self.timer.stop()
        self.closed = True
        plt.close(self.figure)

    def show(self) -> None:
        """Start the timer and block in the window's event loop until it is closed."""
        import matplotlib.pyplot as plt

        self.timer.start()
        plt.show()


def _parse_value(text: str) -> Any:
    """``--set`` values: int, then float, then true/false, else the string."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def main(argv: list[str] | None = None) -> int:
    """The command line: parse, check that a window can open, then play until the window
    closes. Returns 0, or :data:`EXIT_NO_WINDOW` (with the reason on stderr) without a
    window."""
    parser = argparse.ArgumentParser(
        prog="python -m herd_marl.play",
        description="Drive the first agent of an env with the keyboard (arrows/WASD move, "
        "0-5 abstract commands, space stops, p pauses, r restarts, q quits). Needs a display "
        "and an interactive matplotlib backend (e.g. MPLBACKEND=TkAgg).",
    )
    parser.add_argument("env", choices=env_names())
    parser.add_argument("--seed", type=int, default=0, help="reset seed of the first episode")
    parser.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="keyword arguments of parallel_env, e.g. num_herders=2 num_sheep=10",
    )
    args = parser.parse_args(argv)
    kwargs = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--set {item!r}: expected KEY=VALUE")
        kwargs[key] = _parse_value(value)
    problem = window_problem()
    if problem is not None:
        print(problem, file=sys.stderr)
        return EXIT_NO_WINDOW
    session = PlaySession(args.env, seed=args.seed, **kwargs)
    PlayWindow(session).show()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
