"""The quarter car's compiled step (the family's ``physics/_kernel.c``) against the numpy
reference step (:func:`gym_suspension.physics.step.vehicle_step`) and the exact affine map.

The quarter car has one step of each kind, shared with every vehicle of the family; these
tests hold its v1 behaviour (scalar info keys, clipping, errors) on both.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.error import ResetNeeded

from gym_suspension import QuarterCarEnv
from gym_suspension.physics.kernel import PythonScalarStep, compiled, make_scalar_step

pytestmark = pytest.mark.skipif(compiled is None, reason="C extension not built")


def _pair(env: QuarterCarEnv, x0):
    """The env's episode, stepped by the compiled and the numpy reference step."""
    u = env.unwrapped
    observe = None if u.config.obs_mode == "state" else u._observe
    args = (u.vehicle_model, u.config, u.episode_inputs, observe)
    fast = make_scalar_step(*args, scalar_info=True)
    slow = make_scalar_step(*args, use_compiled=False, scalar_info=True)
    for step in (fast, slow):
        step.set_state(np.asarray(x0, dtype=float), 0, np.zeros(1))
    return fast, slow


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"road_standard": "iso8608", "road_class": "H", "speed": 40.0, "max_force": 5000.0},
        {"rattle_space": 0.005, "terminate_on_bump_stop": True},
        {"param_ranges": {"ms": (800.0, 1200.0), "bt": (0.0, 50.0)}},
    ],
)
def test_compiled_and_numpy_steps_agree_over_an_episode(kwargs) -> None:
    env = QuarterCarEnv(**kwargs)
    env.reset(seed=3)
    fast, slow = _pair(env, [0.01, -0.002, 0.1, -0.3])
    rng = np.random.default_rng(0)
    steps = 0
    for _ in range(env.n_episode_steps):
        # Beyond [-1, 1] half of the time: clipping must agree too.
        action = rng.uniform(-2.0, 2.0, size=1).astype(np.float32)
        a = fast(action)
        b = slow(action)
        np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-6)
        assert a[1] == pytest.approx(b[1], rel=1e-12) and a[2:4] == b[2:4]
        assert a[4].keys() == b[4].keys()
        for key, value in a[4].items():
            assert type(value) is type(b[4][key]), key  # floats and bools, as v1
            assert value == pytest.approx(b[4][key], rel=1e-11, abs=1e-14), key
        xa, ka, ua = fast.get_state()
        xb, kb, ub = slow.get_state()
        np.testing.assert_allclose(xa, xb, rtol=1e-11, atol=1e-15)
        assert ka == kb and np.array_equal(ua, ub)
        steps += 1
        if a[3]:
            break
    assert steps == env.n_episode_steps


