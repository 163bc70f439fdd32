"""Input validation of the vehicle envs, and what the suite's fuzzer found of the same
families (the last section).

Each test holds for every vehicle, single and vector env, where the option exists there.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from gym_suspension.envs.checks import NUM_ENVS_LIMIT, X0_LIMIT
from gym_suspension.envs.env import FullCarEnv, HalfCarEnv, TrackedVehicleEnv
from gym_suspension.envs.options import MAX_FORCE_LIMIT, REWARD_SCALE_LIMIT
from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv
from gym_suspension.envs.vector import (
    FullCarVectorEnv,
    HalfCarVectorEnv,
    TrackedVehicleVectorEnv,
)
from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv
from gym_suspension.physics.cost import WEIGHT_LIMIT, CostWeights
from gym_suspension.vehicles.actuators import TIME_CONSTANT_RANGE
from gym_suspension.vehicles.elements import BUMP_STOP_STIFFNESS_LIMIT
from gym_suspension.vehicles.full import FullCarParams
from gym_suspension.vehicles.half import HalfCarParams
from gym_suspension.vehicles.quarter_params import QuarterCarParams
from gym_suspension.vehicles.registry import vehicle_spec
from gym_suspension.vehicles.tracked import TrackedVehicleParams

SHORT = {"road_length": 4.0}  # 20 steps
VEHICLES = ("quarter", "half", "full", "tracked")
SINGLE = {"quarter": QuarterCarEnv, "half": HalfCarEnv, "full": FullCarEnv,
          "tracked": TrackedVehicleEnv}  # fmt: skip
FAMILY_VECTOR = {"quarter": QuarterCarV1VectorEnv, "half": HalfCarVectorEnv,
                 "full": FullCarVectorEnv, "tracked": TrackedVehicleVectorEnv}  # fmt: skip
N_STATES = {"quarter": 4, "half": 8, "full": 14, "tracked": 16}
ZERO_TYRE_DAMPING = {
    "quarter": QuarterCarParams(bt=0.0),
    "half": HalfCarParams(btf=0.0, btr=0.0),
    "full": FullCarParams(btf=0.0, btr=0.0),
    "tracked": TrackedVehicleParams(bt=0.0),
}


def make(vehicle: str, kind: str, **kwargs: Any) -> Any:
    """The single env, the family's vector env (2 cars) or QuarterCarVectorEnv (2 cars)."""
    if kind == "single":
        return SINGLE[vehicle](**SHORT, **kwargs)
    if kind == "vector":
        return FAMILY_VECTOR[vehicle](2, **SHORT, **kwargs)
    assert vehicle == "quarter" and kind == "quarter_vector"
    return QuarterCarVectorEnv(2, **SHORT, **kwargs)


# Every env that takes the option: the four vehicles' single and family vector envs, and
# the quarter car's own vector env where it takes the option too.
ENVS = [(v, k) for v in VEHICLES for k in ("single", "vector")]
ENVS_AND_QUARTER_VECTOR = [*ENVS, ("quarter", "quarter_vector")]
IDS = [f"{v}-{k}" for v, k in ENVS]
IDS_AND_QUARTER_VECTOR = [*IDS, "quarter-quarter_vector"]


def zero_actions(env: Any) -> Any:
    return np.zeros(env.action_space.shape, dtype=np.float32)


# ----- item 3: semi-active dampers on a vehicle without tyre damping ---------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS, ids=IDS)
def test_semi_active_without_tyre_damping_is_supported(vehicle: str, kind: str) -> None:
    """The vehicle given is stable; its internal model without the replaced dampers is
    undamped (poles on the imaginary axis), which the dampers close: it is accepted."""
    params = ZERO_TYRE_DAMPING[vehicle]
    env = make(vehicle, kind, actuator="semi_active", params=params)
    config = env.unwrapped._config if kind == "single" else env._config
    assert np.all(config.damper.passive_damping > 0)
    # The observation units are the passive vehicle's, with its dampers: finite.
    assert np.all(np.isfinite(config.passive_rms)) and np.all(config.passive_rms > 0)
    nominal = vehicle_spec(vehicle).build(params)
    b, V = config.damper.passive_damping, config.damper.velocity
    expected = nominal.A + nominal.B @ np.diag(b) @ V
    np.testing.assert_allclose(config.description.A, expected, rtol=0,
                               atol=1e-12 * np.abs(nominal.A).max())  # fmt: skip
    env.reset(seed=0)
    for _ in range(10):
        obs, reward, *_ = env.step(zero_actions(env))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))


