"""The constrained clairvoyant optimum ``J*_c`` (baselines/constrained.py).

Optimality is checked without the QP's own data: the gradient of the episode cost is
computed by an adjoint pass over the plain dynamics, and short horizons are re-solved
by scipy (bounded least squares, SLSQP) on the condensed problem.
"""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import piqp  # noqa: F401  (a dev dependency: these tests must run, never skip)
import pytest
import scipy.optimize

from baselines import constrained
from baselines.constrained import ConstrainedSolution, constrained_clairvoyant_optimum
from baselines.control import VehicleClairvoyant
from baselines.evaluation.quarter import quarter_optimum
from baselines.evaluation.rollout import rollout
from baselines.policies import ClairvoyantPolicy, LQRPolicy, PassivePolicy, SkyhookPolicy
from baselines.riccati import matrix_clairvoyant_optimum
from gym_suspension import ENV_ID

LIMIT = 150.0
"""A force limit (N) that binds on most steps of the default road (the optimum peaks ~600 N)."""
RATTLE = 0.02
"""A suspension travel (m) that binds at 150 N on road seed 0 (peak 23 mm) yet is feasible."""


def make_env(env_kwargs: dict[str, Any], obs_mode: str) -> gym.Env:
    return gym.make(ENV_ID, **env_kwargs, obs_mode=obs_mode)


def _episode(max_force: float = LIMIT, seed: int = 0) -> tuple[Any, dict[str, Any]]:
    env = make_env({"max_force": max_force}, "state")
    env.reset(seed=seed, options={"road_seed": seed})
    u = env.unwrapped
    Q, N, R = u.cost_matrices()
    T = u.n_episode_steps
    data = dict(Ad=u.model.Ad, Bd=u.model.Bd, Q=Q, R=R, N=N)
    data.update(disturbances=u.episode_inputs.disturbance[:T], x0=u.state)
    return env, data


def _gradient(data: dict[str, Any], forces: np.ndarray) -> np.ndarray:
    """dJ/du_k (T, m) of ``sum c_k`` by an adjoint pass over the plain dynamics."""
    Ad, Q, R = data["Ad"], data["Q"], np.atleast_2d(data["R"])
    Bd, N = (np.reshape(data[k], (Ad.shape[0], -1)) for k in ("Bd", "N"))
    d, x = data["disturbances"], np.array(data["x0"], dtype=float)
    u = np.reshape(forces, (d.shape[0], -1))
    X = [x]
    for k in range(d.shape[0]):
        X.append(Ad @ X[-1] + Bd @ u[k] + d[k])
    grad, lam = np.empty_like(u), np.zeros(Ad.shape[0])  # lam = dJ/dx_{k+1}, none after x_T
    for k in range(d.shape[0] - 1, -1, -1):
        grad[k] = 2 * N.T @ X[k] + 2 * R @ u[k] + Bd.T @ lam
        lam = 2 * Q @ X[k] + 2 * N @ u[k] + Ad.T @ lam
    return grad


def test_force_limited_optimum_satisfies_the_kkt_conditions() -> None:
    """Free forces have zero gradient; forces at +limit a gradient <= 0, at -limit >= 0."""
    _, data = _episode()
    sol = constrained_clairvoyant_optimum(**data, max_force=LIMIT)
    assert sol.status == "PIQP_SOLVED" and sol.kkt_residual < 1e-7
    assert sol.forces.shape == (2000, 1) and sol.states.shape == (2001, 4)
    assert np.abs(sol.forces).max() <= LIMIT and sol.limit_active and sol.n_force_active > 100
    g = _gradient(data, sol.forces)[:, 0] / np.abs(_gradient(data, 0 * sol.forces)).max()
    u = sol.forces[:, 0] / LIMIT
    # g_k = -mu_k sign(u_k) with a multiplier mu_k >= 0 and mu_k (1 - |u_k|) = 0; in the
    # middle of the range that is g_k = 0 (a few forces sit within 1e-5 of the limit with
    # a small multiplier, so the products, not the two sets, are what must vanish).
    mu = -g * np.sign(u)
    assert mu.min() > -1e-8
    assert np.max(mu * (1 - np.abs(u))) < 1e-8
    # Every force at its limit is needed there: a multiplier well away from zero.
    assert np.median(mu[np.abs(u) > 1 - 1e-6]) > 1e-3


