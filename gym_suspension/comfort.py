"""Ride-comfort and road-holding metrics for quarter-car simulations.

Comfort follows ISO 2631-1:1997 (whole-body vibration): the vertical
frequency weighting Wk, the weighted RMS acceleration and the vibration dose
value. Road holding is the dynamic tyre load relative to the static load.

Signal functions take a 1-D record or a 2-D batch with time on the last axis
and reduce over that axis: a float for 1-D input, one value per row for 2-D.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np
import numpy.typing as npt
from scipy import signal

FloatArray = npt.NDArray[np.float64]

#: Wk (z-axis) parameters of ISO 2631-1:1997 Annex A: frequencies in Hz,
#: quality factors dimensionless (Q1 applies to both band-limiting sections).
#: Read-only so that no caller can silently change every later result.
WK_PARAMETERS: Mapping[str, float] = MappingProxyType(
    {
        "f1": 0.4,
        "f2": 100.0,
        "Q1": 1.0 / np.sqrt(2.0),
        "f3": 12.5,
        "f4": 12.5,
        "Q4": 0.63,
        "f5": 2.37,
        "Q5": 0.91,
        "f6": 3.35,
        "Q6": 0.91,
        "K": 1.0,
    }
)


def _as_finite(x: npt.ArrayLike, name: str) -> FloatArray:
    try:
        arr = np.asarray(x)
    except ValueError as exc:  # ragged nested sequences
        raise ValueError(f"{name} must be a rectangular array: {exc}") from exc
    # Complex, string and object data have no meaning as a physical signal,
    # so they are a type error rather than something to cast silently.
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be real numeric, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, found {arr[~np.isfinite(arr)].flat[0]}")
    return arr


def _as_signal(x: npt.ArrayLike, name: str, min_samples: int = 2) -> FloatArray:
    arr = _as_finite(x, name)
    if arr.ndim not in (1, 2):
        raise ValueError(f"{name} must be 1-D or 2-D (time last), got ndim={arr.ndim}")
    if arr.shape[-1] < min_samples:
        raise ValueError(
            f"{name} needs >= {min_samples} samples on the last axis, got {arr.shape[-1]}"
        )
    return arr


def _as_scalar(value: object, name: str, *, positive: bool) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    val = float(value)
    if not (np.isfinite(val) and (val > 0.0 if positive else val >= 0.0)):
        allowed = "finite and > 0" if positive else "finite and >= 0"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return val


def _reduce(values: FloatArray) -> float | FloatArray:
    # A single record yields a plain float so callers can log it directly.
    return float(values) if values.ndim == 0 else values


def wk_weighting_complex(frequency_hz: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Complex frequency response H(j 2 pi f) of the ISO 2631-1 Wk weighting.

    Parameters
    ----------
    frequency_hz : array_like
        Finite frequencies >= 0 in Hz, any shape; the result has this shape.

    Notes
    -----
    Product of the Annex A sections with :data:`WK_PARAMETERS`: Butterworth
    high-pass (f1) and low-pass (f2), acceleration-velocity transition
    (f3, f4, Q4) and upward step (f5, Q5, f6, Q6).
    """
    f = _as_finite(frequency_hz, "frequency_hz")
    if np.any(f < 0.0):
        raise ValueError(f"frequency_hz must be >= 0, found {f[f < 0.0].flat[0]}")
    p = WK_PARAMETERS
    s = 2j * np.pi * f
    w1, w2, w3, w4, w5, w6 = (2.0 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    high_pass = s**2 / (s**2 + w1 * s / p["Q1"] + w1**2)
    low_pass = w2**2 / (s**2 + w2 * s / p["Q1"] + w2**2)
    transition = (1.0 + s / w3) / (1.0 + s / (p["Q4"] * w4) + (s / w4) ** 2)
    # Monic quadratics give the step its (f5/f6)^2 floor and unit high-frequency gain.
    step = (s**2 + w5 * s / p["Q5"] + w5**2) / (s**2 + w6 * s / p["Q6"] + w6**2)
    return p["K"] * high_pass * low_pass * transition * step


def wk_sections() -> list[tuple[FloatArray, FloatArray]]:
    """The Wk weighting's Annex A sections as ``(numerator, denominator)`` polynomials in s
    (highest power first): high-pass, low-pass, a-v transition, upward step; their product
    is :func:`wk_weighting_complex`."""
    p = WK_PARAMETERS
    w1, w2, w3, w4, w5, w6 = (2.0 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    return [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / p["Q1"], w1**2])),
        (np.array([p["K"] * w2**2]), np.array([1.0, w2 / p["Q1"], w2**2])),
        (np.array([w4**2 / w3, w4**2]), np.array([1.0, w4 / p["Q4"], w4**2])),
        (np.array([1.0, w5 / p["Q5"], w5**2]), np.array([1.0, w6 / p["Q6"], w6**2])),
    ]


