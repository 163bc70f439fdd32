"""Continuous-time LQ regulator and road-exosystem feedforward (paper's Theorem 1, corrected).

Plant ``dx/dt = A x + B u + D p``, road velocity ``p = F w``, exosystem ``dw/dt = G w`` with
``w = [xi_1..xi_m, dxi_1..dxi_m]``.  The cross term of ``x'Qx + 2x'Nu + u'Ru`` is removed by
``A~ = A - B R^-1 N'``, ``Q~ = Q - N R^-1 N'``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from baselines.riccati import (
    ContinuousLQ,
    as_matrix,
    as_real,
    as_vector,
    checked_cost,
    checked_plant,
    continuous_lq,
    frozen,
    harmonic_solve,
)

_SEPARATION_RTOL = 1e-10  # eigenvalue gap below this (relative) counts as a resonance


@dataclass(frozen=True, eq=False)
class FullInformationLQ:
    """Stationary full-information law ``u = -K x - Kw w``.

    Attributes
    ----------
    K, P1, poles, alpha
        As ``K``, ``P``, ``poles``, ``alpha`` of :class:`ContinuousLQ`.
    Kw : ndarray, shape (nu, 2m)
        Exosystem feedforward gain ``R^-1 B' P2``.
    P2 : ndarray, shape (n, 2m)
        Solution of the feedforward Sylvester equation.
    exists : bool
        ``eig(A - BK + alpha I)`` and ``-eig(G + alpha I)`` are disjoint, so ``P2`` is
        unique.  Always True on a returned result (a resonance raises ``ValueError``).
    finite_horizon_limit : bool
        ``Re eig(A - BK) < -2 alpha``: ``P2`` is the limit of the finite-horizon solution.
    """

    K: np.ndarray
    Kw: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    poles: np.ndarray
    alpha: float
    exists: bool
    finite_horizon_limit: bool


def _reuse_lq(lq: object, A, B, Q, R, N, alpha: float) -> ContinuousLQ:
    if lq is None:
        return continuous_lq(A, B, Q, R, N, alpha)
    if not isinstance(lq, ContinuousLQ):
        raise TypeError(f"lq must be a ContinuousLQ or None; got {type(lq).__name__}")
    if lq.alpha != alpha or lq.K.shape != (B.shape[1], A.shape[0]):
        raise ValueError(f"lq (alpha={lq.alpha}, K {lq.K.shape}) does not match alpha={alpha}")
    return lq


def _harmonic_frequencies(G: np.ndarray) -> np.ndarray | None:
    """Return omega_j if G = [[0, I], [-diag(omega^2), 0]] exactly, else None."""
    m = G.shape[0] // 2
    squares = -np.diag(G[m:, :m])
    if G.shape[0] % 2 or np.any(squares < 0.0):
        return None
    expected = np.block([[np.zeros((m, m)), np.eye(m)], [-np.diag(squares), np.zeros((m, m))]])
    return np.sqrt(squares) if np.array_equal(G, expected) else None


def _check_separation(
    lq: ContinuousLQ, G: np.ndarray, omegas: np.ndarray | None, alpha: float
) -> None:
    """Raise when a closed-loop pole plus 2 alpha meets ``-eig(G)``: ``P2`` does not exist."""
    exo = np.linalg.eigvals(G) if omegas is None else np.r_[1j * omegas, -1j * omegas]
    gap = np.abs((lq.poles + alpha)[:, np.newaxis] + (exo + alpha)).min()
    if gap <= _SEPARATION_RTOL * max(1.0, np.abs(lq.poles).max(), np.abs(exo).max()):
        raise ValueError(f"no P2: a closed-loop pole + 2 alpha hits -eig(G) (gap {gap:.3e})")


def _feedforward_sylvester(
    M: np.ndarray, G: np.ndarray, E: np.ndarray, omegas: np.ndarray | None, alpha: float
) -> np.ndarray:
    """``P2`` solving ``M P2 + P2 (G + alpha I) + E = 0``, per harmonic when G is harmonic."""
    if omegas is None:  # no harmonic structure to exploit
        return sla.solve_sylvester(M, G + alpha * np.eye(G.shape[0]), -E)
    # A harmonic G splits into 2 x 2 blocks on (xi_j, dxi_j): m batched n x n solves replace
    # the dense Sylvester solve (~30x faster at m = 200).  With M2 = M + alpha I the columns
    # obey M2 a - w^2 b = -e_xi, M2 b + a = -e_dxi; eliminating via M2^2 + w^2 I needs no
    # inverse of M2, so w = 0 harmonics are fine.
    m, M2 = omegas.size, M + alpha * np.eye(M.shape[0])
    e_xi, e_dxi = E[:, :m].T, E[:, m:].T
    rhs = np.stack([-(e_xi @ M2.T) - omegas[:, None] ** 2 * e_dxi, e_xi - e_dxi @ M2.T], -1)
    sol = harmonic_solve(M2, omegas, rhs)
    return np.concatenate([sol[..., 0].T, sol[..., 1].T], axis=1)


def exact_feedforward(
    A: object,
    B: object,
    D: object,
    G: object,
    F: object,
    Q: object,
    R: object,
    N: object = None,
    alpha: float = 0.0,
    lq: ContinuousLQ | None = None,
) -> FullInformationLQ:
    """Exact stationary full-information law for a plant driven by an exosystem.

    Minimizes ``J = int_0^inf exp(2 alpha t) (x'Qx + 2x'Nu + u'Ru) dt`` subject to
    ``dx/dt = A x + B u + D F w``, ``dw/dt = G w`` (``w`` measured).  ``P2`` solves

        (A - B K + alpha I)' P2 + P2 (G + alpha I) + P1 D F = 0,

    and ``u = -R^-1 (B'(P1 x + P2 w) + N'x) = -K x - Kw w`` (no exp(-alpha t) factor).

    Parameters
    ----------
    A, B, Q, R, N, alpha
        As in :func:`continuous_lq`.
    D : array_like, shape (n, q) or (n,)
        Road input matrix, state rate per unit road velocity (m/s).
    G : array_like, shape (2m, 2m)
        Exosystem matrix, 1/s.
    F : array_like, shape (q, 2m) or (2m,)
        Exosystem output map, road velocity ``p = F w``.
    lq : ContinuousLQ, optional
        Precomputed :func:`continuous_lq` result for the same data and ``alpha``.

    Returns
    -------
    FullInformationLQ
        Gains ``K``, ``Kw``, ``P1``, ``P2``, poles and existence flags.

    Raises
    ------
    ValueError
        On bad shapes or weights, or when the Sylvester equation is singular.
    """
    A, B = checked_plant(A, B)
    n = A.shape[0]
    D = as_matrix("D", D, rows=n, column=True)
    G = as_matrix("G", G, square=True)
    F = as_matrix("F", F, rows=D.shape[1], cols=G.shape[0])
    alpha = as_real("alpha", alpha, lower=0.0)
    lq = _reuse_lq(lq, A, B, Q, R, N, alpha)
    _, R, _ = checked_cost(Q, R, N, n, B.shape[1])
    omegas = _harmonic_frequencies(G)
    M = (A - B @ lq.K).T + alpha * np.eye(n)
    E = lq.P @ D @ F
    _check_separation(lq, G, omegas, alpha)
    P2 = _feedforward_sylvester(M, G, E, omegas, alpha)
    Kw, limit = frozen(np.linalg.solve(R, B.T @ P2)), bool(np.all(lq.poles.real < -2 * alpha))
    return FullInformationLQ(lq.K, Kw, lq.P, frozen(P2), lq.poles, alpha, True, limit)


@dataclass(frozen=True, eq=False)
class PublishedFeedforward:
    """Per-harmonic feedforward of the paper's Theorem 1 as printed.

    Attributes
    ----------
    K, alpha
        As in :class:`ContinuousLQ`.
    P2 : ndarray, shape (m, n)
        Row j is ``P2j``, the coefficient vector of ``p_j = dxi_j``.
    P3 : ndarray, shape (m, n)
        Row j is ``P3j``, the coefficient vector of ``dp_j = -omega_j^2 xi_j``.
    omegas : ndarray, shape (m,)
        Harmonic frequencies, rad/s.
    input_map : ndarray, shape (nu, n)
        ``R^-1 B'``, mapping co-state terms to input.
    """

    K: np.ndarray
    P2: np.ndarray
    P3: np.ndarray
    omegas: np.ndarray
    input_map: np.ndarray
    alpha: float


def published_feedforward(
    A: object,
    B: object,
    D: object,
    omegas: object,
    Q: object,
    R: object,
    N: object = None,
    alpha: float = 0.0,
    lq: ContinuousLQ | None = None,
) -> PublishedFeedforward:
    """Per-harmonic feedforward vectors in the form printed in the paper.

    With ``Ac = (A - B K + alpha I)'`` and ``c = P1 D``, for each harmonic j

        (Ac^2 + omega_j^2 I) P2j = -Ac c,    (Ac^2 + omega_j^2 I) P3j = c,

    and ``u = -R^-1 (B'[P1 x + exp(-alpha t) sum_j (P2j p_j + P3j dp_j)] + N'x)``.
    This matches :func:`exact_feedforward` only at ``alpha = 0``.

    Parameters
    ----------
    A, B, Q, R, N, alpha, lq
        As in :func:`exact_feedforward`.
    D : array_like, shape (n, 1) or (n,)
        Road-velocity input matrix, state rate per m/s.
    omegas : array_like, shape (m,)
        Harmonic frequencies omega_j >= 0, rad/s.

    Returns
    -------
    PublishedFeedforward
        ``P2``, ``P3`` (one row per harmonic) and what :func:`published_gain` needs.
    """
    A, B = checked_plant(A, B)
    n = A.shape[0]
    D = as_matrix("D", D, rows=n, cols=1, column=True)
    omegas = as_vector("omegas", omegas)
    if np.any(omegas < 0.0):
        raise ValueError(f"omegas must be >= 0 rad/s; got min {omegas.min()}")
    alpha = as_real("alpha", alpha, lower=0.0)
    lq = _reuse_lq(lq, A, B, Q, R, N, alpha)
    _, R, _ = checked_cost(Q, R, N, n, B.shape[1])
    # eig(Ac) lies in Re < 0 because the poles satisfy Re < -alpha, so Ac^2 + w^2 I is regular.
    Ac = (A - B @ lq.K).T + alpha * np.eye(n)
    c = (lq.P @ D)[:, 0]
    rhs = np.broadcast_to(np.stack([-(Ac @ c), c], axis=-1), (omegas.size, n, 2))
    P2, P3 = (frozen(a.copy()) for a in np.moveaxis(harmonic_solve(Ac, omegas, rhs), -1, 0))
    input_map = frozen(np.linalg.solve(R, B.T))
    return PublishedFeedforward(lq.K, P2, P3, frozen(omegas), input_map, alpha)


def published_gain(result: PublishedFeedforward, t: float) -> np.ndarray:
    """Gain on ``w`` at time ``t`` equivalent to the published law.

    Parameters
    ----------
    result : PublishedFeedforward
        Output of :func:`published_feedforward`.
    t : float
        Time since the start of the horizon, s (>= 0).

    Returns
    -------
    Kw : ndarray, shape (nu, 2m)
        Gain in ``u = -K x - Kw w``: ``exp(-alpha t) R^-1 B' P2j`` on ``dxi_j`` and
        ``-omega_j^2 exp(-alpha t) R^-1 B' P3j`` on ``xi_j``.
    """
    if not isinstance(result, PublishedFeedforward):
        raise TypeError(f"result must be a PublishedFeedforward; got {type(result).__name__}")
    t = as_real("t", t, lower=0.0)
    on_xi = -(result.omegas**2)[:, np.newaxis] * result.P3
    gains = result.input_map @ np.concatenate([on_xi.T, result.P2.T], axis=1)
    return np.exp(-result.alpha * t) * gains


__all__ = [  # continuous_lq and the checks stay importable from here (baselines.riccati)
    "ContinuousLQ",
    "FullInformationLQ",
    "PublishedFeedforward",
    "as_matrix",
    "continuous_lq",
    "exact_feedforward",
    "frozen",
    "harmonic_solve",
    "published_feedforward",
    "published_gain",
]
