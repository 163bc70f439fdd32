"""The family's vector env against single envs on the same roads, for every vehicle.

Every vehicle x autoreset mode (NEXT_STEP, SAME_STEP, DISABLED) x partial resets
(``reset_mask`` with per-car ``road`` and ``x0``), on float64 and float32 road tables:
car i of the vector env must be the single env driven over car i's roads with car i's
actions, episode after episode. A tight bump stop ends the episodes at different steps, so
the cars run out of sync and the general step path is covered as well as the compiled
common step.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.envs.env import FullCarEnv, HalfCarEnv, TrackedVehicleEnv
from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.envs.road_tables import RoadTables
from gym_suspension.envs.vector import (
    FullCarVectorEnv,
    HalfCarVectorEnv,
    TrackedVehicleVectorEnv,
)
from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv
from gym_suspension.road.tracks import TrackRoads

PAIRS = {
    "quarter": (QuarterCarV1VectorEnv, QuarterCarEnv),
    "half": (HalfCarVectorEnv, HalfCarEnv),
    "full": (FullCarVectorEnv, FullCarEnv),
    "tracked": (TrackedVehicleVectorEnv, TrackedVehicleEnv),
}
# T = 10 steps; a tight stop and strong forces end episodes early, on different steps.
KWARGS = {"road_length": 2.0, "n_harmonics": 10, "rattle_space": 0.004,
          "terminate_on_bump_stop": True}  # fmt: skip
N, STEPS = 4, 40
PARTIAL = {6: [True, False, True, False], 17: [False, True, False, True]}  # step -> mask
FLOATS = ("time", "cost", "force")


def single_road(env: Any, road: TrackRoads) -> Any:
    """The vector env's road as the single env's reset option (the quarter car's is a
    RoadProfile)."""
    return road.track(0) if isinstance(env, QuarterCarEnv) else road


class Replay:
    """One single env per car, restarted on the car's road and state at each new episode."""

    def __init__(self, venv: Any, single: type, kwargs: dict[str, Any], rtol: float) -> None:
        self.venv, self.rtol = venv, rtol
        self.envs = [single(**kwargs) for _ in range(venv.num_envs)]
        self.episodes = np.zeros(venv.num_envs, dtype=int)

    def restart(self, car: int, v_obs: Any, where: str) -> None:
        env, venv = self.envs[car], self.venv
        road = single_road(env, venv.road(car))
        obs, _ = env.reset(options={"road": road, "x0": venv.state[car]})
        np.testing.assert_allclose(v_obs[car], obs, rtol=3e-7, atol=1e-6, err_msg=where)
        self.episodes[car] += 1

    def step(self, car: int, action: Any, result: tuple, where: str) -> bool:
        obs, reward, terminated, truncated, info = self.envs[car].step(action)
        v_obs, v_reward, v_term, v_trunc, v_info = result
        v_obs = v_obs[car]
        if "final_obs" in v_info and v_info["_final_obs"][car]:  # SAME_STEP: the last one
            v_obs, v_info = v_info["final_obs"][car], v_info["final_info"]
        np.testing.assert_allclose(v_obs, obs, rtol=3e-7, atol=1e-6, err_msg=where)
        np.testing.assert_allclose(v_reward[car], reward, rtol=self.rtol, atol=1e-12)
        assert (bool(v_term[car]), bool(v_trunc[car])) == (terminated, truncated), where
        keys = [k for k in info if k not in ("bump_stop", "tire_liftoff")]
        for key in (*FLOATS, *keys):
            rtol = 1e-6 if key.startswith("road_") else self.rtol
            np.testing.assert_allclose(np.ravel(v_info[key][car]), np.ravel(info[key]),
                                       rtol=rtol, atol=1e-9, err_msg=f"{key} {where}")  # fmt: skip
        return bool(terminated or truncated)


def partial_reset(venv: Any, replay: Replay, mask: list[bool], k: int) -> None:
    """Reset the cars of ``mask``: the first on a given road, the others on drawn ones,
    from a given state; the other cars keep their episodes and observations."""
    mask_array = np.array(mask)
    before, steps = venv._obs.copy(), venv.step_index
    first = int(np.flatnonzero(mask_array)[0])
    roads = [venv.road_from_seed(100 + k) if i == first else None for i in range(N)]
    x0 = np.zeros((N, venv.vehicle.n_states))
    x0[:, 0] = 0.001  # a small first state (a deflection), inside the stop
    obs, _ = venv.reset(options={"reset_mask": mask_array, "road": roads, "x0": x0})
    np.testing.assert_array_equal(venv.road(first).phases, roads[first].phases)
    np.testing.assert_array_equal(obs[~mask_array], before[~mask_array])
    np.testing.assert_array_equal(venv.step_index[~mask_array], steps[~mask_array])
    assert (venv.step_index[mask_array] == 0).all()
    for i in np.flatnonzero(mask_array):
        replay.restart(i, obs, f"car {i} partial reset at step {k}")


