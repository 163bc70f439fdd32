"""Random-phase road profiles: the paper's grades (Table 1) and ISO 8608 classes.

A road is a finite sum of harmonics ``x_r(t) = sum_j a_j sin(w_j t + theta_j)`` with
``w_j = j w0``, ``w0 = 2 pi v / l`` (``v`` the speed, ``l`` the segment length) and
``a_j = sqrt(2 S(j dW) dW)``, ``dW = 2 pi / l``, for a displacement PSD
``S(W) = Cs W^-2`` in the angular spatial frequency ``W`` (rad/m).

- ``standard="paper"``: ``Cs = 4^k 1e-7 m^3/rad`` for grades A..E (eqs. 7-10).
- ``standard="iso8608"``: ``Gd(n) = Gd(n0) (n / n0)^-2``, ``n0 = 0.1 cycle/m``,
  geometric-mean ``Gd(n0) = 16e-6 * 4^c m^3`` for classes A..H, i.e.
  ``Cs = 2 pi n0^2 Gd(n0)``. The paper calls its table "ISO 2631"; it is about ten times
  lower in PSD than the ISO 8608 class of the same letter.

Whole episodes are sampled with one inverse real FFT when every harmonic falls on a
frequency bin of the episode's time grid (one road period per episode), and with an
exact direct sum otherwise; both give the same numbers to rounding.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.fft

try:  # the inverse real FFT of scipy.fft.irfft, into a kept buffer (no fresh pages per call)
    from scipy.fft._pocketfft import pypocketfft as _pocketfft
    from scipy.fft._pocketfft.helper import _workers as _fft_workers
except ImportError:  # pragma: no cover - another scipy layout: scipy.fft.irfft, then a copy
    _pocketfft = None

FloatArray = npt.NDArray[np.float64]

ROAD_STANDARDS = ("paper", "iso8608")
PAPER_GRADES = ("A", "B", "C", "D", "E")
ISO8608_CLASSES = ("A", "B", "C", "D", "E", "F", "G", "H")
ISO8608_N0 = 0.1  # reference spatial frequency, cycle/m


def road_classes(standard: str) -> tuple[str, ...]:
    """Valid class letters of a road standard."""
    if standard == "paper":
        return PAPER_GRADES
    if standard == "iso8608":
        return ISO8608_CLASSES
    raise ValueError(f"road_standard must be one of {ROAD_STANDARDS}, got {standard!r}")


def roughness_constant(standard: str, road_class: str) -> float:
    """``Cs`` (m^3/rad) of ``S(W) = Cs W^-2`` for a class of a standard."""
    classes = road_classes(standard)
    if road_class not in classes:
        raise ValueError(
            f"road_class for road_standard={standard!r} must be one of {classes}, "
            f"got {road_class!r}"
        )
    index = classes.index(road_class)
    if standard == "paper":
        return 4.0**index * 1e-7
    gd_n0 = 16e-6 * 4.0**index  # m^3, geometric mean of the class
    return 2.0 * math.pi * ISO8608_N0**2 * gd_n0


def displacement_psd(standard: str, road_class: str, spatial_frequency: FloatArray) -> FloatArray:
    """One-sided displacement PSD ``S(W)`` (m^3/rad) at angular spatial frequencies (rad/m)."""
    W = np.asarray(spatial_frequency, dtype=float)
    return roughness_constant(standard, road_class) * W**-2.0


def harmonic_amplitudes(
    standard: str, road_class: str, road_length: float, n_harmonics: int
) -> FloatArray:
    """``a_j = sqrt(2 S(j dW) dW) = sqrt(Cs l / pi) / j`` (m), j = 1..n_harmonics (eq. 10)."""
    cs = roughness_constant(standard, road_class)
    j = np.arange(1, n_harmonics + 1, dtype=float)
    return math.sqrt(cs * road_length / math.pi) / j


def harmonic_frequencies(speed: float, road_length: float, n_harmonics: int) -> FloatArray:
    """Temporal angular frequencies ``w_j = j 2 pi v / l`` (rad/s)."""
    return 2.0 * math.pi * speed / road_length * np.arange(1, n_harmonics + 1, dtype=float)


@dataclass(frozen=True)
class RoadProfile:
    """One road: ``x_r(t) = sum_j amplitudes[j] sin(frequencies[j] t + phases[j])``.

    Attributes
    ----------
    frequencies : (m,) ndarray, rad/s.
    amplitudes : (m,) ndarray, m.
    phases : (m,) ndarray, rad, in [0, 2 pi).
    """

    frequencies: FloatArray
    amplitudes: FloatArray
    phases: FloatArray
    standard: str = "paper"
    road_class: str = "D"
    speed: float = 20.0
    road_length: float = 400.0

    def __post_init__(self) -> None:
        for name in ("frequencies", "amplitudes", "phases"):
            value = np.array(getattr(self, name), dtype=float)
            if value.ndim != 1:
                raise ValueError(f"RoadProfile.{name} must be 1-D, got shape {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"RoadProfile.{name} must be finite")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        m = self.frequencies.size
        if self.amplitudes.size != m or self.phases.size != m:
            raise ValueError(
                "RoadProfile frequencies, amplitudes and phases must have equal lengths, got "
                f"{m}, {self.amplitudes.size}, {self.phases.size}"
            )

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        *,
        standard: str = "paper",
        road_class: str = "D",
        speed: float = 20.0,
        road_length: float = 400.0,
        n_harmonics: int = 200,
    ) -> RoadProfile:
        """Draw the phases uniformly on [0, 2 pi) from ``rng``."""
        amplitudes = harmonic_amplitudes(standard, road_class, road_length, n_harmonics)
        return cls(
            frequencies=harmonic_frequencies(speed, road_length, n_harmonics),
            amplitudes=amplitudes,
            phases=rng.uniform(0.0, 2.0 * math.pi, size=n_harmonics),
            standard=standard,
            road_class=road_class,
            speed=speed,
            road_length=road_length,
        )

    @property
    def n_harmonics(self) -> int:
        return int(self.frequencies.size)

    @property
    def rms_height(self) -> float:
        """Root-mean-square road height over one period (m): ``sqrt(sum a_j^2 / 2)``."""
        return float(np.sqrt(0.5 * np.sum(self.amplitudes**2)))

    def _angles(self, t: npt.ArrayLike) -> FloatArray:
        return np.multiply.outer(np.asarray(t, dtype=float), self.frequencies) + self.phases

    def height(self, t: npt.ArrayLike) -> FloatArray:
        """Road height ``x_r(t)`` (m) under the wheel; ``t`` scalar or array (s)."""
        return np.sin(self._angles(t)) @ self.amplitudes

    def velocity(self, t: npt.ArrayLike) -> FloatArray:
        """Road velocity ``dx_r/dt`` (m/s), the disturbance ``p`` of the model."""
        return np.cos(self._angles(t)) @ (self.amplitudes * self.frequencies)

    def state(self, t: npt.ArrayLike) -> FloatArray:
        """Exosystem state ``w(t) = [xi_1..xi_m, dxi_1..dxi_m]`` (m, m/s); shape (..., 2m)."""
        angles = self._angles(t)
        xi = np.sin(angles) * self.amplitudes
        dxi = np.cos(angles) * (self.amplitudes * self.frequencies)
        return np.concatenate([xi, dxi], axis=-1)

    def exosystem(self) -> tuple[FloatArray, FloatArray]:
        """``(G, F)`` with ``dw/dt = G w`` and road velocity ``p = F w`` (F is (1, 2m))."""
        return exosystem_matrices(self.frequencies)


def exosystem_matrices(frequencies: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(G, F)`` of the road exosystem (eqs. 12-13, F corrected to the road velocity).

    ``G = [[0, I], [-Omega^2, 0]]`` with ``Omega = diag(frequencies)``, ``F = [0..0, 1..1]``.
    """
    w = np.asarray(frequencies, dtype=float)
    m = w.size
    G = np.zeros((2 * m, 2 * m))
    G[:m, m:] = np.eye(m)
    G[m:, :m] = -np.diag(w**2)
    F = np.concatenate([np.zeros(m), np.ones(m)])[None, :]
    return G, F


