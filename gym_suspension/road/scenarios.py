"""Road scenarios: events (bumps, potholes, kerbs, ramps, sines, chirps) and measured profiles.

A scenario is a height profile ``z(s)`` (m) along the distance ``s`` (m) that the front
contact has driven from the start of the episode, the same on every track unless given per
track. It is a sum of :class:`Piece` s, each zero outside ``[start, end)`` and inside it

    z(s) = c0 + c1 (s - start) + a cos(k (s - start)) + b sin(k (s - start)),

so every event here is exact in closed form: a ramp or a measured profile is linear between
knots, a bump is one period of ``1 - cos``, a sine whole periods of a sine. A piece's value
at ``start`` (and at ``end``) is a jump of the road from (to) zero; adjacent pieces of a
continuous profile cancel their jumps. At constant speed a piece is a function of time of
the same form, which :mod:`gym_suspension.physics.profile_inputs` integrates through each
step exactly.

Events (``at``: distance of the event's start, m):

- :func:`bump`: ``height/2 (1 - cos(2 pi (s - at) / length))`` on ``[at, at + length]``;
- :func:`pothole`: ``depth`` down over ``length``, with linear edges of ``edge`` m;
- :func:`step`: a kerb, the road jumps by ``height`` at ``at`` and stays;
- :func:`ramp`: the road rises by ``height`` linearly over ``length`` and stays;
- :func:`sine`: ``amplitude sin(2 pi (s - at) / wavelength)`` for ``cycles`` whole periods;
- :func:`chirp`: a sine whose wavelength goes from ``start_wavelength`` to
  ``end_wavelength`` over ``length`` (linear in wavenumber), as the polyline through
  ``points_per_wavelength`` knots per shortest wavelength (that polyline is the road);
- :func:`speed_bump`: a round-top road hump of 75 mm over 3.7 m (UK road humps are 25 to
  100 mm high and at least 0.9 m long; 75 mm, 3.7 m is the common round-top hump);
- :func:`measured`: samples ``(distance, height)``, linear between them (the profile is the
  piecewise-linear interpolation of the samples; no smoothing, no resampling), zero before
  the first sample, the last height held after the last one.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

SPEED_BUMP = {"height": 0.075, "length": 3.7}
"""The round-top road hump of :func:`speed_bump` (m)."""


@dataclass(frozen=True)
class Piece:
    """``z(s) = c0 + c1 (s - start) + a cos(k (s - start)) + b sin(k (s - start))`` on
    ``[start, end)`` (m), zero elsewhere; ``end`` may be ``inf``."""

    start: float
    end: float
    c0: float = 0.0
    c1: float = 0.0
    a: float = 0.0
    b: float = 0.0
    k: float = 0.0

    def __post_init__(self) -> None:
        values = (self.start, self.c0, self.c1, self.a, self.b, self.k)
        if not all(math.isfinite(v) for v in values) or math.isnan(self.end):
            raise ValueError(f"a road piece needs finite coefficients, got {self!r}")
        if not self.end > self.start:
            raise ValueError(f"a road piece needs end > start, got {self.start} to {self.end}")
        if self.end == math.inf and (self.c1 or self.a or self.b):
            raise ValueError("a road piece without an end must be constant (c0 only)")

    def _local(self, s: npt.ArrayLike, left: bool) -> tuple[npt.NDArray[np.bool_], FloatArray]:
        """Where ``s`` is on the piece (``[start, end)``, or ``(start, end]`` with ``left``)
        and the distance into it there (0 elsewhere)."""
        s = np.asarray(s, dtype=float)
        inside = (s > self.start) & (s <= self.end) if left else (s >= self.start) & (s < self.end)
        return inside, np.where(inside, s - self.start, 0.0)

    def value(self, s: npt.ArrayLike, left: bool = False) -> FloatArray:
        """``z`` at distances ``s``; with ``left`` the limit from below (``(start, end]``)."""
        inside, u = self._local(s, left)
        z = self.c0 + self.c1 * u + self.a * np.cos(self.k * u) + self.b * np.sin(self.k * u)
        return np.where(inside, z, 0.0)

    def slope(self, s: npt.ArrayLike, left: bool = False) -> FloatArray:
        """``dz/ds`` at distances ``s`` (the same limits as :meth:`value`)."""
        inside, u = self._local(s, left)
        dz = self.c1 + self.k * (self.b * np.cos(self.k * u) - self.a * np.sin(self.k * u))
        return np.where(inside, dz, 0.0)

    @property
    def end_value(self) -> float:
        """``z`` just before ``end`` (0 for a piece without an end)."""
        if self.end == math.inf:
            return 0.0
        u = self.end - self.start
        return float(self.c0 + self.c1 * u + self.a * math.cos(self.k * u)
                     + self.b * math.sin(self.k * u))  # fmt: skip

    @property
    def start_value(self) -> float:
        return float(self.c0 + self.a)

    def bound(self) -> float:
        """An upper bound of ``|z|`` on the piece."""
        length = 0.0 if self.end == math.inf else self.end - self.start
        return abs(self.c0) + abs(self.c1) * length + math.hypot(self.a, self.b)


@dataclass(frozen=True)
class Scenario:
    """A road profile: the sum of ``pieces`` (see the module docstring), and its name."""

    pieces: tuple[Piece, ...]
    name: str = "scenario"

    def __add__(self, other: Scenario) -> Scenario:
        if not isinstance(other, Scenario):
            return NotImplemented
        return Scenario(self.pieces + other.pieces, f"{self.name}+{other.name}")

    def height(self, s: npt.ArrayLike, left: bool = False) -> FloatArray:
        """Road height (m) at distances ``s`` (m)."""
        s = np.asarray(s, dtype=float)
        return sum((p.value(s, left) for p in self.pieces), np.zeros(s.shape))

    def slope(self, s: npt.ArrayLike, left: bool = False) -> FloatArray:
        """``dz/ds`` at distances ``s``; the road velocity is ``speed * slope``."""
        s = np.asarray(s, dtype=float)
        return sum((p.slope(s, left) for p in self.pieces), np.zeros(s.shape))

    def bound(self) -> float:
        """An upper bound of ``|z|`` (m): the largest sum of the bounds of pieces that
        overlap (one piece's where none do)."""
        if not self.pieces:
            return 0.0
        edges = np.unique([e for p in self.pieces for e in (p.start, p.end)])
        cover = np.zeros(edges.size + 1)
        for p in self.pieces:  # each piece's bound on the elementary intervals it covers
            cover[np.searchsorted(edges, p.start)] += p.bound()
            cover[np.searchsorted(edges, p.end)] -= p.bound()
        return float(np.max(np.cumsum(cover)))

    def jumps(self) -> list[tuple[float, float]]:
        """``(distance, step in height)`` of every piece's start and end, merged where they
        cancel (a continuous profile has none)."""
        out: dict[float, float] = {}
        for p in self.pieces:
            out[p.start] = out.get(p.start, 0.0) + p.start_value
            if p.end != math.inf:
                out[p.end] = out.get(p.end, 0.0) - p.end_value
        scale = max((abs(p.start_value) + abs(p.end_value) for p in self.pieces), default=0.0)
        return sorted((s, dz) for s, dz in out.items() if abs(dz) > 1e-12 * max(scale, 1e-300))


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value > 0:
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def bump(height: float = 0.08, length: float = 0.5, at: float = 20.0) -> Scenario:
    """One period of ``height/2 (1 - cos)`` over ``length`` m from ``at`` m (a negative
    ``height`` is a dip)."""
    h, L, s0 = _real("height", height), _positive("length", length), _real("at", at)
    return Scenario((Piece(s0, s0 + L, c0=h / 2, a=-h / 2, k=2 * math.pi / L),), "bump")


def pothole(depth: float = 0.05, length: float = 0.6, at: float = 20.0,
            edge: float = 0.05) -> Scenario:  # fmt: skip
    """``depth`` m down over ``length`` m from ``at``, its two edges linear over ``edge`` m."""
    d, L, s0 = _positive("depth", depth), _positive("length", length), _real("at", at)
    e = _positive("edge", edge)
    if not 2 * e < L:
        raise ValueError(f"edge must be less than half the length, got edge={e} and length={L}")
    return _polyline([s0, s0 + e, s0 + L - e, s0 + L], [0.0, -d, -d, 0.0], "pothole")


def step(height: float = 0.05, at: float = 20.0) -> Scenario:
    """A kerb: the road jumps by ``height`` m at ``at`` m and stays there."""
    h, s0 = _real("height", height), _real("at", at)
    return Scenario((Piece(s0, math.inf, c0=h),), "step")


def ramp(height: float = 0.1, length: float = 2.0, at: float = 20.0) -> Scenario:
    """The road rises by ``height`` m linearly over ``length`` m from ``at``, then stays."""
    h, L, s0 = _real("height", height), _positive("length", length), _real("at", at)
    return Scenario((Piece(s0, s0 + L, c1=h / L), Piece(s0 + L, math.inf, c0=h)), "ramp")


def sine(amplitude: float = 0.02, wavelength: float = 2.0, cycles: int = 5,
         at: float = 20.0) -> Scenario:  # fmt: skip
    """``amplitude sin(2 pi (s - at) / wavelength)`` for ``cycles`` whole periods from ``at``."""
    a, lam, s0 = _real("amplitude", amplitude), _positive("wavelength", wavelength), _real("at", at)
    if isinstance(cycles, bool) or not isinstance(cycles, numbers.Integral) or cycles < 1:
        raise ValueError(f"cycles must be an int >= 1, got {cycles!r}")
    return Scenario((Piece(s0, s0 + cycles * lam, b=a, k=2 * math.pi / lam),), "sine")


def chirp(amplitude: float = 0.02, start_wavelength: float = 10.0, end_wavelength: float = 1.0,
          length: float = 50.0, at: float = 20.0,
          points_per_wavelength: int = 32) -> Scenario:  # fmt: skip
    """A sine from ``start_wavelength`` to ``end_wavelength`` over ``length`` m (its wavenumber
    linear in distance), as the polyline through ``points_per_wavelength`` knots per
    shortest wavelength; it ends at the nearest zero of the phase to keep the road whole."""
    a, s0 = _real("amplitude", amplitude), _real("at", at)
    lam0, lam1 = (
        _positive("start_wavelength", start_wavelength),
        _positive("end_wavelength", end_wavelength),
    )
    L = _positive("length", length)
    if (isinstance(points_per_wavelength, bool)
            or not isinstance(points_per_wavelength, numbers.Integral)
            or points_per_wavelength < 4):  # fmt: skip
        raise ValueError(
            f"points_per_wavelength must be an int >= 4, got {points_per_wavelength!r}"
        )
    k0, k1 = 2 * math.pi / lam0, 2 * math.pi / lam1
    phase_end = (k0 + k1) / 2 * L
    cycles = max(1, round(phase_end / (2 * math.pi)))
    L = 2 * math.pi * cycles * 2 / (k0 + k1)  # whole cycles: the road ends at zero
    n = max(2, math.ceil(L / min(lam0, lam1) * points_per_wavelength))
    u = np.linspace(0.0, L, n + 1)
    phase = k0 * u + (k1 - k0) * u**2 / (2 * L)
    z = a * np.sin(phase)
    z[-1] = 0.0
    return _polyline(list(s0 + u), list(z), "chirp")


def speed_bump(height: float = SPEED_BUMP["height"], length: float = SPEED_BUMP["length"],
               at: float = 20.0) -> Scenario:  # fmt: skip
    """A round-top road hump (:data:`SPEED_BUMP`: 75 mm over 3.7 m), as a :func:`bump`."""
    return Scenario(bump(height, length, at).pieces, "speed_bump")


def _polyline(s: Sequence[float], z: Sequence[float], name: str) -> Scenario:
    """Linear between the knots ``(s, z)``, zero before the first, ``z[-1]`` held after."""
    s_arr, z_arr = np.asarray(s, dtype=float), np.asarray(z, dtype=float)
    slopes = np.diff(z_arr) / np.diff(s_arr)
    pieces = [Piece(float(s_arr[i]), float(s_arr[i + 1]), c0=float(z_arr[i]), c1=float(slopes[i]))
              for i in range(s_arr.size - 1)]  # fmt: skip
    if z_arr[-1] != 0.0:
        pieces.append(Piece(float(s_arr[-1]), math.inf, c0=float(z_arr[-1])))
    return Scenario(tuple(pieces), name)


def measured(distance: npt.ArrayLike, height: npt.ArrayLike, name: str = "measured") -> Scenario:
    """A measured profile: heights (m) at increasing distances (m), linear between samples."""
    s = np.asarray(distance, dtype=float)
    z = np.asarray(height, dtype=float)
    if s.ndim != 1 or s.shape != z.shape or s.size < 2:
        raise ValueError(
            "a measured profile needs two 1-d arrays of the same length >= 2 (distance, "
            f"height), got shapes {np.shape(distance)} and {np.shape(height)}"
        )
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(z))):
        raise ValueError("a measured profile's distances and heights must be finite")
    if not np.all(np.diff(s) > 0):
        raise ValueError("a measured profile's distances must increase strictly")
    return _polyline(list(s), list(z), name)


def load_profile(path: str | Path) -> Scenario:
    """A measured profile from a CSV (``distance,height`` in m per row, a header line
    allowed) or a NumPy ``.npy``/``.npz`` file holding a (N, 2) array."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"road profile file {str(p)!r} does not exist")
    if p.suffix == ".npy":
        data = np.load(p)
    elif p.suffix == ".npz":
        with np.load(p) as archive:
            data = archive[archive.files[0]]
    else:
        try:
            data = np.loadtxt(p, delimiter=",", ndmin=2)
        except ValueError:
            data = np.loadtxt(p, delimiter=",", ndmin=2, skiprows=1)
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != 2:
        raise ValueError(
            f"road profile file {str(p)!r} must hold two columns (distance, height), got "
            f"shape {data.shape}"
        )
    return measured(data[:, 0], data[:, 1], name=p.stem)


EVENTS = {
    "bump": bump,
    "pothole": pothole,
    "step": step,
    "ramp": ramp,
    "sine": sine,
    "chirp": chirp,
    "speed_bump": speed_bump,
}
"""The events a road spec string names (``"bump(height=0.08,length=0.5,at=20)"``)."""
