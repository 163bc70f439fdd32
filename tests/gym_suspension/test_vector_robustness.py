"""Robustness of the vector envs: autoreset across consecutive terminations,
options the family vector envs do not take, pickling and deepcopy.

The reference is the single env: every car's episode must be the single env's on that
car's road, step for step, whatever the autoreset mode and however the cars' episodes
interleave.
"""

from __future__ import annotations

import copy
import importlib.util
import math
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.envs.quarter_vector import INFO_KEYS, QuarterCarVectorEnv
from gym_suspension.envs.vector import (
    FullCarVectorEnv,
    HalfCarVectorEnv,
    TrackedVehicleVectorEnv,
)
from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv

TRAIN = Path(__file__).resolve().parents[2] / "train.py"
FLOAT_INFO = [k for k in INFO_KEYS if k not in ("bump_stop", "tire_liftoff")]
# T = 5 steps; car 1 starts beyond the bump stop (ends at step 0), car 0 hits it at step 1.
SHORT_STOPS = {"road_length": 1.0, "n_harmonics": 10, "terminate_on_bump_stop": True}
ISSUE_X0 = np.array([[0.0799, 0.0, 1.0, 0.0], [0.09, 0.0, 0.0, 0.0]])


def assert_car_step(single: tuple, vector: tuple, car: int, where: str) -> None:
    """A single-env step result against car ``car`` of a vector step result (the road
    height and velocity are stored as float32 in the vector env)."""
    obs, reward, terminated, truncated, info = single
    v_obs, v_reward, v_term, v_trunc, v_info = vector
    v_obs = v_obs[car]
    if "final_obs" in v_info and v_info["_final_obs"][car]:  # SAME_STEP: the episode's last
        v_obs = v_info["final_obs"][car]
    np.testing.assert_allclose(v_obs, obs, rtol=3e-7, atol=1e-12, err_msg=where)
    assert math.isclose(v_reward[car], reward, rel_tol=1e-12, abs_tol=1e-300), where
    assert (bool(v_term[car]), bool(v_trunc[car])) == (terminated, truncated), where
    assert v_info["time"][car] == info["time"], where
    for key in FLOAT_INFO:  # scalars, or (m,) and (q,) rows in the family's envs
        rtol = 1e-6 if key.startswith("road_") else 1e-10
        np.testing.assert_allclose(np.ravel(v_info[key][car]), np.ravel(info[key]), rtol=rtol,
                                   atol=1e-9, err_msg=f"{key} {where}")  # fmt: skip
    for key in ("bump_stop", "tire_liftoff"):
        assert bool(v_info[key][car]) == info[key], (key, where)


class Replay:
    """One single env per car, reset and stepped alongside a QuarterCarVectorEnv."""

    def __init__(self, venv: QuarterCarVectorEnv, kwargs: dict[str, Any], x0: Any) -> None:
        self.venv = venv
        self.envs = [QuarterCarEnv(**kwargs) for _ in range(venv.num_envs)]
        self.episodes = np.ones(venv.num_envs, dtype=int)
        self.ends: list[list[int]] = [[] for _ in range(venv.num_envs)]  # steps where it ended
        for i, env in enumerate(self.envs):
            env.reset(options={"road": venv.road(i), "x0": x0[i]})

    def restart(self, car: int, v_obs: Any, where: str) -> None:
        """The single env of ``car`` on the car's new road, from rest; same observation."""
        obs, _ = self.envs[car].reset(options={"road": self.venv.road(car), "x0": np.zeros(4)})
        np.testing.assert_allclose(v_obs[car], obs, rtol=3e-7, atol=1e-12, err_msg=where)
        self.episodes[car] += 1

    def step(self, car: int, action: Any, result: tuple, k: int) -> bool:
        single = self.envs[car].step(action)
        assert_car_step(single, result, car, f"car {car} step {k}")
        ended = bool(single[2] or single[3])
        if ended:
            self.ends[car].append(k)
        return ended


def run_against_single_envs(mode: AutoresetMode, kwargs: dict[str, Any], x0: Any,
                            actions: Any) -> Replay:  # fmt: skip
    n = actions.shape[1]
    venv = QuarterCarVectorEnv(n, autoreset_mode=mode, **kwargs)
    venv.reset(seed=0, options={"x0": x0})
    replay = Replay(venv, kwargs, x0)
    resetting = np.zeros(n, dtype=bool)  # NEXT_STEP: these cars report their reset now
    for k, a in enumerate(actions):
        result = venv.step(a)
        ended = np.zeros(n, dtype=bool)
        for i in range(n):
            where = f"car {i} step {k}"
            if resetting[i]:
                replay.restart(i, result[0], where)
                assert result[1][i] == 0.0 and not result[2][i] and not result[3][i], where
                assert result[4]["time"][i] == 0.0 and result[4]["cost"][i] == 0.0, where
                continue
            ended[i] = replay.step(i, a[i], result, k)
        if mode is AutoresetMode.NEXT_STEP:
            resetting = ended
        elif mode is AutoresetMode.SAME_STEP:
            for i in np.flatnonzero(ended):
                replay.restart(i, result[0], f"car {i} reset at step {k}")
        elif ended.any():
            obs, _ = venv.reset(options={"reset_mask": ended})
            for i in np.flatnonzero(ended):
                replay.restart(i, obs, f"car {i} reset at step {k}")
        np.testing.assert_array_equal(venv.step_index, [env.step_index for env in replay.envs])
    return replay


