"""Tests for gym_suspension.envs.quarter_env.QuarterCarEnv: API, exact physics, rewards, options,
config."""

from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env as gym_check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gym_suspension
from gym_suspension import QuarterCarEnv
from gym_suspension.envs.options import SuspensionConfig
from gym_suspension.envs.quarter_config import EnvConfig
from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.quarter_dynamics import cost_matrices
from gym_suspension.road.random_phase import ISO8608_CLASSES, PAPER_GRADES, RoadProfile
from gym_suspension.vehicles.quarter_params import QuarterCarParams

ENV_ID = gym_suspension.ENV_ID
OBS_MODES = ("state", "preview", "full", "sensors")
INFO_KEYS = {
    "time",
    "body_acc",
    "susp_defl",
    "tire_defl",
    "force",
    "road_height",
    "road_velocity",
    "cost",
    "bump_stop",
    "tire_liftoff",
}
ALL_CLASSES = [("paper", c) for c in PAPER_GRADES] + [("iso8608", c) for c in ISO8608_CLASSES]
SHORT = dict(road_length=40.0)  # 200 steps at the default 20 m/s and 0.01 s


def make_env(**kwargs):
    return gym.make(ENV_ID, **kwargs)


# ----- checkers ---------------------------------------------------------------------------
CHECK_CONFIGS = [
    dict(obs_mode="state"),
    dict(obs_mode="preview"),
    dict(obs_mode="full"),
    dict(obs_mode="sensors"),
    dict(obs_mode="sensors", sensor_noise=(0.05, 0.001)),
]


@pytest.mark.parametrize("kwargs", CHECK_CONFIGS, ids=lambda k: "-".join(map(str, k.values())))
def test_gymnasium_and_sb3_env_checkers(kwargs):
    env = make_env(**kwargs)
    gym_check_env(env.unwrapped)
    sb3_check_env(make_env(**kwargs))
    env.close()


def test_spaces():
    env = make_env()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    for mode, size in [("state", 4), ("preview", 25), ("full", 404), ("sensors", 2)]:
        kw = dict(obs_mode=mode)
        if mode == "preview":
            kw["preview_points"] = 20
        space = make_env(**kw).observation_space
        assert space.shape == (size,) and space.dtype == np.float32
        assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))


# ----- physics against the paper's second-order equations (1) -----------------------------
def reference_rollout(env, forces, x0=None):
    """Integrate eq. (1) in absolute coordinates with DOP853, force held over each step.

    Returns (n+1, 4) states x = [xs - xu, xu - xr, dxs, dxu] at the step boundaries.
    """
    u = env.unwrapped
    p = u.episode_params
    road = u.road
    dt = u.dt
    a, w, th = road.amplitudes, road.frequencies, road.phases
    aw = a * w

    def xr(t):
        return float(a @ np.sin(w * t + th))

    def vr(t):
        return float(aw @ np.cos(w * t + th))

    def rhs(t, z, force):
        xs, xu, vs, vu = z
        susp = p.bs * (vs - vu) + p.ks * (xs - xu)
        tyre = p.kt * (xu - xr(t)) + p.bt * (vu - vr(t))
        return [vs, vu, (force - susp) / p.ms, (-force + susp - tyre) / p.mu]

    x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    r0 = xr(0.0)
    z = np.array([x0[0] + x0[1] + r0, x0[1] + r0, x0[2], x0[3]])
    out = [x0.copy()]
    for k, force in enumerate(forces):
        t0, t1 = k * dt, (k + 1) * dt
        sol = solve_ivp(rhs, (t0, t1), z, method="DOP853", rtol=1e-12, atol=1e-14, args=(force,))
        assert sol.success
        z = sol.y[:, -1]
        out.append([z[0] - z[1], z[1] - xr(t1), z[2], z[3]])
    return np.array(out), rhs


def run_and_compare(env, actions, *, seed=0, options=None, check_bodyacc=True):
    env.reset(seed=seed, options=options)
    u = env.unwrapped
    states = [u.state]
    infos = []
    for a in actions:
        *_, info = env.step(a)
        infos.append(info)
        states.append(u.state)
    states = np.array(states)
    forces = [info["force"] for info in infos]
    x0 = None if options is None else options.get("x0")
    ref, rhs = reference_rollout(env, forces, x0=x0)
    scale = np.abs(ref).max(axis=0)
    assert np.all(scale > 0)
    err = np.abs(states - ref).max(axis=0) / scale
    assert np.all(err <= 1e-8), err
    # the info of step k describes the state at its start
    info_x = np.array([[i["susp_defl"], i["tire_defl"]] for i in infos])
    err_info = np.abs(info_x - ref[:-1, :2]).max(axis=0) / scale[:2]
    assert np.all(err_info <= 1e-8), err_info
    if check_bodyacc:
        acc_ref = np.array(
            [rhs(k * u.dt, _absolute(ref[k], u.road), f)[2] for k, f in enumerate(forces)]
        )
        acc = np.array([i["body_acc"] for i in infos])
        assert np.abs(acc - acc_ref).max() <= 1e-8 * np.abs(acc_ref).max()
    return states, infos


def _absolute(x, road, t=0.0):
    # only differences enter the body acceleration; the absolute level is irrelevant
    return np.array([x[0] + x[1], x[1], x[2], x[3]])


def test_physics_zero_force_matches_solve_ivp():
    env = make_env()
    run_and_compare(env, [np.zeros(1, np.float32)] * 300, seed=3)


