"""Pygame rendering of the vehicle family (quarter car, half car, full car, tracked vehicle).

Everything is read from the vehicle's :class:`~gym_suspension.vehicles.LinearVehicle`
description, for any vehicle in absolute coordinates (states ``heave``, ``pitch``, and
``roll`` when it has two tracks) or, like the quarter car, one station in deflection
coordinates (``susp_defl``, ``tire_defl``: the body and the wheel add the road under the
contact):

- each actuator's lever arms ``x_i`` (pitch) and ``y_i`` (roll) and its wheel state are the
  coefficients of ``actuator_velocity`` (the body point's velocity minus the wheel's);
- contact ``i`` rides track ``track_i`` at ``offset_i`` behind the front contact, so its road
  is the front road of its track ``offset_i / speed`` seconds earlier.

The frame is ``WIDTH x HEIGHT = 600 x 400`` pixels, a side view driving to the right. The
body is drawn to scale horizontally (it spans the stations plus an overhang of
``max(0.5 m, 0.2 x station span)`` at each end, fitted to the view) and every vertical
displacement (road, wheel, body point ``z + x_i theta + y_i phi``) ``VERTICAL_EXAGGERATION
= 10`` times larger (:mod:`gym_suspension.envs.canvas`): 1 cm = 10 px. The
pitch is thus exaggerated too: the body is the parallelogram through its attachment points. The road
under the view is the vehicle's own track at the same horizontal scale, moving left as the
vehicle drives; the view follows the mean road height of the window. Each station shows its
wheel (radius 0.3 m, smaller if stations are close) with its bottom at ``to_y(z_u)`` (the
tyre deflection is the overlap with the road), the suspension spring from the wheel to the
body, and its actuator force as an arrow from the body's mid-line (green up for ``u > 0``,
red down for ``u < 0``, full length at that actuator's ``max_force``).

Two-track vehicles (the full car): the side view shows track 0 (the left wheels, body
heights on the left side ``y_i > 0``), and each axle (contacts of equal offset) gets a small
panel at the right, seen from behind (vehicle left on screen left): its road heights under
the left and right wheels, both wheels, their springs and force arrows, and the body
section rolled (vertical exaggeration ``INSET_EXAGGERATION = 5``). So every actuator has an
arrow, the left ones twice. The preview points of ``obs_mode="preview"`` lie mostly beyond
the window at the car's scale and are not marked. Time and forces are printed when
``pygame.font`` works.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.canvas import (
    BODY,
    CLIP_PX,
    GROUND,
    HEIGHT,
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
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.vehicles.description import LinearVehicle

WHEEL_RADIUS_M = 0.3  # m
MAX_WHEEL_PX = 34  # px
BODY_H = 46  # px
GAP_RANGE = (70, 130)  # px, wheel centre to body bottom at zero suspension deflection
ARROW_MAX = 80  # px at |u| = max_force
SIDE_WIDTH_ONE_TRACK = 400  # px of body length in the side view of a one-track vehicle
SIDE_WIDTH_TWO_TRACKS = 330  # px, leaving the right column for the axle panels
PANEL_W, PANEL_H = 190, 150  # px of one axle panel
PANEL_X = WIDTH - PANEL_W - 8
INSET_EXAGGERATION = 5.0
INSET_V_SCALE = 100.0 * INSET_EXAGGERATION  # px/m of vertical displacement in the panels
INSET_WHEEL = (14, 26)  # px, width and height of a wheel seen from behind
INSET_GAP = 60  # px, wheel centre to body bottom
INSET_BODY_H = 18  # px
INSET_ARROW = 30  # px
PANEL_BG = (248, 250, 252)
PANEL_EDGE = (120, 130, 140)


class VehicleGeometry:
    """Where the drawing reads each station from the state (indices and lever arms)."""

    def __init__(self, vehicle: LinearVehicle) -> None:
        states = vehicle.states
        self.relative = "heave" not in states
        """The states are deflections (the quarter car's ``susp_defl``, ``tire_defl``), not
        displacements: body and wheel heights add the road under the contact."""
        if self.relative:
            self._read_deflections(vehicle)
            return
        if "pitch" not in states:
            raise ValueError(
                f"the {vehicle.name} vehicle has no 'pitch' state: the vehicle renderer draws "
                "a body in heave and pitch (and roll), or one station in deflections"
            )
        self.heave = states.index("heave")
        self.pitch = states.index("pitch")
        self.roll = states.index("roll") if "roll" in states else None
        V = vehicle.actuator_velocity
        m = vehicle.n_inputs
        contact_names = [c.name for c in vehicle.contacts]
        self.lever_x = np.empty(m)
        self.lever_y = np.zeros(m)
        self.wheel = np.empty(m, dtype=np.intp)
        self.contact = np.empty(m, dtype=np.intp)
        for i, name in enumerate(vehicle.inputs):
            self.lever_x[i] = V[i, states.index("pitch_rate")]
            if self.roll is not None:
                self.lever_y[i] = V[i, states.index("roll_rate")]
            (wheel_vel,) = np.flatnonzero(np.isclose(V[i], -1.0))
            self.wheel[i] = states.index(states[wheel_vel].removesuffix("_vel"))
            self.contact[i] = contact_names.index(name) if name in contact_names else i
        self.track = vehicle.tracks[self.contact]
        self.offset = vehicle.offsets[self.contact]
        self.n_tracks = vehicle.n_tracks

    def _read_deflections(self, vehicle: LinearVehicle) -> None:
        """One station whose states hold the suspension and tyre deflections."""
        states = vehicle.states
        if vehicle.n_inputs != 1 or not {"susp_defl", "tire_defl"} <= set(states):
            raise ValueError(
                f"the {vehicle.name} vehicle has no 'heave' state and is not one station with "
                "'susp_defl' and 'tire_defl' states: the vehicle renderer cannot place it"
            )
        self.susp = states.index("susp_defl")
        self.tire = states.index("tire_defl")
        self.heave = self.pitch = self.roll = None
        self.lever_x, self.lever_y = np.zeros(1), np.zeros(1)
        self.contact = np.zeros(1, dtype=np.intp)
        self.track = vehicle.tracks[self.contact]
        self.offset = vehicle.offsets[self.contact]
        self.n_tracks = vehicle.n_tracks


class VehicleRenderer(Canvas):
    """Draws a :class:`~gym_suspension.envs.env.VehicleEnv` with pygame (see
    :class:`~gym_suspension.envs.canvas.Canvas` for the two render modes)."""

    def __init__(
        self, config: VehicleConfig, vehicle: LinearVehicle, render_mode: str | None
    ) -> None:
        super().__init__(render_mode)
        self.name = vehicle.name
        self.caption = f"gym_suspension {vehicle.name} vehicle"
        self.speed = float(config.speed)
        self.max_forces = np.broadcast_to(
            np.asarray(config.max_forces, dtype=float), (vehicle.n_inputs,)
        ).copy()
        g = self.geometry = VehicleGeometry(vehicle)
        span = float(np.ptp(g.lever_x))
        self.overhang = max(0.5, 0.2 * span)
        body_m = span + 2 * self.overhang
        two = g.n_tracks > 1
        self.px_per_m = (SIDE_WIDTH_TWO_TRACKS if two else SIDE_WIDTH_ONE_TRACK) / body_m
        left_px = 25 if two else (WIDTH - SIDE_WIDTH_ONE_TRACK) / 2
        # CG column: the rear end of the body at left_px.
        self.cg_x = left_px + (self.overhang - float(g.lever_x.min())) * self.px_per_m
        self.side = np.flatnonzero(g.track == 0)  # actuators drawn in the side view
        gaps = np.diff(np.unique(g.lever_x[self.side])) * self.px_per_m
        min_gap = float(gaps.min()) if gaps.size else np.inf
        self.wheel_r = int(min(WHEEL_RADIUS_M * self.px_per_m, 0.45 * min_gap, MAX_WHEEL_PX))
        # The body bottom meets the tyre top at the bump stop.
        self.gap = float(np.clip(self.wheel_r + 8 + V_SCALE * config.rattle_space, *GAP_RANGE))
        self.station_x = self.cg_x + g.lever_x * self.px_per_m  # screen column per actuator
        # Road samples: screen columns and their time offsets from the front contact (s).
        self._road_x = np.arange(0, WIDTH + ROAD_STEP_PX, ROAD_STEP_PX, dtype=float)
        x_front = float(g.lever_x[np.argmin(g.offset)])
        self._road_dt = ((self._road_x - self.cg_x) / self.px_per_m - x_front) / self.speed
        # Axle panels (two-track vehicles): actuators of equal offset, left first.
        self.axles: list[npt.NDArray[np.intp]] = []
        if two:
            for off in np.unique(np.round(g.offset, 9)):
                members = np.flatnonzero(np.isclose(g.offset, off))
                self.axles.append(members[np.argsort(-g.lever_y[members])])
            self.axles = self.axles[: int((HEIGHT - 20) // (PANEL_H + 8))]
            half_track = float(np.max(np.abs(g.lever_y))) or 0.5
            self.inset_px_per_m = (PANEL_W - 50) / (2 * half_track)

    def _load_fonts(self) -> None:
        super()._load_fonts()
        self.small_font = self._pg.font.Font(None, 16)

    def _drop_fonts(self) -> None:
        super()._drop_fonts()
        self.small_font: Any = None

    # ----- geometry --------------------------------------------------------------------------
    def body_heights(self, x: npt.ArrayLike, under: Any = 0.0) -> npt.NDArray[np.float64]:
        """(m,) heights (m) of the body points above the actuators: ``z + x_i theta + y_i phi``
        (for deflection states, ``susp_defl + tire_defl`` plus the road ``under`` the wheel)."""
        g = self.geometry
        x = np.asarray(x, dtype=float)
        if g.relative:
            return np.atleast_1d(x[g.susp] + x[g.tire] + np.asarray(under, dtype=float))
        h = x[g.heave] + g.lever_x * x[g.pitch]
        if g.roll is not None:
            h = h + g.lever_y * x[g.roll]
        return h

    def wheel_heights(self, x: npt.ArrayLike, under: Any = 0.0) -> npt.NDArray[np.float64]:
        """(m,) heights (m) of the wheel centres' rest positions, as :meth:`body_heights`."""
        g = self.geometry
        x = np.asarray(x, dtype=float)
        if g.relative:
            return np.atleast_1d(x[g.tire] + np.asarray(under, dtype=float))
        return x[g.wheel]

    def road_under(self, road: Any, t: float) -> npt.NDArray[np.float64]:
        """(m,) road heights (m) under each actuator's contact at time ``t``."""
        g = self.geometry
        return np.array([float(road.height(t - g.offset[i] / self.speed, int(g.track[i])))
                         for i in range(g.offset.size)])  # fmt: skip

    # ----- drawing -------------------------------------------------------------------------
    def draw(self, env: Any) -> npt.NDArray[np.uint8] | None:
        pg = self._pg
        self._ensure_surfaces()
        surf = self.surf
        g = self.geometry
        x = np.asarray(env.state, dtype=float)
        t = float(env.time)
        road = env.road
        forces = np.asarray(env.last_force, dtype=float).reshape(-1)
        ratios = np.clip(forces / self.max_forces, -1.0, 1.0)
        heights = np.asarray(road.height(t + self._road_dt, 0), dtype=float)
        ref = float(np.mean(heights))

        def to_y(h: Any) -> Any:
            return np.clip(ROAD_LEVEL_PX - V_SCALE * (np.asarray(h) - ref), -CLIP_PX, CLIP_PX)

        self._draw_ground(surf, self._road_x, to_y(heights))

        # Body bottom at column X: the line through the side's attachment points.
        side = self.side
        under = self.road_under(road, t) if g.relative else 0.0
        body = self.body_heights(x, under)
        wheel_y = to_y(self.wheel_heights(x, under)) - self.wheel_r  # wheel centres
        bottom = np.clip(to_y(body) - self.wheel_r - self.gap, -CLIP_PX, CLIP_PX)
        sx = self.station_x[side]
        if side.size > 1:
            slope, intercept = np.polyfit(sx, bottom[side], 1)
        else:
            slope, intercept = 0.0, float(bottom[side][0])
        rear_x = self.cg_x + (g.lever_x.min() - self.overhang) * self.px_per_m
        front_x = self.cg_x + (g.lever_x.max() + self.overhang) * self.px_per_m
        rear_b, front_b = (slope * rear_x + intercept, slope * front_x + intercept)

        for i in side:
            cx, wy = float(self.station_x[i]), float(wheel_y[i])
            pg.draw.circle(surf, TYRE, (cx, wy), self.wheel_r)
            pg.draw.circle(surf, RIM, (cx, wy), max(2, self.wheel_r // 2))
            pg.draw.circle(surf, SPRING, (cx, wy), 3)
            half_width = max(4.0, self.wheel_r / 3)
            draw_spring(pg, surf, cx, wy - self.wheel_r, float(bottom[i]), half_width=half_width)
        outline = [
            (rear_x, rear_b),
            (front_x, front_b),
            (front_x, front_b - BODY_H),
            (rear_x, rear_b - BODY_H),
        ]
        pg.draw.polygon(surf, BODY, outline)
        pg.draw.polygon(surf, TEXT, outline, 2)
        for i in side:
            cx = float(self.station_x[i])
            draw_arrow(pg, surf, cx, slope * cx + intercept - BODY_H / 2, float(ratios[i]),
                       ARROW_MAX)  # fmt: skip

        for n, members in enumerate(self.axles):
            self._draw_axle(surf, n, members, x, body, t, road, ratios)
        self._draw_readout(surf, t, forces)
        return self._frame(env)

    def _draw_axle(
        self,
        surf: Any,
        n: int,
        members: npt.NDArray[np.intp],
        x: npt.NDArray[np.float64],
        body: npt.NDArray[np.float64],
        t: float,
        road: Any,
        ratios: npt.NDArray[np.float64],
    ) -> None:
        """Panel ``n``: the axle of ``members`` seen from behind (vehicle left on the left)."""
        pg = self._pg
        g = self.geometry
        panel = pg.Rect(PANEL_X, 8 + n * (PANEL_H + 8), PANEL_W, PANEL_H)
        pg.draw.rect(surf, PANEL_BG, panel)
        old_clip = surf.get_clip()
        surf.set_clip(panel)
        cx = panel.centerx
        level = panel.bottom - 18
        r = np.array([road.height(t - g.offset[i] / self.speed, int(g.track[i])) for i in members])
        ref = float(np.mean(r))

        def to_y(h: Any) -> Any:
            return np.clip(level - INSET_V_SCALE * (np.asarray(h) - ref), -CLIP_PX, CLIP_PX)

        lat = cx - g.lever_y[members] * self.inset_px_per_m  # left (y > 0) on screen left
        order = np.argsort(lat)
        self._draw_axle_road(surf, panel, lat[order], to_y(r[order]))
        _, wh = INSET_WHEEL
        bottoms = to_y(body[members]) - wh / 2 - INSET_GAP
        if members.size > 1:
            slope, intercept = np.polyfit(lat, bottoms, 1)
        else:
            slope, intercept = 0.0, float(bottoms[0])
        self._draw_axle_wheels(surf, members, lat, bottoms, x, to_y)
        self._draw_axle_body(surf, cx, members, lat, slope, intercept, ratios)
        self._draw_axle_label(surf, panel, level, members)
        surf.set_clip(old_clip)
        pg.draw.rect(surf, PANEL_EDGE, panel, 1)

    def _draw_axle_road(self, surf: Any, panel: Any, lx: Any, ry: Any) -> None:
        """The panel's road: level beyond each wheel, straight between them (left to right)."""
        pg = self._pg
        road_pts = [(panel.left, ry[0]), *zip(lx.tolist(), ry.tolist(), strict=True),
                    (panel.right, ry[-1])]  # fmt: skip
        pg.draw.polygon(surf, GROUND, [*road_pts, (panel.right, panel.bottom),
                                       (panel.left, panel.bottom)])  # fmt: skip
        pg.draw.lines(surf, ROAD, False, road_pts, 3)

    def _draw_axle_wheels(
        self,
        surf: Any,
        members: npt.NDArray[np.intp],
        lat: Any,
        bottoms: Any,
        x: npt.NDArray[np.float64],
        to_y: Callable[[Any], Any],
    ) -> None:
        """The axle's wheels seen from behind and their springs up to the body bottom."""
        pg = self._pg
        g = self.geometry
        ww, wh = INSET_WHEEL
        for j, i in enumerate(members):
            wx = float(lat[j])
            wy = float(to_y(x[g.wheel[i]])) - wh / 2
            draw_spring(pg, surf, wx, wy - wh / 2, float(bottoms[j]), half_width=5.0)
            wheel = pg.Rect(0, 0, ww, wh)
            wheel.center = (int(round(wx)), int(round(wy)))
            pg.draw.rect(surf, TYRE, wheel, border_radius=4)

    def _draw_axle_body(
        self,
        surf: Any,
        cx: float,
        members: npt.NDArray[np.intp],
        lat: Any,
        slope: float,
        intercept: float,
        ratios: npt.NDArray[np.float64],
    ) -> None:
        """The body section rolled along the line ``slope * x + intercept``, and its arrows."""
        pg = self._pg
        half_w = (float(np.ptp(lat)) if members.size > 1 else 60.0) / 2 + 22
        xl, xr = cx - half_w, cx + half_w
        outline = [
            (xl, slope * xl + intercept),
            (xr, slope * xr + intercept),
            (xr, slope * xr + intercept - INSET_BODY_H),
            (xl, slope * xl + intercept - INSET_BODY_H),
        ]
        pg.draw.polygon(surf, BODY, outline)
        pg.draw.polygon(surf, TEXT, outline, 2)
        for j, i in enumerate(members):
            wx = float(lat[j])
            y_mid = slope * wx + intercept - INSET_BODY_H / 2
            draw_arrow(pg, surf, wx, y_mid, float(ratios[i]), INSET_ARROW, width=4)

    def _draw_axle_label(
        self, surf: Any, panel: Any, level: float, members: npt.NDArray[np.intp]
    ) -> None:
        """The panel's title (front or rear axle) and its L and R marks, when fonts work."""
        pg = self._pg
        g = self.geometry
        if self.small_font is not None:
            label = "front" if g.offset[members[0]] == g.offset.min() else "rear"
            try:
                text = f"{label} axle from behind (x{INSET_EXAGGERATION:g})"
                surf.blit(self.small_font.render(text, True, TEXT), (panel.left + 5, panel.top + 4))
                surf.blit(self.small_font.render("L", True, TEXT), (panel.left + 5, level - 14))
                surf.blit(self.small_font.render("R", True, TEXT), (panel.right - 12, level - 14))
            except pg.error:
                self.small_font = None

    def _draw_readout(self, surf: Any, t: float, forces: npt.NDArray[np.float64]) -> None:
        if self.font is None:
            return
        kn = " ".join(f"{f / 1000:+.2f}" for f in forces)
        lines = (
            f"t = {t:6.2f} s",
            f"u = [{kn}] kN",
            f"vertical x{VERTICAL_EXAGGERATION:g}",
        )
        try:
            for i, line in enumerate(lines):
                surf.blit(self.font.render(line, True, TEXT), (10, 10 + 18 * i))
        except self._pg.error:  # font module shut down elsewhere: stop drawing text
            self.font = self.small_font = None
