"""The compiled vehicle step against the numpy reference step, and single against vector."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension
from gym_suspension.envs.vector import FullCarVectorEnv, VehicleVectorEnv
from gym_suspension.physics import kernel as vehicle_kernel
from gym_suspension.physics.discrete import VehicleInputs

IDS = list(gym_suspension.VEHICLE_ENV_IDS.values())
SHORT = {"road_length": 20.0}  # 100 steps

pytestmark = pytest.mark.skipif(
    vehicle_kernel.compiled is None, reason="the compiled extension was not built"
)


def compare_infos(a: dict, b: dict, rtol: float) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_allclose(a[key], b[key], rtol=rtol, atol=1e-14, err_msg=key)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ["state", "sensors"])
def test_compiled_step_equals_the_numpy_reference(env_id: str, mode: str, monkeypatch) -> None:
    fast = gym.make(env_id, obs_mode=mode, **SHORT)
    fast.reset(seed=3, options={"road_seed": 11})
    assert isinstance(fast.unwrapped._kernel, vehicle_kernel.compiled.ScalarStep)
    monkeypatch.setattr(vehicle_kernel, "compiled", None)
    slow = gym.make(env_id, obs_mode=mode, **SHORT)
    slow.reset(seed=3, options={"road_seed": 11})
    assert isinstance(slow.unwrapped._kernel, vehicle_kernel.PythonScalarStep)
    rng = np.random.default_rng(0)
    for _ in range(100):
        action = rng.uniform(-1.5, 1.5, fast.action_space.shape).astype(np.float32)
        a, ra, ta, tra, ia = fast.step(action)
        b, rb, tb, trb, ib = slow.step(action)
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        assert ra == pytest.approx(rb, rel=1e-12) and (ta, tra) == (tb, trb)
        compare_infos(ia, ib, rtol=1e-11)
    assert tra and trb
    np.testing.assert_allclose(fast.unwrapped.state, slow.unwrapped.state, rtol=1e-11, atol=1e-15)


@pytest.mark.parametrize("env_id", IDS)
def test_single_and_one_vehicle_vector_env_agree_bit_for_bit(env_id: str) -> None:
    single = gym.make(env_id, **SHORT)
    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **SHORT)
    a, _ = single.reset(seed=5)
    b, _ = venv.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(99):
        action = rng.uniform(-1, 1, single.action_space.shape).astype(np.float32)
        a, ra, *_, ia = single.step(action)
        b, rb, *_, ib = venv.step(action[None])
        assert np.array_equal(a, b[0]) and ra == rb[0]
        assert ia["cost"] == ib["cost"][0] and np.array_equal(ia["force"], ib["force"][0])
    assert np.array_equal(single.unwrapped.state, venv.unwrapped.state[0])


@pytest.mark.parametrize("env_id", IDS)
def test_compiled_vector_step_equals_its_numpy_path(env_id: str) -> None:
    fast = gym.make_vec(env_id, num_envs=37, vectorization_mode="vector_entry_point", **SHORT)
    slow = gym.make_vec(env_id, num_envs=37, vectorization_mode="vector_entry_point", **SHORT)
    slow.unwrapped._batch = None
    fast.reset(seed=2)
    slow.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(130):  # past an autoreset
        action = rng.uniform(-1.2, 1.2, fast.action_space.shape).astype(np.float32)
        a, ra, ta, tra, ia = fast.step(action)
        b, rb, tb, trb, ib = slow.step(action)
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(ra, rb, rtol=1e-12)
        assert np.array_equal(tra, trb) and np.array_equal(ta, tb)
        compare_infos(ia, ib, rtol=1e-11)


def test_pickled_env_resumes_the_episode() -> None:
    env = gym.make("gym_suspension/FullCar-v0", **SHORT)
    env.reset(seed=4)
    zero = np.zeros(4, np.float32)
    for _ in range(10):
        env.step(np.full(4, 0.5, np.float32))
    copy = pickle.loads(pickle.dumps(env))
    a = env.step(zero)
    b = copy.step(zero)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert copy.unwrapped.step_index == env.unwrapped.step_index == 11
    np.testing.assert_array_equal(copy.unwrapped.last_force, zero)


def test_compiled_step_refuses_bad_actions() -> None:
    env = gym.make("gym_suspension/HalfCar-v0", **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf, 0.0], np.float32))
    with pytest.raises(TypeError, match="number array"):
        env.step(["a", "b"])
    env.step([0.1, 0.2])  # lists are coerced
    assert env.unwrapped.step_index == 1


def test_vector_kernel_refuses_non_finite_actions() -> None:
    venv = VehicleVectorEnv(3, road_length=20.0)
    venv.reset(seed=0)
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"vehicle\(s\) \[1\]"):
        venv.step(bad)


def widths() -> list[int]:
    """The vector widths of the compiled blocks this CPU runs (the widest is the default)."""
    k = vehicle_kernel.compiled
    default, found = k.vector_width(), []
    for bits in (512, 256, 128):
        try:
            k.vector_width(bits)
        except ValueError:
            continue
        found.append(bits)
    k.vector_width(default)
    return found


@pytest.mark.parametrize("bits", widths())
@pytest.mark.parametrize("env_id", IDS)
def test_many_vehicles_step_bit_for_bit_as_the_single_step(env_id: str, bits: int) -> None:
    """70 vehicles: whole blocks of the vectorised step (64, 16 or 8 vehicles) and the rest
    one by one, each against the single env's compiled step on that vehicle's road inputs,
    at every vector width this CPU runs."""
    k = vehicle_kernel.compiled
    default = k.vector_width()
    k.vector_width(bits)
    try:
        n = 70
        venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **SHORT)
        u = venv.unwrapped
        x0 = np.random.default_rng(4).normal(0.0, 0.01, u.vehicle.n_states)
        obs_v, _ = venv.reset(seed=0, options={"x0": x0})
        cars = [0, 7, 8, 15, 16, 63, 64, 69]
        singles = []
        for car in cars:
            t = u._tables
            inputs = VehicleInputs(t.height[:, :, car].copy(), t.velocity[:, :, car].copy(),
                                   t.disturbance[:, :, car].copy(), None)  # fmt: skip
            single = vehicle_kernel.make_scalar_step(u.model, u.config, inputs, None)
            single.set_state(x0, 0, np.zeros(u.vehicle.n_inputs))
            singles.append(single)
        rng = np.random.default_rng(3)
        for _ in range(40):
            actions = rng.uniform(-1.3, 1.3, (n, u.vehicle.n_inputs)).astype(np.float32)
            obs_v, r_v, _, _, info_v = venv.step(actions)
            for single, car in zip(singles, cars, strict=True):
                obs, r, _, _, info = single(actions[car])
                assert np.array_equal(obs, obs_v[car]) and r == r_v[car]
                for key, value in info.items():
                    assert np.array_equal(value, info_v[key][car]), key
        for single, car in zip(singles, cars, strict=True):
            assert np.array_equal(single.get_state()[0], u.state[car])
    finally:
        k.vector_width(default)


def test_vector_width_refuses_unknown_widths() -> None:
    with pytest.raises(ValueError, match="512, 256 or 128 bits"):
        vehicle_kernel.compiled.vector_width(64)


def test_episode_step_refuses_bad_buffers() -> None:
    venv = VehicleVectorEnv(3, road_length=20.0)
    venv.reset(seed=0)
    batch, a = venv.unwrapped._batch, np.zeros((3, 2), np.float32)
    X, U = venv.unwrapped._X, venv.unwrapped._U
    t = venv.unwrapped._tables
    rows = t.disturbance[0], t.height[0], t.velocity[0]
    with pytest.raises(ValueError, match="X must be a C-contiguous writable numpy array"):
        batch.episode_step(a, 0, X.T, U, *rows, rows[1], True)
    with pytest.raises(ValueError, match="float32 or float64"):
        batch.episode_step(a.astype(np.int64), 0, X, U, *rows, rows[1], True)
    no_keys = vehicle_kernel.compiled.BatchStep(
        vehicle_kernel.kernel_constants(venv.model, venv.config)
    )
    with pytest.raises(RuntimeError, match="output_keys"):
        no_keys.episode_step(a, 0, X, U, *rows, rows[1], True)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vehicles_out_of_step_after_terminations(mode: str) -> None:
    """Bump stops end some episodes early: the vehicles leave the common step (the general
    path, gathers of single cars' roads) and the compiled vector env still matches numpy."""
    kwargs = {"road_length": 20.0, "terminate_on_bump_stop": True, "rattle_space": 0.01}
    fast = VehicleVectorEnv(9, autoreset_mode=mode, **kwargs)
    slow = VehicleVectorEnv(9, autoreset_mode=mode, **kwargs)
    slow._batch = None
    fast.reset(seed=6)
    slow.reset(seed=6)
    rng = np.random.default_rng(6)
    out_of_step = False
    for _ in range(150):
        action = rng.uniform(-1.0, 1.0, (9, 2)).astype(np.float32)
        a, ra, ta, tra, ia = fast.step(action)
        b, rb, tb, trb, ib = slow.step(action)
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(ra, rb, rtol=1e-12)
        assert np.array_equal(ta, tb) and np.array_equal(tra, trb)
        out_of_step |= not fast._sync
    assert out_of_step
    np.testing.assert_allclose(fast.state, slow.state, rtol=1e-9, atol=1e-15)


def test_vector_step_takes_any_action_layout() -> None:
    """Strided, float64, list and float32 actions give the same step."""
    envs = [VehicleVectorEnv(3, road_length=20.0) for _ in range(4)]
    for env in envs:
        env.reset(seed=1)
    wide = np.random.default_rng(1).uniform(-1, 1, (3, 4))
    layouts = [wide[:, ::2], wide[:, ::2].copy(), wide[:, ::2].tolist(), None]
    layouts[3] = wide[:, ::2].astype(np.float32).astype(np.float64)
    out = [env.step(a) for env, a in zip(envs, layouts, strict=True)]
    for o in out[1:3]:
        assert np.array_equal(o[0], out[0][0]) and np.array_equal(o[1], out[0][1])
    assert np.all(np.isfinite(out[3][1]))


def run_with_threads(count: int, env_id: str, n: int, steps: int, **kwargs) -> list:
    """``steps`` steps of ``n`` vehicles with the compiled step on ``count`` threads."""
    k = vehicle_kernel.compiled
    before = k.threads()
    k.threads(count)
    try:
        venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                            **kwargs)  # fmt: skip
        venv.reset(seed=2)
        m = venv.unwrapped.vehicle.n_inputs
        rng = np.random.default_rng(5)
        out = [venv.step(rng.uniform(-1.3, 1.3, (n, m)).astype(np.float32)) for _ in range(steps)]
        return out + [venv.unwrapped.state]
    finally:
        k.threads(before)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_two_threads_step_bit_for_bit_as_one(mode: str) -> None:
    """1100 vehicles (above the 1024 at which the batch is split, and not a whole number of
    blocks) over an episode end and its autoreset, with bump stops ending some episodes
    early: observations, rewards, flags, every info array and the final states are the
    same bits on one thread and on two."""
    kwargs = {"road_length": 4.0, "autoreset_mode": mode, "terminate_on_bump_stop": True,
              "rattle_space": 0.02}  # fmt: skip
    one = run_with_threads(1, "gym_suspension/FullCar-v0", 1100, 30, **kwargs)
    two = run_with_threads(2, "gym_suspension/FullCar-v0", 1100, 30, **kwargs)
    ended = 0
    for a, b in zip(one[:-1], two[:-1], strict=True):
        for x, y in zip(a[:4], b[:4], strict=True):
            assert np.array_equal(x, y)
        assert a[4].keys() == b[4].keys()
        for key in a[4]:
            if key not in ("final_obs", "final_info"):
                assert np.array_equal(a[4][key], b[4][key]), key
        ended += int(np.sum(a[2] | a[3]))
    assert ended > 1100  # the truncation of all, and terminations
    assert np.array_equal(one[-1], two[-1])


