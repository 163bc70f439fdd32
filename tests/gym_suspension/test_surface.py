"""One public surface: the same read-only ``env.unwrapped`` attributes for every env id.

Walks the docs' table ("What every env exposes", docs/environments.md) for every id through
``gym.make``: each attribute's type, its value against the resolved configuration, that
it cannot be assigned, and that ``cost_matrices()`` are the matrices the reward is made of.
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.env import CONFIG_FIELDS
from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.road.tracks import TrackRoads
from gym_suspension.vehicles.description import LinearVehicle

IDS = [gym_suspension.ENV_ID, *gym_suspension.VEHICLE_ENV_IDS.values()]
LATER_IDS = [i for i in gym_suspension.FAMILY_ENV_IDS if i not in IDS]
"""The vehicles' later versions (the same classes, other registered defaults): in the tests
of the configuration, the info layout and the cost only."""
SHORT = {"road_length": 20.0}  # 100 steps

# name -> the type every env gives (before reset; ``road`` and ``state`` after it).
CONFIG_SURFACE: dict[str, type | tuple[type, ...]] = {
    "dt": float,
    "speed": float,
    "max_force": (float, tuple),
    "obs_mode": str,
    "road_length": float,
    "rattle_space": float,
}


def make(env_id: str, **kwargs: Any) -> Any:
    return gym.make(env_id, **{**SHORT, **kwargs}).unwrapped


def road_type(env_id: str) -> type:
    """The quarter car keeps v0's RoadProfile; the other vehicles ride TrackRoads."""
    return RoadProfile if env_id == gym_suspension.ENV_ID else TrackRoads


@pytest.mark.parametrize("env_id", [*IDS, *LATER_IDS])
def test_configuration_attributes_are_the_resolved_configuration(env_id: str) -> None:
    env = make(env_id, speed=16.0, dt=0.005, rattle_space=0.07, obs_mode="preview")
    config = env.config
    assert isinstance(config, VehicleConfig)
    for name, kind in CONFIG_SURFACE.items():
        value = getattr(env, name)
        assert isinstance(value, kind), name
        assert value == getattr(config, name), name
    assert (env.dt, env.speed, env.rattle_space, env.obs_mode) == (0.005, 16.0, 0.07, "preview")
    assert env.road_length == 20.0 and env.max_force == 2000.0
    # Every field but the vehicle's name (env.vehicle is its description).
    for name in CONFIG_FIELDS:
        assert getattr(env, name) == getattr(config, name), name
    assert type(env.params) is type(config.params) and env.params == config.params
    assert env.n_episode_steps == config.n_episode_steps == 250  # 20 m at 16 m/s, 5 ms
    assert isinstance(env.n_episode_steps, int)


@pytest.mark.parametrize("env_id", IDS)
def test_max_force_is_what_the_configuration_holds(env_id: str) -> None:
    """One number for every actuator (a float), or one per actuator (a tuple); the (m,)
    array of limits is ``max_forces`` either way."""
    env = make(env_id)
    m = env.vehicle.n_inputs
    assert env.max_force == 2000.0 and isinstance(env.max_force, float)
    np.testing.assert_array_equal(env.max_forces, np.full(m, 2000.0))
    limits = tuple(1000.0 + 100.0 * i for i in range(m))
    env = make(env_id, max_force=list(limits))
    assert env.max_force == limits and isinstance(env.max_force, tuple)
    np.testing.assert_array_equal(env.max_forces, limits)
    env.max_forces[0] = -1.0  # a copy
    assert env.max_forces[0] == limits[0]


@pytest.mark.parametrize("env_id", IDS)
def test_vehicle_road_state_and_episode_parameters(env_id: str) -> None:
    env = make(env_id)
    v = env.vehicle
    assert isinstance(v, LinearVehicle)
    n, m, q = v.n_states, v.n_inputs, v.n_contacts
    assert v.A.shape == (n, n) and v.B.shape == (n, m) and v.E.shape == (n, q)
    assert v.C.shape == (v.n_outputs, n) and v.Du.shape == (v.n_outputs, m)
    assert len(v.states) == n and len(v.inputs) == m and len(v.contacts) == q
    assert env.action_space.shape == (m,)
    assert env.road is None  # before the first reset
    assert env.episode_params == env.params
    env.reset(seed=0, options={"road_seed": 4})
    assert isinstance(env.road, road_type(env_id))
    np.testing.assert_array_equal(env.road.phases, env.road_from_seed(4).phases)
    state = env.state
    assert isinstance(state, np.ndarray) and state.dtype == np.float64 and state.shape == (n,)
    state[:] = 1.0  # a copy: the env's state does not move
    assert not np.array_equal(env.state, state)
    assert env.episode_params == env.params  # no param_ranges: the nominal parameters


