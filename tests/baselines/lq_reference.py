"""Reference syntheses of the discrete LQ laws on plain matrices, for the tests.

The library's laws work on a vehicle model (:mod:`baselines.control`); these are the
same laws written on ``(Ad, Bd, Q, R, N)`` alone, without the road-height terms, an
independent route the tests check the library against on the quarter car.
Stage cost ``c_k = x_k'Q x_k + 2 x_k'N u_k + u_k'R u_k`` at the start of step k.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral

import numpy as np
import scipy.linalg as sla

from baselines.riccati import (
    as_matrix,
    checked_cost,
    checked_plant,
    frozen,
    lqr_solution,
    solve_stein,
    symmetric,
)


@dataclass(frozen=True, eq=False)
class DiscreteFullInformation:
    """Stationary law ``u_k = -K x_k - Kw w_k`` for a measured exosystem state.

    Attributes
    ----------
    K, P, poles, gamma
        As in :class:`DiscreteLQ`.
    Kw : ndarray, shape (nu, 2m)
        Exosystem feedforward gain.
    Pxw : ndarray, shape (n, 2m)
        Cross term of the value function ``x'P x + 2 x'Pxw w + (terms in w only)``.
    """

    K: np.ndarray
    Kw: np.ndarray
    P: np.ndarray
    Pxw: np.ndarray
    poles: np.ndarray
    gamma: float


def discrete_full_information(
    Ad: object,
    Bd: object,
    Gamma: object,
    Phi: object,
    Q: object,
    R: object,
    N: object = None,
    gamma: float = 1.0,
) -> DiscreteFullInformation:
    """Stationary optimal law for a plant driven by a known discrete exosystem.

    Minimizes ``J = sum_{k>=0} gamma^k c_k`` subject to ``x_{k+1} = Ad x_k + Bd u_k +
    Gamma w_k``, ``w_{k+1} = Phi w_k`` (``w_k`` measured).  The Bellman equation for
    ``V = x'P x + 2 x'Pxw w + w'Pww w`` gives the LQR ``P``, the Stein equation
    ``Pxw = gamma Acl'(P Gamma + Pxw Phi)`` with ``Acl = Ad - Bd K``, and
    ``Kw = Hu^-1 gamma Bd'(P Gamma + Pxw Phi)``.  At ``gamma = 1`` the total cost diverges
    but ``Pxw`` and the average cost are finite (``|eig(Phi)| = 1``, Acl stable).

    Parameters
    ----------
    Ad, Bd, Q, R, N, gamma
        As in :func:`discrete_lqr`.
    Gamma : array_like, shape (n, 2m)
        Exosystem-to-state map over one step, state units per unit of ``w``.
    Phi : array_like, shape (2m, 2m)
        Exosystem transition ``expm(G dt)``.  With diagonal quadrants (ordering
        ``[xi, dxi]``) the Stein equation is solved per 2 x 2 block, else by complex Schur.

    Returns
    -------
    DiscreteFullInformation
        ``K``, ``Kw``, ``P``, ``Pxw``, ``poles`` and ``gamma``.
    """
    Ad, Bd = checked_plant(Ad, Bd)
    Phi = as_matrix("Phi", Phi, square=True)
    Gamma = as_matrix("Gamma", Gamma, rows=Ad.shape[0], cols=Phi.shape[0], column=True)
    lq, Hu = lqr_solution(Ad, Bd, Q, R, N, gamma)
    L, gamma = (Ad - Bd @ lq.K).T, lq.gamma
    Pxw = frozen(solve_stein(L, Phi, gamma * L @ lq.P @ Gamma, gamma))
    Kw = frozen(np.linalg.solve(Hu, gamma * Bd.T @ (lq.P @ Gamma + Pxw @ Phi)))
    return DiscreteFullInformation(lq.K, Kw, lq.P, Pxw, lq.poles, gamma)


def average_cost(
    Ad: object, Bd: object, K: object, Q: object, R: object, N: object = None, *, noise_cov: object
) -> float:
    """Exact stationary average stage cost of ``u = -K x`` under white disturbance.

    With ``x_{k+1} = (Ad - Bd K) x_k + e_k`` and ``E[e_k e_k'] = W``, the covariance solves
    ``S = Acl S Acl' + W`` and ``lim E[c_k] = trace((Q - N K - K'N' + K'R K) S)``.

    Parameters
    ----------
    Ad, Bd, Q, R, N
        As in :func:`discrete_lqr`.
    K : array_like, shape (nu, n)
        Any stabilizing feedback gain.
    noise_cov : array_like, shape (n, n)
        Symmetric PSD disturbance covariance ``W``, squared state units.

    Returns
    -------
    cost : float
        Average cost per step.
    """
    Ad, Bd = checked_plant(Ad, Bd)
    n, nu = Bd.shape
    Q, R, N = checked_cost(Q, R, N, n, nu)
    K = as_matrix("K", K, rows=nu, cols=n)
    W = symmetric("noise_cov", as_matrix("noise_cov", noise_cov, rows=n, cols=n))
    if np.linalg.eigvalsh(W).min() < -1e-10 * np.linalg.norm(W):
        raise ValueError(f"noise_cov must be PSD; eigenvalues {np.linalg.eigvalsh(W)}")
    Acl = Ad - Bd @ K
    radius = np.abs(np.linalg.eigvals(Acl)).max()
    if radius >= 1.0:
        raise ValueError(f"K must stabilize Ad - Bd K; spectral radius is {radius:.6g}")
    S = sla.solve_discrete_lyapunov(Acl, W)
    return float(np.trace((Q - N @ K - K.T @ N.T + K.T @ R @ K) @ S))


@dataclass(frozen=True, eq=False)
class PreviewLQ:
    """Preview law ``u_k = -K x_k - sum_{i<H} Kp[i] v_{k+i}``.

    Attributes
    ----------
    K, P, poles, gamma
        As in :class:`DiscreteLQ`.
    Kp : ndarray, shape (H, nu)
        Gain on the previewed road velocity ``v_{k+i}``, input units per m/s; H = horizon.
    """

    K: np.ndarray
    Kp: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    gamma: float


def preview_lq(
    Ad: object,
    Bd: object,
    Bp: object,
    Q: object,
    R: object,
    N: object,
    horizon: int,
    gamma: float = 1.0,
) -> PreviewLQ:
    """Discrete LQ preview control of a road disturbance ``d_k = Bp v_k``.

    Information: at step k the controller knows ``x_k`` and ``v_k .. v_{k+H-1}``; later
    velocities are taken as zero-mean and independent of what is known, so they enter
    at their certainty-equivalent value 0.  The affine term of the value function,
    carried through the stationary Riccati solution, gives

        Kp[i] = gamma Hu^-1 Bd' (gamma Acl')^i P Bp,  Acl = Ad - Bd K,  Hu = R + gamma Bd'P Bd.

    The cross term ``N`` enters only through ``K`` (hence ``Acl``).  ``H = 0`` is the LQR.

    Parameters
    ----------
    Ad, Bd, Q, R, N, gamma
        As in :func:`discrete_lqr` (``N`` is positional here; pass None for zero).
    Bp : array_like, shape (n, 1) or (n,)
        State change per unit road velocity held over one step, state units per m/s.
    horizon : int
        Preview length H >= 0, steps.

    Returns
    -------
    PreviewLQ
        ``K``, ``Kp``, ``P``, ``poles`` and ``gamma``.
    """
    Ad, Bd = checked_plant(Ad, Bd)
    Bp = as_matrix("Bp", Bp, rows=Ad.shape[0], cols=1, column=True)
    if isinstance(horizon, bool) or not isinstance(horizon, Integral):
        raise TypeError(f"horizon must be an int; got {type(horizon).__name__}")
    if horizon < 0:
        raise ValueError(f"horizon must be >= 0 steps; got {horizon}")
    lq, Hu = lqr_solution(Ad, Bd, Q, R, N, gamma)
    gamma = lq.gamma
    step, z, col = gamma * (Ad - Bd @ lq.K).T, np.empty((int(horizon), Bp.size)), lq.P @ Bp[:, 0]
    for i in range(int(horizon)):
        z[i], col = col, step @ col
    Kp = frozen(z @ np.linalg.solve(Hu, gamma * Bd.T).T)
    return PreviewLQ(lq.K, Kp, lq.P, lq.poles, gamma)
