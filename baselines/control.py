"""The discrete control laws of every vehicle from one code (MIMO, delayed contacts).

Everything here works on a :class:`~gym_suspension.physics.discrete.VehicleModel`, the
exact discrete model ``x_{k+1} = Ad x_k + Bd u_k + d_k`` of a
:class:`~gym_suspension.vehicles.description.LinearVehicle` (n states, m actuators, q road
contacts on ``n_tracks`` tracks), with the stage cost at the start of step k

    c_k = x'Qx + 2x'Nu + u'Ru + 2x'Sxr r_k + 2u'Sur r_k + r_k'Srr r_k,

``r_k`` (q,) the road heights under the contacts (m). The vehicles in absolute coordinates
(half, full, tracked) have ``Sxr != 0``: their tyre deflections ``z_u - r`` are outputs.
The quarter car (deflection coordinates) is the special case ``Sxr = Sur = Srr = 0``; on it
the continuous laws reproduce the paper's Theorem 1 of :mod:`baselines.lq` (tested).

Road exosystem
--------------
Track t's front road is ``sum_j a_j sin(w_j t + theta_tj)``. Its exosystem state is
``xi_tj = a_j sin(w_j t + theta_tj)``, ``dxi_tj = a_j w_j cos(w_j t + theta_tj)``; all
tracks are stacked track-major within each half: ``w = [xi_(t, j) ..., dxi_(t, j) ...]``
with index ``t h + j`` in each half (``M = h n_tracks`` harmonics, ``2M`` entries), so
``Phi = e^{G dt}`` has diagonal quadrants (2 x 2 blocks per harmonic, as the quarter car's).
Contact c rides track t(c) ``tau_c = offset_c / speed`` seconds behind the front:

    r_c(t)  = sum_j xi_(t(c), j)(t - tau_c)
            = sum_j cos(w_j tau_c) xi_j(t) - sin(w_j tau_c) / w_j dxi_j(t)        (H w)
    p_c(t)  = sum_j w_j sin(w_j tau_c) xi_j(t) + cos(w_j tau_c) dxi_j(t)          (Hv w)

and the exact per-step disturbance is ``d_k = Gamma w_k`` with, per harmonic (t, j),
columns ``-w_j Im(g_jt)`` (on ``xi``) and ``Re(g_jt)`` (on ``dxi``), ``g = model.gains``
(the delays are inside ``g``). So the road-height cost terms are terms in ``w``:
``2x'Sxr H w + 2u'Sur H w + w'H'Srr H w``.

Laws
----
- :func:`vehicle_lqr`: discrete LQR on ``(Ad, Bd, Q, R, N)``
  (:func:`baselines.riccati.discrete_lqr`, MIMO).
- :func:`clairvoyant_optimum`: exact finite-horizon minimum ``J*`` with the known
  ``d_k`` and ``r_k`` (backward Riccati recursion with affine terms).
- :func:`discrete_full_information`: the stationary law ``u = -K x - Kw w``.
- :func:`theorem1`: the continuous full-information law of the paper's Theorem 1 with
  decay rate alpha, exact (corrected) or as published, with the multi-contact exosystem.
- :func:`preview_design`: LQ preview from the ``preview`` observation (wheelbase preview:
  per track, heights from behind the rearmost contact to ``preview_distance`` ahead).
- :func:`skyhook_gain`: ``u_i = -c body_velocity_i x``, one ``c`` minimising the exact
  stationary cost.

and the exact frequency-domain analysis of any law that is linear in ``x`` and the road
(:func:`closed_loop_response`, :func:`stationary_cost`, :func:`transmissibility`,
:func:`heave_acc_psd`).

Elsewhere: the policies of these laws (:mod:`baselines.policies`), the LQG from the
``sensors`` observation (:mod:`baselines.observer`), the force-constrained ``J*_c``
(:func:`baselines.constrained.vehicle_constrained_optimum`) and MPC under the force
limits (:mod:`baselines.mpc`); ``J*`` here is
unconstrained, a lower bound on every clipped policy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
import scipy.optimize

from baselines.riccati import (
    ContinuousLQ,
    DiscreteLQ,
    continuous_lq,
    discrete_lqr,
    gain_sequence,
    harmonic_solve,
    lqr_solution,
    solve_stein,
)
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.quarter_dynamics import exosystem_transition, harmonic_input_gains
from gym_suspension.vehicles.description import LinearVehicle, TireForce

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

THEOREM1_FORMS = ("exact", "published")
"""``exact``: the corrected Theorem 1; ``published``: as printed (see :func:`theorem1`)."""

_RESIDUAL_RTOL = 1e-8

Feedforward = Callable[[FloatArray], ComplexArray]
"""``L(frequencies (h,)) -> (h, m, n_tracks)`` complex: the force per unit road-velocity
coefficient of each track (``u = -K x - Re(L V e^{iwt})``)."""


def _check_model(model: object) -> VehicleModel:
    if not isinstance(model, VehicleModel):
        raise TypeError(
            "model must be a VehicleModel (env.unwrapped.vehicle_model), got "
            f"{type(model).__name__}"
        )
    return model


def _frozen(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


# ----- the road exosystem of all tracks ---------------------------------------------------
@dataclass(frozen=True, eq=False)
class VehicleExosystem:
    """The road of every track as one exosystem ``w_{k+1} = Phi w_k`` (see module doc).

    Attributes
    ----------
    frequencies : (M,) ndarray
        rad/s of harmonic ``t h + j`` (the model's ``h`` frequencies tiled per track).
    tracks : (M,) ndarray of int
        Track of each harmonic.
    Gamma : (n, 2M) ndarray
        ``d_k = Gamma w_k`` (state units per m and per m/s).
    Phi, G : (2M, 2M) ndarray
        Discrete transition over ``dt`` and continuous matrix ``[[0, I], [-W^2, 0]]``.
    heights, velocities : (q, 2M) ndarray
        ``r = H w`` (m) and ``p = Hv w`` (m/s) under the contacts.
    """

    frequencies: FloatArray
    tracks: npt.NDArray[np.intp]
    Gamma: FloatArray
    Phi: FloatArray
    G: FloatArray
    heights: FloatArray
    velocities: FloatArray

    @property
    def n_harmonics(self) -> int:
        """``M``: harmonics of all tracks."""
        return int(self.frequencies.size)


def vehicle_exosystem(model: VehicleModel) -> VehicleExosystem:
    """The stacked road exosystem of ``model`` (all tracks, delayed contacts)."""
    model = _check_model(model)
    v = model.vehicle
    w, T = model.frequencies, v.n_tracks
    h, M = w.size, w.size * T
    wt = np.tile(w, T)
    tracks = np.repeat(np.arange(T), h)
    g = model.gains.transpose(2, 0, 1).reshape(M, v.n_states)  # (t, j) -> t h + j
    Gamma = np.concatenate([-(g.imag * wt[:, None]).T, g.real.T], axis=1)
    H = np.zeros((v.n_contacts, 2 * M))
    Hv = np.zeros((v.n_contacts, 2 * M))
    for c, contact in enumerate(v.contacts):
        cols = slice(contact.track * h, (contact.track + 1) * h)
        phase = w * model.delays[c]
        H[c, cols] = np.cos(phase)
        H[c, M:][cols] = -np.sin(phase) / w
        Hv[c, cols] = w * np.sin(phase)
        Hv[c, M:][cols] = np.cos(phase)
    G = np.zeros((2 * M, 2 * M))
    G[:M, M:] = np.eye(M)
    G[M:, :M] = -np.diag(wt**2)
    Phi = exosystem_transition(wt, model.dt)
    _frozen(wt, tracks, Gamma, Phi, G, H, Hv)
    return VehicleExosystem(wt, tracks, Gamma, Phi, G, H, Hv)


def exosystem_state(
    amplitudes: npt.ArrayLike, frequencies: npt.ArrayLike, phases: npt.ArrayLike, time: float
) -> FloatArray:
    """``w`` (2M,) at ``time`` (s) of the road with ``phases`` (n_tracks, h) (rad)."""
    a = np.asarray(amplitudes, dtype=float)
    w = np.asarray(frequencies, dtype=float)
    theta = np.atleast_2d(np.asarray(phases, dtype=float))
    if theta.shape[1:] != w.shape or a.shape != w.shape:
        raise ValueError(
            f"phases must have shape (n_tracks, {w.size}) and amplitudes ({w.size},), got "
            f"{theta.shape} and {a.shape}"
        )
    angle = w * float(time) + theta
    return np.concatenate([(a * np.sin(angle)).ravel(), (a * w * np.cos(angle)).ravel()])


def decode_exosystem_features(
    features: npt.ArrayLike, amplitudes: FloatArray, frequencies: FloatArray, n_tracks: int
) -> FloatArray:
    """``w`` (B, 2M) from the ``full`` observation's road features (B, 2 h n_tracks).

    The env writes per track ``[sin(w_j t + theta_tj)]_j`` then ``[cos(...)]_j``; ``xi``
    is ``a sin``, ``dxi`` is ``a w cos``.
    """
    f = np.asarray(features, dtype=float)
    h = np.size(frequencies)
    if f.ndim != 2 or f.shape[1] != 2 * h * n_tracks:
        raise ValueError(
            f"features must have shape (B, {2 * h * n_tracks}) (2 h n_tracks), got {f.shape}"
        )
    f = f.reshape(f.shape[0], n_tracks, 2, h)
    xi = f[:, :, 0, :] * amplitudes
    dxi = f[:, :, 1, :] * (amplitudes * frequencies)
    return np.concatenate([xi.reshape(f.shape[0], -1), dxi.reshape(f.shape[0], -1)], axis=1)


# ----- LQR ------------------------------------------------------------------------------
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
    m = _check_model(model)
    return discrete_lqr(m.Ad, m.Bd, m.Q, m.R, m.N, gamma=gamma)


def riccati_residual(model: VehicleModel, design: DiscreteLQ) -> float:
    """Relative residual of the discrete Riccati equation of ``design`` (0 when exact)."""
    m = _check_model(model)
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
    m = _check_model(model)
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
        _frozen(Kr)
        return VehicleRoadLQR(lq.K, Kr, lq.poles, True, 0.0, g)
    if gamma != 1.0:
        raise ValueError(f"gamma applies to discrete=True only, got gamma={gamma!r}")
    lq = continuous_lq(v.A, v.B, m.Q, m.R, m.N, alpha=alpha)
    M2 = (v.A - v.B @ lq.K).T + 2.0 * lq.alpha * np.eye(v.n_states)
    P2 = -np.linalg.solve(M2, lq.P @ v.Eh + m.Sxr - lq.K.T @ m.Sur)
    Kr = np.linalg.solve(m.R, v.B.T @ P2 + m.Sur)
    _frozen(Kr)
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


# ----- the clairvoyant optimum ------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class VehicleClairvoyant:
    """Exact minimum of one episode with its known road.

    Attributes
    ----------
    forces : (T, m) ndarray
        Optimal actuator forces ``u_0 .. u_{T-1}`` (N), never clipped.
    states : (T + 1, n) ndarray
        ``x_0 .. x_T``.
    stage_costs : (T,) ndarray
        ``c_k`` including the road-height terms.
    total_cost, mean_cost : float
        ``J* = sum_k c_k`` and ``J* / T``.
    """

    forces: FloatArray
    states: FloatArray
    stage_costs: FloatArray
    total_cost: float
    mean_cost: float


def _road_terms(model: VehicleModel) -> tuple[FloatArray, FloatArray, FloatArray]:
    return model.Sxr, model.Sur, model.Srr


def _checked_clairvoyant_episode(
    m: VehicleModel,
    disturbances: npt.ArrayLike,
    heights: npt.ArrayLike,
    x0: npt.ArrayLike | None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(d, r, x0)`` as float arrays (x0 default 0), their shapes and finiteness checked."""
    v = m.vehicle
    n, q = v.n_states, v.n_contacts
    d = np.asarray(disturbances, dtype=float)
    r = np.asarray(heights, dtype=float)
    if d.ndim != 2 or d.shape[1] != n or d.shape[0] < 1:
        raise ValueError(f"disturbances must have shape (T >= 1, {n}), got {d.shape}")
    if r.shape != (d.shape[0], q):
        raise ValueError(f"heights must have shape ({d.shape[0]}, {q}) (T, q), got {r.shape}")
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (n,):
        raise ValueError(f"x0 must have shape ({n},), got {x0.shape}")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(r)) and np.all(np.isfinite(x0))):
        raise ValueError("disturbances, heights and x0 must be finite")
    return d, r, x0


