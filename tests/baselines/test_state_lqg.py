"""The state LQG (J° of the ``state`` observation) and the exact cost of estimator laws.

Measured on the 10 default test roads (seeds 1 000 000 .. 1 000 009, J/J*): quarter car
LQR 1.620, sensor LQG 1.611, state LQG 1.610; half car 1.402, 1.233, 1.201; tracked vehicle
1.270, 1.285, 1.259. The tests run 2-3 of those roads.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension  # noqa: F401  (registers the envs)
from baselines.control import (
    DynamicLaw,
    gauss_markov_cost,
    stationary_cost,
    vehicle_exosystem,
)
from baselines.evaluation.common import EVAL_SEED_BASE
from baselines.evaluation.controllers import baseline_controllers
from baselines.evaluation.rollout import rollout
from baselines.policies import LQRPolicy
from baselines.state_lqg import StateLQGPolicy, state_lqg_design

QUARTER, HALF = "gym_suspension/QuarterCar-v1", "gym_suspension/HalfCar-v0"
DATA = Path(__file__).resolve().parents[1] / "data"
SHORT = {"n_harmonics": 20, "road_length": 60.0}
"""A short road with few harmonics: the filter's design takes milliseconds."""


def _make(env_id: str, **kwargs: Any) -> gym.Env:
    return gym.make(env_id, obs_mode="state", **kwargs)


def _static(policy: LQRPolicy) -> DynamicLaw:
    """The LQR's ``u = -K x - Kr r`` as a :class:`DynamicLaw` without a state of its own."""
    m, n = policy.K.shape
    q = policy.Kr.shape[1]
    return DynamicLaw(
        np.zeros((0, 0)), np.zeros((0, n)), np.zeros((0, q)), np.zeros((m, 0)), policy.K,
        policy.Kr,
    )  # fmt: skip


# ----- interface ---------------------------------------------------------------------------
def test_declared_obs_modes_and_registration() -> None:
    assert StateLQGPolicy.obs_modes == ("state",)
    spec = baseline_controllers()["state_lqg"]
    assert spec.obs_mode == "state" and spec.build is StateLQGPolicy


