"""Scoring your own policy: ``baselines.score`` and the ``--policy`` / ``--model`` options.

Cheap throughout: one or two 20 m roads (100 steps at the defaults).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import baselines
import gym_suspension
from baselines.evaluation.controllers import (
    available_controllers,
    baseline_controllers,
    quarter_controllers,
)
from baselines.evaluation.scoring import Score, score
from baselines.semi_active import semi_active_controllers

ROOT = Path(__file__).resolve().parents[2]
ENV_IDS = (
    "gym_suspension/QuarterCar-v0",
    "gym_suspension/HalfCar-v0",
    "gym_suspension/FullCar-v0",
    "gym_suspension/TrackedVehicle-v0",
)
HALF = "gym_suspension/HalfCar-v0"
SHORT = {"road_length": 20.0, "n_harmonics": 50}  # few harmonics: the filter laws' J° is cheap
CHEAP_CLI = ["--episodes", "1", "--road-length", "20", "--no-figures", "--no-progress"]
CLI_ROAD = {"road_length": 20.0}  # the env CHEAP_CLI makes (the default harmonics)
POLICY_MODULE = """
import numpy as np


def skyhook(obs):
    heave_vel, pitch_rate = obs[4], obs[5]
    return np.clip([-0.5 * (heave_vel + pitch_rate), -0.5 * (heave_vel - pitch_rate)], -1, 1)


class Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(2), state
"""


def lqr_baseline(env_id: str, env_kwargs: dict[str, Any]) -> Any:
    """The env's LQR baseline, built as the evaluation builds it (a deterministic design)."""
    registry = quarter_controllers() if env_id == gym_suspension.ENV_ID else baseline_controllers()
    env = gym.make(env_id, obs_mode="state", **env_kwargs)
    try:
        return registry["lqr"].build(env)
    finally:
        env.close()


class UserLQR:
    """A user's predict object wrapping the LQR baseline."""

    def __init__(self, env_id: str) -> None:
        self.inner = lqr_baseline(env_id, SHORT)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.inner.predict(obs, state, episode_start, deterministic)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_baseline_scored_as_a_user_policy_gets_its_own_row(env_id: str) -> None:
    by_predict = score(UserLQR(env_id), env_id, SHORT, episodes=1, baselines=("lqr",))
    inner = lqr_baseline(env_id, SHORT)
    by_callable = score(lambda obs: inner.predict(obs)[0], env_id, SHORT, episodes=1,
                        baselines=("lqr",), name="mine")  # fmt: skip
    for result, name in ((by_predict, "policy"), (by_callable, "mine")):
        assert isinstance(result, Score) and result.policy == name
        assert set(result.controllers) == {"lqr", name}
        assert result.controllers[name] == result.controllers["lqr"]  # exactly: same rollouts
        assert result.road_seeds == [1_000_000]
        for row, metrics in result.table().items():
            assert metrics["optimality_ratio"] >= 1.0 - 1e-9, (env_id, row)


def test_every_baseline_by_default_and_the_cli_table(tmp_path: Path) -> None:
    result = score(lambda obs: np.zeros(2), HALF, SHORT, episodes=1)
    assert set(result.controllers) == {*baseline_controllers(), "policy"}
    for row, stats in result.controllers.items():
        assert stats["optimality_ratio"]["min"] >= 1.0 - 1e-9, row
    table = result.markdown()
    assert table.splitlines()[0].startswith("| controller | mean cost | J/J* |")
    assert "| policy |" in table and str(result) == table
    # The library's document is the evaluator's: the same numbers as a direct call.
    from baselines.evaluation.vehicles import run_evaluation

    direct = run_evaluation(HALF, {"passive": baseline_controllers()["passive"]}, SHORT, episodes=1)
    assert direct["controllers"]["passive"] == result.controllers["passive"]


def test_road_seeds_params_dicts_and_obs_mode() -> None:
    result = score(lambda obs: 0.0, env_kwargs={**SHORT, "params": {"ms": 1200}},
                   road_seeds=[7, 5], baselines=())  # fmt: skip
    assert result.road_seeds == [7, 5] and set(result.controllers) == {"policy"}
    assert result.document["config"]["params"]["ms"] == 1200.0
    seen = []
    score(lambda obs: seen.append(obs.shape) or np.zeros(2), HALF, {**SHORT, "obs_mode": "preview"},
          episodes=1, baselines=())  # fmt: skip
    assert seen[0] == gym.make(HALF, obs_mode="preview", **SHORT).observation_space.shape


