"""The exact discrete model of any :class:`LinearVehicle` on a harmonic road, and its inputs.

One step of length ``dt`` holds the forces (zero-order hold) and integrates the road
exactly: every contact's road is a sum of sinusoids (its track's, delayed by
``offset / speed``), and each harmonic passes through the step in closed form. With
``x_{k+1} = Ad x_k + Bd u_k + d_k``, harmonic j of track t with road-velocity coefficient
``V`` (``p(t) = Re(V e^{i w t})``) contributes

    d_k = Re(V e^{i w t_k} g_jt),   g_jt = sum_{c on t} e^{-i w tau_c} h_jc,
    h_jc = (i w I - A)^{-1} (e^{i w dt} I - e^{A dt}) (E_c + Eh_c / (i w)),

since the height under contact c is ``V e^{-i w tau_c} / (i w)`` and its velocity
``V e^{-i w tau_c}``. A delay is a phase: the step stays exact and a whole episode's input
is still one inverse FFT per state component.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.exact import discretize_inputs, harmonic_input_gains
from gym_suspension.road.random_phase import (
    fft_series_period,
    harmonic_series,
    periodic_fill,
    velocity_coefficients,
)
from gym_suspension.vehicles.description import LinearVehicle

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


def output_weights(vehicle: LinearVehicle, weights: CostWeights) -> FloatArray:
    """Diagonal of ``W`` (p,): each output's weight, by its kind. An ISO 2631-weighted
    acceleration (``weighted_body_acc``, ``weighted_pitch_acc``, ``weighted_roll_acc``)
    takes the weight of its raw kind, and the raw acceleration it weighs then takes 0."""
    kinds = vehicle.output_kinds
    weighted = {k.removeprefix("weighted_") for k in kinds if k.startswith("weighted_")}
    return np.array([
        weights.of_kind(kind.removeprefix("weighted_")) if kind.startswith("weighted_")
        else 0.0 if kind in weighted else weights.of_kind(kind)
        for kind in kinds
    ])  # fmt: skip


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """Everything a step of one vehicle configuration needs, computed once.

    Attributes
    ----------
    vehicle : LinearVehicle
    dt, speed : float
        Step (s) and driving speed (m/s).
    frequencies : (h,) ndarray, rad/s.
    Ad, Bd : (n, n), (n, m) ndarray
        Exact zero-order-hold discretisation.
    W : (p,) ndarray
        Output weights; the stage cost is ``sum W y^2 + r |u|^2``.
    Q, N, R : (n, n), (n, m), (m, m) ndarray
        ``c = x'Qx + 2 x'N u + u'R u`` (+ the road terms below).
    Sxr, Sur, Srr : (n, q), (m, q), (q, q) ndarray
        Road-height terms of the cost, ``2 x'Sxr r + 2 u'Sur r + r'Srr r`` (zero for
        vehicles in deflection coordinates).
    delays : (q,) ndarray
        Each contact's delay behind the front, ``offset / speed`` (s).
    gains : (h, n, n_tracks) complex ndarray
        ``g_jt`` above: the step's response to harmonic j of track t's road velocity.
    """

    vehicle: LinearVehicle
    dt: float
    speed: float
    frequencies: FloatArray
    weights: CostWeights
    Ad: FloatArray
    Bd: FloatArray
    W: FloatArray
    Q: FloatArray
    N: FloatArray
    R: FloatArray
    Sxr: FloatArray
    Sur: FloatArray
    Srr: FloatArray
    delays: FloatArray
    gains: ComplexArray

    @classmethod
    def build(
        cls,
        vehicle: LinearVehicle,
        dt: float,
        weights: CostWeights,
        frequencies: FloatArray,
        speed: float,
    ) -> VehicleModel:
        v = vehicle
        w = np.asarray(frequencies, dtype=float)
        Ad, Bd = discretize_inputs(v.A, v.B, dt)
        W = output_weights(v, weights)
        CW = v.C.T * W
        DW = v.Du.T * W
        Q, N = CW @ v.C, CW @ v.Du
        # (C'W) C rounds (i, j) and (j, i) apart unless W is 0 or 1; the mean is exact
        # where Q already is symmetric (the unit weights: the same bits).
        Q = 0.5 * (Q + Q.T)
        R = DW @ v.Du + weights.force * np.eye(v.n_inputs)
        Sxr, Sur, Srr = CW @ v.Dr, DW @ v.Dr, (v.Dr.T * W) @ v.Dr
        delays = v.offsets / speed
        gains = np.zeros((w.size, v.n_states, v.n_tracks), dtype=complex)
        for c, contact in enumerate(v.contacts):
            if np.any(v.Eh[:, c]):  # height and velocity: one complex column per harmonic
                column = v.E[:, c][None, :] + v.Eh[:, c][None, :] / (1j * w[:, None])
                h = harmonic_input_gains(v.A, column, w, dt)
            else:  # velocity only (deflection coordinates): the v1 computation, bit for bit
                h = harmonic_input_gains(v.A, v.E[:, c], w, dt)
            if delays[c] != 0.0:
                h = h * np.exp(-1j * w * delays[c])[:, None]
            gains[:, :, contact.track] += h
        arrays = (w, Ad, Bd, W, Q, N, R, Sxr, Sur, Srr, delays, gains)
        for array in arrays:
            array.setflags(write=False)
        return cls(v, float(dt), float(speed), w, weights, Ad, Bd, W, Q, N, R, Sxr, Sur, Srr,
                   delays, gains)  # fmt: skip

    @property
    def contact_phase(self) -> ComplexArray:
        """(h, q) ``e^{-i w_j tau_c}``: harmonic j under contact c relative to its track."""
        return np.exp(-1j * np.multiply.outer(self.frequencies, self.delays))

    def road_terms(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Sxr, Sur, Srr)`` of the road-height terms of the stage cost."""
        return self.Sxr, self.Sur, self.Srr

    # ----- stationary response of the passive vehicle (u = 0) ---------------------------
    def frequency_response(self) -> tuple[ComplexArray, ComplexArray]:
        """Per harmonic and track, the state and output response to a unit road velocity.

        Returns ``(Hx, Hy)`` of shapes (h, n, n_tracks), (h, p, n_tracks): for track t's
        road velocity ``Re(V e^{iwt})`` the passive vehicle's stationary state is
        ``Re(V Hx e^{iwt})`` and its outputs ``Re(V Hy e^{iwt})``.
        """
        v, w = self.vehicle, self.frequencies
        n, q = v.n_states, v.n_contacts
        Hc, Hy_c = self.contact_response()
        tracks = v.tracks
        Hx = np.zeros((w.size, n, v.n_tracks), dtype=complex)
        Hy = np.zeros((w.size, v.n_outputs, v.n_tracks), dtype=complex)
        for c in range(q):
            Hx[:, :, tracks[c]] += Hc[:, :, c]
            Hy[:, :, tracks[c]] += Hy_c[:, :, c]
        return Hx, Hy

    def contact_response(self) -> tuple[ComplexArray, ComplexArray]:
        """Per harmonic and contact, the state and output response to a unit road velocity.

        Returns ``(Hc, Hy_c)`` of shapes (h, n, q), (h, p, q): contact c's part of
        :meth:`frequency_response` (which sums them over each track's contacts), with the
        contact's delay behind the front one.
        """
        v, w = self.vehicle, self.frequencies
        resolvent = 1j * w[:, None, None] * np.eye(v.n_states) - v.A  # (h, n, n)
        phase = self.contact_phase  # (h, q)
        height = phase / (1j * w[:, None])  # height under each contact per unit V
        inputs = v.E[None] * phase[:, None, :] + v.Eh[None] * height[:, None, :]  # (h, n, q)
        Hc = np.linalg.solve(resolvent, inputs)  # (h, n, q): per contact
        return Hc, v.C @ Hc + v.Dr[None] * height[:, None, :]

    def contact_rms(self, amplitudes: FloatArray) -> FloatArray:
        """(n,) stationary RMS of the passive vehicle's states with every contact on its own,
        independent road of this spectrum (powers add over contacts).

        Where the one road's delays between contacts cancel a state's excitation (roll on
        identical tracks; pitch when the wavelengths divide the wheel spacing), this is what
        the contacts excite of it each on its own: a physical unit for that state.
        """
        Hc, _ = self.contact_response()
        V = (np.asarray(amplitudes, dtype=float) * self.frequencies)[:, None, None]
        return np.sqrt(0.5 * np.sum(np.abs(Hc * V) ** 2, axis=(0, 2)))

    def passive_rms(
        self, amplitudes: FloatArray, coherent_tracks: bool = False
    ) -> dict[str, FloatArray]:
        """Stationary RMS of the passive vehicle's states and outputs on this road.

        Exact for the harmonic road: harmonics are orthogonal over a road period; tracks
        are independent (powers add) unless ``coherent_tracks`` (one road under both).
        Returns ``{"states": (n,), "outputs": (p,)}``.
        """
        Hx, Hy = self.frequency_response()
        V = (np.asarray(amplitudes, dtype=float) * self.frequencies)[:, None, None]
        if coherent_tracks:
            Hx, Hy = Hx.sum(axis=2, keepdims=True), Hy.sum(axis=2, keepdims=True)
        return {
            "states": np.sqrt(0.5 * np.sum(np.abs(Hx * V) ** 2, axis=(0, 2))),
            "outputs": np.sqrt(0.5 * np.sum(np.abs(Hy * V) ** 2, axis=(0, 2))),
        }


