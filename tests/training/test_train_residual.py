"""train.py --residual LAW: the agent's action added to a law's before the env's limit."""

from __future__ import annotations

import importlib.util
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension  # noqa: F401  (registers the ids)
from baselines.evaluation.common import EVAL_SEED_BASE, ControllerSpec
from baselines.evaluation.rollout import rollout
from baselines.observer import SensorLQGPolicy
from baselines.policies import LQRPolicy
from baselines.state_lqg import StateLQGPolicy
from gym_suspension import ENV_ID

pytest.importorskip("stable_baselines3")

REPO = Path(__file__).resolve().parents[2]
ROAD = {"road_length": 10.0}
CHEAP = ["--total-timesteps", "512", "--n-envs", "2", "--final-episodes", "1",
         "--eval-freq", "1000000", "--eval-episodes", "1", "--no-progress", "--no-tensorboard",
         "--hyperparams", '{"n_steps": 256, "batch_size": 128, "n_epochs": 1}',
         "--env", "road_length=10"]  # fmt: skip


def _train_module() -> Any:
    spec = importlib.util.spec_from_file_location("train_script", REPO / "train.py")
    train = importlib.util.module_from_spec(spec)
    sys.modules["train_script"] = train  # dataclasses look it up
    spec.loader.exec_module(train)
    return train


@pytest.fixture(scope="module")
def train() -> Iterator[Any]:
    """train.py's module, its final comparisons against the LQR alone (to keep them cheap)."""
    from baselines.evaluation.controllers import quarter_controllers
    from training.run import report

    module = _train_module()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(report, "quarter_controllers", lambda: {"lqr": quarter_controllers()["lqr"]})
        patch.setattr(report, "quarter_limited_controllers", dict)
        yield module
    sys.modules.pop("train_script", None)


