"""The reset option ``road`` takes what the ``road=`` keyword takes, for one episode.

An episode reset with ``options={"road": X}`` is bit for bit the episode of an env built
with ``road=X`` (observations, rewards, info, exact inputs, preview, J*), in the single env
of every vehicle and per car in the vector env; the next plain reset drives the env's own
road again; what cannot be driven is refused by name.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension
from baselines.policies import episode_optimum
from gym_suspension.road import scenarios as sc

PROFILE = Path(__file__).parents[1] / "data" / "road_profile.csv"
IDS = list(gym_suspension.VEHICLE_ENV_IDS.values())
BUMP = "bump(height=0.02,length=0.5,at=4)"  # within every env's road bound at 10 m
SHORT = {"road_length": 10.0}


def make_vec(env_id: str, n: int, **kw: Any) -> Any:
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def same_episodes(a: gym.Env, b: gym.Env, seed: int, options: dict[str, Any]) -> None:
    """``a`` reset plainly and ``b`` reset with ``options`` step alike, bit for bit."""
    oa, _ = a.reset(seed=seed)
    ob, _ = b.reset(seed=seed, options=options)
    np.testing.assert_array_equal(oa, ob)
    ia, ib = a.unwrapped.episode_inputs, b.unwrapped.episode_inputs
    for name in ("disturbance", "height", "velocity"):
        np.testing.assert_array_equal(getattr(ia, name), getattr(ib, name))
    assert episode_optimum(a).total_cost == episode_optimum(b).total_cost
    rng = np.random.default_rng(seed)
    for _ in range(a.unwrapped.n_episode_steps):
        action = rng.uniform(-1.0, 1.0, a.action_space.shape).astype(np.float32)
        oa, ra, ta, tra, info_a = a.step(action)
        ob, rb, tb, trb, info_b = b.step(action)
        np.testing.assert_array_equal(oa, ob)
        assert (ra, ta, tra) == (rb, tb, trb)
        for key, value in info_a.items():
            np.testing.assert_array_equal(value, info_b[key], err_msg=key)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("obs_mode", ["state", "preview"])
def test_a_scenario_episode_is_the_episode_of_the_env_built_with_it(
    env_id: str, obs_mode: str
) -> None:
    kw = {**SHORT, "obs_mode": obs_mode}
    built = gym.make(env_id, road=BUMP, **kw)
    plain = gym.make(env_id, **kw)
    same_episodes(built, plain, 3, {"road": BUMP})
    scenario = plain.unwrapped.episode_scenario
    assert scenario == built.unwrapped.episode_scenario
    assert scenario.random_road is False and scenario.tracks[0].name == "bump"
    if obs_mode == "preview":  # the preview ahead sees the bump before the wheel does
        assert np.ptp(plain.unwrapped.episode_inputs.preview) > 0.015  # of 0.02 m, sampled


@pytest.mark.parametrize(
    "road",
    [
        "iso8608:C+bump(height=0.08,length=0.5,at=5)",
        sc.bump(height=0.05, length=0.5, at=3) + sc.pothole(depth=0.03, length=0.4, at=6),
        PROFILE,
        str(PROFILE),
    ],
    ids=["spec-on-random-road", "scenario", "path", "path-string"],
)
def test_every_kind_of_road_equals_the_keyword(road: Any) -> None:
    """On an env built with another road, high enough for the state observation's road
    heights to stay in its space (the env's road sets the bound)."""
    kw = {**SHORT, "road_standard": "iso8608", "road_class": "C"}
    built = gym.make("gym_suspension/HalfCar-v0", road=road, **kw)
    other = gym.make("gym_suspension/HalfCar-v0", road="bump(height=0.2,length=0.5,at=9)", **kw)
    same_episodes(built, other, 5, {"road": road})
    assert other.unwrapped.episode_scenario == built.unwrapped.episode_scenario


def test_a_road_per_track_and_the_next_reset_back_on_the_env_road() -> None:
    left, right = "bump(height=0.02,length=0.5,at=3)", "pothole(depth=0.01,length=0.4,at=5)"
    built = gym.make("gym_suspension/FullCar-v0", road=[left, right], **SHORT)
    plain = gym.make("gym_suspension/FullCar-v0", **SHORT)
    same_episodes(built, plain, 1, {"road": [left, right]})
    tracks = plain.unwrapped.episode_scenario.tracks
    assert [t.name for t in tracks] == ["bump", "pothole"]
    fresh = gym.make("gym_suspension/FullCar-v0", **SHORT)
    same_episodes(fresh, plain, 2, {})  # the option held one episode only
    assert plain.unwrapped.episode_scenario.tracks is None
    assert plain.unwrapped.episode_scenario.random_road is True


def test_the_episode_optimum_follows_the_episode_road() -> None:
    """J* of the scenario episode is the exact optimum of its inputs, not of the random road:
    the scenario alone at zero force costs what the passive step costs on it."""
    env = gym.make("gym_suspension/QuarterCar-v1", **SHORT)
    env.reset(seed=0)
    random_road = episode_optimum(env).total_cost
    env.reset(seed=0, options={"road": BUMP})
    best = episode_optimum(env)
    passive = 0.0
    for _ in range(env.unwrapped.n_episode_steps):
        _, reward, *_ = env.step(np.zeros(1, np.float32))
        passive -= reward / env.unwrapped.reward_scale
    assert 0.0 < best.total_cost < passive
    assert best.total_cost != random_road
    flat = env.unwrapped.episode_inputs.height[:4]  # before the bump at 4 m: no road at all
    np.testing.assert_array_equal(flat, 0.0)


@pytest.mark.parametrize("env_id", IDS)
def test_a_vector_car_on_a_scenario_road(env_id: str) -> None:
    """Per car: bit for bit the vector env built with the road; the single env's episode
    to the vector env's usual agreement (its road tables are synthesised in blocks)."""
    kw = {**SHORT, "obs_mode": "preview"}
    built = make_vec(env_id, 3, road=BUMP, **kw)
    plain = make_vec(env_id, 3, **kw)
    single = gym.make(env_id, **kw)
    obs_built, _ = built.reset(seed=4)
    obs_plain, _ = plain.reset(seed=4, options={"road": BUMP})
    np.testing.assert_array_equal(obs_built, obs_plain)
    one = plain.road_from_seed(9)
    obs_plain, _ = plain.reset(seed=4, options={"road": [one, BUMP, None]})
    assert plain.unwrapped.episode_scenario(1).tracks[0].name == "bump"
    assert plain.unwrapped.episode_scenario(0).tracks is None
    obs, _ = single.reset(options={"road": BUMP, "x0": plain.unwrapped.state[1]})
    np.testing.assert_allclose(obs_plain[1], obs, rtol=3e-7, atol=1e-6)
    rng = np.random.default_rng(0)
    built.reset(seed=4)
    plain.reset(seed=4, options={"road": BUMP})
    for _ in range(single.unwrapped.n_episode_steps - 1):
        actions = rng.uniform(-1.0, 1.0, plain.action_space.shape).astype(np.float32)
        ob, rb, *_ = built.step(actions)
        op, rp, *_ = plain.step(actions)
        np.testing.assert_array_equal(ob, op)
        np.testing.assert_array_equal(rb, rp)
        obs, reward, *_ = single.step(actions[1])
        np.testing.assert_allclose(op[1], obs, rtol=3e-7, atol=1e-6)
        np.testing.assert_allclose(rp[1], reward, rtol=1e-9, atol=1e-12)
    built.close()
    plain.close()


def test_a_partial_reset_puts_one_car_on_a_scenario() -> None:
    env = make_vec("gym_suspension/HalfCar-v0", 3, **SHORT)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape, np.float32))
    mask = np.array([False, True, False])
    env.reset(options={"reset_mask": mask, "road": [None, BUMP, None]})
    u = env.unwrapped
    assert u.step_index.tolist() == [5, 0, 5]
    single = gym.make("gym_suspension/HalfCar-v0", **SHORT)
    single.reset(options={"road": BUMP})
    heights = single.unwrapped.episode_inputs.height
    for k in range(single.unwrapped.n_episode_steps - 5):
        *_, info = env.step(np.zeros(env.action_space.shape, np.float32))
        np.testing.assert_array_equal(info["road_height"][1], heights[k])