def test_equals_the_unconstrained_optimum_when_no_limit_binds() -> None:
    """The default limit (2000 N) is never reached, so J*_c = J* and the forces agree."""
    _, data = _episode(max_force=2000.0)
    free = matrix_clairvoyant_optimum(
        *(data[k] for k in ("Ad", "Bd", "Q", "R", "N", "disturbances", "x0"))
    )
    sol = constrained_clairvoyant_optimum(**data, max_force=2000.0)
    assert abs(sol.total_cost / free.total_cost - 1) < 1e-9
    assert np.abs(sol.forces[:, 0] - free.forces).max() < 1e-6 * np.abs(free.forces).max()
    assert not sol.limit_active and sol.n_force_active == 0


@pytest.mark.parametrize("seed", [101, 102])
def test_lies_between_the_unconstrained_optimum_and_every_limited_controller(seed: int) -> None:
    env, data = _episode(seed=seed)
    sol = constrained_clairvoyant_optimum(**data, max_force=LIMIT)
    floor = quarter_optimum(env).mean_cost
    assert sol.mean_cost > floor * 1.1  # the limit binds: J*_c is well above J*
    cfg = env.unwrapped.config
    for policy in (PassivePolicy(cfg), SkyhookPolicy(cfg), LQRPolicy(cfg)):
        traj = rollout(env, policy, seed)
        assert np.abs(traj.force).max() <= LIMIT
        assert sol.mean_cost < np.mean(traj.cost), type(policy).__name__
    env.close()


