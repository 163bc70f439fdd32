"""The suite's own fuzzer: every vehicle x every option x actions, single and vector envs.

Strategies draw valid configurations from the package's own tables of allowed values (the
vehicle registry, ``OBS_MODES``, ``ACTUATOR_MODELS``, ``TIRE_CONTACTS``,
``TRACK_COHERENCES``, ``ROAD_STANDARDS`` / ``road_classes``, the configuration dataclass's
fields, the gym registry's entry points), so a vehicle, mode or option added to those
tables is fuzzed from its first day. Properties:

- observations inside the observation space and finite; rewards finite and equal to
  ``-reward_scale * info["cost"]``; info finite; clipped actions give each actuator's force
  at its own limit; truncation after exactly ``n_episode_steps``;
- same seed, same bits; pickling and deepcopy of the single env resume bit for bit;
- a one-car vector env equals the single env of the same seed, step for step;
- the vector envs' autoresets across consecutive terminations and truncations keep every
  car's episode equal to a single env's on that car's road (``road_seed`` at the first
  reset, ``road=vector_env.road(car)`` after each autoreset);
- bad values of every keyword, reset option, action and vector argument raise a
  ValueError or TypeError naming the argument; absurd but finite values are refused the
  same way or give finite results.

Budget: every test runs derandomised with a fixed, small number of examples (the whole
file in well under a minute on one core).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gym_suspension  # noqa: F401  (registers the envs)
from gym_suspension.envs.config import ACTUATOR_MODELS, TRACK_COHERENCES, VehicleConfig
from gym_suspension.envs.env import CONFIG_FIELDS
from gym_suspension.envs.options import OBS_MODES
from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv
from gym_suspension.physics.cost import CostWeights
from gym_suspension.road.random_phase import ROAD_STANDARDS, RoadProfile, road_classes
from gym_suspension.vehicles.elements import TIRE_CONTACTS
from gym_suspension.vehicles.registry import VEHICLES
from gym_suspension.vehicles.semi_active import DAMPER_COMMANDS, DAMPER_FIELDS

# ----- the package's tables ------------------------------------------------------------------
VEHICLE_NAMES = tuple(VEHICLES)
SINGLE = {name: load_env_creator(gym.spec(s.env_id).entry_point) for name, s in VEHICLES.items()}
REGISTERED_VECTOR = {
    name: load_env_creator(gym.spec(s.env_id).vector_entry_point) for name, s in VEHICLES.items()
}
# Every vector env of each vehicle: the registered one, and the quarter car's family twin.
VECTOR: dict[str, tuple[Any, ...]] = {name: (cls,) for name, cls in REGISTERED_VECTOR.items()}
VECTOR["quarter"] = (*VECTOR["quarter"], QuarterCarV1VectorEnv)
SHAPES = {}  # vehicle -> (actuators m, states n, tracks)
for _name, _spec in VEHICLES.items():
    _vehicle = _spec.build(_spec.params())
    SHAPES[_name] = (_vehicle.n_inputs, _vehicle.n_states, _vehicle.n_tracks)
KEYWORDS = tuple(f.name for f in dataclasses.fields(VehicleConfig) if f.name != "vehicle")
WEIGHTS = tuple(f.name for f in dataclasses.fields(CostWeights))

FUZZ = settings(
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def budget(n: int) -> settings:
    return settings(FUZZ, max_examples=n)


def n_actuators(vehicle: str) -> int:
    return SHAPES[vehicle][0]


# ----- strategies of valid configurations ---------------------------------------------------
def positive(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


@st.composite
def per_actuator(draw: Any, m: int, values: st.SearchStrategy[float]) -> Any:
    """One value, or one per actuator as a tuple, a list or an array."""
    if draw(st.booleans()):
        return draw(values)
    items = draw(st.lists(values, min_size=m, max_size=m))
    kind = draw(st.sampled_from((tuple, list, np.array)))
    return kind(items)


@st.composite
def configurations(
    draw: Any,
    vehicles: tuple[str, ...] = VEHICLE_NAMES,
    *,
    nonlinear: bool = True,
    semi_active: bool = True,
    randomised: bool = True,
    max_steps: int = 25,
    noise: bool = True,
) -> tuple[str, dict[str, Any]]:
    """``(vehicle, keyword arguments)`` of a valid, fast configuration (short road)."""
    vehicle = draw(st.sampled_from(vehicles))
    m, _, tracks = SHAPES[vehicle]
    spec = VEHICLES[vehicle]
    kw: dict[str, Any] = {}
    obs_mode = draw(st.sampled_from(OBS_MODES))
    kw["obs_mode"] = obs_mode
    actuators = (
        ACTUATOR_MODELS if semi_active else tuple(a for a in ACTUATOR_MODELS if a != "semi_active")
    )
    actuator = draw(st.sampled_from(actuators))
    kw["actuator"] = actuator
    if actuator == "lag" and draw(st.booleans()):
        kw["actuator_time_constant"] = draw(positive(0.002, 0.5))
    if actuator == "semi_active" and draw(st.booleans()):
        c_max = draw(positive(1.0, 1e4))
        kw["damping_range"] = (draw(positive(0.0, c_max)), c_max)
    if actuator == "semi_active" and draw(st.booleans()):
        kw["damper_command"] = draw(st.sampled_from(DAMPER_COMMANDS))
    if draw(st.booleans()):
        kw["max_force"] = draw(per_actuator(m, positive(1.0, 1e4)))
    if nonlinear:
        kw["bump_stops"] = draw(st.booleans())
        kw["tire_contact"] = draw(st.sampled_from(TIRE_CONTACTS))
        if kw["bump_stops"] and draw(st.booleans()):
            kw["bump_stop_stiffness"] = draw(per_actuator(m, positive(1e3, 1e6)))
    if draw(st.booleans()):
        kw["rattle_space"] = draw(positive(0.003, 0.1))
    if tracks == 2 and draw(st.booleans()):
        kw["track_coherence"] = draw(st.sampled_from(TRACK_COHERENCES))
    standard = draw(st.sampled_from(ROAD_STANDARDS))
    kw["road_standard"] = standard
    kw["road_class"] = draw(st.sampled_from(road_classes(standard)))
    speed, dt = draw(positive(1.0, 40.0)), draw(st.sampled_from((0.005, 0.01, 0.02, 0.05)))
    steps, part = draw(st.integers(1, max_steps)), draw(positive(0.3, 0.7))
    kw.update(speed=speed, dt=dt, road_length=speed * dt * (steps + part))
    kw["n_harmonics"] = draw(st.integers(1, 12))
    if draw(st.booleans()):
        names = draw(st.lists(st.sampled_from(WEIGHTS), unique=True, max_size=len(WEIGHTS)))
        kw["cost_weights"] = {
            w: draw(positive(1e-9, 1e-3) if w == "force" else positive(0.0, 10.0)) for w in names
        }
    if draw(st.booleans()):
        kw["reward_scale"] = draw(positive(1e-3, 100.0))
    if obs_mode == "preview" and draw(st.booleans()):
        kw["preview_distance"] = draw(positive(0.5, 30.0))
        kw["preview_points"] = draw(st.integers(1, 10))
    if obs_mode == "sensors" and noise and draw(st.booleans()):
        kw["sensor_noise"] = (draw(positive(0.0, 1.0)), draw(positive(0.0, 0.01)))
    kw["terminate_on_bump_stop"] = draw(st.booleans())
    kw["terminate_on_liftoff"] = draw(st.booleans())
    if draw(st.integers(0, 4)) == 0:  # vehicles without tyre damping (allowed by the params)
        params = spec.params()
        zero = {f.name: 0.0 for f in dataclasses.fields(params) if f.name.startswith("bt")}
        kw["params"] = dataclasses.replace(params, **zero)
    linear = not kw.get("bump_stops") and kw.get("tire_contact", "bilateral") == "bilateral"
    if randomised and vehicle == "quarter" and linear and draw(st.booleans()):
        params = kw.get("params", spec.params())
        inert = DAMPER_FIELDS[vehicle] if actuator == "semi_active" else ()
        fields = [f for f in params.field_names() if f not in inert]
        chosen = draw(st.lists(st.sampled_from(fields), unique=True, min_size=1, max_size=3))
        ranges = {}
        for name in chosen:
            nominal = getattr(params, name)
            low, high = draw(positive(0.8, 1.0)), draw(positive(1.0, 1.25))
            ranges[name] = (nominal * low, nominal * high)
        kw["param_ranges"] = ranges
    return vehicle, kw


ACTION_ENTRIES = st.one_of(
    st.floats(-1.0, 1.0),
    st.sampled_from((-1.0, 1.0, 0.0, -0.0, 1.0 + 2**-23, -1.0 - 2**-23)),
    positive(-50.0, 50.0),  # out of range: clipped
    st.sampled_from((1e6, -1e6, 1e30, -1e30, 3.4e38, -3.4e38)),  # float32-representable
)


@st.composite
def action_sequences(draw: Any, m: int, min_size: int = 1, max_size: int = 40) -> list[Any]:
    """Actions of ``m`` actuators: float32 or float64 arrays, or lists; some out of range."""
    rows = draw(st.lists(st.lists(ACTION_ENTRIES, min_size=m, max_size=m),
                         min_size=min_size, max_size=max_size))  # fmt: skip
    out = []
    for row in rows:
        kind = draw(st.sampled_from(("f32", "f64", "list")))
        out.append(list(row) if kind == "list" else np.array(row, np.float32 if kind == "f32"
                                                                else np.float64))  # fmt: skip
    return out


SEEDS = st.integers(0, 2**32 - 1)


# ----- helpers ----------------------------------------------------------------------------------
def all_finite(value: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(value, dtype=np.float64))))


def bits(out: tuple) -> tuple:
    """A step (or reset) result as bytes, for bit-for-bit comparisons."""
    if len(out) == 2:
        obs, info = out
        rest: tuple = ()
    else:
        obs, reward, terminated, truncated, info = out
        rest = (np.float64(reward).tobytes(), bool(terminated), bool(truncated))
    items = tuple(sorted((k, np.asarray(v).tobytes()) for k, v in info.items()))
    return (np.asarray(obs).tobytes(), *rest, items)


def clipped(action: Any) -> np.ndarray:
    return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


def check_step(env: Any, action: Any, out: tuple, k: int) -> None:
    """The per-step properties of a single env's step ``k`` (0-based) with ``action``."""
    config = env.unwrapped.config
    obs, reward, terminated, truncated, info = out
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32
    assert all_finite(obs), f"non-finite observation at step {k}: {obs}"
    assert obs in env.observation_space, f"observation outside its space at step {k}: {obs}"
    assert isinstance(reward, float) and math.isfinite(reward), f"reward {reward!r} at step {k}"
    cost = info["cost"]
    assert math.isfinite(cost) and cost >= 0.0, f"cost {cost!r}"
    assert reward == pytest.approx(-config.reward_scale * cost, rel=1e-12, abs=0.0)
    for key, value in info.items():
        assert all_finite(value), f"info[{key!r}] = {value!r} at step {k}"
    assert info["time"] == pytest.approx(k * config.dt, rel=1e-12, abs=1e-15)
    forces = np.atleast_1d(np.asarray(info["force"], dtype=np.float64))
    limits = config.max_forces
    if config.actuator == "semi_active":
        assert np.all(np.abs(forces) <= limits * (1.0 + 1e-9)), (forces, limits)
        c_min, c_max = config.damping_range
        damping = np.asarray(info["damping"])
        assert np.all((c_min * (1 - 1e-12) <= damping) & (damping <= c_max * (1 + 1e-12)))
    elif config.actuator == "ideal":  # each actuator's force at its own limit
        np.testing.assert_allclose(forces, clipped(action) * limits, rtol=1e-6, atol=1e-9)
    else:  # lag: see test_lag_info_force_is_the_clipped_command
        assert np.all(np.abs(forces) <= limits * (1.0 + 1e-9)), (forces, limits)
    assert truncated == (k + 1 >= config.n_episode_steps), (k, config.n_episode_steps)
    if terminated and not config.terminate_on_bump_stop and not config.terminate_on_liftoff:
        raise AssertionError("terminated without opting in")