def test_physics_random_held_force_matches_solve_ivp():
    env = make_env()
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(300, 1)).astype(np.float32)
    run_and_compare(env, actions, seed=4)


def test_physics_full_short_episode_with_x0_and_saturation():
    env = make_env(road_length=40.0, n_harmonics=20, road_standard="iso8608", road_class="C")
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1.5, 1.5, size=(env.unwrapped.n_episode_steps, 1))
    x0 = [0.01, -0.002, 0.1, -0.3]
    run_and_compare(env, actions, seed=5, options={"x0": x0})


def test_physics_off_fft_grid_direct_road_path():
    # l / (v dt) not an integer: the road inputs come from the direct sum, not the FFT
    env = make_env(road_length=50.0, speed=13.3, dt=0.007, n_harmonics=60)
    assert env.unwrapped.n_episode_steps == math.floor(50.0 / (13.3 * 0.007))
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, size=(150, 1))
    run_and_compare(env, actions, seed=6)


def test_physics_with_randomised_params():
    env = make_env(param_ranges={"ms": (600.0, 1200.0), "bs": (0.0, 3000.0), "bt": (0.0, 50.0)})
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, size=(100, 1))
    run_and_compare(env, actions, seed=7)
    assert env.unwrapped.episode_params != env.unwrapped.params


def test_passive_periodic_steady_state_and_passive_rms():
    """Started on the periodic steady state, the passive car stays on it for a full period."""
    env = make_env()
    env.reset(seed=8)
    u = env.unwrapped
    p, road = u.episode_params, u.road
    A = np.array(
        [
            [0, 0, 1, -1],
            [0, 0, 0, 1],
            [-p.ks / p.ms, 0, -p.bs / p.ms, p.bs / p.ms],
            [p.ks / p.mu, -p.kt / p.mu, p.bs / p.mu, -(p.bt + p.bs) / p.mu],
        ]
    )
    D = np.array([0, -1.0, 0, p.bt / p.mu])
    w = road.frequencies
    H = np.array([np.linalg.solve(1j * wj * np.eye(4) - A, D) for wj in w])  # (m, 4)
    c = road.amplitudes * w * np.exp(1j * road.phases)  # road velocity harmonics
    T = u.n_episode_steps
    t = u.dt * np.arange(T + 1)
    x_ss = (np.exp(1j * np.outer(t, w)) @ (c[:, None] * H)).real  # (T+1, 4)
    env.reset(seed=8, options={"x0": x_ss[0], "road": road})
    states = [u.state]
    acc = []
    for _ in range(T):
        *_, info = env.step(np.zeros(1, np.float32))
        states.append(u.state)
        acc.append(info["body_acc"])
    states = np.array(states)
    scale = np.abs(x_ss).max(axis=0)
    assert np.all(np.abs(states - x_ss).max(axis=0) <= 1e-9 * scale)
    rms = np.sqrt(np.mean(states[:-1] ** 2, axis=0))
    np.testing.assert_allclose(rms, u.passive_rms[:4], rtol=1e-8)
    np.testing.assert_allclose(np.sqrt(np.mean(np.square(acc))), u.passive_rms[4], rtol=1e-8)


# ----- reward and info -----------------------------------------------------------------------
@pytest.mark.parametrize("mode", OBS_MODES)
def test_reward_and_info_consistency(mode):
    weights = dict(body_acc=2.0, susp_defl=30.0, tire_defl=500.0, force=3e-6)
    env = make_env(obs_mode=mode, cost_weights=weights, reward_scale=3.5, **SHORT)
    env.reset(seed=9)
    u = env.unwrapped
    Q, N, R = u.cost_matrices()
    p = u.params
    rng = np.random.default_rng(9)
    for k in range(u.n_episode_steps):
        x = u.state
        a = rng.uniform(-1.2, 1.2, size=1)
        _, reward, terminated, truncated, info = env.step(a)
        assert set(info) == INFO_KEYS
        force = info["force"]
        assert force == pytest.approx(np.clip(a[0], -1, 1) * u.max_force, rel=1e-12)
        cost = x @ Q @ x + 2 * x @ N[:, 0] * force + R[0, 0] * force**2
        assert info["cost"] == pytest.approx(cost, rel=1e-10, abs=1e-300)
        assert reward == pytest.approx(-3.5 * info["cost"], rel=1e-14)
        acc = u.model.C[0] @ x + u.model.Du[0] * force
        assert info["body_acc"] == pytest.approx(acc, rel=1e-10, abs=1e-12)
        acc_eq1 = (force - p.bs * (x[2] - x[3]) - p.ks * x[0]) / p.ms
        assert info["body_acc"] == pytest.approx(acc_eq1, rel=1e-9, abs=1e-12)
        assert info["susp_defl"] == x[0] and info["tire_defl"] == x[1]
        assert info["time"] == pytest.approx(k * u.dt, rel=1e-14, abs=0)
        assert info["road_height"] == pytest.approx(
            float(u.road.height(info["time"])), rel=0, abs=1e-12
        )
        assert info["road_velocity"] == pytest.approx(
            float(u.road.velocity(info["time"])), rel=0, abs=1e-11
        )
        assert info["bump_stop"] == (abs(x[0]) > u.rattle_space)
        tyre = p.kt * x[1] + p.bt * (x[3] - info["road_velocity"])
        assert info["tire_liftoff"] == (tyre > p.static_tire_load)
        for key in INFO_KEYS - {"bump_stop", "tire_liftoff"}:
            assert isinstance(info[key], float), key
        assert type(info["bump_stop"]) is bool and type(info["tire_liftoff"]) is bool
        assert type(reward) is float
        assert not terminated
        assert truncated == (k == u.n_episode_steps - 1)