def test_semi_active_and_binding_limits_get_their_references() -> None:
    semi = score(lambda obs: np.zeros(1), env_kwargs={"road_length": 10.0,
                 "actuator": "semi_active"}, episodes=1, baselines=("passive",))  # fmt: skip
    assert semi.family and {"optimality_ratio", "sa_best_ratio"} <= set(semi.row())
    assert "semi_active_best" in semi.controllers and "J/J_sa_best" in semi.markdown()
    limited = score(lambda obs: np.zeros(2), HALF, {**SHORT, "max_force": 300.0}, episodes=1,
                    baselines=("lqr",))  # fmt: skip
    assert limited.row()["constrained_ratio"] >= 1.0 - 1e-9
    assert "J/J*_c" in limited.markdown()


def test_bad_calls_name_the_argument() -> None:
    with pytest.raises(ValueError, match=r"env_id must be one of .*HalfCar-v0.*got 'Car-v9'"):
        score(lambda obs: 0.0, "Car-v9")
    with pytest.raises(ValueError, match=r"baselines: unknown name\(s\) \['warp'\].*'lqr'"):
        score(lambda obs: 0.0, env_kwargs=SHORT, baselines=("warp",))
    with pytest.raises(TypeError, match="baselines must be a sequence of names"):
        score(lambda obs: 0.0, env_kwargs=SHORT, baselines="lqr")
    with pytest.raises(ValueError, match=r"name 'lqr' is a baseline's row name"):
        score(lambda obs: 0.0, env_kwargs=SHORT, baselines=("lqr",), name="lqr")
    with pytest.raises(TypeError, match=r"policy must be an object with predict.*int 42"):
        score(42, env_kwargs=SHORT)
    with pytest.raises(
        ValueError, match=r"returned an action of shape \(3,\); the env takes \(2,\)"
    ):
        score(lambda obs: np.zeros(3), HALF, SHORT, episodes=1, baselines=())
    with pytest.raises(ValueError, match=r"params: unknown HalfCarParams field\(s\) \['nope'\]"):
        score(lambda obs: 0.0, HALF, {"params": {"nope": 1}})


def test_score_is_the_package_attribute() -> None:
    assert baselines.score is score


def test_every_params_class_is_exported() -> None:
    from gym_suspension.vehicles.registry import vehicle_spec

    exported = {"quarter": "QuarterCarParams", "half": "HalfCarParams",
                "full": "FullCarParams", "tracked": "TrackedVehicleParams"}  # fmt: skip
    for vehicle, name in exported.items():
        assert getattr(gym_suspension, name) is vehicle_spec(vehicle).params
        assert name in gym_suspension.__all__