def _condensed(data: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Residual map ``J(u) = |L u - b|^2`` and state map ``x_k = Xf_k + Gam_k u``."""
    Ad, Q, R = data["Ad"], data["Q"], np.atleast_2d(data["R"])
    Bd, N = (np.reshape(data[k], (Ad.shape[0], -1)) for k in ("Bd", "N"))
    d, n, m = data["disturbances"], *Bd.shape
    T = d.shape[0]

    def simulate(u: np.ndarray, x0: np.ndarray, dist: np.ndarray) -> np.ndarray:
        X = [x0]
        for k in range(T):
            X.append(Ad @ X[-1] + Bd @ u[k] + dist[k])
        return np.array(X[:-1])

    Xf = simulate(np.zeros((T, m)), np.asarray(data["x0"], float), d)
    Gam = np.empty((T, n, T * m))
    for j in range(T * m):
        e = np.zeros(T * m)
        e[j] = 1.0
        Gam[:, :, j] = simulate(e.reshape(T, m), np.zeros(n), np.zeros_like(d))
    w, V = np.linalg.eigh(np.block([[Q, N], [N.T, R]]))
    W = np.sqrt(np.clip(w, 0.0, None))[:, None] * V.T  # M = W'W
    select = np.zeros((T, m, T * m))
    step, actuator = np.divmod(np.arange(T * m), m)
    select[step, actuator, np.arange(T * m)] = 1.0
    L = np.einsum("ij,kjc->kic", W, np.concatenate([Gam, select], axis=1)).reshape(-1, T * m)
    b = -np.einsum("ij,kj->ki", W, np.hstack([Xf, np.zeros((T, m))])).ravel()
    return L, b, Xf, Gam


def _short_problem(two_actuators: bool, x0: Any = (0.005, 0.0, 0.1, -0.3)) -> dict[str, Any]:
    """40 steps of the default road from a moving car, so the limits bind early.

    From the default ``x0`` the first force is free (so the ``x_0'N u_0`` term counts).
    """
    _, data = _episode()
    data["disturbances"] = data["disturbances"][:40]
    data["x0"] = np.array(x0, dtype=float)
    if two_actuators:  # a second, weaker actuator on the wheel alone, cheaper to use
        Bd = np.reshape(data["Bd"], (4, 1))
        wheel = np.array([0.0, 0.0, 0.0, -2 * Bd[3, 0]])
        data["Bd"] = np.column_stack([Bd, wheel])
        data["R"] = np.diag([data["R"][0, 0], 0.5 * data["R"][0, 0]])
        data["N"] = np.column_stack([data["N"], np.zeros(4)])
    return data


@pytest.mark.parametrize(
    ("two_actuators", "limit"), [(False, LIMIT), (True, np.array([LIMIT, 60.0]))]
)
def test_matches_bounded_least_squares_on_a_short_horizon(two_actuators: bool, limit: Any) -> None:
    data = _short_problem(two_actuators)
    sol = constrained_clairvoyant_optimum(**data, max_force=limit)
    L, b, _, _ = _condensed(data)
    m = 2 if two_actuators else 1
    bound = np.tile(np.broadcast_to(limit, (m,)), 40)
    ref = scipy.optimize.lsq_linear(L, b, bounds=(-bound, bound), method="bvls", tol=1e-14)
    J_ref = float(np.sum((L @ ref.x - b) ** 2))
    assert sol.n_force_active > 5 and abs(sol.forces[0, 0]) < 0.9 * LIMIT  # bind later
    assert abs(sol.total_cost / J_ref - 1) < 1e-9
    assert np.abs(sol.forces.ravel() - ref.x).max() < 1e-5 * bound.max()


def test_rattle_space_matches_slsqp_on_a_short_horizon() -> None:
    data = _short_problem(False, x0=(0.01, 0.0, 0.3, 0.0))
    r = 0.036  # the force-limited optimum reaches 39.7 mm; below 0.034 it is infeasible
    C = np.array([1.0, 0.0, 0.0, 0.0])
    sol = constrained_clairvoyant_optimum(**data, max_force=LIMIT, rattle_space=r, rattle_output=C)
    assert sol.n_rattle_active > 0 and np.abs(sol.states[:-1, 0]).max() <= r * (1 + 1e-9)
    L, b, Xf, Gam = _condensed(data)
    # Forces per limit keep SLSQP well scaled; x_k (k >= 1) = Xf_k + Gam_k u.
    y0, Gy = Xf[1:] @ C, LIMIT * np.einsum("i,kic->kc", C, Gam[1:])
    res = scipy.optimize.minimize(
        lambda v: float(np.sum((LIMIT * L @ v - b) ** 2)),
        np.zeros(40),
        jac=lambda v: 2 * LIMIT * L.T @ (LIMIT * L @ v - b),
        bounds=[(-1.0, 1.0)] * 40,
        constraints=[
            {"type": "ineq", "fun": lambda v: r - y0 - Gy @ v, "jac": lambda v: -Gy},
            {"type": "ineq", "fun": lambda v: r + y0 + Gy @ v, "jac": lambda v: Gy},
        ],
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    assert res.success, res.message
    assert abs(sol.total_cost / res.fun - 1) < 1e-6
    force_only = constrained_clairvoyant_optimum(**data, max_force=LIMIT)
    assert sol.total_cost > force_only.total_cost


def test_rattle_space_on_the_full_episode() -> None:
    """J*_c with |x1| <= r costs more than J*_c alone, and keeps every step inside r."""
    _, data = _episode()
    force_only = constrained_clairvoyant_optimum(**data, max_force=LIMIT)
    assert np.abs(force_only.states[:-1, 0]).max() > RATTLE  # so the rattle space binds
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    sol = constrained_clairvoyant_optimum(
        **data, max_force=LIMIT, rattle_space=RATTLE, rattle_output=C
    )
    assert sol.total_cost > force_only.total_cost and sol.n_rattle_active > 0
    assert np.abs(sol.states[:-1, 0]).max() <= RATTLE * (1 + 1e-9)
    assert np.abs(sol.forces).max() <= LIMIT and sol.kkt_residual < 1e-7


def test_infeasible_rattle_space_is_a_clear_error() -> None:
    _, data = _episode()
    C = np.array([1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"rattle_space=1e-05 is infeasible.*PIQP_PRIMAL_INF"):
        constrained_clairvoyant_optimum(**data, max_force=LIMIT, rattle_space=1e-5, rattle_output=C)
    data["x0"] = np.array([0.03, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="x0 starts outside it"):
        constrained_clairvoyant_optimum(**data, max_force=LIMIT, rattle_space=0.02, rattle_output=C)
    # A failed solve does not poison the solver kept for the configuration.
    data["x0"] = np.zeros(4)
    assert constrained_clairvoyant_optimum(**data, max_force=LIMIT).status == "PIQP_SOLVED"


def test_clairvoyant_policy_replays_the_constrained_optimum_through_the_env() -> None:
    env = make_env({"max_force": LIMIT}, "state")
    policy = ClairvoyantPolicy(env, within_limits=True)
    traj = rollout(env, policy, 101)
    assert isinstance(policy.solution, ConstrainedSolution)
    # Forces at the limit pass exactly (action 1.0); inside it, float32 actions round.
    assert abs(np.mean(traj.cost) / policy.solution.mean_cost - 1) < 1e-9
    assert np.abs(traj.force - policy.solution.forces).max() < 1e-4
    env.close()


def test_clairvoyant_policy_keeps_the_unconstrained_optimum_when_nothing_binds() -> None:
    """Default env: the plan is J*'s own forces, so default evaluations are unchanged."""
    env = make_env({}, "state")
    rattle = env.unwrapped.config.rattle_space
    policy = ClairvoyantPolicy(env, within_limits=True, rattle_space=rattle)
    env.reset(seed=101, options={"road_seed": 101})
    today = quarter_optimum(env).forces
    traj = rollout(env, policy, 101)
    # The quarter car's oracle is the family's: its J* plan, the same forces bit for bit.
    assert isinstance(policy.solution, VehicleClairvoyant)
    assert np.array_equal(policy.solution.forces[:, 0], today)
    assert abs(np.mean(traj.cost) / traj.optimal_mean_cost - 1) < 1e-9
    env.close()


def test_solver_is_reused_and_episodes_reproduce() -> None:
    env, first = _episode(seed=101)
    a = constrained_clairvoyant_optimum(**first, max_force=LIMIT)
    _, second = _episode(seed=102)
    constrained_clairvoyant_optimum(**second, max_force=LIMIT)
    again = constrained_clairvoyant_optimum(**first, max_force=LIMIT)
    assert abs(again.total_cost / a.total_cost - 1) < 1e-12
    key = [k for k, v in constrained._solver_cache.items() if v.T == 2000 and v.G is None]
    assert len(key) == 1  # one solver for the configuration, not one per episode


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_force": 0.0}, r"max_force must be finite and > 0 N.*got 0\.0"),
        ({"max_force": -5.0}, r"max_force must be finite and > 0 N.*got -5\.0"),
        ({"max_force": np.inf}, r"max_force must be finite and > 0 N.*got inf"),
        ({"max_force": np.nan}, r"max_force must be finite and > 0 N.*got nan"),
        ({"max_force": [1.0, 2.0]}, r"max_force .*one per actuator \(shape \(1,\)\).*\[1\.0, 2"),
        ({"max_force": "big"}, r"max_force must be finite .*got 'big'"),
        (
            {"max_force": LIMIT, "rattle_space": 0.0, "rattle_output": np.eye(4)[0]},
            r"rattle_space must be finite and > 0 output units.*got 0\.0",
        ),
        ({"max_force": LIMIT, "rattle_space": 0.02}, "rattle_output is required"),
        ({"max_force": LIMIT, "rattle_output": np.eye(4)[0]}, "rattle_output needs rattle_space"),
        (
            {"max_force": LIMIT, "state_scale": [1.0, 1.0, 0.0, 1.0]},
            r"state_scale must be finite and > 0 state units.*got \[1\.0, 1\.0, 0\.0",
        ),
    ],
    ids=[
        "force-zero",
        "force-negative",
        "force-inf",
        "force-nan",
        "force-shape",
        "force-string",
        "rattle-zero",
        "rattle-without-output",
        "output-without-rattle",
        "scale-zero",
    ],
)
def test_bad_arguments_name_the_argument_value_and_allowed(
    kwargs: dict[str, Any], message: str
) -> None:
    _, data = _episode()
    with pytest.raises(ValueError, match=message):
        constrained_clairvoyant_optimum(**data, **kwargs)


