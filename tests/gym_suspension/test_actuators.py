"""Actuator lag for the vehicle family: the transform, its exact steps, its limits, the envs.

The augmented vehicle's exact steps must match solve_ivp of the continuous equations with
the lag written here independently; a very short lag must give the ideal actuator back; the
force state's step response must be ``1 - exp(-t / tau)``; the envs must pass both
checkers; the clairvoyant optimum with lag must not beat the ideal one; bad options must
be refused by name.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.integrate import solve_ivp
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gym_suspension  # noqa: F401  (registers the env ids)
from baselines.control import clairvoyant_optimum, vehicle_lqr
from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.discrete import VehicleModel, draw_track_phases, vehicle_inputs
from gym_suspension.road.random_phase import harmonic_amplitudes, harmonic_frequencies
from gym_suspension.vehicles import full_car, half_car, tracked_vehicle
from gym_suspension.vehicles.actuators import lag_state_name, with_actuator_lag

ROAD = dict(speed=15.0, road_length=60.0, n_harmonics=12, dt=0.01)
ENV_IDS = ("HalfCar-v0", "FullCar-v0", "TrackedVehicle-v0")


def road_of(seed: int, n_tracks: int):
    w = harmonic_frequencies(ROAD["speed"], ROAD["road_length"], ROAD["n_harmonics"])
    a = harmonic_amplitudes("paper", "E", ROAD["road_length"], ROAD["n_harmonics"])
    phases = draw_track_phases(np.random.default_rng(seed), n_tracks, w.size, coherent=False)
    return w, a, phases


# ----- the transform ----------------------------------------------------------------------
def test_transform_structure() -> None:
    v = half_car()
    lag = with_actuator_lag(v, 0.02)
    n, m = v.n_states, v.n_inputs
    assert lag.states == (*v.states, "force_front", "force_rear")
    assert lag.inputs == v.inputs and lag.outputs == v.outputs
    np.testing.assert_array_equal(lag.A[:n, n:], v.B)
    np.testing.assert_array_equal(lag.A[n:, n:], -np.eye(m) / 0.02)
    np.testing.assert_array_equal(lag.B[n:], np.eye(m) / 0.02)
    assert not np.any(lag.B[:n]) and not np.any(lag.A[n:, :n]) and not np.any(lag.Du)
    np.testing.assert_array_equal(lag.C, np.hstack([v.C, v.Du]))
    Ca, Da = lag.body_acc_at_actuators
    np.testing.assert_array_equal(Ca, np.hstack([v.body_acc_at_actuators[0],
                                                 v.body_acc_at_actuators[1]]))  # fmt: skip
    assert not np.any(Da) and not np.any(lag.tire.Tx[:, n:])
    # At rest on a road, the forces are zero and the vehicle is where the ideal one rests.
    r = np.array([0.03, -0.02])
    rest = lag.at_rest_on(r)
    np.testing.assert_allclose(rest[:n], v.at_rest_on(r), rtol=1e-12, atol=1e-15)
    assert not np.any(rest[n:])


@pytest.mark.parametrize("builder", [half_car, full_car])
def test_lag_steps_match_solve_ivp(builder) -> None:
    """Exact discrete steps against the continuous equations with the lag, delayed roads."""
    tau = 0.02
    vehicle = builder()
    lag = with_actuator_lag(vehicle, tau)
    n, m = vehicle.n_states, vehicle.n_inputs
    w, a, phases = road_of(3, vehicle.n_tracks)
    model = VehicleModel.build(lag, ROAD["dt"], CostWeights(), w, ROAD["speed"])
    assert np.any(model.delays)
    T = 100
    inputs = vehicle_inputs(model, a, phases, T)
    commands = np.random.default_rng(4).uniform(-800, 800, (T, m))
    z = np.zeros(n + m)
    zs = [z]
    for k in range(T):
        z = model.Ad @ z + model.Bd @ commands[k] + inputs.disturbance[k]
        zs.append(z)
    zs = np.array(zs)
    delays = model.delays

    def road(t: float) -> tuple[np.ndarray, np.ndarray]:
        angle = w[None, :] * (t - delays[:, None]) + phases[vehicle.tracks]
        return np.sin(angle) @ a, np.cos(angle) @ (a * w)

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        k = min(int(np.floor(t / ROAD["dt"] + 1e-9)), T - 1)
        x, f = z[:n], z[n:]
        r, p = road(t)
        dx = vehicle.A @ x + vehicle.B @ f + vehicle.E @ p + vehicle.Eh @ r
        df = (commands[k] - f) / tau
        return np.concatenate([dx, df])

    ref = [np.zeros(n + m)]
    for k in range(T):  # step by step: the command jumps at step boundaries
        sol = solve_ivp(rhs, (k * ROAD["dt"], (k + 1) * ROAD["dt"]), ref[-1], method="DOP853",
                        rtol=1e-12, atol=1e-14)  # fmt: skip
        ref.append(sol.y[:, -1])
    ref = np.array(ref)
    scale = np.max(np.abs(ref), axis=0)
    error = np.max(np.abs(zs - ref) / scale)
    assert error < 1e-8, error
    # The outputs see the physical force: C x + Du f (+ Dr r).
    r = inputs.height
    y_lag = zs[:-1] @ lag.C.T + r @ lag.Dr.T
    y_ref = ref[:-1, :n] @ vehicle.C.T + ref[:-1, n:] @ vehicle.Du.T + r @ vehicle.Dr.T
    np.testing.assert_allclose(y_lag, y_ref, rtol=0, atol=1e-8 * np.max(np.abs(y_ref)))


def test_force_step_response_is_exact() -> None:
    tau = 0.02
    lag = with_actuator_lag(half_car(), tau)
    n, m = lag.n_states - 2, 2
    w, _, _ = road_of(0, 1)
    model = VehicleModel.build(lag, ROAD["dt"], CostWeights(), w, ROAD["speed"])
    z = np.zeros(n + m)
    command = np.array([1.0, -250.0])
    for k in range(1, 31):
        z = model.Ad @ z + model.Bd @ command
        expected = command * (1.0 - math.exp(-k * ROAD["dt"] / tau))
        np.testing.assert_allclose(z[n:], expected, rtol=1e-12, atol=1e-15)


def test_short_lag_recovers_the_ideal_actuator() -> None:
    """tau = 1e-5 s << dt: the states follow the ideal ones; the force is the last command."""
    kwargs = dict(road_length=100.0)
    ideal = gym.make("gym_suspension/HalfCar-v0", **kwargs)
    lag = gym.make("gym_suspension/HalfCar-v0", actuator="lag", actuator_time_constant=1e-5,
                   **kwargs)  # fmt: skip
    ideal.reset(seed=11)
    lag.reset(seed=11)
    v = ideal.unwrapped.vehicle
    n = v.n_states
    T = ideal.unwrapped.n_episode_steps
    actions = np.random.default_rng(2).uniform(-1, 1, (T, v.n_inputs)).astype(np.float32)
    x_ideal, x_lag, y_ideal, y_lag, previous = [], [], [], [], np.zeros(v.n_inputs)
    for k in range(T):
        state_ideal, state_lag = ideal.unwrapped.state.copy(), lag.unwrapped.state.copy()
        _, _, _, _, info_i = ideal.step(actions[k])
        _, _, _, _, info_l = lag.step(actions[k])
        assert np.array_equal(info_i["force"], info_l["force_command"])  # the command applied
        # The lag's outputs at a step start see the force there, the previous command: the
        # ideal vehicle's outputs at its state with that force.
        r = np.asarray(info_i["road_height"])
        y_ideal.append(v.C @ state_ideal + v.Du @ previous + v.Dr @ r)
        y_lag.append([info_l[name] for name in v.outputs])
        np.testing.assert_allclose(state_lag[n:], previous, rtol=1e-9, atol=1e-9)
        x_ideal.append(state_ideal)
        x_lag.append(state_lag[:n])
        previous = np.asarray(info_i["force"], dtype=float)
    x_ideal, x_lag = np.array(x_ideal), np.array(x_lag)
    y_ideal, y_lag = np.array(y_ideal), np.array(y_lag)
    state_error = np.max(np.abs(x_lag - x_ideal) / np.max(np.abs(x_ideal), axis=0))
    output_error = np.max(np.abs(y_lag - y_ideal) / np.max(np.abs(y_ideal), axis=0))
    assert state_error < 5e-3, state_error
    assert output_error < 5e-3, output_error


# ----- the envs and the baselines ---------------------------------------------------------
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_lag_envs_pass_both_checkers(env_id: str) -> None:
    env = gym.make(f"gym_suspension/{env_id}", actuator="lag", road_length=100.0)
    unwrapped = env.unwrapped
    assert unwrapped.vehicle.states[-1] == lag_state_name(unwrapped.vehicle.inputs[-1])
    assert np.all(np.isfinite(unwrapped.config.vehicle_rms["states"]))
    check_env(unwrapped, skip_render_check=True)
    sb3_check_env(unwrapped)


@pytest.mark.parametrize("mode", ["sensors", "preview", "full"])
def test_lag_half_car_passes_the_checker_in_every_obs_mode(mode: str) -> None:
    env = gym.make("gym_suspension/HalfCar-v0", actuator="lag", obs_mode=mode, road_length=60.0)
    check_env(env.unwrapped, skip_render_check=True)


def test_vector_env_with_lag_matches_the_single_env() -> None:
    from gym_suspension.envs.env import VehicleEnv
    from gym_suspension.envs.vector import HalfCarVectorEnv

    vector = HalfCarVectorEnv(num_envs=2, actuator="lag", road_length=60.0)
    single = VehicleEnv(actuator="lag", road_length=60.0)
    obs, _ = vector.reset(seed=1)
    single_obs, _ = single.reset(seed=1)
    np.testing.assert_allclose(obs[0], single_obs, rtol=1e-6, atol=1e-6)
    actions = np.random.default_rng(0).uniform(-1, 1, (50, 2, 2)).astype(np.float32)
    for action in actions:
        obs, reward, _, _, _ = vector.step(action)
        single_obs, single_reward, _, _, _ = single.step(action[0])
        np.testing.assert_allclose(obs[0], single_obs, rtol=1e-5, atol=1e-5)
        assert reward[0] == pytest.approx(single_reward, rel=1e-9)
    assert single.vehicle.states[-2:] == ("force_front", "force_rear")


def test_clairvoyant_with_lag_is_not_better_and_lqr_is_stable() -> None:
    ideal = gym.make("gym_suspension/HalfCar-v0", road_length=100.0).unwrapped
    lag = gym.make("gym_suspension/HalfCar-v0", road_length=100.0, actuator="lag").unwrapped
    n = ideal.vehicle.n_states
    for seed in (3, 4):
        ideal.reset(seed=seed)
        lag.reset(seed=seed)
        np.testing.assert_allclose(lag.state[:n], ideal.state, rtol=1e-10, atol=1e-14)
        assert not np.any(lag.state[n:])
        T = ideal.n_episode_steps
        j = [clairvoyant_optimum(e.model, e.episode_inputs.disturbance[:T],
                                 e.episode_inputs.height[:T], e.state).total_cost
             for e in (ideal, lag)]  # fmt: skip
        np.testing.assert_allclose(lag.episode_inputs.height, ideal.episode_inputs.height)
        assert j[1] >= j[0] > 0.0, j
    design = vehicle_lqr(lag.model)
    assert np.max(np.abs(design.poles)) < 1.0
    assert np.max(np.abs(np.linalg.eigvals(lag.model.Ad - lag.model.Bd @ design.K))) < 1.0


# ----- the options' checks ----------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"actuator": "lag", "actuator_time_constant": 0.0}, r"actuator_time_constant must "
         r"be a finite number > 0 \(s\), got 0.0"),
        ({"actuator": "lag", "actuator_time_constant": -0.01}, r"> 0 \(s\), got -0.01"),
        ({"actuator": "lag", "actuator_time_constant": float("inf")}, r"finite.*got inf"),
        ({"actuator": "lag", "actuator_time_constant": float("nan")}, r"finite.*got nan"),
        ({"actuator": "lag", "actuator_time_constant": "fast"}, r"finite.*got 'fast'"),
        ({"actuator": "hydraulic"},
         r"actuator must be one of \('ideal', 'lag', 'semi_active'\), got 'hydraulic'"),
        ({"actuator_time_constant": 0.02}, r"actuator_time_constant is an option of "
         r"actuator='lag'.*got actuator_time_constant=0.02 with actuator='ideal'"),
    ],
)  # fmt: skip
def test_bad_actuator_options_are_refused(kwargs, message) -> None:
    for vehicle in ("half", "tracked"):
        with pytest.raises(ValueError, match=message):
            make_vehicle_config(kwargs, "X.__init__", vehicle)


def test_transform_refuses_bad_time_constants() -> None:
    with pytest.raises(ValueError, match=r"actuator_time_constant must be a finite number"):
        with_actuator_lag(tracked_vehicle(), 0.0)
    config = make_vehicle_config({"actuator": "lag"}, "X.__init__", "half")
    assert config.actuator_time_constant == 0.02
    assert make_vehicle_config({}, "X.__init__", "half").actuator_time_constant is None