def test_info_arrays_keep_their_values_and_vehicle_axis() -> None:
    """force, road_height and road_velocity are (num_envs, .) views of rows the step copied:
    later steps and resets leave them unchanged."""
    venv = gym.make_vec("gym_suspension/FullCar-v0", num_envs=1100,
                        vectorization_mode="vector_entry_point", road_length=4.0)  # fmt: skip
    u = venv.unwrapped
    venv.reset(seed=0)
    action = np.full((1100, 4), 0.5, dtype=np.float32)
    _, _, _, _, info = venv.step(action)
    kept = {key: np.array(info[key]) for key in ("force", "road_height", "road_velocity")}
    assert info["force"].shape == (1100, 4) and info["road_height"].shape == (1100, 4)
    np.testing.assert_array_equal(info["force"], np.tile(0.5 * u.config.max_forces, (1100, 1)))
    np.testing.assert_array_equal(info["road_height"], u._tables.height[0].T)
    for _ in range(25):
        venv.step(-action)
    venv.reset(seed=1)
    for key, value in kept.items():
        assert np.array_equal(info[key], value), key


def test_a_forked_child_steps_on_its_own_helper_thread() -> None:
    """The helper thread does not survive a fork: the child starts its own, and its steps
    equal the parent's."""
    import os

    if not hasattr(os, "fork"):
        pytest.skip("no fork on this platform")
    k = vehicle_kernel.compiled
    before = k.threads()
    k.threads(2)
    try:
        venv = VehicleVectorEnv(1500, road_length=4.0)
        venv.reset(seed=3)
        action = np.full((1500, 2), 0.3, dtype=np.float32)
        venv.step(action)  # the parent's helper starts here
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: step, send the observation, leave at once
            try:
                obs = venv.step(action)[0]
                os.write(write, obs.tobytes())
            finally:
                os._exit(0)
        os.close(write)
        data = b""
        while chunk := os.read(read, 1 << 20):
            data += chunk
        os.close(read)
        os.waitpid(pid, 0)
        expected = venv.step(action)[0]
        child = np.frombuffer(data, dtype=np.float32).reshape(expected.shape)
        np.testing.assert_array_equal(child, expected)
    finally:
        k.threads(before)


