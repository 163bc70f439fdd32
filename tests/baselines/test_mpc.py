"""Model predictive control under force limits (baselines/mpc.py)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import piqp  # noqa: F401  (a dev dependency: these tests must run, never skip)
import pytest
import scipy.optimize

from baselines.constrained import constrained_plan
from baselines.evaluation.rollout import rollout
from baselines.horizon_qp import BoxQP
from baselines.mpc import MPCLaw, MPCPolicy
from baselines.policies import FullInformationPolicy, LQRPolicy, PreviewPolicy
from gym_suspension import ENV_ID

LIMIT = 150.0
"""A force limit (N) that binds on most steps of the default road."""


def make_env(env_kwargs: dict[str, Any], obs_mode: str) -> gym.Env:
    return gym.make(ENV_ID, **env_kwargs, obs_mode=obs_mode)


def _compare(mode: str, reference: Any, steps: int = 150) -> float:
    """Largest |u_mpc - u_ref| / max|u_ref| along the reference's own trajectory."""
    env = make_env({}, mode)  # default max_force: never binds on the default road
    obs, _ = env.reset(seed=7, options={"road_seed": 7})
    mpc = MPCPolicy(env)
    ref = reference(env.unwrapped.config)
    zero = np.zeros(1, dtype=np.int64)
    diffs, sizes = [], []
    for _ in range(steps):
        batch = np.asarray(obs, dtype=np.float64)[None]
        u_mpc, u_ref = mpc.force(batch, zero)[0], ref.force(batch, zero)[0]
        diffs.append(abs(u_mpc - u_ref))
        sizes.append(abs(u_ref))
        obs, *_ = env.step(ref.predict(obs)[0])
    assert max(sizes) > 50.0  # the comparison is not between two zeros
    return max(diffs) / max(sizes)


def test_state_mpc_equals_discrete_lqr_without_binding_limit() -> None:
    assert _compare("state", LQRPolicy) < 1e-8


def test_full_mpc_equals_discrete_full_information_without_binding_limit() -> None:
    def reference(config: Any) -> FullInformationPolicy:
        return FullInformationPolicy(config, form="discrete")

    assert _compare("full", reference) < 1e-8


def test_preview_mpc_equals_preview_lq_without_binding_limit() -> None:
    assert _compare("preview", PreviewPolicy) < 1e-8


@pytest.mark.parametrize("mode", ["state", "preview", "full"])
def test_forces_respect_the_limit_and_it_binds(mode: str) -> None:
    env = make_env({"max_force": LIMIT}, mode)
    obs, _ = env.reset(seed=3, options={"road_seed": 3})
    policy = MPCPolicy(env)
    law = policy.mpc
    peaks, at_limit = [], 0
    for k in range(300):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        planned = policy._warm[0] * law.limits[0]  # the whole plan of this step, N
        peaks.append(float(np.abs(planned).max()))
        at_limit += bool(abs(planned[0]) >= LIMIT * (1 - 1e-9))
        assert abs(float(action[0])) <= 1.0
        obs, *_ = env.step(action)
    assert max(peaks) <= LIMIT * (1 + 1e-12)
    assert at_limit > 10  # the limit is really active


def _mean_cost(env: Any, policy: Any, seed: int) -> float:
    return float(rollout(env, policy, seed).cost.mean())


def test_state_mpc_cost_between_constrained_optimum_and_clipped_lqr() -> None:
    env = make_env({"max_force": LIMIT}, "state")
    seed = 1_000_000
    lqr = _mean_cost(env, LQRPolicy(env.unwrapped.config), seed)
    mpc = _mean_cost(env, MPCPolicy(env), seed)
    env.reset(seed=seed, options={"road_seed": seed})
    optimum = constrained_plan(env).mean_cost
    print(f"J*_c {optimum:.6f}  MPC-state {mpc:.6f}  clipped LQR {lqr:.6f}")
    assert optimum <= mpc <= lqr
    assert mpc < lqr * (1 - 1e-4)  # strictly better, not an accident of equal forces