def test_an_undamped_vehicle_is_still_refused_with_semi_active_dampers() -> None:
    """No damping at all in the vehicle given: the given vehicle itself is not stable."""
    with pytest.raises(ValueError, match="the half vehicle is not stable open loop"):
        HalfCarEnv(actuator="semi_active", params=HalfCarParams(btf=0.0, btr=0.0, bsf=0.0,
                                                                bsr=0.0), **SHORT)  # fmt: skip


# ----- item 5: param_ranges drawing the damping the semi-active dampers replace ----------
@pytest.mark.parametrize(
    "make_env",
    [
        lambda **kw: QuarterCarEnv(**SHORT, **kw),
        lambda **kw: gym.make("gym_suspension/QuarterCar-v0", **SHORT, **kw),
        lambda **kw: QuarterCarV1VectorEnv(2, **SHORT, **kw),
    ],
    ids=["QuarterCarEnv", "QuarterCar-v0", "QuarterCarV1VectorEnv"],
)
@pytest.mark.parametrize("ranges", [{"bs": (800.0, 1200.0)}, {"ms": (900, 1000), "bs": (1, 2)}])
def test_semi_active_refuses_param_ranges_on_the_replaced_damping(
    make_env: Any, ranges: dict[str, Any]
) -> None:
    match = (r"param_ranges draws \['bs'\].*actuator='semi_active' replaces.*no effect.*"
             r"got param_ranges=")  # fmt: skip
    with pytest.raises(ValueError, match=match):
        make_env(actuator="semi_active", param_ranges=ranges)
    make_env(actuator="ideal", param_ranges=ranges).close()  # the passive damper is there


def test_semi_active_takes_param_ranges_on_other_parameters() -> None:
    env = QuarterCarEnv(actuator="semi_active", param_ranges={"bt": (0.0, 30.0)}, **SHORT)
    env.reset(seed=0)
    assert env.unwrapped.episode_params.bt != QuarterCarParams().bt


# ----- item 6: observation options outside their observation mode ------------------------
OUT_OF_MODE = [
    ({"sensor_noise": (0.1, 0.001)}, "state", "sensors"),
    ({"sensor_noise": 0.1}, "preview", "sensors"),
    ({"sensor_noise": (0.0, 0.01)}, "full", "sensors"),
    ({"preview_distance": 10.0}, "state", "preview"),
    ({"preview_points": 10}, "full", "preview"),
    ({"preview_distance": 5.0, "preview_points": 5}, "sensors", "preview"),
]


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize(("option", "mode", "where"), OUT_OF_MODE)
def test_observation_options_outside_their_mode_are_refused(
    vehicle: str, kind: str, option: dict[str, Any], mode: str, where: str
) -> None:
    name = next(iter(option))
    match = rf"{name} is an option of obs_mode='{where}'.*got {name}=.* with obs_mode='{mode}'"
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, obs_mode=mode, **option)


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
def test_observation_options_at_their_defaults_are_taken_in_every_mode(
    vehicle: str, kind: str
) -> None:
    defaults = {"sensor_noise": (0.0, 0.0), "preview_distance": 20.0, "preview_points": 20}
    for mode in ("state", "preview", "full", "sensors"):
        make(vehicle, kind, obs_mode=mode, **defaults).close()


# ----- item 8: a 0-d array force limit -----------------------------------------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("limit", [np.array(1500.0), np.array(1500), np.float32(1500.0)])
def test_a_0d_array_max_force_is_one_limit(vehicle: str, kind: str, limit: Any) -> None:
    env = make(vehicle, kind, max_force=limit)
    config = env.unwrapped._config if kind == "single" else env._config
    assert config.max_force == 1500.0 and type(config.max_force) is float
    np.testing.assert_array_equal(config.max_forces, 1500.0)


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_a_2d_max_force_is_refused_by_name(vehicle: str) -> None:
    with pytest.raises(ValueError, match=r"max_force must be one number or \d+ \(one per "):
        make(vehicle, "single", max_force=np.full((1, 1), 1500.0))


# ----- item 9: x0 that is not numbers ----------------------------------------------------
ALL_ENVS = [*ENVS_AND_QUARTER_VECTOR]


