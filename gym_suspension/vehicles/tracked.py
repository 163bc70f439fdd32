"""The tracked vehicle in the pitch plane (hull heave and pitch on N road-wheel stations).

Hull heave ``z`` (m, up +) and pitch ``theta`` (rad, nose up +) at the centre of gravity;
station ``j`` (1 the front) at ``x_j`` from the CG, strictly decreasing, carries the lumped
road wheels of both sides (mass ``mu_j``) through a suspension ``ks_j, bs_j`` and an
actuator, on a "tyre" ``kt_j, bt_j`` (the road wheel and track pad compliance). Absolute
coordinates from static equilibrium::

    q = [z, theta, z_u1 .. z_uN],    x = [q; dq/dt]   (n = 2 (N + 2))
    s_j = z + x_j theta - z_uj,      t_j = z_uj - r_j

    ms z''      = sum_j (u_j - F_j)
    iy theta''  = sum_j x_j (u_j - F_j)
    mu_j z_uj'' = F_j - u_j - kt_j t_j - bt_j (z_uj' - p_j)

with ``F_j = ks_j s_j + bs_j s_j'``. Actuators and contacts ``station_1 .. station_N``, all
on track 0, contact j ``x_1 - x_j`` metres behind the front one. Outputs ``heave_acc``,
``pitch_acc``, ``susp_defl_1..N``, ``tire_defl_1..N``. With N > 2 stations the hull is
statically indeterminate: the static tyre loads are the elastic solution of ``K q = g``.
A single station cannot hold the pitch (the hull would rotate freely about it), so
:func:`tracked_vehicle` needs N >= 2; :func:`tracked_mechanics` builds any N >= 1.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.validation import real_number
from gym_suspension.vehicles.description import LinearVehicle
from gym_suspension.vehicles.mechanics import (
    MechanicalModel,
    ParameterSet,
    Station,
    assemble,
    build_vehicle,
    validate_fields,
)
from gym_suspension.vehicles.quarter_params import QuarterCarParams

FloatArray = npt.NDArray[np.float64]

_TABLE2 = QuarterCarParams()
"""The paper's Table 2 quarter car: one road wheel station of one side."""
HULL_LENGTH = 5.5
"""Length of the uniform hull box whose pitch inertia is the default ``iy`` (m)."""
HULL_HEIGHT = 2.0
"""Height of that box (m)."""
DEFAULT_STATIONS = (1.875, 1.125, 0.375, -0.375, -1.125, -1.875)
"""Six stations 0.75 m apart, symmetric about the CG (m, front first)."""
_DEFAULT_MS = 2 * len(DEFAULT_STATIONS) * _TABLE2.ms

PER_STATION = ("mu", "ks", "bs", "kt", "bt")
"""Fields given as a number (every station) or one value per station."""
_POSITIVE = ("mu", "ks", "kt")


def _station_positions(value: Any) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(
            "TrackedVehicleParams.stations must be a sequence of road-wheel x positions (m), "
            f"got {type(value).__name__} {value!r}"
        )
    xs = tuple(real_number(f"TrackedVehicleParams.stations[{j}]", x) for j, x in enumerate(value))
    if len(xs) < 1:
        raise ValueError(
            "TrackedVehicleParams.stations must hold at least 1 station x position, got ()"
        )
    if any(x1 <= x2 for x1, x2 in zip(xs, xs[1:], strict=False)):
        raise ValueError(
            "TrackedVehicleParams.stations must be strictly decreasing (front first, x from "
            f"the CG, front positive), got {xs}"
        )
    return xs


def _per_station(name: str, value: Any, n: int) -> float | tuple[float, ...]:
    low_strict = name in _POSITIVE
    label = f"TrackedVehicleParams.{name}"
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return real_number(label, value, low=0.0, strict=low_strict)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(
            f"{label} must be a number or a sequence of one per station, "
            f"got {type(value).__name__} {value!r}"
        )
    if len(value) != n:
        raise ValueError(
            f"{label} must be a number or one value per station ({n} stations), "
            f"got {len(value)} values"
        )
    return tuple(
        real_number(f"{label}[{j}]", v, low=0.0, strict=low_strict) for j, v in enumerate(value)
    )