def run_single(env: Any, seed: int, actions: list[Any]) -> list[tuple]:
    """Reset ``env`` with ``seed`` and step it with ``actions`` (resetting after a done)."""
    out = [env.reset(seed=seed)]
    k = 0
    for a in actions:
        result = env.step(a)
        check_step(env, a, result, k)
        out.append(result)
        k += 1
        if result[2] or result[3]:
            out.append(env.reset())
            k = 0
    return out


def make_single(vehicle: str, kw: dict[str, Any]) -> Any:
    return SINGLE[vehicle](**copy.deepcopy(kw))


# ----- valid configurations: single env ---------------------------------------------------------
@budget(60)
@given(data=st.data(), config=configurations(), seed=SEEDS)
def test_single_env_steps_stay_finite_and_inside_their_spaces(
    data: Any, config: tuple[str, dict[str, Any]], seed: int
) -> None:
    vehicle, kw = config
    env = make_single(vehicle, kw)
    obs, info = env.reset(seed=seed)
    assert obs in env.observation_space and all_finite(obs) and isinstance(info, dict)
    # The observation units are the passive RMS of each state on this road: none may be
    # rounding noise (a state the road leaves unexcited), or its observation is noise too.
    config = env.unwrapped.config
    n_states = config.description.n_states
    n_lag = n_actuators(vehicle) if config.actuator == "lag" else 0  # force states: N
    units = env.unwrapped.passive_rms[: n_states - n_lag]
    assert np.all(units > 1e-12 * units.max()), f"observation units {units}"
    assert env.action_space.shape == (n_actuators(vehicle),)
    T = env.unwrapped.config.n_episode_steps
    actions = data.draw(action_sequences(n_actuators(vehicle), 1, T + 3), label="actions")
    run_single(env, seed, actions)