@dataclass(frozen=True, eq=False)
class VehicleInputs:
    """Per-step road sequences of one or many episodes of a vehicle (time first).

    ``height``, ``velocity`` (T, q, ...) under each contact at the step starts,
    ``disturbance`` (T, n, ...) the exact per-step input ``d_k``, ``preview``
    (T, P, n_tracks, ...) each track's road height at the requested time offsets ahead of
    the front contact.
    """

    height: FloatArray
    velocity: FloatArray
    disturbance: FloatArray
    preview: FloatArray | None


def vehicle_inputs(
    model: VehicleModel,
    amplitudes: FloatArray,
    phases: FloatArray,
    n_steps: int,
    preview_offsets: FloatArray | None = None,
    *,
    workers: int | None = None,
    work: dict[Any, npt.NDArray[Any]] | None = None,
    single_precision_road: bool = False,
    out: VehicleInputs | None = None,
    preview_unit: float = 1.0,
) -> VehicleInputs:
    """The episode sequences for road phases ``phases`` (n_tracks, h, ...) (rad).

    Track t's road is ``sum_j a_j sin(w_j t + phases[t, j])``; each contact sees its
    track's, delayed. All sequences come from
    :func:`gym_suspension.road.random_phase.harmonic_series`
    (inverse real FFTs when the harmonics sit on the grid's bins). ``single_precision_road``
    synthesises ``height`` and ``velocity`` in float32, for callers that store them so.

    ``out`` (optional) holds the destinations, of the shapes of the returned arrays (any
    float dtype and strides, e.g. views of a vector env's time-first tables): each series
    is written straight into them (one period and its wrapped rows), with the same bits as
    a copy of the returned arrays; ``out`` is returned. The preview is divided by
    ``preview_unit`` (m) before it is stored (``preview / preview_unit`` in float64).
    """
    v = model.vehicle
    phases = _checked_phases(model, phases)
    batch = phases.shape[2:]
    q, n, n_tracks = v.n_contacts, v.n_states, v.n_tracks
    n_preview = 0 if preview_offsets is None else np.size(preview_offsets)
    if out is not None:
        _check_destinations(out, n_steps, q, n, n_preview, n_tracks, batch)
    vel, contact_vel = _velocity_coefficients(model, amplitudes, phases)
    inv_iw = (-1j / model.frequencies)[:, None, None]
    series = _SeriesMaker(model, n_steps, out is not None, workers, work)
    # Two transforms, grouped as v1 grouped them, so the quarter car's sequences keep
    # their bits: the road under the contacts, then the disturbance (and the preview).
    road = series(np.concatenate([contact_vel * inv_iw, contact_vel], axis=1),
                  single_precision_road)  # fmt: skip
    if out is not None:  # written out before the next transform reuses its buffer
        series.write(out.height, _split(road[:, :q], q, batch))
        series.write(out.velocity, _split(road[:, q:], q, batch))
    by_time = series(_input_coefficients(model, vel, inv_iw, preview_offsets), False)
    if n_preview and preview_unit != 1.0:
        by_time[:, n:] /= preview_unit  # in place (in the period buffer on the FFT path)
    if out is not None:
        series.write(out.disturbance, _split(by_time[:, :n], n, batch))
        if n_preview:
            series.write(out.preview, _split(by_time[:, n:], n_preview, n_tracks, batch))  # type: ignore[arg-type]
        return out
    return VehicleInputs(
        height=_split(road[:, :q], q, batch),
        velocity=_split(road[:, q:], q, batch),
        disturbance=_split(by_time[:, :n], n, batch),
        preview=_split(by_time[:, n:], n_preview, n_tracks, batch) if n_preview else None,
    )