@pytest.mark.parametrize("value", [0.0, -0.01, float("nan"), "wide"])
def test_clairvoyant_policy_rejects_a_bad_rattle_space(value: Any) -> None:
    env = make_env({}, "state")
    with pytest.raises(ValueError, match=r"rattle_space must be None or a finite number > 0 m"):
        ClairvoyantPolicy(env, within_limits=True, rattle_space=value)
    env.close()


def test_missing_solver_is_an_import_error_with_an_install_hint(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "piqp", None)  # makes `import piqp` fail
    monkeypatch.setattr(constrained, "_solver_cache", {})
    _, data = _episode()
    with pytest.raises(ImportError, match="pip install piqp"):
        constrained_clairvoyant_optimum(**data, max_force=LIMIT)
    # Importing the baselines never needs the solver.
    code = "import sys; sys.modules['piqp'] = None; import baselines.policies, baselines.evaluate"
    subprocess.run([sys.executable, "-c", code], check=True)


# ----- the vehicle family (vehicle_constrained_optimum) -------------------------------------
VEHICLE_SHORT = {"road_length": 40.0, "n_harmonics": 20}  # 200 steps


def _vehicle_episode(env_id: str, mode: str = "state", seed: int = 4, **kwargs: Any) -> Any:
    import gymnasium as gym

    env = gym.make(env_id, obs_mode=mode, **{**VEHICLE_SHORT, **kwargs})
    env.reset(seed=seed, options={"road_seed": seed})
    return env