@pytest.mark.parametrize(("vehicle", "kind"), ALL_ENVS, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize(("x0", "shown"), [("abc", "'abc'"), (object(), "<object object at")])
def test_x0_that_is_not_numbers_is_refused_by_name(
    vehicle: str, kind: str, x0: Any, shown: str
) -> None:
    n = N_STATES[vehicle]
    env = make(vehicle, kind)
    shape = rf"\({n},\)" if kind == "single" else rf"\({n},\) or \(2, {n}\)"
    with pytest.raises(TypeError, match=rf"reset option x0 must be .*{shape}.*got {shown}"):
        env.reset(seed=0, options={"x0": x0})


@pytest.mark.parametrize(("vehicle", "kind"), ALL_ENVS, ids=IDS_AND_QUARTER_VECTOR)
def test_a_wrong_x0_is_shown_short(vehicle: str, kind: str) -> None:
    env = make(vehicle, kind)
    with pytest.raises(ValueError, match=r"reset option x0 must be .*got array of shape") as e:
        env.reset(seed=0, options={"x0": np.full(5000, 0.5)})
    assert len(str(e.value)) < 400


# ----- item 10: road_seed in the family vector envs --------------------------------------
VECTOR_ENVS = [*((v, "vector") for v in VEHICLES), ("quarter", "quarter_vector")]


@pytest.mark.parametrize(("vehicle", "kind"), VECTOR_ENVS, ids=[f"{v}-{k}" for v, k in VECTOR_ENVS])
@pytest.mark.parametrize(
    ("seed", "error", "match"),
    [
        (-1, ValueError, r"road_seed must be >= 0, got -1"),
        (True, TypeError, r"road_seed must be an int, got True"),
        (["a", "b"], TypeError, r"road_seed\[0\] must be an int, got 'a'"),
        ([1.5, 2.5], TypeError, r"road_seed\[0\] must be an int, got 1.5"),
        ([True, False], TypeError, r"road_seed\[0\] must be an int, got True"),
        ([3, -2], ValueError, r"road_seed\[1\] must be >= 0, got -2"),
        ([1, 2, 3], ValueError, r"road_seed must be one int or a sequence of 2"),
    ],
)
def test_vector_env_road_seed_is_checked_as_the_single_env_checks_it(
    vehicle: str, kind: str, seed: Any, error: type[Exception], match: str
) -> None:
    env = make(vehicle, kind)
    with pytest.raises(error, match=match):
        env.reset(seed=0, options={"road_seed": seed})
    env.reset(seed=0, options={"road_seed": [3, None]})  # still taken


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_single_env_road_seed_errors(vehicle: str) -> None:
    env = make(vehicle, "single")
    for seed, error, match in [(-1, ValueError, ">= 0"), (True, TypeError, "an int")]:
        with pytest.raises(error, match=rf"road_seed must be {match}, got {seed!r}"):
            env.reset(options={"road_seed": seed})


# ----- item 11: finite but absurd magnitudes ----------------------------------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("limit", [1e200, 1.5e7, (1e3, 1e200)])
def test_an_absurd_max_force_is_refused(vehicle: str, kind: str, limit: Any) -> None:
    if isinstance(limit, tuple):
        if vehicle == "quarter":
            pytest.skip("one actuator")
        m = vehicle_spec(vehicle).build(vehicle_spec(vehicle).params()).n_inputs
        limit = (1e3,) * (m - 1) + (1e200,)
    match = r"max_force(\[\d+\])? must be <= 1e7 N .*got (15000000\.0|1e\+200)"
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, max_force=limit)


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("value", [1e200, -2e7])
def test_an_absurd_x0_is_refused(vehicle: str, kind: str, value: float) -> None:
    env = make(vehicle, kind)
    x0 = np.zeros(N_STATES[vehicle])
    x0[1] = value
    with pytest.raises(ValueError, match=r"reset option x0 must be .*\|x0\| <= 1e7"):
        env.reset(seed=0, options={"x0": x0})


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("extra", [{}, {"bump_stops": True}, {"actuator": "lag"}])
def test_the_largest_values_taken_keep_the_arithmetic_finite(
    vehicle: str, kind: str, extra: dict[str, Any]
) -> None:
    if kind == "quarter_vector" and extra:
        pytest.skip("QuarterCarVectorEnv is linear with the ideal actuator")
    env = make(vehicle, kind, max_force=MAX_FORCE_LIMIT, **extra)
    n = (env.unwrapped if kind == "single" else env)._config.description.n_states
    x0 = np.full(n, X0_LIMIT)  # the lag's force states too
    env.reset(seed=0, options={"x0": x0})
    action = np.ones(env.action_space.shape, dtype=np.float32)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(action)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        assert np.all(np.isfinite(info["cost"]))


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_harmonics": 10**18}, r"n_harmonics must be <= 20000, got 1000000000000000000"),
        ({"obs_mode": "preview", "preview_points": 10**6}, r"preview_points must be <= 1000"),
        ({"obs_mode": "preview", "preview_distance": 1.7e308}, r"preview_distance must be <= 1e4"),
        (
            {"obs_mode": "preview", "preview_distance": 5e-324},
            r"preview_distance / preview_points \(the spacing of the preview points\) must be "
            r">= 1e-6 m, got preview_distance=5e-324 with preview_points=20",
        ),
    ],
)
def test_absurd_sizes_are_refused(
    vehicle: str, kind: str, kwargs: dict[str, Any], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, **kwargs)