def _checked_phases(model: VehicleModel, phases: FloatArray) -> FloatArray:
    """``phases`` as a float array, checked to be (n_tracks, h, ...)."""
    v = model.vehicle
    phases = np.asarray(phases, dtype=float)
    if phases.ndim < 2 or phases.shape[:2] != (v.n_tracks, model.frequencies.size):
        raise ValueError(
            f"phases must have shape ({v.n_tracks}, {model.frequencies.size}, ...) "
            f"(tracks, harmonics, ...), got {phases.shape}"
        )
    return phases


def _velocity_coefficients(
    model: VehicleModel, amplitudes: FloatArray, phases: FloatArray
) -> tuple[npt.NDArray[np.complex128], npt.NDArray[np.complex128]]:
    """Road-velocity harmonics: per track (tracks, h, B), and under each contact (h, q, B)."""
    v = model.vehicle
    h, n_tracks = model.frequencies.size, v.n_tracks
    flat = phases.reshape(n_tracks, h, -1)
    vel = np.stack([velocity_coefficients(amplitudes, model.frequencies, flat[t])
                    for t in range(n_tracks)])  # (tracks, h, B)  # fmt: skip
    contact_vel = vel[v.tracks].transpose(1, 0, 2)  # (h, q, B)
    if np.any(model.delays):
        contact_vel = contact_vel * model.contact_phase[:, :, None]
    return vel, contact_vel


