"""Every command and snippet README.md and the Makefile show, run in a cheap form.

A command that a user copies from the README must work (a broken `make paper` once
reached main because nothing ran it). Each README command maps to the cheap run below;
a command added to the README without one fails `test_every_readme_command_has_a_cheap_run`.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
MAKEFILE = (ROOT / "Makefile").read_text()
PY = sys.executable
STAMP = ".venv/.installed"  # make -o: never (re)install; run with this interpreter
TIMEOUT = 600
TRAIN_CHEAP = (
    "--total-timesteps 512 --n-envs 2 --final-episodes 1 --eval-freq 1000000 "
    "--no-progress --no-tensorboard"
)


def fenced_blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.DOTALL)


def readme_commands() -> set[str]:
    """Shell lines of the ```bash blocks and inline `python|make|pip ...` spans."""
    commands = set()
    for block in fenced_blocks("bash"):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line:
                commands.add(line)
    for span in re.findall(r"`((?:python|make|pip|tensorboard) [^`]*)`", README):
        commands.add(" ".join(span.split()))
    return commands


def run(argv: list[str], cwd: Path, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy"}
    result = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    assert result.returncode == 0, (
        f"{shlex.join(argv)} failed ({result.returncode}):\n"
        f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    )
    return result


def make(target: str, args: str = "") -> list[str]:
    argv = ["make", "-C", str(ROOT), "-o", STAMP, target, f"PY={PY}"]
    return [*argv, f"ARGS={args}"] if args else argv


# ----- the cheap runs, by README command -------------------------------------------------
def train(extra: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        out = run([PY, "train.py", *shlex.split(extra), *shlex.split(TRAIN_CHEAP), "--out",
                   str(tmp)], ROOT)  # fmt: skip
        assert "run folder:" in out.stdout
        (run_dir,) = tmp.iterdir()
        assert (run_dir / "report.json").is_file() and (run_dir / "model.zip").is_file()

    return check


def train_jax(tmp: Path) -> None:
    """Two seeds in one call (the README shows five), each a run folder with its report."""
    pytest.importorskip("rejax")
    extra = "--backend jax --seeds 0-1 --hyperparams '{\"n_steps\": 256}'"
    run([PY, "train.py", *shlex.split(extra), *shlex.split(TRAIN_CHEAP), "--out", str(tmp)],
        ROOT)  # fmt: skip
    runs = sorted(tmp.iterdir())
    assert len(runs) == 2 and all((r / "report.json").is_file() for r in runs)
    assert all((r / "model.npz").is_file() for r in runs)


def train_jax_sac(tmp: Path) -> None:
    """rejax SAC, two seeds in one call, each a run folder with its report."""
    pytest.importorskip("rejax")
    extra = "--backend jax --algo sac --seeds 0-1 --hyperparams '{\"learning_starts\": 128}'"
    run([PY, "train.py", *shlex.split(extra), *shlex.split(TRAIN_CHEAP), "--out", str(tmp)],
        ROOT)  # fmt: skip
    runs = sorted(tmp.iterdir())
    assert len(runs) == 2 and all((r / "model.npz").is_file() for r in runs)


def make_train(tmp: Path) -> None:
    out = run(make("train", f"{TRAIN_CHEAP} --out {tmp}"), ROOT)
    assert "run folder:" in out.stdout
    assert (next(tmp.iterdir()) / "report.md").is_file()


def make_train_preview(tmp: Path) -> None:
    run(make("train", f"--obs-mode preview {TRAIN_CHEAP} --out {tmp}"), ROOT)
    (run_dir,) = tmp.iterdir()
    assert "preview" in run_dir.name


def eval_only(tmp: Path) -> None:
    train("")(tmp)
    (run_dir,) = tmp.iterdir()
    out = run([PY, "train.py", "--eval-only", str(run_dir)], ROOT)
    assert str(run_dir / "reevaluation") in out.stdout
    assert (run_dir / "reevaluation" / "report.json").is_file()


def make_paper(tmp: Path) -> None:
    run(make("paper", f"--episodes 1 --quick --out {tmp}"), ROOT)
    for name in ("metrics.json", "paper.md", "fig3_body_acc.png"):
        assert (tmp / name).is_file(), name


def evaluate(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--episodes", "1", "--no-figures", "--no-progress",
         "--out", str(tmp)], ROOT)  # fmt: skip
    assert "clairvoyant" in (tmp / "metrics.md").read_text()


def evaluate_help(tmp: Path) -> None:
    assert "(default: 10)" in run([PY, "-m", "baselines.evaluate", "--help"], ROOT).stdout


def train_help(tmp: Path) -> None:
    assert "--total-timesteps" in run([PY, "train.py", "--help"], ROOT).stdout


def evaluate_half_car(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0", "--episodes",
         "1", "--road-length", "40", "--no-progress", "--out", str(tmp)], ROOT)  # fmt: skip
    assert "clairvoyant" in (tmp / "metrics.md").read_text()
    assert (tmp / "transmissibility.png").is_file()


def evaluate_max_force(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--max-force", "150", "--episodes", "1",
         "--controllers", "lqr", "clairvoyant", "mpc_state", "--no-figures", "--no-progress",
         "--out", str(tmp)], ROOT)  # fmt: skip
    report = (tmp / "metrics.md").read_text()
    assert "| J/J*_c |" in report and "mpc_state" in report


def evaluate_half_car_max_force(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0", "--max-force",
         "300", "--episodes", "1", "--road-length", "20", "--n-harmonics", "10", "--no-figures",
         "--no-progress", "--out", str(tmp)], ROOT)  # fmt: skip
    report = (tmp / "metrics.md").read_text()
    assert "J/J*_c" in report and "mpc_full" in report and "sensor_lqg" in report


