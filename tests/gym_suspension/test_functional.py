"""The JAX env (gym_suspension.functional) against the numpy env, and its interfaces.

Equality: the JAX reset draws the phases; the numpy env is reset on the same road
(``options={"road": ...}``) and both take the same actions. Errors are relative to the
largest magnitude of each quantity over the episode (a pointwise ratio is meaningless
where a state crosses zero).
"""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest

jax = pytest.importorskip("jax")
pytest.importorskip("gymnax")

import gymnasium as gym  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import gym_suspension  # noqa: E402, F401  (registers the ids)
from gym_suspension.functional import SuspensionGymnax, core  # noqa: E402
from gym_suspension.functional.export import functional_params  # noqa: E402
from gym_suspension.functional.observations import observe  # noqa: E402
from gym_suspension.functional.pytrees import to_device  # noqa: E402
from gym_suspension.functional.registration import JAX_ENV_IDS  # noqa: E402
from gym_suspension.road.random_phase import RoadProfile  # noqa: E402
from gym_suspension.road.tracks import TrackRoads  # noqa: E402

NUMPY_IDS = {"quarter": "gym_suspension/QuarterCar-v0", "half": "gym_suspension/HalfCar-v0",
             "full": "gym_suspension/FullCar-v0",
             "tracked": "gym_suspension/TrackedVehicle-v0"}  # fmt: skip
VEHICLES = tuple(NUMPY_IDS)
OBS_MODES = ("state", "preview", "full", "sensors")
ACTUATORS = ("ideal", "lag", "semi_active")
SHORT = {"road_length": 24.0, "n_harmonics": 12}  # 120 steps, harmonics below P / 2


def _episode(params: Any, key: jax.Array, actions: jax.Array,
             observers: tuple[Any, ...] = ()) -> tuple[Any, ...]:  # fmt: skip
    """Reset and a whole episode of ``core.step``: obs (T+1, d), rewards, costs (T,),
    states (T+1, n), phases; then the observations (T+1, d_i) of each of ``observers``
    (the params of other observation modes) of the same states."""
    obs0, state0 = core.reset(key, params)

    def body(state: Any, inputs: tuple[jax.Array, jax.Array]) -> tuple[Any, Any]:
        action, k = inputs
        obs, state, reward, _, _, info = core.step(k, state, action, params)
        return state, (obs, reward, info["cost"], state.x,
                       tuple(observe(state, k, p) for p in observers))  # fmt: skip

    keys = jax.random.split(key, actions.shape[0])
    _, (obs, rewards, costs, xs, others) = jax.lax.scan(body, state0, (actions, keys))
    first = tuple(observe(state0, key, p) for p in observers)
    joined = tuple(jnp.concatenate([o[None], os]) for o, os in zip(first, others, strict=True))
    return (jnp.concatenate([obs0[None], obs]), rewards, costs,
            jnp.concatenate([state0.x[None], xs]), state0.phases, joined)  # fmt: skip


_episode_jit = jax.jit(_episode)


def numpy_road(config: Any, phases: np.ndarray) -> Any:
    """The numpy env's reset option ``road`` of the phases (n_tracks, h)."""
    c = config
    if c.vehicle == "quarter":
        return RoadProfile(c.frequencies, c.amplitudes, phases[0], c.road_standard,
                           c.road_class, c.speed, c.road_length)  # fmt: skip
    return TrackRoads(c.frequencies, c.amplitudes, phases, c.road_standard, c.road_class,
                      c.speed, c.road_length)  # fmt: skip


