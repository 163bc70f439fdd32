"""The road exosystem of every track of a vehicle: its matrices, its state, its features."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from baselines.control.common import FloatArray, checked_model, freeze
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.exact import exosystem_transition


@dataclass(frozen=True, eq=False)
class VehicleExosystem:
    """The road of every track as one exosystem ``w_{k+1} = Phi w_k`` (see module doc).

    Attributes
    ----------
    frequencies : (M,) ndarray
        rad/s of harmonic ``t h + j`` (the model's ``h`` frequencies tiled per track).
    tracks : (M,) ndarray of int
        Track of each harmonic.
    Gamma : (n, 2M) ndarray
        ``d_k = Gamma w_k`` (state units per m and per m/s).
    Phi, G : (2M, 2M) ndarray
        Discrete transition over ``dt`` and continuous matrix ``[[0, I], [-W^2, 0]]``.
    heights, velocities : (q, 2M) ndarray
        ``r = H w`` (m) and ``p = Hv w`` (m/s) under the contacts.
    """

    frequencies: FloatArray
    tracks: npt.NDArray[np.intp]
    Gamma: FloatArray
    Phi: FloatArray
    G: FloatArray
    heights: FloatArray
    velocities: FloatArray

    @property
    def n_harmonics(self) -> int:
        """``M``: harmonics of all tracks."""
        return int(self.frequencies.size)


def vehicle_exosystem(model: VehicleModel) -> VehicleExosystem:
    """The stacked road exosystem of ``model`` (all tracks, delayed contacts)."""
    model = checked_model(model)
    v = model.vehicle
    w, T = model.frequencies, v.n_tracks
    h, M = w.size, w.size * T
    wt = np.tile(w, T)
    tracks = np.repeat(np.arange(T), h)
    g = model.gains.transpose(2, 0, 1).reshape(M, v.n_states)  # (t, j) -> t h + j
    Gamma = np.concatenate([-(g.imag * wt[:, None]).T, g.real.T], axis=1)
    H = np.zeros((v.n_contacts, 2 * M))
    Hv = np.zeros((v.n_contacts, 2 * M))
    for c, contact in enumerate(v.contacts):
        cols = slice(contact.track * h, (contact.track + 1) * h)
        phase = w * model.delays[c]
        H[c, cols] = np.cos(phase)
        H[c, M:][cols] = -np.sin(phase) / w
        Hv[c, cols] = w * np.sin(phase)
        Hv[c, M:][cols] = np.cos(phase)
    G = np.zeros((2 * M, 2 * M))
    G[:M, M:] = np.eye(M)
    G[M:, :M] = -np.diag(wt**2)
    Phi = exosystem_transition(wt, model.dt)
    freeze(wt, tracks, Gamma, Phi, G, H, Hv)
    return VehicleExosystem(wt, tracks, Gamma, Phi, G, H, Hv)


def exosystem_state(
    amplitudes: npt.ArrayLike, frequencies: npt.ArrayLike, phases: npt.ArrayLike, time: float
) -> FloatArray:
    """``w`` (2M,) at ``time`` (s) of the road with ``phases`` (n_tracks, h) (rad)."""
    a = np.asarray(amplitudes, dtype=float)
    w = np.asarray(frequencies, dtype=float)
    theta = np.atleast_2d(np.asarray(phases, dtype=float))
    if theta.shape[1:] != w.shape or a.shape != w.shape:
        raise ValueError(
            f"phases must have shape (n_tracks, {w.size}) and amplitudes ({w.size},), got "
            f"{theta.shape} and {a.shape}"
        )
    angle = w * float(time) + theta
    return np.concatenate([(a * np.sin(angle)).ravel(), (a * w * np.cos(angle)).ravel()])


def decode_exosystem_features(
    features: npt.ArrayLike, amplitudes: FloatArray, frequencies: FloatArray, n_tracks: int
) -> FloatArray:
    """``w`` (B, 2M) from the ``full`` observation's road features (B, 2 h n_tracks).

    The env writes per track ``[sin(w_j t + theta_tj)]_j`` then ``[cos(...)]_j``; ``xi``
    is ``a sin``, ``dxi`` is ``a w cos``.
    """
    f = np.asarray(features, dtype=float)
    h = np.size(frequencies)
    if f.ndim != 2 or f.shape[1] != 2 * h * n_tracks:
        raise ValueError(
            f"features must have shape (B, {2 * h * n_tracks}) (2 h n_tracks), got {f.shape}"
        )
    f = f.reshape(f.shape[0], n_tracks, 2, h)
    xi = f[:, :, 0, :] * amplitudes
    dxi = f[:, :, 1, :] * (amplitudes * frequencies)
    return np.concatenate([xi.reshape(f.shape[0], -1), dxi.reshape(f.shape[0], -1)], axis=1)


__all__ = [
    "VehicleExosystem",
    "decode_exosystem_features",
    "exosystem_state",
    "vehicle_exosystem",
]