@budget(10)
@given(data=st.data(), config=configurations(), seed=SEEDS)
def test_lag_info_reports_the_applied_force_and_the_command(
    data: Any, config: tuple[str, dict[str, Any]], seed: int
) -> None:
    """With actuator="lag", info["force_command"] is the command, clipped at each actuator's
    own limit, and info["force"] the force applied at the start of the step: 0 at rest,
    then the first-order lag's exact update f' = e^{-dt/tau} f + (1 - e^{-dt/tau}) u."""
    vehicle, kw = config
    kw = {**kw, "actuator": "lag"}
    kw.pop("damping_range", None)
    kw.pop("damper_command", None)
    env = make_single(vehicle, kw)
    env.reset(seed=seed)
    u = env.unwrapped
    limits = u.config.max_forces
    decay = np.exp(-u.dt / np.asarray(u.config.actuator_time_constant, dtype=float))
    expected = np.zeros_like(limits)
    for k, a in enumerate(data.draw(action_sequences(n_actuators(vehicle), 1, 5))):
        out = env.step(a)
        command = np.atleast_1d(np.asarray(out[4]["force_command"], dtype=np.float64))
        applied = np.atleast_1d(np.asarray(out[4]["force"], dtype=np.float64))
        np.testing.assert_allclose(command, clipped(a) * limits, rtol=1e-6, atol=1e-9,
                                   err_msg=f"command, step {k}")  # fmt: skip
        np.testing.assert_allclose(applied, expected, rtol=1e-9, atol=1e-9 * limits.max(),
                                   err_msg=f"applied force, step {k}")  # fmt: skip
        expected = decay * expected + (1.0 - decay) * command
        if out[2] or out[3]:
            break


@budget(30)
@given(data=st.data(), config=configurations(), seed=SEEDS)
def test_same_seed_same_bits(data: Any, config: tuple[str, dict[str, Any]], seed: int) -> None:
    vehicle, kw = config
    actions = data.draw(action_sequences(n_actuators(vehicle), 1, 30), label="actions")
    first = run_single(make_single(vehicle, kw), seed, actions)
    second = run_single(make_single(vehicle, kw), seed, actions)
    assert [bits(o) for o in first] == [bits(o) for o in second]


@budget(30)
@given(data=st.data(), config=configurations(), seed=SEEDS)
def test_pickle_and_deepcopy_resume_bit_for_bit(
    data: Any, config: tuple[str, dict[str, Any]], seed: int
) -> None:
    vehicle, kw = config
    env = make_single(vehicle, kw)
    env.reset(seed=seed)
    T = env.unwrapped.config.n_episode_steps
    m = n_actuators(vehicle)
    before = data.draw(action_sequences(m, 0, T - 1), label="before")
    after = data.draw(action_sequences(m, 1, 10), label="after")
    for a in before:
        env.step(a)
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for i, a in enumerate(after):
        ref = env.step(a)
        for clone in clones:
            assert bits(clone.step(a)) == bits(ref), f"clone diverged at step {i} after the copy"
        if ref[2] or ref[3]:
            ref = env.reset()
            for clone in clones:
                assert bits(clone.reset()) == bits(ref)


