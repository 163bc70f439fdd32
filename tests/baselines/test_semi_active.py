"""Semi-active dampers: the actuator, its laws and its two references."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

from baselines.evaluation.rollout import rollout
from baselines.evaluation.vehicles import run_evaluation
from baselines.semi_active import (
    ClippedOptimalPolicy,
    ContinuousSkyhookPolicy,
    GroundhookPolicy,
    OnOffSkyhookPolicy,
    SemiActiveBestPolicy,
    SemiActivePassivePolicy,
    active_lower_bound,
    active_twin_kwargs,
)
from baselines.semi_active_best import (
    affine_scan,
    clipped_lqr_damping,
    closest_damping,
    cost_and_gradient,
    semi_active_best,
    simulate,
)
from gym_suspension.envs.env import HalfCarEnv, VehicleEnv
from gym_suspension.envs.vector import HalfCarVectorEnv, VehicleVectorEnv
from gym_suspension.vehicles.half import HalfCarParams
from gym_suspension.vehicles.quarter_params import QuarterCarParams
from gym_suspension.vehicles.registry import vehicle_spec
from gym_suspension.vehicles.semi_active import (
    DEFAULT_DAMPING_RANGE,
    action_of_damping,
    damping_of_action,
    semi_active_forces,
)

SEMI = {"actuator": "semi_active"}
SHORT = {"road_length": 10.0}  # 50 steps


class Q(VehicleEnv):
    VEHICLE = "quarter"


class QV(VehicleVectorEnv):
    VEHICLE = "quarter"


def episode(env, seed=0):
    env.reset(seed=seed, options={"road_seed": seed})
    u = env.unwrapped
    T = u.n_episode_steps
    inputs = u.episode_inputs
    return u.model, u.config.damper, inputs.disturbance[:T], inputs.height[:T], u.state


# ----- the actuator ------------------------------------------------------------------------
@pytest.mark.parametrize("vehicle", ["quarter", "half", "full", "tracked"])
def test_the_damper_replaces_the_passive_one(vehicle):
    """A_semi = A_nominal + B diag(b) V: exactly the passive damper across each station."""
    spec = vehicle_spec(vehicle)
    cls = type("E", (VehicleEnv,), {"VEHICLE": vehicle})
    env = cls(**SEMI, **SHORT)
    nominal = spec.build(spec.params())
    damper = env.unwrapped.config.damper
    b, V = damper.passive_damping, damper.velocity
    assert np.all(b > 0)
    expected = nominal.A + nominal.B @ np.diag(b) @ V
    np.testing.assert_allclose(env.unwrapped.vehicle.A, expected, rtol=0, atol=1e-12 * np.abs(
        nominal.A).max())  # fmt: skip
    assert (damper.c_min, damper.c_max) == DEFAULT_DAMPING_RANGE
    np.testing.assert_array_equal(V, nominal.actuator_velocity)


def test_action_maps_affinely_to_damping():
    env = Q(**SEMI, damping_range=(100.0, 900.0), **SHORT)
    d = env.unwrapped.config.damper
    np.testing.assert_allclose(damping_of_action(d, [-1.0, 0.0, 1.0, 3.0]), [100, 500, 900, 900])
    c = np.array([50.0, 100.0, 300.0, 900.0, 2000.0])
    np.testing.assert_allclose(damping_of_action(d, action_of_damping(d, c)), np.clip(c, 100, 900))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({**SEMI, "damping_range": (5000.0, 300.0)}, r"c_min = 5000.0 > c_max = 300.0"),
        ({**SEMI, "damping_range": (-1.0, 300.0)}, r"c_min = -1.0 is negative"),
        ({**SEMI, "damping_range": (0.0, -5.0)}, r"c_max = -5.0 is negative"),
        ({**SEMI, "damping_range": (0.0, 0.0)}, r"c_max = 0"),
        ({**SEMI, "damping_range": (1.0, 2.0, 3.0)}, r"damping_range must be a pair.*3 values"),
        ({**SEMI, "damping_range": "soft"}, r"damping_range must be a pair.*'soft'"),
        ({**SEMI, "damping_range": (0.0, float("nan"))}, r"c_max is nan"),
        ({"damping_range": (300.0, 5000.0)}, r"damping_range is an option of actuator="
                                             r"'semi_active'.*actuator='ideal'"),
        ({"actuator": "lag", "damping_range": (1, 2)}, r"damping_range is an option.*'lag'"),
        ({**SEMI, "actuator_time_constant": 0.02}, r"actuator_time_constant is an option of "
                                                   r"actuator='lag'"),
        ({**SEMI, "params": QuarterCarParams(bs=0.0)}, r"none at station 'force'.*bs"),
    ],
)  # fmt: skip
def test_bad_semi_active_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Q(**kwargs, **SHORT)


def test_a_station_without_damper_is_refused_on_the_half_car():
    with pytest.raises(ValueError, match=r"none at station 'rear'.*bsf', 'bsr'"):
        HalfCarEnv(**SEMI, params=HalfCarParams(bsr=0.0), **SHORT)


def test_the_step_is_the_exact_model_with_the_held_damper_force():
    """Against an independent discretisation (expm of the augmented matrix) of A_semi."""
    env = Q(**SEMI, road_length=4.0)
    env.reset(seed=3)
    u = env.unwrapped
    v, dt = u.vehicle, u.config.dt
    n = v.n_states
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = v.A, v.B[:, 0]
    Phi = scipy.linalg.expm(M * dt)
    Ad, Bd = Phi[:n, :n], Phi[:n, n]
    rng = np.random.default_rng(1)
    for k in range(u.n_episode_steps):
        x = u.state
        a = rng.uniform(-1, 1, 1)
        c = 300.0 + (a[0] + 1) / 2 * 4700.0
        force = -c * (x[2] - x[3])
        _, _, _, _, info = env.step(a)
        assert info["damping"][0] == pytest.approx(c, rel=1e-14)
        assert info["force"][0] == pytest.approx(force, rel=1e-12, abs=1e-9)
        expected = Ad @ x + Bd * force + u.episode_inputs.disturbance[k]
        np.testing.assert_allclose(u.state, expected, rtol=1e-9, atol=1e-12)


def test_constant_passive_damping_converges_to_the_passive_vehicle():
    """c = bs held per step tends to the passive damper as dt -> 0 (the replacement is bs)."""
    gaps = []
    for dt in (0.004, 0.001):
        kw = {"road_length": 20.0, "dt": dt}
        semi, nominal = Q(**SEMI, **kw), Q(**kw)
        policy = SemiActivePassivePolicy(semi)
        obs, _ = semi.reset(seed=5, options={"road_seed": 5})
        nominal.reset(seed=5, options={"road_seed": 5})
        semi_states, nominal_states = [], []
        for _ in range(semi.unwrapped.n_episode_steps):
            obs, *_ = semi.step(policy.predict(obs)[0])
            nominal.step(np.zeros(1))
            semi_states.append(semi.unwrapped.state)
            nominal_states.append(nominal.unwrapped.state)
        ref = np.array(nominal_states)
        gap = np.max(np.abs(np.array(semi_states) - ref) / np.abs(ref).max(axis=0))
        gaps.append(gap)
    assert gaps[1] < 0.01
    assert gaps[1] < gaps[0] / 3  # first order in dt


@pytest.mark.parametrize("make", [lambda: Q(**SEMI, max_force=150.0, road_length=40.0),
                                  lambda: HalfCarEnv(**SEMI, road_length=40.0)])  # fmt: skip
def test_single_env_only_dissipates(make):
    env = make()
    env.reset(seed=2)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    bound = u.config.max_forces
    clipped = 0
    for _ in range(u.n_episode_steps):
        x = u.state
        _, _, _, _, info = env.step(rng.uniform(-1, 1, u.vehicle.n_inputs))
        v = u.vehicle.actuator_velocity @ x
        assert np.all(info["force"] * v <= 0.0)
        assert np.all(np.abs(info["force"]) <= bound)
        assert np.all((info["damping"] >= 300.0) & (info["damping"] <= 5000.0))
        clipped += int(np.any(np.abs(info["damping"] * v) > bound))
    if bound[0] == 150.0:
        assert clipped > 0  # the limit was exercised


@pytest.mark.parametrize("vector", [lambda **k: QV(**k), lambda **k: HalfCarVectorEnv(**k)])
def test_vector_env_only_dissipates_and_matches_the_single_env(vector):
    venv = vector(num_envs=3, **SEMI, road_length=10.0)
    venv.reset(seed=7)
    single = (Q if venv.vehicle.name == "quarter" else HalfCarEnv)(**SEMI, road_length=10.0)
    single.reset(seed=7)  # car 0 of the vector env draws the single env's road
    rng = np.random.default_rng(0)
    m = venv.vehicle.n_inputs
    for _ in range(venv.n_episode_steps):
        X = venv.state
        a = rng.uniform(-1, 1, (3, m))
        _, _, _, _, info = venv.step(a)
        _, _, _, _, one = single.step(a[0])
        v = X @ venv.vehicle.actuator_velocity.T
        assert np.all(info["force"] * v <= 0.0)
        np.testing.assert_allclose(info["force"][0], one["force"], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(info["damping"][0], one["damping"], rtol=1e-14)


def test_semi_active_forces_is_one_batched_function():
    env = HalfCarEnv(**SEMI, max_force=500.0, **SHORT)
    d = env.unwrapped.config.damper
    rng = np.random.default_rng(4)
    x = rng.normal(0, 0.3, (env.unwrapped.vehicle.n_states, 6))
    a = rng.uniform(-1, 1, (2, 6))
    c, f = semi_active_forces(d, a, x)
    v = d.velocity @ x
    np.testing.assert_allclose(f, np.clip(-c * v, -500, 500))
    assert np.all(f * v <= 0)


def test_quarter_car_id_takes_the_semi_active_actuator():
    """gym.make("gym_suspension/QuarterCar-v0", actuator="semi_active") once it is a VehicleEnv."""
    try:
        env = gym.make("gym_suspension/QuarterCar-v0", actuator="semi_active", **SHORT)
    except TypeError as e:
        pytest.skip(f"QuarterCar-v0 is not on the vehicle core yet: {e}")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(1, dtype=np.float32))
    assert np.ravel(info["damping"])[0] == 5000.0


# ----- the clairvoyant best found ----------------------------------------------------------
@pytest.mark.parametrize("T", [1, 2, 37, 64, 65])
def test_affine_scan_is_the_recursion(T):
    rng = np.random.default_rng(T)
    n = 3
    F = rng.normal(0, 0.5, (T, n, n))
    b = rng.normal(size=(T, n))
    X = affine_scan(F, b, np.ones(n))
    x = np.ones(n)
    for k in range(T):
        x = F[k] @ x + b[k]
        np.testing.assert_allclose(X[k + 1], x, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("make", [lambda: Q(**SEMI, max_force=200.0, road_length=10.0),
                                  lambda: HalfCarEnv(**SEMI, road_length=10.0)])  # fmt: skip
def test_gradient_matches_finite_differences(make):
    model, damper, d, r, x0 = episode(make(), seed=4)
    rng = np.random.default_rng(2)
    c = rng.uniform(damper.c_min, damper.c_max, (d.shape[0], model.Bd.shape[1]))
    J, grad = cost_and_gradient(model, damper, c, d, r, x0)
    h = 1e-2
    for k in (0, 3, 17, 30, d.shape[0] - 2):
        for i in range(c.shape[1]):
            cp, cm = c.copy(), c.copy()
            cp[k, i] += h
            cm[k, i] -= h
            fd = (cost_and_gradient(model, damper, cp, d, r, x0)[0]
                  - cost_and_gradient(model, damper, cm, d, r, x0)[0]) / (2 * h)  # fmt: skip
            assert grad[k, i] == pytest.approx(fd, rel=1e-5, abs=1e-9 * abs(J))


def test_the_best_found_is_replayed_exactly_and_lies_between_the_references():
    env = Q(**SEMI, road_length=20.0)
    model, damper, d, r, x0 = episode(env, seed=1)
    best = semi_active_best(model, damper, d, r, x0)
    assert best.mean_cost <= min(after for _, after in best.start_costs.values()) + 1e-15
    lower, label = active_lower_bound(env)
    assert label == "J*"
    assert lower <= best.mean_cost
    assert best.mean_cost < best.start_costs["clipped_lqr"][0]
    # The clipped-LQR start is the clipped LQR policy's episode (its actions are float32).
    clipped = rollout(env, ClippedOptimalPolicy(env), 1)
    assert np.mean(clipped.cost) == pytest.approx(best.start_costs["clipped_lqr"][0], rel=1e-4)
    X, U, _ = simulate(model, damper, clipped_lqr_damping(model, damper, d, r, x0), d, x0)
    np.testing.assert_allclose(U[:, 0], clipped.force[:, 0], rtol=1e-4, atol=1e-3)
    v = best.states[:-1] @ damper.velocity.T
    assert np.all(best.forces * v <= 0)
    # The oracle's replay through the env's actions costs what the search found.
    policy = SemiActiveBestPolicy(env)
    traj = rollout(env, policy, 1)
    assert np.mean(traj.cost) == pytest.approx(best.mean_cost, rel=1e-9)


# ----- the laws ----------------------------------------------------------------------------
def test_closest_damping_is_the_projection_on_the_realisable_segment():
    d = Q(**SEMI, **SHORT).unwrapped.config.damper
    v = np.array([0.1, 0.1, 0.1, -0.2, 0.0])
    demand = np.array([-100.0, -1000.0, 50.0, 100.0, 30.0])
    c = closest_damping(d, demand, v)
    np.testing.assert_allclose(c, [1000.0, 5000.0, 300.0, 500.0, 300.0])
    grid = np.linspace(d.c_min, d.c_max, 20001)
    for ci, fi, vi in zip(c, demand, v, strict=True):
        assert abs(-ci * vi - fi) <= np.min(np.abs(-grid * vi - fi)) + 1e-9


def test_the_laws_pick_their_damping():
    env = Q(**SEMI, **SHORT)
    scale = env.unwrapped.config.vehicle_rms["states"]
    x = np.array([[0.0, 0.0, 0.2, 0.1], [0.0, 0.0, 0.2, 0.3], [0.0, 0.0, -0.2, 0.1]])
    obs = x / scale
    on_off = OnOffSkyhookPolicy(env)
    np.testing.assert_allclose(on_off.damping(obs, np.zeros(3, int))[:, 0], [5000, 300, 5000])
    sky = ContinuousSkyhookPolicy(env, gain=1000.0)
    # wanted -1000 vb: v = 0.1 -> c = 2000; v = -0.1 (opposite) -> c_min; v = -0.3 -> 666.7
    np.testing.assert_allclose(sky.damping(obs, np.zeros(3, int))[:, 0], [2000, 300, 2000 / 3])
    ground = GroundhookPolicy(env, gain=1000.0)
    # wanted +1000 vw (vw = 0.1, 0.3, 0.1) over v = 0.1, -0.1, -0.3
    np.testing.assert_allclose(
        ground.damping(obs, np.zeros(3, int))[:, 0], [300, 3000, 1000 / 3 + 0]
    )
    action, _ = sky.predict(obs[0])
    assert action == pytest.approx(action_of_damping(sky.damper, 2000.0), rel=1e-6)


def test_clipped_optimal_follows_its_demand_per_obs_mode():
    for mode, name in (("state", "clipped_lqr"), ("full", "clipped_full_information")):
        env = HalfCarEnv(**SEMI, obs_mode=mode, **SHORT)
        policy = ClippedOptimalPolicy(env)
        assert policy.name == name
        obs, _ = env.reset(seed=0)
        c = policy.damping(obs[None], np.zeros(1, int))
        v, _ = policy.velocities(obs[None])
        demand = policy.demand.force(obs[None], np.zeros(1, int))
        np.testing.assert_allclose(c, closest_damping(policy.damper, demand, v))


def test_the_laws_need_a_semi_active_env():
    with pytest.raises(ValueError, match=r"needs an env with actuator='semi_active'.*'ideal'"):
        OnOffSkyhookPolicy(Q(**SHORT))
    with pytest.raises(ValueError, match=r"gain must be a finite number >= 0"):
        ContinuousSkyhookPolicy(Q(**SEMI, **SHORT), gain=-1.0)


def test_the_active_twin_has_the_same_model():
    twin = Q(**active_twin_kwargs("quarter", {**SEMI, **SHORT}))
    semi = Q(**SEMI, **SHORT)
    assert twin.unwrapped.config.actuator == "ideal"
    np.testing.assert_array_equal(twin.unwrapped.model.Ad, semi.unwrapped.model.Ad)
    np.testing.assert_array_equal(twin.unwrapped.model.Bd, semi.unwrapped.model.Bd)


# ----- evaluation --------------------------------------------------------------------------
def test_evaluation_shows_both_references():
    doc = run_evaluation("gym_suspension/HalfCar-v0", None, {**SEMI, "road_length": 6.0},
                         episodes=1)  # fmt: skip
    c = doc["controllers"]
    expected = {"passive", "skyhook_on_off", "skyhook_continuous", "groundhook", "clipped_lqr",
                "clipped_full_information", "semi_active_best", "active_lqr"}  # fmt: skip
    assert set(c) == expected
    assert c["semi_active_best"]["sa_best_ratio"]["mean"] == pytest.approx(1.0, rel=1e-9)
    for name, metrics in c.items():
        assert metrics["optimality_ratio"]["mean"] >= 1.0 - 1e-9, name
        if name not in ("semi_active_best", "active_lqr"):
            assert metrics["sa_best_ratio"]["mean"] >= 1.0 - 1e-6, name
    assert "lower bound" in doc["semi_active"]["note"]


def test_pickled_env_continues_the_episode():
    import pickle

    env = HalfCarEnv(**SEMI, obs_mode="sensors", max_force=(800.0, 900.0), **SHORT)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.3, -0.2]))
    twin = pickle.loads(pickle.dumps(env))
    a = np.array([0.9, 0.1])
    obs, reward, *_, info = env.step(a)
    obs2, reward2, *_, info2 = twin.step(a)
    np.testing.assert_array_equal(obs, obs2)
    np.testing.assert_array_equal(info["force"], info2["force"])
    np.testing.assert_array_equal(info["damping"], info2["damping"])
    np.testing.assert_array_equal(env.unwrapped.config.damper.max_forces, [800.0, 900.0])


def test_lower_bound_is_J_star_c_when_the_limit_binds():
    env = HalfCarEnv(**SEMI, max_force=60.0, road_length=8.0)
    env.reset(seed=0, options={"road_seed": 0})
    lower, label = active_lower_bound(env)
    assert label == "J*_c"
    model, damper, d, r, x0 = episode(env, seed=0)
    best = semi_active_best(model, damper, d, r, x0, maxiter=50)
    assert lower <= best.mean_cost
    assert np.all(np.abs(best.forces) <= 60.0 + 1e-12)
