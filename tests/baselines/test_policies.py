"""Analytic baseline policies: interface, optimality ordering and the exact helpers.

The synthesis maths (Riccati, Sylvester, clairvoyant optimum) is covered by test_lq.py;
here the policies are checked as controllers of the real environment.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from baselines.control import stationary_cost
from baselines.evaluation.controllers import quarter_controllers
from baselines.evaluation.metrics import quarter_episode_metrics
from baselines.evaluation.quarter import quarter_optimum
from baselines.evaluation.rollout import Trajectory, rollout
from baselines.policies import (
    BaselinePolicy,
    ClairvoyantPolicy,
    FullInformationPolicy,
    LQRPolicy,
    PassivePolicy,
    PreviewPolicy,
    SkyhookPolicy,
)
from gym_suspension import ENV_ID
from gym_suspension.envs.options import OBS_MODES
from gym_suspension.envs.quarter_config import make_quarter_config

ROAD_SEEDS = (101, 102)
"""Paired roads of the default env on which every baseline is compared."""


def make_env(env_kwargs: dict[str, Any], obs_mode: str) -> gym.Env:
    return gym.make(ENV_ID, **env_kwargs, obs_mode=obs_mode)


def harmonic_average_cost(model: Any, K: np.ndarray, amplitudes: np.ndarray) -> float:
    """The exact stationary mean stage cost of ``u = -K x`` (:func:`stationary_cost`)."""
    return stationary_cost(model, K, None, amplitudes)


def _rel(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ----- observation modes and arguments ---------------------------------------------------------
def test_declared_obs_modes() -> None:
    assert PassivePolicy.obs_modes == OBS_MODES
    assert ClairvoyantPolicy.obs_modes == OBS_MODES
    assert SkyhookPolicy.obs_modes == ("state", "preview", "full")
    assert LQRPolicy.obs_modes == ("state", "preview", "full")
    assert FullInformationPolicy.obs_modes == ("full",)
    assert PreviewPolicy.obs_modes == ("preview",)


CONFIG_POLICIES = (PassivePolicy, SkyhookPolicy, LQRPolicy, FullInformationPolicy, PreviewPolicy)


@pytest.mark.parametrize(
    ("cls", "mode"),
    [(cls, mode) for mode in OBS_MODES for cls in CONFIG_POLICIES if mode not in cls.obs_modes],
    ids=lambda v: v.__name__ if isinstance(v, type) else v,
)
def test_wrong_obs_mode_is_rejected_naming_it(cls: type[BaselinePolicy], mode: str) -> None:
    config = make_quarter_config({"obs_mode": mode})
    with pytest.raises(ValueError, match=f"obs_mode={mode!r}"):
        cls(config)


def test_wrong_obs_mode_examples_from_the_contract() -> None:
    with pytest.raises(ValueError, match="obs_mode='state'"):
        FullInformationPolicy(make_quarter_config({"obs_mode": "state"}))
    with pytest.raises(ValueError, match="obs_mode='full'"):
        PreviewPolicy(make_quarter_config({"obs_mode": "full"}))
    with pytest.raises(ValueError, match="obs_mode='sensors'"):
        SkyhookPolicy(make_quarter_config({"obs_mode": "sensors"}))


@pytest.mark.parametrize("cls", [PassivePolicy, SkyhookPolicy, LQRPolicy, PreviewPolicy])
@pytest.mark.parametrize("bad", [None, {"obs_mode": "state"}, "state"])
def test_non_config_is_a_type_error(cls: type[BaselinePolicy], bad: Any) -> None:
    with pytest.raises(TypeError, match="EnvConfig"):
        cls(bad)


def test_an_env_its_unwrapped_and_its_config_build_the_same_law() -> None:
    env = make_env({}, "state")
    plain = make_quarter_config({})  # a quarter-car EnvConfig: the quarter vehicle, same options
    gains = [LQRPolicy(source).K for source in (env, env.unwrapped, env.unwrapped.config, plain)]
    for K in gains[1:]:
        np.testing.assert_array_equal(K, gains[0])
    env.close()


def test_invalid_design_options() -> None:
    state = make_quarter_config({})
    full = make_quarter_config({"obs_mode": "full"})
    with pytest.raises(ValueError, match="form"):
        FullInformationPolicy(full, form="bogus")
    with pytest.raises(ValueError, match="alpha"):
        FullInformationPolicy(full, form="discrete", alpha=1.0)
    with pytest.raises(ValueError, match="alpha"):
        LQRPolicy(state, discrete=True, alpha=1.0)
    with pytest.raises(ValueError, match="gamma"):
        LQRPolicy(state, discrete=False, gamma=0.9)
    with pytest.raises(ValueError, match="damping"):
        SkyhookPolicy(state, damping=-1.0)
    with pytest.raises(ValueError, match="damping"):
        SkyhookPolicy(state, damping=float("nan"))


# ----- the SB3 predict interface ---------------------------------------------------------------
POLICY_CASES = {
    "passive-sensors": ("sensors", lambda cfg: PassivePolicy(cfg)),
    "skyhook-state": ("state", lambda cfg: SkyhookPolicy(cfg)),
    "lqr-preview": ("preview", lambda cfg: LQRPolicy(cfg)),
    "lqr_alpha1-state": ("state", lambda cfg: LQRPolicy(cfg, discrete=False, alpha=1.0)),
    "preview_lq": ("preview", lambda cfg: PreviewPolicy(cfg)),
    "exact-full": ("full", lambda cfg: FullInformationPolicy(cfg, form="exact")),
    "published_alpha1-full": (
        "full",
        lambda cfg: FullInformationPolicy(cfg, form="published", alpha=1.0),
    ),
    "discrete-full": ("full", lambda cfg: FullInformationPolicy(cfg, form="discrete")),
}


@pytest.fixture(scope="module", params=sorted(POLICY_CASES))
def policy_case(request: pytest.FixtureRequest) -> tuple[Any, Any]:
    mode, build = POLICY_CASES[request.param]
    env = make_env({}, mode)
    policy = build(env.unwrapped.config)
    yield env, policy
    env.close()


def test_predict_single_observation(policy_case: tuple[Any, Any]) -> None:
    env, policy = policy_case
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        result = policy.predict(obs, state=None, episode_start=None, deterministic=True)
        assert isinstance(result, tuple) and len(result) == 2
        action, state = result
        assert state is None
        assert isinstance(action, np.ndarray)
        assert action.shape == (1,) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0) and np.all(np.isfinite(action))
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)


def test_predict_batch_shapes_and_clipping(policy_case: tuple[Any, Any]) -> None:
    env, policy = policy_case
    dim = env.observation_space.shape[0]
    rng = np.random.default_rng(0)
    # Large observations drive every feedback law into the actuator limit.
    batch = (rng.standard_normal((7, dim)) * 40.0).astype(np.float32)
    action, state = policy.predict(batch, episode_start=np.ones(7, dtype=bool))
    assert state is None
    assert action.shape == (7, 1) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0)
    if not isinstance(policy, PassivePolicy):
        assert np.any(np.abs(action) == 1.0)
    # A batch of one keeps its batch axis; the positional SB3 call works too.
    one, _ = policy.predict(batch[:1], None, None, True)
    assert one.shape == (1, 1)


@pytest.mark.parametrize("shape", [(3,), (2, 3), (5,), (2, 2, 4), ()])
def test_predict_wrong_shape_is_a_value_error(shape: tuple[int, ...]) -> None:
    for mode, build in (("state", LQRPolicy), ("full", FullInformationPolicy)):
        policy = build(make_quarter_config({"obs_mode": mode}))
        dim = 4 if mode == "state" else 4 + 2 * policy.config.n_harmonics  # the layouts
        if shape and shape[-1] == dim and len(shape) <= 2:
            continue
        with pytest.raises(ValueError, match="shape"):
            policy.predict(np.zeros(shape, dtype=np.float32))


def test_predict_wrong_mode_observation_is_a_value_error() -> None:
    policy = PreviewPolicy(make_quarter_config({"obs_mode": "preview"}))
    state_obs = np.zeros(4, dtype=np.float32)
    with pytest.raises(ValueError, match="obs_mode='preview'"):
        policy.predict(state_obs)


def test_clairvoyant_serves_a_single_env() -> None:
    env = make_env({}, "state")
    policy = ClairvoyantPolicy(env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(RuntimeError, match="episode_start"):
        policy.predict(obs)
    policy.reset()
    action, _ = policy.predict(obs)
    assert action.shape == (1,) and action.dtype == np.float32
    with pytest.raises(ValueError, match="single env"):
        policy.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))
    env.close()


def test_published_law_restarts_its_clock_at_episode_start() -> None:
    """The published feedforward fades with the time since ``episode_start`` (or reset())."""
    env = make_env({}, "full")
    policy = FullInformationPolicy(env.unwrapped.config, form="published", alpha=1.0)

    def episode(use_reset: bool) -> np.ndarray:
        obs, _ = env.reset(seed=5, options={"road_seed": 5})
        if use_reset:
            policy.reset()
        actions = []
        for k in range(200):
            start = None if use_reset else np.array([k == 0])
            action, _ = policy.predict(obs, episode_start=start)
            actions.append(action)
            obs, *_ = env.step(action)
        return np.array(actions)

    first = episode(False)
    np.testing.assert_array_equal(episode(False), first)
    np.testing.assert_array_equal(episode(True), first)
    env.close()


# ----- the baselines on the default env -------------------------------------------------------
@pytest.fixture(scope="module")
def default_results() -> dict[str, Any]:
    """Every baseline of the quarter car's evaluation on the same default roads (paired seeds)."""
    metrics: dict[str, list[dict[str, float]]] = {}
    trajectories: dict[str, list[Trajectory]] = {}
    max_force = None
    for name, spec in quarter_controllers().items():
        env = make_env({}, spec.obs_mode)
        max_force = env.unwrapped.max_force
        policy = spec.build(env)
        metrics[name], trajectories[name] = [], []
        for seed in ROAD_SEEDS:
            traj = rollout(env, policy, seed)
            metrics[name].append(quarter_episode_metrics(traj, env))
            trajectories[name].append(traj)
        env.close()
    return {"metrics": metrics, "trajectories": trajectories, "max_force": max_force}