def _clairvoyant_feedforward(
    m: VehicleModel,
    d: FloatArray,
    r: FloatArray,
    K: FloatArray,
    Gff: FloatArray,
    P_next: FloatArray,
    AclT: FloatArray,
) -> FloatArray:
    """The (T, m) feedforward of the optimal forces: the backward sweep of ``s_k`` and ``v_k``."""
    T, n = d.shape
    Sxr, Sur, Srr = _road_terms(m)
    a = r @ Sxr.T  # (T, n)
    b = r @ Sur.T  # (T, m)
    has_b = bool(np.any(Sur))
    if has_b:
        Hu = m.R[None] + m.Bd.T[None] @ P_next @ m.Bd[None]
        Hb = np.linalg.solve(Hu, b[..., None])[..., 0]
        a = a - np.einsum("kin,ki->kn", K, b)  # a_k - K_k' b_k
    Pd = np.einsum("kij,kj->ki", P_next, d)
    V = np.empty((T, n))
    s = np.zeros(n)
    for k in range(T - 1, -1, -1):
        V[k] = vk = Pd[k] + s
        s = AclT[k] @ vk + a[k]
    feedforward = np.einsum("kij,kj->ki", Gff, V)
    if has_b:
        feedforward = feedforward + Hb
    return feedforward


