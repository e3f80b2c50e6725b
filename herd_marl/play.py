"""Interactive mode: drive the first agent of an env with the keyboard, the others scripted.

Usage::

    python -m herd_marl.play herding_v0 [--seed 0] [--set key=value ...]
    python -m herd_marl.play tracking_v0 --set num_trackers=2
    python -m herd_marl.play hunting_v0

A matplotlib window shows the arena; the user drives ``herder_0`` (the env's first agent:
``tracker_0``, ``hunter_0``) and every other agent follows its env's scripted baseline
(:mod:`policies.baselines`). Below the arena: the episode, step, the user's reward this step and
the return so far, the active control and the agent's info (``d1``, ``d2``, ``theta``,
``success`` for herding; the task's metrics otherwise).

Keys:

- arrow keys or W A S D, held: move in that direction (two together: diagonally) at top speed;
- 0-5: one of the six abstract commands (0 go toward the reference point, 1/2 approach from the
  left/right, 3/4 go around it from the left/right, 5 stop), kept until another key;
- space: stop; r: restart the episode; q or escape: quit.

Design: the env is always built with ``action_type="continuous"`` (the baselines act through
it), and an abstract command is decoded into the same continuous action by
:mod:`herd_marl.actions` at unit speed: the heading of command k about the agent's reference
point (the flock COM, the target, the nearest prey), exactly as an abstract-action env would
move the agent. The key handling (:class:`KeyControl`) and the episode loop
(:class:`PlaySession`) need no window, so tests drive them with synthetic key events.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

import herd_marl.envs
from herd_marl.actions import ABSTRACT_COMMANDS, make_action_type
from herd_marl.render import draw_scene

__all__ = ["MOVES", "KeyControl", "PlaySession", "PlayWindow", "env_names", "main"]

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


def env_names() -> list[str]:
    """The public env modules of :mod:`herd_marl.envs` (``herding_v0``, ...)."""
    return sorted(
        m.name for m in pkgutil.iter_modules(herd_marl.envs.__path__) if not m.name.startswith("_")
    )


def _key(name: str | None) -> str:
    """A matplotlib key name without modifiers, lower case ("shift+W" -> "w")."""
    return (name or "").rsplit("+", 1)[-1].lower()


class KeyControl:
    """The human agent's continuous action, from key presses and releases.

    Held movement keys add their directions (the sum is scaled to unit length); a number key
    selects an abstract command, which stays active until another key is pressed. Pressing a
    movement key leaves command mode; space stops.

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
    """An env whose first agent follows :class:`KeyControl` and the rest its scripted baseline.

    Args:
        env_name: a module of :mod:`herd_marl.envs` (``herding_v0``, ``tracking_v0``, ...).
        seed: the first episode's reset seed; each later episode uses the next one.
        env_kwargs: passed to the module's ``parallel_env`` (``action_type`` is "continuous").
    """

    def __init__(self, env_name: str, seed: int = 0, **env_kwargs: Any) -> None:
        from policies.baselines import baseline_for

        if env_name not in env_names():
            raise ValueError(f"unknown env {env_name!r}; expected one of {env_names()}")
        if env_kwargs.get("action_type", "continuous") != "continuous":
            raise ValueError(
                "the interactive mode drives a continuous env (abstract commands "
                "are decoded to continuous actions); do not pass action_type"
            )
        env_kwargs["action_type"] = "continuous"
        module = importlib.import_module(f"herd_marl.envs.{env_name}")
        self.name = env_name
        self.env = module.parallel_env(**env_kwargs)
        self.agent = self.env.possible_agents[0]
        self.baseline = baseline_for(env_name)
        self.keys = KeyControl(self.env.task.action_params)
        self.seed = seed
        self.episode = 0
        self.reset()

    def reset(self) -> None:
        """Start the next episode (the first with ``seed``)."""
        _, self.infos = self.env.reset(seed=self.seed + self.episode)
        self.episode += 1
        self.steps = 0
        self.reward = 0.0
        self.total = 0.0

    def human_action(self) -> Any:
        """The user's agent's action from the keys, about its position and reference point."""
        task, world = self.env.task, self.env.world
        group, row = task.agent_body(self.agent)
        reference = task.reference_points(world, [self.agent])[0]
        return self.keys.action(world.positions(group)[row], reference)

    def step(self) -> None:
        """One control step (a finished episode restarts instead)."""
        env = self.env
        if not env.agents:
            self.reset()
            return
        scripted: Mapping[str, Any] = self.baseline(env)
        # agents the baseline does not drive (learnable prey) stand still
        actions = {a: scripted.get(a, np.zeros(2, np.float32)) for a in env.agents}
        if self.agent in env.agents:
            actions[self.agent] = self.human_action()
        _, rewards, _, _, infos = env.step(actions)
        self.steps += 1
        self.reward = float(rewards.get(self.agent, 0.0))
        self.total += self.reward
        self.infos = infos or self.infos

    def status(self) -> str:
        """Two lines of text: the episode's progress and rewards, then the agent's info."""
        env = self.env
        done = "" if env.agents else "  (episode over: any key or a tick restarts)"
        head = (
            f"{self.name}, episode {self.episode}, step {self.steps}/{env.max_cycles}: "
            f"{self.agent} reward {self.reward:+.3f}, return {self.total:+.2f}{done}"
        )
        info = self.infos.get(self.agent, {})
        shown = ", ".join(
            f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}"
            for k, v in info.items()
            if k != "escapes"
        )
        return f"{head}\n{self.keys.describe()}\n{shown}"


