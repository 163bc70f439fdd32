"""Quarter-car state-space model (paper eq. 6, corrected), exact discretisation and costs.

State ``x = [xs - xu, xu - xr, dxs/dt, dxu/dt]`` (suspension deflection, tyre
deflection, body velocity, wheel velocity), input ``u`` the actuator force (N) acting
between the masses, disturbance ``p = dxr/dt`` the road velocity (m/s)::

    dx/dt = A x + B u + D p,        y_c = C x + Du u,   y_c = [ddxs, xs - xu, xu - xr]

Every function here is a pure array function. The quarter car's description
(:mod:`gym_suspension.vehicles.quarter`) is built from these matrices; its step is the
vehicle family's (:mod:`gym_suspension.physics.step`, compiled in ``physics/_kernel.c``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from gym_suspension.vehicles.quarter_params import QuarterCarParams, real_number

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


WEIGHT_LIMIT = 1e6
"""Largest cost weight taken (in its SI unit): a deflection weighed in mm^-2 is 1e6 m^-2.
With x0 and max_force <= 1e7 and bump stops <= 1e8 N/m, the outputs' squares sum to less
than ~1e27 (the full car with every state at 1e7 pressing its stops), so a stage cost stays
below ~1e33, and a reward (``reward_scale`` <= 1e4) below ~1e37: finite in float32 too."""


@dataclass(frozen=True)
class CostWeights:
    """Weights of the stage cost ``c = y_c' W y_c + r u^2`` with ``W = diag(body_acc, susp, tyre)``.

    Units: ``body_acc`` in (m/s^2)^-2, ``susp_defl`` and ``tire_defl`` in m^-2, ``force``
    in N^-2 (per actuator), ``pitch_acc`` and ``roll_acc`` (the half, full and tracked
    vehicles' body angular accelerations) in (rad/s^2)^-2. Every output of a vehicle takes
    the weight of its kind. All must be finite, >= 0 and <= :data:`WEIGHT_LIMIT` (1e6),
    and ``force`` > 0 (the LQ problem needs R > 0).
    The defaults are ``W = I`` in SI units and ``r = 1e-6``: body acceleration dominates,
    and on the default road the optimal controller still improves all three outputs over
    the passive car (see the docs' environments page, "Reward and cost").
    """

    body_acc: float = 1.0
    susp_defl: float = 1.0
    tire_defl: float = 1.0
    force: float = 1.0e-6
    pitch_acc: float = 1.0
    roll_acc: float = 1.0

    def __post_init__(self) -> None:
        for name in ("body_acc", "susp_defl", "tire_defl", "force", "pitch_acc", "roll_acc"):
            label = f"cost weight {name!r}"
            value = real_number(label, getattr(self, name), low=0.0, strict=name == "force")
            if value > WEIGHT_LIMIT:
                raise ValueError(
                    f"{label} must be <= 1e6 (the bound keeps the cost finite), got "
                    f"{getattr(self, name)!r}"
                )
            object.__setattr__(self, name, value)

    def of_kind(self, kind: str) -> float:
        """The weight of an output of ``kind`` (``pitch_acc``/``roll_acc`` in (rad/s^2)^-2)."""
        if kind == "force" or not hasattr(self, kind):
            raise ValueError(f"no output weight of kind {kind!r}")
        return float(getattr(self, kind))

    @property
    def output_weights(self) -> FloatArray:
        """Diagonal of ``W`` in the order of ``OUTPUT_NAMES``."""
        return np.array([self.body_acc, self.susp_defl, self.tire_defl])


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


def bump_stop(susp_defl: FloatArray | float, rattle_space: float) -> npt.NDArray[np.bool_]:
    """The bump-stop flag: ``|susp_defl| > rattle_space`` (m), the one rule of every step.

    The numpy reference step applies it to the suspension outputs; the compiled step makes
    the same comparison on each float.
    """
    return np.abs(susp_defl) > rattle_space
