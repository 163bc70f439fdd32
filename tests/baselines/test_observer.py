"""The sensor LQG baseline: a Kalman filter over car and road, and full-information LQ.

Measured mean costs on the default env, road seeds 101 and 102 (paper grade D, 20 m/s):

| controller (obs_mode)                 | seed 101 | seed 102 | mean    |
|---------------------------------------|----------|----------|---------|
| passive (state)                       | 0.31032  | 0.36286  | 0.33659 |
| discrete LQR (state)                  | 0.10441  | 0.10224  | 0.10332 |
| sensor LQG (sensors, noise-free)      | 0.10376  | 0.10160  | 0.10268 |
| sensor LQG, noise (0.05 m/s^2, 0.5 mm)| 0.10566  | 0.10267  | 0.10417 |
| same, filter designed noise-free      | 3.034    | 2.972    | 3.003   |
| discrete full information (full)      | 0.06446  | 0.06329  | 0.06387 |
| clairvoyant optimum                   | 0.06404  | 0.06236  | 0.06320 |

The sensors do not reveal the road's future: the LQG sits 0.6 % below the LQR with the
full state (the road model predicts the road velocity a few steps ahead), 1.6 times the
full-information cost.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg as sla

import gym_suspension  # noqa: F401  (registers the env)
from baselines.evaluation.metrics import quarter_episode_metrics
from baselines.evaluation.rollout import rollout
from baselines.kalman import filter_riccati
from baselines.observer import SensorLQGPolicy
from baselines.policies import (
    ClairvoyantPolicy,
    FullInformationPolicy,
    LQRPolicy,
    PassivePolicy,
)
from gym_suspension.envs.quarter_config import make_quarter_config

ROAD_SEEDS = (101, 102)
NOISE = (0.05, 5e-4)
"""Automotive-grade sensors: accelerometer 0.05 m/s^2, deflection 0.5 mm (SI std)."""


def _env(**kwargs: Any) -> gym.Env:
    return gym.make("gym_suspension/QuarterCar-v0", **kwargs)


def _costs(env: gym.Env, policy: Any) -> np.ndarray:
    return np.array(
        [
            quarter_episode_metrics(rollout(env, policy, seed), env)["mean_cost"]
            for seed in ROAD_SEEDS
        ]
    )


@pytest.fixture(scope="module")
def sensor_env() -> Any:
    env = _env(obs_mode="sensors")
    yield env
    env.close()


@pytest.fixture(scope="module")
def lqg(sensor_env: gym.Env) -> SensorLQGPolicy:
    return SensorLQGPolicy(sensor_env.unwrapped.config)


@pytest.fixture(scope="module")
def costs(sensor_env: gym.Env, lqg: SensorLQGPolicy) -> dict[str, np.ndarray]:
    out = {"lqg": _costs(sensor_env, lqg)}
    for mode, name, build in (
        ("state", "passive", lambda e: PassivePolicy(e.unwrapped.config)),
        ("state", "lqr", lambda e: LQRPolicy(e.unwrapped.config)),
        ("full", "full_info", lambda e: FullInformationPolicy(e.unwrapped.config, form="discrete")),
        ("state", "clairvoyant", lambda e: ClairvoyantPolicy(e, within_limits=True)),
    ):
        env = _env(obs_mode=mode)
        out[name] = _costs(env, build(env))
        env.close()
    return out


# ----- interface -------------------------------------------------------------------------------
def test_declared_obs_modes() -> None:
    assert SensorLQGPolicy.obs_modes == ("sensors",)


@pytest.mark.parametrize("mode", ["state", "preview", "full"])
def test_wrong_obs_mode_is_rejected_naming_it(mode: str) -> None:
    with pytest.raises(ValueError, match=f"obs_mode={mode!r}"):
        SensorLQGPolicy(make_quarter_config({"obs_mode": mode}))


def test_invalid_options() -> None:
    config = make_quarter_config({"obs_mode": "sensors"})
    for tau in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="road_time_constant"):
            SensorLQGPolicy(config, road_time_constant=tau)
    with pytest.raises(TypeError, match="road_time_constant"):
        SensorLQGPolicy(config, road_time_constant="5")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="noise_floor"):
        SensorLQGPolicy(config, noise_floor=-1e-3)
    with pytest.raises(ValueError, match="noise_floor=0"):
        SensorLQGPolicy(config, noise_floor=0.0)
    with pytest.raises(TypeError, match="EnvConfig"):
        SensorLQGPolicy({"obs_mode": "sensors"})  # type: ignore[arg-type]


def test_predict_shapes(lqg: SensorLQGPolicy) -> None:
    action, state = lqg.predict(np.array([0.3, -0.2], dtype=np.float32), episode_start=[True])
    assert state is None
    assert action.shape == (1,) and action.dtype == np.float32
    batch = np.array([[0.3, -0.2], [1.0, 0.5], [-40.0, 40.0]], dtype=np.float32)
    actions, _ = lqg.predict(batch, episode_start=np.ones(3, dtype=bool))
    assert actions.shape == (3, 1) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    assert lqg.state_estimate.shape == (3, 4 + 2 * lqg.config.n_harmonics)
    for shape in [(4,), (3, 4), (2, 2, 2)]:
        with pytest.raises(ValueError, match="shape"):
            lqg.predict(np.zeros(shape))
    lqg.reset()


def test_filter_riccati_matches_scipy() -> None:
    """The doubling solution equals scipy's dense DARE on a small augmented model."""
    config = make_quarter_config({"obs_mode": "sensors", "n_harmonics": 6})
    policy = SensorLQGPolicy(config)
    m = config.model
    n = 4 + 2 * config.n_harmonics
    rho = np.exp(-config.dt / config.episode_duration)
    F = np.zeros((n, n))
    F[:4, :4], F[:4, 4:] = m.Ad, m.exosystem_input_matrix()
    F[4:, 4:] = rho * m.exosystem_transition()
    H = np.zeros((2, n))
    H[0, :4], H[1, 0] = m.C[0], 1.0
    scale, sensor_scale = policy.design["scale"], policy.design["sensor_scale"]
    F, H = F * scale / scale[:, None], H * scale / sensor_scale[:, None]
    W = np.diag(np.r_[np.full(4, 1e-12), np.full(n - 4, 0.5 * (1 - rho**2))])
    V = np.diag([1e-8, 1e-8])
    P, iterations = filter_riccati(F, H, W, V)
    reference = sla.solve_discrete_are(F.T, H.T, W, V)
    assert np.abs(P - reference).max() <= 1e-7 * np.abs(reference).max()
    assert iterations < 60
    np.testing.assert_allclose(policy.design["P"], P, rtol=0, atol=1e-9 * np.abs(P).max())