def test_full_mpc_cost_between_constrained_optimum_and_clipped_full_information() -> None:
    env = make_env({"max_force": LIMIT}, "full")
    seed = 1_000_001
    fi = _mean_cost(env, FullInformationPolicy(env.unwrapped.config, form="discrete"), seed)
    mpc = _mean_cost(env, MPCPolicy(env), seed)
    env.reset(seed=seed, options={"road_seed": seed})
    optimum = constrained_plan(env).mean_cost
    print(f"J*_c {optimum:.6f}  MPC-full {mpc:.6f}  clipped full information {fi:.6f}")
    assert optimum <= mpc <= fi


def _qp(horizon: int, mode: str = "full") -> tuple[MPCLaw, np.ndarray]:
    """An MPC law at a binding limit and the QP gradient of a mid-episode step."""
    env = make_env({"max_force": LIMIT}, mode)
    obs, _ = env.reset(seed=5, options={"road_seed": 5})
    policy = MPCPolicy(env, horizon=horizon)
    for _ in range(120):
        obs, *_ = env.step(policy.predict(obs)[0])
    batch = np.asarray(obs, dtype=np.float64)[None]
    policy.force(batch, np.zeros(1, dtype=np.int64))
    return policy.mpc, policy.mpc.last_gradient


def test_qp_solution_matches_scipy_on_a_short_horizon() -> None:
    law, g = _qp(horizon=8)
    v = law.qp.solve(g)
    assert np.any(np.abs(v) >= 1 - 1e-12)  # some bound active
    L = np.linalg.cholesky(law.qp.H)  # 0.5 v'Hv + g'v = 0.5 |L'v + L^-1 g|^2 + const
    ref = scipy.optimize.lsq_linear(L.T, -np.linalg.solve(L, g), bounds=(-1, 1), tol=1e-14)
    assert np.abs(v - ref.x).max() < 1e-7

    def objective(z: np.ndarray) -> float:
        return float(0.5 * z @ law.qp.H @ z + g @ z)

    assert objective(v) <= objective(np.clip(ref.x, -1, 1)) + 1e-12 * abs(objective(v))


def test_qp_solution_satisfies_kkt_at_horizon_50_and_matches_piqp() -> None:
    law, g = _qp(horizon=50)
    v = law.qp.solve(g)
    assert np.count_nonzero(np.abs(v) >= 1 - 1e-12) > 0
    assert law.qp.kkt_residual(v, g) < 1e-9
    # The gradient's sign conditions, spelled out.
    grad = law.qp.H @ v + g
    free = np.abs(v) < 1 - 1e-12
    assert np.abs(grad[free]).max() < 1e-8 * np.abs(g).max()
    assert np.all(grad[v >= 1 - 1e-12] <= 1e-8 * np.abs(g).max())
    assert np.all(grad[v <= -1 + 1e-12] >= -1e-8 * np.abs(g).max())
    other = BoxQP(law.qp.H, solver="piqp").solve(g)
    assert np.abs(v - other).max() < 1e-6
    # A perturbed, still feasible point is never better.
    rng = np.random.default_rng(0)
    for _ in range(20):
        z = np.clip(v + 1e-3 * rng.standard_normal(v.size), -1, 1)
        assert 0.5 * z @ law.qp.H @ z + g @ z >= 0.5 * v @ law.qp.H @ v + g @ v - 1e-12


def test_warm_start_does_not_change_the_solution() -> None:
    law, g = _qp(horizon=50, mode="state")
    cold = law.qp.solve(g)
    for warm in (np.ones(cold.size), -np.ones(cold.size), np.zeros(cold.size)):
        assert np.abs(law.qp.solve(g, warm) - cold).max() < 1e-10


@pytest.mark.parametrize("horizon", [0, -3, 2.5, True, "50", None])
def test_bad_horizon_raises(horizon: Any) -> None:
    env = make_env({"max_force": LIMIT}, "state")
    with pytest.raises(ValueError, match=r"horizon must be an int >= 1.*horizon="):
        MPCPolicy(env, horizon=horizon)


