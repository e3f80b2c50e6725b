"""Matplotlib drawing of a world: "rgb_array" frames and a "human" window.

Never used to compute observations: the env renders only when ``render()`` is called.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["GROUP_COLOURS", "Renderer", "draw_scene"]

GROUP_COLOURS = {
    "herder": "tab:red",
    "sheep": "tab:gray",
    "target": "tab:blue",
    "prey": "tab:gray",
}
"""Face colour of each body group; other groups get matplotlib's default cycle."""


def draw_scene(ax: Any, env: Any) -> None:
    """Draw the arena, the task's overlay and every body of ``env`` (a
    :class:`~herd_marl.env.HerdMarlEnv`) on the matplotlib axes ``ax`` (cleared first). The
    renderer's frames and the interactive mode's window both draw through this."""
    import matplotlib.patches as mpatches

    world = env.world

    ax.clear()
    r = world.arena_radius
    ax.set_xlim(-r * 1.05, r * 1.05)
    ax.set_ylim(-r * 1.05, r * 1.05)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.add_patch(mpatches.Circle((0, 0), r, fill=False, linewidth=2, color="black"))
    env.task.draw(ax, env)
    for k, (name, group) in enumerate(world.groups.items()):
        colour = GROUP_COLOURS.get(name, f"C{k}")
        for x, y in world.positions(name):
            ax.add_patch(mpatches.Circle((x, y), group.radius, color=colour))


class Renderer:
    """Draws a world (and the task's overlay) with matplotlib.

    Args:
        mode: "rgb_array" (returns H x W x 3 uint8 frames) or "human" (an interactive window).
        size: figure side in pixels.
    """

    def __init__(self, mode: str, size: int = 400) -> None:
        import matplotlib

        if mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.figure = Figure(figsize=(size / 100, size / 100), dpi=100)
            FigureCanvasAgg(self.figure)
        else:
            import matplotlib.pyplot as plt

            self.figure = plt.figure(figsize=(size / 100, size / 100), dpi=100)
            if matplotlib.get_backend().lower() != "agg":
                plt.show(block=False)
        self.mode = mode
        self.ax = self.figure.add_axes((0, 0, 1, 1))

    def draw(self, env: Any) -> NDArray[np.uint8] | None:
        """Draw the current frame of ``env``; return it for "rgb_array", None for "human"."""
        draw_scene(self.ax, env)
        self.figure.canvas.draw()
        if self.mode == "rgb_array":
            buffer = np.asarray(self.figure.canvas.buffer_rgba())
            return np.ascontiguousarray(buffer[:, :, :3])
        # an interactive backend repaints on flush; under Agg (no display) this is a no-op
        self.figure.canvas.flush_events()
        return None

    def close(self) -> None:
        """Release the figure."""
        import matplotlib.pyplot as plt

        plt.close(self.figure)