@pytest.fixture(scope="module")
def lqr_run(train: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One cheap PPO run with --residual lqr (the batched env)."""
    out = tmp_path_factory.mktemp("residual")
    assert train.main(["--residual", "lqr", *CHEAP, "--out", str(out), "--run-name", "r"]) == 0
    return out / "r"


class ConstantLaw:
    """A stub law: the same unclipped action on every step."""

    def __init__(self, env: Any, value: float) -> None:
        self.config = env if hasattr(env, "max_forces") else env.unwrapped.config
        self.value = value

    def unclipped_action(self, obs: Any, episode_start: Any = None) -> np.ndarray:
        obs = np.asarray(obs)
        return np.full((*obs.shape[:-1], 1), self.value)


@pytest.mark.parametrize(("law", "agent", "applied"), [(0.8, 0.5, 1.0), (1.3, -0.5, 0.8)])
def test_the_wrapper_adds_before_the_clip(law: float, agent: float, applied: float) -> None:
    from gym_suspension.envs.sb3 import QuarterCarVecEnv
    from training.run.residual import residual_vec_env

    spec = ControllerSpec("state", lambda e: ConstantLaw(e, law))
    venv = residual_vec_env(QuarterCarVecEnv(num_envs=2, **ROAD), spec, "constant")
    venv.seed(0)
    venv.reset()
    venv.step(np.full((2, 1), agent, dtype=np.float32))
    max_force = venv.get_attr("config")[0].max_forces[0]
    last = np.asarray(venv.get_attr("last_force"), dtype=float).reshape(-1)
    np.testing.assert_allclose(last, applied * max_force, rtol=1e-6)


@pytest.mark.parametrize("law_class", [LQRPolicy, StateLQGPolicy, SensorLQGPolicy])
def test_a_zero_residual_is_the_law_exactly(law_class: type) -> None:
    """On a road, law + zero agent (filters told the applied force) costs the law's J."""
    from training.run.residual import ResidualPolicy

    mode = "sensors" if law_class is SensorLQGPolicy else "state"

    class Zero:
        def predict(self, obs: Any, state: Any = None, **_: Any) -> tuple[np.ndarray, Any]:
            return np.zeros((*np.shape(obs)[:-1], 1), dtype=np.float32), state

    env = gym.make(ENV_ID, obs_mode=mode, **ROAD)
    alone = rollout(env, law_class(env), EVAL_SEED_BASE)
    both = rollout(env, ResidualPolicy(law_class(env), Zero(), "law"), EVAL_SEED_BASE)
    np.testing.assert_array_equal(both.force, alone.force)
    assert both.cost.mean() == alone.cost.mean()


def test_a_filter_law_follows_the_force_applied() -> None:
    """With a residual, the state LQG's estimate tracks the car that was driven."""
    from training.run.residual import ResidualPolicy

    class Push:
        def predict(self, obs: Any, state: Any = None, **_: Any) -> tuple[np.ndarray, Any]:
            return np.full((*np.shape(obs)[:-1], 1), 0.05, dtype=np.float32), state

    env = gym.make(ENV_ID, obs_mode="state", **ROAD)
    errors = {}
    for told in (True, False):
        law = StateLQGPolicy(env)
        policy = ResidualPolicy(law if told else _Untold(law), Push(), "state_lqg")
        obs, _ = env.reset(seed=EVAL_SEED_BASE, options={"road_seed": EVAL_SEED_BASE})
        error = []
        for k in range(env.unwrapped.n_episode_steps):
            action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
            n = env.unwrapped.vehicle.n_states
            error.append(np.abs(law.state_estimate[0, :n] - env.unwrapped.state).max())
            obs, *_ = env.step(action)
        errors[told] = float(np.mean(error[10:]))
    assert errors[True] < 0.5 * errors[False]


class _Untold:
    """A filter law whose ``applied`` the wrapper cannot see (its own command assumed)."""

    def __init__(self, law: Any) -> None:
        self.law, self.config = law, law.config

    def unclipped_action(self, obs: Any, episode_start: Any = None) -> Any:
        return self.law.unclipped_action(obs, episode_start)


def test_the_report_scores_agent_plus_law(lqr_run: Path) -> None:
    report = json.loads((lqr_run / "report.json").read_text())
    config = json.loads((lqr_run / "run_config.json").read_text())
    assert report["training"]["residual"] == "lqr" and config["residual"] == "lqr"
    assert "lqr (residual)" in report["labels"]["agent"]
    assert "- residual on `lqr`" in (lqr_run / "report.md").read_text()


def test_zero_agent_output_costs_the_law_on_the_test_roads(
    lqr_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The run's combined policy, as the report builds it, with the agent's output 0."""
    from training.run.agents import AgentPolicy
    from training.run.report import evaluate_run

    def zero(self: Any, observation: Any, state: Any = None, **_: Any) -> Any:
        return np.zeros((*np.shape(observation)[:-1], 1), dtype=np.float32), state

    monkeypatch.setattr(AgentPolicy, "predict", zero)
    document = evaluate_run(lqr_run, episodes=1, out_dir=tmp_path, progress=False)
    controllers = document["controllers"]
    assert controllers["agent"]["mean_cost"] == controllers["lqr"]["mean_cost"]


def test_eval_only_rescores_the_combined_policy(train: Any, lqr_run: Path) -> None:
    assert train.main(["--eval-only", str(lqr_run), "--no-progress"]) == 0
    again = json.loads((lqr_run / "reevaluation" / "report.json").read_text())
    first = json.loads((lqr_run / "report.json").read_text())
    agent = again["controllers"]["agent"]
    assert agent["mean_cost"] == first["controllers"]["agent"]["mean_cost"]
    assert "lqr (residual)" in again["labels"]["agent"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--residual", "nope"], r"--residual must be one of \[.*'lqr'.*got 'nope'"),
        (["--residual", "clairvoyant"], r"--residual must be one of"),
        (
            ["--residual", "preview_lq"],
            r"--residual 'preview_lq' observes obs_mode='preview'"
            r".*--obs-mode is 'state'.*\['lqr'",
        ),  # fmt: skip
        (
            ["--residual", "lqr", "--obs-mode", "sensors"],
            r"laws for 'sensors' are \['sensor_lqg'\]",
        ),
        (["--residual", "lqr", "--backend", "jax"], r"--residual 'lqr' needs --backend sb3"),
    ],
)
def test_bad_residuals_are_refused(
    train: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    assert train.main([*extra, *CHEAP, "--out", str(tmp_path)]) == 2
    assert __import__("re").search(message, capsys.readouterr().err)
    assert not any(tmp_path.iterdir())  # refused before any run folder


def test_the_laws_are_the_evaluations_baselines_but_oracles() -> None:
    from training.run.residual import residual_laws

    quarter = residual_laws(ENV_ID, {})
    assert {"lqr", "state_lqg", "sensor_lqg", "preview_lq"} <= set(quarter)
    assert "clairvoyant" not in quarter
    semi = residual_laws(ENV_ID, {"actuator": "semi_active"})
    assert "clipped_lqr" in semi and not {"active_lqr", "semi_active_best"} & set(semi)


def test_no_vector_residual_runs(train: Any, tmp_path: Path) -> None:
    argv = ["--residual", "skyhook", "--no-vector", "--algo", "sac", "--total-timesteps", "64",
            "--n-envs", "1", "--final-episodes", "1", "--eval-freq", "1000000", "--no-progress",
            "--no-tensorboard", "--hyperparams", '{"learning_starts": 32}', "--env",
            "road_length=10", "--out", str(tmp_path), "--run-name", "s"]  # fmt: skip
    assert train.main(argv) == 0
    report = json.loads((tmp_path / "s" / "report.json").read_text())
    assert report["training"]["residual"] == "skyhook"


@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_behaviour_cloning_makes_the_policy_act_as_the_law(
    algo: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After --bc-from's fit, the untrained policy's deterministic action is the law's."""
    from stable_baselines3.common.vec_env import VecNormalize

    from gym_suspension.envs.sb3 import QuarterCarVecEnv
    from training.run import clone
    from training.run.agents import algorithm_class
    from training.run.residual import check_residual

    monkeypatch.setattr(clone, "BC_STEPS", 2048)
    venv = VecNormalize(QuarterCarVecEnv(num_envs=2, **ROAD), norm_reward=False)
    venv.seed(0)
    small = {"net_arch": [64, 64]}
    model = algorithm_class(algo)("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=small)
    law_spec = check_residual("lqr", ENV_ID, ROAD, "state")
    obs, target = clone.law_demonstrations(venv, law_spec, 512)
    before = np.mean((model.predict(obs, deterministic=True)[0] - target) ** 2)
    mse = clone.behaviour_clone(model, algo, venv, law_spec)
    after = np.mean((model.predict(obs, deterministic=True)[0] - target) ** 2)
    assert mse < 1e-3 and after < 1e-3 < before


def test_bc_from_is_recorded_and_checked(
    train: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from training.run import clone

    monkeypatch.setattr(clone, "BC_STEPS", 256)
    monkeypatch.setattr(clone, "BC_EPOCHS", 2)
    assert train.main(["--bc-from", "lqr", *CHEAP, "--out", str(tmp_path), "--run-name", "b"]) == 0
    report = json.loads((tmp_path / "b" / "report.json").read_text())
    assert report["training"]["bc_from"] == "lqr" and report["training"]["bc_mse"] >= 0
    assert json.loads((tmp_path / "b" / "run_config.json").read_text())["bc_from"] == "lqr"
    assert "residual" not in report["training"]
    for extra, message in (
        (["--bc-from", "preview_lq"], r"--bc-from 'preview_lq' observes obs_mode='preview'"),
        (["--bc-from", "lqr", "--backend", "jax"], r"--bc-from 'lqr' needs --backend sb3"),
        (["--bc-from", "lqr", "--residual", "lqr"], r"--bc-from 'lqr' and --residual 'lqr' do"),
    ):
        assert train.main([*extra, *CHEAP, "--out", str(tmp_path / "x")]) == 2
        assert __import__("re").search(message, capsys.readouterr().err)
