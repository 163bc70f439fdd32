"""With actuator lag, ``info["force"]`` is the force applied.

The lag's force ``f`` follows the command with ``df/dt = (c - f) / tau``; from rest under
a constant command ``c`` it is ``c (1 - exp(-t / tau))``. Every info entry describes the
start of the step, so ``info["force"]`` is ``f`` at the step's start (the actuator state
there) and the command gets its own key, ``force_command``. Checked on every path: the
compiled single step, the numpy single step, the compiled vector step (its common step
and its general one) and the numpy vector step, which stay equal bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension
from gym_suspension.envs import vector as vehicle_vector
from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv
from gym_suspension.physics import kernel as vehicle_kernel
from gym_suspension.vehicles.actuators import lag_state_name

IDS = [gym_suspension.ENV_ID, *gym_suspension.VEHICLE_ENV_IDS.values()]
TAU = 0.05
LAG = {"actuator": "lag", "actuator_time_constant": TAU, "road_length": 20.0}  # 100 steps
STEPS = 12
needs_compiled = pytest.mark.skipif(
    vehicle_kernel.compiled is None, reason="the compiled extension was not built"
)


def closed_form(command: np.ndarray, k: int, dt: float) -> np.ndarray:
    """The lag's force at t = k dt from rest under a constant ``command``."""
    return command * (1.0 - math.exp(-k * dt / TAU))


