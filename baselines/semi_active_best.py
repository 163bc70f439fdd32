"""The clairvoyant semi-active best found: the damping sequence optimised over an episode.

With semi-active dampers (:mod:`gym_suspension.vehicles.semi_active`) an episode with a
known road is a control problem in the damping sequence ``c_0 .. c_{T-1}`` alone:

    x_{k+1} = Ad x_k + Bd u_k + d_k,     u_k = clip(-c_k * (V x_k), -M, M),
    J(c) = sum_{k<T} c_k^stage,          c_min <= c_k,i <= c_max,

with ``V`` the stations' relative-velocity rows, ``M`` the force limits and the env's
stage cost ``sum W y^2 + r |u|^2`` on ``y = C x + Du u + Dr r``. ``J`` is not convex in
``c`` (the force is bilinear in ``c`` and ``x``), so its minimum is not certified: the
minimiser here is the best of several local searches, an *upper* reference of the true
semi-active optimum, as the active optimum J* (every dissipative force is also an active
one) is a lower bound:

    J* (or J*_c) <= min over semi-active dampers <= J(c_best).

Gradient: exact, by the adjoint of the discrete recursion. With ``g_y = 2 W y_k``,
``g_u = Du' g_y + 2 r u_k``, ``h_k = g_u + Bd' lam_{k+1}`` (total sensitivity to
``u_k``) and ``s_k`` the mask of the unclipped forces,

    lam_T = 0,  lam_k = C' g_y + Ad' lam_{k+1} - V' (s_k c_k h_k),
    dJ/dc_k = -s_k v_k h_k.

Searched with scipy's L-BFGS-B on ``z = (c - c_min) / (c_max - c_min)`` in [0, 1] from
several starts (by default the damping sequence of the clipped LQR in closed loop, all
``c_min`` and all ``c_max``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from baselines.control import road_lqr
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.step import controlled_outputs, stage_cost
from gym_suspension.vehicles.semi_active import SemiActiveDamper

FloatArray = npt.NDArray[np.float64]
_FIXED_POINT_PASSES = 20  # of the clipped set in simulate(); then the sequential loop
STARTS = ("clipped_lqr", "c_min", "c_max")
"""The default starts of the search."""


@dataclass(frozen=True, eq=False)
class SemiActiveBest:
    """The best damping sequence found for one episode (an upper reference).

    Attributes
    ----------
    damping : (T, m) ndarray
        ``c_0 .. c_{T-1}``, N s/m, within the damping range.
    forces : (T, m) ndarray
        The dampers' forces, N (dissipative).
    states : (T + 1, n) ndarray
    total_cost, mean_cost : float
        ``J(c_best)`` and ``J / T``.
    start_costs : dict of str to (float, float)
        Per start, its mean cost and the mean cost reached from it.
    solve_time : float
        Wall time of all the searches, s.
    iterations : int
        L-BFGS-B iterations summed over the starts.
    """

    damping: FloatArray
    forces: FloatArray
    states: FloatArray
    total_cost: float
    mean_cost: float
    start_costs: dict[str, tuple[float, float]]
    solve_time: float
    iterations: int


def affine_scan(F: FloatArray, b: FloatArray, x0: FloatArray) -> FloatArray:
    """States ``x_0 .. x_T`` (T+1, n) of ``x_{k+1} = F_k x_k + b_k``, F (T, n, n), b (T, n).

    In ~sqrt(T) chunks of ~sqrt(T) steps: every chunk's response from rest and its
    transition matrix, stepped through the chunks side by side (one batched product per
    step), then the chunk start states in sequence; about 2 sqrt(T) batched small products
    instead of T Python-level steps (and fewer products than a parallel prefix).
    """
    T, n = b.shape
    L = max(1, math.isqrt(T - 1) + 1) if T > 1 else 1
    nc = -(-T // L)
    pad = nc * L - T
    if pad:  # identity steps after the end
        F = np.concatenate([F, np.broadcast_to(np.eye(n), (pad, n, n))])
        b = np.concatenate([b, np.zeros((pad, n))])
    F, b = F.reshape(nc, L, n, n), b.reshape(nc, L, n)
    Y = np.empty((nc, L, n))  # response from rest within the chunk
    P = np.empty((nc, L, n, n))  # transition from the chunk's start
    y, Phi = b[:, 0].copy(), F[:, 0].copy()
    Y[:, 0], P[:, 0] = y, Phi
    for j in range(1, L):
        y = np.einsum("cij,cj->ci", F[:, j], y) + b[:, j]
        Phi = F[:, j] @ Phi
        Y[:, j], P[:, j] = y, Phi
    starts = np.empty((nc, n))
    x = x0
    for c in range(nc):
        starts[c] = x
        x = P[c, -1] @ x + Y[c, -1]
    X = np.empty((T + 1, n))
    X[0] = x0
    X[1:] = (np.einsum("clij,cj->cli", P, starts) + Y).reshape(nc * L, n)[:T]
    return X


def simulate(
    model: VehicleModel,
    damper: SemiActiveDamper,
    damping: FloatArray,
    disturbances: FloatArray,
    x0: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """States (T+1, n), forces (T, m) and unclipped mask (T, m) of a damping sequence.

    Where no force is clipped the episode is the linear time-varying recursion
    ``x_{k+1} = (Ad - Bd diag(c_k) V) x_k + d_k`` (:func:`affine_scan`); clipped forces are
    found by a fixed point (clip where the last pass exceeded the limit, until no change),
    with the plain sequential loop as the fallback.
    """
    T, m = damping.shape
    Ad, Bd, V, M = model.Ad, model.Bd, damper.velocity, damper.max_forces
    clipped = np.zeros((T, m), dtype=bool)
    sat = np.zeros((T, m))
    for _ in range(_FIXED_POINT_PASSES):
        gain = np.where(clipped, 0.0, damping)  # u = -gain v + sat
        F = Ad[None] - np.einsum("im,km,mj->kij", Bd, gain, V)
        X = affine_scan(F, disturbances + sat @ Bd.T, x0)
        raw = -damping * (X[:-1] @ V.T)
        now = np.abs(raw) > M
        if np.array_equal(now, clipped):
            return X, np.clip(raw, -M, M), ~now
        clipped = now
        sat = np.where(now, np.clip(raw, -M, M), 0.0)
    X = np.empty((T + 1, x0.size))
    X[0] = x = x0
    for k in range(T):
        u = np.clip(-damping[k] * (V @ x), -M, M)
        X[k + 1] = x = Ad @ x + Bd @ u + disturbances[k]
    raw = -damping * (X[:-1] @ V.T)
    return X, np.clip(raw, -M, M), np.abs(raw) <= M


def episode_cost(
    model: VehicleModel, states: FloatArray, forces: FloatArray, heights: FloatArray
) -> FloatArray:
    """Stage costs (T,) of the env (:func:`gym_suspension.physics.step.stage_cost`)."""
    y = controlled_outputs(model, states[:-1].T, forces.T, heights.T)
    return stage_cost(model, y, forces.T)


def cost_and_gradient(
    model: VehicleModel,
    damper: SemiActiveDamper,
    damping: FloatArray,
    disturbances: FloatArray,
    heights: FloatArray,
    x0: FloatArray,
) -> tuple[float, FloatArray]:
    """``J(c)`` (total cost) and its exact gradient ``dJ/dc`` (T, m) by the adjoint."""
    v = model.vehicle
    X, U, mask = simulate(model, damper, damping, disturbances, x0)
    Y = controlled_outputs(model, X[:-1].T, U.T, heights.T).T  # (T, p)
    J = float(np.sum(stage_cost(model, Y.T, U.T)))
    gy = 2.0 * Y * model.W
    gu = gy @ v.Du + 2.0 * model.weights.force * U  # (T, m)
    gx = gy @ v.C  # (T, n)
    V, Ad = damper.velocity, model.Ad
    vel = X[:-1] @ V.T  # (T, m)
    a = np.where(mask, damping, 0.0)  # d u / d x = -diag(a_k) V
    # lam_k = G_k' lam_{k+1} + (gx_k - V'(a_k gu_k)), G_k = Ad - Bd diag(a_k) V, lam_T = 0:
    # the same affine scan, backwards in time.
    G = Ad[None] - np.einsum("im,km,mj->kij", model.Bd, a, V)
    g = gx - (a * gu) @ V
    lam = affine_scan(G.transpose(0, 2, 1)[::-1], g[::-1], np.zeros(v.n_states))[::-1]
    H = gu + lam[1:] @ model.Bd  # h_k = gu_k + Bd' lam_{k+1}
    grad = np.where(mask, -vel * H, 0.0)
    return J, grad


def clipped_lqr_damping(
    model: VehicleModel,
    damper: SemiActiveDamper,
    disturbances: FloatArray,
    heights: FloatArray,
    x0: FloatArray,
) -> FloatArray:
    """The damping sequence (T, m) of the clipped discrete LQR (with the heights) in closed loop.

    At each step the damping realising the dissipative force closest to the LQR's
    ``-K x - Kr r``, :func:`closest_damping`.
    """
    design = road_lqr(model)
    K, Kr = np.asarray(design.K), np.asarray(design.Kr)
    T = disturbances.shape[0]
    C = np.empty((T, damper.velocity.shape[0]))
    x = x0
    VT = damper.velocity.T
    for k in range(T):
        demand = -(K @ x) - Kr @ heights[k]
        vel = x @ VT
        C[k] = c = closest_damping(damper, demand, vel)
        u = np.clip(-c * vel, -damper.max_forces, damper.max_forces)
        x = model.Ad @ x + model.Bd @ u + disturbances[k]
    return C


def closest_damping(
    damper: SemiActiveDamper, demand: FloatArray, velocity: FloatArray
) -> FloatArray:
    """The damping whose force ``-c v`` is closest to ``demand``: ``clip(-demand / v)``.

    The realisable forces of a damper are the segment ``{-c v : c_min <= c <= c_max}``;
    the projection of the demand on it is at ``c = clip(-demand / v, c_min, c_max)``
    (``c_min`` where ``v = 0``, where every ``c`` gives the force 0). Any shapes that
    broadcast.
    """
    demand, velocity = np.broadcast_arrays(np.asarray(demand, float), np.asarray(velocity, float))
    ratio = np.divide(-demand, velocity, out=np.full(demand.shape, damper.c_min),
                      where=velocity != 0.0)  # fmt: skip
    return np.clip(ratio, damper.c_min, damper.c_max)


def _checked_episode(
    model: VehicleModel,
    disturbances: npt.ArrayLike,
    heights: npt.ArrayLike,
    x0: npt.ArrayLike,
    starts: tuple[str, ...],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(d, r, x0)`` as float arrays, their shapes and the start names checked."""
    d = np.asarray(disturbances, dtype=float)
    r = np.asarray(heights, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    n = model.Bd.shape[0]
    if d.ndim != 2 or d.shape[1] != n or d.shape[0] < 1:
        raise ValueError(f"disturbances must have shape (T >= 1, {n}), got {d.shape}")
    T = d.shape[0]
    if r.shape != (T, model.vehicle.n_contacts) or x0.shape != (n,):
        raise ValueError(f"heights must be (T, q) = ({T}, {model.vehicle.n_contacts}) and x0 "
                         f"({n},), got {r.shape} and {x0.shape}")  # fmt: skip
    unknown = sorted(set(starts) - set(STARTS))
    if unknown:
        raise ValueError(f"starts must be among {STARTS}, got {unknown}")
    return d, r, x0


def _starting_dampings(
    model: VehicleModel,
    damper: SemiActiveDamper,
    d: FloatArray,
    r: FloatArray,
    x0: FloatArray,
    starts: tuple[str, ...],
    extra_starts: Mapping[str, npt.ArrayLike] | None,
) -> dict[str, FloatArray]:
    """The (T, m) damping sequence of every start, named, the extra ones clipped to range."""
    T, m = d.shape[0], model.Bd.shape[1]
    initial: dict[str, FloatArray] = {}
    for name in starts:
        if name == "clipped_lqr":
            initial[name] = clipped_lqr_damping(model, damper, d, r, x0)
        else:
            initial[name] = np.full((T, m), damper.c_min if name == "c_min" else damper.c_max)
    for name, c in (extra_starts or {}).items():
        initial[name] = np.clip(np.asarray(c, dtype=float).reshape(T, m), damper.c_min,
                                damper.c_max)  # fmt: skip
    if not initial:
        raise ValueError("give at least one start (starts or extra_starts)")
    return initial


def _search_from_starts(
    objective: Callable[[FloatArray], tuple[float, FloatArray]],
    initial: Mapping[str, FloatArray],
    lo: float,
    span: float,
    maxiter: int,
) -> tuple[FloatArray, dict[str, tuple[float, float]], int]:
    """L-BFGS-B from every start: ``(best z, {name: (J0, J)}, total iterations)``."""
    best: tuple[float, FloatArray] | None = None
    start_costs: dict[str, tuple[float, float]] = {}
    iterations = 0
    for name, c0 in initial.items():
        z0 = ((c0 - lo) / span).ravel() if span > 0 else np.zeros(c0.size)
        J0 = objective(z0)[0]
        if span > 0:
            box = [(0.0, 1.0)] * z0.size
            res = minimize(objective, z0, jac=True, method="L-BFGS-B", bounds=box,
                           options={"maxiter": maxiter, "ftol": 1e-10, "gtol": 1e-7})  # fmt: skip
            z, J = res.x, float(res.fun)
            iterations += int(res.nit)
        else:
            z, J = z0, J0
        start_costs[name] = (J0, J)
        if best is None or best[0] > J:
            best = (J, z)
    assert best is not None
    return best[1], start_costs, iterations


def semi_active_best(
    model: VehicleModel,
    damper: SemiActiveDamper,
    disturbances: npt.ArrayLike,
    heights: npt.ArrayLike,
    x0: npt.ArrayLike,
    *,
    starts: tuple[str, ...] = STARTS,
    extra_starts: Mapping[str, npt.ArrayLike] | None = None,
    maxiter: int = 300,
) -> SemiActiveBest:
    """The best damping sequence found from ``starts`` (see the module docstring).

    Parameters
    ----------
    model : VehicleModel
        The semi-active env's model (``env.unwrapped.model``, passive dampers removed).
    damper : SemiActiveDamper
        ``env.unwrapped.config.damper``.
    disturbances : (T, n) array_like
        ``episode_inputs.disturbance[:T]``.
    heights : (T, q) array_like
        ``episode_inputs.height[:T]``, m.
    x0 : (n,) array_like
        The episode's start state.
    starts : tuple of str
        Any of :data:`STARTS`.
    extra_starts : mapping of str to (T, m) array_like, optional
        More starting damping sequences (N s/m), e.g. a policy's.
    maxiter : int
        L-BFGS-B iterations per start.

    Returns
    -------
    SemiActiveBest
    """
    d, r, x0 = _checked_episode(model, disturbances, heights, x0, starts)
    T, m = d.shape[0], model.Bd.shape[1]
    lo, span = damper.c_min, damper.c_max - damper.c_min
    initial = _starting_dampings(model, damper, d, r, x0, starts, extra_starts)

    def objective(z: FloatArray) -> tuple[float, FloatArray]:
        c = lo + span * z.reshape(T, m)
        J, grad = cost_and_gradient(model, damper, c, d, r, x0)
        return J / T, (grad * (span / T)).ravel()

    began = time.perf_counter()
    best_z, start_costs, iterations = _search_from_starts(objective, initial, lo, span, maxiter)
    damping = lo + span * best_z.reshape(T, m)
    X, U, _ = simulate(model, damper, damping, d, x0)
    stage = episode_cost(model, X, U, r)
    total = float(stage.sum())
    return SemiActiveBest(damping, U, X, total, total / T, start_costs,
                          time.perf_counter() - began, iterations)  # fmt: skip


def episode_semi_active_best(env: Any, **kwargs: Any) -> SemiActiveBest:
    """:func:`semi_active_best` of a semi-active env's current episode from its present state."""
    u = env.unwrapped
    damper = u.config.damper
    if damper is None:
        raise ValueError(
            "the semi-active best needs an env with actuator='semi_active', got "
            f"actuator={u.config.actuator!r}"
        )
    T = u.n_episode_steps
    inputs = u.episode_inputs
    return semi_active_best(u.vehicle_model, damper, inputs.disturbance[:T],
                            inputs.height[:T], u.state, **kwargs)  # fmt: skip


__all__ = [
    "STARTS",
    "SemiActiveBest",
    "closest_damping",
    "clipped_lqr_damping",
    "cost_and_gradient",
    "episode_cost",
    "episode_semi_active_best",
    "semi_active_best",
    "simulate",
]