def run(vehicle: str, mode: AutoresetMode, road_dtype: str, **extra: Any) -> Replay:
    cls, single = PAIRS[vehicle]
    kwargs = {**KWARGS, **extra}
    venv = cls(N, autoreset_mode=mode, road_dtype=road_dtype, **kwargs)
    rtol = 1e-10 if road_dtype == "float64" else 1e-5
    replay = Replay(venv, single, kwargs, rtol)
    obs, _ = venv.reset(seed=3)
    for i in range(N):
        replay.restart(i, obs, f"car {i} reset")
    rng = np.random.default_rng(len(vehicle))
    actions = rng.uniform(-1.0, 1.0, size=(STEPS, *venv.action_space.shape)).astype(np.float32)
    resetting = np.zeros(N, dtype=bool)  # NEXT_STEP: these cars report their reset now
    for k, a in enumerate(actions):
        result = venv.step(a)
        ended = np.zeros(N, dtype=bool)
        for i in range(N):
            if resetting[i]:
                replay.restart(i, result[0], f"car {i} autoreset at step {k}")
                assert result[1][i] == 0.0 and not (result[2][i] or result[3][i])
                continue
            ended[i] = replay.step(i, a[i], result, f"{vehicle} {mode} car {i} step {k}")
        resetting = ended if mode is AutoresetMode.NEXT_STEP else np.zeros(N, dtype=bool)
        if mode is AutoresetMode.SAME_STEP:
            for i in np.flatnonzero(ended):
                replay.restart(i, result[0], f"car {i} same-step reset at step {k}")
        elif mode is AutoresetMode.DISABLED and ended.any():
            with pytest.raises(ValueError, match="reset_mask"):
                venv.step(a)
            obs, _ = venv.reset(options={"reset_mask": ended})
            for i in np.flatnonzero(ended):
                replay.restart(i, obs, f"car {i} reset_mask at step {k}")
        if k in PARTIAL and not resetting[PARTIAL[k]].any():
            partial_reset(venv, replay, PARTIAL[k], k)
        np.testing.assert_array_equal(venv.step_index, [e.step_index for e in replay.envs])
    venv.close()
    return replay


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=lambda m: m.value)
@pytest.mark.parametrize("vehicle", list(PAIRS))
def test_every_vehicle_and_autoreset_mode_equals_single_envs(
    vehicle: str, mode: AutoresetMode
) -> None:
    replay = run(vehicle, mode, "float64")
    assert (replay.episodes >= 3).all(), "early terminations and partial resets expected"


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=lambda m: m.value)
@pytest.mark.parametrize("vehicle", ["quarter", "half"])
def test_float32_road_tables_equal_single_envs_to_their_rounding(
    vehicle: str, mode: AutoresetMode
) -> None:
    run(vehicle, mode, "float32")


@pytest.mark.parametrize("extra", [{"obs_mode": "preview"}, {"actuator": "lag"},
                                   {"actuator": "semi_active"}], ids=str)  # fmt: skip
def test_half_car_options_with_partial_resets_equal_single_envs(extra: dict[str, Any]) -> None:
    run("half", AutoresetMode.NEXT_STEP, "float64", **extra)


def test_float32_tables_keep_4096_quarter_cars_under_400_mb() -> None:
    # The tables of 4096 quarter cars: 313 MB (float32) or 375 MB; the peak of a reset and
    # an episode (benchmarks/bench.py, tracemalloc) is 86 MB above them, 399 MB with float32.
    config = make_vehicle_config({}, "test", "quarter")

    def size(dtype: str) -> float:  # np.empty: allocated, not touched
        t = RoadTables(config, 4096, dtype)
        return sum(a.nbytes for a in (t.disturbance, t.height, t.velocity)) / 2**20

    assert size("float32") < 314 and size("float64") - size("float32") > 62
    env = QuarterCarV1VectorEnv(2, road_dtype="float32", road_length=2.0)
    env.reset(seed=0)
    assert env._tables.height.dtype == np.float32 and env.road_dtype == np.float32


def test_reset_options_are_checked_by_name() -> None:
    env = HalfCarVectorEnv(3, road_length=2.0)
    with pytest.raises(gym.error.ResetNeeded):
        env.reset(options={"reset_mask": np.array([True, False, False])})
    env.reset(seed=0)
    quarter_road = QuarterCarEnv().road_from_seed(1)
    with pytest.raises(TypeError, match="reset option road must be a TrackRoads"):
        env.reset(options={"road": [quarter_road, None, None]})
    with pytest.raises(ValueError, match=r"road must be one TrackRoads or a sequence of 3"):
        env.reset(options={"road": [None, None]})
    two_tracks = FullCarVectorEnv(1, road_length=2.0).road_from_seed(1)
    with pytest.raises(ValueError, match=r"must have 1 track\(s\)"):
        env.reset(options={"road": two_tracks})
    with pytest.raises(ValueError, match="at most one"):
        env.reset(options={"road": env.road_from_seed(1), "road_seed": 1})
    with pytest.raises(ValueError, match=r"reset_mask must be a bool array of shape \(3,\)"):
        env.reset(options={"reset_mask": [1, 0, 0]})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"mask": None})
    env.reset(options={"road": env.road_from_seed(4)})  # one road for every car
    for i in range(3):
        np.testing.assert_array_equal(env.road(i).phases, env.road_from_seed(4).phases)
    with pytest.raises(ValueError, match=r"road_dtype must be one of \('float64', 'float32'\)"):
        HalfCarVectorEnv(2, road_dtype="float16")
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        HalfCarVectorEnv(2, autoreset_mode="Never")