@pytest.mark.parametrize(
    ("ranges", "match"),
    [
        ({"ms": (1.0, 1e200)}, r"param_ranges\['ms'\] = \(1.0, 1e\+200\): .*not stable"),
        ({"ms": (-1.0, 1.0)}, r"param_ranges\['ms'\] = \(-1.0, 1.0\): .*ms must be > 0"),
    ],
)
def test_param_ranges_whose_ends_cannot_be_built_are_refused_by_name(
    ranges: dict[str, Any], match: str
) -> None:
    for make_env in (QuarterCarEnv, lambda **kw: QuarterCarVectorEnv(2, **kw)):
        with pytest.raises(ValueError, match=match):
            make_env(**SHORT, param_ranges=ranges)


# ===== Fuzzer findings ====================================================================
# tests/gym_suspension/test_fuzz.py found these once the items above were fixed: the same
# families (an absurd value refused with a misleading error or none, finite values that
# overflow, an observation unit that is rounding).
def config_of(env: Any, kind: str) -> Any:
    return env.unwrapped._config if kind == "single" else env._config


def run_finite(env: Any, x0: Any = None, action: float = 1.0, steps: int = 5) -> list[Any]:
    """Reset (``x0``) and step at ``action``: observations, rewards and costs stay finite."""
    env.reset(seed=0, options=None if x0 is None else {"x0": x0})
    infos = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            np.full(env.action_space.shape, action, np.float32)
        )
        # Finite in float32 too: RL libraries store rewards so.
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(np.float32(reward))), reward
        assert np.all(np.isfinite(info["cost"]))
        infos.append(info)
        if np.any(terminated) or np.any(truncated):
            break
    return infos


# ----- actuator_time_constant outside its physical range ----------------------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("tau", [1e200, 2e3, 5e-6, 1e-200])
def test_an_absurd_actuator_time_constant_is_refused_with_its_range(
    vehicle: str, kind: str, tau: float
) -> None:
    """It was refused as 'not stable open loop (pole -1e-200+0j ...)', naming no option."""
    match = rf"actuator_time_constant must be in \[1e-05, 1000\] s .*got {re.escape(repr(tau))}"
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, actuator="lag", actuator_time_constant=tau)


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("tau", [*TIME_CONSTANT_RANGE, np.array(0.05)], ids=["low", "high", "0d"])
def test_actuator_time_constants_in_range_are_taken_and_step_finite(
    vehicle: str, kind: str, tau: Any
) -> None:
    env = make(vehicle, kind, actuator="lag", actuator_time_constant=tau, dt=0.05)
    value = config_of(env, kind).actuator_time_constant
    assert value == float(tau) and type(value) is float
    run_finite(env)


# ----- bump_stop_stiffness: a 0-d array, and an upper bound --------------------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS, ids=IDS)
def test_a_0d_array_bump_stop_stiffness_is_one_value(vehicle: str, kind: str) -> None:
    """It raised 'TypeError: len() of unsized object'."""
    env = make(vehicle, kind, bump_stops=True, bump_stop_stiffness=np.array(1e5))
    config = config_of(env, kind)
    assert config.bump_stop_stiffness == (1e5,) * config.description.n_inputs


@pytest.mark.parametrize(("vehicle", "kind"), ENVS, ids=IDS)
@pytest.mark.parametrize("stiffness", [1e200, 1.5e8, "one station"])
def test_an_absurd_bump_stop_stiffness_is_refused_with_the_bound(
    vehicle: str, kind: str, stiffness: Any
) -> None:
    """1e200 N/m was taken, then the event-driven step failed ('Maximum allowed size')."""
    if stiffness == "one station":
        m = vehicle_spec(vehicle).build(vehicle_spec(vehicle).params()).n_inputs
        stiffness = [1e5] * (m - 1) + [1e200]
    match = r"bump_stop_stiffness must be a finite number > 0 and <= 1e8 N/m.*got"
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, bump_stops=True, bump_stop_stiffness=stiffness)


