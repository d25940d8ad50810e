"""Drawing the restaurant: ``"ansi"`` text, ``"rgb_array"`` numpy images, ``"human"`` via pygame.

Rendering reads the coordinator's public state and never touches the rules. ``"human"`` needs
the optional extra (``pip install ".[human]"`` in a clone); pygame is imported only then.
GIFs need Pillow (``pip install ".[gif]"``), imported only by :func:`save_gif`.

What a frame shows: ``"rgb_array"`` draws each table as a square coloured by its expected
satisfaction (red 0 through green ``sat_max``, grey when empty) with its request code (M9:
1 want-menu .. 8 needs-cleaning) as a digit and bars for food, water and cook, the kitchen door
dark grey, the robot's cell framed in blue, the tick on top; ``"ansi"`` draws the floor with
``K`` the door, ``0-9A-Z`` the tables by index and ``@`` the robot, then a line per table.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from .config import RestaurantConfig
from .coordinator import Coordinator
from .files import atomic_path
from .validate import is_real
from .codes import Request
from .table import COOK, FOOD, REQUEST, WATER

__all__ = ["RENDER_MODES", "Renderer", "RenderMixin", "check_render_mode", "ansi_frame", "rgb_frame", "save_gif"]

RENDER_MODES = ("ansi", "rgb_array", "human")
MAX_RENDER_SIDE = 200  # cells per side a frame draws: 8 px each in rgb_array, a character in ansi
_TABLE_CHARS = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ"

# 3 x 5 glyphs, rows top to bottom, for the digits and the few letters the frame uses
_GLYPHS = {
    "0": ("111", "101", "101", "101", "111"), "1": ("010", "110", "010", "010", "111"),
    "2": ("111", "001", "111", "100", "111"), "3": ("111", "001", "111", "001", "111"),
    "4": ("101", "101", "111", "001", "001"), "5": ("111", "100", "111", "001", "111"),
    "6": ("111", "100", "111", "101", "111"), "7": ("111", "001", "010", "010", "010"),
    "8": ("111", "101", "111", "101", "111"), "9": ("111", "101", "111", "001", "111"),
    "t": ("010", "111", "010", "010", "011"), "=": ("000", "111", "000", "111", "000"),
    " ": ("000", "000", "000", "000", "000"), "-": ("000", "000", "111", "000", "000"),
}


def _table_char(i: int) -> str:
    return _TABLE_CHARS[i % len(_TABLE_CHARS)]


def expected_sat(coord: Coordinator, i: int) -> float:
    return float(np.dot(np.arange(coord.config.sat_max + 1), coord.belief(i)))


# -- text -----------------------------------------------------------------------------------
def ansi_frame(coord: Coordinator) -> str:
    """A readable text view: the floor, the robot, and each table's request and belief."""
    cfg = coord.config
    width, height = cfg.grid
    rows = [["."] * width for _ in range(height)]
    x0, y0 = cfg.robot_start
    rows[y0][x0] = "K"
    for i, (x, y) in enumerate(cfg.table_positions):
        rows[y][x] = _table_char(i)
    rx, ry = coord.robot_position
    rows[ry][rx] = "@"
    lines = [f"tick {coord.tick}   robot @ {coord.robot_position}   (K door, 0-9/A-Z tables)"]
    lines += [" ".join(r) for r in rows]
    for i, obs in enumerate(coord.observations()):
        food, water, cook, request, hand, ts, tr, tq = obs
        bar = "".join(" .:-=+*#%@"[min(9, int(p * 9.999))] for p in coord.belief(i))
        lines.append(f"T{_table_char(i)} {cfg.table_positions[i]!s:<8} {Request(request).name.lower().replace('_', '-'):<15}"
                     f" food {food} water {water} cook {cook} tq {tq:>2}  E[sat] {expected_sat(coord, i):.2f}"
                     f" P(sat)=[{bar}]")
    return "\n".join(lines)


# -- pixels -----------------------------------------------------------------------------------
def _sat_colour(fraction: float) -> np.ndarray:
    """Red (0) through yellow to green (1)."""
    f = min(1.0, max(0.0, fraction))
    red = 220 if f < 0.5 else int(220 * (1 - f) * 2)
    green = int(200 * f * 2) if f < 0.5 else 200
    return np.array([red, green, 60], dtype=np.uint8)


def _text(canvas: np.ndarray, text: str, x: int, y: int, scale: int, colour) -> None:
    for k, ch in enumerate(text):
        glyph = _GLYPHS.get(ch, _GLYPHS[" "])
        for gy, row in enumerate(glyph):
            for gx, bit in enumerate(row):
                if bit == "1":
                    px, py = x + (k * 4 + gx) * scale, y + gy * scale
                    canvas[py:py + scale, px:px + scale] = colour