def evaluate_semi_active(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0", "--env",
         "actuator=semi_active", "--episodes", "1", "--road-length", "10", "--no-figures",
         "--no-progress", "--out", str(tmp)], ROOT)  # fmt: skip
    report = (tmp / "metrics.md").read_text()
    assert "J/J_sa_best (upper ref.)" in report and "LOWER" in report
    assert "clipped_lqr" in report and "semi_active_best" in report


def evaluate_quarter_semi_active(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--env", "actuator=semi_active", "--episodes", "1",
         "--road-length", "10", "--no-figures", "--no-progress", "--out", str(tmp)],
        ROOT)  # fmt: skip
    report = (tmp / "metrics.md").read_text()
    assert "gym_suspension/QuarterCar-v0" in report and "semi_active_best" in report


def evaluate_with_agent(tmp: Path) -> None:
    run([PY, "train.py", *shlex.split(TRAIN_CHEAP), "--env", "road_length=10",
         "--out", str(tmp), "--run-name", "agent"], ROOT)  # fmt: skip
    run([PY, "-m", "training.evaluate", "--model", str(tmp / "agent" / "model.zip"),
         "--episodes", "1", "--quick", "--no-figures", "--no-progress",
         "--controllers", "passive", "lqr", "--out", str(tmp / "eval")], ROOT)  # fmt: skip
    assert "agent:agent" in (tmp / "eval" / "metrics.md").read_text()


def readme_skyhook() -> str:
    """The README's hand-written controller: the ``skyhook`` function of its snippet."""
    (block,) = [b for b in fenced_blocks("python") if "def skyhook(" in b]
    body = block.split("def skyhook(", 1)[1].split("\n\n", 1)[0]
    return "import numpy as np\n\n\ndef skyhook(" + body + "\n"


def evaluate_policy_half_car(tmp: Path) -> None:
    (tmp / "my_policy.py").write_text(readme_skyhook())
    run([PY, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0", "--policy",
         "my_policy:skyhook", "--controllers", "passive", "lqr", "--episodes", "1",
         "--road-length", "20", "--no-figures", "--no-progress", "--out", str(tmp / "eval")],
        tmp)  # fmt: skip
    assert "| policy:skyhook |" in (tmp / "eval" / "metrics.md").read_text()


