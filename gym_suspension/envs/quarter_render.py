"""Pygame rendering of ``QuarterCar-v0``: a side view driving to the right over the road.

(``QuarterCar-v1`` draws with the family's :mod:`gym_suspension.envs.render`.)

The frame is ``WIDTH x HEIGHT = 600 x 400`` pixels. The car is a schematic drawn at
``CAR_SCALE = 100`` px/m (wheel radius 0.3 m = 30 px). Its vertical motions are only
centimetres, so every vertical displacement (road height, tyre deflection, suspension
deflection) is drawn ``VERTICAL_EXAGGERATION = 10`` times larger than the car, at
``CAR_SCALE * VERTICAL_EXAGGERATION = 1000`` px/m (1 cm = 10 px). The road's horizontal
axis is compressed to fit the window: from ``BEHIND_PX / px_per_m`` metres behind the
wheel to ``preview_distance`` metres ahead (at least ``MIN_AHEAD`` m). The view follows the
mean road height of the window, so slow road drift does not push the car off screen.
The axle-to-body gap at zero suspension deflection is chosen so that the body meets the
tyre top at the bump stop (``|x1| = rattle_space``). In ``obs_mode="preview"`` the
preview points are marked on the road ahead. The actuator force is an arrow right of the
body (green up for ``u > 0``, red down for ``u < 0``, full length at ``max_force``) and a
bar at the top right; time and force are printed when ``pygame.font`` works.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.canvas import (
    BODY,
    CLIP_PX,
    DAMPER,
    PREVIEW,
    PULL_DOWN,
    PUSH_UP,
    RIM,
    ROAD,
    ROAD_LEVEL_PX,
    ROAD_STEP_PX,
    SPRING,
    TEXT,
    TYRE,
    V_SCALE,
    VERTICAL_EXAGGERATION,
    WIDTH,
    Canvas,
    draw_arrow,
    draw_spring,
)
from gym_suspension.envs.quarter_config import EnvConfig

MIN_AHEAD = 2.0  # m of road shown ahead of the wheel at least
BEHIND_PX = 150  # wheel position from the left edge (px)
AHEAD_MARGIN_PX = 20  # free space right of the farthest road point (px)

WHEEL_RADIUS = 30  # px (0.3 m)
BODY_W, BODY_H = 130, 50  # px
GAP_RANGE = (80, 140)  # px, axle to body bottom at zero suspension deflection
HUB_HALF_W = 36  # px, half width of the axle beam
ARROW_MAX = 90  # px of the force arrow at |u| = max_force


class SuspensionRenderer(Canvas):
    """Draws a :class:`~gym_suspension.envs.quarter_env.QuarterCarEnv` with pygame (see
    :class:`~gym_suspension.envs.canvas.Canvas` for the two render modes)."""

    caption = "gym_suspension QuarterCar"

    def __init__(self, config: EnvConfig, render_mode: str | None) -> None:
        super().__init__(render_mode)
        self.config = config
        ahead = max(config.preview_distance, MIN_AHEAD)
        self.px_per_m = (WIDTH - BEHIND_PX - AHEAD_MARGIN_PX) / ahead
        self.wheel_x = BEHIND_PX
        # The body bottom reaches the tyre top at the bump stop, |x1| = rattle_space.
        gap = WHEEL_RADIUS + 8 + V_SCALE * config.rattle_space
        self.gap = float(np.clip(gap, *GAP_RANGE))
        # Road samples: screen columns and their time offsets from the wheel (s).
        self._road_x = np.arange(0, WIDTH + ROAD_STEP_PX, ROAD_STEP_PX, dtype=float)
        self._road_dt = (self._road_x - self.wheel_x) / self.px_per_m / config.speed
        if config.obs_mode == "preview":
            offsets = np.asarray(config.preview_offsets, dtype=float)
            self._preview_dt = offsets
            self._preview_x = self.wheel_x + offsets * config.speed * self.px_per_m
        else:
            self._preview_dt = None
            self._preview_x = None

    # ----- drawing -------------------------------------------------------------------------
    def draw(self, env: Any) -> npt.NDArray[np.uint8] | None:
        pg = self._pg
        self._ensure_surfaces()
        surf = self.surf
        x = env.state
        t = float(env.time)
        road = env.road
        force = float(env.last_force)
        max_force = self.config.max_force

        heights = np.asarray(road.height(t + self._road_dt), dtype=float)
        ref = float(np.mean(heights))

        def to_y(h: Any) -> Any:
            return np.clip(ROAD_LEVEL_PX - V_SCALE * (np.asarray(h) - ref), -CLIP_PX, CLIP_PX)

        self._draw_ground(surf, self._road_x, to_y(heights))

        if self._preview_dt is not None:
            preview_y = to_y(road.height(t + self._preview_dt))
            for px, py in zip(self._preview_x.tolist(), preview_y.tolist(), strict=True):
                pg.draw.circle(surf, PREVIEW, (px, py), 4)
                pg.draw.circle(surf, ROAD, (px, py), 4, 1)

        # Wheel centre: road under the wheel + tyre deflection, one radius up.
        wx = self.wheel_x
        road_w = float(road.height(t))
        wy = float(to_y(road_w + x[1])) - WHEEL_RADIUS
        # Body bottom: axle + suspension deflection + nominal gap.
        body_bottom = float(np.clip(wy - self.gap - V_SCALE * x[0], -CLIP_PX, CLIP_PX))
        body_top = body_bottom - BODY_H

        pg.draw.circle(surf, TYRE, (wx, wy), WHEEL_RADIUS)
        pg.draw.circle(surf, RIM, (wx, wy), WHEEL_RADIUS // 2)
        hub = pg.Rect(0, 0, 2 * HUB_HALF_W, 8)
        hub.center = (wx, int(wy))
        pg.draw.rect(surf, SPRING, hub, border_radius=3)  # axle beam (unsprung mass)
        self._draw_spring(surf, wx - 24, hub.top, body_bottom)
        self._draw_damper(surf, wx + 24, hub.top, body_bottom)
        body = pg.Rect(0, 0, BODY_W, BODY_H)
        body.midbottom = (wx, int(body_bottom))
        pg.draw.rect(surf, BODY, body, border_radius=6)
        pg.draw.rect(surf, TEXT, body, 2, border_radius=6)

        # Actuator force on the body, right of the car: up for u > 0, down for u < 0.
        ratio = float(np.clip(force / max_force, -1.0, 1.0))
        self._draw_arrow(surf, wx + BODY_W // 2 + 25, (body_top + body_bottom) / 2, ratio)
        self._draw_readout(surf, t, force, ratio)
        return self._frame(env)

    def _draw_spring(self, surf: Any, cx: float, y_low: float, y_high: float) -> None:
        draw_spring(self._pg, surf, cx, y_low, y_high)

    def _draw_damper(self, surf: Any, cx: float, y_low: float, y_high: float) -> None:
        """Cylinder on the axle, rigid piston rod hanging from the body."""
        pg = self._pg
        height = int(
            min(0.5 * self.gap, max(8.0, 0.7 * (y_low - y_high)))
        )  # shrinks near bump stop
        cylinder = pg.Rect(0, 0, 18, height)
        cylinder.midbottom = (int(cx), int(y_low))
        pg.draw.rect(surf, RIM, cylinder)
        pg.draw.rect(surf, DAMPER, cylinder, 2)
        piston_y = min(max(y_high + 0.6 * self.gap, cylinder.top + 3), cylinder.bottom - 4)
        pg.draw.line(surf, SPRING, (cx, y_high), (cx, piston_y), 3)
        pg.draw.line(surf, SPRING, (cx - 7, piston_y), (cx + 7, piston_y), 3)

    def _draw_arrow(self, surf: Any, cx: float, cy: float, ratio: float) -> None:
        draw_arrow(self._pg, surf, cx, cy, ratio, ARROW_MAX)

    def _draw_readout(self, surf: Any, t: float, force: float, ratio: float) -> None:
        pg = self._pg
        # Force bar: centre line at zero, full width at max_force.
        bar = pg.Rect(WIDTH - 170, 12, 150, 12)
        pg.draw.rect(surf, (255, 255, 255), bar)
        fill = int(round(abs(ratio) * bar.width / 2))
        if fill:
            colour = PUSH_UP if ratio > 0 else PULL_DOWN
            left = bar.centerx if ratio > 0 else bar.centerx - fill
            pg.draw.rect(surf, colour, pg.Rect(left, bar.top, fill, bar.height))
        pg.draw.rect(surf, TEXT, bar, 1)
        pg.draw.line(surf, TEXT, (bar.centerx, bar.top - 3), (bar.centerx, bar.bottom + 2), 1)
        if self.font is None:
            return
        lines = (
            f"t = {t:6.2f} s",
            f"u = {force:+7.0f} N",
            f"vertical x{VERTICAL_EXAGGERATION:g}",
        )
        try:
            for i, line in enumerate(lines):
                surf.blit(self.font.render(line, True, TEXT), (10, 10 + 18 * i))
        except pg.error:  # font module shut down elsewhere: stop drawing text
            self.font = None