def clairvoyant_optimum(
    model: VehicleModel,
    disturbances: npt.ArrayLike,
    heights: npt.ArrayLike,
    x0: npt.ArrayLike | None = None,
) -> VehicleClairvoyant:
    """Minimum of ``J = sum_{k<T} c_k`` over all force sequences, the road known in advance.

    With ``a_k = Sxr r_k``, ``b_k = Sur r_k`` the cost-to-go is ``x'P_k x + 2 s_k'x +
    const``: the Riccati recursion of the LQR for ``P_k`` (zero terminal cost), and

        v_k = P_{k+1} d_k + s_{k+1},    s_k = Acl_k' v_k + a_k - K_k' b_k,   s_T = 0,
        u_k = -K_k x_k - Hu_k^-1 (Bd' v_k + b_k),    Hu_k = R + Bd' P_{k+1} Bd.

    ``J*`` bounds from below the cost of every policy, causal or not, clipped or not, on
    the same episode.

    Parameters
    ----------
    model : VehicleModel
    disturbances : (T, n) array_like
        ``d_k`` (``env.unwrapped.episode_inputs.disturbance[:T]``), T >= 1.
    heights : (T, q) array_like
        ``r_k`` under the contacts (``episode_inputs.height[:T]``), m.
    x0 : (n,) array_like, optional
        Initial state (default 0).

    Returns
    -------
    VehicleClairvoyant
    """
    m = _check_model(model)
    d, r, x0 = _checked_clairvoyant_episode(m, disturbances, heights, x0)
    T, n = d.shape
    K, Gff, P_next, AclT = gain_sequence(m.Ad, m.Bd, m.Q, m.R, m.N, T)
    feedforward = _clairvoyant_feedforward(m, d, r, K, Gff, P_next, AclT)
    states = np.empty((T + 1, n))
    drive = d - feedforward @ m.Bd.T
    states[0] = x = x0
    for k in range(T):
        states[k + 1] = x = x @ AclT[k] + drive[k]
    forces = -np.einsum("kij,kj->ki", K, states[:-1]) - feedforward
    stage = stage_costs(m, states[:-1], forces, r)
    total = float(stage.sum())
    _frozen(forces, states, stage)
    return VehicleClairvoyant(forces, states, stage, total, total / T)


