"""train.py on the later versions of the family's ids: the env, the SB3 adapter, the JAX env
and the report follow the id's registered defaults (``HalfCar-v1``'s cost weights)."""

from __future__ import annotations

import importlib.util
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension  # noqa: F401  (registers the ids)
from gym_suspension.physics.cost import VEHICLE_COST_WEIGHTS
from gym_suspension.vehicles.registry import resolve_env_id

REPO = Path(__file__).resolve().parents[2]
V0, V1 = "gym_suspension/HalfCar-v0", "gym_suspension/HalfCar-v1"
V1_WEIGHTS = asdict(VEHICLE_COST_WEIGHTS["half"])
ROAD = {"road_length": 10.0}
JAX_ROAD = {"road_length": 10.0, "n_harmonics": 4}  # the JAX env's FFT: n_harmonics < P / 2
CHEAP = ["--total-timesteps", "512", "--n-envs", "2", "--final-episodes", "1",
         "--eval-freq", "1000000", "--eval-episodes", "1", "--no-progress", "--no-tensorboard",
         "--hyperparams", '{"n_steps": 256, "batch_size": 128, "n_epochs": 1}',
         "--env", "road_length=10"]  # fmt: skip


def _train_module(monkeypatch: pytest.MonkeyPatch) -> Any:
    spec = importlib.util.spec_from_file_location("train_script", REPO / "train.py")
    train = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "train_script", train)  # dataclasses look it up
    spec.loader.exec_module(train)
    return train


def _actions(n: int, m: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, (n, m)).astype(np.float32)


def test_resolve_env_id_gives_the_registered_defaults_under_the_keywords() -> None:
    assert resolve_env_id(V0, ROAD) == ("half", ROAD)
    vehicle, made = resolve_env_id(V1, ROAD)
    assert vehicle == "half" and made == {"cost_weights": V1_WEIGHTS, **ROAD}
    assert made == {**gym.spec(V1).kwargs, **ROAD}  # what gym.make builds
    own = {"body_acc": 2.0}
    assert resolve_env_id(V1, {"cost_weights": own})[1] == {"cost_weights": own}  # whole
    jax_made = resolve_env_id("gym_suspension/HalfCarJax-v1", jax_ids=True)[1]
    assert jax_made == dict(gym.spec(V1).kwargs)
    for bad, jax_ids in (("gym_suspension/HalfCarJax-v1", False), ("HalfCar-v1", True),
                         ("gym_suspension/QuarterCar-v0", False)):  # fmt: skip
        with pytest.raises(ValueError, match=r"env_id must be one of \[.*HalfCar-v1"):
            resolve_env_id(bad, jax_ids=jax_ids)
    with pytest.raises(TypeError, match="env_id must be a str"):
        resolve_env_id(("half",))  # type: ignore[arg-type]


def _vec_rewards(env_id: str, actions: np.ndarray) -> np.ndarray:
    from gym_suspension.envs.sb3 import VehicleVecEnv

    venv = VehicleVecEnv.from_env_id(env_id, 2, **ROAD)
    venv.set_options({"road_seed": 11})
    venv.reset()
    rewards = []
    for a in actions:
        venv.step_async(np.stack([a, a]))
        rewards.append(venv.step_wait()[1])
    venv.close()
    return np.array(rewards)


def test_the_sb3_vec_adapter_of_v1_steps_like_gym_make_of_v1() -> None:
    pytest.importorskip("stable_baselines3")
    env = gym.make(V1, **ROAD)
    actions = _actions(30, env.action_space.shape[0])
    env.reset(options={"road_seed": 11})
    single = np.array([env.step(a)[1] for a in actions], dtype=np.float32)
    vec = _vec_rewards(V1, actions)
    np.testing.assert_array_equal(vec[:, 0], single)
    np.testing.assert_array_equal(vec[:, 1], single)  # the same road seed for both cars
    assert not np.allclose(_vec_rewards(V0, actions)[:, 0], single, rtol=1e-2)  # v0's cost


