"""LQ preview from the heights ahead of the contacts (wheelbase preview)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from baselines.control.common import FloatArray, checked_model, freeze
from baselines.riccati import (
    lqr_solution,
)
from gym_suspension.physics.discrete import VehicleModel


@dataclass(frozen=True, eq=False)
class VehiclePreview:
    """Preview law ``u = -K x - Kh eta`` on the previewed heights ``eta`` (m).

    Attributes
    ----------
    K : (m, n) ndarray
        The discrete LQR gain.
    Kh : (m, P n_tracks) ndarray
        Gain on the heights in the ``preview`` observation's order (point p of track t at
        column ``p n_tracks + t``), N per m.
    offsets : (P,) ndarray
        Time offsets of the preview points from the front contact (s).
    steps : int
        Steps ahead over which some contact's road is known.
    poles : (n,) complex ndarray
    """

    K: FloatArray
    Kh: FloatArray
    offsets: FloatArray
    steps: int
    poles: npt.NDArray[np.complex128]


def linear_height_step(model: VehicleModel) -> tuple[FloatArray, FloatArray]:
    """``(Mh, Mp)`` (n, q): the step's response to a road linear in time under each contact.

    For ``r_c(t_k + s) = h_c + s p_c`` over the step (velocity ``p_c`` constant), the exact
    disturbance is ``d_k = Mh h + Mp p``: one matrix exponential of
    ``[[A, Eh, E], [0, 0, I], [0, 0, 0]] dt``.
    """
    v = model.vehicle
    n, q = v.n_states, v.n_contacts
    Z = np.zeros((n + 2 * q, n + 2 * q))
    Z[:n, :n] = v.A
    Z[:n, n : n + q] = v.Eh
    Z[:n, n + q :] = v.E
    Z[n : n + q, n + q :] = np.eye(q)
    F = sla.expm(Z * model.dt)
    return F[:n, n : n + q].copy(), F[:n, n + q :].copy()


def _interpolation_weights(offsets: FloatArray, tau: float) -> FloatArray | None:
    """Weights (P,) of the linear interpolant at ``tau`` (s), None outside the window."""
    eps = 1e-9 * max(1.0, float(np.abs(offsets).max()))
    if tau < offsets[0] - eps or tau > offsets[-1] + eps:
        return None
    j = int(np.clip(np.searchsorted(offsets, tau, side="right") - 1, 0, offsets.size - 2))
    frac = float(np.clip((tau - offsets[j]) / (offsets[j + 1] - offsets[j]), 0.0, 1.0))
    weights = np.zeros(offsets.size)
    weights[j], weights[j + 1] = 1.0 - frac, frac
    return weights


def preview_design(model: VehicleModel, offsets: npt.ArrayLike) -> VehiclePreview:
    """LQ preview control from the heights of every track at ``offsets`` around the front.

    Information at step k: ``x_k`` and, per track, the front road height at
    ``t_k + offsets`` (``config.preview_offsets``: from behind the rearmost contact, so
    every contact's road is in the window, to ``preview_distance`` ahead). Contact c's road
    at ``t_{k+i} + s`` is its track's front road at ``t_k + i dt + s - tau_c``: it is known
    while that lies in the window (the rear wheel's for longer than the front's, the
    wheelbase preview). The road is taken linear between preview points and within a
    step, so a known step gives ``d_{k+i} = Mh h_0 + Mp (h_1 - h_0) / dt``
    (:func:`linear_height_step`) and ``r_{k+i} = h_0``; an unknown contact is taken as 0
    (mean zero, certainty equivalence). The affine recursion of
    :func:`clairvoyant_optimum` with the stationary ``P, K`` then gives a gain on the
    heights: ``v_i = P D_i + s_{i+1}``, ``s_i = Acl' v_i + (Sxr - K'Sur) R_i``,
    ``Kh = Hu^-1 (Bd' v_0 + Sur R_0)``, ``D_i, R_i`` linear in the heights.

    Parameters
    ----------
    model : VehicleModel
    offsets : (P,) array_like
        Increasing time offsets of the preview points from the front contact (s).

    Returns
    -------
    VehiclePreview
    """
    m = checked_model(model)
    tau = np.asarray(offsets, dtype=float)
    if tau.ndim != 1 or tau.size < 2 or np.any(np.diff(tau) <= 0) or not np.all(np.isfinite(tau)):
        raise ValueError(f"offsets must be >= 2 finite increasing times (s), got {offsets!r}")
    v = m.vehicle
    n, P, T = v.n_states, tau.size, v.n_tracks
    lq, Hu = lqr_solution(m.Ad, m.Bd, m.Q, m.R, m.N, 1.0)
    AclT = (m.Ad - m.Bd @ lq.K).T
    blocks = preview_blocks(m, tau)
    road = m.Sxr - lq.K.T @ m.Sur
    s = np.zeros((n, P * T))
    for D, Rr in blocks[:0:-1]:
        s = AclT @ (lq.P @ D + s) + road @ Rr
    D0, R0 = blocks[0]
    Kh = np.linalg.solve(Hu, m.Bd.T @ (lq.P @ D0 + s) + m.Sur @ R0)
    freeze(Kh)
    return VehiclePreview(lq.K, Kh, tau.copy(), len(blocks), lq.poles)


def preview_blocks(model: VehicleModel, offsets: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
    """Per step i ahead, ``(D_i (n, P T), R_i (q, P T))`` linear in the preview heights.

    ``d_{k+i} = D_i eta`` and ``r_{k+i} = R_i eta`` for the ``preview`` observation's
    heights ``eta`` (m) as :func:`preview_design` models the road (linear between the
    points and within a step, an unknown contact 0), for every step on which some
    contact's road is in the window.
    """
    m = model
    tau = np.asarray(offsets, dtype=float)
    v = m.vehicle
    n, q, T, P = v.n_states, v.n_contacts, v.n_tracks, tau.size
    Mh, Mp = linear_height_step(m)
    dt = m.dt
    blocks: list[tuple[FloatArray, FloatArray]] = []
    i = 0
    while True:
        D = np.zeros((n, P * T))
        Rr = np.zeros((q, P * T))
        known = False
        for c, contact in enumerate(v.contacts):
            w0 = _interpolation_weights(tau, i * dt - m.delays[c])
            w1 = _interpolation_weights(tau, (i + 1) * dt - m.delays[c])
            if w0 is None or w1 is None:
                continue
            known = True
            cols = np.arange(P) * T + contact.track
            D[:, cols] += np.outer(Mh[:, c], w0) + np.outer(Mp[:, c], (w1 - w0) / dt)
            Rr[c, cols] = w0
        if not known:
            break
        blocks.append((D, Rr))
        i += 1
    if not blocks:
        raise ValueError(
            f"offsets {tau} cover no step of any contact (delays {m.delays}); the window must "
            "hold the contacts' road"
        )
    return blocks


__all__ = [
    "VehiclePreview",
    "linear_height_step",
    "preview_blocks",
    "preview_design",
]