def stage_costs(
    model: VehicleModel, states: FloatArray, forces: FloatArray, heights: FloatArray
) -> FloatArray:
    """``c_k`` (T,) of states (T, n), forces (T, m) and contact heights (T, q)."""
    v = model.vehicle
    y = states @ v.C.T + forces @ v.Du.T + heights @ v.Dr.T
    return np.square(y) @ model.W + model.weights.force * np.sum(np.square(forces), axis=1)


# ----- discrete full information ------------------------------------------------------------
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
    m = _check_model(model)
    exo = vehicle_exosystem(m) if exo is None else exo
    lq, Hu = lqr_solution(m.Ad, m.Bd, m.Q, m.R, m.N, gamma)
    g = lq.gamma
    L = (m.Ad - m.Bd @ lq.K).T
    rhs = g * L @ lq.P @ exo.Gamma + (m.Sxr - lq.K.T @ m.Sur) @ exo.heights
    Pxw = solve_stein(L, exo.Phi, rhs, g)
    Kw = np.linalg.solve(Hu, g * m.Bd.T @ (lq.P @ exo.Gamma + Pxw @ exo.Phi) + m.Sur @ exo.heights)
    _frozen(Pxw, Kw)
    return VehicleFullInformation(lq.K, Kw, lq.P, Pxw, lq.poles, g)