def test_bad_information_and_obs_mode_raise() -> None:
    state_env = make_env({"max_force": LIMIT}, "state")
    with pytest.raises(ValueError, match=r"information must be one of .*'preview'.*'bogus'"):
        MPCPolicy(state_env, information="bogus")
    with pytest.raises(ValueError, match=r"information='full' needs obs_mode='full'.*'state'"):
        MPCPolicy(state_env, information="full")
    with pytest.raises(ValueError, match=r"obs_mode in .*'full'.*obs_mode='sensors'"):
        MPCPolicy(make_env({"max_force": LIMIT}, "sensors"))
    with pytest.raises(ValueError, match=r"solver must be one of .*'piqp'.*solver='osqp'"):
        MPCPolicy(state_env, solver="osqp")
    # State information serves the richer obs modes too.
    assert MPCPolicy(make_env({}, "full"), information="state").information == "state"


def test_batched_predict_keeps_one_warm_start_per_env() -> None:
    env = make_env({"max_force": LIMIT}, "state")
    obs, _ = env.reset(seed=2, options={"road_seed": 2})
    policy, single = MPCPolicy(env), MPCPolicy(env)
    batch = np.stack([obs, 0.5 * obs])
    actions, _ = policy.predict(batch, episode_start=np.array([True, True]))
    assert actions.shape == (2, 1)
    assert np.allclose(actions[0], single.predict(obs, episode_start=np.array([True]))[0])


def test_active_set_falls_back_to_piqp(monkeypatch: pytest.MonkeyPatch) -> None:
    law, g = _qp(horizon=20)
    expected = law.qp.solve(g)
    monkeypatch.setattr("baselines.horizon_qp._MAX_ITER", 0)  # no active-set iteration allowed
    qp = BoxQP(law.qp.H)
    v = qp.solve(g)
    assert qp.fallbacks == 1 and qp.iterations == -1
    assert np.abs(v - expected).max() < 1e-6


def test_bad_max_force_and_hessian_raise() -> None:
    # The quarter car's MPC is the family's: its checks, on the quarter vehicle.
    model = make_env({}, "state").unwrapped.vehicle_model
    with pytest.raises(ValueError, match=r"max_forces must be finite and > 0 N.*max_forces=0"):
        MPCLaw(model, 0.0)
    with pytest.raises(ValueError, match=r"needs preview_offsets"):
        MPCLaw(model, LIMIT, information="preview")
    with pytest.raises(np.linalg.LinAlgError):
        BoxQP(-np.eye(3))


# ----- every vehicle ----------------------------------------------------------------------
VEHICLE_SHORT = {"road_length": 40.0, "n_harmonics": 20}  # 200 steps


def _vehicle_env(env_id: str, mode: str, **kwargs: Any) -> Any:
    import gymnasium as gym

    return gym.make(env_id, obs_mode=mode, **{**VEHICLE_SHORT, **kwargs})


def _vehicle_compare(env_id: str, mode: str, reference: Any, **mpc_kwargs: Any) -> float:
    """Largest |u_mpc - u_ref| / max|u_ref| along the reference's trajectory (no binding)."""
    from baselines.mpc import MPCPolicy

    env = _vehicle_env(env_id, mode, max_force=1e5)
    obs, _ = env.reset(seed=7, options={"road_seed": 7})
    mpc, ref = MPCPolicy(env, **mpc_kwargs), reference(env)
    zero = np.zeros(1, dtype=np.int64)
    diffs, sizes = [], []
    for _ in range(120):
        batch = np.asarray(obs, dtype=np.float64)[None]
        u_mpc, u_ref = mpc.force(batch, zero)[0], ref.force(batch, zero)[0]
        diffs.append(np.abs(u_mpc - u_ref).max())
        sizes.append(np.abs(u_ref).max())
        obs, *_ = env.step(ref.predict(obs)[0])
    env.close()
    assert max(sizes) > 20.0
    return max(diffs) / max(sizes)