def _mean_cost(results: dict[str, Any], name: str) -> float:
    return float(np.mean([ep["mean_cost"] for ep in results["metrics"][name]]))


def test_every_policy_is_above_the_clairvoyant_bound(default_results: dict[str, Any]) -> None:
    for name, episodes in default_results["metrics"].items():
        for ep in episodes:
            assert ep["optimality_ratio"] >= 1.0 - 1e-9, name
            assert np.isfinite(ep["mean_cost"]), name


def test_cost_ordering_of_the_full_information_laws(default_results: dict[str, Any]) -> None:
    clairvoyant = _mean_cost(default_results, "clairvoyant")
    discrete = _mean_cost(default_results, "full_information_discrete")
    exact = _mean_cost(default_results, "optimal_alpha0")
    assert clairvoyant <= discrete <= exact
    # Knowing the road: the full-information laws are within a few percent of J*.
    assert exact < 1.05 * clairvoyant


def test_cost_ordering_of_the_causal_laws(default_results: dict[str, Any]) -> None:
    cost = {name: _mean_cost(default_results, name) for name in default_results["metrics"]}
    assert cost["lqr"] < cost["skyhook"] < cost["passive"]
    assert cost["lqr"] < cost["passive"]
    assert cost["preview_lq"] < cost["lqr"]
    # Paired roads: the orderings hold road by road, not only on average.
    per_road = {n: [ep["mean_cost"] for ep in eps] for n, eps in default_results["metrics"].items()}
    for k in range(len(ROAD_SEEDS)):
        assert per_road["preview_lq"][k] < per_road["lqr"][k] < per_road["passive"][k]
        assert per_road["lqr"][k] < per_road["skyhook"][k]


