"""Full information on the road exosystem: the stationary discrete law and the paper's Theorem 1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from baselines.control.common import ComplexArray, FloatArray, checked_model, freeze
from baselines.control.exosystem import VehicleExosystem, vehicle_exosystem
from baselines.riccati import (
    ContinuousLQ,
    continuous_lq,
    harmonic_solve,
    lqr_solution,
    solve_stein,
)
from gym_suspension.physics.discrete import VehicleModel

THEOREM1_FORMS = ("exact", "published")
"""``exact``: the corrected Theorem 1; ``published``: as printed (see :func:`theorem1`)."""

_RESIDUAL_RTOL = 1e-8


@dataclass(frozen=True, eq=False)
class VehicleFullInformation:
    """Stationary law ``u = -K x - Kw w`` for the measured road exosystem ``w`` (2M,).

    Attributes
    ----------
    K : (m, n) ndarray
    Kw : (m, 2M) ndarray
        Feedforward on ``w`` (N per m and per m/s).
    P : (n, n) ndarray
    Pxw : (n, 2M) ndarray
        Cross term of the value function ``x'Px + 2x'Pxw w + w'Pww w``.
    poles : (n,) complex ndarray
        ``eig(Ad - Bd K)``.
    gamma : float
    """

    K: FloatArray
    Kw: FloatArray
    P: FloatArray
    Pxw: FloatArray
    poles: npt.NDArray[np.complex128]
    gamma: float


def discrete_full_information(
    model: VehicleModel, exo: VehicleExosystem | None = None, gamma: float = 1.0
) -> VehicleFullInformation:
    """Stationary optimal law when the road exosystem state of every track is measured.

    The Bellman equation for ``V = x'Px + 2x'Pxw w + w'Pww w`` with ``x_{k+1} = Ad x +
    Bd u + Gamma w`` and ``w_{k+1} = Phi w`` gives the LQR ``P, K`` (the road does not
    change the quadratic part), ``Hu = R + gamma Bd'P Bd``, ``Acl = Ad - Bd K``, and from
    the terms in ``x`` and ``w``

        Pxw - gamma Acl' Pxw Phi = gamma Acl' P Gamma + (Sxr - K'Sur) H        (Stein)
        Kw  = Hu^-1 (gamma Bd'(P Gamma + Pxw Phi) + Sur H).

    The road-height terms add ``(Sxr - K'Sur) H`` to the Stein equation and ``Sur H`` to
    the gain; with them zero this is the plain-matrix law of the quarter car (tested).
    At ``gamma = 1`` the total cost diverges but ``Pxw`` is finite (Acl stable,
    ``|eig(Phi)| = 1``) and the law minimises the average cost.

    Parameters
    ----------
    model : VehicleModel
    exo : VehicleExosystem, optional
        Default ``vehicle_exosystem(model)``.
    gamma : float
        Discount in (0, 1].

    Returns
    -------
    VehicleFullInformation
    """
    m = checked_model(model)
    exo = vehicle_exosystem(m) if exo is None else exo
    lq, Hu = lqr_solution(m.Ad, m.Bd, m.Q, m.R, m.N, gamma)
    g = lq.gamma
    L = (m.Ad - m.Bd @ lq.K).T
    rhs = g * L @ lq.P @ exo.Gamma + (m.Sxr - lq.K.T @ m.Sur) @ exo.heights
    Pxw = solve_stein(L, exo.Phi, rhs, g)
    Kw = np.linalg.solve(Hu, g * m.Bd.T @ (lq.P @ exo.Gamma + Pxw @ exo.Phi) + m.Sur @ exo.heights)
    freeze(Pxw, Kw)
    return VehicleFullInformation(lq.K, Kw, lq.P, Pxw, lq.poles, g)


@dataclass(frozen=True, eq=False)
class VehicleTheorem1:
    """Continuous full-information law ``u = -K x - f(t) Kw w`` of Theorem 1.

    Attributes
    ----------
    K : (m, n) ndarray
        ``R^-1 (B'P1 + N')``, the continuous LQ gain with decay rate alpha.
    Kw : (m, 2M) ndarray
        ``R^-1 (B'P2 + Sur H)``.
    P1 : (n, n) ndarray
    P2 : (n, 2M) ndarray
        Solution of the feedforward Sylvester equation (see :func:`theorem1`).
    poles : (n,) complex ndarray
        ``eig(A - B K)`` (rad/s), real parts < -alpha.
    alpha : float
        Decay rate (1/s).
    form : str
        ``"exact"`` (``f = 1``) or ``"published"`` (``f(t) = exp(-alpha t)``).
    finite_horizon_limit : bool
        ``Re eig(A - BK) < -2 alpha``: the exact ``P2`` is the limit of the finite-horizon
        solution.
    residual : float
        Relative residual of the Sylvester equation.
    """

    K: FloatArray
    Kw: FloatArray
    P1: FloatArray
    P2: FloatArray
    poles: npt.NDArray[np.complex128]
    alpha: float
    form: str
    finite_horizon_limit: bool
    residual: float


def _road_sylvester_terms(
    m: VehicleModel, lq: ContinuousLQ, exo: VehicleExosystem, shift: float
) -> tuple[FloatArray, FloatArray]:
    """``(M2, E)`` of the Sylvester equation ``M2 P2 + P2 G + E = 0`` for ``P2``."""
    v = m.vehicle
    n = v.n_states
    M2 = (v.A - v.B @ lq.K).T + shift * np.eye(n)
    E = lq.P @ (v.E @ exo.velocities + v.Eh @ exo.heights) + (m.Sxr - lq.K.T @ m.Sur) @ exo.heights
    return M2, E


def _check_sylvester_solvable(
    M2: FloatArray, w: FloatArray, poles: ComplexArray, alpha: float, shift: float
) -> None:
    """Raise when a closed-loop pole plus the shift equals some ``+-i w_j``: no ``P2``."""
    gap = np.min(np.abs(np.linalg.eigvals(M2)[:, None] - 1j * np.r_[w, -w][None, :]))
    if gap <= 1e-10 * max(1.0, float(np.abs(poles).max()), float(w.max())):
        raise ValueError(
            f"no P2 for alpha={alpha}: a closed-loop pole + {shift:g} equals -eig(G) "
            f"(gap {gap:.3e})"
        )


def _road_sylvester(
    M2: FloatArray, E: FloatArray, exo: VehicleExosystem
) -> tuple[FloatArray, float]:
    """``(P2, relative residual)`` of ``M2 P2 + P2 G + E = 0``, per harmonic; checked."""
    w = exo.frequencies
    Mh = w.size
    e_xi, e_dxi = E[:, :Mh].T, E[:, Mh:].T  # (M, n)
    # Column pair (a_j, b_j) on (xi_j, dxi_j): M2 a - w^2 b = -e_xi, M2 b + a = -e_dxi.
    rhs = np.stack([-(e_xi @ M2.T) - w[:, None] ** 2 * e_dxi, e_xi - e_dxi @ M2.T], -1)
    sol = harmonic_solve(M2, w, rhs)
    P2 = np.concatenate([sol[..., 0].T, sol[..., 1].T], axis=1)
    residual = float(
        np.linalg.norm(M2 @ P2 + P2 @ exo.G + E) / max(np.linalg.norm(E), np.finfo(float).tiny)
    )
    if residual > _RESIDUAL_RTOL:
        raise ValueError(f"the Sylvester solution is inaccurate (relative residual {residual:.2e})")
    return P2, residual


def theorem1(
    model: VehicleModel,
    exo: VehicleExosystem | None = None,
    alpha: float = 0.0,
    form: str = "exact",
) -> VehicleTheorem1:
    """The paper's Theorem 1 for any vehicle: continuous LQ with decay rate + road feedforward.

    Minimises ``int exp(2 alpha t) c(t) dt`` for ``dx/dt = A x + B u + (E Hv + Eh H) w``,
    ``dw/dt = G w``, with the continuous stage cost ``c`` (the same ``Q, N, R, Sxr, Sur,
    Srr``). In the scaled variables ``e^{alpha t} (x, u, w)`` the problem is stationary; the
    HJB equation for ``V = x'P1 x + 2x'P2 w + ...`` gives the shifted Riccati equation of
    :func:`baselines.lq.continuous_lq` for ``P1`` and, from the terms in ``x`` and ``w``,

        exact:      (A - BK + 2 alpha I)' P2 + P2 G + P1 (E Hv + Eh H) + (Sxr - K'Sur) H = 0
        published:  (A - BK +   alpha I)' P2 + P2 G + (same)                          = 0

    with ``u = -K x - R^-1 (B'P2 + Sur H) w``. "exact" is the corrected theorem
    (:func:`baselines.lq.exact_feedforward`); "published" the printed per-harmonic
    solution, whose feedforward is faded by ``exp(-alpha t)`` (t since the episode start)
    when applied (:func:`baselines.lq.published_feedforward`). The two agree at alpha = 0.
    For the quarter car (``Eh = 0``, no road terms, one contact) these are the quarter
    car's laws (tested). Solved per harmonic (2 x 2 blocks of ``G``).

    Parameters
    ----------
    model : VehicleModel
        Supplies the continuous vehicle and the cost.
    exo : VehicleExosystem, optional
        Default ``vehicle_exosystem(model)``.
    alpha : float
        Decay rate >= 0 (1/s).
    form : str
        One of :data:`THEOREM1_FORMS`.

    Returns
    -------
    VehicleTheorem1

    Raises
    ------
    ValueError
        On a bad form or alpha, or when the Sylvester equation is singular (a closed-loop
        pole plus the shift equals some ``+-i w_j``).
    """
    m = checked_model(model)
    if form not in THEOREM1_FORMS:
        raise ValueError(f"form must be one of {THEOREM1_FORMS}, got {form!r}")
    exo = vehicle_exosystem(m) if exo is None else exo
    v = m.vehicle
    lq = continuous_lq(v.A, v.B, m.Q, m.R, m.N, alpha=alpha)
    alpha = lq.alpha
    shift = 2.0 * alpha if form == "exact" else alpha
    M2, E = _road_sylvester_terms(m, lq, exo, shift)
    _check_sylvester_solvable(M2, exo.frequencies, lq.poles, alpha, shift)
    P2, residual = _road_sylvester(M2, E, exo)
    Kw = np.linalg.solve(m.R, v.B.T @ P2 + m.Sur @ exo.heights)
    freeze(P2, Kw)
    limit = bool(np.all(lq.poles.real < -2.0 * alpha))
    return VehicleTheorem1(lq.K, Kw, lq.P, P2, lq.poles, alpha, form, limit, residual)


__all__ = [
    "THEOREM1_FORMS",
    "VehicleFullInformation",
    "VehicleTheorem1",
    "discrete_full_information",
    "theorem1",
]
