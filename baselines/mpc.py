"""Model predictive control of the quarter car under force limits.

The vehicle family's MPC (:mod:`baselines.vehicle_mpc`) shares the condensed QP
(:func:`condensed_horizon`) and its solver (:class:`BoxQP`).

At every step the law solves the receding-horizon QP

    min  sum_{i=0}^{H-1} (x_i'Q x_i + 2 x_i'N u_i + u_i'R u_i) + x_H'P x_H + 2 s_H'x_H
    s.t. x_{i+1} = Ad x_i + Bd u_i + d_i,   |u_i| <= max_force,   x_0 = x_k

and applies ``u_0``. ``P`` is the discrete LQR's Riccati matrix and ``s_H`` the linear
term of the infinite-horizon value function given the information, so with no active
limit the MPC action *is* the stationary law of that information:

* ``"state"``: future disturbance taken as zero, ``s_H = 0``: the discrete LQR.
* ``"preview"``: ``d_i = Bp v_i`` with the road velocity ``v`` of the preview heights
  under the PreviewPolicy's road model (linear between preview points,
  :func:`baselines.policies.preview_velocity_map`) and zero beyond the preview;
  ``s_H = sum_{j>=H} (Acl')^{j-H+1} P d_j``: the discrete preview LQ.
* ``"full"``: ``d_i = Gamma Phi^i w`` from the exosystem state ``w``, exact;
  ``s_H = Pxw Phi^H w`` (the full-information value's cross term): the discrete
  full-information law.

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
``benchmarks/bench_mpc.py`` measures both (the numbers are in the README's table).
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from baselines.lq_discrete import discrete_full_information, discrete_lqr
from baselines.policies import BaselinePolicy, preview_velocity_map
from gym_suspension.dynamics import discretize
from gym_suspension.observations import unscale_full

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


class MPC:
    """Receding-horizon constrained LQ law ``u_k = MPC(x_k, info_k)`` (module docstring).

    Parameters
    ----------
    model : DiscreteModel
        The car's exact discrete model (``config.model``).
    max_force : float
        Force limit, N; finite and > 0.
    horizon : int
        Prediction horizon H >= 1, steps.
    information : {"state", "preview", "full"}
        What the disturbance prediction uses.
    velocity_map : ndarray, shape (Hp, P+1), optional
        Preview heights to per-step road velocities; required for ``"preview"``.
    solver : {"active_set", "piqp"}
        QP solver, see :class:`BoxQP`.
    """

    def __init__(
        self,
        model: Any,
        max_force: float,
        horizon: int = 50,
        information: str = "state",
        *,
        velocity_map: FloatArray | None = None,
        solver: str = "active_set",
    ) -> None:
        H = self.horizon = check_horizon(horizon)
        self.information = check_choice("information", information, INFORMATION)
        limit = float(max_force)
        if not np.isfinite(limit) or limit <= 0.0:
            raise ValueError(f"max_force must be finite and > 0 N; got max_force={max_force!r}")
        self.max_force = limit
        Ad, Bd = np.asarray(model.Ad, float), np.asarray(model.Bd, float).reshape(4, -1)
        Q, R = np.asarray(model.Q, float), np.atleast_2d(np.asarray(model.R, float))
        n, m = Bd.shape
        N = np.asarray(model.N, float).reshape(n, m)
        self.n, self.m = n, m
        lq = discrete_lqr(Ad, Bd, Q, R, N)
        self.K, self.P = np.asarray(lq.K), np.asarray(lq.P)
        P = self.P
        horizon_qp = condensed_horizon(Ad, Bd, Q, R, N, P, np.full(m, limit), H)
        self.qp = BoxQP(horizon_qp.hessian, solver)
        self.Gx = horizon_qp.Gx
        Gd, GsH = horizon_qp.Gd, horizon_qp.GsH
        Acl = Ad - Bd @ self.K
        if self.information == "state":
            self.Ge = np.zeros((H * m, 0))
        elif self.information == "full":
            fi = discrete_full_information(
                Ad, Bd, model.exosystem_input_matrix(), model.exosystem_transition(), Q, R, N
            )
            Gamma, Phi = model.exosystem_input_matrix(), model.exosystem_transition()
            blocks, Phi_i = [], np.eye(Phi.shape[0])
            for _ in range(H):
                blocks.append(Gamma @ Phi_i)
                Phi_i = Phi @ Phi_i
            self.Ge = Gd @ np.vstack(blocks) + GsH @ (np.asarray(fi.Pxw) @ Phi_i)
        else:
            if velocity_map is None:
                raise ValueError("information='preview' needs velocity_map (the preview road)")
            Vm = np.asarray(velocity_map, float)
            _, Bp = discretize(model.A, model.D, model.dt)
            Bp = np.asarray(Bp, float).reshape(n)
            rows = Vm.shape[0]
            D = np.zeros((H * n, Vm.shape[1]))  # stacked d_i per preview height
            for i in range(min(H, rows)):
                D[i * n : (i + 1) * n] = np.outer(Bp, Vm[i])
            s = np.zeros((n, Vm.shape[1]))  # s_H = sum_{j>=H} (Acl')^{j-H+1} P Bp v_j
            for j in range(rows - 1, H - 1, -1):
                s = Acl.T @ (np.outer(P @ Bp, Vm[j]) + s)
            self.Ge = Gd @ D + GsH @ s
        self._warm: FloatArray | None = None

    def reset(self) -> None:
        """Forget the warm start (a new episode)."""
        self._warm = None

    def plan(self, x: FloatArray, info: FloatArray | None = None) -> FloatArray:
        """Optimal forces ``u_0 .. u_{H-1}`` (H, m), N, from state ``x`` and information.

        ``info`` is the exosystem state ``w`` (``"full"``), the preview heights in m
        (``"preview"``) or nothing (``"state"``).
        """
        g, v = warm_solve(self.qp, self.Gx, self.Ge, x, info, self._warm, self.m)
        self._warm = v
        self.last_gradient = g
        return (v * self.max_force).reshape(self.horizon, self.m)

    def __call__(self, x: FloatArray, info: FloatArray | None = None) -> FloatArray:
        """The applied force ``u_0`` (m,), N."""
        return self.plan(x, info)[0]


class MPCPolicy(BaselinePolicy):
    """MPC under the env's force limit with SB3's ``predict`` (see :class:`MPC`).

    Parameters
    ----------
    env : gymnasium.Env
        A ``QuarterCar-v0`` env (or wrapper); its ``unwrapped.config`` gives the model,
        the observation scaling, the force limit and the preview geometry.
    horizon : int
        Prediction horizon H >= 1, steps (default 50).
    information : {"state", "preview", "full"}, optional
        Default: the env's obs mode. ``"state"`` serves every obs mode with the state;
        ``"preview"`` and ``"full"`` need that obs mode.
    solver : {"active_set", "piqp"}
        QP solver (:class:`BoxQP`).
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
        config = env.unwrapped.config if hasattr(env, "unwrapped") else env
        super().__init__(config)
        information = self.information = policy_information(information, config.obs_mode)
        self.name = f"mpc_{information}"
        vm = preview_velocity_map(config) if information == "preview" else None
        self.mpc = MPC(
            self.model, config.max_force, horizon, information, velocity_map=vm, solver=solver
        )
        self._laws = [self.mpc]
        self._build = (self.model, config.max_force, horizon, information, vm, solver)

    def _law(self, i: int) -> MPC:
        while len(self._laws) <= i:  # one warm start per env of a batch
            model, limit, horizon, information, vm, solver = self._build
            self._laws.append(
                MPC(model, limit, horizon, information, velocity_map=vm, solver=solver)
            )
        return self._laws[i]

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        for i in index:
            self._law(int(i)).reset()

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        x = self.decode_state(obs)
        if self.information == "full":
            info = unscale_full(obs, self.config)[1]
        elif self.information == "preview":
            info = obs[:, 4:] * self.config.road_rms
        else:
            info = [None] * obs.shape[0]
        return np.array([self._law(i)(x[i], info[i])[0] for i in range(obs.shape[0])])

    def __repr__(self) -> str:
        return (
            f"MPCPolicy(obs_mode={self.config.obs_mode!r}, information={self.information!r}, "
            f"horizon={self.mpc.horizon})"
        )
