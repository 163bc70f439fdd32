"""The discrete quarter car of one configuration, in v1's names, and its road inputs.

:class:`DiscreteModel` collects the quarter car's matrices (exact ZOH discretisation,
outputs, costs, per-harmonic road gains) as its analytic baselines read them
(``env.unwrapped.model``, ``config.model``); :func:`episode_inputs` turns road phases
into the per-step sequences of one or many episodes with a single inverse FFT. The envs
step the family's model of the same car (``vehicle_model``,
:class:`~gym_suspension.physics.discrete.VehicleModel`), whose matrices and road
sequences are these bit for bit (tests/gym_suspension/test_vehicle_core.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.exact import (
    discretize,
    exosystem_input_matrix,
    exosystem_transition,
    harmonic_input_gains,
)
from gym_suspension.physics.quarter_dynamics import (
    continuous_matrices,
    cost_matrices,
    output_matrices,
)
from gym_suspension.road.random_phase import (
    harmonic_series,
    velocity_coefficients,
)
from gym_suspension.vehicles.quarter_params import QuarterCarParams

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """Exact discrete-time quarter car for one parameter set, step and road spectrum.

    ``x_{k+1} = Ad x_k + Bd u_k + d_k`` where ``d_k`` is the exact integral of the road
    velocity over step k, ``y_c = C x + Du u``, stage cost ``x'Qx + 2x'Nu + u'Ru``.
    ``gains[j]`` maps harmonic j of the road velocity to ``d_k`` (see
    :func:`gym_suspension.physics.exact.harmonic_input_gains`).
    """

    params: QuarterCarParams
    dt: float
    weights: CostWeights
    frequencies: FloatArray
    A: FloatArray
    B: FloatArray
    D: FloatArray
    Ad: FloatArray
    Bd: FloatArray
    C: FloatArray
    Du: FloatArray
    Q: FloatArray
    N: FloatArray
    R: FloatArray
    gains: npt.NDArray[np.complex128]

    @classmethod
    def build(
        cls,
        params: QuarterCarParams,
        dt: float,
        weights: CostWeights,
        frequencies: FloatArray,
    ) -> DiscreteModel:
        A, B, D = continuous_matrices(params)
        Ad, Bd = discretize(A, B, dt)
        C, Du = output_matrices(params)
        Q, N, R = cost_matrices(params, weights)
        frequencies = np.asarray(frequencies, dtype=float)
        gains = harmonic_input_gains(A, D, frequencies, dt)
        for array in (A, B, D, Ad, Bd, C, Du, Q, N, R, gains, frequencies):
            array.setflags(write=False)
        return cls(params, float(dt), weights, frequencies, A, B, D, Ad, Bd, C, Du, Q, N, R, gains)

    def exosystem_input_matrix(self) -> FloatArray:
        """``Gamma`` (4, 2m): ``d_k = Gamma w(t_k)`` for the exosystem state ``w``."""
        return exosystem_input_matrix(self.gains, self.frequencies)

    def exosystem_transition(self) -> FloatArray:
        """``Phi`` (2m, 2m): ``w(t_{k+1}) = Phi w(t_k)``."""
        return exosystem_transition(self.frequencies, self.dt)

    def passive_rms(self, amplitudes: FloatArray) -> FloatArray:
        """Stationary RMS of ``[x1, x2, x3, x4, body_acc]`` of the passive car (u = 0).

        Exact for the harmonic road: each harmonic of road velocity ``a_j w_j`` passes
        through ``(i w_j I - A)^{-1} D``; the harmonics are orthogonal over one period.
        """
        w = self.frequencies
        n = self.A.shape[0]
        resolvent = 1j * w[:, None, None] * np.eye(n) - self.A
        H = np.linalg.solve(resolvent, np.broadcast_to(self.D, (w.size, n))[..., None])[..., 0]
        H_acc = H @ self.C[0]
        H_all = np.concatenate([H, H_acc[:, None]], axis=1) * (amplitudes * w)[:, None]
        return np.sqrt(0.5 * np.sum(np.abs(H_all) ** 2, axis=0))


@dataclass(frozen=True, eq=False)
class EpisodeInputs:
    """Per-step road sequences of one or many episodes (time on the first axis).

    ``height`` and ``velocity`` (T, ...) at the step start times, ``disturbance``
    (T, 4, ...) the exact per-step input ``d_k``, ``preview`` (T, P, ...) road heights at
    the requested time offsets ahead of each step start.
    """

    height: FloatArray
    velocity: FloatArray
    disturbance: FloatArray
    preview: FloatArray | None


def _flat_roads(
    model: DiscreteModel, phases: FloatArray, gains: npt.NDArray[np.complex128] | None
) -> tuple[FloatArray, npt.NDArray[np.complex128], tuple[int, ...]]:
    """``(phases (m, roads), gains (m, 4, roads), batch shape)``: the roads on one flat axis."""
    phases = np.asarray(phases, dtype=float)
    batch = phases.shape[1:]
    m = phases.shape[0]
    flat = phases.reshape(m, -1)
    g = model.gains if gains is None else np.asarray(gains)
    g = g.reshape(m, 4, -1)
    return flat, g, batch


def _road_coefficients(
    model: DiscreteModel, amplitudes: FloatArray, flat: FloatArray
) -> tuple[npt.NDArray[np.complex128], npt.NDArray[np.complex128]]:
    """``(velocity, height)`` complex coefficients per harmonic and road."""
    vel = velocity_coefficients(amplitudes, model.frequencies, flat)
    # The height's coefficients are the velocity's divided by i w (a sin = Re(-i a e^{i.})).
    hgt = vel * (-1j / model.frequencies)[:, None]
    return vel, hgt


def _input_coefficients(
    model: DiscreteModel,
    vel: npt.NDArray[np.complex128],
    hgt: npt.NDArray[np.complex128],
    g: npt.NDArray[np.complex128],
    preview_offsets: FloatArray | None,
) -> tuple[npt.NDArray[np.complex128], int]:
    """``(coefficients (m, 4 + P, roads), P)``: per harmonic, the disturbance's and previews'.

    The disturbance's are the road velocity's times the gains, the preview's the height's
    shifted by each offset ahead.
    """
    tau = None if preview_offsets is None else np.asarray(preview_offsets, dtype=float)
    n_preview = 0 if tau is None else tau.size
    shift = None if tau is None else np.exp(1j * np.multiply.outer(model.frequencies, tau))
    parts = [vel[:, None] * g]
    if n_preview:
        parts.append(hgt[:, None] * shift[:, :, None])
    coefficients = parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)
    return coefficients, n_preview


def _unflatten(a: npt.NDArray[Any], batch: tuple[int, ...]) -> npt.NDArray[Any]:
    """``a`` with its flat trailing road axis restored to the phases' batch shape."""
    return a.reshape(a.shape[:-1] + batch)