class _Grid(NamedTuple):
    """An FFT grid of harmonics (see :func:`fft_period`), with how to write their bins."""

    n_period: int
    bins: npt.NDArray[np.int64]  # read-only
    unique: bool  # no two harmonics on one bin
    span: slice | None  # the bins as a slice when they are consecutive


def fft_period(frequencies: FloatArray, dt: float) -> tuple[int, npt.NDArray[np.int64]] | None:
    """Length ``P`` of the time grid on which the harmonics are periodic, and their bins.

    Returns ``(P, bins)`` when ``w_j = bins_j 2 pi / (P dt)`` with integer bins strictly
    between 0 and ``P / 2`` (no aliasing, no Nyquist bin), else None.
    """
    grid = _fft_grid(np.asarray(frequencies, dtype=float), dt)
    return None if grid is None else (grid.n_period, grid.bins.copy())


def _fft_grid(w: FloatArray, dt: float) -> _Grid | None:
    """:func:`fft_period`'s grid of the frequencies ``w`` (float64), computed once per
    (frequencies, dt): every reset of every env asks for the same one."""
    try:
        return _cached_grid(w.shape, w.tobytes(), dt)
    except TypeError:  # an unhashable dt (a 0-d array): not cached
        return _cached_grid.__wrapped__(w.shape, w.tobytes(), dt)