# ----- continuous full information: Theorem 1 ------------------------------------------------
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
    m = _check_model(model)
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
    _frozen(P2, Kw)
    limit = bool(np.all(lq.poles.real < -2.0 * alpha))
    return VehicleTheorem1(lq.K, Kw, lq.P, P2, lq.poles, alpha, form, limit, residual)


# ----- preview LQ ---------------------------------------------------------------------------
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
    m = _check_model(model)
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
    _frozen(Kh)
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


# ----- exact frequency-domain analysis of linear laws ------------------------------------------
def road_gains(model: VehicleModel, frequencies: npt.ArrayLike) -> ComplexArray:
    """``g`` (h, n, n_tracks): the step's response per unit road-velocity coefficient.

    As ``model.gains`` (:mod:`gym_suspension.physics.discrete`) but at any frequencies
    (rad/s, > 0): ``d_k = Re(V e^{i w t_k} g_t)`` for track t's front road velocity
    ``Re(V e^{iwt})``.
    """
    m = _check_model(model)
    v = m.vehicle
    w = np.asarray(frequencies, dtype=float).ravel()
    if np.any(w <= 0) or not np.all(np.isfinite(w)):
        raise ValueError("frequencies must be finite and > 0 rad/s")
    gains = np.zeros((w.size, v.n_states, v.n_tracks), dtype=complex)
    for c, contact in enumerate(v.contacts):
        column = v.E[:, c][None, :] + v.Eh[:, c][None, :] / (1j * w[:, None])
        h = harmonic_input_gains(v.A, column, w, m.dt) * np.exp(-1j * w * m.delays[c])[:, None]
        gains[:, :, contact.track] += h
    return gains


@dataclass(frozen=True)
class HarmonicResponse:
    """Stationary response per unit road-velocity coefficient ``V`` of each track.

    ``X`` (h, n, T), ``U`` (h, m, T), ``Y`` (h, p, T), ``r`` (h, q, T) complex: for track
    t's road velocity ``Re(V e^{iwt})`` (and the other tracks flat) the closed loop settles
    at ``x_k = Re(V X[..., t] e^{i w t_k})``, likewise ``u``, the outputs ``y`` and the
    contact heights ``r``.
    """

    frequencies: FloatArray
    X: ComplexArray
    U: ComplexArray
    Y: ComplexArray
    r: ComplexArray


def closed_loop_response(
    model: VehicleModel,
    K: npt.ArrayLike | None = None,
    feedforward: Feedforward | None = None,
    frequencies: npt.ArrayLike | None = None,
) -> HarmonicResponse:
    """Exact steady state of ``u_k = -K x_k - Re(L V e^{i w t_k})`` on a harmonic road.

    ``(e^{i w dt} I - Acl) X = g - Bd L`` with ``Acl = Ad - Bd K`` and ``g`` from
    :func:`road_gains` (the contacts' delays are in ``g``); ``U = -K X - L``,
    ``Y = C X + Du U + Dr r``, ``r_c = e^{-i w tau_c} / (i w)`` on contact c's track.
    Exact at the sample instants (the env's step) for the zero-order-hold forces.

    Parameters
    ----------
    model : VehicleModel
    K : (m, n) array_like, optional
        State feedback (default 0: passive).
    feedforward : callable, optional
        :data:`Feedforward` of a law that sees the road (default none).
    frequencies : (h,) array_like, optional
        rad/s (default the model's harmonics).
    """
    m = _check_model(model)
    v = m.vehicle
    n, nu, T = v.n_states, v.n_inputs, v.n_tracks
    w = m.frequencies if frequencies is None else np.asarray(frequencies, dtype=float).ravel()
    K = np.zeros((nu, n)) if K is None else np.asarray(K, dtype=float)
    if K.shape != (nu, n):
        raise ValueError(f"K must have shape ({nu}, {n}), got {K.shape}")
    g = m.gains if frequencies is None else road_gains(m, w)
    L = np.zeros((w.size, nu, T), dtype=complex) if feedforward is None else feedforward(w)
    if L.shape != (w.size, nu, T):
        raise ValueError(f"feedforward must return shape {(w.size, nu, T)}, got {L.shape}")
    Acl = m.Ad - m.Bd @ K
    lhs = np.exp(1j * w * m.dt)[:, None, None] * np.eye(n) - Acl
    X = np.linalg.solve(lhs, g - m.Bd @ L)
    U = -(K @ X) - L
    r = np.zeros((w.size, v.n_contacts, T), dtype=complex)
    phase = np.exp(-1j * np.multiply.outer(w, m.delays)) / (1j * w[:, None])  # (h, q)
    for c, contact in enumerate(v.contacts):
        r[:, c, contact.track] = phase[:, c]
    Y = v.C @ X + v.Du @ U + v.Dr @ r
    return HarmonicResponse(w, X, U, Y, r)


