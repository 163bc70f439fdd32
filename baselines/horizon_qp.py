"""The receding-horizon QP every MPC shares: condensed horizon and box-constrained solver.

:func:`condensed_horizon` eliminates the states of ``x_{i+1} = Ad x_i + Bd u_i + d_i``
over H steps, leaving a constant Hessian in the forces (in units of their limits) and a
gradient linear in the state and the information; :class:`BoxQP` solves the resulting
box-constrained QP by a warm-started primal-dual active-set method with a PIQP fallback
(the method and its measured speed: :mod:`baselines.mpc`). Used by
:mod:`baselines.mpc`, the MPC of every vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

FloatArray = npt.NDArray[np.float64]

INFORMATION = ("state", "preview", "full")
"""Information the MPC predicts the disturbance from."""
SOLVERS = ("active_set", "piqp")
"""QP solvers of :class:`MPC`."""
_MAX_ITER = 50  # active-set iterations before falling back to PIQP
_KKT_TOL = 1e-9  # scaled KKT residual accepted from the active-set method
_EPS = 1e-11  # PIQP tolerances (scaled problem, O(1) variables)


def check_horizon(horizon: object) -> int:
    if isinstance(horizon, bool) or not isinstance(horizon, Integral) or horizon < 1:
        raise ValueError(f"horizon must be an int >= 1 (steps); got horizon={horizon!r}")
    return int(horizon)


def check_choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}; got {name}={value!r}")
    return value


def policy_information(information: str | None, obs_mode: str) -> str:
    """The information an MPC policy predicts from: ``obs_mode`` for None; ``"state"``
    serves every obs mode, ``"preview"`` and ``"full"`` only their own."""
    information = obs_mode if information is None else information
    check_choice("information", information, INFORMATION)
    if information != "state" and information != obs_mode:
        raise ValueError(
            f"information={information!r} needs obs_mode={information!r}; the env has "
            f"obs_mode={obs_mode!r} (allowed: 'state' or {obs_mode!r})"
        )
    return information


def warm_solve(
    qp: BoxQP,
    Gx: FloatArray,
    Ge: FloatArray,
    x: object,
    info: object,
    warm: FloatArray | None,
    m: int,
) -> tuple[FloatArray, FloatArray]:
    """``(g, v)``: the QP's gradient ``Gx x (+ Ge info)`` and its solution ``v`` (forces over
    their limits), warm-started from the previous step's ``warm`` shifted by one step of
    ``m`` forces (its last step repeated)."""
    g = Gx @ np.asarray(x, dtype=float)
    if Ge.shape[1]:
        g = g + Ge @ np.asarray(info, dtype=float)
    guess = None if warm is None else np.concatenate([warm[m:], warm[-m:]])
    return g, qp.solve(g, guess)


class BoxQP:
    """``min 0.5 v'H v + g'v`` s.t. ``-1 <= v <= 1`` for a fixed positive definite ``H``.

    Parameters
    ----------
    hessian : ndarray, shape (p, p)
        Symmetric positive definite.
    solver : {"active_set", "piqp"}
        Primal-dual active set (warm-started, PIQP fallback) or PIQP's dense solver.
    """

    def __init__(self, hessian: FloatArray, solver: str = "active_set") -> None:
        self.H = np.ascontiguousarray(hessian, dtype=float)
        self.p = self.H.shape[0]
        self.solver = check_choice("solver", solver, SOLVERS)
        chol = sla.cho_factor(self.H, lower=True)  # raises unless positive definite
        self._Hinv = sla.cho_solve(chol, np.eye(self.p))
        self._Hinv = 0.5 * (self._Hinv + self._Hinv.T)
        self._c = 1.0 / np.diag(self.H)  # PDAS step per variable (invariant to scaling)
        self._piqp: Any = None
        self.iterations = 0  # of the last solve: active-set (0: unconstrained) or PIQP
        self.fallbacks = 0  # active-set solves handed to PIQP

    def _piqp_solve(self, g: FloatArray) -> FloatArray:
        if self._piqp is None:
            import piqp

            s = piqp.DenseSolver()
            s.settings.eps_abs = s.settings.eps_duality_gap_abs = _EPS
            s.settings.eps_rel = s.settings.eps_duality_gap_rel = _EPS
            ones = np.ones(self.p)
            s.setup(np.asfortranarray(self.H), g, None, None, None, None, None, -ones, ones)
            self._piqp = s
        else:
            self._piqp.update(c=g)
        self._piqp.solve()
        status = self._piqp.result.info.status.name
        if status != "PIQP_SOLVED":
            raise RuntimeError(f"PIQP failed on the MPC QP: status {status}")
        return np.clip(np.array(self._piqp.result.x), -1.0, 1.0)

    def kkt_residual(self, v: FloatArray, g: FloatArray) -> float:
        """Largest violation of feasibility and of the sign conditions on ``H v + g``.

        At an optimum ``(H v + g)_i`` is 0 where ``|v_i| < 1``, <= 0 at ``v_i = 1`` and
        >= 0 at ``v_i = -1``; relative to the size of ``g`` (or of ``H``).
        """
        grad = self.H @ v + g
        scale = max(float(np.abs(g).max(initial=0.0)), float(np.abs(self.H).max()), 1e-300)
        upper, lower = v >= 1.0 - 1e-12, v <= -1.0 + 1e-12
        free = ~(upper | lower)
        r = np.zeros_like(v)
        r[free] = np.abs(grad[free])
        r[upper] = np.maximum(grad[upper], 0.0)
        r[lower] = np.maximum(-grad[lower], 0.0)
        viol = float(np.maximum(np.abs(v) - 1.0, 0.0).max(initial=0.0))
        return max(float(r.max(initial=0.0)) / scale, viol)

    def solve(self, g: FloatArray, warm: FloatArray | None = None) -> FloatArray:
        """Minimiser ``v`` for the gradient ``g``; ``warm`` is a guess of ``v``."""
        if self.solver == "piqp":
            v = self._piqp_solve(g)
            self.iterations = int(self._piqp.result.info.iter)
            return v
        v_free = self._Hinv @ -g  # unconstrained optimum: done if feasible
        if np.abs(v_free).max(initial=0.0) <= 1.0:
            self.iterations = 0
            return v_free
        guess = v_free if warm is None else warm
        upper, lower = guess >= 1.0 - 1e-9, guess <= -1.0 + 1e-9
        for it in range(1, _MAX_ITER + 1):
            active = upper | lower
            lam = np.zeros(self.p)  # multiplier: > 0 on an upper bound, < 0 on a lower
            if active.any():
                # v = v_free - Hinv[:, A] mu with mu from v_A = bounds: a |A| x |A| solve.
                bound = upper[active].astype(float) - lower[active]
                cols = self._Hinv[:, active]
                mu = np.linalg.solve(cols[active], v_free[active] - bound)
                v = v_free - cols @ mu
                v[active] = bound  # exact, not to rounding
                lam[active] = mu
            else:
                v = v_free
            trial = v + self._c * lam
            new_upper, new_lower = trial > 1.0, trial < -1.0
            if np.array_equal(new_upper, upper) and np.array_equal(new_lower, lower):
                self.iterations = it
                if self.kkt_residual(v, g) <= _KKT_TOL:
                    return v
                break
            upper, lower = new_upper, new_lower
        self.fallbacks += 1
        self.iterations = -1
        return self._piqp_solve(g)


@dataclass(frozen=True, eq=False)
class CondensedHorizon:
    """The horizon QP with the states eliminated, forces in units of their limits.

    With ``X = [x_0 .. x_H] = Sx x_0 + Su u + Sd D`` (``u`` the stacked forces, ``D`` the
    stacked disturbances ``d_0 .. d_{H-1}``), half the cost ``sum_{i<H} (x_i'Q x_i +
    2 x_i'N u_i + u_i'R u_i + 2 x_i'a_i + 2 u_i'b_i) + x_H'P x_H + 2 s_H'x_H`` is, up to a
    constant, ``0.5 v'hessian v + g'v`` in ``v = u / limits`` with

        g = Gx x_0 + Gd D + GsH s_H + Ga A + Gb B,

    ``A = [a_0 .. a_{H-1}]`` and ``B = [b_0 .. b_{H-1}]`` stacked linear stage terms (the
    vehicles' road-height terms ``a_i = Sxr r_i``, ``b_i = Sur r_i``).
    """

    hessian: FloatArray
    Gx: FloatArray
    Gd: FloatArray
    GsH: FloatArray
    Ga: FloatArray
    Gb: FloatArray
    limits: FloatArray


def condensed_horizon(
    Ad: FloatArray,
    Bd: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    N: FloatArray,
    P: FloatArray,
    limits: FloatArray,
    horizon: int,
) -> CondensedHorizon:
    """:class:`CondensedHorizon` of ``(Ad, Bd)``, stage cost ``(Q, N, R)``, terminal ``P``.

    ``limits`` (m,) the force limit of each actuator (N).
    """
    H = horizon
    n, m = Bd.shape
    # Prediction X = [x_0..x_H] = Sx x0 + Su U + Sd D, D = [d_0..d_{H-1}].
    powers = [np.eye(n)]
    for _ in range(H):
        powers.append(Ad @ powers[-1])
    Sx = np.vstack(powers)
    Sd = np.zeros(((H + 1) * n, H * n))
    for i in range(1, H + 1):
        for j in range(i):
            Sd[i * n : (i + 1) * n, j * n : (j + 1) * n] = powers[i - 1 - j]
    Su = Sd @ np.kron(np.eye(H), Bd)
    Qbar = sla.block_diag(*([Q] * H + [P]))
    Nbar = np.zeros(((H + 1) * n, H * m))
    Nbar[: H * n] = np.kron(np.eye(H), N)
    Rbar = np.kron(np.eye(H), R)
    QSu = Qbar @ Su
    hess = Su.T @ QSu + Su.T @ Nbar + Nbar.T @ Su + Rbar
    lin = QSu.T + Nbar.T  # gradient = lin @ (Sx x0 + Sd D) + Su_H' s_H
    U = np.tile(np.asarray(limits, dtype=float), H)  # forces in units of the limit
    return CondensedHorizon(
        hessian=U[:, None] * (0.5 * (hess + hess.T)) * U[None, :],
        Gx=U[:, None] * (lin @ Sx),
        Gd=U[:, None] * (lin @ Sd),
        GsH=U[:, None] * Su[H * n :].T,  # terminal linear term s_H
        Ga=U[:, None] * Su[: H * n].T,
        Gb=np.diag(U),
        limits=np.asarray(limits, dtype=float).copy(),
    )