# ----- valid configurations: vector envs ---------------------------------------------------------
def vector_classes(vehicle: str, kw: dict[str, Any]) -> st.SearchStrategy[Any]:
    return st.sampled_from(VECTOR[vehicle])


def make_vector(cls: Any, n: int, kw: dict[str, Any], **extra: Any) -> Any:
    return cls(n, **extra, **copy.deepcopy(kw))


def assert_car_equals(single: tuple, vector: tuple, car: int, where: str) -> None:
    """Car ``car`` of a vector step (or reset) result against a single env's."""
    np.testing.assert_allclose(vector[0][car], single[0], rtol=1e-5, atol=1e-5,
                               err_msg=f"observation, {where}")  # fmt: skip
    if len(single) == 2:
        return
    _, reward, terminated, truncated, info = single
    _, v_reward, v_term, v_trunc, v_info = vector
    assert float(v_reward[car]) == pytest.approx(reward, rel=1e-6, abs=1e-9), where
    assert (bool(v_term[car]), bool(v_trunc[car])) == (terminated, truncated), where
    for key, value in info.items():
        assert key in v_info, f"info key {key!r} missing from the vector env, {where}"
        got = np.asarray(v_info[key][car])
        want = np.asarray(value)
        if want.dtype == bool:
            continue  # the flags decide terminated, compared above
        assert got.shape == np.shape(np.squeeze(want)) or got.size == want.size, (key, where)
        np.testing.assert_allclose(got.reshape(want.shape), want, rtol=1e-5, atol=1e-6,
                                   err_msg=f"info[{key!r}], {where}")  # fmt: skip


def single_road(env: Any, road: Any) -> Any:
    """A vector env's road of a car as the single env takes it (the quarter car's single
    env takes a RoadProfile; the family's vector env gives a one-track TrackRoads)."""
    if isinstance(env.unwrapped, QuarterCarEnv) and not isinstance(road, RoadProfile):
        phases = np.reshape(road.phases, -1)
        return RoadProfile(road.frequencies, road.amplitudes, phases, road.standard,
                           road.road_class, road.speed, road.road_length)  # fmt: skip
    return road


def supported(cls: Any, kw: dict[str, Any]) -> bool:
    """Whether ``cls`` takes ``kw`` (QuarterCarVectorEnv refuses some options by name)."""
    try:
        make_vector(cls, 1, kw).close()
    except ValueError as e:
        if "does not take" in str(e) and "QuarterCar-v1" in str(e):
            return False
        raise
    return True


@budget(40)
@given(data=st.data(), config=configurations(noise=False), seed=SEEDS)
def test_one_car_vector_env_equals_the_single_env(
    data: Any, config: tuple[str, dict[str, Any]], seed: int
) -> None:
    vehicle, kw = config
    cls = data.draw(vector_classes(vehicle, kw), label="vector class")
    if not supported(cls, kw):
        cls = QuarterCarV1VectorEnv
    single = make_single(vehicle, kw)
    vector = make_vector(cls, 1, kw)
    T = single.unwrapped.config.n_episode_steps
    actions = data.draw(action_sequences(n_actuators(vehicle), 1, T + 3), label="actions")
    assert_car_equals(single.reset(seed=seed), vector.reset(seed=seed), 0, "reset")
    assert vector.episode_params[0] == single.unwrapped.episode_params, "episode parameters"
    pending = False
    for k, a in enumerate(actions):
        v_out = vector.step(np.asarray(a, dtype=np.float64)[None])
        if pending:  # NEXT_STEP: the step after a done returns the new episode's start
            out = single.reset()
            assert float(v_out[1][0]) == 0.0 and not (v_out[2][0] or v_out[3][0])
            assert_car_equals(out, v_out, 0, f"autoreset at vector step {k}")
            pending = False
            continue
        out = single.step(a)
        assert_car_equals(out, v_out, 0, f"vector step {k}")
        pending = out[2] or out[3]


@st.composite
def autoreset_cases(draw: Any) -> tuple:
    vehicle, kw = draw(configurations(randomised=False, max_steps=6, noise=False))
    kw["terminate_on_bump_stop"] = draw(st.integers(0, 3)) > 0
    if kw["terminate_on_bump_stop"]:
        kw["rattle_space"] = draw(positive(0.002, 0.03))
    cls = draw(st.sampled_from(VECTOR[vehicle]))
    modes = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]
    mode = draw(st.sampled_from(modes))
    n = draw(st.integers(2, 3))
    n_states = SHAPES[vehicle][1] + (SHAPES[vehicle][0] if kw["actuator"] == "lag" else 0)
    x0 = None
    if draw(st.booleans()):  # kicked cars: bump stops (terminations) at different steps
        x0 = [[draw(positive(-0.1, 0.1)) for _ in range(n_states)] for _ in range(n)]
    road_seeds = draw(st.lists(SEEDS, min_size=n, max_size=n))
    return vehicle, kw, cls, mode, n, x0, road_seeds