@pytest.mark.parametrize("env_id", ["gym_suspension/HalfCar-v0", "gym_suspension/FullCar-v0"])
@pytest.mark.parametrize("mode", ["state", "state_x", "preview", "full"])
def test_vehicle_mpc_is_the_stationary_law_without_binding_limit(env_id: str, mode: str) -> None:
    """Unconstrained, MPC with the value function's terminal terms *is* the linear law."""
    from baselines.policies import (
        FullInformationPolicy,
        LQRPolicy,
        PreviewPolicy,
    )

    if mode == "state_x":  # x alone, in the preview obs mode: the LQR on x (road = 0)
        err = _vehicle_compare(
            env_id, "preview", lambda e: LQRPolicy(e, road=False), information="state"
        )
    else:
        reference = {
            "state": LQRPolicy,  # with the heights under the contacts
            "preview": PreviewPolicy,
            "full": lambda e: FullInformationPolicy(e, form="discrete"),
        }[mode]
        err = _vehicle_compare(env_id, mode, reference, horizon=30)
    assert err < 1e-8


@pytest.mark.parametrize("mode", ["state", "preview", "full"])
def test_vehicle_mpc_respects_per_actuator_limits_and_beats_the_clipped_law(mode: str) -> None:
    from baselines.constrained import vehicle_constrained_plan
    from baselines.evaluation.rollout import rollout
    from baselines.mpc import MPCPolicy
    from baselines.policies import (
        FullInformationPolicy,
        LQRPolicy,
        PreviewPolicy,
    )

    env_id, limits, seed = "gym_suspension/HalfCar-v0", (300.0, 150.0), 4
    env = _vehicle_env(env_id, mode, max_force=limits)
    mpc_traj = rollout(env, MPCPolicy(env), seed)
    linear = {
        "state": LQRPolicy,
        "preview": PreviewPolicy,
        "full": lambda e: FullInformationPolicy(e, form="discrete"),
    }[mode]
    clipped = rollout(env, linear(env), seed).cost.mean()
    env.reset(seed=seed, options={"road_seed": seed})
    jc = vehicle_constrained_plan(env).mean_cost
    env.close()
    assert np.all(np.abs(mpc_traj.force) <= np.array(limits) * (1 + 1e-6))
    assert np.sum(np.abs(mpc_traj.force[:, 1]) >= 150.0 * (1 - 1e-6)) > 10  # it binds
    cost = mpc_traj.cost.mean()
    assert jc <= cost < clipped


def test_vehicle_mpc_batch_keeps_one_warm_start_per_env_and_bad_arguments() -> None:
    from baselines.mpc import MPCLaw, MPCPolicy

    env = _vehicle_env("gym_suspension/HalfCar-v0", "full", max_force=200.0)
    obs, _ = env.reset(seed=3, options={"road_seed": 3})
    policy = MPCPolicy(env, horizon=20)
    single, _ = policy.predict(obs, episode_start=np.array([True]))
    batch, _ = policy.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))
    assert batch.shape == (2, 2) and np.allclose(batch[0], single) and np.allclose(batch[1], single)
    model = env.unwrapped.model
    with pytest.raises(ValueError, match="horizon"):
        MPCLaw(model, 200.0, horizon=0)
    with pytest.raises(ValueError, match="max_forces"):
        MPCLaw(model, (200.0, 100.0, 50.0))
    with pytest.raises(ValueError, match="max_forces"):
        MPCLaw(model, -1.0)
    with pytest.raises(ValueError, match="information"):
        MPCLaw(model, 200.0, information="sensors")
    with pytest.raises(ValueError, match="preview_offsets"):
        MPCLaw(model, 200.0, information="preview")
    with pytest.raises(ValueError, match="needs obs_mode"):
        MPCPolicy(env, information="preview")
    with pytest.raises(TypeError, match="VehicleModel"):
        MPCLaw(object(), 200.0)
    env.close()
