"""Shared LQ numerics of every vehicle's laws: Riccati, Stein and harmonic solvers.

One public module that the paper's Theorem 1 (:mod:`baselines.lq`), every vehicle's laws
(:mod:`baselines.control`) and the constrained optimum (:mod:`baselines.constrained`)
import, so no law reaches into another module's private helpers:

- input validation of plants and weights (:func:`checked_plant`, :func:`checked_cost`);
- the continuous LQ regulator with a decay rate (:func:`continuous_lq`, Theorem 1's
  ``P1``) and the per-harmonic solve of its feedforward (:func:`harmonic_solve`);
- the discounted discrete LQR (:func:`discrete_lqr`; :func:`lqr_solution` also returns
  ``Hu = R + gamma Bd'P Bd``), the Stein equation of the exosystem feedforward
  (:func:`solve_stein`) and the cached zero-terminal gain sequence of the finite-horizon
  optimum (:func:`gain_sequence`), and that optimum for a purely quadratic stage cost
  on plain matrices (:func:`matrix_clairvoyant_optimum`, the start of the constrained
  optimum's QP).
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import numpy as np
import scipy.linalg as sla

_SYM_RTOL = 1e-10  # asymmetry / indefiniteness tolerated as rounding, relative to the norm


def as_matrix(
    name: str,
    value: object,
    *,
    rows: int | None = None,
    cols: int | None = None,
    square: bool = False,
    column: bool = False,
) -> np.ndarray:
    """Finite 2-D float array of shape (rows, cols); 1-D input is a row (column if ``column``)."""
    raw = np.asarray(value)
    if raw.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real numeric array; got dtype {raw.dtype}")
    if raw.ndim > 2:
        raise ValueError(f"{name} must be at most 2-D; got shape {raw.shape}")
    mat = np.array(raw[:, np.newaxis] if column and raw.ndim == 1 else raw, ndmin=2, dtype=float)
    rows = mat.shape[1] if square else rows
    if (rows is not None and mat.shape[0] != rows) or (cols is not None and mat.shape[1] != cols):
        want = f"({'any' if rows is None else rows}, {'any' if cols is None else cols})"
        raise ValueError(f"{name} must have shape {want}; got {mat.shape}")
    if mat.size == 0 or not np.all(np.isfinite(mat)):
        raise ValueError(f"{name} must be non-empty and finite; got shape {mat.shape}")
    return mat


def as_vector(name: str, value: object) -> np.ndarray:
    """Coerce to a finite non-empty 1-D float array."""
    if np.ndim(value) != 1 or np.size(value) == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array; got shape {np.shape(value)}")
    return as_matrix(name, value)[0]


def as_real(
    name: str, value: object, *, lower: float, upper: float = np.inf, open_lower: bool = False
) -> float:
    """Validate a finite real scalar in [lower, upper], or (lower, upper] if ``open_lower``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number; got {type(value).__name__}")
    out = float(value)
    if not (np.isfinite(out) and lower <= out <= upper) or (open_lower and out == lower):
        interval = f"{'(' if open_lower else '['}{lower}, {upper}]"
        raise ValueError(f"{name} must be finite and lie in {interval}; got {out}")
    return out


def symmetric(name: str, mat: np.ndarray) -> np.ndarray:
    scale = max(np.linalg.norm(mat), np.finfo(float).tiny)
    if np.linalg.norm(mat - mat.T) > _SYM_RTOL * scale:
        raise ValueError(f"{name} must be symmetric")
    return 0.5 * (mat + mat.T)


def checked_plant(A: object, B: object) -> tuple[np.ndarray, np.ndarray]:
    A = as_matrix("A", A, square=True)
    return A, as_matrix("B", B, rows=A.shape[0], column=True)