def _vehicle_gradient(env: Any, forces: np.ndarray) -> tuple[float, np.ndarray]:
    """``(J, dJ/du (T, m))`` from the description's outputs, by an adjoint pass.

    Independent of the QP's ``Q, N, R, Sxr, Sur``: the cost is ``sum_k y_k'W y_k + rho
    |u_k|^2`` with ``y = C x + Du u + Dr r`` of the vehicle description.
    """
    u = env.unwrapped
    v, model = u.vehicle, u.model
    T = u.n_episode_steps
    d, r = u.episode_inputs.disturbance[:T], u.episode_inputs.height[:T]
    W, rho = model.W, model.weights.force
    X = [u.state]
    for k in range(T):
        X.append(model.Ad @ X[-1] + model.Bd @ forces[k] + d[k])
    Y = [v.C @ X[k] + v.Du @ forces[k] + v.Dr @ r[k] for k in range(T)]
    J = float(sum(y @ (W * y) for y in Y) + rho * np.sum(forces**2))
    grad, lam = np.empty_like(forces), np.zeros(v.n_states)
    for k in range(T - 1, -1, -1):
        wy = 2 * W * Y[k]
        grad[k] = v.Du.T @ wy + 2 * rho * forces[k] + model.Bd.T @ lam
        lam = v.C.T @ wy + model.Ad.T @ lam
    return J, grad


@pytest.mark.parametrize(
    ("env_id", "limit"),
    [
        ("gym_suspension/HalfCar-v0", 300.0),
        ("gym_suspension/HalfCar-v0", (300.0, 100.0)),
        ("gym_suspension/TrackedVehicle-v0", 80.0),
    ],
)
def test_vehicle_optimum_satisfies_the_kkt_conditions(env_id: str, limit: Any) -> None:
    """Free forces have zero gradient of the description's cost; bound ones push outwards."""
    from baselines.constrained import vehicle_constrained_plan

    env = _vehicle_episode(env_id, max_force=limit)
    sol = vehicle_constrained_plan(env)
    U = env.unwrapped.config.max_forces
    assert sol.status == "PIQP_SOLVED" and sol.kkt_residual < 1e-7
    assert np.all(np.abs(sol.forces) <= U) and sol.n_force_active > 10
    J, g = _vehicle_gradient(env, sol.forces)
    assert abs(J / sol.total_cost - 1.0) < 1e-9  # the stage costs include the road terms
    g = g / np.abs(_vehicle_gradient(env, 0 * sol.forces)[1]).max()
    v = sol.forces / U
    mu = -g * np.sign(v)
    assert mu.min() > -1e-7
    assert np.max(mu * (1 - np.abs(v))) < 1e-7
    if isinstance(limit, tuple):  # the weaker rear actuator binds more often
        active = np.abs(v) > 1 - 1e-6
        assert active[:, 1].sum() > active[:, 0].sum()
    env.close()


def test_vehicle_optimum_equals_J_star_when_nothing_binds() -> None:
    from baselines.constrained import vehicle_constrained_plan
    from baselines.policies import episode_optimum

    env = _vehicle_episode("gym_suspension/FullCar-v0", max_force=5000.0)
    free = episode_optimum(env)
    sol = vehicle_constrained_plan(env)
    assert not sol.limit_active and sol.n_force_active == 0
    assert abs(sol.total_cost / free.total_cost - 1.0) < 1e-8
    assert np.abs(sol.forces - free.forces).max() < 1e-5 * np.abs(free.forces).max()
    env.close()


def test_vehicle_optimum_lies_below_every_clipped_controller_and_the_replay_reaches_it() -> None:
    from baselines.constrained import vehicle_constrained_plan
    from baselines.evaluation.rollout import rollout
    from baselines.mpc import MPCPolicy
    from baselines.policies import (
        ConstrainedClairvoyantPolicy,
        FullInformationPolicy,
        LQRPolicy,
        PreviewPolicy,
        SkyhookPolicy,
    )

    env_id, limit, seed = "gym_suspension/HalfCar-v0", 300.0, 4
    env = _vehicle_episode(env_id, max_force=limit, seed=seed)
    jc = vehicle_constrained_plan(env).mean_cost
    env.close()
    costs = {}
    for name, mode, build in (
        ("skyhook", "state", SkyhookPolicy),
        ("lqr", "state", LQRPolicy),
        ("preview", "preview", PreviewPolicy),
        ("full", "full", lambda e: FullInformationPolicy(e, form="discrete")),
        ("mpc_full", "full", MPCPolicy),
        ("replay", "state", ConstrainedClairvoyantPolicy),
    ):
        env = _vehicle_episode(env_id, mode, max_force=limit)
        costs[name] = rollout(env, build(env), seed).cost.mean()
        env.close()
    assert abs(costs.pop("replay") / jc - 1.0) < 1e-9
    assert min(costs.values()) >= jc * (1 - 1e-12)
    assert costs["lqr"] > 1.2 * jc  # the limit matters
    assert costs["mpc_full"] < costs["full"]


