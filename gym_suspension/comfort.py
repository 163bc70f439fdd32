"""Ride-comfort and road-holding metrics for quarter-car simulations.

Comfort follows ISO 2631-1:1997 (whole-body vibration): the frequency weightings
Wk (vertical), Wd (horizontal) and We (rotational) of Annex A, the weighted RMS
acceleration, the vibration dose value, the vibration total value of several axes
(clause 6.5, with the comfort factors of clause 8.2) and the comfort reactions of
Annex C. Road holding is the dynamic tyre load relative to the static load.

Signal functions take a 1-D record or a 2-D batch with time on the last axis
and reduce over that axis: a float for 1-D input, one value per row for 2-D.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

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


#: Wd (x- and y-axis, horizontal) parameters of ISO 2631-1:1997 Table A.1: no upward
#: step (f5 = f6 = infinity), the a-v transition at 2 Hz.
WD_PARAMETERS: Mapping[str, float] = MappingProxyType(
    {
        "f1": 0.4,
        "f2": 100.0,
        "Q1": 1.0 / np.sqrt(2.0),
        "f3": 2.0,
        "f4": 2.0,
        "Q4": 0.63,
        "f5": np.inf,
        "Q5": 1.0,
        "f6": np.inf,
        "Q6": 1.0,
        "K": 1.0,
    }
)

#: We (rotational: roll, pitch, yaw) parameters of ISO 2631-1:1997 Table A.1: as Wd with
#: the a-v transition at 1 Hz.
WE_PARAMETERS: Mapping[str, float] = MappingProxyType({**WD_PARAMETERS, "f3": 1.0, "f4": 1.0})

#: The weightings by name, for the ``weighting`` argument of the functions below.
WEIGHTINGS: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {"Wk": WK_PARAMETERS, "Wd": WD_PARAMETERS, "We": WE_PARAMETERS}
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


def _parameters(weighting: object) -> Mapping[str, float]:
    if not isinstance(weighting, str) or weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {tuple(WEIGHTINGS)}, got {weighting!r}")
    return WEIGHTINGS[weighting]


def _omegas(p: Mapping[str, float]) -> tuple[float, ...]:
    return tuple(2.0 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))


def weighting_sections(weighting: str = "Wk") -> list[tuple[FloatArray, FloatArray]]:
    """The Annex A sections of ``weighting`` (``"Wk"``, ``"Wd"`` or ``"We"``) as
    ``(numerator, denominator)`` polynomials in s, highest power first.

    In order: Butterworth high-pass (f1, Q1) with the gain K, low-pass (f2, Q2 = Q1),
    acceleration-velocity transition (f3, f4, Q4) and, when f5 and f6 are finite (Wk), the
    upward step (f5, Q5, f6, Q6); their product is :func:`weighting_complex`. The step's
    monic quadratics give it the (f5/f6)^2 floor and unit gain at high frequency; Wd and We
    have no step (f5 = f6 = infinity in Table A.1), so they have three sections.
    """
    p = _parameters(weighting)
    w1, w2, w3, w4, w5, w6 = _omegas(p)
    sections = [
        (np.array([p["K"], 0.0, 0.0]), np.array([1.0, w1 / p["Q1"], w1**2])),
        (np.array([w2**2]), np.array([1.0, w2 / p["Q1"], w2**2])),
        (np.array([w4**2 / w3, w4**2]), np.array([1.0, w4 / p["Q4"], w4**2])),
    ]
    if np.isfinite(w5) and np.isfinite(w6):
        sections.append(
            (np.array([1.0, w5 / p["Q5"], w5**2]), np.array([1.0, w6 / p["Q6"], w6**2]))
        )
    return sections


def weighting_complex(
    frequency_hz: npt.ArrayLike, weighting: str = "Wk"
) -> npt.NDArray[np.complex128]:
    """Complex frequency response H(j 2 pi f) of an ISO 2631-1 weighting.

    Parameters
    ----------
    frequency_hz : array_like
        Finite frequencies >= 0 in Hz, any shape; the result has this shape.
    weighting : {"Wk", "Wd", "We"}
        Wk vertical (z), Wd horizontal (x, y), We rotational (roll, pitch, yaw); their
        Annex A parameters are :data:`WEIGHTINGS`. Default ``"Wk"``.

    Notes
    -----
    The product of the sections of :func:`weighting_sections` at s = j 2 pi f.
    """
    f = _as_finite(frequency_hz, "frequency_hz")
    if np.any(f < 0.0):
        raise ValueError(f"frequency_hz must be >= 0, found {f[f < 0.0].flat[0]}")
    s = 2j * np.pi * f
    response = np.ones_like(s)
    for num, den in weighting_sections(weighting):
        response = response * np.polyval(num, s) / np.polyval(den, s)
    return response


def weighting_state_space(
    weighting: str = "Wk",
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(A, B, C, D)`` of an ISO 2631-1 weighting as a linear system: the sections of
    :func:`weighting_sections` in series, each in controllable canonical form, so that
    ``dz/dt = A z + B a``, ``a_w = C z + D a`` is the weighted acceleration of ``a``.
    Wk has 8 states, Wd and We 6."""
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.ones((1, 1))
    from scipy import signal  # imported where used: scipy.signal takes most of a second

    for num, den in weighting_sections(weighting):
        a, b, c, d = signal.tf2ss(num, den)
        k = A.shape[0]
        # Series: the section's input is the output so far, C z + D u.
        A = np.block([[A, np.zeros((k, a.shape[0]))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D


def weighting_magnitude(frequency_hz: npt.ArrayLike, weighting: str = "Wk") -> FloatArray:
    """Magnitude ``|W(f)|`` (dimensionless) of an ISO 2631-1 weighting; arguments as in
    :func:`weighting_complex` (a 0-d array for a scalar frequency)."""
    return np.abs(weighting_complex(frequency_hz, weighting))


def wk_weighting_complex(frequency_hz: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Complex response of the vertical weighting Wk (:func:`weighting_complex`, "Wk")."""
    return weighting_complex(frequency_hz, "Wk")


def wk_sections() -> list[tuple[FloatArray, FloatArray]]:
    """The Wk weighting's four sections (:func:`weighting_sections`, "Wk")."""
    return weighting_sections("Wk")


def wk_state_space() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Wk as a linear system of 8 states (:func:`weighting_state_space`, "Wk")."""
    return weighting_state_space("Wk")


def wk_weighting(frequency_hz: npt.ArrayLike) -> FloatArray:
    """Magnitude ``|Wk(f)|`` (:func:`weighting_magnitude`, "Wk")."""
    return weighting_magnitude(frequency_hz, "Wk")


def wd_weighting_complex(frequency_hz: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Complex response of the horizontal weighting Wd (:func:`weighting_complex`, "Wd")."""
    return weighting_complex(frequency_hz, "Wd")


def wd_sections() -> list[tuple[FloatArray, FloatArray]]:
    """The Wd weighting's three sections (:func:`weighting_sections`, "Wd")."""
    return weighting_sections("Wd")


def wd_state_space() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Wd as a linear system of 6 states (:func:`weighting_state_space`, "Wd")."""
    return weighting_state_space("Wd")


def wd_weighting(frequency_hz: npt.ArrayLike) -> FloatArray:
    """Magnitude ``|Wd(f)|`` (:func:`weighting_magnitude`, "Wd")."""
    return weighting_magnitude(frequency_hz, "Wd")


def we_weighting_complex(frequency_hz: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Complex response of the rotational weighting We (:func:`weighting_complex`, "We")."""
    return weighting_complex(frequency_hz, "We")


def we_sections() -> list[tuple[FloatArray, FloatArray]]:
    """The We weighting's three sections (:func:`weighting_sections`, "We")."""
    return weighting_sections("We")


def we_state_space() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """We as a linear system of 6 states (:func:`weighting_state_space`, "We")."""
    return weighting_state_space("We")


def we_weighting(frequency_hz: npt.ArrayLike) -> FloatArray:
    """Magnitude ``|We(f)|`` (:func:`weighting_magnitude`, "We")."""
    return weighting_magnitude(frequency_hz, "We")


def weighted_acceleration(acc: npt.ArrayLike, dt: float, weighting: str = "Wk") -> FloatArray:
    """Frequency-weighted acceleration signal.

    Parameters
    ----------
    acc : array_like
        Acceleration, 1-D or 2-D with time on the last axis: m/s^2 for Wk and Wd, rad/s^2
        for We (the weighted signal keeps the unit).
    dt : float
        Sample time in s, finite and > 0.
    weighting : {"Wk", "Wd", "We"}
        As in :func:`weighting_complex`. Default ``"Wk"``.

    Returns
    -------
    numpy.ndarray
        Weighted acceleration in the unit of `acc`, same shape as `acc`.

    Notes
    -----
    The exact analytic response multiplies each FFT bin, so there is no
    frequency warping even when Nyquist (50 Hz at dt = 0.01 s) lies below
    the weighting's 100 Hz band limit. The FFT treats the record as one
    period of a periodic signal: exact for a record spanning whole periods of
    the excitation (an episode covering exactly one road period), otherwise
    the record's ends wrap into each other. W(0) = 0 removes the mean.
    """
    a = _as_signal(acc, "acc")
    step = _as_scalar(dt, "dt", positive=True)
    n = a.shape[-1]
    response = weighting_complex(np.fft.rfftfreq(n, d=step), weighting)
    # irfft keeps only the real part of an even-length Nyquist bin, which is
    # exactly what sampling a weighted sinusoid at Nyquist would give.
    return np.fft.irfft(np.fft.rfft(a, axis=-1) * response, n=n, axis=-1)


def wd_weighted_acceleration(acc: npt.ArrayLike, dt: float) -> FloatArray:
    """Wd-weighted horizontal acceleration in m/s^2 (:func:`weighted_acceleration`, "Wd")."""
    return weighted_acceleration(acc, dt, "Wd")


def we_weighted_acceleration(acc: npt.ArrayLike, dt: float) -> FloatArray:
    """We-weighted angular acceleration in rad/s^2 (:func:`weighted_acceleration`, "We")."""
    return weighted_acceleration(acc, dt, "We")


def rms(x: npt.ArrayLike) -> float | FloatArray:
    """Root-mean-square of `x` (1-D, or 2-D with time last) over the last axis."""
    arr = _as_signal(x, "x", min_samples=1)
    return _reduce(np.sqrt(np.mean(arr**2, axis=-1)))


def weighted_rms(acc: npt.ArrayLike, dt: float, weighting: str = "Wk") -> float | FloatArray:
    """Weighted RMS acceleration a_w (ISO 2631-1 basic method), in the unit of `acc`.

    `acc`, `dt` and `weighting` are as in :func:`weighted_acceleration`.
    """
    return rms(weighted_acceleration(acc, dt, weighting))


def vdv(
    acc: npt.ArrayLike, dt: float, weighted: bool = True, weighting: str = "Wk"
) -> float | FloatArray:
    """Vibration dose value (integral of a^4 dt)^(1/4) in m/s^1.75 (rad/s^1.75 for We),
    per record.

    Parameters
    ----------
    acc, dt
        As in :func:`weighted_acceleration`.
    weighted : bool, optional
        Apply the weighting first, as ISO 2631-1 defines VDV. Default True.
    weighting : {"Wk", "Wd", "We"}
        The weighting applied when `weighted`. Default ``"Wk"``.

    Notes
    -----
    The integral is the rectangle sum over the N samples, so the record lasts
    N * dt, consistent with the periodic view of :func:`weighted_acceleration`.
    """
    a = weighted_acceleration(acc, dt, weighting) if weighted else _as_signal(acc, "acc")
    step = _as_scalar(dt, "dt", positive=True)
    return _reduce((np.sum(a**4, axis=-1) * step) ** 0.25)


def crest_factor(
    acc: npt.ArrayLike, dt: float, weighted: bool = True, weighting: str = "Wk"
) -> float | FloatArray:
    """Peak absolute value divided by RMS, per record.

    `acc`, `dt`, `weighted` and `weighting` are as in :func:`vdv`; ISO 2631-1 uses the
    weighted crest factor to judge whether the RMS method suffices. A record
    with zero RMS has no crest factor and gives NaN.
    """
    a = weighted_acceleration(acc, dt, weighting) if weighted else _as_signal(acc, "acc")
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
    acc: npt.ArrayLike,
    dt: float,
    nperseg: int | None = None,
    weighted: bool = False,
    weighting: str = "Wk",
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
        Apply `weighting` before estimating. Default False.
    weighting : {"Wk", "Wd", "We"}
        As in :func:`weighted_acceleration`. Default ``"Wk"``.

    Returns
    -------
    frequencies_hz : numpy.ndarray
        Frequencies from 0 to Nyquist in Hz.
    psd : numpy.ndarray
        PSD in (unit of `acc`)^2/Hz on the last axis; integrates to about the variance.

    Notes
    -----
    Welch's method (Hann window, 50 % overlap, mean removed) rather than a
    single periodogram: averaging segments gives up some resolution for a
    much less noisy curve, which is what a plot needs.
    """
    a = weighted_acceleration(acc, dt, weighting) if weighted else _as_signal(acc, "acc")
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
    from scipy import signal

    return signal.welch(a, fs=1.0 / step, window="hann", nperseg=seg, detrend="constant")


#: ISO 2631-1:1997 Annex C (C.2.3): the likely reactions of passengers of public transport
#: to an overall weighted acceleration, as ``(name, low, high)`` in m/s^2. The bands
#: overlap as the standard prints them; see :func:`comfort_reaction`.
COMFORT_BANDS: tuple[tuple[str, float, float], ...] = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, np.inf),
)

#: ISO 2631-1:1997 clause 8.2.2.1 (comfort, seated person, seat surface): the multiplying
#: factors k of the vibration total value. Translational x, y, z (Wd, Wd, Wk) are
#: dimensionless; rotational roll (about x), pitch (about y) and yaw (about z), weighted by
#: We, are in m/rad, so that k a_w of an angular acceleration in rad/s^2 is in m/s^2.
#: Reference (the rotational factors and the Annex C bands above, as tabulated from the
#: standard): phonometry, "Whole-body and hand-arm vibration",
#: https://phonometry.dev/vibration/human/human-vibration/ (docs/vibration/human/
#: human-vibration.md of github.com/jmrplens/phonometry).
SEAT_COMFORT_FACTORS: Mapping[str, float] = MappingProxyType(
    {"x": 1.0, "y": 1.0, "z": 1.0, "roll": 0.63, "pitch": 0.40, "yaw": 0.20}
)


def comfort_reaction(a_w: float) -> tuple[str, ...]:
    """The ISO 2631-1 Annex C comfort reaction(s) to an overall weighted acceleration.

    Parameters
    ----------
    a_w : float
        Overall weighted RMS acceleration in m/s^2 (e.g. :func:`vibration_total_value`),
        finite and >= 0.

    Returns
    -------
    tuple of str
        Every band of :data:`COMFORT_BANDS` that holds `a_w`, from the mildest: one name,
        or two where the standard's bands overlap (0.5-0.63, 0.8-1, 1.25-1.6, 2-2.5 m/s^2).

    Notes
    -----
    The bands are read as the standard words them: "less than 0.315" is open above,
    "greater than 2" open below, and each "a to b" band is closed at both ends. So 0.315
    is "a little uncomfortable" only, 0.63 both "a little" and "fairly uncomfortable",
    2.0 "very uncomfortable" only and 2.5 both "very" and "extremely uncomfortable".
    """
    value = _as_scalar(a_w, "a_w", positive=False)
    last = len(COMFORT_BANDS) - 1
    names = []
    for i, (name, low, high) in enumerate(COMFORT_BANDS):
        above = value > low if i == last else value >= low
        below = value < high if i == 0 else value <= high
        if above and below:
            names.append(name)
    return tuple(names)


def vibration_total_value(
    values: Mapping[str, npt.ArrayLike], factors: Mapping[str, float] = SEAT_COMFORT_FACTORS
) -> float | FloatArray:
    """The vibration total value ``a_v = sqrt(sum_i k_i^2 a_wi^2)`` of several axes.

    Parameters
    ----------
    values : mapping of str to float or array_like
        Weighted RMS value of each axis (:func:`weighted_rms`): m/s^2 for ``"x"``, ``"y"``,
        ``"z"``, rad/s^2 for ``"roll"``, ``"pitch"``, ``"yaw"``; finite and >= 0, scalars
        or arrays of one shape (one total per element).
    factors : mapping of str to float, optional
        The multiplying factor k of each axis. Default :data:`SEAT_COMFORT_FACTORS`,
        ISO 2631-1:1997 clause 8.2.2.1 for comfort on a seat surface (k = 1 for x, y, z;
        0.63, 0.40, 0.20 m/rad for roll, pitch, yaw); the standard's clause 7.2.3 (health)
        takes k = 1.4 for x and y instead.

    Returns
    -------
    float or numpy.ndarray
        a_v in m/s^2 (clause 6.5, equation 9), to compare with :func:`comfort_reaction`.
    """
    if not isinstance(values, Mapping) or not values:
        raise TypeError(f"values must be a non-empty mapping of axis to value, got {values!r}")
    if not isinstance(factors, Mapping):
        raise TypeError(f"factors must be a mapping of axis to factor, got {factors!r}")
    total: FloatArray | float = 0.0
    for axis, value in values.items():
        if axis not in factors:
            raise ValueError(f"values has axis {axis!r}; the factors have {tuple(factors)}")
        k = _as_scalar(factors[axis], f"factors[{axis!r}]", positive=False)
        a = _as_finite(value, f"values[{axis!r}]")
        if np.any(a < 0.0):
            raise ValueError(f"values[{axis!r}] must be >= 0, found {a[a < 0.0].flat[0]}")
        total = total + (k * a) ** 2
    return _reduce(np.sqrt(np.asarray(total)))