def stationary_cost(
    model: VehicleModel,
    K: npt.ArrayLike | None,
    feedforward: Feedforward | None,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
) -> float:
    """Exact stationary mean stage cost of a linear law on the model's harmonic road.

    Harmonic j has velocity coefficient ``a_j w_j`` per track; distinct harmonics are
    orthogonal over the road period (on the step grid), so the mean cost is ``1/2 sum_j
    a_j^2 w_j^2 (sum_i W_i |Y_ij|^2 + rho |U_j|^2)`` (``rho`` the force weight): exactly
    the mean over an episode in steady state for one track (any phases; tested), and for
    independent tracks its expectation over the random phases (the two tracks' harmonic j
    share a frequency: powers add on average); ``coherent_tracks`` sums the tracks'
    responses first. Infinite when unstable.
    """
    m = _check_model(model)
    if K is not None and np.max(np.abs(np.linalg.eigvals(m.Ad - m.Bd @ np.asarray(K)))) >= 1.0:
        return float("inf")
    resp = closed_loop_response(m, K, feedforward)
    Y, U = resp.Y, resp.U
    if coherent_tracks:
        Y, U = Y.sum(axis=2, keepdims=True), U.sum(axis=2, keepdims=True)
    V2 = (np.asarray(amplitudes, dtype=float) * m.frequencies) ** 2
    per = np.einsum("i,hit->h", m.W, np.abs(Y) ** 2) + m.weights.force * np.sum(
        np.abs(U) ** 2, axis=(1, 2)
    )
    return float(0.5 * V2 @ per)


def transmissibility(
    model: VehicleModel,
    frequencies_hz: npt.ArrayLike,
    K: npt.ArrayLike | None = None,
    feedforward: Feedforward | None = None,
    track: int = 0,
) -> dict[str, FloatArray]:
    """|output| per unit road input on ``track`` (the others flat) of a linear law.

    ``K`` the state feedback (default passive), ``feedforward`` a :data:`Feedforward`
    defined at every frequency (the preview law's is; the full-information law's exists
    at the road's harmonics only).

    Body accelerations per unit road *acceleration* (heave dimensionless, pitch and roll
    rad/m: tends to the rigid-body response at low frequency), deflections per unit road
    height (m/m); the states per unit road height under ``"state:<name>"``. Exact for the
    sampled closed loop (:func:`closed_loop_response`).

    Returns
    -------
    dict
        Output name -> (f,) magnitudes, and ``"frequency_hz"``.
    """
    m = _check_model(model)
    v = m.vehicle
    if not isinstance(track, (int, np.integer)) or not 0 <= track < v.n_tracks:
        raise ValueError(f"track must be an int in [0, {v.n_tracks}), got {track!r}")
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    w = 2.0 * np.pi * f
    resp = closed_loop_response(m, K, feedforward, w)
    per_height = 1j * w  # V of a unit road height
    out: dict[str, FloatArray] = {"frequency_hz": f}
    for i, (name, kind) in enumerate(zip(v.outputs, v.output_kinds, strict=True)):
        value = np.abs(resp.Y[:, i, track] * per_height)
        if kind in ("body_acc", "pitch_acc", "roll_acc"):
            value = value / w**2
        out[name] = value
    for i, name in enumerate(v.states):
        out[f"state:{name}"] = np.abs(resp.X[:, i, track] * per_height)
    return out