def wk_state_space() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(A, B, C, D)`` of the Wk weighting as a linear system (8 states): the sections of
    :func:`wk_sections` in series, each in controllable canonical form, so that
    ``dz/dt = A z + B a``, ``a_w = C z + D a`` is the weighted acceleration of ``a``."""
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.ones((1, 1))
    for num, den in wk_sections():
        a, b, c, d = signal.tf2ss(num, den)
        k = A.shape[0]
        # Series: the section's input is the output so far, C z + D u.
        A = np.block([[A, np.zeros((k, a.shape[0]))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D


def wk_weighting(frequency_hz: npt.ArrayLike) -> FloatArray:
    """Magnitude ``|Wk(f)|`` (dimensionless) of the ISO 2631-1 Wk weighting.

    `frequency_hz` is as in :func:`wk_weighting_complex`; the result has its
    shape (a 0-d array for a scalar).
    """
    return np.abs(wk_weighting_complex(frequency_hz))


def weighted_acceleration(acc: npt.ArrayLike, dt: float) -> FloatArray:
    """Wk-weighted acceleration signal.

    Parameters
    ----------
    acc : array_like
        Acceleration in m/s^2, 1-D or 2-D with time on the last axis.
    dt : float
        Sample time in s, finite and > 0.

    Returns
    -------
    numpy.ndarray
        Weighted acceleration in m/s^2, same shape as `acc`.

    Notes
    -----
    The exact analytic response multiplies each FFT bin, so there is no
    frequency warping even when Nyquist (50 Hz at dt = 0.01 s) lies below
    the weighting's 100 Hz band limit. The FFT treats the record as one
    period of a periodic signal: exact for a record spanning whole periods of
    the excitation (an episode covering exactly one road period), otherwise
    the record's ends wrap into each other. Wk(0) = 0 removes the mean.
    """
    a = _as_signal(acc, "acc")
    step = _as_scalar(dt, "dt", positive=True)
    n = a.shape[-1]
    response = wk_weighting_complex(np.fft.rfftfreq(n, d=step))
    # irfft keeps only the real part of an even-length Nyquist bin, which is
    # exactly what sampling a weighted sinusoid at Nyquist would give.
    return np.fft.irfft(np.fft.rfft(a, axis=-1) * response, n=n, axis=-1)


def rms(x: npt.ArrayLike) -> float | FloatArray:
    """Root-mean-square of `x` (1-D, or 2-D with time last) over the last axis."""
    arr = _as_signal(x, "x", min_samples=1)
    return _reduce(np.sqrt(np.mean(arr**2, axis=-1)))


def weighted_rms(acc: npt.ArrayLike, dt: float) -> float | FloatArray:
    """Wk-weighted RMS acceleration a_w in m/s^2 (ISO 2631-1 basic method).

    `acc` and `dt` are as in :func:`weighted_acceleration`.
    """
    return rms(weighted_acceleration(acc, dt))


def vdv(acc: npt.ArrayLike, dt: float, weighted: bool = True) -> float | FloatArray:
    """Vibration dose value (integral of a^4 dt)^(1/4) in m/s^1.75, per record.

    Parameters
    ----------
    acc, dt
        As in :func:`weighted_acceleration`.
    weighted : bool, optional
        Apply Wk first, as ISO 2631-1 defines VDV. Default True.

    Notes
    -----
    The integral is the rectangle sum over the N samples, so the record lasts
    N * dt, consistent with the periodic view of :func:`weighted_acceleration`.
    """
    a = weighted_acceleration(acc, dt) if weighted else _as_signal(acc, "acc")
    step = _as_scalar(dt, "dt", positive=True)
    return _reduce((np.sum(a**4, axis=-1) * step) ** 0.25)


def crest_factor(acc: npt.ArrayLike, dt: float, weighted: bool = True) -> float | FloatArray:
    """Peak absolute value divided by RMS, per record.

    `acc`, `dt` and `weighted` are as in :func:`vdv`; ISO 2631-1 uses the
    weighted crest factor to judge whether the RMS method suffices. A record
    with zero RMS has no crest factor and gives NaN.
    """
    a = weighted_acceleration(acc, dt) if weighted else _as_signal(acc, "acc")
    _as_scalar(dt, "dt", positive=True)
    peak = np.max(np.abs(a), axis=-1)
    root = np.sqrt(np.mean(a**2, axis=-1))
    return _reduce(np.divide(peak, root, out=np.full_like(peak, np.nan), where=root > 0.0))


def dynamic_tire_load_ratio(
    tire_defl: npt.ArrayLike,
    tire_defl_rate: npt.ArrayLike | None,
    kt: float,
    bt: float,
    static_load: float,
) -> FloatArray:
    """Dynamic tyre force ``kt * x2 + bt * dx2/dt`` divided by the static load.

    Parameters
    ----------
    tire_defl : array_like
        Tyre deflection x2 from static equilibrium in m (compression
        positive), 1-D or 2-D with time on the last axis.
    tire_defl_rate : array_like or None
        dx2/dt in m/s with the shape of `tire_defl`. None is accepted only
        when `bt` is 0, because otherwise the damping force would be dropped.
    kt : float
        Tyre stiffness in N/m, > 0.
    bt : float
        Tyre damping in N s/m, >= 0.
    static_load : float
        Static wheel load in N, > 0.

    Returns
    -------
    numpy.ndarray
        Ratio with the shape of `tire_defl`; with compression positive,
        values <= -1 mean the tyre has left the road.
    """
    x2 = _as_signal(tire_defl, "tire_defl", min_samples=1)
    k = _as_scalar(kt, "kt", positive=True)
    b = _as_scalar(bt, "bt", positive=False)
    load = _as_scalar(static_load, "static_load", positive=True)
    force = k * x2
    if tire_defl_rate is None:
        if b != 0.0:
            raise ValueError(f"tire_defl_rate may be None only when bt == 0, got bt={bt!r}")
    else:
        rate = _as_signal(tire_defl_rate, "tire_defl_rate", min_samples=1)
        if rate.shape != x2.shape:
            raise ValueError(f"tire_defl_rate shape {rate.shape} differs from tire_defl {x2.shape}")
        force = force + b * rate
    return force / load


def rms_tire_load_ratio(
    tire_defl: npt.ArrayLike,
    tire_defl_rate: npt.ArrayLike | None,
    kt: float,
    bt: float,
    static_load: float,
) -> float | FloatArray:
    """RMS over the last axis of :func:`dynamic_tire_load_ratio` (same arguments)."""
    return rms(dynamic_tire_load_ratio(tire_defl, tire_defl_rate, kt, bt, static_load))


def acceleration_psd(
    acc: npt.ArrayLike, dt: float, nperseg: int | None = None, weighted: bool = False
) -> tuple[FloatArray, FloatArray]:
    """One-sided power spectral density of an acceleration record, for plots.

    Parameters
    ----------
    acc, dt
        As in :func:`weighted_acceleration`.
    nperseg : int, optional
        Segment length, 2 <= nperseg <= N. Default ``min(N, 1024)``: about
        0.1 Hz resolution at dt = 0.01 s, enough to separate the body mode.
    weighted : bool, optional
        Apply Wk before estimating. Default False.

    Returns
    -------
    frequencies_hz : numpy.ndarray
        Frequencies from 0 to Nyquist in Hz.
    psd : numpy.ndarray
        PSD in (m/s^2)^2/Hz on the last axis; integrates to about the variance.

    Notes
    -----
    Welch's method (Hann window, 50 % overlap, mean removed) rather than a
    single periodogram: averaging segments gives up some resolution for a
    much less noisy curve, which is what a plot needs.
    """
    a = weighted_acceleration(acc, dt) if weighted else _as_signal(acc, "acc")
    step = _as_scalar(dt, "dt", positive=True)
    n = a.shape[-1]
    if nperseg is None:
        seg = min(n, 1024)
    elif isinstance(nperseg, bool | np.bool_) or not isinstance(nperseg, numbers.Integral):
        raise TypeError(f"nperseg must be an integer, got {type(nperseg).__name__}")
    elif not 2 <= nperseg <= n:
        raise ValueError(f"nperseg must satisfy 2 <= nperseg <= {n}, got {nperseg}")
    else:
        seg = int(nperseg)
    return signal.welch(a, fs=1.0 / step, window="hann", nperseg=seg, detrend="constant")