def numpy_episode(env: Any, phases: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
    """The numpy env (unwrapped) on the road of ``phases``: obs, rewards, costs, states."""
    obs, _ = env.reset(seed=0, options={"road": numpy_road(env.config, phases)})
    out: dict[str, list[Any]] = {"obs": [obs], "rew": [], "cost": [], "x": [env.state]}
    for a in actions:
        obs, reward, _, _, info = env.step(a)
        out["obs"].append(obs)
        out["rew"].append(reward)
        out["cost"].append(info["cost"])
        out["x"].append(env.state)
    return tuple(np.asarray(out[k], dtype=float) for k in ("obs", "rew", "cost", "x"))


def relative(a: Any, b: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def relative_errors(
    vehicle: str, actuator: str, seed: int = 0, **env_kwargs: Any
) -> dict[str, float]:
    """Max relative error of obs (per mode), reward, cost and state over one episode.

    One compiled episode per vehicle and actuator: the preview env runs (its tables
    hold every column the other modes read) and each mode's own params observe its
    states; each numpy env (one per mode) runs on the same road and actions.
    """
    envs = {mode: gym.make(NUMPY_IDS[vehicle], **SHORT, obs_mode=mode, actuator=actuator,
                           **env_kwargs).unwrapped for mode in OBS_MODES}  # fmt: skip
    params = {mode: to_device(functional_params(env.config)) for mode, env in envs.items()}
    run, others = params["preview"], tuple(params[m] for m in OBS_MODES)
    m = envs["state"].action_space.shape[0]
    actions = np.random.default_rng(seed).uniform(-1.2, 1.2, size=(run.n_steps, m))
    obs, rewards, costs, xs, phases, mode_obs = _episode_jit(
        run, jax.random.PRNGKey(seed), jnp.asarray(actions, run.Ad.dtype), others
    )
    errors: dict[str, float] = {}
    for mode, ours in zip(OBS_MODES, mode_obs, strict=True):
        theirs = numpy_episode(envs[mode], np.asarray(phases, dtype=float), actions)
        errors[f"obs {mode}"] = relative(ours, theirs[0])
        if mode == "preview":  # core.step's own observation
            errors["obs preview (step)"] = relative(obs, theirs[0])
        for name, a, b in zip(("reward", "cost", "state"), (rewards, costs, xs), theirs[1:],
                              strict=True):  # fmt: skip
            errors[name] = max(errors.get(name, 0.0), relative(a, b))
    return errors


# Every vehicle with the ideal actuator, and each other actuator on two vehicles of
# different coordinates and contact counts (the actuator's states wrap any vehicle's
# matrices the same way; every case is one compile of seconds).
X64_CASES = [(v, "ideal") for v in VEHICLES] + [
    ("quarter", "semi_active"), ("full", "semi_active"), ("half", "lag"), ("tracked", "lag")
]  # fmt: skip
assert {a for _, a in X64_CASES} == set(ACTUATORS)


@pytest.mark.parametrize(("vehicle", "actuator"), X64_CASES)
def test_equal_to_numpy_x64(vehicle: str, actuator: str) -> None:
    """Every observation mode, the reward, the cost and the state to 1e-12."""
    with jax.enable_x64(True):
        errors = relative_errors(vehicle, actuator)
    assert max(errors.values()) < 1e-12, errors


def test_force_command_equal_to_numpy_x64() -> None:
    """The semi-active dampers' force demand (``damper_command="force"``) as the numpy env's,
    on the half car (two dampers, the rear one's road the front's delayed)."""
    with jax.enable_x64(True):
        errors = relative_errors("half", "semi_active", damper_command="force")
    assert max(errors.values()) < 1e-12, errors


# The two largest vehicles, between them the non-ideal actuators and both damper commands
# (every case is one compile of seconds; the x64 tests cover every vehicle and actuator).
FLOAT32_CASES = [("full", "semi_active", {"damper_command": "force"}), ("tracked", "lag", {})]


@pytest.mark.parametrize(("vehicle", "actuator", "env_kwargs"), FLOAT32_CASES)
def test_equal_to_numpy_float32(vehicle: str, actuator: str, env_kwargs: dict) -> None:
    with jax.enable_x64(False):
        errors = relative_errors(vehicle, actuator, **env_kwargs)
    assert max(errors.values()) < 1e-5, errors


def noise_std(obs: np.ndarray, clean: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(m + ns,) standard deviation of the sensors' noise in SI units."""
    return np.std((np.asarray(obs) - np.asarray(clean)) * scale, axis=0)


def test_sensor_noise_distribution_as_numpy() -> None:
    """Noise cannot match draw for draw (jax.random vs numpy): its std per channel must
    be the configured one in both envs, on the same road and actions."""
    std = (0.3, 0.002)
    noisy = gym.make(NUMPY_IDS["half"], **SHORT, obs_mode="sensors", sensor_noise=std)
    clean = gym.make(NUMPY_IDS["half"], **SHORT, obs_mode="sensors")
    c = noisy.unwrapped.config
    susp = c.description.outputs_of_kind("susp_defl")
    scale = np.concatenate([c.vehicle_rms["sensor_acc"], c.vehicle_rms["outputs"][susp]])
    want = np.repeat(std, [c.description.n_inputs, susp.size])
    actions = np.random.default_rng(1).uniform(-1, 1, size=(c.n_episode_steps, 2))
    with jax.enable_x64(True):
        p_noisy = to_device(functional_params(c))
        p_clean = to_device(functional_params(clean.unwrapped.config))
        out = _episode_jit(p_noisy, jax.random.PRNGKey(3), jnp.asarray(actions), (p_clean,))
    ours, ours_clean, phases = out[0], out[5][0], np.asarray(out[4], dtype=float)
    theirs = numpy_episode(noisy.unwrapped, phases, actions)[0]
    theirs_clean = numpy_episode(clean.unwrapped, phases, actions)[0]
    np.testing.assert_allclose(noise_std(ours, ours_clean, scale), want, rtol=0.3)
    np.testing.assert_allclose(noise_std(theirs, theirs_clean, scale), want, rtol=0.3)


TINY = {"road_length": 10.0, "n_harmonics": 4}  # 50 steps: the interfaces' tests
ROAD_20_STEPS = {"road_length": 4.0, "n_harmonics": 2}  # stepped from Python: short


def test_jit_vmap_64_envs_each_its_own_road() -> None:
    env = SuspensionGymnax("quarter", **TINY)
    params = env.default_params
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    actions = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, (64, 50, env.num_actions)),
                          jnp.float32)  # fmt: skip
    batch = jax.jit(jax.vmap(_episode, in_axes=(None, 0, 0)))(params, keys, actions)
    obs, rewards = batch[0], batch[1]
    assert obs.shape == (64, 51, params.obs_dim) and rewards.shape == (64, 50)
    assert np.unique(np.asarray(rewards[:, -1])).size == 64  # 64 different roads
    one = _episode_jit(params, keys[7], actions[7])
    np.testing.assert_allclose(np.asarray(one[1]), np.asarray(rewards[7]), rtol=1e-5)


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_functional_jax_vector_env(vehicle: str) -> None:
    """Gymnasium's FunctionalJaxVectorEnv (make_vec), truncated at the road's end, then
    reset (next-step autoreset)."""
    env = gym.make_vec(JAX_ENV_IDS[vehicle], num_envs=3,
                       vectorization_mode="vector_entry_point", **ROAD_20_STEPS)  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3, *env.single_observation_space.shape)
    truncations = []
    for _ in range(23):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        truncations.append(np.asarray(truncated))
        assert np.all(np.isfinite(np.asarray(reward)))
    assert [k for k, t in enumerate(truncations) if t.all()] == [19]  # 20 steps; reset
    assert not np.any(np.asarray(terminated))
    env.close()