def single_env(env_id: str, compiled: bool, monkeypatch: pytest.MonkeyPatch,
               **kwargs: Any) -> Any:  # fmt: skip
    if not compiled:
        monkeypatch.setattr(vehicle_kernel, "compiled", None)
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0, options={"x0": np.zeros(env.unwrapped.vehicle.n_states)})
    # The compiled ScalarStep, or the numpy PythonScalarStep (the quarter car's wrapped).
    assert (type(env.unwrapped._kernel).__name__ == "ScalarStep") == compiled
    return env


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("compiled", [pytest.param(True, marks=needs_compiled), False])
def test_single_env_reports_the_applied_force(env_id: str, compiled: bool,
                                              monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    env = single_env(env_id, compiled, monkeypatch, **LAG)
    u = env.unwrapped
    m, dt = u.vehicle.n_inputs, u.dt
    action = np.full(m, 0.5, np.float32)
    action[-1] = 1.7  # clipped to 1
    command = np.clip(action.astype(float), -1.0, 1.0) * u.max_forces
    for k in range(STEPS):
        applied = u.state[-m:]
        _, _, _, _, info = env.step(action)
        force, sent = np.atleast_1d(info["force"]), np.atleast_1d(info["force_command"])
        np.testing.assert_array_equal(force, applied)  # the actuator state at the step start
        np.testing.assert_allclose(force, closed_form(command, k, dt), rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(sent, command)
    np.testing.assert_allclose(u.state[-m:], closed_form(command, STEPS, dt), rtol=1e-12)
    assert list(info)[2:4] == ["force", "force_command"]
    scalar = env_id == gym_suspension.ENV_ID  # v0's scalar info keys
    assert isinstance(info["force"], float) == isinstance(info["force_command"], float) == scalar


def test_the_actuator_state_is_named_actuator_force() -> None:
    env = gym.make(gym_suspension.ENV_ID, **LAG)
    assert env.unwrapped.vehicle.states[-1] == "actuator_force"
    half = gym.make("gym_suspension/HalfCar-v0", **LAG).unwrapped.vehicle
    assert half.states[-2:] == ("force_front", "force_rear")
    assert lag_state_name("front") == "force_front" and lag_state_name("force") == "actuator_force"


def test_issue_17_example() -> None:
    """Action 0.5 of 2000 N, tau = 0.05 s: 0 N at t = 0, 632 N at t = tau (5 steps)."""
    env = gym.make(gym_suspension.ENV_ID, **LAG)
    env.reset(seed=0)
    forces = [env.step(np.array([0.5], np.float32))[4]["force"] for _ in range(6)]
    assert forces[0] == 0.0 and forces[5] == pytest.approx(1000.0 * (1.0 - math.exp(-1.0)))
    assert round(forces[5]) == 632


def rollout(env: Any, actions: np.ndarray) -> list[dict[str, Any]]:
    return [env.step(a)[4] for a in actions]


def compare_rollouts(a: list[dict[str, Any]], b: list[dict[str, Any]], rtol: float) -> None:
    """The same keys in the same order, values within ``rtol`` (0: bit for bit)."""
    for info_a, info_b in zip(a, b, strict=True):
        assert list(info_a) == list(info_b)
        for key in info_a:
            np.testing.assert_allclose(info_a[key], info_b[key], rtol=rtol,
                                       atol=1e-14 if rtol else 0.0, err_msg=key)  # fmt: skip


def random_actions(shape: tuple[int, ...], seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.3, 1.3, (STEPS, *shape)).astype(np.float32)


@needs_compiled
@pytest.mark.parametrize("env_id", IDS)
def test_compiled_and_numpy_single_steps_agree(
    env_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """To rounding, as tests/gym_suspension/test_vehicle_kernel.py holds every other configuration
    (the numpy step sums its matrix products in another order).
    """
    fast = single_env(env_id, True, monkeypatch, **LAG)
    slow = single_env(env_id, False, monkeypatch, **LAG)
    actions = random_actions(fast.action_space.shape, 3)
    compare_rollouts(rollout(fast, actions), rollout(slow, actions), rtol=1e-11)


@needs_compiled
@pytest.mark.parametrize("env_id", IDS)
def test_single_and_one_vehicle_vector_env_agree_bit_for_bit(env_id: str) -> None:
    """The compiled single step and the compiled vector step (its common step)."""
    single = gym.make(env_id, **LAG)
    single.reset(seed=5)
    if env_id == gym_suspension.ENV_ID:
        vector: Any = vehicle_vector.QuarterCarVectorEnv(1, **LAG)
    else:
        vector = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **LAG)
    vector.reset(seed=5)
    actions = random_actions(single.action_space.shape, 6)
    expected = [{key: np.atleast_1d(value) for key, value in info.items()}
                for info in rollout(single, actions)]  # fmt: skip
    got = [{key: np.asarray(value)[0] for key, value in info.items()}
           for info in rollout(vector, actions[:, None])]  # fmt: skip
    compare_rollouts(got, expected, rtol=0.0)


def vector_env(env_id: str, num_envs: int, **kwargs: Any) -> Any:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                       **{**LAG, **kwargs})  # fmt: skip
    env.reset(seed=0, options={"x0": np.zeros(env.unwrapped.vehicle.n_states)})
    return env


def general_step(env: Any) -> None:
    """Make the family vector env's next step take its general path (the one of the step
    after an autoreset) instead of the compiled common step: an empty pending reset."""
    env.unwrapped._pending = np.zeros(0, dtype=np.intp)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("path", ["compiled", "compiled_general", "numpy"])
def test_vector_env_reports_the_applied_force(env_id: str, path: str,
                                              monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    if path != "numpy" and vehicle_kernel.compiled is None:
        pytest.skip("the compiled extension was not built")
    if path == "numpy":
        monkeypatch.setattr(vehicle_vector, "compiled", None)
        monkeypatch.setattr("gym_suspension.envs.quarter_vector.compiled", None)
    env = vector_env(env_id, 3)
    if path == "compiled_general" and isinstance(env.unwrapped, QuarterCarVectorEnv):
        # One compiled path there: the family's quarter vector env has both.
        env = vehicle_vector.QuarterCarVectorEnv(3, **LAG)
        env.reset(seed=0, options={"x0": np.zeros(env.vehicle.n_states)})
    u = env.unwrapped
    m, dt = u.single_action_space.shape[0], u.config.dt
    actions = np.linspace(-0.9, 1.4, 3 * m).reshape(3, m).astype(np.float32)
    command = np.clip(actions.astype(float), -1.0, 1.0) * u.config.max_forces
    for k in range(STEPS):
        if path == "compiled_general":
            general_step(env)
        applied = u._X[-m:].T.copy()
        _, _, _, _, info = env.step(actions)
        force = np.asarray(info["force"]).reshape(3, m)
        np.testing.assert_array_equal(force, applied)
        np.testing.assert_allclose(force, closed_form(command, k, dt), rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(np.asarray(info["force_command"]).reshape(3, m), command)


@needs_compiled
@pytest.mark.parametrize("env_id", IDS)
def test_compiled_and_numpy_vector_steps_agree(
    env_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    fast = vector_env(env_id, 5)
    monkeypatch.setattr(vehicle_vector, "compiled", None)
    monkeypatch.setattr("gym_suspension.envs.quarter_vector.compiled", None)
    slow = vector_env(env_id, 5)
    assert slow.unwrapped._batch is None
    actions = random_actions(fast.action_space.shape, 4)
    compare_rollouts(rollout(fast, actions), rollout(slow, actions), rtol=1e-11)


@pytest.mark.parametrize("env_id", IDS)
def test_ideal_actuator_info_is_unchanged(env_id: str) -> None:
    """The ideal actuator applies its command: ``force`` as before, no ``force_command``."""
    single = gym.make(env_id, road_length=20.0)
    single.reset(seed=0)
    vector = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                          road_length=20.0)  # fmt: skip
    vector.reset(seed=0)
    m = single.action_space.shape[0]
    action = np.full(m, 1.5, np.float32)
    _, _, _, _, info = single.step(action)
    np.testing.assert_array_equal(np.atleast_1d(info["force"]), single.unwrapped.config.max_forces)
    assert "force_command" not in info
    _, _, _, _, info = vector.step(np.stack([action, -action]))
    forces = np.asarray(info["force"]).reshape(2, m)
    limits = single.unwrapped.config.max_forces
    np.testing.assert_array_equal(forces, np.stack([limits, -limits]))
    assert "force_command" not in info
