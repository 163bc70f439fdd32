"""The exact frequency-domain analysis of a law linear in the state and the road."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from baselines.control.common import ComplexArray, Feedforward, FloatArray, checked_model
from baselines.control.exosystem import VehicleExosystem
from baselines.control.preview import VehiclePreview
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.exact import harmonic_input_gains
from gym_suspension.vehicles.description import LinearVehicle, TireForce


def road_gains(model: VehicleModel, frequencies: npt.ArrayLike) -> ComplexArray:
    """``g`` (h, n, n_tracks): the step's response per unit road-velocity coefficient.

    As ``model.gains`` (:mod:`gym_suspension.physics.discrete`) but at any frequencies
    (rad/s, > 0): ``d_k = Re(V e^{i w t_k} g_t)`` for track t's front road velocity
    ``Re(V e^{iwt})``.
    """
    m = checked_model(model)
    v = m.vehicle
    w = np.asarray(frequencies, dtype=float).ravel()
    if np.any(w <= 0) or not np.all(np.isfinite(w)):
        raise ValueError("frequencies must be finite and > 0 rad/s")
    gains = np.zeros((w.size, v.n_states, v.n_tracks), dtype=complex)
    for c, contact in enumerate(v.contacts):
        column = v.E[:, c][None, :] + v.Eh[:, c][None, :] / (1j * w[:, None])
        h = harmonic_input_gains(v.A, column, w, m.dt) * np.exp(-1j * w * m.delays[c])[:, None]
        gains[:, :, contact.track] += h
    return gains


@dataclass(frozen=True)
class HarmonicResponse:
    """Stationary response per unit road-velocity coefficient ``V`` of each track.

    ``X`` (h, n, T), ``U`` (h, m, T), ``Y`` (h, p, T), ``r`` (h, q, T) complex: for track
    t's road velocity ``Re(V e^{iwt})`` (and the other tracks flat) the closed loop settles
    at ``x_k = Re(V X[..., t] e^{i w t_k})``, likewise ``u``, the outputs ``y`` and the
    contact heights ``r``.
    """

    frequencies: FloatArray
    X: ComplexArray
    U: ComplexArray
    Y: ComplexArray
    r: ComplexArray


def closed_loop_response(
    model: VehicleModel,
    K: npt.ArrayLike | None = None,
    feedforward: Feedforward | None = None,
    frequencies: npt.ArrayLike | None = None,
) -> HarmonicResponse:
    """Exact steady state of ``u_k = -K x_k - Re(L V e^{i w t_k})`` on a harmonic road.

    ``(e^{i w dt} I - Acl) X = g - Bd L`` with ``Acl = Ad - Bd K`` and ``g`` from
    :func:`road_gains` (the contacts' delays are in ``g``); ``U = -K X - L``,
    ``Y = C X + Du U + Dr r``, ``r_c = e^{-i w tau_c} / (i w)`` on contact c's track.
    Exact at the sample instants (the env's step) for the zero-order-hold forces.

    Parameters
    ----------
    model : VehicleModel
    K : (m, n) array_like, optional
        State feedback (default 0: passive).
    feedforward : callable, optional
        :data:`Feedforward` of a law that sees the road (default none).
    frequencies : (h,) array_like, optional
        rad/s (default the model's harmonics).
    """
    m = checked_model(model)
    v = m.vehicle
    n, nu, T = v.n_states, v.n_inputs, v.n_tracks
    w = m.frequencies if frequencies is None else np.asarray(frequencies, dtype=float).ravel()
    K = np.zeros((nu, n)) if K is None else np.asarray(K, dtype=float)
    if K.shape != (nu, n):
        raise ValueError(f"K must have shape ({nu}, {n}), got {K.shape}")
    g = m.gains if frequencies is None else road_gains(m, w)
    L = np.zeros((w.size, nu, T), dtype=complex) if feedforward is None else feedforward(w)
    if L.shape != (w.size, nu, T):
        raise ValueError(f"feedforward must return shape {(w.size, nu, T)}, got {L.shape}")
    Acl = m.Ad - m.Bd @ K
    lhs = np.exp(1j * w * m.dt)[:, None, None] * np.eye(n) - Acl
    X = np.linalg.solve(lhs, g - m.Bd @ L)
    U = -(K @ X) - L
    r = np.zeros((w.size, v.n_contacts, T), dtype=complex)
    phase = np.exp(-1j * np.multiply.outer(w, m.delays)) / (1j * w[:, None])  # (h, q)
    for c, contact in enumerate(v.contacts):
        r[:, c, contact.track] = phase[:, c]
    Y = v.C @ X + v.Du @ U + v.Dr @ r
    return HarmonicResponse(w, X, U, Y, r)


def stationary_cost(
    model: VehicleModel,
    K: npt.ArrayLike | None,
    feedforward: Feedforward | None,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
) -> float:
    """Exact stationary mean stage cost of a linear law on the model's harmonic road.

    Harmonic j has velocity coefficient ``a_j w_j`` per track; distinct harmonics are
    orthogonal over the road period (on the step grid), so the mean cost is ``1/2 sum_j
    a_j^2 w_j^2 (sum_i W_i |Y_ij|^2 + rho |U_j|^2)`` (``rho`` the force weight): exactly
    the mean over an episode in steady state for one track (any phases; tested), and for
    independent tracks its expectation over the random phases (the two tracks' harmonic j
    share a frequency: powers add on average); ``coherent_tracks`` sums the tracks'
    responses first. Infinite when unstable.
    """
    m = checked_model(model)
    if K is not None and np.max(np.abs(np.linalg.eigvals(m.Ad - m.Bd @ np.asarray(K)))) >= 1.0:
        return float("inf")
    return response_cost(m, closed_loop_response(m, K, feedforward), amplitudes, coherent_tracks)


def response_cost(
    model: VehicleModel,
    resp: HarmonicResponse,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
) -> float:
    """The stationary mean stage cost of a closed loop's harmonic response ``resp`` on the
    road of ``amplitudes`` (m): :func:`stationary_cost`'s sum over the harmonics."""
    Y, U = resp.Y, resp.U
    if coherent_tracks:
        Y, U = Y.sum(axis=2, keepdims=True), U.sum(axis=2, keepdims=True)
    V2 = (np.asarray(amplitudes, dtype=float) * model.frequencies) ** 2
    per = np.einsum("i,hit->h", model.W, np.abs(Y) ** 2) + model.weights.force * np.sum(
        np.abs(U) ** 2, axis=(1, 2)
    )
    return float(0.5 * V2 @ per)


def transmissibility(
    model: VehicleModel,
    frequencies_hz: npt.ArrayLike,
    K: npt.ArrayLike | None = None,
    feedforward: Feedforward | None = None,
    track: int = 0,
) -> dict[str, FloatArray]:
    """|output| per unit road input on ``track`` (the others flat) of a linear law.

    ``K`` the state feedback (default passive), ``feedforward`` a :data:`Feedforward`
    defined at every frequency (the preview law's is; the full-information law's exists
    at the road's harmonics only).

    Body accelerations per unit road *acceleration* (heave dimensionless, pitch and roll
    rad/m: tends to the rigid-body response at low frequency), deflections per unit road
    height (m/m); the states per unit road height under ``"state:<name>"``. Exact for the
    sampled closed loop (:func:`closed_loop_response`).

    Returns
    -------
    dict
        Output name -> (f,) magnitudes, and ``"frequency_hz"``.
    """
    m = checked_model(model)
    v = m.vehicle
    if not isinstance(track, (int, np.integer)) or not 0 <= track < v.n_tracks:
        raise ValueError(f"track must be an int in [0, {v.n_tracks}), got {track!r}")
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    w = 2.0 * np.pi * f
    resp = closed_loop_response(m, K, feedforward, w)
    per_height = 1j * w  # V of a unit road height
    out: dict[str, FloatArray] = {"frequency_hz": f}
    for i, (name, kind) in enumerate(zip(v.outputs, v.output_kinds, strict=True)):
        value = np.abs(resp.Y[:, i, track] * per_height)
        if kind.endswith("_acc"):  # accelerations, ISO-weighted ones too, over road acc
            value = value / w**2
        out[name] = value
    for i, name in enumerate(v.states):
        out[f"state:{name}"] = np.abs(resp.X[:, i, track] * per_height)
    return out


def heave_acc_psd(
    model: VehicleModel,
    K: npt.ArrayLike | None,
    feedforward: Feedforward | None,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
    output: str = "heave_acc",
) -> tuple[FloatArray, FloatArray]:
    """Exact one-sided PSD of ``output`` ((m/s^2)^2/Hz) at the road's harmonics.

    Harmonic j carries the power ``a_j^2 w_j^2 |Y_j|^2 / 2`` per track (summed over
    independent tracks) in a band of ``w_1 / (2 pi)`` Hz, the harmonic spacing: this is
    ``|H(f)|^2`` times the road's PSD, the expected periodogram over the random phases.

    Returns ``(frequency_hz (h,), psd (h,))``.
    """
    m = checked_model(model)
    v = m.vehicle
    if output not in v.outputs:
        raise ValueError(f"output must be one of {v.outputs}, got {output!r}")
    resp = closed_loop_response(m, K, feedforward)
    Y = resp.Y[:, v.outputs.index(output), :]
    if coherent_tracks:
        Y = Y.sum(axis=1, keepdims=True)
    V2 = (np.asarray(amplitudes, dtype=float) * m.frequencies) ** 2
    df = m.frequencies[0] / (2.0 * np.pi)
    return m.frequencies / (2.0 * np.pi), 0.5 * V2 * np.sum(np.abs(Y) ** 2, axis=1) / df


def exosystem_feedforward(exo: VehicleExosystem, Kw: FloatArray, n_tracks: int) -> Feedforward:
    """:data:`Feedforward` of ``u = -Kw w`` (at the exosystem's own harmonics only).

    Per unit velocity coefficient of harmonic (t, j): ``xi = V / (i w)``, ``dxi = V``.
    """
    M = exo.n_harmonics
    h = M // n_tracks

    def L(frequencies: FloatArray) -> ComplexArray:
        w = exo.frequencies[:h]
        if frequencies.shape != w.shape or not np.allclose(frequencies, w, rtol=1e-12, atol=0):
            raise ValueError("a full-information law is defined at the road's harmonics only")
        out = np.empty((h, Kw.shape[0], n_tracks), dtype=complex)
        for t in range(n_tracks):
            cols = slice(t * h, (t + 1) * h)
            out[:, :, t] = (Kw[:, :M][:, cols] / (1j * w) + Kw[:, M:][:, cols]).T
        return out

    return L


def preview_feedforward(design: VehiclePreview, n_tracks: int) -> Feedforward:
    """:data:`Feedforward` of ``u = -Kh eta``: height ``V e^{i w tau_p} / (i w)`` at point p."""

    def L(frequencies: FloatArray) -> ComplexArray:
        w = np.asarray(frequencies, dtype=float)
        ahead = np.exp(1j * np.multiply.outer(w, design.offsets)) / (1j * w[:, None])  # (h, P)
        Kh = design.Kh.reshape(design.Kh.shape[0], design.offsets.size, n_tracks)  # (m, P, T)
        return np.einsum("mpt,hp->hmt", Kh, ahead)

    return L


def stationary_rms(
    model: VehicleModel,
    K: npt.ArrayLike | None,
    feedforward: Feedforward | None,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
) -> dict[str, FloatArray]:
    """Exact stationary RMS of a linear law's outputs (p,) and forces (m,) on the road.

    As :func:`stationary_cost`: ``RMS^2 = 1/2 sum_j a_j^2 w_j^2 |Y_j|^2`` summed over
    independent tracks. Returns ``{"outputs": (p,), "forces": (m,), "cost": ()}``.
    """
    m = checked_model(model)
    resp = closed_loop_response(m, K, feedforward)
    Y, U = resp.Y, resp.U
    if coherent_tracks:
        Y, U = Y.sum(axis=2, keepdims=True), U.sum(axis=2, keepdims=True)
    V2 = (np.asarray(amplitudes, dtype=float) * m.frequencies) ** 2
    y2 = 0.5 * np.einsum("h,hit->i", V2, np.abs(Y) ** 2)
    u2 = 0.5 * np.einsum("h,hit->i", V2, np.abs(U) ** 2)
    cost = float(m.W @ y2 + m.weights.force * u2.sum())
    return {"outputs": np.sqrt(y2), "forces": np.sqrt(u2), "cost": np.array(cost)}


def without_pitch(vehicle: LinearVehicle) -> LinearVehicle:
    """``vehicle`` with its body pitch locked (``theta = 0``): a pitch-free comparison.

    The pitch coordinate and its rate are dropped with the pitch equation; with the
    diagonal mass matrix of :mod:`gym_suspension.vehicles.mechanics` the remaining
    equations are exactly those of the constrained body (the constraint moment acts on the
    pitch equation only). The ``pitch_acc`` output goes too.
    """
    if not isinstance(vehicle, LinearVehicle):
        raise TypeError(f"vehicle must be a LinearVehicle, got {type(vehicle).__name__}")
    if "pitch" not in vehicle.states or "pitch_rate" not in vehicle.states:
        raise ValueError(
            f"vehicle must have the states 'pitch' and 'pitch_rate', got {vehicle.states}"
        )
    kinds = zip(vehicle.outputs, vehicle.output_kinds, strict=True)
    weighted = [o for o, k in kinds if k.startswith("weighted_")]
    if weighted:
        raise ValueError(
            "vehicle must have no ISO 2631 weighting filters (their states are driven by the "
            f"pitch it drops; build it with cost_weighting='none'), got the outputs {weighted}"
        )
    keep = [i for i, s in enumerate(vehicle.states) if s not in ("pitch", "pitch_rate")]
    rows = [i for i, k in enumerate(vehicle.output_kinds) if k != "pitch_acc"]
    v = vehicle
    A = v.A[np.ix_(keep, keep)]
    Bv = v.body_velocity[:, keep]
    return dataclasses.replace(
        v,
        name=f"{v.name}_no_pitch",
        A=A,
        B=v.B[keep],
        E=v.E[keep],
        Eh=v.Eh[keep],
        C=v.C[np.ix_(rows, keep)],
        Du=v.Du[rows],
        Dr=v.Dr[rows],
        states=tuple(v.states[i] for i in keep),
        outputs=tuple(v.outputs[i] for i in rows),
        output_kinds=tuple(v.output_kinds[i] for i in rows),
        actuator_velocity=v.actuator_velocity[:, keep],
        body_velocity=Bv,
        # The body point above each actuator accelerates as Bv dx/dt (the road acts on the
        # wheels only): Bv A x + Bv B u, now without the pitch.
        body_acc_at_actuators=(Bv @ A, Bv @ v.B[keep]),
        tire=TireForce(v.tire.Tx[:, keep], v.tire.Th, v.tire.Tv, v.tire.static_load),
    )


__all__ = [
    "HarmonicResponse",
    "closed_loop_response",
    "exosystem_feedforward",
    "heave_acc_psd",
    "preview_feedforward",
    "response_cost",
    "road_gains",
    "stationary_cost",
    "stationary_rms",
    "transmissibility",
    "without_pitch",
]
