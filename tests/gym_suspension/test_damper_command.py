"""The semi-active env's ``damper_command`` option: what the action sets (docs/semi_active.md)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from baselines.semi_active import ContinuousSkyhookPolicy
from baselines.semi_active_best import closest_damping
from gym_suspension.envs.env import HalfCarEnv, VehicleEnv
from gym_suspension.envs.quarter_env import QuarterCarEnv as QuarterCarV0
from gym_suspension.envs.vector import VehicleVectorEnv
from gym_suspension.vehicles.semi_active import (
    DAMPER_COMMANDS,
    action_of_damping,
    damping_of_command,
    damping_of_force_demand,
)

SEMI = {"actuator": "semi_active"}
FORCE = {**SEMI, "damper_command": "force"}
SHORT = {"road_length": 10.0}  # 50 steps


class Q(VehicleEnv):
    VEHICLE = "quarter"


class QV(VehicleVectorEnv):
    VEHICLE = "quarter"


def test_the_default_command_is_the_damping_and_other_actuators_have_none():
    assert Q(**SEMI, **SHORT).damper_command == "damping"
    assert Q(**FORCE, **SHORT).config.damper.command == "force"
    assert Q(**SHORT).damper_command is None
    assert DAMPER_COMMANDS == ("damping", "force")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({**SEMI, "damper_command": "torque"}, r"damper_command must be one of \('damping', "
                                               r"'force'\), got 'torque'"),
        ({**SEMI, "damper_command": 1}, r"damper_command must be one of .*got 1"),
        ({**SEMI, "damper_command": ["force"]}, r"damper_command must be one of .*\['force'\]"),
        ({"damper_command": "force"}, r"damper_command is an option of actuator='semi_active'; "
                                      r"got damper_command='force' with actuator='ideal'"),
        ({"actuator": "lag", "damper_command": "damping"}, r"damper_command is an option.*'lag'"),
    ],
)  # fmt: skip
def test_bad_damper_commands_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Q(**kwargs, **SHORT)


def test_quarter_car_v0_keeps_its_surface():
    """v0 takes the semi-active damper as it was; the force command is v1's."""
    assert QuarterCarV0(**SEMI, **SHORT).damper_command == "damping"
    with pytest.raises(ValueError, match=r"QuarterCar-v0 does not take damper_command='force'"):
        QuarterCarV0(**FORCE, **SHORT)


def test_the_force_command_realises_the_closest_dissipative_force():
    """c = clip(b - a M / v): the projection of the demand -b v + a M on the damper's forces."""
    d = Q(**FORCE, max_force=1500.0, **SHORT).config.damper
    b = d.passive_damping[0]
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.5, 1.5, (1, 400))
    v = rng.normal(0.0, 0.3, (1, 400))
    v[0, :5] = 0.0
    c = damping_of_force_demand(d, a, v)
    np.testing.assert_array_equal(c, damping_of_command(d, a, v))
    demand = -b * v + np.clip(a, -1, 1) * 1500.0
    moving = v != 0.0
    np.testing.assert_allclose(c[moving], closest_damping(d, demand, v)[moving], rtol=1e-14)
    assert np.all((c >= 300.0) & (c <= 5000.0))
    np.testing.assert_array_equal(c[0, :5], b)  # v = 0: every c gives the force 0
    # bounds: an action beyond [-1, 1] is the one at the bound
    np.testing.assert_array_equal(damping_of_force_demand(d, 3 * np.sign(a), v),
                                  damping_of_force_demand(d, np.sign(a), v))  # fmt: skip
    # inside the damping range the demand is met exactly
    inside = (c > 300.0) & (c < 5000.0) & moving
    assert inside.sum() > 50
    np.testing.assert_allclose((-c * v)[inside], demand[inside], rtol=1e-12)