def test_quarter_car_episode_parameters_follow_param_ranges() -> None:
    env = make(gym_suspension.ENV_ID, param_ranges={"ms": (800.0, 1200.0)})
    env.reset(seed=0)
    drawn = env.episode_params
    assert drawn != env.params and 800.0 <= drawn.ms <= 1200.0
    assert env.params.ms == 972.2  # nominal


@pytest.mark.parametrize("env_id", IDS)
def test_assigning_max_force_raises(env_id: str) -> None:
    """``env.unwrapped.max_force = 1`` raises: an assignment that landed in the instance
    would be ignored (the step keeps the limit it was built with)."""
    env = gym.make(env_id, **SHORT)
    with pytest.raises(AttributeError, match="max_force is part of the configuration"):
        env.unwrapped.max_force = 1
    assert env.unwrapped.max_force == 2000.0


@pytest.mark.parametrize("env_id", IDS)
def test_configuration_is_read_only(env_id: str) -> None:
    """Every configuration field, with one error naming the way to change it."""
    env = make(env_id)
    for name in CONFIG_FIELDS:
        before = getattr(env, name)
        with pytest.raises(AttributeError, match=rf"fixed at construction.*gym\.make\(.*{name}="):
            setattr(env, name, before)
        with pytest.raises(AttributeError, match="fixed at construction"):
            delattr(env, name)
        assert name not in vars(env)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(env.action_space.shape, np.float32))
    np.testing.assert_allclose(info["force"], env.max_forces)  # still the built limit


@pytest.mark.parametrize("env_id", IDS)
def test_derived_attributes_are_read_only(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    for name in ("config", "vehicle", "road", "episode_params", "state", "n_episode_steps",
                 "max_forces"):  # fmt: skip
        with pytest.raises(AttributeError):
            setattr(env, name, None)
        assert name not in vars(env)


def test_mutable_configuration_values_come_as_copies() -> None:
    env = make(gym_suspension.ENV_ID, param_ranges={"ms": (800.0, 1200.0)})
    env.param_ranges["ms"] = (1.0, 2.0)
    assert env.config.param_ranges == {"ms": (800.0, 1200.0)}


@pytest.mark.parametrize("env_id", IDS)
def test_quarter_car_values_and_info_keys_are_v0s(env_id: str) -> None:
    """The quarter car keeps v0's scalar info; the vehicles report arrays per actuator."""
    env = make(env_id)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    scalar = env_id == gym_suspension.ENV_ID
    for key in ("force", "road_height", "road_velocity"):
        assert isinstance(info[key], float if scalar else np.ndarray), key
    assert "force_command" not in info  # the ideal actuator: the force is the command
    if scalar:
        assert "body_acc" in info and isinstance(env.last_force, float)


FAMILY_IDS = list(gym_suspension.FAMILY_ENV_IDS)


@pytest.mark.parametrize("env_id", FAMILY_IDS)
def test_the_family_shares_one_info_layout(env_id: str) -> None:
    """Every family id (QuarterCar-v1 included): time and cost, the applied force per
    actuator, one float per named output, the road under every contact, the limit flags;
    the same keys and types in the vector env, one row per vehicle."""
    env = make(env_id)
    v = env.vehicle
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    expected = ["time", "cost", "force", *v.outputs, "road_height", "road_velocity",
                "bump_stop", "tire_liftoff"]  # fmt: skip
    assert list(info) == expected
    assert info["force"].shape == (v.n_inputs,) and info["force"].dtype == np.float64
    for key in ("road_height", "road_velocity"):
        assert info[key].shape == (v.n_contacts,), key
    for key in ("time", "cost", *v.outputs):
        assert type(info[key]) is float, key
    assert isinstance(env.road, TrackRoads)
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **SHORT)
    envs.reset(seed=0)
    _, _, _, _, vinfo = envs.step(np.zeros(envs.action_space.shape, np.float32))
    assert [k for k in vinfo if not k.startswith("_")] == expected
    assert vinfo["force"].shape == (3, v.n_inputs)
    envs.close()


