"""The exact stationary analysis of a law with its own state: an estimator and its law.

A Kalman filter and the law on its estimate (:mod:`baselines.observer`,
:mod:`baselines.state_lqg`) is linear too, with the estimate as a controller state ``c``:

    u_k = -(Dx x_k + Dr r_k + Cc c_k),      c_{k+1} = Ac c_k + Bx x_k + Br r_k,

``r_k`` (q,) the road heights under the contacts. On the harmonic road the closed loop
``s = [x; c]`` obeys ``s_{k+1} = Acl s_k + b_k`` with

    Acl = [[Ad - Bd Dx, -Bd Cc], [Bx, Ac]],     b_k = [d_k - Bd Dr r_k; Br r_k],

``d_k = Gamma w_k``. On the env's deterministic harmonic road such a filter, with its
internal model of every harmonic, would in infinite time learn the phases and approach
full information, which no episode shows; its cost is therefore taken on the Gaussian road
the filter is designed for (:func:`gauss_markov_cost`: each harmonic a narrow-band process
of time constant ``tau``), where it is the law's exact H2 cost. The closed loop has some
hundreds of states (a pair per road harmonic in the estimate), so ``Acl`` is brought to
complex Schur form once, ``Acl = Z T Z^H``: every harmonic's cross-covariance with the
state is then one triangular solve, and the diagonal of ``T`` gives the closed-loop poles.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from baselines.control.common import ComplexArray, FloatArray, checked_model, freeze
from baselines.control.exosystem import vehicle_exosystem
from gym_suspension.physics.discrete import VehicleModel


@dataclass(frozen=True, eq=False)
class DynamicLaw:
    """``u_k = -(Dx x_k + Dr r_k + Cc c_k)``, ``c_{k+1} = Ac c_k + Bx x_k + Br r_k``.

    Attributes
    ----------
    Ac : (nc, nc) ndarray
    Bx : (nc, n) ndarray
    Br : (nc, q) ndarray
    Cc : (m, nc) ndarray
    Dx : (m, n) ndarray
    Dr : (m, q) ndarray
        SI for ``x``, ``r`` (m) and ``u`` (N); ``c`` in the law's own units.
    """

    Ac: FloatArray
    Bx: FloatArray
    Br: FloatArray
    Cc: FloatArray
    Dx: FloatArray
    Dr: FloatArray


def estimator_law(
    F: FloatArray,
    H: FloatArray,
    L: FloatArray,
    K: FloatArray,
    B: FloatArray,
    Mx: FloatArray,
    Mr: FloatArray,
) -> DynamicLaw:
    """The law ``u = -K z_post`` of a steady-state Kalman filter as a :class:`DynamicLaw`.

    The filter's prior ``z`` (nz,) is the controller state: the reading ``y = Mx x + Mr r``
    (terms in the last force cancel against the filter's own prediction of them) updates it
    to ``z_post = z + L (y - H z)``, the force is ``u = -K z_post`` and the next prior
    ``F z_post + B u``. ``F`` (nz, nz), ``H`` (p, nz), ``L`` (nz, p), ``K`` (m, nz),
    ``B`` (nz, m), ``Mx`` (p, n), ``Mr`` (p, q), all in the filter's units.
    """
    P = np.eye(F.shape[0]) - L @ H
    Lx, Lr = L @ Mx, L @ Mr
    G = F - B @ K
    law = DynamicLaw(Ac=G @ P, Bx=G @ Lx, Br=G @ Lr, Cc=K @ P, Dx=K @ Lx, Dr=K @ Lr)
    freeze(law.Ac, law.Bx, law.Br, law.Cc, law.Dx, law.Dr)
    return law


def _closed_loop(model: VehicleModel, law: DynamicLaw) -> FloatArray:
    """``Acl`` (n + nc, n + nc) of the module docstring."""
    Ad, Bd = model.Ad, model.Bd
    top = np.hstack([Ad - Bd @ law.Dx, -Bd @ law.Cc])
    return np.vstack([top, np.hstack([law.Bx, law.Ac])])


def _check_law(model: VehicleModel, law: DynamicLaw) -> None:
    if not isinstance(law, DynamicLaw):
        raise TypeError(f"law must be a DynamicLaw, got {type(law).__name__}")
    v = model.vehicle
    n, m, q, nc = v.n_states, v.n_inputs, v.n_contacts, law.Ac.shape[0]
    shapes = {"Ac": (nc, nc), "Bx": (nc, n), "Br": (nc, q), "Cc": (m, nc), "Dx": (m, n),
              "Dr": (m, q)}  # fmt: skip
    for name, shape in shapes.items():
        if getattr(law, name).shape != shape:
            raise ValueError(
                f"law.{name} must have shape {shape} for the {v.name} vehicle, got "
                f"{getattr(law, name).shape}"
            )


def _road_input(
    model: VehicleModel, law: DynamicLaw, expand: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(Bw (n + nc, 2M'), Hh (q, 2M'))``: how the road ``w'`` (the exosystem's ``w = expand
    w'``) drives the closed loop ``[x; c]``, and the heights under the contacts."""
    exo = vehicle_exosystem(model)
    Gamma, Hh = exo.Gamma @ expand, exo.heights @ expand
    Bw = np.vstack([Gamma - model.Bd @ (law.Dr @ Hh), law.Br @ Hh])
    return Bw, Hh


def _state_road_covariance(
    schur: tuple[ComplexArray, ComplexArray],
    Bw: FloatArray,
    lam: ComplexArray,
    w: FloatArray,
    var: FloatArray,
) -> FloatArray:
    """``E[s w']`` (N, 2M) of ``s_{k+1} = Acl s_k + Bw w_k`` (``Acl = Z T Z^H``) driven by the
    road ``w_{k+1} = rho Phi w_k + e_k`` of stationary variances ``var`` (2M,), ``lam``
    (M,) ``rho e^{i w_j dt}``.

    ``X = Acl X (rho Phi)' + Bw Sigma (rho Phi)'``; per harmonic, ``(rho Phi_j)'`` has the
    eigenvector ``[1, -i / w_j]`` at ``lambda = rho e^{i w_j dt}``, so ``y = X [1, -i/w_j]'``
    solves ``(I - lambda Acl) y = lambda Bw Sigma [1, -i/w_j]'``: one triangular solve in
    the Schur basis. ``X``'s columns are ``Re y`` (``xi_j``) and ``-w_j Im y`` (``dxi_j``).
    """
    T, Z = schur
    M = w.size
    rhs = lam * (Bw[:, :M] * var[:M] - 1j * Bw[:, M:] * (var[M:] / w))
    rhs = Z.conj().T @ rhs
    eye = np.eye(T.shape[0])
    y = np.empty_like(rhs)
    for j in range(M):
        y[:, j] = sla.solve_triangular(eye - lam[j] * T, rhs[:, j], check_finite=False)
    y = Z @ y
    return np.hstack([y.real, -w * y.imag])


_COST_CACHE_SIZE = 16
_cost_cache: dict[str, float] = {}
"""Costs of :func:`gauss_markov_cost` by the digest of everything they depend on: an
evaluation asks for the same configuration's J° again and again (its report, each score
of a policy, each re-evaluation), and each costs seconds on the larger vehicles."""


def _cost_key(model: VehicleModel, law: DynamicLaw, *values: object) -> str:
    """SHA-1 of what the cost depends on: the model's discrete matrices, weights, harmonic
    grid, per-harmonic road gains, contact phases and delays (the exosystem), the contacts'
    tracks, the vehicle's output maps, the law's matrices and ``values`` (the road's
    amplitudes, time constant and coherence)."""
    digest = hashlib.sha1()
    v = model.vehicle
    arrays = [model.Ad, model.Bd, model.W, model.frequencies, model.gains, model.contact_phase,
              model.delays, v.tracks, v.C, v.Du, v.Dr, model.dt, model.weights.force]  # fmt: skip
    arrays += [getattr(law, f.name) for f in fields(law)]
    for value in (*arrays, *values):
        a = np.ascontiguousarray(value)
        digest.update(f"{a.dtype.str}{a.shape}".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def gauss_markov_cost(
    model: VehicleModel,
    law: DynamicLaw,
    amplitudes: npt.ArrayLike,
    road_time_constant: float,
    coherent_tracks: bool = False,
) -> float:
    """Exact stationary expected stage cost of ``law`` on the Gaussian road of the spectrum.

    The road is the filters' model (:mod:`baselines.observer`): each harmonic of each track
    a narrow-band Gauss-Markov process, ``w_{k+1} = rho Phi w_k + e_k`` with
    ``rho = exp(-dt / road_time_constant)`` and the random-phase road's variances
    ``a_j^2 / 2`` (height) and ``(a_j w_j)^2 / 2`` (velocity), its spectrum the road's lines
    broadened to a width ``1 / road_time_constant``; independent tracks, or with
    ``coherent_tracks`` one road under both. For a law that estimates this road (a Kalman
    filter designed on it) this is its exact H2 cost, the one it minimises; a static law
    (``nc = 0``) tends to :func:`baselines.control.stationary_cost` as the time constant
    grows (tested). The closed loop ``[x; c; w]`` is linear: with ``s = [x; c]``,
    ``E[s w']`` by :func:`_state_road_covariance`, ``E[s s']`` by a Stein equation
    (``scipy.linalg.solve_discrete_lyapunov``), and the cost is the trace of the stage
    cost's quadratic form against them. Infinite when the closed loop is unstable; forces
    unclipped. Kept for the same inputs (by value) within a process.
    """
    m = checked_model(model)
    _check_law(m, law)
    tau = float(road_time_constant)
    if not (np.isfinite(tau) and tau > 0.0):
        raise ValueError(f"road_time_constant must be finite and > 0 s, got {road_time_constant!r}")
    key = _cost_key(m, law, amplitudes, tau, bool(coherent_tracks))
    if key not in _cost_cache:
        if len(_cost_cache) >= _COST_CACHE_SIZE:
            _cost_cache.pop(next(iter(_cost_cache)))
        _cost_cache[key] = _stationary_gauss_markov(m, law, amplitudes, tau, coherent_tracks)
    return _cost_cache[key]


def _stationary_gauss_markov(
    m: VehicleModel, law: DynamicLaw, amplitudes: npt.ArrayLike, tau: float, coherent_tracks: bool
) -> float:
    """:func:`gauss_markov_cost` of checked inputs, computed."""
    v = m.vehicle
    T = 1 if coherent_tracks else v.n_tracks
    h = m.frequencies.size
    expand = np.eye(2 * h * v.n_tracks)
    if v.n_tracks > T:  # one road under every track: the tracks' columns summed
        expand = np.kron(np.eye(2), np.kron(np.ones((v.n_tracks, 1)), np.eye(h)))
    A = _closed_loop(m, law)
    schur = sla.schur(A, output="complex")
    if np.max(np.abs(np.diag(schur[0]))) >= 1.0:
        return float("inf")
    Bw, Hh = _road_input(m, law, expand)
    a, w = np.tile(np.asarray(amplitudes, dtype=float), T), np.tile(m.frequencies, T)
    var = np.concatenate([a**2, (a * w) ** 2]) / 2.0
    lam = np.exp(-m.dt / tau) * np.exp(1j * w * m.dt)
    Ssw = _state_road_covariance(schur, Bw, lam, w, var)
    Qs = A @ Ssw @ Bw.T
    Qs = Qs + Qs.T + (Bw * var) @ Bw.T
    Sss = sla.solve_discrete_lyapunov(A, 0.5 * (Qs + Qs.T))
    nc = law.Ac.shape[0]
    Us = np.hstack([-law.Dx, -law.Cc])  # u = Us s + Uw w
    Uw = -law.Dr @ Hh
    Ys = np.hstack([v.C, np.zeros((v.C.shape[0], nc))]) + v.Du @ Us
    Yw = v.Dr @ Hh + v.Du @ Uw
    weights = np.concatenate([m.W, np.full(v.n_inputs, m.weights.force)])
    Os, Ow = np.vstack([Ys, Us]), np.vstack([Yw, Uw])
    quad = (
        np.einsum("ij,jk,ik->i", Os, Sss, Os)
        + 2.0 * np.einsum("ij,jk,ik->i", Os, Ssw, Ow)
        + np.einsum("ij,j,ij->i", Ow, var, Ow)
    )
    return float(weights @ quad)


__all__ = ["DynamicLaw", "estimator_law", "gauss_markov_cost"]