def heave_acc_psd(
    model: VehicleModel,
    K: npt.ArrayLike | None,
    feedforward: Feedforward | None,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
    output: str = "heave_acc",
) -> tuple[FloatArray, FloatArray]:
    """Exact one-sided PSD of ``output`` ((m/s^2)^2/Hz) at the road's harmonics.

    Harmonic j carries the power ``a_j^2 w_j^2 |Y_j|^2 / 2`` per track (summed over
    independent tracks) in a band of ``w_1 / (2 pi)`` Hz, the harmonic spacing: this is
    ``|H(f)|^2`` times the road's PSD, the expected periodogram over the random phases.

    Returns ``(frequency_hz (h,), psd (h,))``.
    """
    m = _check_model(model)
    v = m.vehicle
    if output not in v.outputs:
        raise ValueError(f"output must be one of {v.outputs}, got {output!r}")
    resp = closed_loop_response(m, K, feedforward)
    Y = resp.Y[:, v.outputs.index(output), :]
    if coherent_tracks:
        Y = Y.sum(axis=1, keepdims=True)
    V2 = (np.asarray(amplitudes, dtype=float) * m.frequencies) ** 2
    df = m.frequencies[0] / (2.0 * np.pi)
    return m.frequencies / (2.0 * np.pi), 0.5 * V2 * np.sum(np.abs(Y) ** 2, axis=1) / df


def exosystem_feedforward(exo: VehicleExosystem, Kw: FloatArray, n_tracks: int) -> Feedforward:
    """:data:`Feedforward` of ``u = -Kw w`` (at the exosystem's own harmonics only).

    Per unit velocity coefficient of harmonic (t, j): ``xi = V / (i w)``, ``dxi = V``.
    """
    M = exo.n_harmonics
    h = M // n_tracks

    def L(frequencies: FloatArray) -> ComplexArray:
        w = exo.frequencies[:h]
        if frequencies.shape != w.shape or not np.allclose(frequencies, w, rtol=1e-12, atol=0):
            raise ValueError("a full-information law is defined at the road's harmonics only")
        out = np.empty((h, Kw.shape[0], n_tracks), dtype=complex)
        for t in range(n_tracks):
            cols = slice(t * h, (t + 1) * h)
            out[:, :, t] = (Kw[:, :M][:, cols] / (1j * w) + Kw[:, M:][:, cols]).T
        return out

    return L


def preview_feedforward(design: VehiclePreview, n_tracks: int) -> Feedforward:
    """:data:`Feedforward` of ``u = -Kh eta``: height ``V e^{i w tau_p} / (i w)`` at point p."""

    def L(frequencies: FloatArray) -> ComplexArray:
        w = np.asarray(frequencies, dtype=float)
        ahead = np.exp(1j * np.multiply.outer(w, design.offsets)) / (1j * w[:, None])  # (h, P)
        Kh = design.Kh.reshape(design.Kh.shape[0], design.offsets.size, n_tracks)  # (m, P, T)
        return np.einsum("mpt,hp->hmt", Kh, ahead)

    return L


def stationary_rms(
    model: VehicleModel,
    K: npt.ArrayLike | None,
    feedforward: Feedforward | None,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
) -> dict[str, FloatArray]:
    """Exact stationary RMS of a linear law's outputs (p,) and forces (m,) on the road.

    As :func:`stationary_cost`: ``RMS^2 = 1/2 sum_j a_j^2 w_j^2 |Y_j|^2`` summed over
    independent tracks. Returns ``{"outputs": (p,), "forces": (m,), "cost": ()}``.
    """
    m = _check_model(model)
    resp = closed_loop_response(m, K, feedforward)
    Y, U = resp.Y, resp.U
    if coherent_tracks:
        Y, U = Y.sum(axis=2, keepdims=True), U.sum(axis=2, keepdims=True)
    V2 = (np.asarray(amplitudes, dtype=float) * m.frequencies) ** 2
    y2 = 0.5 * np.einsum("h,hit->i", V2, np.abs(Y) ** 2)
    u2 = 0.5 * np.einsum("h,hit->i", V2, np.abs(U) ** 2)
    cost = float(m.W @ y2 + m.weights.force * u2.sum())
    return {"outputs": np.sqrt(y2), "forces": np.sqrt(u2), "cost": np.array(cost)}