# ----- item 1: autoreset across consecutive terminations --------------------------------------
@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_consecutive_terminations_keep_every_step(mode: AutoresetMode) -> None:
    actions = np.zeros((16, 2, 1), dtype=np.float32)
    replay = run_against_single_envs(mode, SHORT_STOPS, ISSUE_X0, actions)
    assert replay.ends[1][0] == 0 and replay.ends[0][0] == 1  # consecutive ends, as designed
    assert (replay.episodes >= 3).all()  # and full episodes after them (T = 5 steps)


def test_issue_reproduction_reports_step_zero() -> None:
    venv = QuarterCarVectorEnv(2, **SHORT_STOPS)
    venv.reset(seed=0, options={"x0": ISSUE_X0})
    times, truncations = [], []
    for _ in range(9):
        _, _, _, truncated, info = venv.step(np.zeros((2, 1), np.float32))
        times.append(info["time"][0])
        truncations.append(bool(truncated[0]))
    # Car 0 ends at step 1, reports its reset at step 2, then steps 0..4 of its episode.
    np.testing.assert_allclose(times, [0.0, 0.01, 0.0, 0.0, 0.01, 0.02, 0.03, 0.04, 0.0])
    assert truncations.index(True) == 7  # after T = 5 steps of the new episode


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize("obs_mode", ["preview", "full"])
def test_interleaved_terminations_match_single_envs(mode: AutoresetMode, obs_mode: str) -> None:
    # A tight stop and strong forces: many short episodes ending on nearby steps.
    kwargs = {"road_length": 2.0, "rattle_space": 0.004, "terminate_on_bump_stop": True,
              "obs_mode": obs_mode}  # fmt: skip
    n = 5
    rng = np.random.default_rng(7)
    x0 = rng.normal(0.0, 0.002, size=(n, 4))
    actions = rng.uniform(-1.0, 1.0, size=(60, n, 1)).astype(np.float32)
    replay = run_against_single_envs(mode, kwargs, x0, actions)
    all_ends = sorted(k for ends in replay.ends for k in ends)
    assert len(all_ends) > 2 * n and 1 in np.diff(all_ends)  # cars ending on consecutive steps


# ----- item 4: param_ranges in the family's vector envs -------------------------------------
RANDOMISED = {"param_ranges": {"ms": (300.0, 3000.0), "kt": (9e4, 1.1e5)}, "road_length": 2.0}


@pytest.mark.parametrize("actuator", ["semi_active", "lag"])
def test_family_vector_env_randomises_like_the_single_env(actuator: str) -> None:
    kwargs = {**RANDOMISED, "actuator": actuator}
    venv = QuarterCarV1VectorEnv(1, **kwargs)
    env = QuarterCarEnv(**kwargs)
    v_obs, _ = venv.reset(seed=3)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(v_obs[0], obs)
    rng = np.random.default_rng(1)
    T = venv.n_episode_steps
    for k in range(2 * T + 1):  # two episodes and the autoreset step between them
        assert venv.episode_params[0] == env.episode_params, f"step {k}"
        action = rng.uniform(-1.0, 1.0, size=(1, 1)).astype(np.float32)
        result = venv.step(action)
        if k == T:
            obs, _ = env.reset()
            np.testing.assert_array_equal(result[0][0], obs)
            continue
        assert_car_step(env.step(action[0]), result, 0, f"step {k}")
    assert venv.episode_params[0].ms != venv.config.params.ms


def test_family_vector_env_cars_draw_their_own_parameters() -> None:
    n = 3
    venv = QuarterCarV1VectorEnv(n, actuator="semi_active", **RANDOMISED)
    venv.reset(seed=0, options={"road_seed": 5})  # one road: only the parameters differ
    masses = [p.ms for p in venv.episode_params]
    assert len(set(masses)) == n and all(300.0 <= m <= 3000.0 for m in masses)
    actions = np.random.default_rng(2).uniform(-1, 1, size=(venv.n_episode_steps, n, 1))
    results = [venv.step(a) for a in actions]
    for i in range(n):  # car i is the single env of its parameters on its road
        single = {"actuator": "semi_active", "road_length": 2.0, "params": venv.episode_params[i]}
        env = QuarterCarEnv(**single)
        env.reset(options={"road_seed": 5})
        ratio = (env.passive_rms / venv.config.passive_rms)[:4]  # obs: nominal RMS units
        for k, a in enumerate(actions):
            obs, *rest = env.step(a[i])
            assert_car_step((obs * ratio, *rest), results[k], i, f"car {i} step {k}")
    assert not np.array_equal(results[-1][0][0], results[-1][0][1])