def test_clairvoyant_replays_the_plan_exactly(default_results: dict[str, Any]) -> None:
    for ep, traj in zip(
        default_results["metrics"]["clairvoyant"],
        default_results["trajectories"]["clairvoyant"],
        strict=True,
    ):
        assert ep["mean_cost"] == pytest.approx(traj.optimal_mean_cost, rel=1e-9)
        assert ep["optimality_ratio"] == pytest.approx(1.0, rel=1e-9)


def test_rollouts_are_paired(default_results: dict[str, Any]) -> None:
    """Every controller, whatever its obs mode, drove the same roads with the same J*."""
    trajs = default_results["trajectories"]
    reference = trajs["passive"]
    for name, episodes in trajs.items():
        for traj, ref in zip(episodes, reference, strict=True):
            np.testing.assert_array_equal(traj.road_height, ref.road_height, err_msg=name)
            assert traj.optimal_mean_cost == ref.optimal_mean_cost, name


def test_no_baseline_saturates_the_default_actuator(default_results: dict[str, Any]) -> None:
    limit = default_results["max_force"]
    for name, episodes in default_results["metrics"].items():
        for ep in episodes:
            assert ep["max_force"] < limit, name


def test_published_and_exact_agree_at_alpha0_and_differ_at_alpha1() -> None:
    env = make_env({}, "full")
    config = env.unwrapped.config
    exact0 = FullInformationPolicy(config, form="exact", alpha=0.0)
    obs, _ = env.reset(seed=7, options={"road_seed": 7})
    observations = []
    done = False
    while not done:
        action, _ = exact0.predict(obs, episode_start=np.array([not observations]))
        observations.append(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    batch = np.asarray(observations, dtype=np.float64)
    steps = np.arange(batch.shape[0])

    def forces(form: str, alpha: float) -> np.ndarray:  # (T,): the one actuator's force
        return FullInformationPolicy(config, form=form, alpha=alpha).force(batch, steps)[:, 0]

    f_exact0, f_published0 = forces("exact", 0.0), forces("published", 0.0)
    assert _rel(f_published0, f_exact0) <= 1e-9
    np.testing.assert_allclose(exact0.force(batch, steps)[:, 0], f_exact0, rtol=0, atol=0)
    f_exact1, f_published1 = forces("exact", 1.0), forces("published", 1.0)
    assert _rel(f_published1, f_exact1) > 1e-2
    # As published the feedforward fades: late in the episode the law is state feedback.
    published1 = FullInformationPolicy(config, form="published", alpha=1.0)
    x_only = -(published1.decode_state(batch) @ published1.K[0])
    assert np.max(np.abs(f_published1[-100:] - x_only[-100:])) < 1e-6 * np.max(np.abs(f_exact1))
    env.close()


def test_default_max_force_is_not_reached_by_the_optimum() -> None:
    """config.DEFAULT_MAX_FORCE docstring: the clairvoyant optimum and alpha=0 law never clip."""
    env = make_env({}, "full")
    limit = env.unwrapped.max_force
    policy = FullInformationPolicy(env.unwrapped.config, form="exact", alpha=0.0)
    for seed in range(5):
        env.reset(seed=seed, options={"road_seed": seed})
        plan = quarter_optimum(env)
        assert np.max(np.abs(plan.forces)) < limit, seed
        traj = rollout(env, policy, seed)
        # A clipped step would apply exactly +/- max_force.
        assert np.max(np.abs(traj.force)) < limit, seed
    env.close()


# ----- the exact stationary cost -----------------------------------------------------------
def _periodic_mean_cost(model: Any, K: np.ndarray, disturbance: np.ndarray) -> float:
    """Mean stage cost of ``u = -Kx`` over one road period at the periodic steady state."""
    T = disturbance.shape[0]
    Acl = model.Ad - np.outer(model.Bd, K[0])
    x = np.zeros(4)
    for k in range(T):  # response from rest over one period
        x = Acl @ x + disturbance[k]
    # x_T = Acl^T x_0 + (response from rest) = x_0 closes the orbit.
    x = np.linalg.solve(np.eye(4) - np.linalg.matrix_power(Acl, T), x)
    start = x.copy()
    M = model.Q - model.N @ K - K.T @ model.N.T + K.T @ model.R @ K
    total = 0.0
    for k in range(T):
        total += x @ M @ x
        x = Acl @ x + disturbance[k]
    np.testing.assert_allclose(x, start, rtol=1e-8, atol=1e-12)  # periodic indeed
    return total / T


def _gains(config: Any) -> dict[str, np.ndarray]:
    return {
        "passive": np.zeros((1, 4)),
        "skyhook": np.array([[0.0, 0.0, SkyhookPolicy(config).damping, 0.0]]),
        "lqr": LQRPolicy(config).K,
        "lqr_alpha1": LQRPolicy(config, discrete=False, alpha=1.0).K,
    }


@pytest.mark.parametrize(
    "env_kwargs",
    [{}, {"road_length": 120.0, "speed": 15.0, "n_harmonics": 40, "dt": 0.02}],
    ids=["default", "short"],
)
def test_harmonic_average_cost_matches_simulation(env_kwargs: dict[str, Any]) -> None:
    env = make_env(env_kwargs, "state")
    env.reset(seed=0, options={"road_seed": 11})
    u = env.unwrapped
    config = u.config
    T = u.n_episode_steps
    # The episode is exactly one road period, so the disturbance repeats every T steps.
    assert T * config.dt == pytest.approx(config.road_length / config.speed, rel=1e-12)
    d = u.episode_inputs.disturbance[:T]
    np.testing.assert_allclose(u.episode_inputs.disturbance[T], d[0], atol=1e-12)
    for name, K in _gains(config).items():
        predicted = harmonic_average_cost(u.vehicle_model, K, config.amplitudes)
        simulated = _periodic_mean_cost(u.model, K, d)
        assert predicted == pytest.approx(simulated, rel=1e-6), name
    env.close()


def test_harmonic_average_cost_of_lqr_matches_a_long_run_from_rest() -> None:
    """Three road periods from x = 0 with the LQR (fast poles): the last one is stationary."""
    env = make_env({}, "state")
    env.reset(seed=0, options={"road_seed": 12})
    u = env.unwrapped
    K = LQRPolicy(u.config).K
    T = u.n_episode_steps
    d = u.episode_inputs.disturbance[:T]
    model = u.model
    Acl = model.Ad - np.outer(model.Bd, K[0])
    M = model.Q - model.N @ K - K.T @ model.N.T + K.T @ model.R @ K
    x = np.zeros(4)
    costs = np.empty(3 * T)
    for k in range(3 * T):
        costs[k] = x @ M @ x
        x = Acl @ x + d[k % T]
    predicted = harmonic_average_cost(u.vehicle_model, K, u.config.amplitudes)
    assert predicted == pytest.approx(np.mean(costs[2 * T :]), rel=1e-6)
    env.close()


@pytest.mark.parametrize("K", [[0.0, 0.0, -1e4, 0.0], [0.0, 0.0, 1e6, 0.0], [1e7, 0.0, 0.0, 0.0]])
def test_harmonic_average_cost_is_infinite_for_unstable_gains(K: list[float]) -> None:
    config = make_quarter_config({})
    model = PassivePolicy(config).model
    assert harmonic_average_cost(model, np.array([K]), config.amplitudes) == float("inf")


def test_skyhook_damping_minimises_the_harmonic_cost() -> None:
    config = make_quarter_config({})
    c = SkyhookPolicy(config).damping
    m, a = PassivePolicy(config).model, config.amplitudes

    def cost(damping: float) -> float:
        return harmonic_average_cost(m, np.array([[0.0, 0.0, damping, 0.0]]), a)

    assert cost(c) <= min(cost(0.9 * c), cost(1.1 * c))
    assert cost(c) < cost(0.0)