def test_action_zero_is_the_passive_damper():
    env = Q(**FORCE, **SHORT)
    d = env.config.damper
    v = np.array([[-0.3, -1e-6, 0.0, 1e-6, 0.2]])
    np.testing.assert_array_equal(damping_of_force_demand(d, np.zeros_like(v), v), 1095.0)
    passive = Q(**SEMI, **SHORT)
    passive_action = action_of_damping(passive.config.damper, 1095.0)
    assert passive_action == pytest.approx(-0.6617, abs=1e-4)  # of the affine map
    env.reset(seed=0)
    passive.reset(seed=0)
    for _ in range(30):
        obs, r, *_, info = env.step(np.zeros(1))
        obs2, r2, *_, info2 = passive.step(passive_action)
        np.testing.assert_allclose(info["damping"], 1095.0, rtol=1e-15)
        np.testing.assert_allclose(obs, obs2, rtol=1e-5, atol=1e-6)


def test_action_of_damping_reaches_every_force_of_the_damper():
    """Under the force command the action of c realises c's own (clipped) force while
    |v| <= M / (b - c_min); faster, the softest damping reached is b - M / |v|."""
    d = Q(**FORCE, max_force=1000.0, **SHORT).config.damper
    b, limit = 1095.0, 1000.0 / (1095.0 - 300.0)
    c = np.linspace(300.0, 5000.0, 9)[None, :] * np.ones((5, 1))
    v = np.array([-0.99, -0.01, 0.02, 0.1, 0.99])[:, None] * limit * np.ones((1, 9))
    a = action_of_damping(d, c.ravel(), v.ravel())
    assert np.all(np.abs(a) <= 1.0)
    realised = damping_of_force_demand(d, a[None], v.ravel()[None])[0]
    force = np.clip(-realised * v.ravel(), -1000.0, 1000.0)
    np.testing.assert_allclose(force, np.clip(-c * v, -1000.0, 1000.0).ravel(), rtol=1e-12)
    fast = np.array([[2.0 * limit]])
    softest = damping_of_force_demand(d, action_of_damping(d, 300.0, fast[0]), fast)
    assert softest[0, 0] == pytest.approx(b - 1000.0 / fast[0, 0], rel=1e-12)
    with pytest.raises(ValueError, match="needs the velocity"):
        action_of_damping(d, 1000.0)


def test_the_step_applies_the_force_command_from_the_state():
    env = Q(**FORCE, max_force=1200.0, road_length=4.0)
    env.reset(seed=2)
    u = env.unwrapped
    rng = np.random.default_rng(4)
    for _ in range(u.n_episode_steps):
        x = u.state
        v = x[2] - x[3]  # relative velocity across the damper, body minus wheel
        a = rng.uniform(-1.2, 1.2, 1)
        extra = 0.0 if v == 0.0 else np.clip(a[0], -1, 1) * 1200.0 / v
        c = np.clip(1095.0 - extra, 300.0, 5000.0)
        _, _, _, _, info = env.step(a)
        assert info["damping"][0] == pytest.approx(c, rel=1e-14)
        assert info["force"][0] == pytest.approx(np.clip(-c * v, -1200, 1200), rel=1e-12, abs=1e-9)
        assert info["force"][0] * v <= 0.0  # dissipative


def test_one_car_vector_env_equals_the_single_env_under_the_force_command():
    single, vector = Q(**FORCE, **SHORT), QV(1, **FORCE, **SHORT)
    obs, _ = single.reset(seed=5)
    obs_v, _ = vector.reset(seed=5)
    np.testing.assert_array_equal(obs_v[0], obs)
    rng = np.random.default_rng(5)
    for _ in range(30):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        obs, r, *_, info = single.step(a)
        obs_v, r_v, *_, info_v = vector.step(a[None])
        np.testing.assert_allclose(obs_v[0], obs, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(info_v["damping"][0], info["damping"], rtol=1e-12)
        assert r_v[0] == pytest.approx(r, rel=1e-10)


def test_the_laws_cost_the_same_under_either_command():
    costs = []
    for command in DAMPER_COMMANDS:
        env = gym.make("gym_suspension/QuarterCar-v1", **SEMI, damper_command=command,
                       road_length=40.0)  # fmt: skip
        policy, total = ContinuousSkyhookPolicy(env), 0.0
        obs, _ = env.reset(seed=1, options={"road_seed": 1})
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy.predict(obs[None])[0][0])
            total, done = total - reward, terminated or truncated
        costs.append(total)
    assert costs[1] == pytest.approx(costs[0], rel=1e-6)