# ----- cost on the default env ----------------------------------------------------------------
def test_lqg_beats_passive_by_a_wide_margin(costs: dict[str, np.ndarray]) -> None:
    assert np.all(costs["lqg"] < 0.35 * costs["passive"])  # measured 0.33 and 0.28


def test_lqg_sits_near_lqr_with_full_state(costs: dict[str, np.ndarray]) -> None:
    # Measured LQG / LQR = 0.9937 and 0.9938: the road model helps a little, no more.
    ratio = costs["lqg"] / costs["lqr"]
    assert np.all(ratio < 0.999) and np.all(ratio > 0.98)


def test_lqg_stays_far_from_full_information(costs: dict[str, np.ndarray]) -> None:
    # Measured LQG / full information = 1.61 and 1.61; the oracle bounds every policy.
    assert np.all(costs["lqg"] > 1.4 * costs["full_info"])
    assert np.all(costs["lqg"] >= costs["clairvoyant"])


# ----- the filter ------------------------------------------------------------------------------
@pytest.mark.parametrize("max_force", [2000.0, 200.0])
def test_filter_converges_on_noise_free_sensors(max_force: float) -> None:
    """x_hat tracks the state; also when the force saturates (200 N: ~1/3 of the steps)."""
    env = _env(obs_mode="sensors", max_force=max_force)
    config = env.unwrapped.config
    policy = SensorLQGPolicy(config)
    obs, _ = env.reset(seed=101, options={"road_seed": 101})
    errors, saturated = [], 0
    for k in range(config.n_episode_steps):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        saturated += int(abs(action[0]) == 1.0)
        x_hat = policy.state_estimate[0, :4]
        errors.append(np.abs(x_hat - env.unwrapped.state) / config.passive_rms[:4])
        obs, *_ = env.step(action)
    env.close()
    late = np.array(errors)[int(5.0 / config.dt) :]
    # Measured max after 5 s: [1.5e-5, 4.5e-3, 2.0e-4, 3.0e-4] of the passive RMS (tyre
    # deflection, seen only through the wheel's effect on the body, is the hardest).
    assert late.max() < 2e-2
    assert late[:, [0, 2, 3]].max() < 2e-3
    if max_force < 1000.0:
        assert saturated > 300  # the clipped force is what the filter must subtract