def _input_coefficients(
    model: VehicleModel,
    vel: npt.NDArray[np.complex128],
    inv_iw: npt.NDArray[np.complex128],
    preview_offsets: FloatArray | None,
) -> npt.NDArray[np.complex128]:
    """(h, n + P * tracks, B): the disturbance's harmonics, then the previewed heights'."""
    n_tracks, h = vel.shape[0], vel.shape[1]
    # vel * gains in v1's operand order and layout: numpy's complex loops round by layout.
    parts = [sum(vel[t][:, None] * model.gains[:, :, t : t + 1] for t in range(n_tracks))]
    if preview_offsets is not None:
        tau = np.asarray(preview_offsets, dtype=float)
        shift = np.exp(1j * np.multiply.outer(model.frequencies, tau))  # (h, P)
        ahead = (vel.transpose(1, 0, 2) * inv_iw)[:, None] * shift[:, :, None, None]
        parts.append(ahead.reshape(h, tau.size * n_tracks, -1))  # (h, P * tracks, B)
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)


class _SeriesMaker:
    """The time series of harmonic coefficients, and their writing into destinations.

    With destinations (``periodic``) a series on the FFT grid is kept as one period (a
    view of a reused buffer) and written as that period and its wrapped rows; otherwise
    it is the whole ``n_steps`` series (the direct sum off the grid), copied.
    """

    def __init__(self, model: VehicleModel, n_steps: int, periodic: bool,
                 workers: int | None, work: dict[Any, Any] | None) -> None:  # fmt: skip
        self.model, self.n_steps, self.periodic = model, n_steps, periodic
        self.common: dict[str, Any] = {"workers": workers, "work": work}
        self.period = False  # whether the last series made is one period

    def __call__(self, coefficients: npt.NDArray[np.complex128], single: bool) -> FloatArray:
        m = self.model
        if self.periodic:
            period = fft_series_period(coefficients, m.frequencies, m.dt,
                                       single_precision=single, **self.common)  # fmt: skip
            if period is not None:
                self.period = True
                return period
        self.period = False
        return harmonic_series(coefficients, m.frequencies, m.dt, self.n_steps,
                               single_precision=single, **self.common)  # fmt: skip

    def write(self, dest: npt.NDArray[Any], series: npt.NDArray[Any]) -> None:
        if self.period:
            periodic_fill(dest, series)
        else:
            dest[...] = series


def _split(a: npt.NDArray[Any], *shape: Any) -> FloatArray:
    """(T, k, B) -> (T, *shape, *batch): the component and batch axes of a series."""
    *dims, batch = shape
    return a.reshape((a.shape[0], *dims, *batch))


def _check_destinations(out: VehicleInputs, n_steps: int, q: int, n: int, n_preview: int,
                        n_tracks: int, batch: tuple[int, ...]) -> None:  # fmt: skip
    wanted = {"height": (n_steps, q, *batch), "velocity": (n_steps, q, *batch),
              "disturbance": (n_steps, n, *batch)}  # fmt: skip
    if n_preview:
        wanted["preview"] = (n_steps, n_preview, n_tracks, *batch)
    for name, shape in wanted.items():
        dest = getattr(out, name)
        if not isinstance(dest, np.ndarray) or dest.shape != shape:
            got = getattr(dest, "shape", type(dest).__name__)
            raise ValueError(f"out.{name} must be an array of shape {shape}, got {got}")


def draw_track_phases(rng: np.random.Generator, n_tracks: int, n_harmonics: int,
                      coherent: bool) -> FloatArray:  # fmt: skip
    """(n_tracks, h) phases uniform on [0, 2 pi): one draw per track, or one shared."""
    if coherent or n_tracks == 1:
        one = rng.uniform(0.0, 2.0 * math.pi, size=n_harmonics)
        return np.broadcast_to(one, (n_tracks, n_harmonics)).copy()
    return rng.uniform(0.0, 2.0 * math.pi, size=(n_tracks, n_harmonics))