def evaluate_model_half_car(tmp: Path) -> None:
    train_tiny = (
        "import gymnasium as gym, gym_suspension\n"
        "from stable_baselines3 import PPO\n"
        "env = gym.make('gym_suspension/HalfCar-v0', road_length=20.0)\n"
        "PPO('MlpPolicy', env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device='cpu')"
        ".learn(256).save('agent.zip')\n"
    )
    run([PY, "-c", train_tiny], tmp)
    run([PY, "-m", "training.evaluate", "--env-id", "gym_suspension/HalfCar-v0", "--model",
         "agent.zip", "--controllers", "lqr", "--episodes", "1", "--road-length", "20",
         "--no-figures", "--no-progress", "--out", str(tmp / "eval")], tmp)  # fmt: skip
    assert "| agent:agent |" in (tmp / "eval" / "metrics.md").read_text()


def evaluate_nonlinear(tmp: Path) -> None:
    run([PY, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0", "--env",
         "bump_stops=true", "tire_contact=unilateral", "--episodes", "1", "--road-length", "10",
         "--controllers", "passive", "lqr", "clairvoyant", "--no-figures", "--no-progress",
         "--out", str(tmp)], ROOT)  # fmt: skip
    report = (tmp / "metrics.md").read_text()
    assert "J/J* (linear reference)" in report and "NOT a bound" in report
    assert json.loads((tmp / "metrics.json").read_text())["nonlinear"]["bump_stops"] is True


def sweep_help(tmp: Path) -> None:
    out = run([PY, "sweep.py", "--help"], ROOT).stdout
    assert "--tasks" in out and "--aggregate" in out


def sweep_tasks(tmp: Path) -> None:
    out = run([PY, "sweep.py", "--list-tasks"], ROOT).stdout
    assert "quarter-state" in out


def aggregate_committed_leaderboard(tmp: Path) -> None:
    import shutil

    shutil.copytree(ROOT / "results" / "leaderboard", tmp / "board")  # never rewrite results/
    run([PY, "sweep.py", "--aggregate", str(tmp / "board"), "--bootstrap-reps", "200"], ROOT)
    board = json.loads((tmp / "board" / "leaderboard.json").read_text())
    assert {(r["task"], r["algo"]) for r in board["rows"]} >= {
        ("quarter-state", "ppo"), ("quarter-preview", "ppo")}  # fmt: skip


def sweep_and_aggregate(tmp: Path) -> None:
    out = tmp / "sweep"
    run([PY, "sweep.py", "--tasks", "quarter-state", "--algos", "ppo", "--seeds", "1",
         "--total-timesteps", "1024", "--out", str(out)], ROOT)  # fmt: skip
    run([PY, "sweep.py", "--aggregate", str(out)], ROOT)
    board = json.loads((out / "leaderboard.json").read_text())
    rows = board["rows"] if isinstance(board, dict) else board
    assert any(r["task"] == "quarter-state" and r["algo"] == "ppo" for r in rows)


def make_bench(tmp: Path) -> None:
    out = run(make("bench", f"--smoke --markdown {tmp / 'bench.md'}"), ROOT)
    assert "CartPoleVectorEnv" in out.stdout
    assert "| measure |" in (tmp / "bench.md").read_text()


def make_lint(tmp: Path) -> None:
    run(make("lint"), ROOT)


def make_test(tmp: Path) -> None:
    # The suite itself is this run; CI's entry point must be the README's test command.
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^make test$", ci, flags=re.MULTILINE)
    assert re.search(r"^test: \$\(STAMP\)\n\t\$\(PY\) -m pytest", MAKEFILE, flags=re.MULTILINE)


def make_test_cpu_paths(tmp: Path) -> None:
    # CI runs it after `make test`; here, that it is wired to the CPU paths it claims.
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^make test-cpu-paths$", ci, flags=re.MULTILINE)
    (target,) = re.findall(r"^test-cpu-paths: .*\n((?:\t.*\n)+)", MAKEFILE, flags=re.MULTILINE)
    for width in ("256", "128"):
        assert f"GYM_SUSPENSION_VECTOR_WIDTH={width}" in target
    assert "$(AVX2)" in target and "OPENBLAS_CORETYPE=Haswell" in MAKEFILE
    assert "tests/test_road_determinism.py" in MAKEFILE


def pip_editable(tmp: Path) -> None:
    out = run([PY, "-m", "pip", "install", "--dry-run", "--no-deps", "--no-build-isolation",
               "-e", ".[train]"], ROOT)  # fmt: skip
    assert "gym-suspension" in out.stdout or "gym_suspension" in out.stdout


