"""Quarter-car state-space model (paper eq. 6, corrected), exact discretisation and costs.

State ``x = [xs - xu, xu - xr, dxs/dt, dxu/dt]`` (suspension deflection, tyre
deflection, body velocity, wheel velocity), input ``u`` the actuator force (N) acting
between the masses, disturbance ``p = dxr/dt`` the road velocity (m/s)::

    dx/dt = A x + B u + D p,        y_c = C x + Du u,   y_c = [ddxs, xs - xu, xu - xr]

Every function here is a pure array function. The quarter car's description
(:mod:`gym_suspension.vehicles.quarter`) is built from these matrices; its exact
discretisation (:mod:`gym_suspension.physics.exact`) and its step
(:mod:`gym_suspension.physics.step`, compiled in ``physics/_kernel.c``) are the family's.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gym_suspension.physics.cost import CostWeights
from gym_suspension.vehicles.quarter_params import QuarterCarParams

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

STATE_NAMES = ("susp_defl", "tire_defl", "body_vel", "wheel_vel")
OUTPUT_NAMES = ("body_acc", "susp_defl", "tire_defl")


def continuous_matrices(params: QuarterCarParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return ``(A, B, D)`` of eq. (6) with the paper's typos in B and D corrected.

    Returns
    -------
    A : (4, 4) ndarray, 1/s and 1/s^2 entries.
    B : (4,) ndarray, input column (1/kg).
    D : (4,) ndarray, road-velocity column (dimensionless and 1/s).
    """
    ms, mu, ks, kt, bs, bt = params.ms, params.mu, params.ks, params.kt, params.bs, params.bt
    A = np.array(
        [
            [0.0, 0.0, 1.0, -1.0],
            [0.0, 0.0, 0.0, 1.0],
            [-ks / ms, 0.0, -bs / ms, bs / ms],
            [ks / mu, -kt / mu, bs / mu, -(bt + bs) / mu],
        ]
    )
    B = np.array([0.0, 0.0, 1.0 / ms, -1.0 / mu])
    D = np.array([0.0, -1.0, 0.0, bt / mu])
    return A, B, D


def output_matrices(params: QuarterCarParams) -> tuple[FloatArray, FloatArray]:
    """Return ``(C, Du)`` with ``y_c = C x + Du u = [body acc, susp defl, tyre defl]``."""
    ms, ks, bs = params.ms, params.ks, params.bs
    C = np.array(
        [
            [-ks / ms, 0.0, -bs / ms, bs / ms],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ]
    )
    Du = np.array([1.0 / ms, 0.0, 0.0])
    return C, Du


def cost_matrices(
    params: QuarterCarParams, weights: CostWeights
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Stage-cost matrices ``(Q, N, R)``: ``c = x'Qx + 2 x'N u + u'R u``.

    ``Q = C'WC``, ``N = C'W Du`` (the cross term from the force in body acceleration),
    ``R = Du'W Du + r``. Shapes (4, 4), (4, 1), (1, 1).
    """
    C, Du = output_matrices(params)
    W = np.diag(weights.output_weights)
    Q = C.T @ W @ C
    N = (C.T @ W @ Du)[:, None]
    R = np.array([[Du @ W @ Du + weights.force]])
    return Q, N, R


def tire_force(x: FloatArray, road_velocity: FloatArray | float, params: QuarterCarParams):
    """Dynamic tyre force relative to the static load (N, positive when unloading).

    ``kt (xu - xr) + bt (dxu - dxr)``: the tyre leaves the road when this exceeds the
    static load ``(ms + mu) g``.
    """
    return params.kt * x[1] + params.bt * (x[3] - road_velocity)


def open_loop_poles(params: QuarterCarParams) -> npt.NDArray[np.complex128]:
    """Eigenvalues of ``A`` (rad/s), sorted by imaginary part magnitude."""
    A, _, _ = continuous_matrices(params)
    eig = np.linalg.eigvals(A)
    return eig[np.argsort(np.abs(eig.imag) + 1e-9 * eig.real)]