@dataclass(frozen=True)
class TrackedVehicleParams(ParameterSet):
    """Parameters of the pitch-plane tracked vehicle, SI.

    Each station lumps the two sides of the vehicle. Defaults: every station is the
    paper's Table 2 quarter car per side (ms 972.2 kg, mu 113.6 kg, ks 42719.6 N/m,
    kt 101115 N/m, bs 1095 N s/m, bt 14.6 N s/m) doubled for the two sides, so
    ``mu = 227.2 kg``, ``ks = 85439.2 N/m``, ``kt = 202230 N/m``, ``bs = 2190 N s/m``,
    ``bt = 29.2 N s/m``; the hull carries 12 such quarter-car bodies, ``ms = 12 * 972.2 =
    11666.4 kg`` (6 stations x 2 sides). Six stations 0.75 m apart, symmetric about the
    CG (``x = 1.875 .. -1.875 m``, a 3.75 m track contact length); the pitch inertia is a
    uniform box 5.5 m long and 2.0 m high, ``iy = ms (L^2 + H^2) / 12 = 33297.85 kg m^2``.
    Each station then has the quarter car's body mode (0.88 Hz heave).

    Parameters
    ----------
    ms : float
        Hull (sprung) mass, kg, > 0.
    iy : float
        Hull pitch moment of inertia about its CG, kg m^2, > 0.
    stations : tuple of float
        Road-wheel station x positions from the CG, m, front first, strictly decreasing,
        at least one.
    mu : float or tuple of float
        Unsprung mass per station (both sides), kg, > 0; a number for every station or
        one per station (likewise below).
    ks : float or tuple of float
        Suspension stiffness per station, N/m, > 0.
    bs : float or tuple of float
        Suspension damping per station, N s/m, >= 0.
    kt : float or tuple of float
        Road-wheel (track) stiffness per station, N/m, > 0.
    bt : float or tuple of float
        Road-wheel (track) damping per station, N s/m, >= 0.
    """

    ms: float = _DEFAULT_MS
    iy: float = _DEFAULT_MS * (HULL_LENGTH**2 + HULL_HEIGHT**2) / 12.0
    stations: tuple[float, ...] = DEFAULT_STATIONS
    mu: float | tuple[float, ...] = 2 * _TABLE2.mu
    ks: float | tuple[float, ...] = 2 * _TABLE2.ks
    bs: float | tuple[float, ...] = 2 * _TABLE2.bs
    kt: float | tuple[float, ...] = 2 * _TABLE2.kt
    bt: float | tuple[float, ...] = 2 * _TABLE2.bt

    def __post_init__(self) -> None:
        validate_fields(self, ("ms", "iy"))
        xs = _station_positions(self.stations)
        object.__setattr__(self, "stations", xs)
        for name in PER_STATION:
            object.__setattr__(self, name, _per_station(name, getattr(self, name), len(xs)))

    @property
    def n_stations(self) -> int:
        return len(self.stations)

    def per_station(self, name: str) -> FloatArray:
        """(N,) values of ``name`` (one of :data:`PER_STATION`) at every station."""
        if name not in PER_STATION:
            raise ValueError(f"name must be one of {PER_STATION}, got {name!r}")
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (self.n_stations,))


def tracked_mechanics(params: TrackedVehicleParams | None = None) -> MechanicalModel:
    """The second-order model ``M q'' + Cd q' + K q = ...`` of the tracked vehicle (N >= 1)."""
    p = TrackedVehicleParams() if params is None else params
    if not isinstance(p, TrackedVehicleParams):
        raise TypeError(f"params must be a TrackedVehicleParams, got {params!r}")
    values = zip(*(p.per_station(name) for name in PER_STATION), strict=True)
    x_front = p.stations[0]
    stations = [
        Station(f"station_{j}", str(j), x, 0.0, mu, ks, bs, kt, bt, 0, x_front - x)
        for j, (x, (mu, ks, bs, kt, bt)) in enumerate(zip(p.stations, values, strict=True), start=1)
    ]
    return assemble(p.ms, p.iy, stations)


def tracked_vehicle(params: TrackedVehicleParams | None = None) -> LinearVehicle:
    """The tracked vehicle of ``params`` (default :class:`TrackedVehicleParams`).

    Raises ValueError for a single station (the hull would pitch freely about it) or a
    CG outside the stations' support (a static tyre load <= 0).
    """
    p = TrackedVehicleParams() if params is None else params
    return build_vehicle("tracked", tracked_mechanics(p), p)