@budget(30)
@given(data=st.data(), case=autoreset_cases(), seed=SEEDS)
def test_vector_autoreset_keeps_each_car_equal_to_a_single_env(
    data: Any, case: tuple, seed: int
) -> None:
    vehicle, kw, cls, mode, n, x0, road_seeds = case
    if not supported(cls, kw):
        cls = QuarterCarV1VectorEnv
    vector = make_vector(cls, n, kw, autoreset_mode=mode)
    cars = [make_single(vehicle, kw) for _ in range(n)]
    T = cars[0].unwrapped.config.n_episode_steps
    m = n_actuators(vehicle)
    actions = data.draw(st.lists(action_sequences(m, n, n), min_size=T + 1, max_size=3 * T + 4),
                        label="actions")  # fmt: skip
    options: dict[str, Any] = {"road_seed": road_seeds}
    if x0 is not None:
        options["x0"] = x0
    v_out = vector.reset(seed=seed, options=options)
    for i, car in enumerate(cars):
        car_options = {"road_seed": road_seeds[i]}
        if x0 is not None:
            car_options["x0"] = x0[i]
        assert_car_equals(car.reset(seed=seed, options=car_options), v_out, i, f"reset car {i}")
    pending = [False] * n
    episode = [0] * n
    for k, rows in enumerate(actions):
        A = np.array([np.asarray(r, dtype=np.float64) for r in rows])
        v_out = vector.step(A)
        for i, car in enumerate(cars):
            where = f"car {i}, episode {episode[i]}, vector step {k}"
            if pending[i]:  # NEXT_STEP: the new episode's start, on the car's new road
                pending[i] = False
                episode[i] += 1
                assert float(v_out[1][i]) == 0.0, where
                assert not (v_out[2][i] or v_out[3][i]), where
                start = car.reset(options={"road": single_road(car, vector.road(i))})
                assert_car_equals(start, v_out, i, f"{where} (autoreset)")
                continue
            out = car.step(A[i])
            if not (out[2] or out[3]):
                assert_car_equals(out, v_out, i, where)
                continue
            if mode is AutoresetMode.NEXT_STEP:
                assert_car_equals(out, v_out, i, f"{where} (episode end)")
                pending[i] = True
                continue
            info = v_out[4]
            assert info["_final_obs"][i], where
            final = (info["final_obs"], v_out[1], v_out[2], v_out[3], info["final_info"])
            assert_car_equals(out, final, i, f"{where} (final step)")
            episode[i] += 1
            start = car.reset(options={"road": single_road(car, vector.road(i))})
            assert_car_equals(start, v_out, i, f"{where} (same-step autoreset)")


@budget(8)
@given(config=configurations(randomised=False, noise=False), seed=SEEDS, n=st.integers(1, 3))
def test_vector_envs_pickle_like_the_single_env_or_say_they_do_not(
    config: tuple[str, dict[str, Any]], seed: int, n: int
) -> None:
    vehicle, kw = config
    for cls in VECTOR[vehicle]:
        if not supported(cls, kw):
            continue
        vector = make_vector(cls, n, kw)
        vector.reset(seed=seed)
        A = np.zeros((n, n_actuators(vehicle)))
        vector.step(A)
        for how in (lambda v: pickle.loads(pickle.dumps(v)), copy.deepcopy):
            try:
                clone = how(vector)
            except (TypeError, NotImplementedError) as e:
                assert cls.__name__ in str(e) or "vector env" in str(e), (
                    f"{cls.__name__} cannot be copied and does not say so clearly: {e}"
                )
                continue
            for _ in range(3):
                got, want = clone.step(A), vector.step(A)
                for x, y in zip(got[:4], want[:4], strict=True):
                    assert np.asarray(x).tobytes() == np.asarray(y).tobytes()


# ----- configuration attributes are read-only ---------------------------------------------------
@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_configuration_attributes_are_read_only(vehicle: str) -> None:
    envs = [make_single(vehicle, {"road_length": 2.0})]
    envs += [make_vector(cls, 1, {"road_length": 2.0}) for cls in VECTOR[vehicle]]
    for env in envs:
        for name in CONFIG_FIELDS:  # the keywords but ``road`` (env.road: the episode's road)
            value = getattr(env.config, name)
            with pytest.raises(AttributeError):
                setattr(env, name, value)
                raise AssertionError(f"{type(env).__name__}.{name} = ... accepted and ignored")
            with pytest.raises(AttributeError):
                setattr(env.config, name, value)


# ----- bad inputs ---------------------------------------------------------------------------------
class _Opaque:
    def __repr__(self) -> str:
        return "<opaque>"


NAN, INF = float("nan"), float("inf")
NOT_NUMBERS = ("abc", "1.0", None, _Opaque(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0], {"a": 1},
               b"1", 1j)  # fmt: skip
NON_FINITE = (NAN, INF, -INF, np.float64(NAN), np.float32(INF))
ABSURD = (1e200, -1e200, 1e300, 1.7e308, 10**30)
BOOLS = (True, False, np.bool_(True))
ZERO_D = (np.array(2.0), np.array(0.05), np.array(NAN), np.array(1e200), np.array("abc"))


def bad_positive(extra: tuple = ()) -> tuple[tuple, tuple]:
    """(must refuse, may take) of a real number > 0."""
    return (*NOT_NUMBERS, *NON_FINITE, *BOOLS, -1.0, 0.0, -0.0, -1e-300, -5, *extra), (
        *ABSURD,
        *ZERO_D,
        np.float32(0.04),
        1e-300,
        5e-324,
    )


def bad_int() -> tuple[tuple, tuple]:
    return (*NOT_NUMBERS, *NON_FINITE, *BOOLS, 1.5, 2.0, -1, 0, "3"), (
        10**18,
        2**63,
        10**100,
        np.int64(3),
        np.array(3),
        np.uint8(4),
    )


def bad_choice() -> tuple[tuple, tuple]:
    return ("nope", "", 1, 1.0, None, True, ["state"], _Opaque(), NAN), (
        np.str_("state"),
        np.array("state"),
    )