def test_quarter_car_v1_is_the_family_quarter_vehicle_and_v0_points_to_it() -> None:
    """QuarterCar-v1 and v0 step the same physics: on the same road their costs agree; v0's
    gym.make tells that v1 exists (Gymnasium's notice)."""
    with pytest.warns(DeprecationWarning, match="QuarterCar-v0 is out of date.*v1"):
        old = gym.make(gym_suspension.ENV_ID, **SHORT)
    new = gym.make(gym_suspension.VEHICLE_ENV_IDS["quarter"], **SHORT)
    assert type(new.unwrapped).__module__ == "gym_suspension.envs.env"
    old.reset(seed=3)
    new.reset(seed=3)
    for _ in range(50):
        a = np.array([0.3], np.float32)
        _, r_old, _, _, i_old = old.step(a)
        _, r_new, _, _, i_new = new.step(a)
        assert r_new == r_old and i_new["body_acc"] == i_old["body_acc"]
        assert i_new["force"][0] == i_old["force"]


def recomputed_cost(env: Any, x: np.ndarray, u: np.ndarray, r: np.ndarray) -> float:
    """``x'Qx + 2x'Nu + u'Ru`` plus the road terms, from the env's matrices."""
    Q, N, R = env.cost_matrices()
    Sxr, Sur, Srr = env.road_cost_matrices()
    return float(x @ Q @ x + 2 * x @ N @ u + u @ R @ u
                 + 2 * x @ Sxr @ r + 2 * u @ Sur @ r + r @ Srr @ r)  # fmt: skip


@pytest.mark.parametrize("env_id", [*IDS, *LATER_IDS])
@pytest.mark.parametrize("actuator", ["ideal", "lag"])
def test_cost_matrices_give_the_reward(env_id: str, actuator: str) -> None:
    """reward = -reward_scale * cost, the cost from the state at the start of the step and
    the force command (N) with ``cost_matrices()`` (and the road terms)."""
    env = make(env_id, actuator=actuator, reward_scale=3.0)
    n, m = env.vehicle.n_states, env.vehicle.n_inputs
    Q, N, R = env.cost_matrices()
    assert Q.shape == (n, n) and N.shape == (n, m) and R.shape == (m, m)
    np.testing.assert_array_equal(Q, Q.T)
    Q[:] = 0.0  # copies
    assert np.any(env.cost_matrices()[0])
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    key = "force_command" if actuator == "lag" else "force"
    for _ in range(5):
        x = env.state
        action = rng.uniform(-1.2, 1.2, m).astype(np.float32)
        _, reward, _, _, info = env.step(action)
        u = np.atleast_1d(info[key])
        np.testing.assert_array_equal(u, np.clip(action.astype(float), -1, 1) * env.max_forces)
        cost = recomputed_cost(env, x, u, np.atleast_1d(info["road_height"]))
        assert info["cost"] == pytest.approx(cost, rel=1e-9, abs=1e-15)
        assert reward == pytest.approx(-3.0 * info["cost"], rel=1e-15)


def readme_surface() -> list[str]:
    """The attribute names of the docs' table "What every env exposes"."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "environments.md").read_text()
    section = text.split("## What every env exposes", 1)[1]
    table = next(block for block in section.split("\n\n") if block.startswith("|"))
    names = []
    for row in table.splitlines()[2:]:
        first = row.split("|")[1]
        names += [n.removesuffix("()") for n in re.findall(r"`([a-z_]+(?:\(\))?)`", first)]
    return names


@pytest.mark.parametrize("env_id", IDS)
def test_every_attribute_of_the_docs_table_exists(env_id: str) -> None:
    names = readme_surface()
    assert {"dt", "max_force", "max_forces", "config", "state", "cost_matrices"} <= set(names)
    env = make(env_id)
    env.reset(seed=0)
    for name in names:
        assert getattr(env, name) is not None, name


@pytest.mark.parametrize("env_id", IDS)
def test_vector_envs_configuration_is_read_only(env_id: str) -> None:
    """The same mechanism on the vector envs (the quarter car's and the family's)."""
    envs = [gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)]
    if env_id == gym_suspension.ENV_ID:
        from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv

        envs.append(QuarterCarV1VectorEnv(2, **SHORT))
    for env in envs:
        env = env.unwrapped
        for name in CONFIG_FIELDS:
            assert getattr(env, name) == getattr(env.config, name), name
            with pytest.raises(
                AttributeError, match=rf"fixed at construction.*make_vec\(.*{name}="
            ):
                setattr(env, name, getattr(env, name))
            assert name not in vars(env)