def _train_args(monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> Any:
    """train.py's parsed command line ``argv``."""
    spec = importlib.util.spec_from_file_location("train_script", TRAIN)
    assert spec is not None and spec.loader is not None
    train = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "train_script", train)  # dataclasses look it up
    spec.loader.exec_module(train)
    return train.parse_args(argv)


@pytest.mark.parametrize("actuator", ["semi_active", "lag"])
def test_family_quarter_run_trains_on_randomised_cars(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, actuator: str
) -> None:
    from gym_suspension.envs.sb3 import SuspensionVecEnv
    from training.run import session as runs

    env = [f'actuator="{actuator}"', 'param_ranges={"ms": [300, 3000]}']
    args = _train_args(monkeypatch, ["--env", *env, "--n-envs", "3", "--out", str(tmp_path)])
    plan = runs.plan_run(args)
    assert runs.vehicle_of(plan.env_id, plan.env_kwargs) == "quarter" and plan.vector
    venv = runs.make_training_env(plan)
    try:
        inner = venv
        while not isinstance(inner, SuspensionVecEnv):  # under VecMonitor / VecNormalize
            inner = inner.venv
        assert isinstance(inner.venv, QuarterCarV1VectorEnv)
        venv.reset()
        masses = {p.ms for p in inner.venv.episode_params}
        assert len(masses) == 3 and all(300.0 <= m <= 3000.0 for m in masses)
    finally:
        venv.close()


# ----- pickling and deepcopy ------------------------------------------------------------------
SHORT = {"road_length": 2.0}  # 10 steps
RANDOM_MASS = {"param_ranges": {"ms": (800.0, 1100.0)}}
PICKLED = {
    "quarter": (QuarterCarVectorEnv, SHORT),
    "quarter-sensors-same-step": (
        QuarterCarVectorEnv,
        {
            **SHORT,
            "obs_mode": "sensors",
            "sensor_noise": (0.2, 0.002),
            "autoreset_mode": "SameStep",
        },
    ),
    "quarter-preview-randomised": (
        QuarterCarVectorEnv,
        {**SHORT, **RANDOM_MASS, "obs_mode": "preview"},
    ),
    "quarter-disabled": (QuarterCarVectorEnv, {**SHORT, "autoreset_mode": "Disabled"}),
    "quarter-family-semi-active-randomised": (
        QuarterCarV1VectorEnv,
        {**SHORT, **RANDOM_MASS, "actuator": "semi_active"},
    ),
    "quarter-family-bump-stops": (
        QuarterCarV1VectorEnv,
        {**SHORT, "bump_stops": True, "rattle_space": 0.01},
    ),
    "half-preview": (HalfCarVectorEnv, {**SHORT, "obs_mode": "preview"}),
    "full-same-step": (FullCarVectorEnv, {**SHORT, "autoreset_mode": "SameStep"}),
    "tracked": (TrackedVehicleVectorEnv, SHORT),
}


def assert_same_results(a: Any, b: Any, where: str) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for key in a:
            assert_same_results(a[key], b[key], f"{where} {key}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_results(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        for x, y in zip(a, b, strict=True):
            assert_same_results(x, y, where)
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


def step_all(venvs: list[Any], actions: Any, where: str) -> None:
    """Step every env with the same actions; their results must be equal, bit for bit."""
    for k, a in enumerate(actions):
        results = [venv.step(a) for venv in venvs]
        for other in results[1:]:
            assert_same_results(results[0], other, f"{where} step {k}")
        done = results[0][2] | results[0][3]
        if venvs[0].autoreset_mode is AutoresetMode.DISABLED and done.any():
            obs = [venv.reset(options={"reset_mask": done})[0] for venv in venvs]
            for other in obs[1:]:
                np.testing.assert_array_equal(obs[0], other, err_msg=f"{where} reset {k}")


@pytest.mark.parametrize("name", list(PICKLED))
def test_vector_envs_pickle_and_deepcopy_resuming_bit_for_bit(name: str) -> None:
    cls, kwargs = PICKLED[name]
    venv = cls(3, **kwargs)
    fresh = [pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)]  # before any reset
    for env in [venv, *fresh]:
        env.reset(seed=4)
    rng = np.random.default_rng(0)
    shape = venv.action_space.shape
    actions = rng.uniform(-1.0, 1.0, size=(25, *shape)).astype(np.float32)
    step_all([venv, *fresh], actions[:7], f"{name} (copied before reset)")
    # Mid-episode: the copies resume where the original is, across the autoresets.
    copies = [pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)]
    np.testing.assert_array_equal(copies[0].state, venv.state)
    np.testing.assert_array_equal(copies[1].step_index, venv.step_index)
    step_all([venv, *copies], actions[7:], f"{name} (copied mid-episode)")
    for env in [venv, *fresh, *copies]:
        env.close()