def bad_flag() -> tuple[tuple, tuple]:
    return (1, 0, 1.0, "True", "yes", None, NAN, [True], _Opaque()), (np.array(True),)


def bad_pair() -> tuple[tuple, tuple]:
    """(must refuse, may take) of a pair of numbers >= 0."""
    refuse = (*NOT_NUMBERS[:4], NAN, -1.0, (NAN, 0.0), (0.0, INF), (-1.0, 0.0), (1.0, 2.0, 3.0),
              ("a", "b"), (True, False), [None, None])  # fmt: skip
    return refuse, ((1e200, 0.0), (0.0, 1e300), np.array([1.0, 2.0]))


# keyword -> (vehicles it applies to, the context it needs, must refuse, may take)
def _families() -> dict[str, tuple[tuple[str, ...], dict[str, Any], tuple, tuple]]:
    every = VEHICLE_NAMES
    two_tracks = tuple(v for v in every if SHAPES[v][2] == 2)
    f: dict[str, tuple[tuple[str, ...], dict[str, Any], tuple, tuple]] = {}
    for name in ("speed", "road_length", "dt", "reward_scale", "rattle_space", "preview_distance"):
        f[name] = (every, {"obs_mode": "preview"} if name.startswith("preview") else {},
                   *bad_positive())  # fmt: skip
    f["max_force"] = (every, {}, *bad_positive(((1.0,) * 7, [], [NAN] * 6, ["a"] * 6)))
    f["actuator_time_constant"] = (every, {"actuator": "lag"}, *bad_positive())
    f["bump_stop_stiffness"] = (every, {"bump_stops": True}, *bad_positive(((1.0,) * 7, [])))
    f["track_coherence"] = (two_tracks, {}, (*bad_positive()[0][:12], 0.5, 2.0, -1.0, "1"),
                            (np.float32(1.0), np.array(1.0), 1, 0))  # fmt: skip
    for name in ("n_harmonics", "preview_points"):
        f[name] = (every, {"obs_mode": "preview"} if name.startswith("preview") else {},
                   *bad_int())  # fmt: skip
    for name in ("obs_mode", "actuator", "tire_contact", "road_standard", "road_class"):
        f[name] = (every, {}, *bad_choice())
    for name in ("terminate_on_bump_stop", "terminate_on_liftoff", "bump_stops"):
        f[name] = (every, {}, *bad_flag())
    f["damping_range"] = (every, {"actuator": "semi_active"},
                          (*bad_pair()[0], (10.0, 1.0), (0.0, 0.0)),
                          bad_pair()[1])  # fmt: skip
    f["damper_command"] = (every, {"actuator": "semi_active"}, *bad_choice())
    f["sensor_noise"] = (every, {"obs_mode": "sensors"}, bad_pair()[0],
                         (*bad_pair()[1], 1e200, np.array(0.1)))  # fmt: skip
    f["cost_weights"] = (every, {}, ("abc", 5, None, _Opaque(), {"nope": 1.0}, {"force": 0.0},
                                     {"body_acc": NAN}, {"body_acc": -1.0}, {"body_acc": "x"},
                                     {"force": INF}, {"susp_defl": True}),
                         ({"body_acc": 1e200}, {"force": 1e300}, {"tire_defl": 1.7e308},
                          {"body_acc": np.array(2.0)}))  # fmt: skip
    f["param_ranges"] = (("quarter",), {}, ("abc", 5, _Opaque(), {"nope": (1.0, 2.0)},
                                            {"ms": (2000.0, 1000.0)}, {"ms": (-1.0, 1.0)},
                                            {"ms": "ab"}, {"ms": (NAN, 1.0)}, {"ms": (1.0,)},
                                            {"bs": (-5.0, 5.0)}, {"ms": (True, 2.0)}),
                         ({"ms": (1.0, 1e200)}, {"kt": (1e-300, 1.0)}, {"ms": (1e300, 1e300)},
                          {"ms": np.array([900.0, 1000.0])}))  # fmt: skip
    f["params"] = (every, {}, ("abc", 5, _Opaque(), {"ms": 1.0}, [1.0]), ())
    f["cost_weighting"] = (every, {}, *bad_choice())
    f["road"] = (every, {}, ("abc", "", 5, NAN, _Opaque(), "bump(height=nan)", "bump(length=0)",
                             "hump(at=1)", "bump(", "iso8608:Z", ["bump()"] * 3, b"bump()"),
                 ("bump(at=0.5)", "paper:C+step(height=0.01,at=1)"))  # fmt: skip
    return f


BAD_KEYWORDS = _families()
DEFAULTS = {f.name: f.default for f in dataclasses.fields(VehicleConfig)}
PARAM_CLASSES = {name: spec.params for name, spec in VEHICLES.items()}


ALIASES = {"cost_weights": ("cost_weights", "cost weight")}


def expect_refusal(fn: Any, name: str, may_take: bool) -> Any:
    """Run ``fn``: a ValueError or TypeError naming ``name``, or (``may_take``) a result."""
    try:
        result = fn()
    except (ValueError, TypeError) as e:
        names = ALIASES.get(name, (name,))
        assert any(n in str(e) for n in names), (
            f"the error does not name {name!r}: {type(e).__name__}: {e}"
        )
        return None
    assert may_take, f"{name}: a bad value was accepted silently"
    return result