def checked_cost(Q: object, R: object, N: object, n: int, nu: int) -> tuple[np.ndarray, ...]:
    """Validate the weights of x'Qx + 2x'Nu + u'Ru; a missing N becomes zeros."""
    Q = symmetric("Q", as_matrix("Q", Q, rows=n, cols=n))
    R = symmetric("R", as_matrix("R", R, rows=nu, cols=nu))
    if np.linalg.eigvalsh(R).min() <= 0.0:
        raise ValueError(f"R must be positive definite; eigenvalues {np.linalg.eigvalsh(R)}")
    N = np.zeros((n, nu)) if N is None else as_matrix("N", N, rows=n, cols=nu, column=True)
    # The stage cost is bounded below only if the Schur complement is PSD.
    Q_tilde = Q - N @ np.linalg.solve(R, N.T)
    low = np.linalg.eigvalsh(0.5 * (Q_tilde + Q_tilde.T)).min()
    if low < -_SYM_RTOL * (np.linalg.norm(Q) + np.linalg.norm(Q - Q_tilde)):
        raise ValueError(f"Q - N R^-1 N' must be positive semidefinite; min eigenvalue {low:.3e}")
    return Q, R, N


def frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ContinuousLQ:
    """Stationary continuous LQ regulator ``u = -K x``.

    Attributes
    ----------
    K : ndarray, shape (nu, n)
        State-feedback gain, input units per state unit.
    P : ndarray, shape (n, n)
        Stabilizing solution of the shifted Riccati equation (``P1`` of Theorem 1).
    poles : ndarray, shape (n,), complex
        ``eig(A - B K)`` in rad/s; all have real part < -alpha.
    alpha : float
        Prescribed decay rate, 1/s.
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    alpha: float


def continuous_lq(
    A: object, B: object, Q: object, R: object, N: object = None, alpha: float = 0.0
) -> ContinuousLQ:
    """Infinite-horizon LQ regulator with prescribed decay rate.

    Minimizes ``J = int_0^inf exp(2 alpha t) (x'Qx + 2x'Nu + u'Ru) dt`` subject to
    ``dx/dt = A x + B u``.  ``P`` solves
    ``(A~ + alpha I)'P + P(A~ + alpha I) - P B R^-1 B' P + Q~ = 0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix, 1/s.
    B : array_like, shape (n, nu) or (n,)
        Input matrix, state rate per input unit.
    Q : array_like, shape (n, n)
        Symmetric state weight, cost rate per squared state unit.
    R : array_like, shape (nu, nu) or scalar
        Symmetric positive definite input weight, cost rate per squared input unit.
    N : array_like, shape (n, nu) or (n,), optional
        Cross weight (default zero); ``Q - N R^-1 N'`` must be PSD.
    alpha : float, optional
        Decay rate >= 0, 1/s; closed-loop poles satisfy Re < -alpha.

    Returns
    -------
    ContinuousLQ
        Gain ``K = R^-1 (B'P + N')``, ``P``, ``poles`` and ``alpha``.

    Raises
    ------
    ValueError
        On bad shapes or weights, or if no stabilizing solution exists.
    """
    A, B = checked_plant(A, B)
    n, nu = B.shape
    Q, R, N = checked_cost(Q, R, N, n, nu)
    alpha = as_real("alpha", alpha, lower=0.0)
    try:
        P = sla.solve_continuous_are(A + alpha * np.eye(n), B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ValueError(f"no stabilizing Riccati solution for alpha={alpha}: {err}") from err
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P + N.T)
    poles = np.linalg.eigvals(A - B @ K)
    if np.any(poles.real >= -alpha):
        raise ValueError(f"Riccati solution does not give Re(poles) < -alpha={alpha}: {poles}")
    return ContinuousLQ(K=frozen(K), P=frozen(P), poles=frozen(poles), alpha=alpha)


def harmonic_solve(M: np.ndarray, omegas: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``(M^2 + omega_j^2 I) X_j = rhs_j`` for all harmonics j; rhs has shape (m, n, k)."""
    lhs = (M @ M)[np.newaxis] + (omegas**2)[:, np.newaxis, np.newaxis] * np.eye(M.shape[0])
    return np.linalg.solve(lhs, rhs)


_STEIN_RTOL = 1e-10  # |1 - gamma lambda mu| below this makes the Stein equation singular
_CACHE_SIZE = 8  # gain sequences kept; each is ~T (2 n nu + 2 n^2) floats
_gain_cache: dict[tuple, tuple[np.ndarray, ...]] = {}


@dataclass(frozen=True, eq=False)
class DiscreteLQ:
    """Stationary discounted discrete LQR ``u_k = -K x_k``.

    Attributes
    ----------
    K : ndarray, shape (nu, n)
        State-feedback gain.
    P : ndarray, shape (n, n)
        Value matrix: the optimal cost from ``x_0`` is ``x_0' P x_0``.
    poles : ndarray, shape (n,), complex
        ``eig(Ad - Bd K)``; ``sqrt(gamma) |poles| < 1``.
    gamma : float
        Discount factor.
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    gamma: float


def lqr_solution(Ad, Bd, Q, R, N, gamma: object) -> tuple[DiscreteLQ, np.ndarray]:
    """LQR for a validated plant; also returns ``Hu = R + gamma Bd'P Bd``."""
    Q, R, N = checked_cost(Q, R, N, *Bd.shape)
    gamma = as_real("gamma", gamma, lower=0.0, upper=1.0, open_lower=True)
    root = np.sqrt(gamma)
    try:  # discounting = the undiscounted problem for (sqrt(gamma) Ad, sqrt(gamma) Bd)
        P = sla.solve_discrete_are(root * Ad, root * Bd, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ValueError(f"no stabilizing discrete Riccati solution, gamma={gamma}: {err}") from err
    P = 0.5 * (P + P.T)
    Hu = R + gamma * Bd.T @ P @ Bd
    K = np.linalg.solve(Hu, gamma * Bd.T @ P @ Ad + N.T)
    poles = np.linalg.eigvals(Ad - Bd @ K)
    if np.any(root * np.abs(poles) >= 1.0):
        raise ValueError(f"Riccati solution is not stabilizing: poles {poles}")
    return DiscreteLQ(frozen(K), frozen(P), frozen(poles), gamma), Hu


def discrete_lqr(
    Ad: object, Bd: object, Q: object, R: object, N: object = None, gamma: float = 1.0
) -> DiscreteLQ:
    """Infinite-horizon discounted discrete LQ regulator.

    Minimizes ``J = sum_{k>=0} gamma^k (x_k'Q x_k + 2 x_k'N u_k + u_k'R u_k)`` subject to
    ``x_{k+1} = Ad x_k + Bd u_k``.  ``P`` solves
    ``P = Q + gamma Ad'P Ad - (gamma Ad'P Bd + N) Hu^-1 (gamma Bd'P Ad + N')`` with
    ``Hu = R + gamma Bd'P Bd``, and ``K = Hu^-1 (gamma Bd'P Ad + N')``.

    Parameters
    ----------
    Ad : array_like, shape (n, n)
        Discrete state matrix.
    Bd : array_like, shape (n, nu) or (n,)
        Discrete input matrix, state units per input unit.
    Q : array_like, shape (n, n)
        Symmetric state weight, cost per squared state unit.
    R : array_like, shape (nu, nu) or scalar
        Symmetric positive definite input weight, cost per squared input unit.
    N : array_like, shape (n, nu) or (n,), optional
        Cross weight (None: zero); ``Q - N R^-1 N'`` must be PSD.
    gamma : float, optional
        Discount factor in (0, 1].

    Returns
    -------
    DiscreteLQ
        ``K``, ``P``, ``poles`` and ``gamma``.
    """
    return lqr_solution(*checked_plant(Ad, Bd), Q, R, N, gamma)[0]


def solve_stein(L: np.ndarray, Phi: np.ndarray, C: np.ndarray, gamma: float) -> np.ndarray:
    """Solve ``X - gamma L X Phi = C`` for X of shape (n, 2m)."""
    n, size, m = *C.shape, Phi.shape[0] // 2
    quads = (Phi[:m, :m], Phi[:m, m:], Phi[m:, :m], Phi[m:, m:])
    blocks = None  # 2 x 2 blocks (m, 2, 2) on (xi_j, dxi_j) when every quadrant is diagonal
    if size % 2 == 0 and not any(np.any(q - np.diag(np.diag(q))) for q in quads):
        blocks = np.stack([np.diag(q) for q in quads], axis=-1).reshape(m, 2, 2)
    mu = np.linalg.eigvals(Phi) if blocks is None else np.linalg.eigvals(blocks).ravel()
    gap = np.abs(1.0 - gamma * np.outer(np.linalg.eigvals(L), mu)).min()
    if gap <= _STEIN_RTOL:
        raise ValueError(f"Stein equation is singular: gamma*eig(Acl)*eig(Phi) = 1 (gap {gap:.1e})")
    if blocks is not None:
        # Harmonic j couples only columns j and m + j: vec(L X_j Phi_j) = (Phi_j' kron L) vec X_j.
        kron = blocks.transpose(0, 2, 1)[:, :, None, :, None] * L[None, None, :, None, :]
        lhs = np.eye(2 * n) - gamma * kron.reshape(m, 2 * n, 2 * n)
        sol = np.linalg.solve(lhs, np.hstack([C[:, :m].T, C[:, m:].T])[..., None])[..., 0]
        return np.hstack([sol[:, :n].T, sol[:, n:].T])
    # Bartels-Stewart on Phi = U T U^H: column k of Y = X U needs only columns < k.
    T, U = sla.schur(Phi.astype(complex), output="complex")
    CU, Y = C @ U, np.zeros((n, size), dtype=complex)
    for k in range(size):
        rhs = CU[:, k] + gamma * L @ (Y[:, :k] @ T[:k, k])
        Y[:, k] = np.linalg.solve(np.eye(n) - gamma * T[k, k] * L, rhs)
    return (Y @ U.conj().T).real


def clear_gain_cache() -> None:
    """Forget the cached finite-horizon gain sequences (to time the Riccati recursion)."""
    _gain_cache.clear()


def gain_sequence(Ad, Bd, Q, R, N, steps: int) -> tuple[np.ndarray, ...]:
    """K_k, Hu_k^-1 Bd', P_{k+1}, Acl_k' of the zero-terminal recursion; cached (d-independent)."""
    key = (steps, Bd.shape, *(a.tobytes() for a in (Ad, Bd, Q, R, N)))
    if key in _gain_cache:
        return _gain_cache[key]
    n, nu = Bd.shape
    AB, P_next, P = np.hstack([Ad, Bd]), np.empty((steps, n, n)), np.zeros((n, n))
    ABT, eps = AB.T.copy(), 4 * np.finfo(float).eps
    # Only P is sequential and the loop is overhead-bound for small n, so it does the
    # minimum (a scalar input needs no factorization); the gains are batched afterwards.
    for k in range(steps - 1, -1, -1):
        P_next[k] = P
        W = ABT @ P @ AB  # [[Ad'P Ad, Ad'P Bd], [Bd'P Ad, Bd'P Bd]] in one product
        L, Hu = W[:n, n:] + N, R + W[n:, n:]
        P_new = Q + W[:n, :n] - L @ (L.T / Hu[0, 0] if nu == 1 else np.linalg.solve(Hu, L.T))
        if np.abs(P_new - P).max() <= eps * np.abs(P_new).max():
            P_next[:k] = P  # fixed point reached: every earlier step repeats this one
            break
        P = P_new
    W = ABT @ P_next @ AB
    rhs = np.concatenate([W[:, n:, :n] + N.T, np.broadcast_to(Bd.T, (steps, nu, n))], axis=2)
    gains = np.linalg.solve(R + W[:, n:, n:], rhs)
    K, Gff = gains[..., :n], gains[..., n:]
    AclT = (Ad[None] - Bd[None] @ K).transpose(0, 2, 1)
    if len(_gain_cache) >= _CACHE_SIZE:
        _gain_cache.pop(next(iter(_gain_cache)))
    _gain_cache[key] = tuple(frozen(a) for a in (K, Gff, P_next, AclT))
    return _gain_cache[key]


# ----- the clairvoyant optimum of a purely quadratic stage cost ---------------------------
@dataclass(frozen=True, eq=False)
class ClairvoyantSolution:
    """Exact minimum of a finite episode with a fully known disturbance sequence.

    Attributes
    ----------
    forces : ndarray, shape (T,) for a scalar input, else (T, nu)
        Optimal inputs ``u_0 .. u_{T-1}``.
    states : ndarray, shape (T + 1, n)
        States ``x_0 .. x_T``.
    stage_costs : ndarray, shape (T,)
        ``c_k`` for k = 0 .. T-1.
    total_cost, mean_cost : float
        ``J* = sum_k c_k`` and ``J* / T``.
    """

    forces: np.ndarray
    states: np.ndarray
    stage_costs: np.ndarray
    total_cost: float
    mean_cost: float


def checked_episode_problem(
    Ad: object, Bd: object, Q: object, R: object, N: object, disturbances: object, x0: object
) -> tuple[np.ndarray, ...]:
    """The data of one episode's optimum, validated: ``(Ad, Bd, Q, R, N, d (T, n), x0 (n,))``.

    Shared by the unconstrained and the constrained clairvoyant optimum.
    """
    Ad, Bd = checked_plant(Ad, Bd)
    n, nu = Bd.shape
    Q, R, N = checked_cost(Q, R, N, n, nu)
    d = as_matrix("disturbances", disturbances, cols=n, column=True)
    x0 = as_vector("x0", x0)
    if x0.size != n:
        raise ValueError(f"x0 must have shape ({n},); got {x0.shape}")
    return Ad, Bd, Q, R, N, d, x0


def matrix_clairvoyant_optimum(
    Ad: object, Bd: object, Q: object, R: object, N: object, disturbances: object, x0: object
) -> ClairvoyantSolution:
    """Minimum of ``J = sum_{k=0}^{T-1} c_k`` when ``d_0 .. d_{T-1}`` are known in advance.

    Subject to ``x_{k+1} = Ad x_k + Bd u_k + d_k``, no terminal cost.  The cost-to-go is
    ``x'P_k x + 2 s_k'x + const`` with the Riccati recursion for ``P_k`` and
    ``s_k = Acl_k'(P_{k+1} d_k + s_{k+1})``, ``s_T = 0``, ``Acl_k = Ad - Bd K_k``; the
    optimum is ``u_k = -K_k x_k - Hu_k^-1 Bd'(P_{k+1} d_k + s_{k+1})``.  ``J*`` bounds
    from below the cost of every policy, causal or not, on the same episode.

    Parameters
    ----------
    Ad, Bd, Q, R, N
        As in :func:`discrete_lqr` (``N`` is positional here; pass None for zero).
    disturbances : array_like, shape (T, n)
        ``d_k`` in state units, T >= 1.
    x0 : array_like, shape (n,)
        Initial state.

    Returns
    -------
    ClairvoyantSolution
        ``forces``, ``states``, ``stage_costs``, ``total_cost`` and ``mean_cost``.
    """
    Ad, Bd, Q, R, N, d, x0 = checked_episode_problem(Ad, Bd, Q, R, N, disturbances, x0)
    n, nu = Bd.shape
    steps = d.shape[0]
    K, Gff, P_next, AclT = gain_sequence(Ad, Bd, Q, R, N, steps)
    # Only the two recursions are sequential; everything else is batched over k.
    Pd, V, s = np.einsum("kij,kj->ki", P_next, d), np.empty((steps, n)), np.zeros(n)
    for k in range(steps - 1, -1, -1):
        V[k] = v = Pd[k] + s  # P_{k+1} d_k + s_{k+1}
        s = AclT[k] @ v
    feedforward = np.einsum("kij,kj->ki", Gff, V)
    states, drive = np.empty((steps + 1, n)), d - feedforward @ Bd.T
    states[0] = x = x0
    for k in range(steps):
        states[k + 1] = x = x @ AclT[k] + drive[k]
    forces = -np.einsum("kij,kj->ki", K, states[:-1]) - feedforward
    z = np.hstack([states[:-1], forces])
    stage = np.einsum("ki,ij,kj->k", z, np.block([[Q, N], [N.T, R]]), z)
    total = float(stage.sum())
    forces = forces[:, 0] if nu == 1 else forces
    return ClairvoyantSolution(forces, states, stage, total, total / steps)