@pytest.mark.parametrize(("vehicle", "kind"), ENVS, ids=IDS)
def test_the_stiffest_bump_stops_taken_engage_and_step(vehicle: str, kind: str) -> None:
    env = make(vehicle, kind, bump_stops=True, bump_stop_stiffness=BUMP_STOP_STIFFNESS_LIMIT,
               rattle_space=0.003, dt=0.05)  # fmt: skip
    x0 = np.zeros(N_STATES[vehicle])
    x0[0] = 0.01  # every suspension 7 mm into its stop (quarter: deflection; others: heave)
    infos = run_finite(env, x0, action=0.0, steps=3)
    assert np.all(infos[0]["bump_stop"])


# ----- num_envs -------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", [QuarterCarVectorEnv, *FAMILY_VECTOR.values()],
                         ids=lambda c: c.__name__)  # fmt: skip
@pytest.mark.parametrize("num_envs", [10**15, 2**64, NUM_ENVS_LIMIT + 1])
def test_an_absurd_num_envs_is_refused_with_the_limit(cls: Any, num_envs: int) -> None:
    """10**15 cars raised numpy's MemoryError ('Unable to allocate 14.2 PiB')."""
    match = rf"num_envs must be <= 2\*\*20 = 1048576 \(a fixed cap.*got {num_envs}"
    with pytest.raises(ValueError, match=match):
        cls(num_envs, **SHORT)


# ----- reward_scale and cost_weights: bounds that keep the reward finite -------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"reward_scale": 1.7e308}, r"reward_scale must be <= 1e4 .*got 1.7e\+308"),
        ({"reward_scale": 2e4}, r"reward_scale must be <= 1e4 .*got 20000.0"),
        ({"cost_weights": {"force": 1e300}}, r"cost weight 'force' must be <= 1e6 .*got 1e\+300"),
        ({"cost_weights": {"body_acc": 1e200}}, r"cost weight 'body_acc' must be <= 1e6"),
        ({"cost_weights": {"tire_defl": 1.7e308}}, r"cost weight 'tire_defl' must be <= 1e6"),
    ],
)
def test_an_absurd_reward_scale_or_weight_is_refused_with_the_bound(
    vehicle: str, kind: str, kwargs: dict[str, Any], match: str
) -> None:
    """They were taken, and the first step's reward was -inf."""
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, **kwargs)


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(CostWeights)])
def test_cost_weights_refuse_a_weight_above_the_bound(name: str) -> None:
    with pytest.raises(ValueError, match=rf"cost weight '{name}' must be <= 1e6 .*got 10000000.0"):
        CostWeights(**{name: 1e7})
    assert getattr(CostWeights(**{name: WEIGHT_LIMIT}), name) == WEIGHT_LIMIT


WORST_EXTRAS = [
    {},
    {"bump_stops": True, "bump_stop_stiffness": BUMP_STOP_STIFFNESS_LIMIT, "rattle_space": 1e-3},
    {"actuator": "lag", "actuator_time_constant": TIME_CONSTANT_RANGE[0]},
]


@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("extra", WORST_EXTRAS, ids=["ideal", "stiffest-stops", "fastest-lag"])
def test_every_bound_at_once_keeps_rewards_finite(
    vehicle: str, kind: str, extra: dict[str, Any]
) -> None:
    """x0, max_force, the weights, reward_scale and the stops all at their bounds."""
    if kind == "quarter_vector" and extra.get("bump_stops"):
        pytest.skip("QuarterCarVectorEnv takes no bump stops")
    weights = {f.name: WEIGHT_LIMIT for f in dataclasses.fields(CostWeights)}
    env = make(vehicle, kind, max_force=MAX_FORCE_LIMIT, cost_weights=weights,
               reward_scale=REWARD_SCALE_LIMIT, road_class="E", **extra)  # fmt: skip
    n = config_of(env, kind).description.n_states
    alternating = np.where(np.arange(n) % 2 == 0, X0_LIMIT, -X0_LIMIT)
    for x0 in (np.full(n, X0_LIMIT), alternating):
        for sign in (1.0, -1.0):
            run_finite(env, sign * x0, action=sign, steps=3)