def _jax_rewards(env: Any, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The JAX env's rewards over ``actions`` from a reset, and the road's phases."""
    import jax

    from gym_suspension.functional import core

    params = env.default_params

    def episode(key: Any) -> tuple[Any, Any]:
        _, state = core.reset(key, params)

        def body(state: Any, action: Any) -> tuple[Any, Any]:
            _, state, reward, *_ = core.step(key, state, action, params)
            return state, reward

        return jax.lax.scan(body, state, actions)[1], state.phases

    rewards, phases = jax.jit(episode)(jax.random.PRNGKey(4))
    return np.asarray(rewards, dtype=float), np.asarray(phases, dtype=float)


def _numpy_rewards(env_id: str, phases: np.ndarray, actions: np.ndarray) -> np.ndarray:
    from gym_suspension.road.tracks import TrackRoads

    env = gym.make(env_id, **JAX_ROAD).unwrapped
    c = env.config
    road = TrackRoads(c.frequencies, c.amplitudes, phases, c.road_standard, c.road_class,
                      c.speed, c.road_length)  # fmt: skip
    env.reset(seed=0, options={"road": road})
    return np.array([env.step(a)[1] for a in actions])


def test_the_jax_env_of_v1_gives_the_numpy_v1_rewards() -> None:
    pytest.importorskip("gymnax")
    from gym_suspension.functional.gymnax_env import SuspensionGymnax

    env = SuspensionGymnax.from_env_id(V1, **JAX_ROAD)
    assert asdict(env.config.cost_weights) == V1_WEIGHTS
    twin = SuspensionGymnax.from_env_id("gym_suspension/HalfCarJax-v1", **JAX_ROAD)
    assert twin.config == env.config
    actions = _actions(env.config.n_episode_steps, env.num_actions)
    rewards, phases = _jax_rewards(env, actions)
    want = _numpy_rewards(V1, phases, actions)
    np.testing.assert_allclose(rewards, want, rtol=1e-5)  # float32 on the device
    v0 = _numpy_rewards(V0, phases, actions)
    assert np.abs(v0 - want).max() > 100 * np.abs(rewards - want).max()


def test_the_jax_backend_builds_its_env_from_the_run_id(monkeypatch: pytest.MonkeyPatch) -> None:
    """train.py --backend jax on HalfCar-v1: the rejax agent's env has v1's weights (the
    jitted training itself is replaced: what is checked is the env it is handed)."""
    pytest.importorskip("rejax")
    from training.run import jax_backend
    from training.run import session as runs

    train = _train_module(monkeypatch)
    cheap = [*CHEAP[:-2], "--env", "road_length=10", "n_harmonics=4", "--out", "unused"]
    args = train.parse_args(["--env-id", V1, "--backend", "jax", *cheap])
    plans = runs.plan_runs(args)
    handed: list[Any] = []

    def fake_train(algo: Any, steps: Any, seeds: Any) -> Any:
        handed.append(algo.env.config)
        return jax_backend.TrainResult({}, {}, 0.0, 1.0)

    monkeypatch.setattr(jax_backend, "train_seeds", fake_train)
    result, _ = jax_backend.train_plans(plans)
    assert result.env_config is handed[0]
    assert runs.trained_env(plans[0], result.env_config) == {
        "env_id": V1, "cost_weights": V1_WEIGHTS
    }  # fmt: skip


def test_train_py_on_v1_is_scored_with_the_v1_yardstick(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A cheap SB3 run on HalfCar-v1: the report records the id and the weights trained on,
    and its agent and references score as ``baselines.score`` scores the saved model on the
    same roads."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from baselines import score

    train = _train_module(monkeypatch)
    assert train.main(["--env-id", V1, *CHEAP, "--out", str(tmp_path), "--run-name", "v1"]) == 0
    run = tmp_path / "v1"
    report = json.loads((run / "report.json").read_text())
    assert report["training"]["env_id"] == report["config"]["env_id"] == V1
    assert report["training"]["cost_weights"] == V1_WEIGHTS
    assert {k: report["config"]["cost_weights"][k] for k in V1_WEIGHTS} == V1_WEIGHTS
    model = PPO.load(run / "model.zip", device="cpu")
    names = ("passive", "lqr", "preview_lq")
    scored = score(model, V1, ROAD, episodes=1, baselines=names, name="agent")
    assert scored.road_seeds == report["config"]["road_seeds"]
    for name in (*names, "agent"):
        ours = report["controllers"][name]
        theirs = scored.controllers[name]
        assert ours["mean_cost"] == theirs["mean_cost"], name
        assert ours["optimality_ratio"] == theirs["optimality_ratio"], name


def test_help_and_errors_list_every_version(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    train = _train_module(monkeypatch)
    help_text = train.build_parser().format_help()
    with pytest.raises(SystemExit) as stop:
        train.main(["--env-id", "gym_suspension/HalfCar-v9", "--out", "unused"])
    assert stop.value.code == 2
    error = capsys.readouterr().err
    for name in ("HalfCar", "FullCar", "TrackedVehicle"):
        for version in ("v0", "v1"):
            assert f"gym_suspension/{name}-{version}" in help_text
            assert f"gym_suspension/{name}-{version}" in error