def test_cost_matrices_match_weights():
    weights = CostWeights(body_acc=0.5, susp_defl=2.0, tire_defl=7.0, force=1e-7)
    env = make_env(cost_weights=weights)
    Q, N, R = env.unwrapped.cost_matrices()
    Qr, Nr, Rr = cost_matrices(QuarterCarParams(), weights)
    np.testing.assert_array_equal(Q, Qr)
    np.testing.assert_array_equal(N, Nr)
    np.testing.assert_array_equal(R, Rr)
    Q[0, 0] = 99.0  # a copy
    assert env.unwrapped.cost_matrices()[0][0, 0] != 99.0


# ----- determinism, options and pickling ----------------------------------------------------
def rollout(env, n, seed=None, options=None, action_seed=0):
    obs, info0 = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(action_seed)
    out = [(obs.copy(), info0)]
    for _ in range(n):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, size=1).astype(np.float32))
        out.append((obs.copy(), r, te, tr, info))
        if te or tr:
            break
    return out


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert len(x) == len(y)
        for p, q in zip(x, y, strict=True):
            if isinstance(p, np.ndarray):
                assert p.dtype == q.dtype
                np.testing.assert_array_equal(p, q)
            else:
                assert p == q


@pytest.mark.parametrize("kwargs", CHECK_CONFIGS, ids=lambda k: "-".join(map(str, k.values())))
def test_same_seed_bit_identical(kwargs):
    a = rollout(make_env(**kwargs, **SHORT), 300, seed=42)
    b = rollout(make_env(**kwargs, **SHORT), 300, seed=42)
    assert_same(a, b)
    c = rollout(make_env(**kwargs, **SHORT), 300, seed=43)
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(a, c, strict=True))


def test_different_seeds_different_roads():
    env = make_env()
    env.reset(seed=0)
    p0 = env.unwrapped.road.phases.copy()
    env.reset(seed=1)
    assert not np.array_equal(p0, env.unwrapped.road.phases)
    env.reset()  # continues the generator: a new road
    assert not np.array_equal(p0, env.unwrapped.road.phases)
    env.reset(seed=0)
    np.testing.assert_array_equal(p0, env.unwrapped.road.phases)


def test_road_seed_independent_of_env_seed():
    env = make_env(**SHORT)
    a = rollout(env, 300, seed=1, options={"road_seed": 77})
    phases = env.unwrapped.road.phases.copy()
    b = rollout(make_env(**SHORT), 300, seed=2, options={"road_seed": 77})
    np.testing.assert_array_equal(phases, make_env_road(options={"road_seed": 77}))
    assert_same(a, b)
    c = rollout(make_env(**SHORT), 300, seed=1, options={"road_seed": 78})
    assert not np.array_equal(a[1][0], c[1][0])
    road = env.unwrapped.road_from_seed(77)
    np.testing.assert_array_equal(road.phases, phases)
    d = rollout(make_env(**SHORT), 300, seed=3, options={"road": road})
    assert_same(a, d)
    assert env.unwrapped.road_from_seed(np.int64(77)).phases.tolist() == phases.tolist()


def make_env_road(options):
    env = make_env(**SHORT)
    env.reset(seed=999, options=options)
    return env.unwrapped.road.phases


def test_x0_option():
    env = make_env()
    x0 = np.array([0.01, -0.005, 0.2, -0.1])
    obs, info = env.reset(seed=0, options={"x0": x0})
    assert info == {}
    np.testing.assert_array_equal(env.unwrapped.state, x0)
    np.testing.assert_allclose(obs, x0 / env.unwrapped.passive_rms[:4], rtol=1e-6)
    *_, info = env.step(np.zeros(1))
    assert info["susp_defl"] == 0.01 and info["tire_defl"] == -0.005
    obs, _ = env.reset(seed=0, options={"x0": None})
    np.testing.assert_array_equal(env.unwrapped.state, np.zeros(4))
    np.testing.assert_array_equal(obs, np.zeros(4, np.float32))
    env.reset(seed=0, options={"x0": [0.0, 0.0, 1.0, 1.0]})  # a list is fine
    assert env.unwrapped.state.tolist() == [0.0, 0.0, 1.0, 1.0]


@pytest.mark.parametrize(
    ("options", "exc", "match"),
    [
        ([("x0", None)], TypeError, "options must be a dict or None"),
        ({"seed": 1}, ValueError, r"unknown reset option\(s\) \['seed'\]"),
        ({"x0": [0.0, 0.0, 0.0]}, ValueError, "reset option x0 must be 4 finite numbers"),
        ({"x0": [0.0, np.nan, 0.0, 0.0]}, ValueError, "reset option x0 must be 4 finite"),
        ({"x0": np.zeros((4, 1))}, ValueError, "reset option x0 must be 4 finite"),
        ({"road": "bumpy"}, TypeError, "reset option road must be a RoadProfile"),
        ({"road_seed": -1}, ValueError, "road_seed must be >= 0"),
        ({"road_seed": 1.5}, TypeError, "road_seed must be an int"),
        ({"road_seed": True}, TypeError, "road_seed must be an int"),
        ({"road_seed": 1, "road": "x"}, ValueError, "at most one of the reset options"),
    ],
)
def test_invalid_reset_options(options, exc, match):
    env = make_env()
    with pytest.raises(exc, match=match):
        env.reset(seed=0, options=options)


