"""What every renderer of the package shares: the frame, the colours, the pygame canvas.

The frame is ``WIDTH x HEIGHT = 600 x 400`` pixels; every vertical displacement is drawn
``VERTICAL_EXAGGERATION = 10`` times larger than the vehicle, at ``V_SCALE = 1000`` px/m
(1 cm = 10 px). :class:`Canvas` holds the surface, the window, the clock and the fonts,
draws the road with its ground and hands out the finished frame; :func:`draw_spring` and
:func:`draw_arrow` are the suspension spring and the force arrow.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.error import DependencyNotInstalled

WIDTH, HEIGHT = 600, 400
CAR_SCALE = 100.0  # px/m of a schematic car
VERTICAL_EXAGGERATION = 10.0  # vertical displacements are drawn this much larger
V_SCALE = CAR_SCALE * VERTICAL_EXAGGERATION  # px/m of every vertical displacement
ROAD_LEVEL_PX = 330  # screen row of the window's mean road height
ROAD_STEP_PX = 2  # horizontal spacing of the road samples (px)
CLIP_PX = 10_000  # keep runaway states drawable

SKY = (235, 242, 250)
GROUND = (150, 125, 95)
ROAD = (70, 60, 50)
TYRE = (40, 40, 40)
RIM = (170, 170, 180)
BODY = (60, 110, 180)
SPRING = (30, 30, 30)
DAMPER = (110, 110, 110)
PUSH_UP = (30, 160, 60)  # force > 0: body up, wheel down
PULL_DOWN = (200, 50, 50)  # force < 0
PREVIEW = (240, 170, 0)
TEXT = (20, 20, 20)


def draw_spring(
    pg: Any, surf: Any, cx: float, y_low: float, y_high: float, half_width: float = 10.0
) -> None:
    """Zigzag spring at column ``cx`` from the axle (``y_low``) up to the body (``y_high``)."""
    n = 8
    end = 8.0  # straight ends (px)
    ys = np.linspace(y_low - end, y_high + end, 2 * n + 1)
    xs = cx + np.where(np.arange(ys.size) % 2 == 1, half_width, -half_width)
    xs[0] = xs[-1] = cx
    points = [(cx, y_low), *zip(xs.tolist(), ys.tolist(), strict=True), (cx, y_high)]
    pg.draw.lines(surf, SPRING, False, points, 2)


def draw_arrow(
    pg: Any,
    surf: Any,
    cx: float,
    cy: float,
    ratio: float,
    max_len: float,
    width: int = 5,
) -> None:
    """Vertical force arrow from ``(cx, cy)``: up and green for ``ratio > 0``, down and red
    for ``ratio < 0``, ``|ratio| * max_len`` px long (nothing below 1 px)."""
    if abs(ratio) * max_len < 1.0:
        return
    colour = PUSH_UP if ratio > 0 else PULL_DOWN
    sign = -1.0 if ratio > 0 else 1.0  # screen y grows downwards
    tip = cy + sign * abs(ratio) * max_len
    head = min(10.0, abs(tip - cy))
    half = width + 3
    pg.draw.line(surf, colour, (cx, cy), (cx, tip - sign * head), width)
    pg.draw.polygon(
        surf, colour, [(cx, tip), (cx - half, tip - sign * head), (cx + half, tip - sign * head)]
    )


def import_pygame() -> Any:
    """``pygame``, or DependencyNotInstalled with the install hint of the ``render`` extra."""
    try:
        import pygame
    except ImportError as e:
        raise DependencyNotInstalled(
            'pygame is not installed, run `pip install "gym-suspension[render]"`'
        ) from e
    return pygame


RENDER_MODES = ("rgb_array", "human")


class Canvas:
    """What every renderer of the package shares: the pygame surface, window, clock and
    fonts, the road with its ground, and the finished frame.

    ``render_mode="rgb_array"`` draws on an off-screen surface (no display) and a frame is
    an ``(HEIGHT, WIDTH, 3)`` uint8 array; ``"human"`` shows a window, ticks the clock at
    the env's ``metadata["render_fps"]`` and gives None.
    """

    caption = "gym_suspension"

    def __init__(self, render_mode: str | None) -> None:
        pygame = import_pygame()
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        self._pg = pygame
        self.render_mode = render_mode
        self.surf: Any = None
        self.window: Any = None
        self.clock: Any = None
        self._drop_fonts()
        self._font_tried = False

    def _load_fonts(self) -> None:
        self.font = self._pg.font.Font(None, 20)

    def _drop_fonts(self) -> None:
        self.font: Any = None

    def _ensure_surfaces(self) -> None:
        pg = self._pg
        if self.surf is None:
            self.surf = pg.Surface((WIDTH, HEIGHT))
        if self.render_mode == "human" and self.window is None:
            pg.display.init()
            pg.display.set_caption(self.caption)
            self.window = pg.display.set_mode((WIDTH, HEIGHT))
            self.clock = pg.time.Clock()
        if not self._font_tried:
            self._font_tried = True
            try:
                pg.font.init()
                self._load_fonts()
            except Exception:  # no SDL_ttf or no default font: draw without text
                self._drop_fonts()

    def _draw_ground(self, surf: Any, road_x: npt.NDArray[np.float64], road_y: Any) -> None:
        """Sky, then the ground below the road line through (road_x, road_y)."""
        pg = self._pg
        surf.fill(SKY)
        points = np.column_stack([road_x, road_y]).tolist()
        ground = [*points, (road_x[-1], HEIGHT + 1), (road_x[0], HEIGHT + 1)]
        pg.draw.polygon(surf, GROUND, ground)
        pg.draw.lines(surf, ROAD, False, points, 3)

    def _frame(self, env: Any) -> npt.NDArray[np.uint8] | None:
        """The drawn surface: shown in the window (human, None) or as an RGB array."""
        pg = self._pg
        if self.render_mode == "human":
            self.window.blit(self.surf, (0, 0))
            pg.event.pump()
            self.clock.tick(env.metadata["render_fps"])
            pg.display.flip()
            return None
        return np.ascontiguousarray(np.transpose(pg.surfarray.array3d(self.surf), (1, 0, 2)))

    def close(self) -> None:
        """Close the window (human mode); safe to call more than once."""
        if self.window is not None:
            self._pg.display.quit()
            self.window = None
            self.clock = None
        self.surf = None
        self._drop_fonts()
        self._font_tried = False