# ----- a tiny speed ------------------------------------------------------------------------------
@pytest.mark.parametrize(("vehicle", "kind"), ENVS_AND_QUARTER_VECTOR, ids=IDS_AND_QUARTER_VECTOR)
@pytest.mark.parametrize("kwargs", [{"speed": 1e-300}, {"speed": 1e-300, "dt": 1e-300}],
                         ids=["speed", "speed-and-dt"])  # fmt: skip
def test_a_tiny_speed_is_refused_naming_speed_and_the_limit(
    vehicle: str, kind: str, kwargs: dict[str, Any]
) -> None:
    """It said 'shorten road_length or increase dt' (speed*dt underflowing to 0 raised
    ZeroDivisionError)."""
    match = (
        r"an episode of \S+ steps \(road_length / \(speed \* dt\) = 4.0 / \(1e-300 \* "
        r".*\)\) is too long \(at most 1e7 steps\); shorten road_length or increase speed"
    )
    with pytest.raises(ValueError, match=match):
        make(vehicle, kind, **kwargs)


# ----- a state the road leaves unexcited: its observation unit -----------------------------
# The tracked vehicle's stations are evenly spaced: a one-harmonic road whose wavelength
# (road_length) divides the spacing excites every station in phase, so pitch and pitch rate
# stay 0 and their passive RMS was rounding (~1e-19).
UNEXCITED_PITCH = [
    {"speed": 15.0, "road_length": 0.75, "n_harmonics": 1},
    {"speed": 1.0, "dt": 0.005, "road_length": 0.0075, "n_harmonics": 1},
]
PITCH, PITCH_RATE, HEAVE, HEAVE_RATE = 1, 9, 0, 8  # TrackedVehicle-v0's state order


@pytest.mark.parametrize("kwargs", UNEXCITED_PITCH, ids=["0.75m", "0.0075m"])
def test_an_unexcited_state_has_a_physical_unit(kwargs: dict[str, Any]) -> None:
    env = TrackedVehicleEnv(**kwargs)
    states = env.unwrapped.vehicle.states
    assert (states[PITCH], states[PITCH_RATE]) == ("pitch", "pitch_rate")
    units = env.unwrapped.passive_rms
    # Pitch (rad) in the order of heave (m) over the half length, not ~1e-13 of it.
    assert units[PITCH] > 1e-3 * units[HEAVE] and units[PITCH_RATE] > 1e-3 * units[HEAVE_RATE]
    obs, _ = env.reset(seed=0)
    for _ in range(env.unwrapped.config.n_episode_steps):
        # The passive vehicle's pitch stays 0 (rounding): its observation ~0, not noise.
        assert abs(obs[PITCH]) < 1e-3 and abs(obs[PITCH_RATE]) < 1e-3, obs
        obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))


@pytest.mark.parametrize("kwargs", UNEXCITED_PITCH, ids=["0.75m", "0.0075m"])
@pytest.mark.parametrize("action", [0.0, 0.3])
def test_a_one_car_vector_env_agrees_on_an_unexcited_state(
    kwargs: dict[str, Any], action: float
) -> None:
    """The one-car vector env differed from the single env by 26 % in the pitch entry."""
    single, vector = TrackedVehicleEnv(**kwargs), TrackedVehicleVectorEnv(1, **kwargs)
    obs, _ = single.reset(seed=5)
    batch, _ = vector.reset(seed=5)
    a = np.full(single.action_space.shape, action, np.float32)
    for _ in range(single.unwrapped.config.n_episode_steps):
        np.testing.assert_allclose(batch[0], obs, rtol=1e-5, atol=1e-6)
        assert np.all(np.abs(obs) <= 50.0)
        obs, *_ = single.step(a)
        batch, *_ = vector.step(a[None])


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("coherence", [None, 1.0])
def test_excited_states_keep_their_passive_rms_as_unit(vehicle: str, coherence: Any) -> None:
    """The floor moves no unit of a state the road excites (the defaults' numbers hold)."""
    if coherence is not None and vehicle != "full":
        pytest.skip("track_coherence: two-track vehicles only")
    kw = {} if coherence is None else {"track_coherence": coherence}
    config = SINGLE[vehicle](**kw).unwrapped._config
    model = config.passive_model
    raw = model.passive_rms(config.amplitudes, coherent_tracks=config.coherent_tracks)["states"]
    units = config.vehicle_rms["states"]
    excited = raw >= 1e-6 * units
    np.testing.assert_array_equal(units[excited], raw[excited])
    if coherence is not None:  # identical tracks leave roll (and its rate) unexcited
        assert np.sum(~excited) == 2