# ----- the command lines ---------------------------------------------------------------------
def _cli(module: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300, env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _table(stdout: str) -> list[str]:
    """The first Markdown table printed (the comfort table follows it)."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return lines[start:end]


def test_cli_policy_on_the_half_car_prints_the_library_table(tmp_path: Path) -> None:
    (tmp_path / "my_policies.py").write_text(POLICY_MODULE)
    out = tmp_path / "eval"
    proc = _cli("baselines.evaluate", "--env-id", HALF, "--policy", "my_policies:skyhook",
                "--policy", "my_policies:Zero", "--controllers", "passive", "lqr", *CHEAP_CLI,
                "--out", str(out), cwd=tmp_path)  # fmt: skip
    sys.path.insert(0, str(tmp_path))
    try:
        import my_policies  # type: ignore[import-not-found]

        result = score(my_policies.skyhook, HALF, CLI_ROAD, episodes=1, name="policy:skyhook",
                       baselines=("passive", "lqr"))  # fmt: skip
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("my_policies", None)
    document = json.loads((out / "metrics.json").read_text())
    assert set(document["controllers"]) == {"passive", "lqr", "policy:skyhook", "policy:Zero"}
    assert document["controllers"]["policy:skyhook"] == result.controllers["policy:skyhook"]
    lines = _table(proc.stdout)
    assert [line for line in lines if "policy:Zero" not in line] == result.markdown().splitlines()


def test_cli_model_scores_a_tiny_ppo_on_the_half_car(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    env = gym.make(HALF, **SHORT)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    (tmp_path / "tiny").mkdir()
    model.save(tmp_path / "tiny" / "model.zip")  # a bare SB3 zip: no run_config.json
    out = tmp_path / "eval"
    _cli("training.evaluate", "--env-id", HALF, "--model", str(tmp_path / "tiny" / "model.zip"),
         "--controllers", "lqr", *CHEAP_CLI, "--out", str(out), cwd=tmp_path)  # fmt: skip
    document = json.loads((out / "metrics.json").read_text())
    assert document["labels"]["agent:tiny"] == "agent (ppo)"
    assert document["controllers"]["agent:tiny"]["optimality_ratio"]["min"] >= 1.0 - 1e-9
    assert "| agent:tiny |" in (out / "metrics.md").read_text()


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "td3", "ddpg"])
def test_the_algorithm_is_read_from_the_zip(algo: str, tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from training.evaluate import zip_algorithm
    from training.run.agents import algorithm_class

    model = algorithm_class(algo)("MlpPolicy", gym.make(HALF, **SHORT), device="cpu")
    model.save(tmp_path / "model.zip")
    assert zip_algorithm(tmp_path / "model.zip") == algo


def test_cli_model_without_a_model_names_the_path(tmp_path: Path) -> None:
    from training.evaluate import main

    with pytest.raises(SystemExit, match=r"--model .*nothing.zip: no SB3 model at"):
        main(["--env-id", HALF, "--model", str(tmp_path / "nothing.zip"), *CHEAP_CLI])
    with pytest.raises(SystemExit, match=r"python -m training.evaluate --model PATH"):
        from baselines.evaluate import main as baselines_main

        baselines_main(["--model", str(tmp_path / "nothing.zip"), *CHEAP_CLI])


@pytest.mark.parametrize(
    ("module", "env_argv"),
    [
        ("baselines.evaluate", []),
        ("baselines.evaluate", ["--env-id", HALF]),
        ("training.evaluate", []),
        ("training.evaluate", ["--env-id", HALF]),
    ],
)
def test_help_names_its_own_program_and_every_choice(
    module: str, env_argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib

    with pytest.raises(SystemExit) as exit_info:
        importlib.import_module(module).main([*env_argv, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: python -m {module} ")
    flat = " ".join(text.split())
    options = ["--env", "--env-id", "--policy", "--obs-mode", "--model", "--controllers",
               "--road-length", "--max-force", "--start"]  # fmt: skip
    if module == "training.evaluate":
        options.append("--algo")
        assert "{ppo,sac,td3,a2c,ddpg}" in flat
    for option in options:
        assert f"{option} " in flat, option
    names = {*available_controllers(HALF, {}), *semi_active_controllers(), "active_lqr"}
    if not env_argv:
        names |= set(available_controllers(gym_suspension.ENV_ID, {}))
    for name in names:
        assert f"'{name}'" in flat, name


def test_algo_choices_are_the_loaders() -> None:
    from baselines.evaluation.options import ALGORITHM_CHOICES
    from training.run.agents import ALGORITHMS

    assert ALGORITHM_CHOICES == ALGORITHMS


@pytest.mark.parametrize(
    ("module", "env_id", "field"),
    [
        ("baselines.evaluate", "gym_suspension/HalfCar-v0", "ms"),
        ("training.evaluate", "gym_suspension/FullCar-v0", "ms"),
        ("baselines.evaluate", "gym_suspension/QuarterCar-v0", "ks"),
    ],
)
def test_cli_env_params_replace_fields_of_the_vehicles_params(
    module: str, env_id: str, field: str, tmp_path: Path
) -> None:
    import importlib

    main = importlib.import_module(module).main
    argv = ["--env-id", env_id, "--controllers", "passive", "--episodes", "1", "--road-length",
            "10", "--no-figures", "--no-progress", "--out", str(tmp_path)]  # fmt: skip
    document = main([*argv, "--env", f'params={{"{field}": 1234.5}}'])
    assert document["config"]["params"][field] == 1234.5
    with pytest.raises(
        SystemExit, match=r"params: unknown .*Params field\(s\) \['nope'\].*allowed"
    ):
        main([*argv, "--env", 'params={"nope": 1}'])