@pytest.mark.parametrize(
    ("options", "exc", "match"),
    [
        ({"road": "hump(at=3)"}, ValueError, r"reset option road must be a Scenario, a spec"),
        ({"road": "bump(size=3)"}, ValueError, r"reset option road event 'bump\(size=3\)'"),
        ({"road": "missing.csv"}, ValueError, r"does not exist"),
        ({"road": np.zeros(150)}, TypeError, r"must be a TrackRoads.*got array of shape \(150,\)"),
        ({"road": 3.5}, TypeError, r"reset option road must be a TrackRoads.*a spec string"),
        ({"road": "iso8608:C+bump()"}, ValueError, r"random road iso8608:C, but this env's is"),
        ({"road": ["bump()", "bump()"]}, ValueError, r"reset option road per track needs 1"),
        ({"road": BUMP, "road_seed": 1}, ValueError, "at most one of the reset options"),
    ],
)
def test_bad_reset_roads_are_refused_by_name(options: dict, exc: type, match: str) -> None:
    env = gym.make("gym_suspension/HalfCar-v0", **SHORT)
    with pytest.raises(exc, match=match) as info:
        env.reset(seed=0, options=options)
    assert len(str(info.value)) < 700  # no array dump


def test_a_road_beyond_the_observation_bound_is_refused() -> None:
    """The preview observes the road: a bump above what the space holds would leave it."""
    env = gym.make("gym_suspension/QuarterCar-v1", obs_mode="preview", **SHORT)
    with pytest.raises(ValueError, match=r"heights reach 0\.08 m, beyond the 0\.02\d+ m .*road="):
        env.reset(options={"road": "bump(height=0.08,length=0.5,at=5)"})
    built = gym.make("gym_suspension/QuarterCar-v1", obs_mode="preview", road="bump(height=0.1)",
                     **SHORT)  # fmt: skip
    obs, _ = built.reset(options={"road": "bump(height=0.08,length=0.5,at=5)"})
    assert built.observation_space.contains(obs)
    gym.make("gym_suspension/QuarterCar-v1", **SHORT).reset(  # state: no road observed
        options={"road": "bump(height=0.08,length=0.5,at=5)"}
    )