def test_noisy_sensors_still_work(costs: dict[str, np.ndarray], lqg: SensorLQGPolicy) -> None:
    env = _env(obs_mode="sensors", sensor_noise=NOISE)
    aware = _costs(env, SensorLQGPolicy(env.unwrapped.config))
    blind = _costs(env, lqg)  # the same filter designed for noise-free sensors
    env.close()
    # Measured: aware 0.1057, 0.1027 (LQR with the exact state: 0.1044, 0.1022);
    # the noise-blind filter amplifies the noise to 3.03, 2.97 (9x passive).
    assert np.all(aware < 0.35 * costs["passive"])
    assert np.all(aware < 1.05 * costs["lqr"])
    assert np.all(aware >= costs["lqg"])
    assert np.all(blind > 5.0 * aware)


# ----- episodes and batches --------------------------------------------------------------------
def test_episode_start_restarts_the_filter(sensor_env: gym.Env, lqg: SensorLQGPolicy) -> None:
    first = rollout(sensor_env, lqg, 101).force
    again = rollout(sensor_env, lqg, 101).force  # rollout passes episode_start at step 0
    np.testing.assert_array_equal(again, first)
    # Negative control: without the restart the filter carries the last episode's estimate.
    obs, _ = sensor_env.reset(seed=101, options={"road_seed": 101})
    carried = []
    for _ in range(50):
        action, _ = lqg.predict(obs)
        carried.append(float(action[0]) * sensor_env.unwrapped.max_force)
        obs, *_ = sensor_env.step(action)
    assert np.abs(np.array(carried) - first[:50]).max() > 1.0  # N
    lqg.reset()


def test_batch_keeps_one_filter_per_env(lqg: SensorLQGPolicy) -> None:
    """A batch of two equals two single policies, also when only one env restarts."""
    config = lqg.config
    envs = [_env(obs_mode="sensors") for _ in range(2)]
    singles = [SensorLQGPolicy(config), SensorLQGPolicy(config)]
    obs = [envs[i].reset(seed=s, options={"road_seed": s})[0] for i, s in enumerate((101, 102))]
    start = np.array([True, True])
    for k in range(300):
        if k == 150:  # env 0 starts a new road, env 1 keeps driving
            obs[0] = envs[0].reset(seed=103, options={"road_seed": 103})[0]
            start = np.array([True, False])
        batch, _ = lqg.predict(np.stack(obs), episode_start=start)
        for i in range(2):
            single, _ = singles[i].predict(obs[i], episode_start=start[i : i + 1])
            assert single[0] == pytest.approx(batch[i, 0], abs=1e-6)
            obs[i] = envs[i].step(batch[i])[0]
        start = np.array([False, False])
    for env in envs:
        env.close()
    lqg.reset()


# ----- every vehicle ----------------------------------------------------------------------
VEHICLE_IDS = (
    "gym_suspension/HalfCar-v0",
    "gym_suspension/FullCar-v0",
    "gym_suspension/TrackedVehicle-v0",
)
VEHICLE_SHORT = {"road_length": 120.0, "n_harmonics": 60}  # 600 steps


def _vehicle_costs(env_id: str, mode: str, build: Any, **kwargs: Any) -> np.ndarray:
    from baselines.evaluation.rollout import rollout

    env = gym.make(env_id, obs_mode=mode, **{**VEHICLE_SHORT, **kwargs})
    policy = build(env)
    out = [rollout(env, policy, seed) for seed in ROAD_SEEDS]
    env.close()
    return np.array([[t.cost.mean(), t.optimal_mean_cost] for t in out])


