"""train.py on the vehicle family: the env id, the vehicle's presets and baselines."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from training.protocol.tasks import SUITE, run_scores
from training.run.presets import resolve_preset

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--total-timesteps", "1024", "--n-envs", "2", "--final-episodes", "1",
        "--eval-freq", "1024", "--eval-episodes", "1", "--no-progress", "--no-tensorboard",
        "--env", "road_length=60.0", "n_harmonics=50"]  # fmt: skip


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)  # fmt: skip


@pytest.mark.slow
def test_train_py_trains_and_reevaluates_on_the_half_car(tmp_path: Path) -> None:
    proc = run("--env-id", "gym_suspension/HalfCar-v0", *TINY, "--out", str(tmp_path),
               "--run-name", "half")  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "half"
    config = json.loads((run_dir / "run_config.json").read_text())
    assert config["env_id"] == "gym_suspension/HalfCar-v0"
    report = json.loads((run_dir / "report.json").read_text())
    controllers = report["controllers"]
    assert {"agent", "lqr", "clairvoyant", "passive"} <= set(controllers)
    ratios = {name: c["optimality_ratio"]["mean"] for name, c in controllers.items()}
    assert ratios["clairvoyant"] == pytest.approx(1.0, abs=1e-9)
    assert min(ratios.values()) >= 1.0 - 1e-9  # J* bounds every controller, the agent too
    scores = run_scores(report, SUITE["half-state"])  # the benchmark scores this run
    assert scores["optimality_ratio"] == pytest.approx(ratios["agent"])
    assert scores["reference"]["optimality_ratio"] == pytest.approx(ratios["state_lqg"])
    assert 0.0 < scores["reference"]["normalised_score"] < 1.0  # between passive and J*
    again = run("--eval-only", str(run_dir))
    assert again.returncode == 0, again.stderr[-3000:]
    redo = json.loads((run_dir / "reevaluation" / "report.json").read_text())
    assert redo["controllers"]["agent"]["mean_cost"] == controllers["agent"]["mean_cost"]


def test_env_id_is_checked_and_names_the_run(tmp_path: Path) -> None:
    proc = run("--env-id", "gym_suspension/Bicycle-v0", "--out", str(tmp_path))
    assert proc.returncode == 2 and "--env-id" in proc.stderr
    proc = run("--env-id", "gym_suspension/HalfCar-v0", "--env", "track_coherence=1.0",
               "--out", str(tmp_path))  # fmt: skip
    assert proc.returncode == 2 and "track_coherence" in proc.stderr


def test_vehicle_presets_are_picked_for_their_vehicle() -> None:
    assert resolve_preset("ppo", "state", vehicle="half")["total_timesteps"] == 5_000_000
    assert resolve_preset("ppo", "state", vehicle="tracked")["total_timesteps"] == 4_000_000
    quarter = resolve_preset("ppo", "state")
    assert quarter["total_timesteps"] == 1_000_000
    # No vehicle preset for this mode: the quarter car's applies.
    assert resolve_preset("ppo", "preview", vehicle="half") == resolve_preset("ppo", "preview")


@pytest.mark.slow
def test_train_py_trains_and_scores_a_scenario_task(tmp_path: Path) -> None:
    """The suite's quarter-speed-bump task on a cheap budget: its report scores it against
    J* and the LQR on the bump road, with the transient metrics (strict JSON)."""
    task = SUITE["quarter-speed-bump"]
    args = [*task.train_args("ppo", 0, total_timesteps=1024), "--n-envs", "2",
            "--eval-freq", "1024", "--no-tensorboard", "--out", str(tmp_path),
            "--run-name", "bump"]  # fmt: skip
    proc = run(*args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "bump"
    config = json.loads((run_dir / "run_config.json").read_text())
    assert config["env_kwargs"]["road"] == "speed_bump(at=10)"

    def refuse(constant: str) -> None:
        raise ValueError(f"{constant} in report.json")

    report = json.loads((run_dir / "report.json").read_text(), parse_constant=refuse)
    assert report["transients"]["scenario"] == ["speed_bump"]
    assert len(report["config"]["road_seeds"]) == 1
    scores = run_scores(report, task)
    assert scores["reference"]["name"] == task.reference == "state_lqg"
    assert scores["optimality_ratio"] >= 1.0 - 1e-9
    assert scores["reference"]["optimality_ratio"] > 1.0
    assert 0.0 < scores["reference"]["normalised_score"] < 1.0  # between passive and J*


def test_road_option_of_train_py_is_the_env_road_keyword(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--road SPEC`` plans the run ``--env road=SPEC`` plans."""
    import importlib.util

    from training.run.session import plan_run

    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    assert spec is not None and spec.loader is not None
    train = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, train)  # its dataclass looks itself up
    spec.loader.exec_module(train)
    common = ["--env-id", "gym_suspension/HalfCar-v0", "--out", str(tmp_path)]
    by_road = plan_run(train.parse_args([*common, "--road", "speed_bump(at=10)",
                                         "--run-name", "a"]))  # fmt: skip
    by_env = plan_run(train.parse_args([*common, "--env", "road=speed_bump(at=10)",
                                        "--run-name", "b"]))  # fmt: skip
    assert by_road.env_kwargs == by_env.env_kwargs
    assert by_road.env_kwargs["road"] == "speed_bump(at=10)"
