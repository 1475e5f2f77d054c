"""Drawing a world: a text grid (ansi), an RGB image (rgb_array), a window (human).

All read one world of a :class:`~pursuit_env.core.WorldState`; nothing here
knows the rules beyond what the grid holds. :func:`render` is the ``render()``
of both envs (the PettingZoo one and the Gymnasium view).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pursuit_env.core import WorldState

BACKGROUND = (245, 245, 240)
GRID_LINE = (200, 200, 195)
PREDATOR_RGB = (200, 40, 40)
PREY_RGB = (30, 80, 200)
ENCIRCLED_RGB = (250, 190, 40)


def ansi(state: WorldState, b: int = 0) -> str:
    """Text grid of world ``b``: ``P`` predator, ``o`` prey, ``@`` encircled prey, ``.`` empty."""
    grid = state.grid[b]
    chars = np.full(grid.shape, ".", dtype="<U1")
    chars[grid == 1] = "P"
    chars[grid == 2] = "o"
    for m in range(state.prey.shape[1]):
        if state.encircled[b, m]:
            r, c = state.prey[b, m]
            chars[r, c] = "@"
    header = f"t={int(state.t[b])} team_reward={state.team_reward[b]:g}"
    return header + "\n" + "\n".join(" ".join(row) for row in chars) + "\n"


def rgb_array(state: WorldState, b: int = 0, cell: int = 24) -> np.ndarray:
    """RGB image (H * cell, W * cell, 3) uint8 of world ``b``.

    Predators are red discs, prey blue squares, an encircled prey gold.
    """
    grid = state.grid[b]
    h, w = grid.shape
    img = np.empty((h * cell, w * cell, 3), np.uint8)
    img[:] = BACKGROUND
    img[::cell, :] = GRID_LINE
    img[:, ::cell] = GRID_LINE
    yy, xx = np.mgrid[0:cell, 0:cell]
    centre = (cell - 1) / 2
    disc = (yy - centre) ** 2 + (xx - centre) ** 2 <= (0.38 * cell) ** 2
    pad = max(1, cell // 6)
    square = np.zeros((cell, cell), bool)
    square[pad:-pad, pad:-pad] = True
    for r, c in np.argwhere(grid == 1):
        img[r * cell : (r + 1) * cell, c * cell : (c + 1) * cell][disc] = PREDATOR_RGB
    for m in range(state.prey.shape[1]):
        r, c = state.prey[b, m]
        colour = ENCIRCLED_RGB if state.encircled[b, m] else PREY_RGB
        img[r * cell : (r + 1) * cell, c * cell : (c + 1) * cell][square] = colour
    return img


def show_frame(window: Any, img: np.ndarray, fps: int) -> tuple[Any, Any]:
    """Draw ``img`` in a matplotlib window; ``window`` is ``None`` (open one) or the
    ``(figure, image)`` pair this returned before. Returns that pair.

    matplotlib picks a GUI backend when a screen exists and Agg otherwise, so
    ``human`` rendering never fails on a headless machine.
    """
    import matplotlib.pyplot as plt

    if window is None:
        fig, ax = plt.subplots(figsize=(4, 4))
        ax.set_axis_off()
        window = (fig, ax.imshow(img))
    else:
        window[1].set_data(img)
    window[0].canvas.draw_idle()
    if plt.get_backend().lower() != "agg":
        plt.pause(1.0 / fps)
    return window


def render(mode: str | None, state: WorldState | None, window: Any, fps: int
           ) -> tuple[str | np.ndarray | None, Any]:
    """An env's ``render()`` for ``render_mode`` ``mode`` on world 0 of ``state``:
    ``(ansi text, RGB array or None, the window)``; ``window`` as for :func:`show_frame`."""
    if mode is None:
        import gymnasium

        gymnasium.logger.warn("render() called without a render_mode; pass render_mode=...")
        return None, window
    if state is None:
        raise RuntimeError("render() called before reset()")
    if mode == "ansi":
        return ansi(state), window
    img = rgb_array(state)
    if mode == "rgb_array":
        return img, window
    return None, show_frame(window, img, fps)