def test_thread_count_is_checked() -> None:
    with pytest.raises(ValueError, match="threads must be 1 or 2, got 3"):
        vehicle_kernel.compiled.threads(3)
    with pytest.raises(ValueError, match="GYM_SUSPENSION_THREADS must be 1 or 2, got 'four'"):
        vehicle_kernel.default_threads({"GYM_SUSPENSION_THREADS": "four"})
    assert vehicle_kernel.default_threads({"GYM_SUSPENSION_THREADS": "1"}) == 1
    assert vehicle_kernel.default_threads({"GYM_SUSPENSION_THREADS": " 2 "}) == 2
    assert vehicle_kernel.default_threads({}) == 1  # one thread unless asked


@pytest.mark.parametrize("shape", [7, (3, 5), (2, 3, 129), (0,), (4, 0)])
@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.int64, bool])
def test_aligned_arrays_start_at_a_cache_line(shape, dtype) -> None:
    empty = vehicle_kernel.aligned_empty(shape, dtype)
    zeros = vehicle_kernel.aligned_zeros(shape, dtype)
    dims = (shape,) if isinstance(shape, int) else shape
    for a in (empty, zeros):
        assert a.shape == dims and a.dtype == np.dtype(dtype)
        assert a.flags.c_contiguous and a.flags.writeable
        assert a.size == 0 or a.ctypes.data % vehicle_kernel.CACHE_LINE == 0
    assert not zeros.any()
    zeros[...] = 1  # writes stay inside the array's own bytes
    assert zeros.all() and zeros.sum() == zeros.size


