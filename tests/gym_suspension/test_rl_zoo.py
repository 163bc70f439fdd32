"""Every env id trains under RL Zoo's own trainer (the quarter car with the repository's
hyperparameter files, the other vehicles with the quarter car's PPO settings)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import gym_suspension

ROOT = Path(__file__).resolve().parents[2]
IDS = [gym_suspension.ENV_ID, *gym_suspension.VEHICLE_ENV_IDS.values()]

pytest.importorskip("rl_zoo3")


def hyperparameter_file(algo: str, env_id: str, tmp_path: Path) -> Path:
    """The repository's file for ``algo`` if it names ``env_id``, else a copy of its
    quarter-car entry under ``env_id`` (RL Zoo refuses an env its file does not name)."""
    import yaml

    path = ROOT / "hyperparams" / f"{algo}.yml"
    entries = yaml.safe_load(path.read_text())
    if env_id in entries:
        return path
    copy = tmp_path / f"{algo}.yml"
    copy.write_text(yaml.safe_dump({env_id: entries[gym_suspension.ENV_ID]}))
    return copy


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("algo", ["ppo"])
def test_rl_zoo_trains_the_registered_env(tmp_path: Path, algo: str, env_id: str) -> None:
    command = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        algo,
        "--env",
        env_id,
        "--gym-packages",
        "gym_suspension",
        "-conf",
        str(hyperparameter_file(algo, env_id, tmp_path)),
        "-n",
        "1024",  # one rollout of 2 x 512 steps and one PPO update
        "--hyperparams",
        "n_envs:2",
        "n_steps:512",
        "--log-folder",
        str(tmp_path / "logs"),
        "--eval-freq",
        "-1",
    ]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    name = env_id.replace("/", "-")  # RL Zoo's folder and file name for the id
    saved = list((tmp_path / "logs" / algo).glob(f"{name}_*/{name}.zip"))
    assert saved, f"no model saved under {tmp_path / 'logs' / algo}: {result.stdout[-2000:]}"


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_hyperparameter_files_name_the_env(algo: str) -> None:
    text = (ROOT / "hyperparams" / f"{algo}.yml").read_text()
    assert "gym_suspension/QuarterCar-v0:" in text