def pip_git(tmp: Path) -> None:
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    target = tmp / "site"
    run([PY, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--target",
         str(target), f"gym-suspension[train] @ git+file://{ROOT}"], tmp)  # fmt: skip
    probe = "import gym_suspension, gymnasium as g; print(g.make(gym_suspension.ENV_ID).spec.id)"
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run([PY, "-c", probe], cwd=tmp, capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "gym_suspension/QuarterCar-v0"


def tensorboard(tmp: Path) -> None:
    out = run([str(Path(PY).parent / "tensorboard"), "--inspect", "--logdir", str(tmp)], ROOT)
    assert "logdir" in (out.stdout + out.stderr).lower()


def rl_zoo(tmp: Path) -> None:
    (command,) = [c for c in readme_commands() if c.startswith("python -m rl_zoo3.train")]
    argv = shlex.split(command)
    assert argv[argv.index("--log-folder") + 1] == "runs/zoo"
    ignored = subprocess.run(["git", "check-ignore", "-q", "runs/zoo/x"], cwd=ROOT)
    assert ignored.returncode == 0 or not (ROOT / ".git").exists(), "runs/zoo is not ignored"
    argv[0] = PY
    argv[argv.index("--log-folder") + 1] = str(tmp)
    argv[argv.index("-conf") + 1] = str(ROOT / "hyperparams" / "ppo.yml")
    argv += ["-n", "1024", "--hyperparams", "n_envs:2", "n_steps:256", "--eval-freq", "-1"]
    run(argv, tmp)
    assert list(tmp.glob("ppo/gym_suspension-QuarterCar-v0_*/*.zip"))


HYPERPARAMS_EXAMPLE = """'{"learning_rate": 1e-3, "policy_kwargs": {"net_arch": [128, 128]}}'"""


def tune_search(tmp: Path) -> None:
    out = tmp / "search"
    run([PY, "tune.py", "--task", "quarter-state", "--algo", "sac", "--trials", "1",
         "--max-steps", "512", "--grace-steps", "256", "--eval-freq", "256", "--eval-episodes",
         "1", "--verbose", "0", "--out", str(out)], ROOT)  # fmt: skip
    search = json.loads((out / "search.json").read_text())
    assert len(search["trial_rows"]) == 1 and search["best"]["test"]["reference"] == "lqr"
    assert "## Best configuration" in (out / "search.md").read_text()


def bench_training(tmp: Path) -> None:
    out = run([PY, "benchmarks/bench_training.py", "--n-envs", "8", "--rollouts", "1",
               "--sac-n-envs", "4", "--sac-steps", "64", "--markdown", str(tmp / "t.md")],
              ROOT)  # fmt: skip
    assert "CPU:" in out.stdout
    assert "| ppo | 8 |" in (tmp / "t.md").read_text()


CHEAP_RUNS: dict[str, Callable[[Path], None]] = {
    "make train": make_train,
    'make train ARGS="--obs-mode preview"': make_train_preview,
    "make test": make_test,
    "make test-cpu-paths": make_test_cpu_paths,
    "make paper": make_paper,
    'make paper ARGS="--episodes 1 --quick"': make_paper,
    "make bench": make_bench,
    'make bench ARGS="--markdown docs/performance.md"': make_bench,
    "make lint": make_lint,
    "python train.py": make_train,  # make train runs this command itself
    "python train.py --help": train_help,
    "python train.py --obs-mode preview": make_train_preview,  # the same, through make
    "python train.py --algo sac": train("--algo sac"),
    "python train.py --algo td3": train("--algo td3"),
    "python train.py --eval-only runs/<run>": eval_only,
    "python train.py --backend jax --seeds 0-4": train_jax,
    "python train.py --backend jax --algo sac --seeds 0-1": train_jax_sac,
    "python train.py --env-id gym_suspension/HalfCar-v0": train(
        "--env-id gym_suspension/HalfCar-v0"
    ),
    "python -m baselines.evaluate": evaluate,
    "python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0 --env bump_stops=true "
    "tire_contact=unilateral": evaluate_nonlinear,
    "python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0 --env actuator=semi_active": (
        evaluate_semi_active
    ),
    "python train.py --env-id gym_suspension/HalfCar-v0 --env actuator=semi_active": train(
        "--env-id gym_suspension/HalfCar-v0 --env actuator=semi_active road_length=10"
    ),
    "python -m baselines.evaluate --env actuator=semi_active": evaluate_quarter_semi_active,
    "python train.py --env actuator=semi_active": train(
        "--env actuator=semi_active road_length=10"
    ),
    "python -m training.evaluate --model PATH": evaluate_with_agent,
    "python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0 "
    "--policy my_policy:skyhook": evaluate_policy_half_car,
    "python -m training.evaluate --env-id gym_suspension/HalfCar-v0 --model agent.zip": (
        evaluate_model_half_car
    ),
    "python -m baselines.evaluate --help": evaluate_help,
    "python -m baselines.evaluate --max-force 150": evaluate_max_force,
    "python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0 --max-force 300": (
        evaluate_half_car_max_force
    ),
    "python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0": evaluate_half_car,
    "python sweep.py --help": sweep_help,
    "python sweep.py": sweep_and_aggregate,
    "python sweep.py --aggregate DIR": sweep_and_aggregate,
    "python sweep.py --aggregate results/leaderboard": aggregate_committed_leaderboard,
    "python sweep.py --list-tasks": sweep_tasks,
    'pip install -e ".[train]"': pip_editable,
    'pip install "gym-suspension[train] @ git+<repository URL>"': pip_git,
    "tensorboard --logdir runs": tensorboard,
    "python train.py --algo sac --hyperparams " + HYPERPARAMS_EXAMPLE: train(
        "--algo sac --hyperparams " + HYPERPARAMS_EXAMPLE
    ),
    "python tune.py --task quarter-state --algo sac --trials 12 --max-steps 150000 "
    "--grace-steps 30000 --eval-freq 15000": tune_search,
    "python benchmarks/bench_training.py": bench_training,
}


def test_every_readme_command_has_a_cheap_run() -> None:
    commands = readme_commands()
    missing = {c for c in commands if c not in CHEAP_RUNS and not c.startswith("python -m rl_")}
    assert not missing, f"README commands without a cheap run in this file: {sorted(missing)}"
    unused = set(CHEAP_RUNS) - commands
    assert not unused, f"cheap runs of commands the README no longer shows: {sorted(unused)}"


# Commands that map to the same run are run once.
UNIQUE = sorted({id(f): name for name, f in CHEAP_RUNS.items()}.values())


@pytest.mark.slow
@pytest.mark.parametrize("command", UNIQUE)
def test_readme_command_runs(command: str, tmp_path: Path) -> None:
    CHEAP_RUNS[command](tmp_path)


@pytest.mark.slow
def test_readme_rl_zoo_command_runs(tmp_path: Path) -> None:
    rl_zoo(tmp_path)


@pytest.mark.parametrize("index", range(len(fenced_blocks("python"))))
def test_readme_python_snippet_runs(index: int, tmp_path: Path) -> None:
    code = fenced_blocks("python")[index]
    run([PY, "-c", code], tmp_path, timeout=300)


def test_every_makefile_target_is_exercised() -> None:
    (phony,) = re.findall(r"^\.PHONY: (.*)$", MAKEFILE, flags=re.MULTILINE)
    covered = {c.split()[1] for c in CHEAP_RUNS if c.startswith("make ")}
    assert set(phony.split()) - covered == {"install", "clean"}  # run below


def test_make_install_with_a_fresh_stamp_does_nothing() -> None:
    out = run(["make", "-C", str(ROOT), "-o", STAMP, "install", f"PY={PY}"], ROOT)
    assert "pip" not in out.stdout


def test_make_clean_removes_the_venv_and_caches(tmp_path: Path) -> None:
    for name in ("venv", ".pytest_cache", ".ruff_cache"):
        (tmp_path / name).mkdir()
    run(["make", "-f", str(ROOT / "Makefile"), "-C", str(tmp_path), "clean", "VENV=venv"],
        tmp_path)  # fmt: skip
    assert list(tmp_path.iterdir()) == []