def test_vector_step_arrays_start_at_cache_lines() -> None:
    """The state, forces and road tables the compiled step reads, and the observation and
    info arrays it returns, start at cache lines; numpy's own policy is back afterwards."""
    from numpy._core.multiarray import get_handler_name

    line = vehicle_kernel.CACHE_LINE
    venv = FullCarVectorEnv(num_envs=64, **SHORT)
    venv.reset(seed=0)
    for name in ("_X", "_U"):
        assert getattr(venv, name).ctypes.data % line == 0, name
    for name in ("disturbance", "height", "velocity"):  # the road tables
        assert getattr(venv._tables, name).ctypes.data % line == 0, name
    before = get_handler_name()
    obs, reward, terminated, truncated, info = venv.step(np.zeros((64, 4)))
    assert get_handler_name() == before
    for name, a in [("obs", obs), ("reward", reward), ("terminated", terminated),
                    ("truncated", truncated), *info.items()]:  # fmt: skip
        assert a.ctypes.data % line == 0, name
    # An array made under the aligned policy can still grow (realloc keeps its values).
    cost = info["cost"].copy()
    grown = info["cost"]
    grown.resize(100_000, refcheck=False)
    np.testing.assert_array_equal(grown[:64], cost)
    assert grown.ctypes.data % line == 0 and not grown[64:].any()