class PlayWindow:
    """The matplotlib window of a :class:`PlaySession`: the arena above, the status below; a
    timer steps the session every dt seconds.

    Args:
        session: the session to show and drive.
        size: window width in pixels.
    """

    def __init__(self, session: PlaySession, size: int = 640) -> None:
        import matplotlib.pyplot as plt

        self.session = session
        self.figure = plt.figure(figsize=(size / 100, size / 100 * 1.18), dpi=100)
        manager = self.figure.canvas.manager
        if manager is not None and getattr(manager, "key_press_handler_id", None) is not None:
            # matplotlib's own shortcuts (s saves, left/right navigate, q quits) would fire too
            self.figure.canvas.mpl_disconnect(manager.key_press_handler_id)
        self.ax = self.figure.add_axes((0.0, 0.15, 1.0, 0.85))
        self.text = self.figure.text(0.02, 0.01, "", fontsize=9, family="monospace", va="bottom")
        self.figure.canvas.mpl_connect("key_press_event", self.on_press)
        self.figure.canvas.mpl_connect("key_release_event", self.on_release)
        dt = session.env.task.world_params.dt
        self.timer = self.figure.canvas.new_timer(interval=max(1, round(1000 * dt)))
        self.timer.add_callback(self.tick)
        self.closed = False
        self.draw()

    def on_press(self, event: Any) -> None:
        """A key press: control keys go to the session's :class:`KeyControl`; r, q, escape."""
        key = _key(event.key)
        if key in ("q", "escape"):
            self.close()
        elif key == "r":
            self.session.reset()
            self.draw()
        else:
            self.session.keys.press(event.key)

    def on_release(self, event: Any) -> None:
        """A key release."""
        self.session.keys.release(event.key)

    def tick(self) -> None:
        """One timer tick: a step of the session, then a redraw."""
        self.session.step()
        self.draw()

    def draw(self) -> None:
        """Redraw the arena and the status text."""
        draw_scene(self.ax, self.session.env.world, self.session.env.task)
        self.text.set_text(self.session.status())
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
    parser = argparse.ArgumentParser(
        prog="python -m herd_marl.play",
        description="Drive the first agent of an env with the keyboard (arrows/WASD move, "
        "0-5 abstract commands, space stops, r restarts, q quits).",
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
    session = PlaySession(args.env, seed=args.seed, **kwargs)
    PlayWindow(session).show()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
