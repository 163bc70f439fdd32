"""Model predictive control of the quarter car under force limits: the family's MPC.

:class:`MPCPolicy` is :class:`baselines.vehicle_mpc.VehicleMPCPolicy` on the quarter
vehicle (its v1 name); the condensed QP and its solver are in
:mod:`baselines.horizon_qp`. The design, as v1 described it:

At every step the law solves the receding-horizon QP

    min  sum_{i=0}^{H-1} (x_i'Q x_i + 2 x_i'N u_i + u_i'R u_i) + x_H'P x_H + 2 s_H'x_H
    s.t. x_{i+1} = Ad x_i + Bd u_i + d_i,   |u_i| <= max_force,   x_0 = x_k

and applies ``u_0``. ``P`` is the discrete LQR's Riccati matrix and ``s_H`` the linear
term of the infinite-horizon value function given the information, so with no active
limit the MPC action *is* the stationary law of that information:

* ``"state"``: future disturbance taken as zero, ``s_H = 0``: the discrete LQR.
* ``"preview"``: ``d_i`` of the preview heights under the preview LQ's road model
  (linear between preview points, :func:`baselines.vehicle_control.preview_blocks`)
  and zero beyond the preview; ``s_H`` the preview recursion beyond H: the discrete
  preview LQ.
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
``benchmarks/bench_mpc.py`` measures both.
"""

from __future__ import annotations

from typing import Any

from baselines.horizon_qp import (
    INFORMATION,
    SOLVERS,
    BoxQP,
    CondensedHorizon,
    check_choice,
    check_horizon,
    condensed_horizon,
    policy_information,
    warm_solve,
)
from baselines.policies import quarter_config
from baselines.vehicle_mpc import VehicleMPCPolicy


class MPCPolicy(VehicleMPCPolicy):
    """MPC under the quarter car's force limit with SB3's ``predict``.

    The family's :class:`~baselines.vehicle_mpc.VehicleMPCPolicy` on the quarter vehicle.

    Parameters
    ----------
    env : gymnasium.Env
        A ``QuarterCar-v0`` env (or wrapper, or its config).
    horizon : int
        Prediction horizon H >= 1, steps (default 50).
    information : {"state", "preview", "full"}, optional
        Default: the env's obs mode. ``"state"`` serves every obs mode with the state;
        ``"preview"`` and ``"full"`` need that obs mode.
    solver : {"active_set", "piqp"}
        QP solver (:class:`~baselines.horizon_qp.BoxQP`).
    """

    def __init__(
        self,
        env: Any,
        *,
        horizon: int = 50,
        information: str | None = None,
        solver: str = "active_set",
    ) -> None:
        config = getattr(getattr(env, "unwrapped", env), "config", env)
        config = quarter_config(config, type(self).__name__)
        super().__init__(config, horizon=horizon, information=information, solver=solver)

    def __repr__(self) -> str:
        return (
            f"MPCPolicy(obs_mode={self.config.obs_mode!r}, information={self.information!r}, "
            f"horizon={self.mpc.horizon})"
        )


__all__ = [  # the QP numerics stay importable from here (baselines.horizon_qp)
    "INFORMATION",
    "SOLVERS",
    "BoxQP",
    "CondensedHorizon",
    "MPCPolicy",
    "check_choice",
    "check_horizon",
    "condensed_horizon",
    "policy_information",
    "warm_solve",
]