def test_functional_jax_env_single() -> None:
    env = gym.make(JAX_ENV_IDS["quarter"], obs_mode="preview", **TINY)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.shape == obs.shape and obs.dtype == jnp.float32
    for k in range(50):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert truncated == (k == 49) and not terminated and isinstance(reward, float)
    assert set(info) >= {"cost", "outputs", "force", "bump_stop", "tire_liftoff"}


def gymnax_rollout(env: SuspensionGymnax, key: jax.Array, n_steps: int) -> Any:
    """A gymnax-style loop: reset, then env.step (with its auto-reset) in a lax.scan."""
    params = env.default_params
    key_reset, key_loop = jax.random.split(key)
    obs, state = env.reset(key_reset, params)

    def body(carry: Any, key: jax.Array) -> tuple[Any, Any]:
        obs, state = carry
        key_act, key_step = jax.random.split(key)
        action = jax.random.uniform(key_act, (env.num_actions,), minval=-1.0, maxval=1.0)
        obs, state, reward, done, _ = env.step(key_step, state, action, params)
        return (obs, state), (reward, done, state.k, obs)

    return jax.lax.scan(body, (obs, state), jax.random.split(key_loop, n_steps))[1]


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_gymnax_scan_rollout(vehicle: str) -> None:
    """Every id in a vmapped (two envs) lax.scan of env.step, past the road's end."""
    env = SuspensionGymnax(vehicle, **TINY)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    rewards, dones, ks, _ = jax.jit(jax.vmap(lambda k: gymnax_rollout(env, k, 60)))(keys)
    assert np.flatnonzero(np.asarray(dones[1])).tolist() == [49]  # the road's end
    assert np.all(ks[:, 49] == 0) and np.all(ks[:, 59] == 10)  # auto-reset to a new road
    assert np.all(np.isfinite(np.asarray(rewards)))
    assert env.observation_space(env.default_params).shape == (env.default_params.obs_dim,)