def test_compiled_step_equals_the_exact_affine_map() -> None:
    """``x_{k+1} = Ad x_k + Bd u_k + d_k`` with v1's matrices (``DiscreteModel``)."""
    env = QuarterCarEnv()
    env.reset(seed=1)
    fast, _ = _pair(env, np.zeros(4))
    m = env.unwrapped.model
    x = np.zeros(4)
    d = env.unwrapped.episode_inputs.disturbance
    for k, a in enumerate(np.linspace(-1.5, 1.5, 50)):
        _, _, _, _, info = fast(np.array([a], dtype=np.float32))
        u = float(np.clip(np.float32(a), -1.0, 1.0)) * env.unwrapped.max_force
        assert info["force"] == u
        x = m.Ad @ x + m.Bd * u + d[k]
        np.testing.assert_allclose(fast.get_state()[0], x, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("obs_mode", ["preview", "full", "sensors"])
def test_compiled_step_calls_observe_in_other_modes(obs_mode: str) -> None:
    env = QuarterCarEnv(obs_mode=obs_mode)
    obs0, _ = env.reset(seed=2)
    action = np.array([0.3], dtype=np.float32)
    obs, *_ = env.step(action)
    assert obs.shape == obs0.shape and env.observation_space.contains(obs)


def test_compiled_step_errors_and_inputs() -> None:
    env = QuarterCarEnv(road_length=1.2)  # 6 steps
    env.reset(seed=0)
    fast, slow = _pair(env, np.zeros(4))
    assert isinstance(env.unwrapped._kernel.get_state.__self__, compiled.ScalarStep)
    for step in (fast, slow):
        with pytest.raises(ValueError, match="finite"):
            step(np.array([np.nan], dtype=np.float32))
        with pytest.raises(ValueError, match="shape"):
            step(np.zeros(2, dtype=np.float32))
        with pytest.raises(TypeError, match="number array"):
            step("0.5")
        for action in ([0.5], (0.5,), 0.5, np.array([0.5]), np.array(0.5), np.array([1], int)):
            step(action)
        with pytest.raises(ResetNeeded, match="call reset"):
            step(np.zeros(1, dtype=np.float32))
        with pytest.raises(ValueError, match="step index must be in"):
            step.set_state(np.zeros(4), 99, np.zeros(1))
    # Two implementations of the same sums, in different orders: equal to rounding.
    np.testing.assert_allclose(fast.get_state()[0], slow.get_state()[0], rtol=1e-13, atol=1e-17)


def test_numpy_step_serves_without_the_compiled_one(monkeypatch) -> None:
    from gym_suspension.physics import kernel as vehicle_kernel

    monkeypatch.setattr(vehicle_kernel, "compiled", None)
    env = QuarterCarEnv()
    env.reset(seed=0)
    assert isinstance(env.unwrapped._kernel.get_state.__self__, PythonScalarStep)
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    assert type(info["force"]) is float and info["force"] == 0.5 * env.unwrapped.max_force


def test_scalar_info_needs_one_actuator_and_one_contact() -> None:
    import gymnasium as gym

    env = gym.make("gym_suspension/HalfCar-v0", road_length=2.0)
    env.reset(seed=0)
    u = env.unwrapped
    with pytest.raises(ValueError, match="one actuator and one contact"):
        make_scalar_step(u.vehicle_model, u.config, u.episode_inputs, None, scalar_info=True)


def test_observations_returned_earlier_do_not_change() -> None:
    env = QuarterCarEnv()
    env.reset(seed=0)
    first, *_ = env.step(np.array([1.0], dtype=np.float32))
    kept = first.copy()
    for _ in range(10):
        env.step(np.array([-1.0], dtype=np.float32))
    np.testing.assert_array_equal(first, kept)


@pytest.mark.parametrize("autoreset", ["NextStep", "SameStep"])
def test_compiled_vector_step_equals_the_numpy_step(autoreset: str) -> None:
    """The vector env's compiled path (BatchStep) against its numpy path (vehicle_step)."""
    from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv

    kwargs = {"road_length": 40.0, "autoreset_mode": autoreset, "rattle_space": 0.01}
    fast = QuarterCarVectorEnv(num_envs=130, **kwargs)  # more than two blocks of 64 cars
    slow = QuarterCarVectorEnv(num_envs=130, **kwargs)
    slow._batch = None
    assert fast._batch is not None
    rng = np.random.default_rng(0)
    a, _ = fast.reset(seed=5, options={"x0": [0.02, 0.0, -0.1, 0.3]})
    b, _ = slow.reset(seed=5, options={"x0": [0.02, 0.0, -0.1, 0.3]})
    np.testing.assert_array_equal(a, b)
    for _ in range(2 * fast.n_episode_steps + 3):  # through two autoresets
        actions = rng.uniform(-1.5, 1.5, size=(130, 1)).astype(np.float32)
        ra, rb = fast.step(actions), slow.step(actions)
        np.testing.assert_allclose(ra[0], rb[0], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(ra[1], rb[1], rtol=1e-12, atol=1e-15)
        for flags_a, flags_b in zip(ra[2:4], rb[2:4], strict=True):
            np.testing.assert_array_equal(flags_a, flags_b)
        assert ra[4].keys() == rb[4].keys()
        for key in ra[4]:
            if key.startswith("_") or key in ("final_obs", "final_info"):
                continue
            if ra[4][key].dtype == bool:
                # |x1| > r on states equal to rounding may differ at the threshold's edge.
                assert np.mean(ra[4][key] != rb[4][key]) < 0.01, key
            else:
                np.testing.assert_allclose(ra[4][key], rb[4][key], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fast.state, slow.state, rtol=1e-12, atol=1e-15)


def test_compiled_vector_step_rejects_bad_actions_before_changing_state() -> None:
    from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv

    env = QuarterCarVectorEnv(num_envs=3)
    env.reset(seed=0)
    before = env.state.copy()
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.1], [np.nan], [0.2]], dtype=np.float32))
    np.testing.assert_array_equal(env.state, before)
    env.step(np.array([[0.1], [0.3], [0.2]]))  # float64 actions take the compiled path too
    env.step(np.array([[0.1], [0.3], [0.2]], dtype=np.float16))  # converted for the kernel
    assert env.step_index.tolist() == [2, 2, 2]