def test_the_state_observation_tells_the_relative_velocity():
    """``s3 o3 - s4 o4`` is the damper's relative velocity (to float32 rounding), and the
    laws' switching sign(v_b v) is a product of two observation entries."""
    env = Q(**FORCE, **SHORT)
    obs, _ = env.reset(seed=0)
    s = env.passive_rms[:4]
    for _ in range(20):
        obs, *_ = env.step(np.array([0.4]))
        x = env.state
        v = float(env.config.damper.velocity[0] @ x)
        assert s[2] * obs[2] - s[3] * obs[3] == pytest.approx(v, rel=1e-6, abs=1e-9)


BEFORE = [
    ("gym_suspension/QuarterCar-v0", SEMI),
    ("gym_suspension/QuarterCar-v1", SEMI),
    ("gym_suspension/HalfCar-v0", SEMI),
    ("gym_suspension/QuarterCar-v0", {}),
    ("gym_suspension/FullCar-v0", {}),
]
"""Episodes recorded in ``tests/data/damper_command_before.npz`` (``obs0``, ``reward0``,
``force0``, .. in this order) by commit 5529c44, before damper_command existed: 200 steps
of random actions in [-1.2, 1.2] from ``reset(seed=3)``. Compared to 1e-10 of each
quantity's largest magnitude (and the float32 observations to one float32 rounding), not
bit for bit: the compiled step's vector width and OpenBLAS's kernels differ between CPUs
(SSE2 against AVX2 moves rewards and forces by at most 3e-14 of their largest)."""


def episode(env_id: str, kwargs: dict, seed: int = 3, steps: int = 200) -> dict[str, np.ndarray]:
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    run: dict[str, list] = {"obs": [obs], "reward": [], "force": []}
    for _ in range(steps):
        action = rng.uniform(-1.2, 1.2, env.action_space.shape[0]).astype(np.float32)
        obs, reward, _, _, info = env.step(action)
        run["obs"].append(obs)
        run["reward"].append(reward)
        run["force"].append(np.atleast_1d(np.asarray(info["force"], float)))
    return {name: np.array(values) for name, values in run.items()}


@pytest.mark.parametrize(("case", "env_id", "kwargs"), [(i, *c) for i, c in enumerate(BEFORE)])
def test_old_behaviour_is_unchanged(case, env_id, kwargs):
    recorded = np.load(Path(__file__).resolve().parents[1] / "data" / "damper_command_before.npz")
    for name, values in episode(env_id, kwargs).items():
        before = recorded[f"{name}{case}"]
        rtol = np.finfo(np.float32).eps if before.dtype == np.float32 else 0.0
        atol = 1e-10 * np.max(np.abs(before))
        np.testing.assert_allclose(values, before, rtol=rtol, atol=atol, err_msg=name)


def test_the_default_command_is_the_old_affine_map_bit_for_bit():
    default, explicit = HalfCarEnv(**SEMI, **SHORT), HalfCarEnv(**SEMI, damper_command="damping",
                                                               **SHORT)  # fmt: skip
    default.reset(seed=1)
    explicit.reset(seed=1)
    for a in np.random.default_rng(1).uniform(-1.3, 1.3, (20, 2)):
        obs, r, *_, info = default.step(a)
        obs2, r2, *_, info2 = explicit.step(a)
        np.testing.assert_array_equal(obs, obs2)
        assert r == r2
        np.testing.assert_array_equal(info["damping"], 300.0 + (np.clip(a, -1, 1) + 1) * 2350.0)


def test_the_active_twin_drops_the_damper_command():
    """The evaluation's active references run on the ideal actuator of the same model."""
    from baselines.semi_active import active_twin_kwargs

    twin = Q(**active_twin_kwargs("quarter", {**FORCE, **SHORT}))
    assert twin.config.actuator == "ideal"
    assert twin.config.damper_command is None
    np.testing.assert_array_equal(twin.model.Ad, Q(**FORCE, **SHORT).model.Ad)