def test_gymnax_lazy_reset_matches_select_under_vmap() -> None:
    """The auto-reset that runs only when an episode ends gives gymnax's own result."""
    env = SuspensionGymnax("quarter", **TINY)
    keys = jax.random.split(jax.random.PRNGKey(5), 2)
    ours = jax.jit(jax.vmap(lambda k: gymnax_rollout(env, k, 55)))(keys)

    class Plain(SuspensionGymnax):
        step = SuspensionGymnax.__mro__[1].step  # gymnax's select-based auto-reset

    plain = Plain("quarter", **TINY)
    theirs = jax.jit(jax.vmap(lambda k: gymnax_rollout(plain, k, 55)))(keys)
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("option", [{"bump_stops": True}, {"tire_contact": "unilateral"}])
def test_event_driven_elements_are_numpy_only(option: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match="numpy-only"):
        SuspensionGymnax("half", **TINY, **option)
    with pytest.raises(ValueError, match="numpy-only"):
        gym.make(JAX_ENV_IDS["full"], **TINY, **option)


def test_road_off_the_fft_grid_is_refused() -> None:
    with pytest.raises(ValueError, match="inverse FFT"):
        SuspensionGymnax("quarter", road_length=24.0)  # 200 harmonics > 120 steps / 2


def test_import_and_registration_without_jax() -> None:
    code = ("import sys; sys.modules['jax'] = None; import gym_suspension, gymnasium as gym; "
            "assert 'gym_suspension/HalfCarJax-v0' in gym.registry; "
            "assert not any(m.startswith('jax') and sys.modules[m] for m in sys.modules)"
            )  # fmt: skip
    subprocess.run([sys.executable, "-c", code], check=True)


def test_road_scenarios_and_cost_weighting_are_refused_by_name() -> None:
    """Numpy-only options: the JAX env says so instead of ignoring them."""
    from gym_suspension.envs.config import make_vehicle_config
    from gym_suspension.functional.export import check_ported

    for options in ({"road": "bump()"}, {"cost_weighting": "iso2631"}):
        config = make_vehicle_config(options, "test", "half")
        with pytest.raises(ValueError, match="numpy-only"):
            check_ported(config)


@pytest.mark.parametrize("vehicle", ("half", "full", "tracked"))
def test_jax_v1_takes_the_numpy_v1_weights(vehicle: str) -> None:
    """``<Vehicle>Jax-v1`` and ``gym.make_vec`` of it: the cost weights of the numpy v1 (on
    the device in float32 without x64), which are not v0's."""
    from gym_suspension.vehicles.registry import VEHICLES as SPECS

    spec = SPECS[vehicle]
    numpy_model = gym.make(spec.env_ids[1], **TINY).unwrapped.model
    env = gym.make(spec.jax_env_ids[1], **TINY)
    params = env.unwrapped.func_env.get_default_params()
    np.testing.assert_allclose(np.asarray(params.W), numpy_model.W, rtol=1e-7)
    assert float(params.force_weight) == pytest.approx(numpy_model.weights.force, rel=1e-7)
    v0 = gym.make(spec.jax_env_id, **TINY).unwrapped.func_env.get_default_params()
    assert not np.allclose(np.asarray(v0.W), numpy_model.W)
    venv = gym.make_vec(spec.jax_env_ids[1], num_envs=2, vectorization_mode="vector_entry_point",
                        **TINY)  # fmt: skip
    W = np.asarray(venv.unwrapped.func_env.get_default_params().W)
    np.testing.assert_allclose(W, numpy_model.W, rtol=1e-7)
    venv.close()