def test_reset_road_must_match_config():
    env = make_env()
    env.reset(seed=0)
    wrong = [
        RoadProfile.random(np.random.default_rng(0), road_class="C"),
        RoadProfile.random(np.random.default_rng(0), speed=21.0),
        RoadProfile.random(np.random.default_rng(0), n_harmonics=199),
        RoadProfile.random(np.random.default_rng(0), standard="iso8608"),
    ]
    for road in wrong:
        with pytest.raises(ValueError, match="reset option road must have this env's"):
            env.reset(options={"road": road})
    ok = RoadProfile.random(np.random.default_rng(0))
    env.reset(options={"road": ok})
    assert env.unwrapped.road is ok


@pytest.mark.parametrize("kwargs", CHECK_CONFIGS, ids=lambda k: "-".join(map(str, k.values())))
def test_pickle_mid_episode_continues_identically(kwargs):
    env = make_env(**kwargs)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(50):
        env.step(rng.uniform(-1, 1, size=1))
    clone = pickle.loads(pickle.dumps(env))
    twin = copy.deepcopy(env)
    assert clone.unwrapped.step_index == 50
    np.testing.assert_array_equal(clone.unwrapped.state, env.unwrapped.state)
    assert clone.unwrapped.last_force == env.unwrapped.last_force
    actions = rng.uniform(-1, 1, size=(60, 1))
    for a in actions:
        r1 = env.step(a)
        r2 = clone.step(a)
        r3 = twin.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[0], r3[0])
        assert r1[1:] == r2[1:] == r3[1:]
    # the original is unaffected by the clone and vice versa
    np.testing.assert_array_equal(clone.unwrapped.state, env.unwrapped.state)


def test_pickle_before_reset_and_after_truncation():
    env = make_env(**SHORT)
    clone = pickle.loads(pickle.dumps(env))
    with pytest.raises(ResetNeeded):
        clone.step(np.zeros(1))
    env.reset(seed=0)
    for _ in range(env.unwrapped.n_episode_steps):
        env.step(np.zeros(1))
    clone = pickle.loads(pickle.dumps(env))
    with pytest.raises(ResetNeeded):
        clone.step(np.zeros(1))
    clone.reset(seed=0)
    clone.step(np.zeros(1))


# ----- registration ---------------------------------------------------------------------------
def test_gym_make_without_prior_import():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'gym_suspension' not in sys.modules\n"
        "env = gym.make('gym_suspension:gym_suspension/QuarterCar-v0', obs_mode='preview')\n"
        "obs, info = env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "assert type(env.unwrapped).__name__ == 'QuarterCarEnv'\n"
        "assert gym.spec('gym_suspension/QuarterCar-v0').vector_entry_point\n"
        "print('ok')\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"


def test_gym_make_with_prior_import():
    env = gym.make("gym_suspension:gym_suspension/QuarterCar-v0", speed=10.0)
    assert isinstance(env.unwrapped, QuarterCarEnv)
    assert env.unwrapped.speed == 10.0
    spec = gym.spec(ENV_ID)
    assert spec.entry_point == "gym_suspension.envs.quarter_env:QuarterCarEnv"
    assert spec.vector_entry_point == "gym_suspension.envs.quarter_vector:QuarterCarVectorEnv"


# ----- actions --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "action",
    [
        np.array([0.25], np.float32),
        np.array([0.25]),
        [0.25],
        (0.25,),
        0.25,
        np.float32(0.25),
        np.array(0.25),
    ],
    ids=["f32", "f64", "list", "tuple", "float", "np-scalar", "0d"],
)
def test_action_forms_accepted(action):
    env = make_env()
    env.reset(seed=0)
    *_, info = env.step(action)
    assert info["force"] == pytest.approx(0.25 * env.unwrapped.max_force, rel=1e-7)


@pytest.mark.parametrize(("a", "sign"), [(1.0001, 1), (7.0, 1), (-1.5, -1), (1e30, 1), (-3, -1)])
def test_action_clipping(a, sign):
    env = make_env(max_force=1234.0)
    env.reset(seed=0)
    *_, info = env.step(np.array([a]))
    assert info["force"] == sign * 1234.0
    env.reset(seed=0)
    *_, info2 = env.step(np.array([float(sign)]))
    assert info2["force"] == info["force"] and info2["cost"] == info["cost"]


@pytest.mark.parametrize(
    "action", [np.array([np.nan]), [np.inf], -np.inf, np.array([-np.inf], np.float32), math.nan]
)
def test_non_finite_action_raises(action):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(action)
    env.step(np.zeros(1))  # the env is still usable


@pytest.mark.parametrize(
    "action", [np.zeros(2), np.zeros((1, 1)), [0.1, 0.2], [], np.zeros((2, 1), np.float32)]
)
def test_wrong_shape_action_raises(action):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(1,\)"):
        env.step(action)


@pytest.mark.parametrize("action", ["abc", {"a": 1}, object(), ["x"]])
def test_non_numeric_action_raises(action):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be a number array"):
        env.step(action)


@pytest.mark.parametrize("action", [None, "0.5"], ids=["None", "numeric-string"])
def test_none_and_string_actions_are_type_errors(action):
    # None is not a non-finite number and a string is not a number: both are type errors.
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be a number array"):
        env.step(action)


