"""The half car, full car and tracked vehicle envs: ids, spaces, checkers, vector twin."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gym_suspension
from gym_suspension.envs.vector import VehicleVectorEnv

IDS = list(gym_suspension.VEHICLE_ENV_IDS.values())
ABSOLUTE_IDS = [i for i in IDS if i != gym_suspension.VEHICLE_ENV_IDS["quarter"]]
"""The vehicles whose states are displacements from rest (the quarter car's are deflections)."""
MODES = ["state", "preview", "full", "sensors"]
SHORT = {"road_length": 30.0}  # 150 steps


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", MODES)
def test_every_vehicle_passes_both_checkers_in_every_mode(env_id: str, mode: str) -> None:
    env = gym.make(env_id, obs_mode=mode, **SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    m = env.unwrapped.vehicle.n_inputs
    assert env.action_space.shape == (m,)


@pytest.mark.parametrize("env_id", IDS)
def test_make_without_import_and_spec_length(env_id: str) -> None:
    env = gym.make(f"gym_suspension:{env_id}")
    assert env.spec.max_episode_steps == env.unwrapped.n_episode_steps == 2000
    assert not isinstance(env, gym.wrappers.TimeLimit)


@pytest.mark.parametrize("env_id", IDS)
def test_info_names_every_output_and_contact(env_id: str) -> None:
    env = gym.make(env_id, **SHORT)
    env.reset(seed=1)
    v = env.unwrapped.vehicle
    _, reward, terminated, truncated, info = env.step(np.full(v.n_inputs, 0.3, np.float32))
    for name in v.outputs:
        assert isinstance(info[name], float)
    assert info["force"].shape == (v.n_inputs,)
    np.testing.assert_allclose(info["force"], 0.3 * env.unwrapped.config.max_forces, rtol=1e-6)
    assert info["road_height"].shape == info["road_velocity"].shape == (v.n_contacts,)
    assert reward == pytest.approx(-10.0 * info["cost"])
    assert not terminated and not truncated
    # The cost is the weighted outputs plus the force term.
    y = np.array([info[name] for name in v.outputs])
    W = env.unwrapped.model.W
    assert info["cost"] == pytest.approx(W @ y**2 + 1e-6 * np.sum(info["force"] ** 2), rel=1e-12)


@pytest.mark.parametrize("env_id", IDS)
def test_episode_truncates_at_the_end_of_the_road(env_id: str) -> None:
    env = gym.make(env_id, **SHORT)
    env.reset(seed=2)
    zero = np.zeros(env.action_space.shape, np.float32)
    for k in range(150):
        *_, truncated, _ = env.step(zero)
        assert truncated == (k == 149)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(zero)


def test_the_rear_wheel_rides_the_front_road_later() -> None:
    env = gym.make("gym_suspension/HalfCar-v0")
    env.reset(seed=3)
    v, c = env.unwrapped.vehicle, env.unwrapped.config
    inputs = env.unwrapped.episode_inputs
    lag = v.contacts[1].offset / c.speed / c.dt  # the wheelbase in steps
    road = env.unwrapped.road.track(0)
    t = np.arange(400) * c.dt
    np.testing.assert_allclose(inputs.height[:400, 0], road.height(t), atol=1e-12)
    np.testing.assert_allclose(inputs.height[:400, 1], road.height(t - lag * c.dt), atol=1e-12)


def test_full_car_tracks_are_independent_unless_coherent() -> None:
    env = gym.make("gym_suspension/FullCar-v0")
    env.reset(seed=4)
    h, road = env.unwrapped.episode_inputs.height, env.unwrapped.road
    assert road.n_tracks == 2 and not np.any(road.phases[0] == road.phases[1])
    t = np.arange(200) * env.unwrapped.config.dt
    np.testing.assert_allclose(h[:200, 0], road.track(0).height(t), atol=1e-12)  # front left
    np.testing.assert_allclose(h[:200, 1], road.track(1).height(t), atol=1e-12)  # front right
    same = gym.make("gym_suspension/FullCar-v0", track_coherence=1.0)
    same.reset(seed=4)
    h = same.unwrapped.episode_inputs.height
    np.testing.assert_array_equal(h[:, 0], h[:, 1])


@pytest.mark.parametrize(
    ("env_id", "kwargs", "error", "match"),
    [
        ("gym_suspension/HalfCar-v0", {"track_coherence": 1.0}, ValueError, "two-track"),
        ("gym_suspension/FullCar-v0", {"track_coherence": 0.5}, ValueError, "track_coherence"),
        ("gym_suspension/HalfCar-v0", {"frameskip": 4}, TypeError, "unexpected keyword argument"),
        ("gym_suspension/HalfCar-v0", {"params": object()}, TypeError, "HalfCarParams"),
        ("gym_suspension/TrackedVehicle-v0", {"max_force": (1.0, 2.0)}, ValueError, "one per"),
        ("gym_suspension/FullCar-v0", {"param_ranges": {"ms": (1, 2)}}, ValueError, "quarter"),
    ],
)
def test_bad_options_are_refused_clearly(env_id, kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        gym.make(env_id, **kwargs)


def test_unknown_render_mode_is_refused() -> None:
    from gym_suspension.envs.env import HalfCarEnv

    # The vehicles render (tests/gym_suspension/test_vehicle_render.py); other modes are refused.
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        HalfCarEnv(render_mode="ascii")  # gym.make warns first (an error under pytest)


def test_bad_actions_and_reset_options_are_refused() -> None:
    env = gym.make("gym_suspension/HalfCar-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="x0 must be 8 finite"):
        env.reset(options={"x0": np.zeros(4)})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"speed": 3})


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", MODES)
def test_one_vehicle_vector_env_reproduces_the_single_env(env_id: str, mode: str) -> None:
    single = gym.make(env_id, obs_mode=mode, **SHORT)
    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point",
                        obs_mode=mode, **SHORT)  # fmt: skip
    a, _ = single.reset(seed=9)
    b, _ = venv.reset(seed=9)
    np.testing.assert_allclose(b[0], a, rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(60):
        action = rng.uniform(-1, 1, single.action_space.shape).astype(np.float32)
        a, ra, *_, ia = single.step(action)
        b, rb, *_, ib = venv.step(action[None])
        np.testing.assert_allclose(b[0], a, rtol=1e-5, atol=1e-5)
        assert rb[0] == pytest.approx(ra, rel=1e-10)
        acc = single.unwrapped.vehicle.outputs[0]  # the vertical body acceleration
        assert ib[acc][0] == pytest.approx(ia[acc], rel=1e-10, abs=1e-14)


def test_vector_env_autoresets_next_step_and_same_step() -> None:
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        venv = gym.make_vec("gym_suspension/HalfCar-v0", num_envs=3,
                            vectorization_mode="vector_entry_point", autoreset_mode=mode,
                            road_length=2.0)  # 10 steps  # fmt: skip
        venv.reset(seed=0)
        zero = np.zeros((3, 2), np.float32)
        for _ in range(9):
            _, _, _, truncated, info = venv.step(zero)
            assert not truncated.any()
        obs, _, _, truncated, info = venv.step(zero)
        assert truncated.all()
        if mode is AutoresetMode.SAME_STEP:
            assert info["_final_obs"].all() and info["final_obs"][0].shape == (10,)  # x, r
            assert venv.unwrapped.step_index.tolist() == [0, 0, 0]
        else:
            _, reward, _, truncated, info = venv.step(zero)  # the reset step
            assert (reward == 0).all() and not truncated.any()
            assert info["time"].tolist() == [0.0, 0.0, 0.0]
        assert isinstance(venv.unwrapped, VehicleVectorEnv)


@pytest.mark.parametrize("env_id", ABSOLUTE_IDS)
def test_state_observation_holds_the_road_under_the_contacts(env_id: str) -> None:
    """In absolute coordinates the state alone does not say where the road is."""
    env = gym.make(env_id, **SHORT)
    obs, _ = env.reset(seed=6)
    u = env.unwrapped
    n, q, rms = u.vehicle.n_states, u.vehicle.n_contacts, u.config.road_rms
    assert obs.shape == (n + q,) == env.observation_space.shape
    np.testing.assert_allclose(obs[n:], u.episode_inputs.height[0] / rms, rtol=1e-6)
    obs, *_, info = env.step(np.zeros(u.vehicle.n_inputs, np.float32))
    np.testing.assert_allclose(obs[n:], u.episode_inputs.height[1] / rms, rtol=1e-6)
    np.testing.assert_allclose(info["road_height"], u.episode_inputs.height[0])


@pytest.mark.parametrize("env_id", IDS)
def test_episodes_start_at_rest_on_the_road(env_id: str) -> None:
    env = gym.make(env_id, **SHORT)
    env.reset(seed=7)
    u = env.unwrapped
    v, x0, r0 = u.vehicle, u.state, u.episode_inputs.height[0]
    # Balanced springs and zero velocities over the road heights at t = 0.
    np.testing.assert_allclose(v.A @ x0 + v.Eh @ r0, 0.0, atol=1e-9 * np.max(np.abs(v.Eh @ r0)))
    np.testing.assert_allclose(x0[v.n_states // 2 :], 0.0, atol=1e-15)
    if v.n_contacts == 2:  # two contacts fit a plane: every spring at its static length
        y0 = v.C @ x0 + v.Dr @ r0
        np.testing.assert_allclose(y0[v.outputs_of_kind("tire_defl")], 0.0, atol=1e-14)
        np.testing.assert_allclose(y0[v.outputs_of_kind("susp_defl")], 0.0, atol=1e-14)
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    venv.reset(seed=7)
    np.testing.assert_allclose(venv.unwrapped.state[0], x0, rtol=1e-12, atol=1e-15)


def test_identical_tracks_keep_the_roll_observation_in_its_independent_tracks_unit() -> None:
    coherent = gym.make("gym_suspension/FullCar-v0", track_coherence=1.0).unwrapped
    independent = gym.make("gym_suspension/FullCar-v0").unwrapped
    units, free = coherent.config.vehicle_rms["states"], independent.config.vehicle_rms["states"]
    roll = [i for i, name in enumerate(coherent.vehicle.states) if "roll" in name]
    assert roll and np.array_equal(units[roll], free[roll])  # not the 1e-17 of no excitation
    assert np.all(units > 1e-6 * free)
    coherent.reset(seed=0)
    for _ in range(100):  # rolling the body with the actuators: an O(1) observation
        obs, *_ = coherent.step(np.array([1.0, -1.0, 1.0, -1.0], dtype=np.float32))
    assert np.all(np.abs(obs) < 100.0)