def test_nonlinear_elements_drive_random_roads_only() -> None:
    """Their event-driven step integrates the random road: a scenario is refused, by the
    keyword and by the reset option, instead of being stepped on the wrong road."""
    kw = {**SHORT, "bump_stops": True}
    with pytest.raises(ValueError, match=r"road='bump\(\)' is not available with bump_stops"):
        gym.make("gym_suspension/HalfCar-v0", road="bump()", **kw)
    env = gym.make("gym_suspension/HalfCar-v0", **kw)
    with pytest.raises(ValueError, match="road scenarios are not available with bump_stops"):
        env.reset(options={"road": BUMP})
    vec = make_vec("gym_suspension/HalfCar-v0", 2, tire_contact="unilateral", **SHORT)
    with pytest.raises(ValueError, match="road scenarios are not available"):
        vec.reset(options={"road": [None, BUMP]})
    env.reset(options={"road": "paper:D"})  # the env's random road alone is fine
    assert env.unwrapped.episode_scenario.random_road is True


def test_vector_per_car_errors() -> None:
    env = make_vec("gym_suspension/HalfCar-v0", 3, **SHORT)
    with pytest.raises(ValueError, match=r"one road or a sequence of 3 \(one per car"):
        env.reset(options={"road": [BUMP, BUMP]})
    with pytest.raises(ValueError, match=r"reset option road must be a Scenario, a spec"):
        env.reset(options={"road": [None, "hump()", None]})
    with pytest.raises(TypeError, match=r"reset option road must be a TrackRoads"):
        env.reset(options={"road": [None, 2.0, None]})


def test_quarter_car_v0_refuses_a_scenario_reset_naming_v1() -> None:
    env = gym.make(gym_suspension.ENV_ID, **SHORT)
    with pytest.raises(TypeError, match=r"RoadProfile on QuarterCar-v0.*QuarterCar-v1"):
        env.reset(options={"road": BUMP})
    vec = make_vec(gym_suspension.ENV_ID, 2, **SHORT)
    with pytest.raises(TypeError, match=r"RoadProfile on QuarterCar-v0.*QuarterCar-v1"):
        vec.reset(options={"road": [None, sc.bump()]})
