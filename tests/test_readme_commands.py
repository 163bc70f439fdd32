"""Every command and snippet that README.md and the docs pages show, run in a cheap form.

A command that a user copies from the README or the docs must work. Each shell command
of README.md and of `docs/**/*.md` (``bash`` blocks and inline `python|make|pip|tensorboard
...` spans) maps to a cheap run below; a command shown without one fails
`test_every_shown_command_has_a_cheap_run`. Every ``python`` block runs as it is.

Most cheap runs call the script's or module's ``__main__`` in the test process (runpy,
one import of torch and SB3 for all of them); the Quickstart's `make train`, one `train.py`
run, the make targets, pip, sweeps and the searches run as real subprocesses, and so does
every python block (a fresh interpreter, as a user has). A command that a test file of
its own already runs in cheap form (the JAX backend's runs, the hyperparameter search,
``--eval-only``) is not run twice: here its arguments parse with the script's parser and
that file is checked to still run it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import re
import runpy
import shlex
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MAKEFILE = (ROOT / "Makefile").read_text()
PY = sys.executable
STAMP = ".venv/.installed"  # make -o: never (re)install; run with this interpreter
TIMEOUT = 600
TRAIN_CHEAP = (
    "--total-timesteps 512 --n-envs 2 --final-episodes 1 --eval-freq 1000000 "
    "--no-progress --no-tensorboard"
)
# Most of a cheap run is its evaluation: a short road, and few harmonics for the filter
# laws' road model (their design and J° grow with the cube of its size).
SHORT_ROAD = "--env road_length=40 n_harmonics=50"
EVAL_CHEAP = "--episodes 1 --road-length 10 --no-figures --no-progress"


def load_script(path: Path) -> Any:
    """The module of a script outside the packages (``train.py``, a benchmark), loaded once."""
    name = f"shown_{path.stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # its dataclasses look their module up while being built
        spec.loader.exec_module(module)
    return sys.modules[name]


def _generated() -> tuple[str, ...]:
    return tuple(load_script(DOCS / "_scripts" / "gen_pages.py").GENERATED)


def shown_pages() -> dict[str, str]:
    """README.md and every hand-written docs page (not the build, not generated pages)."""
    generated = _generated()
    pages = {"README.md": (ROOT / "README.md").read_text()}
    for path in sorted(DOCS.rglob("*.md")):
        rel = path.relative_to(DOCS).as_posix()
        if rel.startswith(("_build/", "_")) or rel.startswith(generated):
            continue
        pages[f"docs/{rel}"] = path.read_text()
    return pages


PAGES = shown_pages()
README = PAGES["README.md"]


def fenced_blocks(language: str, text: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.DOTALL)


def page_commands(text: str) -> set[str]:
    """Shell lines of the ```bash blocks and inline `python|make|pip|tensorboard ...` spans."""
    commands = set()
    for block in fenced_blocks("bash", text):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line:
                commands.add(line)
    for span in re.findall(r"`((?:python|make|pip|tensorboard) [^`]*)`", text):
        commands.add(" ".join(span.split()))
    return commands


def shown_commands() -> set[str]:
    return set().union(*(page_commands(text) for text in PAGES.values()))


PYTHON_BLOCKS = sorted({b for text in PAGES.values() for b in fenced_blocks("python", text)})


# ----- two ways to run: a subprocess, or the command's __main__ in this process -----------
def run(argv: list[str], cwd: Path, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy"}
    result = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    assert result.returncode == 0, (
        f"{shlex.join(argv)} failed ({result.returncode}):\n"
        f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    )
    return result


@contextlib.contextmanager
def _as_a_process(argv: list[str], cwd: Path) -> Iterator[None]:
    """sys.argv, the working folder, warnings and torch's threads as a fresh process has them."""
    import matplotlib

    matplotlib.use("Agg")
    torch = sys.modules.get("torch")
    threads = torch.get_num_threads() if torch is not None else None
    saved_argv, saved_cwd, saved_path = sys.argv, os.getcwd(), list(sys.path)
    sys.argv = argv
    sys.path.insert(0, str(cwd))
    os.chdir(cwd)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")  # printed, as a process prints them
            yield
    finally:
        sys.argv, sys.path[:] = saved_argv, saved_path
        os.chdir(saved_cwd)
        if threads is not None:
            torch.set_num_threads(threads)


def run_here(command: str, cwd: Path = ROOT) -> str:
    """``python script.py ARGS`` or ``python -m module ARGS`` run in this process; its stdout."""
    argv = shlex.split(command)
    assert argv[0] == "python", command
    out, err = io.StringIO(), io.StringIO()
    code: object = 0
    module = argv[2] if argv[1] == "-m" else None
    target = module or str((cwd / argv[1]) if not Path(argv[1]).is_absolute() else argv[1])
    process_argv = [target, *argv[3:]] if module else [target, *argv[2:]]
    with _as_a_process(process_argv, cwd), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):  # fmt: skip
        try:
            if module:
                runpy.run_module(module, run_name="__main__", alter_sys=True)
            else:
                runpy.run_path(target, run_name="__main__")
        except SystemExit as e:
            code = e.code
    assert code in (0, None), (
        f"{command} exited {code}:\n{out.getvalue()[-3000:]}\n{err.getvalue()[-3000:]}"
    )
    return out.getvalue()


def make(target: str, args: str = "") -> list[str]:
    argv = ["make", "-C", str(ROOT), "-o", STAMP, target, f"PY={PY}"]
    return [*argv, f"ARGS={args}"] if args else argv


def script_parser(script: str) -> Callable[[list[str]], object]:
    """The argument parser of a top-level script (``train.py``, ``tune.py``)."""
    module = load_script(ROOT / script)
    if hasattr(module, "parse_args"):
        return module.parse_args
    return module.build_parser().parse_args


def run_by(command: str, test_file: str, *calls: str) -> Callable[[Path], None]:
    """A command whose cheap run is a test file's own: ``test_file`` runs it (``calls`` are
    what that file runs, checked to be there), so it is not run twice; here its arguments
    must parse with the script's own parser, as shown."""

    def check(tmp: Path) -> None:
        argv = shlex.split(command)
        assert argv[0] == "python"
        script_parser(argv[1])(argv[2:])
        source = (ROOT / test_file).read_text()
        for call in calls:
            assert call in source, f"{test_file} no longer runs {call!r}"

    return check


# ----- the cheap runs, by command -----------------------------------------------------
def train(extra: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        road = "" if "--env " in extra else SHORT_ROAD
        out = run_here(f"python train.py {extra} {TRAIN_CHEAP} {road} --out {tmp}")
        assert "run folder:" in out
        (run_dir,) = tmp.iterdir()
        assert (run_dir / "report.json").is_file() and (run_dir / "model.zip").is_file()

    return check


def train_subprocess(tmp: Path) -> None:
    """One train.py run as a real process (the others run in this one)."""
    run([PY, "train.py", "--obs-mode", "preview", *shlex.split(f"{TRAIN_CHEAP} {SHORT_ROAD}"),
         "--out", str(tmp)],
        ROOT)  # fmt: skip
    (run_dir,) = tmp.iterdir()
    assert "preview" in run_dir.name and (run_dir / "report.json").is_file()


def make_train(tmp: Path) -> None:
    out = run(make("train", f"{TRAIN_CHEAP} {SHORT_ROAD} --out {tmp}"), ROOT)
    assert "run folder:" in out.stdout
    assert (next(tmp.iterdir()) / "report.md").is_file()


def make_train_preview(tmp: Path) -> None:
    """make train's ARGS reach train.py (make_train runs the target itself), and the
    command it makes, ``python train.py --obs-mode preview``, has its own cheap run."""
    (target,) = re.findall(r"^train: .*\n\t(.*)\n", MAKEFILE, flags=re.MULTILINE)
    assert target == "$(PY) train.py $(ARGS)"
    assert CHEAP_RUNS["python train.py --obs-mode preview"] is train_subprocess


def make_paper(tmp: Path) -> None:
    """The target runs the command below with ARGS; test_evaluate runs that command, as
    the Makefile has it, with ``--episodes 1 --quick`` (not a second time here)."""
    paper_command(tmp)
    source = (ROOT / "tests" / "baselines" / "test_evaluate.py").read_text()
    assert "_make_paper_args()" in source and '"--episodes", "1", "--quick"' in source


def paper_command(tmp: Path) -> None:
    (target,) = re.findall(r"^paper: .*\n\t(.*)\n", MAKEFILE, flags=re.MULTILINE)
    assert target == "$(PY) -m baselines.evaluate --paper --out results/paper $(ARGS)"


def evaluate(args: str, *expected: str) -> Callable[[Path], None]:
    """``python -m baselines.evaluate ARGS`` on one road (10 m unless ARGS say otherwise);
    metrics.md holds ``expected``."""

    def check(tmp: Path) -> None:
        run_here(f"python -m baselines.evaluate {EVAL_CHEAP} {args} --out {tmp}")
        report = (tmp / "metrics.md").read_text()
        for text in expected:
            assert text in report, text

    return check


def evaluate_help(tmp: Path) -> None:
    assert "(default: 10)" in run_here("python -m baselines.evaluate --help")


def train_help(tmp: Path) -> None:
    assert "--total-timesteps" in run_here("python train.py --help")


def evaluate_nonlinear(tmp: Path) -> None:
    evaluate("--env-id gym_suspension/HalfCar-v0 --env bump_stops=true tire_contact=unilateral "
             "--controllers passive lqr clairvoyant",
             "J/J* (linear reference)", "NOT a bound")(tmp)  # fmt: skip
    assert json.loads((tmp / "metrics.json").read_text())["nonlinear"]["bump_stops"] is True


SPEED_BUMP = (
    "--env-id gym_suspension/QuarterCar-v1 --road 'speed_bump(at=10)' --speed 10 "
    "--road-length 150 --episodes 1 --controllers passive lqr preview_lq clairvoyant"
)
ISO_BUMP = "--road 'iso8608:C+bump(height=0.08,length=0.5,at=50)' --env cost_weighting=iso2631"


def evaluate_iso_bump(env_id: str) -> Callable[[Path], None]:
    """Class C with the 80 mm bump, ISO-weighted: on a 60 m road (the bump at 50 m), the
    transient and comfort tables, and metrics.json strict JSON (a settling time that never
    came is null)."""

    def check(tmp: Path) -> None:
        evaluate(f"--env-id {env_id} {ISO_BUMP} --road-length 60 --controllers passive lqr "
                 "clairvoyant", "## Transients over the event", "ISO 2631-1 Annex C",
                 "| never |")(tmp)  # fmt: skip

        def refuse(constant: str) -> None:
            raise ValueError(f"{constant} in metrics.json")

        doc = json.loads((tmp / "metrics.json").read_text(), parse_constant=refuse)
        assert doc["transients"]["scenario"] == ["bump"]
        assert doc["controllers"]["passive"]["settling_time"]["mean"] is None

    return check


def evaluate_speed_bump(tmp: Path) -> None:
    """The speed bump's table and figure, on a 20 m road (the bump at 10 m, 1 s after it)."""
    run_here(f"python -m baselines.evaluate {SPEED_BUMP} --road-length 20 --no-progress "
             f"--out {tmp}")  # fmt: skip
    report = (tmp / "metrics.md").read_text()
    assert "## Transients over the event" in report and "| peak heave acc (m/s²) |" in report
    assert (tmp / "transient_response.png").is_file()
    assert json.loads((tmp / "metrics.json").read_text())["transients"]["scenario"] == [
        "speed_bump"
    ]


def evaluate_with_agent(tmp: Path) -> None:
    run_here(f"python train.py {TRAIN_CHEAP} --env road_length=10 --out {tmp} --run-name agent")
    run_here(f"python -m training.evaluate --model {tmp / 'agent' / 'model.zip'} --quick "
             f"--controllers passive lqr {EVAL_CHEAP} --out {tmp / 'eval'}")  # fmt: skip
    assert "agent:agent" in (tmp / "eval" / "metrics.md").read_text()


def shown_skyhook() -> str:
    """The pages' hand-written controller: the ``skyhook`` function of their snippet."""
    block = next(b for b in PYTHON_BLOCKS if "def skyhook(" in b)
    body = block.split("def skyhook(", 1)[1].split("\n\n", 1)[0]
    return "import numpy as np\n\n\ndef skyhook(" + body + "\n"


def evaluate_policy_half_car(tmp: Path) -> None:
    (tmp / "my_policy.py").write_text(shown_skyhook())
    policy = "--policy my_policy:skyhook --controllers passive lqr"
    run_here(f"python -m baselines.evaluate {HALF} {policy} {EVAL_CHEAP} --out eval", tmp)
    assert "| policy:skyhook |" in (tmp / "eval" / "metrics.md").read_text()


TRAIN_TINY_HALF_CAR = """
import gymnasium as gym, gym_suspension
from stable_baselines3 import PPO
env = gym.make('gym_suspension/HalfCar-v0', road_length=10.0)
agent = PPO('MlpPolicy', env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device='cpu')
agent.learn(256).save('agent.zip')
"""


def evaluate_model_half_car(tmp: Path) -> None:
    (tmp / "train_tiny.py").write_text(TRAIN_TINY_HALF_CAR)
    run_here("python train_tiny.py", tmp)
    run_here("python -m training.evaluate --env-id gym_suspension/HalfCar-v0 --model agent.zip "
             f"--controllers lqr {EVAL_CHEAP} --out eval", tmp)  # fmt: skip
    assert "| agent:agent |" in (tmp / "eval" / "metrics.md").read_text()


def sweep_help(tmp: Path) -> None:
    out = run_here("python sweep.py --help")
    assert "--tasks" in out and "--aggregate" in out


def sweep_tasks(tmp: Path) -> None:
    assert "quarter-state" in run_here("python sweep.py --list-tasks")


def aggregate_committed_leaderboard(tmp: Path) -> None:
    shutil.copytree(ROOT / "results" / "leaderboard", tmp / "board")  # never rewrite results/
    run_here(f"python sweep.py --aggregate {tmp / 'board'} --bootstrap-reps 200")
    board = json.loads((tmp / "board" / "leaderboard.json").read_text())
    assert {(r["task"], r["algo"]) for r in board["rows"]} >= {
        ("quarter-state", "ppo"), ("quarter-preview", "ppo")}  # fmt: skip


def make_bench(tmp: Path) -> None:
    out = run(make("bench", f"--smoke --markdown {tmp / 'bench.md'}"), ROOT)
    assert "CartPoleVectorEnv" in out.stdout
    assert "| measure |" in (tmp / "bench.md").read_text()


def make_lint(tmp: Path) -> None:
    run(make("lint"), ROOT)


def make_docs(tmp: Path) -> None:
    # tests/test_docs.py runs `make docs` itself and opens the pages; CI runs it too.
    (target,) = re.findall(r"^docs: .*\n\t(.*)\n", MAKEFILE, flags=re.MULTILINE)
    assert "sphinx -W" in target and "docs docs/_build/html" in target
    assert "make docs" in (ROOT / "tests" / "test_docs.py").read_text()
    assert re.search(r"^make docs$", (ROOT / ".ci" / "run").read_text(), flags=re.MULTILINE)


def make_test(tmp: Path) -> None:
    # The suite itself is this run; CI's entry point must be the README's test command.
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^make test$", ci, flags=re.MULTILINE)
    assert re.search(r"^test: \$\(STAMP\)\n\t\$\(PY\) -m pytest", MAKEFILE, flags=re.MULTILINE)


def make_install(tmp: Path) -> None:
    out = run(["make", "-C", str(ROOT), "-o", STAMP, "install", f"PY={PY}"], ROOT)
    assert "pip" not in out.stdout  # a fresh stamp: nothing to do
    assert '-e ".[train,dev,render,zoo,sweep,jax,docs]"' in MAKEFILE


def make_clean(tmp: Path) -> None:
    """Run in a scratch folder: it removes the venv and the caches there."""
    for name in ("venv", ".pytest_cache", ".ruff_cache"):
        (tmp / name).mkdir()
    run(["make", "-f", str(ROOT / "Makefile"), "-C", str(tmp), "clean", "VENV=venv"],
        tmp)  # fmt: skip
    assert list(tmp.iterdir()) == []


def make_test_cpu_paths(tmp: Path) -> None:
    # CI runs it after `make test`; here, that it is wired to the CPU paths it claims.
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^make test-cpu-paths$", ci, flags=re.MULTILINE)
    (target,) = re.findall(r"^test-cpu-paths: .*\n((?:\t.*\n)+)", MAKEFILE, flags=re.MULTILINE)
    for width in ("256", "128"):
        assert f"GYM_SUSPENSION_VECTOR_WIDTH={width}" in target
    assert "$(AVX2)" in target and "OPENBLAS_CORETYPE=Haswell" in MAKEFILE
    assert "tests/gym_suspension/test_road_determinism.py" in MAKEFILE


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
    (command,) = [c for c in shown_commands() if c.startswith("python -m rl_zoo3.train")]
    argv = shlex.split(command)
    assert argv[argv.index("--log-folder") + 1] == "runs/zoo"
    ignored = subprocess.run(["git", "check-ignore", "-q", "runs/zoo/x"], cwd=ROOT)
    assert ignored.returncode == 0 or not (ROOT / ".git").exists(), "runs/zoo is not ignored"
    argv[argv.index("--log-folder") + 1] = str(tmp)
    argv[argv.index("-conf") + 1] = str(ROOT / "hyperparams" / "ppo.yml")
    argv += ["-n", "1024", "--hyperparams", "n_envs:2", "n_steps:256", "--eval-freq", "-1"]
    run_here(shlex.join(argv), tmp)
    assert list(tmp.glob("ppo/gym_suspension-QuarterCar-v0_*/*.zip"))


HYPERPARAMS_EXAMPLE = """'{"learning_rate": 1e-3, "policy_kwargs": {"net_arch": [128, 128]}}'"""


def bench_training(tmp: Path) -> None:
    # The SB3 rows at one size each; the JAX rows (compile-bound) are skipped here.
    out = run_here("python benchmarks/bench_training.py --n-envs 8 --rollouts 1 --sac-n-envs 4 "
                   "--sac-steps 64 --td3-n-envs --jax-seeds --jax-off-policy "
                   f"--markdown {tmp / 't.md'}")  # fmt: skip
    assert "CPU:" in out
    page = (tmp / "t.md").read_text()
    assert "| ppo | 8 |" in page and "BLAS" in page and "load average" not in page
    # The JAX rows' table against the targets, on made-up rates: PPO at 25x one seed's
    # SB3 rate meets 20x, ten seeds at 30x miss 40x.
    bench = load_script(ROOT / "benchmarks" / "bench_training.py")
    rows = [{"algo": "ppo", "n_envs": 8, "steps_per_s": 1000.0}]
    jax_rows = [
        {
            "algo": "ppo (rejax)",
            "base": "ppo",
            "n_envs": 8,
            "n_steps": 2048,
            "seeds": s,
            "steps_per_s": rate,
            "compile_s": 9.0,
        }
        for s, rate in ((1, 25e3), (10, 30e3))
    ]
    table = bench.jax_markdown({"rows": rows, "jax_rows": jax_rows})
    assert "| 25.0x | >= 20x: met |" in table and "| 30.0x | >= 40x: MISSED |" in table


HALF = "--env-id gym_suspension/HalfCar-v0"
JAX_FORCE = (
    "python train.py --backend jax --seeds 0-4 --env-id gym_suspension/QuarterCar-v1 "
    "--env actuator=semi_active damper_command=force"
)
CHEAP_RUNS: dict[str, Callable[[Path], None]] = {
    "make train": make_train,
    'make train ARGS="--obs-mode preview"': make_train_preview,
    "make test": make_test,
    "make test-cpu-paths": make_test_cpu_paths,
    "make install": make_install,
    "make clean": make_clean,
    "make docs": make_docs,
    "make paper": make_paper,
    'make paper ARGS="--episodes 1 --quick"': make_paper,
    "python -m baselines.evaluate --paper --out results/paper": paper_command,
    "make bench": make_bench,
    'make bench ARGS="--markdown docs/performance.md"': make_bench,
    "make lint": make_lint,
    "python train.py": make_train,  # make train runs this command itself
    "python train.py --help": train_help,
    "python train.py --obs-mode preview": train_subprocess,
    "python train.py --algo sac": train("--algo sac"),
    "python train.py --algo td3": train("--algo td3"),
    "python train.py --eval-only runs/<run>": run_by(
        "python train.py --eval-only runs/<run>",
        "tests/training/test_train.py",
        '_run("--eval-only", str(run.dir), "--no-progress")',
    ),
    "python train.py --residual lqr --total-timesteps 200000": run_by(
        "python train.py --residual lqr --total-timesteps 200000",
        "tests/training/test_train_residual.py",
        'train.main(["--residual", "lqr", *CHEAP',
    ),
    "python train.py --bc-from lqr --total-timesteps 200000": run_by(
        "python train.py --bc-from lqr --total-timesteps 200000",
        "tests/training/test_train_residual.py",
        'train.main(["--bc-from", "lqr", *CHEAP',
    ),
    "python train.py --backend jax --seeds 0-4": run_by(
        "python train.py --backend jax --seeds 0-4",
        "tests/training/test_train_jax.py",
        '"train.py"), "--backend", "jax", "--seeds", "0-1"',
    ),
    "python train.py --backend jax --algo sac --seeds 0-1": run_by(
        "python train.py --backend jax --algo sac --seeds 0-1",
        "tests/training/test_train_jax.py",
        '"train.py"), "--backend", "jax", "--algo", algo',
        '@pytest.mark.parametrize("algo", ["sac", "td3"])',
    ),
    # test_train_jax's SAC run trains the semi-active damper under a force demand.
    JAX_FORCE: run_by(
        JAX_FORCE,
        "tests/training/test_train_jax.py",
        '"sac": [\'actuator="semi_active"\', \'damper_command="force"\']',
    ),
    "python train.py --env-id gym_suspension/HalfCar-v1": run_by(
        "python train.py --env-id gym_suspension/HalfCar-v1",
        "tests/training/test_train_versions.py",
        'train.main(["--env-id", V1, *CHEAP',
    ),
    "python train.py --env-id gym_suspension/QuarterCar-v1 --seed 1 --total-timesteps 700000 "
    "--env actuator=semi_active damper_command=force": train(
        "--env-id gym_suspension/QuarterCar-v1 --seed 1 "
        "--env actuator=semi_active damper_command=force road_length=10"
    ),
    f"python train.py {HALF} --env actuator=semi_active": train(
        f"{HALF} --env actuator=semi_active road_length=10"
    ),
    "python train.py --env actuator=semi_active": train(
        "--env actuator=semi_active road_length=10"
    ),
    "python train.py --algo sac --hyperparams " + HYPERPARAMS_EXAMPLE: train(
        "--algo sac --hyperparams " + HYPERPARAMS_EXAMPLE
    ),
    "python -m baselines.evaluate": evaluate("", "clairvoyant", "| J/J° |", "state_lqg"),
    "python -m baselines.evaluate --help": evaluate_help,
    f"python -m baselines.evaluate {HALF}": evaluate(
        HALF, "clairvoyant", "sensor_lqg", "| J/J° |", "- state: `state_lqg`"
    ),
    f"python -m baselines.evaluate {HALF} --env bump_stops=true tire_contact=unilateral": (
        evaluate_nonlinear
    ),
    f"python -m baselines.evaluate {HALF} --env actuator=semi_active": evaluate(
        f"{HALF} --env actuator=semi_active",
        "J/J_sa_best (upper ref.)",
        "LOWER",
        "clipped_lqr",
        "semi_active_best",
    ),  # fmt: skip
    "python -m baselines.evaluate --env actuator=semi_active": evaluate(
        "--env actuator=semi_active", "gym_suspension/QuarterCar-v0", "semi_active_best"
    ),
    "python -m baselines.evaluate --max-force 150": evaluate(
        "--max-force 150 --road-length 400 --controllers lqr clairvoyant mpc_state",
        "| J/J*_c |",
        "mpc_state",
    ),
    f"python -m baselines.evaluate {HALF} --max-force 300": evaluate(
        f"{HALF} --max-force 300 --road-length 20 --n-harmonics 10",
        "J/J*_c",
        "mpc_full",
        "sensor_lqg",
    ),
    f"python -m baselines.evaluate {HALF} --policy my_policy:skyhook": evaluate_policy_half_car,
    f"python -m baselines.evaluate {SPEED_BUMP}": evaluate_speed_bump,
    f"python -m baselines.evaluate --env-id gym_suspension/QuarterCar-v1 {ISO_BUMP}": (
        evaluate_iso_bump("gym_suspension/QuarterCar-v1")
    ),
    f"python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0 {ISO_BUMP}": (
        evaluate_iso_bump("gym_suspension/HalfCar-v0")
    ),
    "python -m training.evaluate --model PATH": evaluate_with_agent,
    f"python -m training.evaluate {HALF} --model agent.zip": evaluate_model_half_car,
    "python sweep.py --help": sweep_help,
    # test_sweep runs real sweeps (Ray, train.py trials) and rebuilds their leaderboards.
    "python sweep.py": run_by("python sweep.py", "tests/training/test_sweep.py", "run_sweep("),
    "python sweep.py --aggregate DIR": run_by(
        "python sweep.py --aggregate DIR", "tests/training/test_sweep.py", '"--aggregate"'
    ),
    "python sweep.py --aggregate results/leaderboard": aggregate_committed_leaderboard,
    "python sweep.py --list-tasks": sweep_tasks,
    "python sweep.py --backend jax --tasks quarter-state quarter-preview --algos ppo sac": run_by(
        "python sweep.py --backend jax --tasks quarter-state quarter-preview --algos ppo sac",
        "tests/training/test_sweep_jax.py",
        'run_sweep(out, backend="jax"',
    ),
    'pip install -e ".[train]"': pip_editable,
    'pip install "gym-suspension[train] @ git+<repository URL>"': pip_git,
    "tensorboard --logdir runs": tensorboard,
    "python tune.py --task quarter-state --algo sac --trials 12 --max-steps 150000 "
    "--grace-steps 30000 --eval-freq 15000": run_by(
        "python tune.py --task quarter-state --algo sac --trials 12 --max-steps 150000 "
        "--grace-steps 30000 --eval-freq 15000",
        "tests/training/test_tune.py",
        "doc = run_search(",
        "cli.main([",
    ),
    "python benchmarks/bench_training.py --markdown docs/training_performance.md": bench_training,
}


def test_every_shown_command_has_a_cheap_run() -> None:
    commands = shown_commands()
    missing = {c for c in commands if c not in CHEAP_RUNS and not c.startswith("python -m rl_")}
    assert not missing, f"commands shown without a cheap run in this file: {sorted(missing)}"
    unused = set(CHEAP_RUNS) - commands
    assert not unused, f"cheap runs of commands no page shows: {sorted(unused)}"


def test_readme_stays_short_and_links_into_the_docs() -> None:
    assert len(README.splitlines()) <= 250
    for link in re.findall(r"\]\((docs/[^)#]+)", README):
        assert (ROOT / link).is_file(), link


# Commands that map to the same run are run once.
UNIQUE = sorted({id(f): name for name, f in CHEAP_RUNS.items()}.values())


@pytest.mark.slow
@pytest.mark.parametrize("command", UNIQUE)
def test_shown_command_runs(command: str, tmp_path: Path) -> None:
    CHEAP_RUNS[command](tmp_path)


@pytest.mark.slow
def test_shown_rl_zoo_command_runs(tmp_path: Path) -> None:
    rl_zoo(tmp_path)


@pytest.mark.parametrize("index", range(len(PYTHON_BLOCKS)))
def test_shown_python_snippet_runs(index: int, tmp_path: Path) -> None:
    run([PY, "-c", PYTHON_BLOCKS[index]], tmp_path, timeout=300)


def test_every_makefile_target_is_exercised() -> None:
    (phony,) = re.findall(r"^\.PHONY: (.*)$", MAKEFILE, flags=re.MULTILINE)
    covered = {c.split()[1] for c in CHEAP_RUNS if c.startswith("make ")}
    assert set(phony.split()) <= covered