@pytest.mark.parametrize("noise", [(0.0, 0.0), NOISE])
def test_vehicle_filter_riccati_matches_scipy(noise: tuple[float, float]) -> None:
    """The design's P solves the filter DARE: scipy's dense solution and its residual."""
    from baselines.observer import sensor_lqg_design

    env = gym.make(
        "gym_suspension/HalfCar-v0", obs_mode="sensors", n_harmonics=8, sensor_noise=noise
    )
    d = sensor_lqg_design(env.unwrapped.config)
    F, H, W, V, P = (d[k] for k in ("F", "H", "W", "V", "P"))
    reference = sla.solve_discrete_are(F.T, H.T, W, V)
    assert np.abs(P - reference).max() <= 1e-6 * np.abs(reference).max()
    FPH = F @ P @ H.T
    residual = F @ P @ F.T - FPH @ np.linalg.solve(H @ P @ H.T + V, FPH.T) + W - P
    assert np.abs(residual).max() <= 1e-8 * np.abs(P).max()
    # The gain is the Kalman gain of P, and the filter is stable.
    L = d["L"]
    PH = P @ H.T
    assert np.abs(L @ (H @ PH + V) - PH).max() <= 1e-10 * np.abs(PH).max()
    assert np.abs(np.linalg.eigvals(F - F @ L @ H)).max() < 1.0
    env.close()


def test_vehicle_riccati_needs_the_newton_refinement() -> None:
    """At 200 harmonics the doubling alone stops ~4e-8 short (measured); refined, 1e-10."""
    from baselines.observer import sensor_lqg_design

    env = gym.make("gym_suspension/HalfCar-v0", obs_mode="sensors")
    d = sensor_lqg_design(env.unwrapped.config)
    F, H, W, V, P = (d[k] for k in ("F", "H", "W", "V", "P"))
    FPH = F @ P @ H.T
    residual = F @ P @ F.T - FPH @ np.linalg.solve(H @ P @ H.T + V, FPH.T) + W - P
    assert np.abs(residual).max() <= 1e-9 * np.abs(P).max()
    env.close()


@pytest.mark.parametrize("env_id", VEHICLE_IDS)
def test_vehicle_filter_converges_on_noise_free_sensors(env_id: str) -> None:
    """Every velocity, pitch and cost output is tracked; absolute heights are not observable.

    The sensors (accelerations and suspension deflections) do not see the absolute height
    of body and wheels (a common mode with the road's height): the filter follows it only
    through its road model (measured late errors 0.6-0.9 of the passive RMS), while the
    velocities (< 0.6 % measured), the suspension deflections (< 0.1 %) and the tyre
    deflections against the estimated road (< 3.2 %) converge.
    """
    from baselines.control import vehicle_exosystem
    from baselines.observer import SensorLQGPolicy

    env = gym.make(env_id, obs_mode="sensors", **VEHICLE_SHORT)
    u = env.unwrapped
    v, c = u.vehicle, u.config
    policy = SensorLQGPolicy(env)
    heights = vehicle_exosystem(u.model).heights
    obs, _ = env.reset(options={"road_seed": 3})
    n = v.n_states
    states, outputs = [], []
    for k in range(u.n_episode_steps):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        est = policy.state_estimate[0]
        r, r_hat = u.episode_inputs.height[k], heights @ est[n:]
        states.append((est[:n] - u.state) / c.vehicle_rms["states"])
        y_hat = v.C @ est[:n] + v.Dr @ r_hat
        outputs.append((y_hat - (v.C @ u.state + v.Dr @ r)) / c.vehicle_rms["outputs"])
        obs, *_ = env.step(action)
    env.close()
    late = slice(300, None)
    S, Y = np.array(states)[late], np.array(outputs)[late]
    rates = [i for i, s in enumerate(v.states) if s.endswith(("_vel", "_rate"))]
    kinds = np.asarray(v.output_kinds)
    assert np.sqrt(np.mean(S[:, rates] ** 2, axis=0)).max() < 0.02
    assert np.sqrt(np.mean(Y[:, kinds == "susp_defl"] ** 2, axis=0)).max() < 5e-3
    assert np.sqrt(np.mean(Y[:, kinds == "tire_defl"] ** 2, axis=0)).max() < 0.06
    heights_rms = np.sqrt(np.mean(S[:, [v.states.index("heave")]] ** 2))
    assert heights_rms > 0.1  # not observable: a test that would notice a change