def without_pitch(vehicle: LinearVehicle) -> LinearVehicle:
    """``vehicle`` with its body pitch locked (``theta = 0``): a pitch-free comparison.

    The pitch coordinate and its rate are dropped with the pitch equation; with the
    diagonal mass matrix of :mod:`gym_suspension.vehicles.mechanics` the remaining
    equations are exactly those of the constrained body (the constraint moment acts on the
    pitch equation only). The ``pitch_acc`` output goes too.
    """
    if not isinstance(vehicle, LinearVehicle):
        raise TypeError(f"vehicle must be a LinearVehicle, got {type(vehicle).__name__}")
    if "pitch" not in vehicle.states or "pitch_rate" not in vehicle.states:
        raise ValueError(
            f"vehicle must have the states 'pitch' and 'pitch_rate', got {vehicle.states}"
        )
    keep = [i for i, s in enumerate(vehicle.states) if s not in ("pitch", "pitch_rate")]
    rows = [i for i, k in enumerate(vehicle.output_kinds) if k != "pitch_acc"]
    v = vehicle
    A = v.A[np.ix_(keep, keep)]
    Bv = v.body_velocity[:, keep]
    return dataclasses.replace(
        v,
        name=f"{v.name}_no_pitch",
        A=A,
        B=v.B[keep],
        E=v.E[keep],
        Eh=v.Eh[keep],
        C=v.C[np.ix_(rows, keep)],
        Du=v.Du[rows],
        Dr=v.Dr[rows],
        states=tuple(v.states[i] for i in keep),
        outputs=tuple(v.outputs[i] for i in rows),
        output_kinds=tuple(v.output_kinds[i] for i in rows),
        actuator_velocity=v.actuator_velocity[:, keep],
        body_velocity=Bv,
        # The body point above each actuator accelerates as Bv dx/dt (the road acts on the
        # wheels only): Bv A x + Bv B u, now without the pitch.
        body_acc_at_actuators=(Bv @ A, Bv @ v.B[keep]),
        tire=TireForce(v.tire.Tx[:, keep], v.tire.Th, v.tire.Tv, v.tire.static_load),
    )


# ----- skyhook --------------------------------------------------------------------------------
def skyhook_gain(
    model: VehicleModel,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
    bounds: tuple[float, float] = (10.0, 1e6),
    xatol: float = 1e-4,
) -> tuple[float, FloatArray]:
    """One skyhook damping ``c`` (N s/m) for every station and its gain ``K = c Bv``.

    ``u_i = -c (body_velocity @ x)_i``: a damper from the body point above actuator i to
    the inertial "sky". ``c`` minimises the exact stationary mean cost
    (:func:`stationary_cost`) of the env's road, a bounded 1-D search on ``log c`` to
    ``xatol`` (the QuarterCar-v0 table searches to scipy's default, 1e-5:
    :data:`baselines.evaluation.controllers.QUARTER_SKYHOOK_TOLERANCE`).

    Returns ``(c, K (m, n))``.
    """
    m = _check_model(model)
    Bv = m.vehicle.body_velocity
    low, high = bounds
    if not (0 < low < high and np.isfinite(high)):
        raise ValueError(f"bounds must satisfy 0 < low < high < inf (N s/m), got {bounds!r}")

    def cost(log_c: float) -> float:
        return stationary_cost(m, np.exp(log_c) * Bv, None, amplitudes, coherent_tracks)

    best = scipy.optimize.minimize_scalar(
        cost, bounds=(np.log(low), np.log(high)), method="bounded", options={"xatol": xatol}
    )
    c = float(np.exp(best.x))
    return c, c * Bv


__all__ = [
    "THEOREM1_FORMS",
    "HarmonicResponse",
    "VehicleClairvoyant",
    "VehicleExosystem",
    "VehicleFullInformation",
    "VehiclePreview",
    "VehicleRoadLQR",
    "VehicleTheorem1",
    "clairvoyant_optimum",
    "closed_loop_response",
    "decode_exosystem_features",
    "height_feedforward",
    "discrete_full_information",
    "exosystem_feedforward",
    "exosystem_state",
    "heave_acc_psd",
    "linear_height_step",
    "preview_blocks",
    "preview_design",
    "preview_feedforward",
    "riccati_residual",
    "road_lqr",
    "road_gains",
    "skyhook_gain",
    "stage_costs",
    "stationary_cost",
    "stationary_rms",
    "theorem1",
    "transmissibility",
    "vehicle_exosystem",
    "vehicle_lqr",
    "without_pitch",
]