@functools.lru_cache(maxsize=256, typed=True)  # typed: dt's type enters the arithmetic
def _cached_grid(shape: tuple[int, ...], data: bytes, dt: float) -> _Grid | None:
    w = np.frombuffer(data, dtype=np.float64).reshape(shape)
    if w.size == 0 or np.any(w <= 0):
        return None
    w0 = float(np.min(w))
    ratio = w / w0
    if not np.allclose(ratio, np.rint(ratio), rtol=0.0, atol=1e-9):
        return None
    period = 2.0 * math.pi / (w0 * dt)
    n_period = round(period)
    if n_period < 3 or abs(period - n_period) > 1e-9 * period:
        return None
    bins = np.rint(ratio).astype(np.int64)
    if np.any(bins >= n_period / 2):
        return None
    bins.setflags(write=False)
    flat = bins.reshape(-1)
    unique = np.unique(flat).size == flat.size
    consecutive = flat.size > 0 and bool(np.all(np.diff(flat) == 1))
    span = slice(int(flat[0]), int(flat[-1]) + 1) if bins.ndim == 1 and consecutive else None
    return _Grid(n_period, bins, unique, span)


def _check_method(method: str, grid: _Grid | None, w: FloatArray, dt: float) -> None:
    if method == "fft" and grid is None:
        raise ValueError(
            "method='fft' needs harmonics w_j = b_j 2 pi / (P dt) on an integer grid P with "
            f"0 < b_j < P/2; got dt={dt} and frequencies {w[:3]}..."
        )
    if method not in ("auto", "fft", "direct"):
        raise ValueError(f"method must be 'auto', 'fft' or 'direct', got {method!r}")