def test_vehicle_rattle_space_and_bad_limits() -> None:
    from baselines.constrained import vehicle_constrained_plan

    env = _vehicle_episode("gym_suspension/HalfCar-v0", max_force=300.0)
    free = vehicle_constrained_plan(env)
    v = env.unwrapped.vehicle
    susp = list(v.outputs_of_kind("susp_defl"))
    peak = np.abs(free.states[:-1] @ v.C[susp].T).max()
    sol = vehicle_constrained_plan(env, rattle_space=0.9 * peak)
    assert sol.n_rattle_active > 0 and sol.total_cost > free.total_cost
    assert np.abs(sol.states[:-1] @ v.C[susp].T).max() <= 0.9 * peak * (1 + 1e-6)
    with pytest.raises(ValueError, match="max_force"):
        vehicle_constrained_plan(env, max_force=(300.0, 200.0, 100.0))
    with pytest.raises(ValueError, match="max_force"):
        vehicle_constrained_plan(env, max_force=0.0)
    with pytest.raises(ValueError, match="rattle_space"):
        vehicle_constrained_plan(env, rattle_space=1e-5)
    env.close()


def test_quarter_car_evaluation_reports_J_over_J_star_c_when_the_limit_binds() -> None:
    from baselines.evaluation.controllers import quarter_controllers, quarter_limited_controllers
    from baselines.evaluation.quarter import run_evaluation as quarter_evaluation
    from baselines.evaluation.report import quarter_markdown_table

    base = quarter_controllers()
    controllers = {k: base[k] for k in ("passive", "lqr", "clairvoyant")}
    doc = quarter_evaluation(
        controllers,
        {"max_force": LIMIT},
        episodes=2,
        progress=False,
        limited={"mpc_state": quarter_limited_controllers()["mpc_state"]},
    )
    c = doc["controllers"]
    assert set(c) == {"passive", "lqr", "clairvoyant", "mpc_state"}
    assert abs(c["clairvoyant"]["constrained_ratio"]["mean"] - 1.0) < 1e-9
    for name, metrics in c.items():
        assert metrics["constrained_ratio"]["min"] >= 1.0 - 1e-9, name
    assert c["mpc_state"]["mean_cost"]["mean"] < c["lqr"]["mean_cost"]["mean"]
    assert "| J/J*_c |" in quarter_markdown_table(doc)
    free = quarter_evaluation({"lqr": base["lqr"]}, {}, episodes=1, progress=False,
                              limited=quarter_limited_controllers())  # fmt: skip
    assert set(free["controllers"]) == {"lqr"} and "constrained_optimum" not in free
    assert "J/J*_c" not in quarter_markdown_table(free)


def test_vehicle_optimum_and_mpc_with_actuator_lag() -> None:
    """With actuator lag the force states are part of x; J*_c still bounds MPC and LQR."""
    from baselines.constrained import vehicle_constrained_plan
    from baselines.evaluation.rollout import rollout
    from baselines.mpc import MPCPolicy
    from baselines.policies import LQRPolicy

    kwargs = {"actuator": "lag", "max_force": 300.0}
    env = _vehicle_episode("gym_suspension/HalfCar-v0", **kwargs)
    sol = vehicle_constrained_plan(env)
    assert sol.n_force_active > 10 and sol.kkt_residual < 1e-7
    J, _ = _vehicle_gradient(env, sol.forces)
    assert abs(J / sol.total_cost - 1.0) < 1e-9
    env.close()
    costs = {}
    for name, mode, build in (
        ("lqr", "state", LQRPolicy),
        ("mpc_full", "full", MPCPolicy),
    ):
        env = _vehicle_episode("gym_suspension/HalfCar-v0", mode, **kwargs)
        costs[name] = rollout(env, build(env), 4).cost.mean()
        env.close()
    assert sol.mean_cost <= costs["mpc_full"] < costs["lqr"]