def rgb_frame(coord: Coordinator, size: int = 560) -> np.ndarray:
    """An ``(H, W, 3) uint8`` image: tables coloured by expected satisfaction, request digit,
    food/water/cook bars, the robot as a blue disc, the tick counter on top."""
    cfg = coord.config
    width, height = cfg.grid
    cell = max(8, size // max(width, height))
    header = 40
    canvas = np.full((header + cell * height, cell * width, 3), 245, dtype=np.uint8)
    canvas[:header] = (40, 40, 48)
    _text(canvas, f"t={coord.tick}", 8, 8, 5, (255, 255, 255))
    canvas[header::cell, :] = (215, 215, 215)
    canvas[header:, ::cell] = (215, 215, 215)
    kx, ky = cfg.robot_start
    canvas[header + ky * cell:header + (ky + 1) * cell, kx * cell:(kx + 1) * cell] = (90, 90, 90)
    pad = max(1, cell // 10)
    for i, ((x, y), obs) in enumerate(zip(cfg.table_positions, coord.observations())):
        top, left = header + y * cell + pad, x * cell + pad
        inner = cell - 2 * pad
        block = canvas[top:top + inner, left:left + inner]
        block[:] = (160, 160, 160) if obs[REQUEST] == Request.EMPTY else _sat_colour(expected_sat(coord, i) / cfg.sat_max)
        scale = max(1, inner // 11)
        _text(canvas, str(obs[REQUEST]), left + inner // 2 - scale, top + pad, scale, (20, 20, 20))
        for k, (value, top_value) in enumerate(((obs[FOOD], 3), (obs[WATER], 3), (obs[COOK], 2))):
            bar_top = top + inner - (3 - k) * max(2, inner // 8)
            length = int(inner * value / top_value)
            canvas[bar_top:bar_top + max(1, inner // 10), left:left + length] = ((120, 70, 20), (40, 90, 200),
                                                                                 (230, 230, 230))[k]
    rx, ry = coord.robot_position  # the robot: a blue frame around its cell and a disc in its corner
    top, left = header + ry * cell, rx * cell
    edge = max(2, cell // 12)
    frame = canvas[top:top + cell, left:left + cell]
    frame[:edge], frame[-edge:], frame[:, :edge], frame[:, -edge:] = [(30, 60, 220)] * 4
    yy, xx = np.ogrid[:cell, :cell]
    frame[(yy - cell // 5) ** 2 + (xx - cell // 5) ** 2 <= (cell // 7) ** 2] = (30, 60, 220)
    return canvas


# -- the human window and GIFs ---------------------------------------------------------------
class Renderer:
    """One env's renderer: keeps the pygame window (human) between frames."""

    def __init__(self, mode: str, fps: int = 4) -> None:
        if check_render_mode(mode) is None:
            raise ValueError(f"render_mode=None is invalid for a Renderer: allowed one of {RENDER_MODES}")
        self.mode, self.fps = mode, fps
        self._screen = self._clock = self._pygame = None

    def render(self, coord: Coordinator):
        if self.mode == "ansi":
            return ansi_frame(coord)
        frame = rgb_frame(coord)
        if self.mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _show(self, frame: np.ndarray) -> None:
        if self._pygame is None:
            try:
                import pygame
            except ImportError as err:
                raise ImportError('render_mode="human" needs pygame: pip install "restaurant-marl[human]", or pip install ".[human]" in a clone') from err
            pygame.init()
            self._pygame = pygame
            self._screen = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
            pygame.display.set_caption("restaurant-marl")
            self._clock = pygame.time.Clock()
        pygame = self._pygame
        pygame.event.pump()
        surface = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        if self._pygame is not None:
            self._pygame.display.quit()
            self._pygame = None


def check_render_mode(mode: str | None, config: RestaurantConfig | None = None) -> str | None:
    """``mode`` if an env may render in it; every mode draws every cell of the grid, so a
    grid wider or taller than ``MAX_RENDER_SIDE`` cells is refused for rendering."""
    if mode is not None and not (isinstance(mode, str) and mode in RENDER_MODES):
        raise ValueError(f"render_mode={mode!r} is invalid: allowed None or one of {RENDER_MODES}")
    if mode is not None and config is not None and max(config.grid) > MAX_RENDER_SIDE:
        raise ValueError(f"render_mode={mode!r} is invalid for grid={config.grid}: rendering draws every cell, "
                         f"allowed grids of at most {MAX_RENDER_SIDE} x {MAX_RENDER_SIDE} (or render_mode=None)")
    return mode


class RenderMixin:
    """``render()`` and ``close()`` for an env adapter with ``render_mode``, ``metadata`` and a
    ``coordinator``; the renderer (and pygame) is created on the first frame."""

    _renderer: Renderer | None = None

    def render(self):
        if self.render_mode is None:
            import gymnasium
            gymnasium.logger.warn("render() called without a render_mode; create the env with render_mode=...")
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        return self._renderer.render(self.coordinator)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def save_gif(frames: Iterable[np.ndarray], path: str, fps: int = 4) -> str:
    """Write ``rgb_array`` frames as an animated GIF (needs Pillow).

    Atomically (:func:`restaurant_marl.files.atomic_path`): a failure or an interrupt never
    leaves half a GIF nor destroys an earlier one. ``frames`` may be a generator: each RGB frame
    is dropped once Pillow has its palette image (a third of its size).
    """
    try:
        from PIL import Image
    except ImportError as err:
        raise ImportError('save_gif needs Pillow: pip install "restaurant-marl[gif]", or pip install ".[gif]" in a clone') from err
    if not (is_real(fps) and fps > 0):
        raise ValueError(f"fps={fps!r} is invalid: allowed a number > 0")
    images = (Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames)
    first = next(images, None)
    if first is None:
        raise ValueError("save_gif needs at least one frame")
    with atomic_path(path) as temp:
        first.save(temp, format="GIF", save_all=True, append_images=images, duration=int(1000 / fps), loop=0)
    return path