# ----- episode end ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "steps"),
    [
        (dict(), 2000),
        (dict(road_length=40.0), 200),
        (dict(road_length=30.0, speed=10.0, dt=0.01), 300),
        (dict(road_length=3.0, speed=10.0, dt=0.01), 30),  # 30.000000000000004 in floats
        (dict(road_length=50.0, speed=13.3, dt=0.007), 537),
        (dict(road_length=1.0, speed=100.0, dt=0.01), 1),
    ],
)
def test_truncation_at_end_of_road(kwargs, steps):
    env = make_env(**kwargs)
    assert env.unwrapped.n_episode_steps == steps
    env.reset(seed=0)
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        assert not terminated
        assert truncated == (k == steps - 1)
    assert env.unwrapped.step_index == steps
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))
    env.reset()
    _, _, _, truncated, info = env.step(np.zeros(1, np.float32))
    assert info["time"] == 0.0 and truncated == (steps == 1)


def test_step_and_state_before_reset_raise():
    env = make_env()
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(ResetNeeded):
        _ = env.unwrapped.state
    env2 = QuarterCarEnv()
    with pytest.raises(ResetNeeded):
        env2.step(np.zeros(1, np.float32))


def _run_until_end(env, seed=0, actions=None):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    flags = []
    while True:
        a = rng.uniform(-1, 1, size=1) if actions is None else actions
        _, _, terminated, truncated, info = env.step(a)
        flags.append((info["bump_stop"], info["tire_liftoff"], terminated))
        if terminated or truncated:
            return flags, terminated, truncated


def test_bump_stop_flag_and_opt_in_termination():
    flags, terminated, truncated = _run_until_end(make_env(rattle_space=1e-4, **SHORT))
    assert not terminated and truncated
    assert any(f[0] for f in flags)
    assert not any(f[2] for f in flags)
    flags, terminated, truncated = _run_until_end(
        make_env(rattle_space=1e-4, terminate_on_bump_stop=True, **SHORT)
    )
    assert terminated and not truncated
    assert flags[-1][0] and not any(f[0] for f in flags[:-1])
    # lift-off does not terminate the bump-stop-only env
    env = make_env(terminate_on_bump_stop=True, **SHORT)
    env.reset(seed=0, options={"x0": [0.0, 0.2, 0.0, 0.0]})
    _, _, terminated, _, info = env.step(np.zeros(1))
    assert info["tire_liftoff"] and not info["bump_stop"] and not terminated


def test_liftoff_flag_and_opt_in_termination():
    kw = dict(road_standard="iso8608", road_class="H", speed=40.0, road_length=40.0)
    flags, terminated, truncated = _run_until_end(make_env(**kw))
    assert not terminated and truncated
    assert any(f[1] for f in flags)
    flags, terminated, truncated = _run_until_end(make_env(terminate_on_liftoff=True, **kw))
    assert terminated and not truncated
    assert flags[-1][1] and not any(f[1] for f in flags[:-1])
    # a large tyre extension at reset lifts the wheel off on the first step
    env = make_env(terminate_on_liftoff=True, rattle_space=1.0)
    env.reset(seed=0, options={"x0": [0.0, 0.2, 0.0, 0.0]})
    _, _, terminated, truncated, info = env.step(np.zeros(1))
    assert info["tire_liftoff"] and terminated and not truncated
    env.reset(seed=0, options={"x0": [0.0, -0.2, 0.0, 0.0]})  # compressed: loaded, not lifted
    _, _, terminated, _, info = env.step(np.zeros(1))
    assert not info["tire_liftoff"] and not terminated


# ----- observations -----------------------------------------------------------------------------
def _episode_obs_ok(env, seed):
    obs, _ = env.reset(seed=seed)
    space = env.observation_space
    assert space.contains(obs), obs
    rng = np.random.default_rng(seed)
    while True:
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, size=1).astype(np.float32)
        )
        assert obs.dtype == np.float32
        assert np.all(np.isfinite(obs)), obs
        assert space.contains(obs), (obs, space)
        assert math.isfinite(reward)
        assert all(math.isfinite(v) for k, v in info.items() if k not in ("bump_stop",))
        if terminated or truncated:
            return


@pytest.mark.parametrize("mode", OBS_MODES)
@pytest.mark.parametrize(("standard", "cls"), ALL_CLASSES)
def test_observations_in_bounds_every_class(mode, standard, cls):
    for speed in (5.0, 40.0):
        kw = dict(obs_mode=mode, road_standard=standard, road_class=cls, speed=speed)
        if mode == "sensors":
            kw["sensor_noise"] = (0.5, 0.01)
        _episode_obs_ok(make_env(road_length=40.0, **kw), seed=len(cls) + int(speed))


@settings(
    max_examples=40,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    mode=st.sampled_from(OBS_MODES),
    road=st.sampled_from(ALL_CLASSES),
    speed=st.floats(5.0, 40.0),
    n_harmonics=st.integers(1, 200),
    dt=st.sampled_from([0.005, 0.01, 0.02, 0.033]),
    max_force=st.floats(100.0, 20000.0),
    noise=st.sampled_from([(0.0, 0.0), (1.0, 0.02)]),
    seed=st.integers(0, 2**31 - 1),
)
def test_observations_in_bounds_hypothesis(
    mode, road, speed, n_harmonics, dt, max_force, noise, seed
):
    kw = dict(
        obs_mode=mode,
        road_standard=road[0],
        road_class=road[1],
        speed=speed,
        n_harmonics=n_harmonics,
        dt=dt,
        max_force=max_force,
        road_length=40.0,
    )
    if mode == "sensors":
        kw["sensor_noise"] = noise
    _episode_obs_ok(make_env(**kw), seed)