@pytest.mark.parametrize("mode", ["sensors", "preview", "full"])
def test_other_obs_modes_are_refused(mode: str) -> None:
    env = gym.make(QUARTER, obs_mode=mode, **SHORT)
    with pytest.raises(ValueError, match=r"needs obs_mode in \('state',\)"):
        StateLQGPolicy(env)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"noise_floor": 0.0}, ValueError, "noise_floor must be > 0 for the state"),
        ({"noise_floor": -1e-3}, ValueError, "noise_floor must be finite and >= 0"),
        ({"noise_floor": "small"}, TypeError, "noise_floor must be a real number"),
        ({"road_time_constant": 0.0}, ValueError, "road_time_constant must be finite and > 0"),
        ({"road_time_constant": np.inf}, ValueError, "road_time_constant must be finite"),
    ],
)
def test_bad_options_are_named(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        StateLQGPolicy(_make(QUARTER, **SHORT), **kwargs)


# ----- the filter ---------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [QUARTER, HALF])
def test_filter_riccati_residual(env_id: str) -> None:
    """``P`` is the fixed point of the filter's Riccati map, and the filter is stable."""
    d = state_lqg_design(_make(env_id, **SHORT).unwrapped.config)
    F, H, W, V, P = d["F"], d["H"], d["W"], d["V"], d["P"]
    FPH = F @ P @ H.T
    ric = F @ P @ F.T - FPH @ np.linalg.solve(H @ P @ H.T + V, FPH.T) + W
    assert np.abs(ric - P).max() <= 1e-9 * np.abs(P).max()
    closed = F @ (np.eye(F.shape[0]) - d["L"] @ H)
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0


@pytest.mark.parametrize(("env_id", "bound"), [(QUARTER, 0.06), (HALF, 0.01)])
def test_filter_predicts_the_coming_road_input(env_id: str, bound: float) -> None:
    """From the state history the filter predicts each step's road input ``d_k = Gamma w_k``
    before the step (measured after 2 s: 1.7-3.7 % of its RMS on the quarter car, 0.01-0.4 %
    on the half car, whose heights are read), and reads the heights under the contacts."""
    env = _make(env_id, road_length=200.0)
    u = env.unwrapped
    n, dt = u.vehicle.n_states, u.config.dt
    policy = StateLQGPolicy(env)
    exo = vehicle_exosystem(u.model)
    obs, _ = env.reset(options={"road_seed": 3})
    errors, inputs, heights = [], [], []
    for k in range(u.n_episode_steps):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        w_hat = policy.state_estimate[0, n:]
        errors.append(exo.Gamma @ w_hat - u.episode_inputs.disturbance[k])
        inputs.append(u.episode_inputs.disturbance[k])
        heights.append(exo.heights @ w_hat - u.episode_inputs.height[k])
        obs, *_ = env.step(action)
    env.close()
    late = slice(int(2.0 / dt), None)
    rms = np.sqrt(np.mean(np.array(inputs)[late] ** 2, axis=0))
    assert np.max(np.sqrt(np.mean(np.array(errors)[late] ** 2, axis=0)) / rms) < bound
    if u.config.road_in_state_obs:
        assert np.abs(np.array(heights)[late]).max() < 1e-5 * u.config.road_rms


@pytest.mark.parametrize(("env_id", "roads"), [(QUARTER, 3), (HALF, 2)])
def test_state_lqg_beats_the_lqr_on_the_test_roads(env_id: str, roads: int) -> None:
    """The same observation, a lower cost on every road (10 roads measured: quarter car
    0.6 % below the LQR, half car 14 %)."""
    env = _make(env_id)
    lqg, lqr = StateLQGPolicy(env), LQRPolicy(env)
    for seed in range(EVAL_SEED_BASE, EVAL_SEED_BASE + roads):
        j_lqg = np.mean(rollout(env, lqg, seed).cost)
        j_lqr = np.mean(rollout(env, lqr, seed).cost)
        assert j_lqg < (0.999 if env_id == QUARTER else 0.9) * j_lqr
    env.close()


# ----- its exact cost -----------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [QUARTER, HALF])
def test_gauss_markov_cost_of_a_static_law_tends_to_the_harmonic_one(env_id: str) -> None:
    """Closed form: a law without a state of its own on ever narrower bands is the harmonic
    road's exact cost (:func:`stationary_cost`), within the band's width."""
    env = _make(env_id, **SHORT)
    c, model = env.unwrapped.config, env.unwrapped.model
    lqr = LQRPolicy(env)
    K, ff = lqr.linear_law
    harmonic = stationary_cost(model, K, ff, c.amplitudes)
    assert gauss_markov_cost(model, _static(lqr), c.amplitudes, 1e6) == pytest.approx(
        harmonic, rel=1e-5
    )


def _impulse_cost(env_id: str, tau: float) -> tuple[float, float]:
    """``(simulated, exact)`` stationary expected cost of the state LQG on its Gaussian road.

    Simulated: the policy itself (its forces through the float32 action) driven by each of
    the road's white inputs ``e`` in turn, from rest, for 40 time constants; on a white
    input the stationary expected cost is the sum over time of every impulse response's
    stage cost (each input scaled to its standard deviation). Exact: :func:`gauss_markov_cost`.
    """
    env = _make(env_id, max_force=1e6, **SHORT)
    u = env.unwrapped
    c, m, v = u.config, u.model, u.vehicle
    policy = StateLQGPolicy(env, road_time_constant=tau)
    exo = vehicle_exosystem(m)
    a, w = np.tile(c.amplitudes, v.n_tracks), np.tile(c.frequencies, v.n_tracks)
    rho = np.exp(-c.dt / tau)
    sd = np.sqrt((1 - rho**2) * np.concatenate([a**2, (a * w) ** 2]) / 2)
    batch = sd.size
    x, road = np.zeros((batch, v.n_states)), np.zeros((batch, batch))
    total = 0.0
    for k in range(int(40 * tau / c.dt)):
        if k == 1:  # step 0 at rest starts the filters; the impulses enter after it
            road = np.diag(sd)
        r = road @ exo.heights.T
        obs = x / c.vehicle_rms["states"]
        if c.road_in_state_obs:
            obs = np.hstack([obs, r / c.road_rms])
        action, _ = policy.predict(obs, episode_start=np.full(batch, k == 0))
        force = action.astype(float) * 1e6
        y = x @ v.C.T + force @ v.Du.T + r @ v.Dr.T
        total += float(np.sum((y**2) @ m.W) + m.weights.force * np.sum(force**2))
        x = x @ m.Ad.T + force @ m.Bd.T + road @ exo.Gamma.T
        road = road @ (rho * exo.Phi).T
    env.close()
    exact = gauss_markov_cost(m, policy.dynamic_law, c.amplitudes, tau, c.coherent_tracks)
    return total, exact


@pytest.mark.parametrize("env_id", [QUARTER, HALF])
def test_gauss_markov_cost_is_the_simulated_long_run_cost(env_id: str) -> None:
    """The exact expected cost of the filter's law equals the policy's own long-run cost on
    that road, to 1e-5 (the float32 actions and the truncated tail)."""
    simulated, exact = _impulse_cost(env_id, tau=0.5)
    assert simulated == pytest.approx(exact, rel=1e-5)


@pytest.mark.parametrize("env_id", [QUARTER, HALF])
def test_j_optimum_of_the_state_is_below_the_lqr(env_id: str) -> None:
    """J° of the state, the state LQG's exact cost, is below the discrete LQR's on the same
    road (the Gaussian road the filter is designed for, at the default time constant): the
    LQR is one of the laws the LQG minimises over."""
    env = _make(env_id, **SHORT)
    c, model = env.unwrapped.config, env.unwrapped.model
    lqg, lqr = StateLQGPolicy(env), LQRPolicy(env)
    tau = lqg.road_time_constant
    j_lqg = gauss_markov_cost(model, lqg.dynamic_law, c.amplitudes, tau)
    assert j_lqg < gauss_markov_cost(model, _static(lqr), c.amplitudes, tau)


def test_gauss_markov_cost_is_kept_by_value_and_only_for_the_same_inputs() -> None:
    """The same inputs (other objects, equal values) give the kept cost; another speed
    (other frequencies and wheelbase delay, the same discrete matrices) or time constant
    is computed."""
    from baselines.control import dynamic

    def cost(speed: float, tau: float) -> float:
        env = _make(HALF, speed=speed, **SHORT)
        law = _static(LQRPolicy(env))
        return gauss_markov_cost(env.unwrapped.model, law, env.unwrapped.config.amplitudes, tau)

    dynamic._cost_cache.clear()
    first = cost(20.0, 1.0)
    assert len(dynamic._cost_cache) == 1
    assert cost(20.0, 1.0) == first and len(dynamic._cost_cache) == 1
    slower, longer = cost(15.0, 1.0), cost(20.0, 2.0)
    assert len(dynamic._cost_cache) == 3 and first not in (slower, longer)
    dynamic._cost_cache.clear()
    assert cost(20.0, 1.0) == first  # computed again: the same number


def test_gauss_markov_cost_refuses_bad_input() -> None:
    env = _make(QUARTER, **SHORT)
    model, c = env.unwrapped.model, env.unwrapped.config
    lqr = LQRPolicy(env)
    with pytest.raises(TypeError, match="law must be a DynamicLaw"):
        gauss_markov_cost(model, lqr.K, c.amplitudes, 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="road_time_constant must be finite and > 0"):
        gauss_markov_cost(model, _static(lqr), c.amplitudes, -1.0)
    bad = DynamicLaw(np.zeros((1, 1)), np.zeros((1, 3)), np.zeros((1, 1)), np.zeros((1, 1)),
                     lqr.K, lqr.Kr)  # fmt: skip
    with pytest.raises(ValueError, match=r"law.Bx must have shape \(1, 4\)"):
        gauss_markov_cost(model, bad, c.amplitudes, 1.0)


# ----- the existing laws are unchanged ------------------------------------------------------
BEFORE = [
    ("gym_suspension/QuarterCar-v0", "sensor_lqg", 1e-9),
    ("gym_suspension/QuarterCar-v0", "lqr", 1e-9),
    ("gym_suspension/QuarterCar-v0", "preview_lq", 1e-9),
    ("gym_suspension/HalfCar-v0", "sensor_lqg", 1e-5),
    ("gym_suspension/HalfCar-v0", "lqr", 1e-9),
    ("gym_suspension/HalfCar-v0", "full_information_discrete", 1e-9),
]
"""The laws' actions over one 60 m episode (road seed 5), recorded in
``tests/data/laws_before_state_lqg.npz`` (``actions0`` .. in this order) by the code
before the state LQG shared the sensor LQG's filter design (commit 157306a), with the
largest difference allowed, relative to the largest action. The code is the same; the
bits are not across CPUs: OpenBLAS's kernels round differently (Haswell against
Prescott moves the half car's sensor LQG by 4.8e-7 of its largest action, its filter's
Riccati design amplifying the rounding, and the others by at most 4.3e-12)."""


@pytest.mark.parametrize(("case", "env_id", "name", "tol"),
                         [(i, *case) for i, case in enumerate(BEFORE)])  # fmt: skip
def test_existing_laws_act_as_before(case: int, env_id: str, name: str, tol: float) -> None:
    spec = baseline_controllers()[name]
    env = gym.make(env_id, obs_mode=spec.obs_mode, road_length=60.0)
    policy = spec.build(env)
    obs, _ = env.reset(options={"road_seed": 5})
    actions = []
    for k in range(env.unwrapped.n_episode_steps):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        actions.append(action)
        obs, *_ = env.step(action)
    env.close()
    before = np.load(DATA / "laws_before_state_lqg.npz")[f"actions{case}"]
    np.testing.assert_allclose(actions, before, rtol=0, atol=tol * np.max(np.abs(before)))
