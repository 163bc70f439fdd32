"""Model predictive control of any vehicle of the family under per-actuator force limits.

At every step the law solves

    min  sum_{i<H} c_i + x_H'P x_H + 2 s_H'x_H
    s.t. x_{i+1} = Ad x_i + Bd u_i + d_i,   |u_i,a| <= max_force_a,   x_0 = x_k,

with the vehicle's stage cost ``c_i`` including its road-height terms ``2x'Sxr r_i +
2u'Sur r_i`` (:mod:`baselines.control`), and applies ``u_0``. ``P`` is the
discrete LQR's Riccati matrix and ``s_H`` the linear term of the infinite-horizon value
function given the information ``e``; the predicted disturbances ``d_i = D_i e`` and
heights ``r_i = R_i e`` are linear in it, so with no active limit the MPC action is the
stationary law of that information (tested):

* ``"state"``: ``e`` the heights under the contacts (the ``state`` observation of the
  vehicles in absolute coordinates), the road held at them: ``d_i = Mh r``
  (:func:`~baselines.control.linear_height_step`), ``r_i = r``, ``s_H = Pxr r``
  with ``(I - Acl') Pxr = Acl' P Mh + Sxr - K'Sur``: the
  :func:`~baselines.control.road_lqr` law (``road=False``: ``e`` empty, the LQR).
* ``"preview"``: ``e`` the preview heights, ``D_i, R_i`` of
  :func:`~baselines.control.preview_blocks` (the preview LQ's road model, zero
  beyond the window), ``s_H`` the preview recursion over the blocks beyond ``H``: the
  :func:`~baselines.control.preview_design` law.
* ``"full"``: ``e = w`` the road exosystem of every track, ``d_i = Gamma Phi^i w``,
  ``r_i = H Phi^i w`` (exact), ``s_H = Pxw Phi^H w``: the discrete full-information law.

The QP is :func:`baselines.horizon_qp.condensed_horizon` solved by
:class:`baselines.horizon_qp.BoxQP`; the matrices are built once per policy and shared by
the envs of a batch, each with its own warm start. For the quarter car (deflection
coordinates) ``Sxr = Sur = 0`` and ``"state"`` is the plain LQR (``s_H = 0``).

Formulation and solver
----------------------
Condensed: the states are eliminated, leaving ``H m`` force variables (in units of the
limit, ``|v| <= 1``) with a constant Hessian, precomputed and factorised once, and a
gradient linear in the state and the information (two precomputed matrices), so a step
costs two small matrix-vector products plus the box-constrained QP. That QP is solved by
a primal-dual active-set method (Bergounioux, Ito and Kunisch; a semismooth Newton
method on the KKT conditions) warm-started from the previous step's active set shifted
by one step; with the precomputed inverse Hessian each iteration is one solve of the
size of the active set (the bounds' multipliers). The quarter car's scaled Hessian is
very well conditioned (condition number 2.4 at H = 50), so the inverse is accurate to
rounding. The result is checked against the KKT conditions and, should the active set
method not converge (it can cycle for Hessians that are not M-matrices), PIQP's dense
interior-point solver (setup once, ``update`` of the gradient only) is used instead;
``solver="piqp"`` uses PIQP throughout, for comparison.

Why this solver: on this problem the active-set method needs one or two iterations per
constrained step from its warm start, where an interior-point method needs eight or nine;
``benchmarks/bench_mpc.py`` measures both.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.control import (
    decode_exosystem_features,
    discrete_full_information,
    linear_height_step,
    preview_blocks,
    vehicle_exosystem,
    vehicle_lqr,
)
from baselines.horizon_qp import (
    INFORMATION,
    SOLVERS,
    BoxQP,
    check_choice,
    check_horizon,
    condensed_horizon,
    policy_information,
    warm_solve,
)
from baselines.kalman import single_blas_thread
from baselines.policies import BaselinePolicy
from gym_suspension.physics.discrete import VehicleModel

FloatArray = npt.NDArray[np.float64]


def _times_transition(X: FloatArray, frequencies: FloatArray, t: float) -> FloatArray:
    """``X e^{G t}`` for the exosystem ``dw/dt = G w`` (columns ``[xi; dxi]``), in closed form.

    ``e^{G t}`` rotates each harmonic: ``xi <- c xi + s / w dxi``, ``dxi <- -w s xi + c dxi``
    with ``c, s = cos(w t), sin(w t)``
    (:func:`gym_suspension.physics.exact.exosystem_transition`),
    so ``X e^{G t}`` costs two elementwise products instead of a dense power of ``Phi``.
    """
    M = frequencies.size
    c, s = np.cos(frequencies * t), np.sin(frequencies * t)
    X1, X2 = X[:, :M], X[:, M:]
    return np.hstack([X1 * c - X2 * (frequencies * s), X1 * (s / frequencies) + X2 * c])


class MPCLaw:
    """Receding-horizon constrained LQ law of a vehicle (module docstring).

    Parameters
    ----------
    model : VehicleModel
        ``env.unwrapped.vehicle_model``.
    max_forces : float or array_like, shape (m,)
        Force limit of every actuator, or one per actuator (N); finite and > 0.
    horizon : int
        Prediction horizon H >= 1, steps.
    information : {"state", "preview", "full"}
        What the disturbance prediction uses.
    preview_offsets : array_like, optional
        ``config.preview_offsets`` (s); required for ``"preview"``.
    road_heights : bool
        ``"state"`` only: use the heights under the contacts (True) or not (``e`` empty).
    solver : {"active_set", "piqp"}
        QP solver (:class:`baselines.horizon_qp.BoxQP`).
    """

    def __init__(
        self,
        model: VehicleModel,
        max_forces: object,
        horizon: int = 50,
        information: str = "state",
        *,
        preview_offsets: npt.ArrayLike | None = None,
        road_heights: bool = True,
        solver: str = "active_set",
    ) -> None:
        if not isinstance(model, VehicleModel):
            raise TypeError(f"model must be a VehicleModel, got {type(model).__name__}")
        horizon = check_horizon(horizon)
        self.information = check_choice("information", information, INFORMATION)
        check_choice("solver", solver, SOLVERS)
        v = model.vehicle
        n, m = v.n_states, v.n_inputs
        try:
            limits = np.broadcast_to(np.asarray(max_forces, dtype=float), (m,)).copy()
        except (TypeError, ValueError):
            limits = np.array([np.nan])
        if limits.shape != (m,) or not np.all(np.isfinite(limits)) or np.any(limits <= 0):
            raise ValueError(
                f"max_forces must be finite and > 0 N, one number or {m} (one per actuator); "
                f"got max_forces={max_forces!r}"
            )
        self.model, self.horizon, self.limits = model, int(horizon), limits
        H = self.horizon
        lq = vehicle_lqr(model)
        self.K, self.P = np.asarray(lq.K), np.asarray(lq.P)
        hz = condensed_horizon(model.Ad, model.Bd, model.Q, model.R, model.N, self.P, limits, H)
        self.qp = BoxQP(hz.hessian, solver)
        self.Gx = hz.Gx
        D, Rr, s_H = self._information_maps(preview_offsets, road_heights)
        # Stage terms a_i = Sxr r_i, b_i = Sur r_i, stacked over the horizon.
        A = np.concatenate([model.Sxr @ Rr[i] for i in range(H)]) if D.shape[2] else None
        B = np.concatenate([model.Sur @ Rr[i] for i in range(H)]) if D.shape[2] else None
        if D.shape[2]:
            self.Ge = hz.Gd @ D.reshape(H * n, -1) + hz.Ga @ A + hz.Gb @ B + hz.GsH @ s_H
        else:
            self.Ge = np.zeros((H * m, 0))

    def _information_maps(
        self, preview_offsets: npt.ArrayLike | None, road_heights: bool
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``D (H, n, e)``, ``R (H, q, e)`` and ``s_H (n, e)`` of the information ``e``."""
        model, H = self.model, self.horizon
        v = model.vehicle
        n, q = v.n_states, v.n_contacts
        Acl = model.Ad - model.Bd @ self.K
        road = model.Sxr - self.K.T @ model.Sur
        if self.information == "state":
            if not road_heights:
                return np.zeros((H, n, 0)), np.zeros((H, q, 0)), np.zeros((n, 0))
            Mh, _ = linear_height_step(model)
            Pxr = np.linalg.solve(np.eye(n) - Acl.T, Acl.T @ self.P @ Mh + road)
            return np.broadcast_to(Mh, (H, n, q)), np.broadcast_to(np.eye(q), (H, q, q)), Pxr
        if self.information == "full":
            exo = vehicle_exosystem(model)
            fi = discrete_full_information(model, exo)
            e = exo.Phi.shape[0]
            D, Rr = np.empty((H, n, e)), np.empty((H, q, e))
            w = exo.frequencies
            for i in range(H):
                D[i] = _times_transition(exo.Gamma, w, i * model.dt)
                Rr[i] = _times_transition(exo.heights, w, i * model.dt)
            return D, Rr, _times_transition(np.asarray(fi.Pxw), w, H * model.dt)
        if preview_offsets is None:
            raise ValueError("information='preview' needs preview_offsets (config.preview_offsets)")
        blocks = preview_blocks(model, np.asarray(preview_offsets, dtype=float))
        e = blocks[0][0].shape[1]
        D, Rr = np.zeros((H, n, e)), np.zeros((H, q, e))
        for i, (Di, Ri) in enumerate(blocks[:H]):
            D[i], Rr[i] = Di, Ri
        s = np.zeros((n, e))
        for Di, Ri in reversed(blocks[H:]):  # the blocks beyond the horizon, last first
            s = Acl.T @ (self.P @ Di + s) + road @ Ri
        return D, Rr, s

    def plan(
        self, x: FloatArray, info: FloatArray | None = None, warm: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """``(forces (H, m) in N, v)`` from state ``x`` and information ``info``.

        ``warm`` is the previous step's ``v`` (forces over their limits), shifted here.
        """
        m = self.limits.size
        # The gradient is kept for inspection (tests compare the QP with scipy's).
        self.last_gradient, v = warm_solve(self.qp, self.Gx, self.Ge, x, info, warm, m)
        return (v.reshape(self.horizon, m) * self.limits), v


class MPCPolicy(BaselinePolicy):
    """MPC under the env's force limits with SB3's ``predict`` (see :class:`MPCLaw`).

    Parameters
    ----------
    env : gymnasium.Env
        A vehicle env (or its config) in the ``state``, ``preview`` or ``full`` obs mode.
    horizon : int
        Prediction horizon H >= 1, steps (default 50).
    information : {"state", "preview", "full"}, optional
        Default: the env's obs mode. ``"state"`` serves every obs mode (with the heights
        under the contacts when the ``state`` observation holds them); ``"preview"`` and
        ``"full"`` need that obs mode.
    solver : {"active_set", "piqp"}
        QP solver.
    """

    name = "mpc"
    obs_modes = ("state", "preview", "full")

    def __init__(
        self,
        env: Any,
        *,
        horizon: int = 50,
        information: str | None = None,
        solver: str = "active_set",
    ) -> None:
        super().__init__(env)
        c = self.config
        information = self.information = policy_information(information, c.obs_mode)
        self.name = f"mpc_{information}"
        self.mpc = MPCLaw(
            self.model,
            self._max_forces,
            horizon,
            information,
            preview_offsets=c.preview_offsets if information == "preview" else None,
            road_heights=bool(c.road_in_state_obs),
            solver=solver,
        )
        self._warm: list[FloatArray | None] = [None]

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        for i in index:
            if i < len(self._warm):
                self._warm[int(i)] = None

    def _information(self, obs: FloatArray) -> FloatArray | None:
        c, v = self.config, self.vehicle
        n = v.n_states
        if self.information == "full":
            return decode_exosystem_features(obs[:, n:], c.amplitudes, c.frequencies, v.n_tracks)
        if self.information == "preview":
            return obs[:, n:] * c.road_rms
        if c.road_in_state_obs:
            return obs[:, n : n + v.n_contacts] * c.road_rms
        return None

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        x = self.decode_state(obs)
        info = self._information(obs)
        while len(self._warm) < obs.shape[0]:
            self._warm.append(None)
        out = np.empty((obs.shape[0], self.vehicle.n_inputs))
        # One BLAS thread: the active-set solves are small, and OpenBLAS threads that compete
        # with other work for the cores make them many times slower.
        with single_blas_thread():
            for i in range(obs.shape[0]):
                forces, self._warm[i] = self.mpc.plan(
                    x[i], None if info is None else info[i], self._warm[i]
                )
                out[i] = forces[0]
        return out

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(vehicle={self.vehicle.name!r}, "
            f"obs_mode={self.config.obs_mode!r}, information={self.information!r}, "
            f"horizon={self.mpc.horizon})"
        )


__all__ = ["MPCLaw", "MPCPolicy"]
