"""Tests of the vector env (gym_suspension.envs.quarter_vector) and its SB3 adapter
(gym_suspension.envs.sb3).

The reference is the single env: car i of a vector env must behave exactly like a
QuarterCarEnv driven over car i's road with car i's actions. Gymnasium 1.4's
``gymnasium.utils.env_checker`` has no vector-env checks (``check_env`` takes a single
``gym.Env``), so the vector API contract is checked here directly.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import gym_suspension  # noqa: F401  (registers the env)
from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.envs.observations import ObservationInputs, observe
from gym_suspension.envs.quarter_config import make_quarter_config, quarter_model
from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.envs.quarter_vector import INFO_KEYS, QuarterCarVectorEnv
from gym_suspension.physics.discrete import vehicle_inputs

ENV_ID = "gym_suspension/QuarterCar-v0"
SHORT = {"road_length": 40.0}  # 200 steps
MODES = {
    "state": {},
    "preview": {"obs_mode": "preview"},
    "full": {"obs_mode": "full"},
    "sensors": {"obs_mode": "sensors", "sensor_noise": (0.2, 0.002)},
}
RANDOMISED = {"param_ranges": {"ms": (800.0, 1100.0), "kt": (9e4, 1.1e5)}}
FLOAT_INFO = [k for k in INFO_KEYS if k not in ("bump_stop", "tire_liftoff")]
_CONFIG = make_quarter_config({})
_RMS = _CONFIG.passive_rms
ABS_SCALE = {
    "susp_defl": _RMS[0],
    "tire_defl": _RMS[1],
    "body_acc": _RMS[4],
    # float32 synthesis and storage: 1e-6 of the road's RMS height and velocity
    "road_height": 1e6 * _CONFIG.road_rms,
    "road_velocity": 1e6 * np.sqrt(0.5 * np.sum((_CONFIG.amplitudes * _CONFIG.frequencies) ** 2)),
}


def assert_step_equal(single: tuple, vector: tuple, car: int, where: str) -> None:
    """One single-env step result against car ``car`` of a vector step result."""
    obs, reward, terminated, truncated, info = single
    v_obs, v_reward, v_term, v_trunc, v_info = vector
    np.testing.assert_allclose(v_obs[car], obs, rtol=3e-7, atol=0.0, err_msg=f"obs {where}")
    assert math.isclose(v_reward[car], reward, rel_tol=1e-12, abs_tol=1e-300), where
    assert (bool(v_term[car]), bool(v_trunc[car])) == (terminated, truncated), where
    assert set(v_info) >= set(INFO_KEYS) and set(info) == set(INFO_KEYS)
    for key in FLOAT_INFO:
        # Road height and velocity are synthesised and stored in float32. The states
        # differ from the single env's unrolled sums only by the matmul's rounding.
        rtol = 1e-6 if key.startswith("road_") else 1e-12
        atol = 1e-12 * ABS_SCALE.get(key, 0.0)
        assert math.isclose(v_info[key][car], info[key], rel_tol=rtol, abs_tol=atol), (
            key,
            where,
            v_info[key][car],
            info[key],
        )
    for key in ("bump_stop", "tire_liftoff"):
        assert bool(v_info[key][car]) == info[key], (key, where)


# ----- equivalence with the single env ----------------------------------------------------
@pytest.mark.parametrize("mode", list(MODES))
def test_one_car_equals_single_env_over_episodes(mode: str) -> None:
    kwargs = MODES[mode]
    env = gym.make(ENV_ID, **kwargs)
    venv = QuarterCarVectorEnv(1, **kwargs)
    obs, _ = env.reset(seed=11)
    v_obs, v_info = venv.reset(seed=11)
    np.testing.assert_array_equal(v_obs[0], obs)
    assert v_info == {}
    rng = np.random.default_rng(5)
    T = venv.n_episode_steps
    for k in range(T + 1 + 30):  # a full episode, the autoreset step, part of the next
        action = rng.uniform(-1.3, 1.3, size=(1, 1)).astype(np.float32)
        vector = venv.step(action)
        if k == T:  # next-step autoreset: reset obs, reward 0; the single env resets
            obs, _ = env.reset()
            np.testing.assert_array_equal(vector[0][0], obs)
            assert vector[1][0] == 0.0 and not vector[2][0] and not vector[3][0]
            continue
        assert_step_equal(env.step(action[0]), vector, 0, f"{mode} step {k}")


def test_one_car_equals_single_env_with_randomised_parameters() -> None:
    kwargs = {**SHORT, **RANDOMISED, "obs_mode": "sensors", "sensor_noise": (0.1, 0.001)}
    env = gym.make(ENV_ID, **kwargs)
    venv = QuarterCarVectorEnv(1, **kwargs)
    env.reset(seed=2)
    venv.reset(seed=2)
    assert venv.episode_params[0] == env.unwrapped.episode_params
    rng = np.random.default_rng(0)
    for k in range(2 * venv.n_episode_steps + 1):
        action = rng.uniform(-1, 1, size=(1, 1)).astype(np.float32)
        vector = venv.step(action)
        if k == venv.n_episode_steps:
            env.reset()
            assert venv.episode_params[0] == env.unwrapped.episode_params
            continue
        assert_step_equal(env.step(action[0]), vector, 0, f"step {k}")


@pytest.mark.parametrize("extra", [{"obs_mode": "full"}, {"obs_mode": "preview"}, RANDOMISED])
def test_each_car_equals_a_single_env_on_its_road(extra: dict[str, Any]) -> None:
    n = 5
    kwargs = {**SHORT, **extra}
    venv = QuarterCarVectorEnv(n, **kwargs)
    x0 = np.random.default_rng(1).normal(0.0, 0.01, size=(n, 4))
    venv.reset(seed=4, options={"x0": x0})
    T = venv.n_episode_steps
    actions = np.random.default_rng(2).uniform(-1, 1, size=(T, n, 1)).astype(np.float32)
    results = [venv.step(a) for a in actions]
    for i in range(n):
        single_kwargs = dict(kwargs)
        if "param_ranges" in single_kwargs:  # replay car i's drawn parameters
            del single_kwargs["param_ranges"]
            single_kwargs["params"] = venv.episode_params[i]
        env = QuarterCarEnv(**single_kwargs)
        env.reset(seed=0, options={"road": venv.road(i), "x0": x0[i]})
        # A single env built on car i's parameters scales its observation by their
        # passive RMS; the randomised vector env (like a randomised single env) by the
        # nominal one.
        ratio = (env.passive_rms / venv.passive_rms)[:4]
        for k in range(T):
            obs, *rest = env.step(actions[k, i])
            obs = obs if "params" not in single_kwargs else obs * ratio
            assert_step_equal((obs, *rest), results[k], i, f"car {i} step {k}")


@pytest.mark.parametrize("extra", [{}, RANDOMISED])
def test_cars_across_road_blocks_and_threads_equal_single_envs(extra: dict[str, Any]) -> None:
    # 150 cars: three road blocks synthesised concurrently; block edges must not matter.
    n = 150
    kwargs = {**SHORT, **extra}
    venv = QuarterCarVectorEnv(n, **kwargs)
    venv.reset(seed=12)
    T = venv.n_episode_steps
    actions = np.random.default_rng(6).uniform(-1, 1, size=(T, n, 1)).astype(np.float32)
    results = [venv.step(a) for a in actions]
    for i in (0, 63, 64, 127, 128, 149):
        single_kwargs = dict(SHORT)
        if extra:
            single_kwargs["params"] = venv.episode_params[i]
        env = QuarterCarEnv(**single_kwargs)
        env.reset(options={"road": venv.road(i)})
        ratio = (env.passive_rms / venv.passive_rms)[:4]
        for k in range(T):
            obs, *rest = env.step(actions[k, i])
            assert_step_equal((obs * ratio, *rest), results[k], i, f"car {i} step {k}")


def test_desynchronised_cars_equal_single_envs() -> None:
    # A tight bump stop ends episodes at different steps: per-car step indices, partial
    # autoresets with fresh roads for only those cars.
    n = 6
    kwargs = {**SHORT, "rattle_space": 0.02, "terminate_on_bump_stop": True}
    venv = QuarterCarVectorEnv(n, **kwargs)
    venv.reset(seed=9)
    roads = [[venv.road(i)] for i in range(n)]
    rng = np.random.default_rng(3)
    steps = 3 * venv.n_episode_steps
    actions = rng.uniform(-1, 1, size=(steps, n, 1)).astype(np.float32)
    results = []
    done = np.zeros(n, dtype=bool)
    for a in actions:
        result = venv.step(a)
        for i in np.flatnonzero(done):  # these cars reset in this step
            roads[i].append(venv.road(i))
        done = result[2] | result[3]
        results.append(result)
    assert venv.step_index.min() != venv.step_index.max(), "the cars should desynchronise"
    assert sum(len(r) for r in roads) > n + 2, "several early terminations expected"
    for i in range(n):
        env = QuarterCarEnv(**kwargs)
        env.reset(options={"road": roads[i][0]})
        episode, ended = 0, False
        for k, result in enumerate(results):
            if ended:
                episode += 1
                obs, _ = env.reset(options={"road": roads[i][episode]})
                np.testing.assert_array_equal(result[0][i], obs)
                assert result[1][i] == 0.0 and not result[2][i] and not result[3][i]
                assert result[4]["time"][i] == 0.0 and result[4]["cost"][i] == 0.0
                ended = False
                continue
            single = env.step(actions[k, i])
            assert_step_equal(single, result, i, f"car {i} step {k}")
            ended = single[2] or single[3]


# ----- autoreset ----------------------------------------------------------------------------
def test_next_step_autoreset_draws_fresh_roads() -> None:
    venv = QuarterCarVectorEnv(3, road_length=1.0)  # 5 steps
    obs, _ = venv.reset(seed=0)
    first = venv.phases
    for _ in range(4):
        assert not venv.step(np.zeros((3, 1)))[3].any()
    obs, reward, terminated, truncated, info = venv.step(np.ones((3, 1)))
    assert truncated.all() and not terminated.any() and (reward < 0).all()
    np.testing.assert_array_equal(venv.phases, first)  # the road changes on the next step
    obs, reward, terminated, truncated, info = venv.step(np.ones((3, 1)))
    assert not (terminated.any() or truncated.any())
    np.testing.assert_array_equal(reward, 0.0)
    np.testing.assert_array_equal(obs, 0.0)
    np.testing.assert_array_equal(info["time"], 0.0)
    np.testing.assert_array_equal(info["force"], 0.0)
    assert not np.any(venv.phases == first)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP


def test_same_step_autoreset_matches_next_step() -> None:
    kwargs = {"road_length": 2.0, "obs_mode": "preview"}
    nxt = QuarterCarVectorEnv(2, **kwargs)
    same = QuarterCarVectorEnv(2, autoreset_mode="SameStep", **kwargs)
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    nxt.reset(seed=1)
    same.reset(seed=1)
    a = np.full((2, 1), 0.5, dtype=np.float32)
    for _ in range(9):
        r_next, r_same = nxt.step(a), same.step(a)
        data_equivalence(r_next[1:4], r_same[1:4])
    done = nxt.step(a)
    after = same.step(a)
    assert done[3].all() and after[3].all()
    assert after[4]["_final_obs"].all()
    for i in range(2):
        np.testing.assert_array_equal(after[4]["final_obs"][i], done[0][i])
    reset = nxt.step(a)
    np.testing.assert_array_equal(after[0], reset[0])
    np.testing.assert_array_equal(after[4]["final_info"]["cost"], done[4]["cost"])


def test_disabled_autoreset_and_reset_mask() -> None:
    venv = QuarterCarVectorEnv(3, road_length=1.0, autoreset_mode=AutoresetMode.DISABLED)
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="reset_mask"):
        venv.step(np.zeros((3, 1)))
    state = venv.state
    mask = np.array([True, False, True])
    obs, _ = venv.reset(options={"reset_mask": mask, "x0": np.full((3, 4), 0.01)})
    np.testing.assert_array_equal(venv.state[mask], 0.01)
    np.testing.assert_array_equal(venv.state[~mask], state[~mask])
    np.testing.assert_array_equal(venv.step_index, [0, 5, 0])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.step(np.zeros((3, 1)))  # car 1 is still done
    venv.reset(options={"reset_mask": ~mask})
    venv.step(np.zeros((3, 1)))
    np.testing.assert_array_equal(venv.step_index, [1, 1, 1])


# ----- seeding, options, validation ----------------------------------------------------------
def test_seeding_reproduces_and_cars_differ() -> None:
    def run(seed: int) -> list[Any]:
        venv = QuarterCarVectorEnv(4, road_length=2.0, obs_mode="sensors", sensor_noise=0.1)
        out = [venv.reset(seed=seed)[0], venv.phases]
        out += [venv.step(np.full((4, 1), 0.3))[0] for _ in range(25)]
        return out

    a, b, c = run(7), run(7), run(8)
    assert all(data_equivalence(x, y, exact=True) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[1], c[1])
    phases = a[1]
    assert all(not np.array_equal(phases[:, 0], phases[:, i]) for i in range(1, 4))
    # n cars draw the same stream as n single envs reset one after the other
    rng = np.random.default_rng(7)
    expected = np.stack([rng.uniform(0, 2 * np.pi, size=200) for _ in range(4)], axis=1)
    np.testing.assert_array_equal(phases, expected)


def test_road_seed_and_road_options() -> None:
    venv = QuarterCarVectorEnv(3)
    single = QuarterCarEnv()
    venv.reset(seed=0, options={"road_seed": 5})
    for i in range(3):
        np.testing.assert_array_equal(venv.road(i).phases, single.road_from_seed(5).phases)
    venv.reset(options={"road_seed": [1, None, 3]})
    np.testing.assert_array_equal(venv.road(0).phases, single.road_from_seed(1).phases)
    np.testing.assert_array_equal(venv.road(2).phases, single.road_from_seed(3).phases)
    venv.reset(options={"road": [None, single.road_from_seed(2), None]})
    np.testing.assert_array_equal(venv.road(1).phases, single.road_from_seed(2).phases)
    with pytest.raises(ValueError, match="one per car"):
        venv.reset(options={"road_seed": [1, 2]})
    with pytest.raises(ValueError, match="at most one"):
        venv.reset(options={"road_seed": 1, "road": single.road_from_seed(1)})
    with pytest.raises(ValueError, match="x0"):
        venv.reset(options={"x0": np.zeros((2, 4))})
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(options={"speed": 3})
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.zeros(3, dtype=bool)})


def test_invalid_actions_raise_clear_errors() -> None:
    venv = QuarterCarVectorEnv(3)
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((3, 1)))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 1\)"):
        venv.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="finite; car"):
        venv.step(np.array([[0.0], [np.nan], [0.0]], dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([0.0, 0.0, np.inf]))
    with pytest.raises(TypeError, match="number array"):
        venv.step([["a"], ["b"], ["c"]])
    assert venv.step_index.tolist() == [0, 0, 0]  # nothing was applied
    obs, *_ = venv.step(np.array([0.5, 2.0, -7.0]))  # (n,) accepted, out of range clipped
    assert venv.last_force.tolist() == [1000.0, 2000.0, -2000.0]
    with pytest.raises(ValueError, match="num_envs"):
        QuarterCarVectorEnv(0)
    with pytest.raises(
        TypeError, match=r"QuarterCarVectorEnv.__init__\(\) got an unexpected keyword argument"
    ):
        QuarterCarVectorEnv(2, not_an_option=1)
    with pytest.raises(ValueError, match="render"):
        QuarterCarVectorEnv(2, render_mode="human")


def test_vector_api_contract() -> None:
    venv = gym.make_vec(
        ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", obs_mode="preview"
    )
    assert isinstance(venv, QuarterCarVectorEnv) and venv.num_envs == 4
    assert venv.spec is not None and venv.spec.id == ENV_ID
    assert venv.single_action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert venv.action_space.shape == (4, 1)
    assert venv.observation_space.shape == (4, 25)
    obs, _ = venv.reset(seed=0)
    assert obs in venv.observation_space and obs.dtype == np.float32
    previous = None
    for _ in range(3):
        out = venv.step(venv.action_space.sample())
        obs, reward, terminated, truncated, info = out
        assert obs in venv.observation_space and obs.flags.c_contiguous  # preview rows
        assert reward.shape == terminated.shape == truncated.shape == (4,)
        assert terminated.dtype == truncated.dtype == np.bool_
        assert set(info) == set(INFO_KEYS)
        assert all(info[k].shape == (4,) for k in INFO_KEYS)
        if previous is not None:  # returned arrays are fresh, never overwritten
            for new, old in zip(out[:4] + tuple(info.values()), previous, strict=True):
                assert not np.shares_memory(new, old)
        previous = out[:4] + tuple(info.values())
    same = gym.make_vec(ENV_ID, num_envs=2, autoreset_mode="SameStep")
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    venv.close()


# ----- the shared road synthesis and observation the vector env is built on ------------------
def test_batched_inputs_and_observation_helpers() -> None:
    for kwargs in ({"obs_mode": "preview"}, {"dt": 0.013}):
        config = make_vehicle_config(kwargs, "test", "quarter")
        model = config.vehicle_model
        phases = np.random.default_rng(0).uniform(0, 2 * np.pi, size=(1, config.n_harmonics, 3))
        offsets = config.preview_offsets if config.obs_mode == "preview" else None
        steps = config.n_episode_steps + 1
        batch = vehicle_inputs(model, config.amplitudes, phases, steps, offsets)
        low = vehicle_inputs(
            model, config.amplitudes, phases, steps, offsets, single_precision_road=True
        )
        for car in range(3):
            one = vehicle_inputs(model, config.amplitudes, phases[..., car], steps, offsets)
            for name in ("height", "velocity", "disturbance", "preview"):
                x, y = getattr(one, name), getattr(batch, name)
                assert (x is None) == (y is None)
                if x is not None:
                    np.testing.assert_allclose(y[..., car], x, rtol=0, atol=1e-14 * np.abs(x).max())
            for name in ("height", "velocity"):
                x, y = getattr(one, name), getattr(low, name)[..., car]
                assert y.dtype == (np.float32 if config.dt == 0.01 else np.float64)
                np.testing.assert_allclose(y, x, rtol=0, atol=1e-6 * np.abs(x).max())
    config = make_vehicle_config({}, "test", "quarter")
    x = np.random.default_rng(1).normal(size=(4, 50)) * config.passive_rms[:4, None] * 30
    inv = 1.0 / config.passive_rms[:4]
    expected = np.clip(x.T * inv, -50, 50).astype(np.float32)
    u = np.linspace(-1, 1, 50)[None] * 2000.0
    inputs = ObservationInputs(u, np.zeros((1, 50)), None, np.zeros((1, 200, 50)), np.zeros(50))
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(observe(config, x, inputs, rng), expected)
    sensors = make_vehicle_config({"obs_mode": "sensors"}, "test", "quarter")
    C, Du = quarter_model(sensors).C, quarter_model(sensors).Du  # v0's model of the same car
    acc = (C[0] @ x + Du[0] * u[0]) / sensors.passive_rms[4]
    defl = x[0] / sensors.passive_rms[0]
    expected = np.clip(np.stack([acc, defl], axis=1), -50, 50).astype(np.float32)
    np.testing.assert_allclose(observe(sensors, x, inputs, rng), expected, rtol=2e-7)


# ----- SB3 adapter ------------------------------------------------------------------------
def test_sb3_adapter_same_step_semantics() -> None:
    pytest.importorskip("stable_baselines3")
    from gym_suspension.envs.sb3 import QuarterCarVecEnv

    env = QuarterCarVecEnv(3, road_length=1.0)
    venv = QuarterCarVectorEnv(3, road_length=1.0)
    env.seed(4)
    obs = env.reset()
    np.testing.assert_array_equal(obs, venv.reset(seed=4)[0])
    assert env.reset_infos == [{}, {}, {}]
    a = np.full((3, 1), -0.4, dtype=np.float32)
    for k in range(5):
        obs, rewards, dones, infos = env.step(a)
        v_obs, v_rewards, _, v_trunc, v_info = venv.step(a)
        assert rewards.dtype == np.float32 and dones.dtype == np.bool_
        np.testing.assert_allclose(rewards, v_rewards, rtol=1e-6)
        assert len(infos) == 3 and infos[1]["cost"] == v_info["cost"][1]
        assert dones.all() == (k == 4)
    for i in range(3):
        assert infos[i]["TimeLimit.truncated"] is True
        np.testing.assert_array_equal(infos[i]["terminal_observation"], v_obs[i])
    np.testing.assert_array_equal(obs, venv.step(a)[0])  # same-step reset obs
    assert env.get_attr("n_episode_steps") == [5, 5, 5]
    assert env.get_attr("speed", indices=[0]) == [20.0]
    assert env.get_attr("step_index") == [0, 0, 0]
    assert env.get_attr("road", indices=2)[0].phases.shape == (200,)
    assert env.env_method("cost_matrices", indices=[0, 1])[1][2].shape == (1, 1)
    assert env.env_is_wrapped(gym.Wrapper) == [False, False, False]
    assert env.has_attr("passive_rms") and not env.has_attr("nope")
    with pytest.raises(ValueError, match="every car"):
        env.set_attr("foo", 1, indices=[0])
    env.set_attr("foo", 1)
    assert env.get_attr("foo") == [1, 1, 1]
    env.set_options([{"road_seed": 1}, {"road_seed": 2}, {}])
    env.reset()
    np.testing.assert_array_equal(
        env.get_attr("road", [1])[0].phases, QuarterCarEnv().road_from_seed(2).phases
    )
    env.close()


def test_sb3_ppo_with_vecnormalize_learns_a_few_updates() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from gym_suspension.envs.sb3 import QuarterCarVecEnv

    env = VecNormalize(VecMonitor(QuarterCarVecEnv(4, road_length=4.0)))
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=2, device="cpu", seed=0)
    model.learn(total_timesteps=3 * 16 * 4)
    assert model.num_timesteps >= 3 * 16 * 4
    assert len(model.ep_info_buffer) > 0  # 20-step episodes ended and were reported
    env.close()


def test_bump_stop_is_one_rule_in_every_step_path() -> None:
    """|x1| > rattle_space at the threshold's edge, in the single env and both vector paths."""
    r = 0.08
    edge = [r, np.nextafter(r, 1.0), -r, -np.nextafter(r, 1.0), np.nextafter(r, 0.0)]
    expected = [abs(x) > r for x in edge]
    assert expected == [False, True, False, True, False]
    x0 = np.zeros((len(edge), 4))
    x0[:, 0] = edge
    for mode in ("state", "preview"):  # compiled batch step, numpy step
        venv = QuarterCarVectorEnv(len(edge), obs_mode=mode, rattle_space=r)
        venv.reset(seed=0, options={"x0": x0})
        *_, info = venv.step(np.zeros(len(edge)))
        assert info["bump_stop"].tolist() == expected, mode
    for x, flag in zip(edge, expected, strict=True):
        env = QuarterCarEnv(rattle_space=r)
        env.reset(seed=0, options={"x0": np.array([x, 0.0, 0.0, 0.0])})
        *_, info = env.step(np.zeros(1, dtype=np.float32))
        assert info["bump_stop"] == flag