def test_state_observation_is_scaled_state():
    env = make_env(**SHORT)
    obs, _ = env.reset(seed=1, options={"x0": [0.003, 0.001, -0.05, 0.02]})
    u = env.unwrapped
    rng = np.random.default_rng(1)
    for _ in range(u.n_episode_steps):
        np.testing.assert_allclose(obs, u.state / u.passive_rms[:4], rtol=2e-7, atol=1e-30)
        obs, *_ = env.step(rng.uniform(-1, 1, size=1))


def test_observations_kept_by_caller_do_not_change():
    env = make_env(**SHORT)
    first, _ = env.reset(seed=0)
    kept = [first]
    copies = [first.copy()]
    for _ in range(20):
        obs, *_ = env.step(np.ones(1))
        kept.append(obs)
        copies.append(obs.copy())
    for a, b in zip(kept, copies, strict=True):
        np.testing.assert_array_equal(a, b)


def unscale_full(obs: np.ndarray, config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """The ``full`` observation decoded by its documented layout: x (n, 4) in SI, then the
    exosystem's heights and velocities (n, 2h) in m and m/s."""
    o = np.atleast_2d(np.asarray(obs, dtype=float))
    h = config.n_harmonics
    x = o[:, :4] * config.passive_rms[:4]
    xi = o[:, 4 : 4 + h] * config.amplitudes
    dxi = o[:, 4 + h :] * (config.amplitudes * config.frequencies)
    return x, np.concatenate([xi, dxi], axis=1)


def test_full_observation_decodes_to_state_and_exosystem():
    env = make_env(obs_mode="full", **SHORT)
    u = env.unwrapped
    obs, _ = env.reset(seed=2)
    a, w = u.road.amplitudes, u.road.frequencies
    m = u.n_harmonics
    rng = np.random.default_rng(2)
    for _ in range(u.n_episode_steps):
        x, z = unscale_full(obs, u.config)
        assert x.shape == (1, 4) and z.shape == (1, 2 * m)
        # float32 rounding of O(1) scaled entries
        x_err = np.abs(x[0] - u.state)
        assert np.all(x_err <= 1.5e-7 * np.abs(u.state) + 1e-7 * u.passive_rms[:4]), x_err
        ref = u.road.state(u.time)
        z_err = np.abs(z[0] - ref) / np.concatenate([a, a * w])
        assert z_err.max() <= 1e-7, z_err.max()
        assert z[0][:m].sum() == pytest.approx(float(u.road.height(u.time)), abs=1e-6 * a.sum())
        obs, *_ = env.step(rng.uniform(-1, 1, size=1))


@pytest.mark.parametrize(("distance", "points"), [(20.0, 20), (7.5, 3), (60.0, 1)])
def test_preview_observation_is_road_ahead(distance, points):
    env = make_env(obs_mode="preview", preview_distance=distance, preview_points=points, **SHORT)
    u = env.unwrapped
    obs, _ = env.reset(seed=3)
    assert obs.shape == (4 + points + 1,)
    rms = math.sqrt(np.sum(u.road.amplitudes**2) / 2)
    d = np.linspace(0.0, distance, points + 1)
    rng = np.random.default_rng(3)
    for _ in range(u.n_episode_steps):
        t = u.time
        ref = u.road.height(t + d / u.speed) / rms
        np.testing.assert_allclose(obs[4:], ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())
        np.testing.assert_allclose(obs[:4], u.state / u.passive_rms[:4], rtol=2e-7, atol=1e-30)
        obs, *_ = env.step(rng.uniform(-1, 1, size=1))
    # preview bounds are the exact road bound
    high = env.observation_space.high[4:]
    assert np.allclose(high, np.sum(u.road.amplitudes) / rms, rtol=1e-5)


def test_sensors_observation_without_noise():
    env = make_env(obs_mode="sensors", **SHORT)
    u = env.unwrapped
    obs, _ = env.reset(seed=4, options={"x0": [0.002, 0.0, 0.0, 0.0]})
    p = u.params
    rng = np.random.default_rng(4)
    scale = np.array([u.passive_rms[4], u.passive_rms[0]])
    for _ in range(u.n_episode_steps):
        x = u.state
        force = u.last_force
        acc = (force - p.bs * (x[2] - x[3]) - p.ks * x[0]) / p.ms
        np.testing.assert_allclose(obs, np.array([acc, x[0]]) / scale, rtol=1e-6, atol=1e-6)
        obs, *_, info = env.step(rng.uniform(-1, 1, size=1))
        assert u.last_force == info["force"]


def test_sensor_noise_statistics():
    env = make_env(obs_mode="sensors", sensor_noise=(0.3, 0.002))
    u = env.unwrapped
    env.reset(seed=5)
    scale = np.array([u.passive_rms[4], u.passive_rms[0]])
    p = u.params
    resid = []
    for _ in range(u.n_episode_steps):
        obs, *_ = env.step(np.zeros(1))
        x = u.state
        acc = (u.last_force - p.bs * (x[2] - x[3]) - p.ks * x[0]) / p.ms
        resid.append(obs * scale - [acc, x[0]])
    resid = np.array(resid)
    np.testing.assert_allclose(resid.std(axis=0), [0.3, 0.002], rtol=0.06)
    assert np.all(np.abs(resid.mean(axis=0)) < 4 * np.array([0.3, 0.002]) / np.sqrt(2000))


# ----- configuration -------------------------------------------------------------------------
BAD_KWARGS = [
    (dict(params={"ms": 1.0}), TypeError, "params must be a QuarterCarParams"),
    (dict(road_standard="iso2631"), ValueError, "road_standard must be one of"),
    (dict(road_class="F"), ValueError, "road_class for road_standard='paper' must be one of"),
    (dict(road_standard="iso8608", road_class="I"), ValueError, "road_class for road_standard"),
    (dict(road_class="d"), ValueError, "road_class"),
    (dict(speed="fast"), TypeError, "speed must be a real number"),
    (dict(speed=True), TypeError, "speed must be a real number"),
    (dict(speed=np.nan), ValueError, "speed must be finite"),
    (dict(speed=0.0), ValueError, "speed must be > 0"),
    (dict(speed=-5.0), ValueError, "speed must be > 0"),
    (dict(speed=100.5), ValueError, "speed must be <= 100"),
    (dict(road_length=0.0), ValueError, "road_length must be > 0"),
    (dict(road_length=np.inf), ValueError, "road_length must be finite"),
    (dict(road_length="400"), TypeError, "road_length must be a real number"),
    (dict(n_harmonics=0), ValueError, "n_harmonics must be >= 1"),
    (dict(n_harmonics=20.0), TypeError, "n_harmonics must be an integer"),
    (dict(n_harmonics=True), TypeError, "n_harmonics must be an integer"),
    (dict(dt=0.0), ValueError, "dt must be > 0"),
    (dict(dt=0.2), ValueError, r"dt must be <= 0.1"),
    (dict(dt=None), TypeError, "dt must be a real number"),
    (dict(road_length=0.1, speed=20.0, dt=0.01), ValueError, r"road_length / \(speed \* dt\)"),
    (dict(road_length=1e6, speed=1.0, dt=1e-3), ValueError, "too long"),
    (dict(max_force=0.0), ValueError, "max_force must be > 0"),
    (dict(max_force=-1.0), ValueError, "max_force must be > 0"),
    (dict(max_force=np.inf), ValueError, "max_force must be finite"),
    (dict(max_force="big"), TypeError, "max_force must be a real number"),
    (dict(obs_mode="pixels"), ValueError, "obs_mode must be one of"),
    (dict(cost_weights={"accel": 1.0}), ValueError, r"unknown cost_weights key\(s\) \['accel'\]"),
    (dict(cost_weights=[1, 1, 1, 1]), TypeError, "cost_weights must be a CostWeights or a dict"),
    (dict(cost_weights={"force": 0.0}), ValueError, "cost weight 'force' must be > 0"),
    (dict(cost_weights={"body_acc": -1.0}), ValueError, "cost weight 'body_acc' must be >= 0"),
    (dict(cost_weights={"tire_defl": "x"}), TypeError, "cost weight 'tire_defl' must be a real"),
    (dict(reward_scale=0.0), ValueError, "reward_scale must be > 0"),
    (dict(reward_scale=np.nan), ValueError, "reward_scale must be finite"),
    (dict(preview_distance=0.0), ValueError, "preview_distance must be > 0"),
    (dict(preview_distance=-1.0), ValueError, "preview_distance must be > 0"),
    (dict(preview_points=0), ValueError, "preview_points must be >= 1"),
    (dict(preview_points=2.5), TypeError, "preview_points must be an integer"),
    (dict(sensor_noise=(0.1,)), TypeError, "sensor_noise must be a pair"),
    (dict(sensor_noise="loud"), TypeError, "sensor_noise must be a pair"),
    (dict(sensor_noise=(0.1, -0.1)), ValueError, "sensor_noise must be >= 0"),
    (dict(sensor_noise=-0.1), ValueError, "sensor_noise must be >= 0"),
    (dict(sensor_noise=(0.1, np.inf)), ValueError, "sensor_noise must be finite"),
    (dict(sensor_noise=(0.1, "a")), TypeError, "sensor_noise must be a real number"),
    (dict(param_ranges=[("ms", (1, 2))]), TypeError, "param_ranges must be a dict"),
    (dict(param_ranges={"mass": (1, 2)}), ValueError, "param_ranges key 'mass' is not a param"),
    (dict(param_ranges={"ms": 900.0}), TypeError, r"param_ranges\['ms'\] must be \(low, high\)"),
    (dict(param_ranges={"ms": (1, 2, 3)}), TypeError, r"param_ranges\['ms'\] must be \(low, h"),
    (dict(param_ranges={"ms": (1000, 900)}), ValueError, r"param_ranges\['ms'\] needs low <= "),
    (dict(param_ranges={"ms": (np.nan, 900)}), ValueError, r"param_ranges\['ms'\] low must be fi"),
    (dict(param_ranges={"ks": (1, np.inf)}), ValueError, r"param_ranges\['ks'\] high must be fi"),
    (dict(param_ranges={"ms": ("a", 900)}), TypeError, r"param_ranges\['ms'\] low must be a real"),
    (dict(param_ranges={"ms": (0.0, 900)}), ValueError, r"QuarterCarParams\.ms must be > 0"),
    (dict(param_ranges={"bs": (-1.0, 900)}), ValueError, r"QuarterCarParams\.bs must be >= 0"),
    (dict(rattle_space=0.0), ValueError, "rattle_space must be > 0"),
    (dict(rattle_space="x"), TypeError, "rattle_space must be a real number"),
    (dict(terminate_on_bump_stop=1), TypeError, "terminate_on_bump_stop must be a bool"),
    (dict(terminate_on_liftoff="yes"), TypeError, "terminate_on_liftoff must be a bool"),
    (dict(bad=1), TypeError, r"__init__\(\) got an unexpected keyword argument 'bad'; allowed"),
    (dict(speeed=20.0, xx=1), TypeError, r"argument 'speeed' \(and 'xx'\); allowed: \['params'"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), BAD_KWARGS, ids=lambda v: str(v)[:40])
def test_invalid_kwargs(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        make_env(**kwargs)


def test_invalid_render_mode():
    # through gym.make gymnasium warns first (an error here); the env itself raises
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        QuarterCarEnv(render_mode="ascii")


def test_invalid_kwargs_error_lists_what_is_allowed():
    with pytest.raises(TypeError, match="allowed: .*'speed'.*'obs_mode'"):
        make_env(bad=1)
    with pytest.raises(ValueError, match=r"\('state', 'preview', 'full', 'sensors'\), got 'x'"):
        make_env(obs_mode="x")


def test_cost_weight_numeric_string_rejected():
    # every other real-valued keyword rejects strings with TypeError; cost weights must too
    with pytest.raises(TypeError, match="cost weight 'body_acc' must be a real number"):
        make_env(cost_weights={"body_acc": "1.0"})


def test_valid_kwargs_accepted():
    env = make_env(
        road_standard="iso8608",
        road_class="H",
        speed=np.float32(100.0),
        n_harmonics=np.int64(3),
        dt=0.1,
        obs_mode="sensors",
        sensor_noise=0.1,
        cost_weights=CostWeights(force=1e-5),
        param_ranges={},
        terminate_on_bump_stop=np.True_,
    )
    u = env.unwrapped
    assert u.speed == 100.0 and type(u.speed) is float
    assert u.n_harmonics == 3 and type(u.n_harmonics) is int
    assert u.sensor_noise == (0.1, 0.1)
    assert u.param_ranges is None
    assert u.terminate_on_bump_stop is True
    env.reset(seed=0)


# ----- domain randomisation -----------------------------------------------------------------
def test_domain_randomisation():
    ranges = {"ms": (800.0, 1100.0), "kt": (90000.0, 110000.0), "bt": (5.0, 5.0)}
    env = make_env(param_ranges=ranges, **SHORT)
    u = env.unwrapped
    nominal = QuarterCarParams()
    assert u.params == nominal
    assert u.param_ranges == ranges
    drawn = []
    for i in range(8):
        env.reset(seed=100 + i)
        p = u.episode_params
        drawn.append(p)
        for name, (lo, hi) in ranges.items():
            assert lo <= getattr(p, name) <= hi
        for name in ("mu", "ks", "bs"):
            assert getattr(p, name) == getattr(nominal, name)
        assert p.bt == 5.0
        assert u.params == nominal
        Q, N, R = u.cost_matrices()
        Qr, Nr, Rr = cost_matrices(p, u.cost_weights)
        np.testing.assert_array_equal(Q, Qr)
        np.testing.assert_array_equal(N, Nr)
        np.testing.assert_array_equal(R, Rr)
        assert u.model.params == p
    assert len({p.ms for p in drawn}) == len(drawn)
    assert len({p.kt for p in drawn}) == len(drawn)
    # same seed, same parameters
    env.reset(seed=100)
    assert u.episode_params == drawn[0]
    # lift-off uses the episode's static load: a heavy car needs more extension
    env2 = make_env(param_ranges={"ms": (5000.0, 5000.0)}, **SHORT)
    env2.reset(seed=0, options={"x0": [0.0, 0.2, 0.0, 0.0]})
    *_, info = env2.step(np.zeros(1))
    assert not info["tire_liftoff"]  # 0.2 m * kt < (5000 + mu) g


def test_no_randomisation_by_default():
    env = make_env()
    env.reset(seed=0)
    assert env.unwrapped.episode_params == QuarterCarParams()
    env.reset(seed=1)
    assert env.unwrapped.episode_params == QuarterCarParams()


# ----- read-only configuration attributes --------------------------------------------------
def test_read_only_config_attributes():
    params = QuarterCarParams(ms=900.0)
    kwargs = dict(
        params=params,
        road_standard="iso8608",
        road_class="B",
        speed=15.0,
        road_length=300.0,
        n_harmonics=120,
        dt=0.02,
        max_force=2500.0,
        obs_mode="preview",
        reward_scale=2.0,
        preview_distance=12.0,
        preview_points=6,
        param_ranges={"ks": (4e4, 5e4)},
        rattle_space=0.1,
        terminate_on_bump_stop=True,
        terminate_on_liftoff=True,
    )
    env = make_env(**kwargs)
    u = env.unwrapped
    for name, value in kwargs.items():
        assert getattr(u, name) == value, name
        with pytest.raises(AttributeError):
            setattr(u, name, value)
        assert getattr(u, name) == value
    assert u.cost_weights == CostWeights()
    assert isinstance(u.config, SuspensionConfig)
    for name in EnvConfig.__dataclass_fields__:
        assert getattr(u, name) == getattr(u.config, name)
        with pytest.raises(AttributeError):
            setattr(u, name, None)
    with pytest.raises(AttributeError):
        u.config = None
    with pytest.raises(AttributeError):
        u.config.dt = 1.0
    assert u.n_episode_steps == round(300.0 / (15.0 * 0.02))
