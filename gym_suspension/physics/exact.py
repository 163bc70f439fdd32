"""Exact discretisation of a linear system driven by piecewise-constant and harmonic inputs.

For ``dx/dt = A x + B u + D p`` with ``u`` held over each step of ``dt`` and a road
velocity ``p`` that is a sum of harmonics, the step's state transition, input matrix and
per-harmonic disturbance gains are closed forms (matrix exponentials and resolvents), so
every vehicle's discrete model is exact, not an integrator's approximation. The road
harmonics' own exosystem ``dw/dt = G w`` is here too.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.linalg

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


def discretize(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation: ``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A s} ds B``.

    ``B`` is one input column (n,) (returns ``Bd`` (n,)) or several (n, m).
    """
    Ad, Bd = discretize_inputs(A, np.reshape(B, (A.shape[0], -1)), dt)
    return Ad, (Bd[:, 0].copy() if np.ndim(B) == 1 else Bd)


def discretize_inputs(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """``(Ad, Bd)`` for ``B`` (n, m): one matrix exponential of ``[[A, B], [0, 0]] dt``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n].copy(), E[:n, n:].copy()


def harmonic_input_gains(
    A: FloatArray, D: FloatArray, frequencies: FloatArray, dt: float
) -> ComplexArray:
    """Per-harmonic response of one step to a complex exponential road velocity.

    For ``p(t_k + s) = Re(c e^{i w (t_k + s)})`` the exact disturbance of the step is
    ``d_k = int_0^dt e^{A (dt - s)} D p(t_k + s) ds = Re(c e^{i w t_k} h)`` with
    ``h = (i w I - A)^{-1} (e^{i w dt} I - e^{A dt}) D``.

    ``D`` is the input column (n,), or one complex column per frequency (m, n) (a
    contact's height and velocity together: ``E_c + Eh_c / (i w)``).

    Returns
    -------
    h : (m, n) complex ndarray, one row per frequency in ``frequencies`` (rad/s).
    """
    w = np.asarray(frequencies, dtype=float)
    n = A.shape[0]
    Ad = scipy.linalg.expm(A * dt)
    eye = np.eye(n)
    lhs = 1j * w[:, None, None] * eye - A  # (m, n, n)
    step = np.exp(1j * w * dt)[:, None, None] * eye - Ad
    # D (n,) is one real input column; (m, n) one complex column per frequency.
    rhs = step @ D if np.ndim(D) == 1 else np.einsum("hij,hj->hi", step, D)  # (m, n)
    eig = np.linalg.eigvals(A)
    gap = np.min(np.abs(1j * w[:, None] - eig[None, :]), axis=1)
    resonant = gap < 1e-7 * np.maximum(1.0, np.abs(w))
    h = np.empty((w.size, n), dtype=complex)
    regular = ~resonant
    if regular.any():
        h[regular] = np.linalg.solve(lhs[regular], rhs[regular][..., None])[..., 0]
    for j in np.flatnonzero(resonant):
        # An undamped mode driven at its own frequency: the resolvent is singular, so
        # integrate with the augmented matrix exponential instead.
        M = np.zeros((n + 1, n + 1), dtype=complex)
        M[:n, :n] = A
        M[:n, n] = D if np.ndim(D) == 1 else D[j]
        M[n, n] = 1j * w[j]
        h[j] = scipy.linalg.expm(M * dt)[:n, n]
    return h


def exosystem_input_matrix(h: ComplexArray, frequencies: FloatArray) -> FloatArray:
    """``Gamma`` (4, 2m) with ``d_k = Gamma w(t_k)`` for ``w = [xi_1..xi_m, dxi_1..dxi_m]``.

    Harmonic j with ``xi_j = a sin(w t + theta)`` has road velocity over the step
    ``Re((dxi_j + i w xi_j) e^{i w s})``, so its columns are ``-w Im(h_j)`` and ``Re(h_j)``.
    """
    w = np.asarray(frequencies, dtype=float)
    return np.concatenate([-(h.imag * w[:, None]).T, h.real.T], axis=1)


def exosystem_transition(frequencies: FloatArray, dt: float) -> FloatArray:
    """``Phi = e^{G dt}`` (2m, 2m) for the road exosystem ``dw/dt = G w``."""
    w = np.asarray(frequencies, dtype=float)
    m = w.size
    c, s = np.cos(w * dt), np.sin(w * dt)
    Phi = np.zeros((2 * m, 2 * m))
    idx = np.arange(m)
    Phi[idx, idx] = c
    Phi[idx, m + idx] = s / w
    Phi[m + idx, idx] = -w * s
    Phi[m + idx, m + idx] = c
    return Phi
