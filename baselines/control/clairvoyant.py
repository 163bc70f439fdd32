"""The clairvoyant optimum ``J*`` of a vehicle's episode, its road known in advance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from baselines.control.common import FloatArray, checked_model, freeze
from baselines.riccati import (
    gain_sequence,
)
from gym_suspension.physics.discrete import VehicleModel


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
    m = checked_model(model)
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
    freeze(forces, states, stage)
    return VehicleClairvoyant(forces, states, stage, total, total / T)


def stage_costs(
    model: VehicleModel, states: FloatArray, forces: FloatArray, heights: FloatArray
) -> FloatArray:
    """``c_k`` (T,) of states (T, n), forces (T, m) and contact heights (T, q)."""
    v = model.vehicle
    y = states @ v.C.T + forces @ v.Du.T + heights @ v.Dr.T
    return np.square(y) @ model.W + model.weights.force * np.sum(np.square(forces), axis=1)


__all__ = [
    "VehicleClairvoyant",
    "clairvoyant_optimum",
    "stage_costs",
]