def episode_inputs(
    model: DiscreteModel,
    amplitudes: FloatArray,
    phases: FloatArray,
    n_steps: int,
    preview_offsets: FloatArray | None = None,
    gains: npt.NDArray[np.complex128] | None = None,
    *,
    workers: int | None = None,
    work: dict[Any, npt.NDArray[Any]] | None = None,
    single_precision_road: bool = False,
) -> EpisodeInputs:
    """Road height, velocity, exact disturbance and preview for ``n_steps`` step starts.

    Parameters
    ----------
    model : DiscreteModel
        Supplies ``dt``, the harmonic frequencies and (unless ``gains`` is given) the
        per-harmonic road gains.
    amplitudes : (m,) ndarray, m.
    phases : (m,) or (m, n) ndarray, rad; a trailing axis makes ``n`` independent roads.
    n_steps : int
        Number of step start times ``t_k = k dt``, k = 0..n_steps-1.
    preview_offsets : (P,) ndarray of time offsets (s) ahead of ``t_k``, optional.
    gains : (m, 4) or (m, 4, n) complex ndarray, optional
        Per-road gains when the roads are driven by cars with different parameters.
    workers : int, optional
        Threads of the inverse FFT (see :func:`scipy.fft.irfft`).
    work : dict, optional
        Where zeroed spectrum buffers are kept for reuse across calls (only the
        harmonics' bins are written, so they stay zero elsewhere).
    single_precision_road : bool
        Synthesise ``height`` and ``velocity`` in float32 (errors of about 1e-7 of their
        amplitude), for callers that store them so; disturbance and preview stay float64.

    The sequences come from :func:`gym_suspension.road.random_phase.harmonic_series`: inverse real
    FFTs when the harmonics sit on the bins of a time grid (a road period is a whole
    number of steps), the exact direct sum otherwise. The arrays are time-first views.
    """
    flat, g, batch = _flat_roads(model, phases, gains)
    vel, hgt = _road_coefficients(model, amplitudes, flat)
    common: dict[str, Any] = {"workers": workers, "work": work}
    road_by_time = harmonic_series(
        np.stack([hgt, vel], axis=1),
        model.frequencies,
        model.dt,
        n_steps,
        single_precision=single_precision_road,
        **common,
    )
    coefficients, n_preview = _input_coefficients(model, vel, hgt, g, preview_offsets)
    by_time = harmonic_series(coefficients, model.frequencies, model.dt, n_steps, **common)
    return EpisodeInputs(
        height=_unflatten(road_by_time[:, 0], batch),
        velocity=_unflatten(road_by_time[:, 1], batch),
        disturbance=_unflatten(by_time[:, :4], batch),
        preview=_unflatten(by_time[:, 4:], batch) if n_preview else None,
    )
