"""The discrete LQR of a vehicle, and with the road held at the heights under the contacts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from baselines.control.common import ComplexArray, Feedforward, FloatArray, checked_model, freeze
from baselines.control.preview import linear_height_step
from baselines.riccati import (
    DiscreteLQ,
    continuous_lq,
    discrete_lqr,
    lqr_solution,
)
from gym_suspension.physics.discrete import VehicleModel


def vehicle_lqr(model: VehicleModel, gamma: float = 1.0) -> DiscreteLQ:
    """Discrete LQR ``u = -K x`` of the exact model and stage cost, discount ``gamma``.

    Road-height terms drop out: a state-feedback law takes the road as unknown with mean
    zero (certainty equivalence), so it sees ``r = 0``. ``K`` (m, n) in N per state unit.

    In absolute coordinates (half, full, tracked) this matters: the law takes a body or a
    wheel away from height 0 for a deflection, so it holds the body near height 0 against
    the road's long waves (large forces and suspension deflections at low frequency; see
    the transmissibility figure). The quarter car's LQR, in deflection coordinates, does
    not see absolute heights at all.
    """
    m = checked_model(model)
    return discrete_lqr(m.Ad, m.Bd, m.Q, m.R, m.N, gamma=gamma)


def riccati_residual(model: VehicleModel, design: DiscreteLQ) -> float:
    """Relative residual of the discrete Riccati equation of ``design`` (0 when exact)."""
    m = checked_model(model)
    P, g = design.P, design.gamma
    Hu = m.R + g * m.Bd.T @ P @ m.Bd
    L = g * m.Ad.T @ P @ m.Bd + m.N
    rhs = m.Q + g * m.Ad.T @ P @ m.Ad - L @ np.linalg.solve(Hu, L.T)
    return float(np.linalg.norm(P - rhs) / max(np.linalg.norm(P), np.finfo(float).tiny))


@dataclass(frozen=True, eq=False)
class VehicleRoadLQR:
    """``u = -K x - Kr r``: LQ on the state and the road heights under the contacts.

    Attributes
    ----------
    K : (m, n) ndarray
        The LQ state feedback (discrete LQR, or continuous with decay rate alpha).
    Kr : (m, q) ndarray
        Gain on the heights ``r`` under the contacts (N/m).
    poles : (n,) complex ndarray
        Closed-loop poles: ``eig(Ad - Bd K)`` (discrete) or ``eig(A - B K)`` (continuous).
    discrete : bool
    alpha, gamma : float
        Decay rate (continuous) and discount (discrete).
    """

    K: FloatArray
    Kr: FloatArray
    poles: npt.NDArray[np.complex128]
    discrete: bool
    alpha: float
    gamma: float


def road_lqr(
    model: VehicleModel, *, discrete: bool = True, gamma: float = 1.0, alpha: float = 0.0
) -> VehicleRoadLQR:
    """LQ with the measured road heights under the contacts, the road held at them.

    What a state-feedback design knows of the road is its height under the contacts now
    (the ``state`` observation of vehicles in absolute coordinates); certainty
    equivalence with the road velocity unknown with mean zero holds the road at those
    heights. With a constant road ``d_k = Mh r`` (:func:`linear_height_step`), the
    full-information equations with ``Phi = I``, ``Gamma = Mh``, ``H = I`` give

        discrete:   (I - gamma Acl') Pxr = gamma Acl' P Mh + (Sxr - K'Sur),
                    Kr = Hu^-1 (gamma Bd'(P Mh + Pxr) + Sur);
        continuous: (A - BK + 2 alpha I)' P2 = -(P1 Eh + Sxr - K'Sur),
                    Kr = R^-1 (B'P2 + Sur)

    (the continuous one is :func:`theorem1` at ``w = 0``, the road scaled by
    ``e^{alpha t}``). For the quarter car in deflection coordinates (no ``Eh``, no road
    terms) ``Kr = 0``: its LQR already sees the road through the tyre deflection, and in
    absolute coordinates this law is that same LQR (tested): it does not hold the body at
    height 0 against the road's long waves as the LQR on ``x`` alone
    (:func:`vehicle_lqr`) does.
    """
    m = checked_model(model)
    v = m.vehicle
    if discrete:
        if alpha != 0.0:
            raise ValueError(f"alpha applies to discrete=False only, got alpha={alpha!r}")
        lq, Hu = lqr_solution(m.Ad, m.Bd, m.Q, m.R, m.N, gamma)
        g = lq.gamma
        Mh, _ = linear_height_step(m)
        L = (m.Ad - m.Bd @ lq.K).T
        rhs = g * L @ lq.P @ Mh + (m.Sxr - lq.K.T @ m.Sur)
        Pxr = np.linalg.solve(np.eye(v.n_states) - g * L, rhs)
        Kr = np.linalg.solve(Hu, g * m.Bd.T @ (lq.P @ Mh + Pxr) + m.Sur)
        freeze(Kr)
        return VehicleRoadLQR(lq.K, Kr, lq.poles, True, 0.0, g)
    if gamma != 1.0:
        raise ValueError(f"gamma applies to discrete=True only, got gamma={gamma!r}")
    lq = continuous_lq(v.A, v.B, m.Q, m.R, m.N, alpha=alpha)
    M2 = (v.A - v.B @ lq.K).T + 2.0 * lq.alpha * np.eye(v.n_states)
    P2 = -np.linalg.solve(M2, lq.P @ v.Eh + m.Sxr - lq.K.T @ m.Sur)
    Kr = np.linalg.solve(m.R, v.B.T @ P2 + m.Sur)
    freeze(Kr)
    return VehicleRoadLQR(lq.K, Kr, lq.poles, False, lq.alpha, 1.0)


def height_feedforward(model: VehicleModel, Kr: FloatArray) -> Feedforward:
    """:data:`Feedforward` of ``u = -Kr r``: contact c's height is ``V e^{-i w tau_c}/(i w)``."""
    v = model.vehicle
    tracks = v.tracks

    def L(frequencies: FloatArray) -> ComplexArray:
        w = np.asarray(frequencies, dtype=float)
        r = np.exp(-1j * np.multiply.outer(w, model.delays)) / (1j * w[:, None])  # (h, q)
        out = np.zeros((w.size, Kr.shape[0], v.n_tracks), dtype=complex)
        for c in range(v.n_contacts):
            out[:, :, tracks[c]] += r[:, c : c + 1] * Kr[:, c]
        return out

    return L


__all__ = [
    "VehicleRoadLQR",
    "height_feedforward",
    "riccati_residual",
    "road_lqr",
    "vehicle_lqr",
]