def _one_period(
    c: npt.NDArray[Any],
    grid: _Grid,
    single_precision: bool,
    workers: int | None,
    work: dict[Any, npt.NDArray[Any]] | None,
    keep_output: bool,
) -> FloatArray:
    """(roads, P) one period of every series (time last), by one inverse real FFT.

    ``keep_output``: the result may go into a buffer of ``work`` that the next call of the
    same shape overwrites (for callers that copy it out at once).
    """
    n_period, bins = grid.n_period, grid.bins
    flat = c.reshape(c.shape[0], -1).T  # (roads, m): the FFT runs along the last axis
    shape = (flat.shape[0], n_period // 2 + 1)
    dtype = np.complex64 if single_precision else np.complex128
    if work is not None and grid.unique:
        spectrum = work.get((shape, dtype))
        if spectrum is None:
            spectrum = work[shape, dtype] = np.zeros(shape, dtype=dtype)
    else:
        spectrum = np.zeros(shape, dtype=dtype)
    # irfft with norm="forward" sums the Hermitian spectrum without the 1/P factor,
    # so half of each coefficient gives Re(sum_j c_j e^{i w_j t}). Only the bins are
    # written: a reused buffer stays zero elsewhere.
    if not grid.unique:
        np.add.at(spectrum, (slice(None), bins), 0.5 * flat)
    elif grid.span is not None:  # halved straight into the bins (exact: 0.5 x in any loop)
        np.multiply(flat, 0.5, out=spectrum[:, grid.span], casting="same_kind")
    else:
        spectrum[:, bins] = 0.5 * flat
    global _pocketfft
    if keep_output and work is not None and _pocketfft is not None:
        # scipy.fft.irfft(spectrum, n=P, norm="forward") without a fresh output array:
        # its own transform (inorm 0: no factor), written into a buffer kept in work.
        key = ("period", shape, dtype)
        period = work.get(key)
        if period is None:
            real = np.float32 if single_precision else np.float64
            period = work[key] = np.empty((shape[0], n_period), dtype=real)
        try:
            _pocketfft.c2r(spectrum, (1,), n_period, False, 0, period, _fft_workers(workers))
            return period
        except (TypeError, ValueError, AttributeError):  # pragma: no cover - scipy changed
            _pocketfft = None  # its private transform: the public one from here on
    return scipy.fft.irfft(spectrum, n=n_period, axis=-1, norm="forward", workers=workers)


def periodic_fill(out: npt.NDArray[Any], period: npt.NDArray[Any]) -> None:
    """``out[k] = period[k % P]`` for every k of ``out`` (time first, ``period`` (P, ...)).

    The series of a harmonic road repeat with the grid's period: a whole episode is one
    period and the wrapped rows, copied straight into the destination (slices, no gather).
    """
    n_steps, n_period = out.shape[0], period.shape[0]
    for k0 in range(0, n_steps, n_period):
        k1 = min(n_steps, k0 + n_period)
        out[k0:k1] = period[: k1 - k0]


def fft_series_period(
    coefficients: npt.NDArray[np.complex128],
    frequencies: FloatArray,
    dt: float,
    *,
    single_precision: bool = False,
    workers: int | None = None,
    work: dict[Any, npt.NDArray[Any]] | None = None,
) -> npt.NDArray[Any] | None:
    """One period ``(P, ...)`` of :func:`harmonic_series` (time first, a view), or None
    when the harmonics are not on an FFT grid of ``dt``.

    Bit for bit the first P rows of ``harmonic_series(coefficients, frequencies, dt, n)``
    (``start_time=0``); with ``work`` the view is of a buffer that the next call of the
    same shape overwrites, so copy it out (:func:`periodic_fill`) before that.
    """
    c = np.asarray(coefficients)
    grid = _fft_grid(np.asarray(frequencies, dtype=float), dt)
    if grid is None:
        return None
    period = _one_period(c, grid, single_precision, workers, work, keep_output=True)
    return period.T.reshape((grid.n_period,) + c.shape[1:])


def _fft_series(
    c: npt.NDArray[np.complex128],
    grid: _Grid,
    n_steps: int,
    out: FloatArray | None,
    single_precision: bool,
    workers: int | None,
    work: dict[Any, npt.NDArray[Any]] | None,
) -> FloatArray:
    """:func:`harmonic_series` on the FFT path: one period by inverse FFT, then repeated."""
    batch = c.shape[1:]
    n_period = grid.n_period
    period = _one_period(c, grid, single_precision, workers, work, keep_output=out is not None)
    if out is not None:
        periodic_fill(out, period.T.reshape((n_period,) + batch))
        return out
    # The series repeats with period P: tile it over the requested length (the same
    # time-last buffer as a gather of columns k % P would give).
    if n_steps <= n_period:
        return period[:, :n_steps].T.reshape((n_steps,) + batch)
    tiled = np.empty((period.shape[0], n_steps), dtype=period.dtype)
    periodic_fill(tiled.T, period.T)
    return tiled.T.reshape((n_steps,) + batch)


def harmonic_series(
    coefficients: npt.NDArray[np.complex128],
    frequencies: FloatArray,
    dt: float,
    n_steps: int,
    *,
    start_time: float = 0.0,
    out: FloatArray | None = None,
    method: str = "auto",
    single_precision: bool = False,
    workers: int | None = None,
    work: dict[Any, npt.NDArray[Any]] | None = None,
) -> FloatArray:
    """``s_k = Re(sum_j c_j e^{i w_j (t0 + k dt)})`` for k = 0..n_steps-1.

    Parameters
    ----------
    coefficients : (m, ...) complex ndarray
        One complex amplitude per harmonic (first axis), any trailing batch shape.
    frequencies : (m,) ndarray, rad/s.
    method : "auto" | "fft" | "direct"
        "auto" takes the inverse real FFT when the harmonics sit on the grid's bins.
    single_precision : bool
        FFT path in complex64 (float32 result, errors ~1e-7 of the amplitude).
    workers : int, optional
        Threads of the inverse FFT (:func:`scipy.fft.irfft`).
    work : dict, optional
        Keeps zeroed spectrum buffers (and, with ``out``, the transform's output) for
        reuse by later calls of the same shape.

    Returns
    -------
    (n_steps, ...) float ndarray, time on the first axis (written into ``out`` if given;
    otherwise, on the FFT path, a view of a buffer with time on its last axis).
    """
    c = np.asarray(coefficients)
    w = np.asarray(frequencies, dtype=float)
    if start_time != 0.0:
        c = c * np.exp(1j * w * start_time).reshape((-1,) + (1,) * (c.ndim - 1))
    grid = _fft_grid(w, dt) if method in ("auto", "fft") else None
    _check_method(method, grid, w, dt)
    batch = c.shape[1:]
    if out is not None and out.shape != (n_steps,) + batch:
        raise ValueError(f"out must have shape {(n_steps,) + batch}, got {out.shape}")
    if grid is not None:
        return _fft_series(c, grid, n_steps, out, single_precision, workers, work)
    series = direct_series(c.reshape(c.shape[0], -1), w, dt, n_steps)
    if out is None:
        return series.reshape((n_steps,) + batch)
    out[...] = series.reshape((n_steps,) + batch)
    return out


DIRECT_ROWS = 2**16
"""Elements (time rows x series) of the direct sum's accumulator per chunk: 512 kB, in L2."""


def direct_series(coefficients: npt.NDArray[np.complex128], frequencies: FloatArray, dt: float,
                  n_steps: int) -> FloatArray:  # fmt: skip
    """``s_k[b] = Re(sum_j c[j, b] e^{i w_j k dt})`` (n_steps, B), summed term by term.

    The same sum for every series ``b``, whatever the others: each harmonic adds
    ``cos(w_j t) Re c - sin(w_j t) Im c`` in its turn, with one rounding per multiply and
    per add, so a car's road has the same bits alone, in a partial reset or in a full one,
    on every CPU. A matrix product (BLAS) would sum in an order that depends on the
    number of series and on the CPU's kernels (one ulp apart between AVX2 and AVX-512).
    """
    c = np.asarray(coefficients)
    re, im = np.ascontiguousarray(c.real), np.ascontiguousarray(c.imag)
    series = np.empty((n_steps, c.shape[1]))
    rows = max(1, DIRECT_ROWS // max(1, c.shape[1]))
    for k0 in range(0, n_steps, rows):
        acc = series[k0 : k0 + rows]
        phase = np.exp(1j * np.multiply.outer(dt * np.arange(k0, k0 + acc.shape[0]), frequencies))
        cos, sin = np.ascontiguousarray(phase.real.T), np.ascontiguousarray(phase.imag.T)
        term = np.empty_like(acc)
        acc[...] = 0.0
        for j in range(c.shape[0]):
            np.multiply(cos[j, :, None], re[j], out=term)
            acc += term
            np.multiply(sin[j, :, None], im[j], out=term)
            acc -= term
    return series


def height_coefficients(amplitudes: FloatArray, phases: FloatArray) -> npt.NDArray[np.complex128]:
    """Complex amplitudes of the road height: ``a sin(wt + theta) = Re(-i a e^{i theta} e^{iwt})``.

    ``phases`` may carry batch axes after the harmonic axis: shape (m, ...).
    """
    a = np.asarray(amplitudes, dtype=float).reshape((-1,) + (1,) * (np.ndim(phases) - 1))
    return -1j * a * np.exp(1j * np.asarray(phases, dtype=float))


def velocity_coefficients(
    amplitudes: FloatArray, frequencies: FloatArray, phases: FloatArray
) -> npt.NDArray[np.complex128]:
    """Complex amplitudes of the road velocity ``a w cos(wt + theta)``; shape (m, ...)."""
    shape = (-1,) + (1,) * (np.ndim(phases) - 1)
    aw = (np.asarray(amplitudes, dtype=float) * np.asarray(frequencies, dtype=float)).reshape(shape)
    return aw * np.exp(1j * np.asarray(phases, dtype=float))