@pytest.mark.parametrize("env_id", VEHICLE_IDS)
def test_vehicle_lqg_cost_between_full_information_and_passive(env_id: str) -> None:
    """J* <= full information <= LQG < passive; against the LQR on the state and heights.

    Measured on the default road (2 seeds, 2000 steps), J/J*: half car passive 7.22, LQR
    1.404, LQG 1.237, full information 1.003; full car 6.23, 1.473, 1.309, 1.003; tracked
    vehicle 1.768, 1.276, 1.286, 1.025. On the cars the LQG beats the LQR on the full state:
    the front wheels' sensors tell the filter the road the rear wheels will meet (the
    per-track road model holds the wheelbase delay); the tracked vehicle's stations are
    close together and its LQG sits within 1 % of the LQR.
    """
    from baselines.observer import SensorLQGPolicy
    from baselines.policies import (
        FullInformationPolicy,
        LQRPolicy,
        PassivePolicy,
    )

    lqg = _vehicle_costs(env_id, "sensors", SensorLQGPolicy)
    passive = _vehicle_costs(env_id, "state", PassivePolicy)
    lqr = _vehicle_costs(env_id, "state", LQRPolicy)
    full = _vehicle_costs(env_id, "full", lambda e: FullInformationPolicy(e, form="discrete"))
    j_star = lqg[:, 1]
    assert np.all(full[:, 0] >= j_star) and np.all(lqg[:, 0] > full[:, 0])
    assert np.all(lqg[:, 0] < (0.95 if "Tracked" in env_id else 0.5) * passive[:, 0])
    ratio = lqg[:, 0] / lqr[:, 0]
    if "Tracked" in env_id:
        assert np.all(np.abs(ratio - 1.0) < 0.05)
    else:
        assert np.all(ratio < 0.97)


def test_vehicle_lqg_on_identical_tracks() -> None:
    """track_coherence=1: one road for both tracks in the filter; the roll is not excited.

    Measured (road seed 3, 600 steps): J/J* LQG 1.241, LQR 1.379, passive 4.818.
    """
    from baselines.observer import SensorLQGPolicy, sensor_lqg_design
    from baselines.policies import LQRPolicy, PassivePolicy

    env_id, kwargs = "gym_suspension/FullCar-v0", {"track_coherence": 1.0}
    env = gym.make(env_id, obs_mode="sensors", **{**VEHICLE_SHORT, **kwargs})
    design = sensor_lqg_design(env.unwrapped.config)
    assert design["P"].shape == (14 + 2 * 60, 14 + 2 * 60)  # one road of 60 harmonics
    env.close()
    lqg = _vehicle_costs(env_id, "sensors", SensorLQGPolicy, **kwargs)
    lqr = _vehicle_costs(env_id, "state", LQRPolicy, **kwargs)
    passive = _vehicle_costs(env_id, "state", PassivePolicy, **kwargs)
    assert np.all(lqg[:, 0] >= lqg[:, 1]) and np.all(lqg[:, 0] < 0.95 * lqr[:, 0])
    assert np.all(lqg[:, 0] < 0.5 * passive[:, 0])


def test_vehicle_lqg_with_noise_and_its_bad_options() -> None:
    from baselines.observer import SensorLQGPolicy

    env_id = "gym_suspension/HalfCar-v0"
    clean = _vehicle_costs(env_id, "sensors", SensorLQGPolicy)
    noisy = _vehicle_costs(env_id, "sensors", SensorLQGPolicy, sensor_noise=NOISE)
    assert np.all(noisy[:, 0] >= clean[:, 0]) and np.all(noisy[:, 0] < 1.5 * clean[:, 0])
    env = gym.make(env_id, obs_mode="sensors", n_harmonics=8)
    with pytest.raises(ValueError, match="road_time_constant"):
        SensorLQGPolicy(env, road_time_constant=0.0)
    with pytest.raises(TypeError, match="noise_floor"):
        SensorLQGPolicy(env, noise_floor="small")
    with pytest.raises(ValueError, match="noise_floor=0"):
        SensorLQGPolicy(env, noise_floor=0.0)
    with pytest.raises(ValueError, match="obs_mode"):
        SensorLQGPolicy(gym.make(env_id, obs_mode="state", n_harmonics=8))
    policy = SensorLQGPolicy(env)
    obs, _ = env.reset(options={"road_seed": 1})
    batch = np.stack([obs, obs])
    a1, _ = policy.predict(batch, episode_start=np.array([True, True]))
    assert a1.shape == (2, 2) and np.array_equal(a1[0], a1[1])
    env.close()
