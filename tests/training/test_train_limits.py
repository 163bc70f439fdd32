"""train.py under a binding force limit: the report is scored against J*_c."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from training.protocol.tasks import SUITE, run_scores

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_a_run_at_150_newtons_reports_mpc_and_the_constrained_optimum(tmp_path: Path) -> None:
    task = SUITE["quarter-preview-f150"]
    args = [*task.train_args("ppo", 0, total_timesteps=1024), "--n-envs", "2",
            "--final-episodes", "2", "--eval-freq", "0", "--no-tensorboard",
            "--env", "max_force=150.0", "road_length=60.0", "n_harmonics=50",
            "--out", str(tmp_path), "--run-name", "f150"]  # fmt: skip
    proc = subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads((tmp_path / "f150" / "report.json").read_text())
    controllers = report["controllers"]
    assert {"mpc_state", "mpc_preview", "mpc_full", "agent"} <= set(controllers)
    j_c = report["constrained_optimum"]["mean_cost"]
    for name, entry in controllers.items():
        if name != "clairvoyant":  # the unconstrained oracle may exceed the limit
            assert entry["constrained_ratio"]["min"] >= 1.0 - 1e-6, name  # J*_c bounds them
    scores = run_scores(report, task)
    assert scores["yardstick"] == "constrained"
    assert scores["yardstick_cost"] == pytest.approx(sum(j_c.values()) / len(j_c))
    assert scores["optimality_ratio"] == controllers["agent"]["constrained_ratio"]["mean"]
    assert scores["reference"]["name"] == "mpc_preview"
    assert scores["reference"]["optimality_ratio"] < controllers["lqr"]["constrained_ratio"]["mean"]


def test_the_family_vector_env_of_the_quarter_car_steps_like_its_single_env() -> None:
    import gymnasium as gym
    import numpy as np

    from gym_suspension.envs.sb3 import VehicleVecEnv

    venv = VehicleVecEnv("quarter", 2, actuator="semi_active")
    venv.seed(7)
    venv.reset()
    env = gym.make("gym_suspension/QuarterCar-v0", actuator="semi_active")
    env.reset(seed=7)
    actions = np.linspace(-1, 1, 20, dtype=np.float32)
    for a in actions:
        venv.step_async(np.full((2, 1), a, dtype=np.float32))
        _, rewards, _, infos = venv.step_wait()
        _, reward, *_, info = env.step(np.array([a], dtype=np.float32))
        assert rewards[0] == reward and infos[0]["damping"] == info["damping"]


@pytest.mark.slow
def test_train_py_on_the_semi_active_quarter_car_reports_its_laws_and_references(
    tmp_path: Path,
) -> None:
    args = ["--total-timesteps", "1024", "--n-envs", "2", "--final-episodes", "1",
            "--eval-freq", "0", "--no-progress", "--no-tensorboard",
            "--env", 'actuator="semi_active"', "road_length=40.0", "n_harmonics=50",
            "--out", str(tmp_path), "--run-name", "sa"]  # fmt: skip
    proc = subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads((tmp_path / "sa" / "report.json").read_text())
    assert report["config"]["vehicle"] == "quarter"  # the family's evaluation
    controllers = report["controllers"]
    assert {"clipped_lqr", "skyhook_continuous", "skyhook_on_off", "active_lqr",
            "semi_active_best", "agent", "passive"} <= set(controllers)  # fmt: skip
    ratios = {n: c["optimality_ratio"]["mean"] for n, c in controllers.items()}
    assert min(ratios.values()) >= 1.0 - 1e-9  # the active optimum bounds them all
    # The suite's semi-active task scores such a report against the semi-active best found
    # (upper reference), with the active optimum beside it as the lower bound.
    from training.protocol.tasks import SUITE, run_scores

    task = SUITE["quarter-semi-active"]
    assert task.train_args("ppo", 0)[-2:] == ["--env", 'actuator="semi_active"']
    scores = run_scores(report, task)
    best = controllers["semi_active_best"]["mean_cost"]["mean"]
    agent = controllers["agent"]["mean_cost"]["mean"]
    passive = controllers["passive"]["mean_cost"]["mean"]
    assert scores["yardstick"] == "semi_active_best" and scores["yardstick_cost"] == best
    upper = controllers["agent"]["sa_best_ratio"]["mean"]
    assert scores["optimality_ratio"] == pytest.approx(upper)
    assert scores["normalised_score"] == pytest.approx((passive - agent) / (passive - best))
    assert scores["lower_bound"]["name"] == "J*"
    assert scores["lower_bound"]["optimality_ratio"] == ratios["agent"] >= 1.0
    assert scores["reference"]["name"] == "clipped_lqr"
    assert scores["lower_bound"]["reference_ratio"] == ratios["clipped_lqr"]


@pytest.mark.slow
def test_a_vehicle_run_under_a_binding_limit_reports_mpc(tmp_path: Path) -> None:
    args = ["--env-id", "gym_suspension/HalfCar-v0", "--total-timesteps", "1024",
            "--n-envs", "2", "--final-episodes", "1", "--eval-freq", "0", "--no-progress",
            "--no-tensorboard", "--env", "max_force=150.0", "road_length=40.0", "n_harmonics=50",
            "--out", str(tmp_path), "--run-name", "half150"]  # fmt: skip
    proc = subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    controllers = json.loads((tmp_path / "half150" / "report.json").read_text())["controllers"]
    assert {"mpc_state", "mpc_preview", "mpc_full", "agent"} <= set(controllers)
    assert all("constrained_ratio" in c for c in controllers.values())