def run_briefly(env: Any, seed: int = 0, options: dict[str, Any] | None = None) -> None:
    """Reset and step an env that took an odd value: everything must stay finite."""
    vector = hasattr(env, "num_envs")
    obs, _ = env.reset(seed=seed, options=options)
    assert all_finite(obs)
    for a in (1.0, -1.0, 0.3):
        shape = env.action_space.shape
        out = env.step(np.full(shape, a, dtype=np.float32))
        assert all_finite(out[0]), "non-finite observation"
        assert all_finite(out[1]), f"non-finite reward {out[1]}"
        for key, value in out[4].items():
            if not key.startswith("_") and key not in ("final_obs", "final_info"):
                assert all_finite(value), f"info[{key!r}] = {value!r}"
        if not vector and (out[2] or out[3]):
            env.reset()


@pytest.mark.parametrize("keyword", KEYWORDS)
@budget(20)
@given(data=st.data())
def test_bad_keyword_values_are_refused_by_name(keyword: str, data: Any) -> None:
    if keyword not in BAD_KEYWORDS:  # a new option: at least an opaque object is refused
        vehicles, context, refuse, may = VEHICLE_NAMES, {}, (_Opaque(), NAN, "abc"), ()
    else:
        vehicles, context, refuse, may = BAD_KEYWORDS[keyword]
    vehicle = data.draw(st.sampled_from(vehicles), label="vehicle")
    if keyword == "params":  # another vehicle's parameters
        others = [PARAM_CLASSES[v]() for v in VEHICLE_NAMES if PARAM_CLASSES[v] is not
                  PARAM_CLASSES[vehicle]]  # fmt: skip
        refuse = (*refuse, *others)
    value = data.draw(st.sampled_from((*refuse, *may)), label=keyword)
    may_take = any(value is v for v in may) or (value is None and DEFAULTS.get(keyword, 0) is None)
    kw = {"road_length": 2.0, "n_harmonics": 4, **context, keyword: value}
    cls = data.draw(st.sampled_from((SINGLE[vehicle], *VECTOR[vehicle])), label="class")
    if cls is not SINGLE[vehicle] and not supported(cls, {"road_length": 2.0, **context}):
        cls = QuarterCarV1VectorEnv

    def build() -> Any:
        return cls(**kw) if cls is SINGLE[vehicle] else cls(2, **kw)

    env = expect_refusal(build, keyword, may_take)
    if env is not None:
        run_briefly(env)


def inert_combinations() -> list[tuple[str, dict[str, Any], str]]:
    """(vehicle, keywords, the option that is inert there): valid values, wrong context."""
    out: list[tuple[str, dict[str, Any], str]] = []
    for vehicle in VEHICLE_NAMES:
        m, _, tracks = SHAPES[vehicle]
        for actuator in ACTUATOR_MODELS:
            if actuator != "lag":
                out.append((vehicle, {"actuator": actuator, "actuator_time_constant": 0.05},
                            "actuator_time_constant"))  # fmt: skip
            if actuator != "semi_active":
                out.append((vehicle, {"actuator": actuator, "damping_range": (100.0, 900.0)},
                            "damping_range"))  # fmt: skip
                out.append((vehicle, {"actuator": actuator, "damper_command": "force"},
                            "damper_command"))  # fmt: skip
        out.append((vehicle, {"bump_stop_stiffness": 1e5}, "bump_stop_stiffness"))
        if tracks != 2:
            out.append((vehicle, {"track_coherence": 0.0}, "track_coherence"))
        for mode in OBS_MODES:
            if mode != "preview":
                out.append((vehicle, {"obs_mode": mode, "preview_points": 5}, "preview_points"))
                out.append((vehicle, {"obs_mode": mode, "preview_distance": 5.0},
                            "preview_distance"))  # fmt: skip
            if mode != "sensors":
                out.append((vehicle, {"obs_mode": mode, "sensor_noise": (0.1, 0.001)},
                            "sensor_noise"))  # fmt: skip
        ranges = {"ms": (900.0, 1000.0)}
        if vehicle != "quarter":
            out.append((vehicle, {"param_ranges": ranges}, "param_ranges"))
        else:
            out.append((vehicle, {"bump_stops": True, "param_ranges": ranges}, "param_ranges"))
            for field in DAMPER_FIELDS[vehicle]:
                semi = {"actuator": "semi_active", "param_ranges": {field: (900.0, 1500.0)}}
                out.append((vehicle, semi, "param_ranges"))
    return out


INERT = inert_combinations()


@budget(60)
@given(case=st.sampled_from(INERT), vector=st.booleans())
def test_options_outside_their_context_are_refused(case: tuple, vector: bool) -> None:
    vehicle, kw, name = case
    kw = {"road_length": 2.0, "n_harmonics": 4, **kw}
    classes = VECTOR[vehicle] if vector else (SINGLE[vehicle],)
    for cls in classes:
        try:
            cls(2, **kw) if vector else cls(**kw)
        except (ValueError, TypeError, UserWarning) as e:  # warnings are errors in the suite
            if "does not take" in str(e) and "QuarterCar-v1" in str(e):
                continue  # QuarterCarVectorEnv's own refusal; the family env is tried too
            assert name in str(e), f"{cls.__name__}: the error does not name {name!r}: {e}"
            continue
        raise AssertionError(f"{cls.__name__}({kw}): {name} accepted and ignored")


@budget(12)
@given(vehicle=st.sampled_from(VEHICLE_NAMES), seed=SEEDS)
def test_family_vector_env_draws_param_ranges_per_car_or_refuses_them(
    vehicle: str, seed: int
) -> None:
    if vehicle != "quarter":
        return
    kw = {"road_length": 2.0, "n_harmonics": 4, "param_ranges": {"ms": (300.0, 3000.0)}}
    vector = expect_refusal(lambda: QuarterCarV1VectorEnv(3, **kw), "param_ranges", True)
    if vector is None:
        return
    vector.reset(seed=seed)
    masses = [p.ms for p in vector.episode_params]
    assert len(set(masses)) == 3, f"param_ranges accepted and not drawn: ms = {masses}"


# ----- bad reset options ------------------------------------------------------------------------
def bad_reset_options(n_states: int, n: int | None) -> dict[str, tuple[tuple, tuple]]:
    """option -> (must refuse, may take) for an env of ``n`` cars (None: a single env)."""
    shape_wrong = [0.0] * (n_states + 1)
    x0 = ("abc", _Opaque(), [NAN] * n_states, [INF] * n_states, shape_wrong, [[0.0]], ["a"] *
          n_states, {"a": 1}, np.zeros((2, 2, n_states)), 5j, [None] * n_states)  # fmt: skip
    x0_may = (np.full(n_states, 1e200), np.full(n_states, 1e30), np.full(n_states, 50.0),
              np.array(0.0), 0.0, np.zeros(n_states, np.float32))  # fmt: skip
    seeds = (-1, 1.5, "a", True, np.float64(3.0), _Opaque(), NAN, [1, 2, 3, 4])
    if n is not None:
        seeds = (*seeds, [-1] * n, ["a"] * n, [1.5] * n, [True] * n, [_Opaque()] * n)
    seeds_may = (2**70, np.int64(7), np.array(3), np.uint32(5))
    if n is not None:
        seeds_may = (*seeds_may, [None] * n, np.arange(n), tuple(range(n)))
    out = {"x0": (x0, x0_may), "road_seed": (seeds, seeds_may)}
    out["road"] = (("abc", 5, _Opaque(), [1.0, 2.0]), ())
    if n is not None:
        out["reset_mask"] = (([False] * n, [1] * n, [True] * (n + 1), "abc", NAN), ())
    return out


def env_kinds() -> list[tuple[str, Any, int | None]]:
    kinds: list[tuple[str, Any, int | None]] = [(v, SINGLE[v], None) for v in VEHICLE_NAMES]
    kinds += [(v, cls, 2) for v in VEHICLE_NAMES for cls in VECTOR[v]]
    return kinds


ENV_KINDS = env_kinds()


@pytest.mark.parametrize("option", ("x0", "road_seed", "road", "reset_mask", "options"))
@budget(30)
@given(kind=st.sampled_from(ENV_KINDS), data=st.data())
def test_bad_reset_options_are_refused_by_name(option: str, kind: tuple, data: Any) -> None:
    vehicle, cls, n = kind
    kw = {"road_length": 2.0, "n_harmonics": 4}
    env = cls(**kw) if n is None else cls(n, **kw)
    env.reset(seed=0)
    n_states = SHAPES[vehicle][1]
    if option == "options":
        value = data.draw(st.sampled_from(("abc", 5, [("x0", 0)], {"nope": 1},
                                           {"road_seed": 1, "road": None, "x": 1})))  # fmt: skip
        name = "nope" if isinstance(value, dict) and "nope" in value else "options"
        name = "'x'" if isinstance(value, dict) and "x" in value else name
        expect_refusal(lambda: env.reset(options=value), name, False)
        return
    table = bad_reset_options(n_states, n)
    if option not in table:
        return  # reset_mask: vector envs only
    refuse, may = table[option]
    value = data.draw(st.sampled_from((*refuse, *may)), label=option)
    may_take = any(value is v for v in may)
    result = expect_refusal(lambda: env.reset(seed=1, options={option: value}), option, may_take)
    if result is not None:
        run_briefly(env, 1, {option: value})


# ----- bad actions and vector arguments ---------------------------------------------------------
@budget(40)
@given(kind=st.sampled_from(ENV_KINDS), data=st.data())
def test_bad_actions_are_refused_by_name(kind: tuple, data: Any) -> None:
    vehicle, cls, n = kind
    kw = {"road_length": 2.0, "n_harmonics": 4}
    kw["actuator"] = data.draw(st.sampled_from(ACTUATOR_MODELS), label="actuator")
    try:
        env = cls(**kw) if n is None else cls(n, **kw)
    except ValueError as e:
        assert "does not take" in str(e)
        return
    env.reset(seed=0)
    shape = env.action_space.shape
    bad = (np.full(shape, NAN), np.full(shape, INF), np.full(shape, -INF, np.float32),
           np.zeros(shape[:-1] + (shape[-1] + 1,)), np.zeros((3, 3, 3)), "abc", None, _Opaque(),
           np.full(shape, "a"), np.full(shape, NAN).tolist())  # fmt: skip
    value = data.draw(st.sampled_from(bad), label="action")
    expect_refusal(lambda: env.step(value), "action", False)
    # The env still steps after a refused action.
    out = env.step(np.zeros(shape, np.float32))
    assert all_finite(out[0])


@budget(30)
@given(vehicle=st.sampled_from(VEHICLE_NAMES), data=st.data())
def test_bad_vector_arguments_are_refused_by_name(vehicle: str, data: Any) -> None:
    cls = data.draw(st.sampled_from(VECTOR[vehicle]), label="class")
    name = data.draw(st.sampled_from(("num_envs", "autoreset_mode", "render_mode")))
    values = {
        "num_envs": (0, -1, 1.5, True, "2", None, NAN, _Opaque(), 10**15, 2**64, np.array(2)),
        "autoreset_mode": ("nope", 3, None, 1.5, _Opaque()),
        "render_mode": ("human", "rgb_array", "nope", 1),
    }[name]
    value = data.draw(st.sampled_from(values), label=name)
    args: dict[str, Any] = {"num_envs": 2, name: value}
    expect_refusal(lambda: cls(**args, road_length=2.0, n_harmonics=4), name,
                   value is values[-1] and name == "num_envs")  # fmt: skip
