"""Smoke runs of the real ``train.py`` in subprocesses: artefacts, reload, CLI errors, seeds.

Every run is tiny (a few thousand steps, 2 cars, 1 validation and 1 test road) on a short
road (``--env road_length=100 n_harmonics=50``: 500-step episodes) so that the final
comparison against every baseline stays cheap. Runs start in pairs (the machine has few
cores; each run uses one torch thread) and are shared by the tests that read them. Their
stdout is read line by line as it comes, with the time each line arrived.

``--vector`` (the default) needs ``gym_suspension.envs.sb3``; tests of vector runs skip while
that module is missing.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import pickle
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.evaluation.common import EVAL_SEED_BASE
from baselines.evaluation.controllers import quarter_controllers
from baselines.evaluation.metrics import METRICS

REPO = Path(__file__).resolve().parents[2]
TRAIN = str(REPO / "train.py")
TIMEOUT = 300.0
STATS = {"mean", "std", "min", "max"}
SHORT_ROAD = ["--env", "road_length=100", "n_harmonics=50"]
COMMON = [
    "--n-envs",
    "2",
    "--eval-episodes",
    "1",
    "--final-episodes",
    "1",
    "--no-progress",
    "--seed",
    "3",
    *SHORT_ROAD,
]
PPO = ["--algo", "ppo", "--total-timesteps", "4096", "--eval-freq", "2048"]
# SAC and TD3 presets start learning after 5000 steps and train.py takes no
# hyperparameter overrides: 6000 steps give ~60 updates of 8 gradient steps each.
OFF_POLICY = ["--total-timesteps", "6000", "--eval-freq", "3000", "--checkpoint-freq", "3000"]


@dataclass(frozen=True)
class Spec:
    args: tuple[str, ...]
    vector: bool
    partner: str  # started at the same time (two cores)


RUNS = {
    "ppo-vector": Spec((*PPO, "--vector"), True, "ppo-vector-twin"),
    "ppo-vector-twin": Spec((*PPO, "--vector"), True, "ppo-vector"),
    # Observation normalisation on, to exercise vecnormalize.pkl in the reloaded agent.
    "ppo-novector": Spec((*PPO, "--no-vector", "--norm-obs"), False, "ppo-novector-twin"),
    "ppo-novector-twin": Spec((*PPO, "--no-vector", "--norm-obs"), False, "ppo-novector"),
    "sac-novector": Spec(("--algo", "sac", *OFF_POLICY, "--no-vector"), False, "td3-vector"),
    "td3-vector": Spec(("--algo", "td3", *OFF_POLICY, "--vector"), True, "sac-novector"),
    # 3000 steps become one 2 x 2048-step rollout; 2 test roads (not COMMON's 1); no
    # normalisation at all (PPO's preset normalises rewards), so no VecNormalize.
    "ppo-short": Spec(
        (
            *("--algo", "ppo", "--total-timesteps", "3000", "--eval-freq", "2048"),
            *("--final-episodes", "2", "--no-norm-reward", "--no-vector"),
        ),
        False,
        "td3-untrained",
    ),
    # Fewer steps than the preset's learning_starts (5000): the networks are never updated.
    "td3-untrained": Spec(
        (
            *("--algo", "td3", "--total-timesteps", "1000", "--eval-freq", "500", "--no-vector"),
            *("--hyperparams", '{"train_freq": 8}'),  # rounds of 8 steps x 2 cars
        ),
        False,
        "ppo-short",
    ),
}
# --hyperparams over the TD3 preset: a nested key (net_arch) merged beside the preset's,
# learning_starts below the budget, Gaussian exploration noise by its documented name.
HYPER = {
    "learning_starts": 500,
    "gradient_steps": 2,
    "action_noise_std": 0.2,
    "policy_kwargs": {"net_arch": [32, 32]},
}
RUNS["td3-hyper"] = Spec(
    (
        *("--algo", "td3", "--total-timesteps", "2000", "--eval-freq", "1000", "--no-vector"),
        *("--final-episodes", "2", "--hyperparams", json.dumps(HYPER)),
    ),
    False,
    "td3-hyper",
)
HAVE_SB3_VEC = importlib.util.find_spec("gym_suspension.envs.sb3") is not None


def _env() -> dict[str, str]:
    # Without PYTHONUNBUFFERED, as in a batch job: stdout to a pipe is block-buffered, so
    # only an explicit flush gets a line out before the process ends.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    return {**env, "MPLBACKEND": "Agg"}


class _Streamed:
    """A train.py process whose stdout (a pipe, not a terminal) is read as it comes.

    stderr goes to a file, so that a full stderr pipe cannot block the process while
    the reader waits on stdout.
    """

    def __init__(self, args: list[str], stderr_path: Path) -> None:
        self._stderr_path = stderr_path
        self._stderr = stderr_path.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, TRAIN, *args],
            cwd=REPO,
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            text=True,
        )
        self.lines: list[tuple[float, str]] = []  # (time.time() on arrival, line)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append((time.time(), line))

    def wait(self, timeout: float) -> tuple[int, str]:
        returncode = self.proc.wait(timeout=timeout)
        self._close()
        return returncode, self._stderr_path.read_text()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._close()

    def _close(self) -> None:
        self._reader.join(timeout=30)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._stderr.close()


def _run(*args: str, timeout: float = TIMEOUT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, TRAIN, *args],
        cwd=REPO,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@dataclass
class Run:
    dir: Path
    returncode: int
    stdout: str
    stderr: str
    lines: list[tuple[float, str]] = field(default_factory=list)  # stdout, timed

    def json(self, name: str) -> Any:
        return json.loads((self.dir / name).read_text())


class RunBank:
    """Starts each named run (with its partner) once; waits for it when a test asks."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.procs: dict[str, _Streamed] = {}
        self.results: dict[str, Run] = {}

    def _start(self, key: str) -> None:
        spec = RUNS[key]
        if key in self.procs or (spec.vector and not HAVE_SB3_VEC):
            return
        # COMMON first: a run's own options (e.g. --final-episodes) win.
        args = [*COMMON, *spec.args, "--out", str(self.root), "--run-name", key]
        self.procs[key] = _Streamed(args, self.root / f"{key}.stderr")

    def get(self, key: str) -> Run:
        if RUNS[key].vector:
            pytest.importorskip("gym_suspension.envs.sb3")
        self._start(key)
        self._start(RUNS[key].partner)
        if key not in self.results:
            proc = self.procs[key]
            returncode, err = proc.wait(timeout=TIMEOUT)
            out = "".join(line for _, line in proc.lines)
            run = Run(self.root / key, returncode, out, err, list(proc.lines))
            assert run.returncode == 0, f"train.py {key} failed:\n{err[-4000:]}"
            self.results[key] = run
        return self.results[key]

    def close(self) -> None:
        for proc in self.procs.values():
            proc.kill()


@pytest.fixture(scope="module")
def bank(tmp_path_factory: pytest.TempPathFactory) -> RunBank:
    runs = RunBank(tmp_path_factory.mktemp("train_runs"))
    yield runs
    runs.close()


# ----- artefacts of one run per algorithm (and per env kind) -----------------------------------
ARTEFACT_CASES = ["ppo-vector", "ppo-novector", "sac-novector", "td3-vector"]


@pytest.mark.parametrize("key", ARTEFACT_CASES)
def test_run_writes_every_artefact(bank: RunBank, key: str) -> None:
    run = bank.get(key)
    d = run.dir
    for name in (
        "model.zip",
        "final_model.zip",
        "run_config.json",
        "report.json",
        "report.md",
        "learning_curve.png",
        "time_history.png",
        "learning_curve.json",
    ):
        assert (d / name).is_file(), name
    for png in ("learning_curve.png", "time_history.png"):
        assert (d / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    events = list((d / "tensorboard").rglob("events.out.tfevents.*"))
    assert events, "no TensorBoard event file"
    config = run.json("run_config.json")
    if config["norm_obs"] or config["norm_reward"]:
        assert (d / "vecnormalize.pkl").is_file()
    # model.zip is the best validated model (validation ran, so there is one).
    assert (d / "best_model.zip").is_file()
    assert (d / "model.zip").read_bytes() == (d / "best_model.zip").read_bytes()
    assert "run folder" in run.stdout


@pytest.mark.parametrize("key", ARTEFACT_CASES)
def test_run_config_and_report(bank: RunBank, key: str) -> None:
    run = bank.get(key)
    spec = RUNS[key]
    algo = spec.args[spec.args.index("--algo") + 1]
    config = run.json("run_config.json")
    assert config["algo"] == algo
    assert config["obs_mode"] == "state"
    assert config["seed"] == 3 and config["n_envs"] == 2
    assert config["env_kwargs"]["road_length"] == 100
    assert config["env_kwargs"]["n_harmonics"] == 50
    assert config["norm_obs"] == ("--norm-obs" in spec.args)

    report = run.json("report.json")
    assert {"config", "controllers", "training"} <= set(report)
    assert report["config"]["road_length"] == 100.0
    assert report["config"]["episode_steps"] == 500
    names = set(report["controllers"])
    assert names == set(quarter_controllers()) | {"agent"}
    for name, metrics in report["controllers"].items():
        assert set(metrics) == set(METRICS), name
        for metric, stats in metrics.items():
            assert set(stats) == STATS, (name, metric)
            assert all(np.isfinite(v) for v in stats.values()), (name, metric)
        assert metrics["optimality_ratio"]["min"] >= 1.0 - 1e-9, name
    assert report["controllers"]["clairvoyant"]["optimality_ratio"]["mean"] == pytest.approx(1.0)

    training = report["training"]
    requested = config["total_timesteps_requested"]
    assert requested == int(spec.args[spec.args.index("--total-timesteps") + 1])
    assert training["total_timesteps_requested"] == requested
    assert training["total_timesteps_trained"] == config["total_timesteps_trained"] >= requested
    assert training["wall_time_s"] > 0 and training["steps_per_s"] > 0
    assert training["vector_env"] is spec.vector
    assert training["algo"] == algo
    assert training["interrupted"] is False
    assert training["model"] == "best on validation roads"
    assert training["n_updates"] == config["n_updates"] > 0
    curve = run.json("learning_curve.json")
    assert len(curve) >= 2 and all(p["optimality_ratio"] >= 1.0 - 1e-9 for p in curve)
    assert "| agent |" in (run.dir / "report.md").read_text()


@pytest.mark.parametrize("key", ["sac-novector", "td3-vector"])
def test_off_policy_runs_pass_learning_starts(bank: RunBank, key: str) -> None:
    """The budget is above the presets' learning_starts, so the networks were updated."""
    from training.run.agents import algorithm_class

    run = bank.get(key)
    config = run.json("run_config.json")
    model = algorithm_class(config["algo"]).load(run.dir / "final_model.zip", device="cpu")
    # 6000 rounded up to whole collection rounds (n_envs x train_freq: 2 x 16 for TD3).
    assert model.num_timesteps == config["total_timesteps_expected"] >= 6000
    assert model._n_updates > 0
    checkpoints = sorted(p.name for p in (run.dir / "checkpoints").iterdir())
    assert "model_3000_steps.zip" in checkpoints and "model_6000_steps.zip" in checkpoints


# ----- reloading ---------------------------------------------------------------------------------
def _observations(n: int = 64) -> np.ndarray:
    rng = np.random.default_rng(42)
    return rng.normal(0.0, 1.0, (n, 4)).astype(np.float32)


@pytest.mark.parametrize("key", ["ppo-novector", "sac-novector", "td3-vector"])
def test_reloaded_agent_reproduces_the_saved_model(bank: RunBank, key: str) -> None:
    from training.run.agents import AgentPolicy, algorithm_class

    run = bank.get(key)
    obs = _observations()
    agent = AgentPolicy.load(run.dir)
    first, _ = agent.predict(obs, deterministic=True)
    again, _ = AgentPolicy.load(run.dir / "model.zip").predict(obs, deterministic=True)
    assert first.shape == (obs.shape[0], 1) and first.dtype == np.float32
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(agent.predict(obs)[0], first)
    # One observation at a time: the same actions as the batch up to float32 rounding
    # (torch takes another matmul kernel for a single row, ~1 ulp apart).
    singles = np.array([agent.predict(o)[0] for o in obs[:8]])
    assert singles.shape == (8, 1)
    np.testing.assert_allclose(singles, first[:8], rtol=1e-5, atol=1e-7)

    # Plain SB3 on the saved files: the model and its VecNormalize statistics.
    model = algorithm_class(agent.algo).load(run.dir / "model.zip", device="cpu")
    scaled = obs
    if (run.dir / "vecnormalize.pkl").exists():
        with (run.dir / "vecnormalize.pkl").open("rb") as f:
            normalizer = pickle.load(f)
        if normalizer.norm_obs:
            scaled = normalizer.normalize_obs(obs)
            assert not np.allclose(scaled, obs)  # the statistics are really applied
    expected, _ = model.predict(scaled, deterministic=True)
    np.testing.assert_array_equal(first, expected)


def _snapshot(run_dir: Path) -> dict[str, tuple[bytes, int]]:
    """Bytes and mtime of every file of a run folder (the re-evaluation's own aside)."""
    return {
        str(p.relative_to(run_dir)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(run_dir.rglob("*"))
        if p.is_file() and "reevaluation" not in p.relative_to(run_dir).parts
    }


def _check_reevaluation(run: Run, proc: subprocess.CompletedProcess[str], episodes: int) -> None:
    again_dir = run.dir / "reevaluation"
    again = json.loads((again_dir / "report.json").read_text())
    report = run.json("report.json")
    seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + episodes))
    assert report["config"]["road_seeds"] == seeds
    assert again["config"] == report["config"]
    cost = again["controllers"]["agent"]["mean_cost"]["mean"]
    assert cost == report["controllers"]["agent"]["mean_cost"]["mean"]
    assert again["controllers"] == report["controllers"]
    assert again["training"] == report["training"]
    for name in ("report.md", "learning_curve.png", "time_history.png"):
        assert (again_dir / name).is_file(), name
    assert f"re-evaluation written to {again_dir}" in proc.stdout
    assert f"agent mean cost {cost:.6f}, report.json {cost:.6f}: reproduced" in proc.stdout
    assert not list(run.dir.glob("reevaluation.*"))


def test_eval_only_reproduces_the_report(bank: RunBank) -> None:
    """With VecNormalize statistics (observations normalised), 1 test road."""
    run = bank.get("ppo-novector")
    assert (run.dir / "vecnormalize.pkl").is_file()
    before = _snapshot(run.dir)
    proc = _run("--eval-only", str(run.dir), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    _check_reevaluation(run, proc, episodes=1)
    assert _snapshot(run.dir) == before


def test_eval_only_uses_the_recorded_final_evaluation(bank: RunBank) -> None:
    """A run trained with --final-episodes 2 (no VecNormalize) re-evaluates on its 2 roads.

    Without the settings in run_config.json, --eval-only took 10 roads and another cost.
    """
    run = bank.get("ppo-short")
    config = run.json("run_config.json")
    assert config["final_evaluation"]["episodes"] == 2
    assert config["final_evaluation"]["road_seeds"] == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    assert config["validation"]["road_seeds"] == [2_000_000]
    assert config["torch_threads"] == 1
    assert config["versions"]["stable-baselines3"]
    assert not (run.dir / "vecnormalize.pkl").exists()
    before = _snapshot(run.dir)
    proc = _run("--eval-only", str(run.dir), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    _check_reevaluation(run, proc, episodes=2)
    assert "on 2 test roads" in proc.stdout
    assert _snapshot(run.dir) == before


def test_eval_only_with_other_roads_says_so(bank: RunBank, tmp_path: Path) -> None:
    """An explicit --final-episodes wins, with a note that the numbers will differ."""
    import shutil

    run = bank.get("td3-untrained")
    copy = tmp_path / "run"
    shutil.copytree(run.dir, copy, ignore=shutil.ignore_patterns("tensorboard", "checkpoints"))
    proc = _run("--eval-only", str(copy), "--final-episodes", "2", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    again = json.loads((copy / "reevaluation" / "report.json").read_text())
    assert again["config"]["road_seeds"] == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    assert "note: --final-episodes 2 is not the run's 1" in proc.stdout
    assert "reproduced" not in proc.stdout


def test_eval_only_of_a_missing_run_fails_cleanly(tmp_path: Path) -> None:
    proc = _run("--eval-only", str(tmp_path / "nowhere"), timeout=120)
    assert proc.returncode == 2
    assert "train.py: error:" in proc.stderr and "model.zip" in proc.stderr


# ----- determinism ------------------------------------------------------------------------------
@pytest.mark.parametrize("key", ["ppo-vector", "ppo-novector"])
def test_same_seed_gives_identical_models(bank: RunBank, key: str) -> None:
    """Two runs with the same seed on CPU end with bit-identical networks.

    SB3 only promises this on one machine with one torch build and the same thread count
    (train.py pins --torch-threads 1): reductions run in a different order on other thread
    counts, and results differ across PyTorch releases, platforms and CPU vs GPU.
    """
    from training.run.agents import algorithm_class

    a, b = bank.get(key), bank.get(f"{key}-twin")
    for name in ("model.zip", "final_model.zip"):
        ma = algorithm_class("ppo").load(a.dir / name, device="cpu")
        mb = algorithm_class("ppo").load(b.dir / name, device="cpu")
        sa, sb = ma.policy.state_dict(), mb.policy.state_dict()
        assert sa.keys() == sb.keys()
        for tensor in sa:
            assert (sa[tensor] == sb[tensor]).all().item(), (name, tensor)
    ra, rb = a.json("report.json"), b.json("report.json")
    assert ra["controllers"]["agent"] == rb["controllers"]["agent"]
    assert a.json("learning_curve.json") == b.json("learning_curve.json")


# ----- VecNormalize only when something is normalised ---------------------------------------------
@pytest.mark.parametrize("key", ["ppo-vector", "ppo-novector", "sac-novector", "ppo-short"])
def test_vecnormalize_is_saved_only_when_used(bank: RunBank, key: str) -> None:
    from training.run.agents import AgentPolicy

    run = bank.get(key)
    config = run.json("run_config.json")
    used = config["norm_obs"] or config["norm_reward"]
    assert config["vecnormalize"] is used
    from training.run.presets import PRESETS

    spec = RUNS[key]
    preset = PRESETS[f"{spec.args[spec.args.index('--algo') + 1]}-state"]
    expected = "--norm-obs" in spec.args or (
        preset["norm_reward"] and "--no-norm-reward" not in spec.args
    )
    assert used is expected
    for name in ("vecnormalize.pkl", "final_vecnormalize.pkl", "best_vecnormalize.pkl"):
        assert (run.dir / name).is_file() is used, name
    if (run.dir / "checkpoints").exists():
        stats = list((run.dir / "checkpoints").glob("*vecnormalize*"))
        assert bool(stats) is (used and any((run.dir / "checkpoints").glob("*.zip")))
    agent = AgentPolicy.load(run.dir)
    assert (agent.obs_normalizer is not None) is used


# ----- validation points on stdout ----------------------------------------------------------------
VALIDATION_LINE = re.compile(
    r"^validation at (\d+) steps \((\d+) updates\): J/J\* ([\d.]+), mean cost ([\d.]+); "
    r"best J/J\* ([\d.]+) at (\d+) steps( \(new best\))?$"
)


def test_validation_points_are_printed_as_they_happen(bank: RunBank) -> None:
    """One stdout line per learning-curve point, flushed when it is made (stdout a pipe)."""
    run = bank.get("ppo-short")
    curve = run.json("learning_curve.json")
    timed = [(t, VALIDATION_LINE.match(line.rstrip("\n"))) for t, line in run.lines]
    timed = [(t, m) for t, m in timed if m]
    assert len(timed) == len(curve) == 2  # 2048 steps (initial policy), 4096 (10 updates)
    best = None
    for (_, m), point in zip(timed, curve, strict=True):
        assert int(m[1]) == point["timesteps"] and int(m[2]) == point["n_updates"]
        assert m[3] == f"{point['optimality_ratio']:.4f}"
        assert m[4] == f"{point['mean_cost']:.4f}"
        new_best = best is None or point["optimality_ratio"] < best["optimality_ratio"]
        best = point if new_best else best
        assert m[5] == f"{best['optimality_ratio']:.4f}" and int(m[6]) == best["timesteps"]
        assert (m[7] is not None) is new_best
    assert [p["timesteps"] for p in curve] == [2048, 4096]
    assert [p["n_updates"] for p in curve] == [0, 10]
    # The first point is printed during training, not when the process exits: it reached
    # the pipe before learning_curve.json (written after training) existed.
    assert timed[0][0] < (run.dir / "learning_curve.json").stat().st_mtime


# ----- the real budget, and agents that never learned ---------------------------------------------
def test_the_real_budget_is_recorded(bank: RunBank) -> None:
    """3000 requested steps train one whole PPO rollout of 2 x 2048 = 4096 steps."""
    from training.run.agents import algorithm_class

    run = bank.get("ppo-short")
    model = algorithm_class("ppo").load(run.dir / "final_model.zip", device="cpu")
    assert model.num_timesteps == 4096 and model._n_updates == 10
    config = run.json("run_config.json")
    assert config["total_timesteps_requested"] == 3000
    assert config["total_timesteps_expected"] == 4096
    assert config["total_timesteps_trained"] == 4096
    assert config["n_updates"] == 10
    training = run.json("report.json")["training"]
    assert training["total_timesteps_requested"] == 3000
    assert training["total_timesteps_trained"] == 4096
    assert training["n_updates"] == 10
    md = (run.dir / "report.md").read_text()
    assert "- timesteps: 3000 requested, 4096 trained (PPO trains whole rollouts" in md
    assert "note: --total-timesteps 3000 trains 4096 steps" in run.stdout
    assert "training: 4096 steps (3000 requested), 10 SB3 updates" in run.stdout
    # The last scheduled point (4096 steps) came before the rollout's update; the final
    # policy was scored too, so model.zip is the validated best of both.
    best = min(run.json("learning_curve.json"), key=lambda p: p["optimality_ratio"])
    assert training["model_n_updates"] == best["n_updates"]
    assert training["model_timesteps"] == best["timesteps"]
    initial = best["n_updates"] == 0
    assert any("initial policy" in w for w in training["warnings"]) is initial
    assert ("**warning:** model.zip is the untrained initial policy" in md) is initial


def test_an_agent_without_updates_is_flagged(bank: RunBank) -> None:
    """TD3 below learning_starts: no gradient update; the report and stdout say so."""
    run = bank.get("td3-untrained")
    config = run.json("run_config.json")
    assert config["total_timesteps_requested"] == 1000
    assert config["total_timesteps_trained"] == 1008  # 8 steps x 2 cars per round
    assert config["n_updates"] == 0
    training = run.json("report.json")["training"]
    assert training["n_updates"] == 0 and training["model_n_updates"] == 0
    expected = (
        "the agent never got a gradient update (learning_starts=5000, 1008 steps trained): "
        "model.zip is the untrained initial policy"
    )
    assert training["warnings"] == [expected]
    assert f"- **warning:** {expected}" in (run.dir / "report.md").read_text()
    assert f"warning: {expected}" in run.stdout
    assert "note: learning_starts=5000 >= the 1008 steps to train" in run.stdout
    # One validation: the policy never changed, so scoring it again was skipped.
    assert [p["n_updates"] for p in run.json("learning_curve.json")] == [0]


def _train_module(monkeypatch: pytest.MonkeyPatch) -> Any:
    spec = importlib.util.spec_from_file_location("train_script", TRAIN)
    train = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "train_script", train)  # dataclasses look it up
    spec.loader.exec_module(train)
    return train


def test_budget_rounding_and_initial_policy_warning(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The reported case without training: 4096 steps on the preset's 8 cars train 16384."""
    from training.run import session as training

    train = _train_module(monkeypatch)
    plan = training.plan_run(
        train.parse_args(["--total-timesteps", "4096", "--out", str(tmp_path)])
    )
    assert plan.n_envs == 8 and training.expected_timesteps(plan) == 16384
    assert training.plan_notes(plan) == [
        "--total-timesteps 4096 trains 16384 steps: PPO trains whole rollouts of 8 cars x "
        "2048 steps"
    ]
    warnings = training._training_warnings(
        plan, 16384, 10, {"timesteps": 2048, "n_updates": 0}, interrupted=False
    )
    assert warnings == [
        "model.zip is the untrained initial policy: it scored best on the validation roads "
        "(at 2048 steps, before any gradient update); final_model.zip holds the policy "
        "after 10 updates"
    ]
    assert (
        training._training_warnings(
            plan, 16384, 10, {"timesteps": 16384, "n_updates": 10}, interrupted=False
        )
        == []
    )
    assert not tmp_path.joinpath(plan.run_dir.name).exists()


# ----- the command line -------------------------------------------------------------------------
def test_help_mentions_every_option(monkeypatch: pytest.MonkeyPatch) -> None:
    train = _train_module(monkeypatch)
    proc = _run("--help", timeout=60)
    assert proc.returncode == 0, proc.stderr
    for f in dataclasses.fields(train.TrainArgs):
        flag = "--" + f.name.replace("_", "-")
        assert flag in proc.stdout, flag
    for negated in ("--no-vector", "--no-progress", "--no-tensorboard", "--no-norm-obs"):
        assert negated in proc.stdout, negated


def test_help_states_each_default_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """No "(default: the preset's) (default: None)": one meaningful default per option."""
    train = _train_module(monkeypatch)
    proc = _run("--help", timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())  # argparse wraps lines anywhere
    assert "(default: None)" not in text
    assert text.count("(default:") == len(dataclasses.fields(train.TrainArgs))
    for f in dataclasses.fields(train.TrainArgs):
        help_text = (
            train.build_parser()._option_string_actions["--" + f.name.replace("_", "-")].help
        )
        assert help_text.count("default:") == 1, (f.name, help_text)
    vector = "--vector, --no-vector use the batched numpy vector env (else SB3's DummyVecEnv)"
    assert f"{vector} (default: --vector)" in text
    assert "(default: the preset's)" in text


def test_offered_algorithms_are_exactly_those_with_presets(monkeypatch: pytest.MonkeyPatch) -> None:
    from training.run.presets import PRESETS, TRAINABLE_OBS_MODES, resolve_preset

    train = _train_module(monkeypatch)
    proc = _run("--help", timeout=60)
    offered = re.search(r"--algo \{([a-z0-9,]+)\}", proc.stdout)
    assert offered is not None, proc.stdout
    algos = offered[1].split(",")
    assert set(algos) == {p["algo"] for p in PRESETS.values()} == {"ppo", "sac", "td3"}
    assert "a2c" not in proc.stdout and "ddpg" not in proc.stdout
    for algo in algos:
        for mode in TRAINABLE_OBS_MODES:
            assert resolve_preset(algo, mode)["algo"] == algo
    assert train.parse_args(["--algo", "SAC"]).algo == "sac"


BAD_ARGUMENTS = {
    "unknown-algo": (["--algo", "dqn-plus"], "--algo"),
    "algo-without-preset": (["--algo", "a2c"], "td3"),
    "unknown-obs-mode": (["--obs-mode", "pixels"], "--obs-mode"),
    "zero-steps": (["--total-timesteps", "0"], "--total-timesteps"),
    "negative-steps": (["--total-timesteps", "-5"], "--total-timesteps"),
    "zero-envs": (["--n-envs", "0"], "--n-envs"),
    "unknown-env-key": (["--env", "warp_factor=9"], "warp_factor"),
    "env-without-value": (["--env", "max_force"], "KEY=VALUE"),
    "env-obs-mode": (["--env", "obs_mode=full"], "--obs-mode"),
    "bad-road-class": (["--road-class", "Z"], "road_class"),
    "bad-env-value": (["--env", "max_force=-1"], "max_force"),
    "negative-seed": (["--seed", "-1"], "--seed"),
    "road-twice": (["--road", "bump()", "--env", "road=pothole()"], "give the road once: --road"),
    "bad-road": (["--road", "hump(at=3)"], "road must be a Scenario, a spec string"),
    "preset-of-another-algo": (["--algo", "ppo", "--preset", "sac-state"], "preset"),
    "non-integer-steps": (["--total-timesteps", "1e4"], "--total-timesteps"),
    "unknown-hyperparam": (
        ["--algo", "sac", "--hyperparams", '{"lr": 0.001}'],
        "unknown SAC hyperparameter(s) ['lr']; allowed: action_noise_std, batch_size",
    ),
    "hyperparams-not-an-object": (["--hyperparams", "[1, 2]"], "must be a JSON object"),
    "hyperparams-bad-json": (["--hyperparams", "{learning_rate: 1}"], "must be a JSON object"),
    "negative-noise": (
        ["--algo", "td3", "--hyperparams", '{"action_noise_std": -0.1}'],
        "action_noise_std must be a number >= 0",
    ),
    "hyperparams-with-eval-only": (
        ["--eval-only", "somewhere", "--hyperparams", "{}"],
        "--hyperparams does not apply to --eval-only",
    ),
}


def test_bad_arguments_fail_fast(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Exit code 2 and a message on stderr before any run folder is created (train.py's
    ``main`` in this process: an exception other than the exit would fail the test)."""
    train = _train_module(monkeypatch)
    for case, (args, needle) in BAD_ARGUMENTS.items():
        out = tmp_path / case
        try:
            code = train.main([*args, "--out", str(out), "--no-progress"])
        except SystemExit as stop:
            code = stop.code
        err = capsys.readouterr().err
        assert code == 2, (case, err)
        assert "error" in err and needle in err, (case, err)
        assert not out.exists(), case


def test_existing_run_folder_is_not_overwritten(tmp_path: Path) -> None:
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("precious")
    proc = _run("--out", str(tmp_path), "--run-name", "taken", "--no-progress", timeout=120)
    assert proc.returncode == 2
    assert "not empty" in proc.stderr
    assert sorted(p.name for p in taken.iterdir()) == ["keep.txt"]


# ----- --hyperparams, per-road costs, a clean stop on SIGTERM ------------------------------------
def test_hyperparams_merge_over_the_preset_and_are_recorded(bank: RunBank) -> None:
    from training.run.agents import algorithm_class
    from training.run.presets import PRESETS

    run = bank.get("td3-hyper")
    preset = PRESETS["td3-state"]["hyperparams"]
    expected = {
        **preset,
        **HYPER,
        "policy_kwargs": {**preset["policy_kwargs"], "net_arch": [32, 32]},
    }
    config = run.json("run_config.json")
    report = run.json("report.json")
    assert config["hyperparams"] == expected
    assert config["hyperparams_overrides"] == HYPER
    assert report["training"]["hyperparams"] == expected
    assert report["training"]["hyperparams_overrides"] == HYPER
    model = algorithm_class("td3").load(run.dir / "final_model.zip", device="cpu")
    assert (model.learning_starts, model.gradient_steps) == (500, 2)
    assert model.buffer_size == preset["buffer_size"]  # untouched keys stay the preset's
    widths = [m.out_features for m in model.actor.mu if hasattr(m, "out_features")]
    assert widths == [32, 32, 1]
    assert model._n_updates > 0


def test_eval_only_keeps_the_runs_hyperparams(bank: RunBank) -> None:
    run = bank.get("td3-hyper")
    proc = _run("--eval-only", str(run.dir), "--no-progress")
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = json.loads((run.dir / "reevaluation" / "report.json").read_text())
    assert again["training"]["hyperparams"] == run.json("report.json")["training"]["hyperparams"]
    assert again["controllers"]["agent"] == run.json("report.json")["controllers"]["agent"]


def test_report_has_every_controllers_cost_on_each_test_road(bank: RunBank) -> None:
    report = bank.get("td3-hyper").json("report.json")
    per_road = report["per_road"]
    assert (
        per_road["road_seeds"]
        == report["config"]["road_seeds"]
        == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    )
    assert set(per_road["controllers"]) == set(report["controllers"])
    for name, roads in per_road["controllers"].items():
        summary = report["controllers"][name]
        for metric in ("mean_cost", "optimality_ratio"):
            values = roads[metric]
            assert len(values) == 2
            assert np.mean(values) == pytest.approx(summary[metric]["mean"], rel=1e-12), name
            assert min(values) == pytest.approx(summary[metric]["min"], rel=1e-12), name
    assert per_road["controllers"]["clairvoyant"]["optimality_ratio"] == pytest.approx([1.0, 1.0])


def test_sigterm_stops_training_and_reports_what_was_trained(tmp_path: Path) -> None:
    """A scheduler's SIGTERM: training stops, the model is saved, evaluated and reported."""
    args = [*COMMON, "--algo", "td3", "--no-vector", "--total-timesteps", "1000000"]
    args += ["--eval-freq", "500", "--hyperparams", '{"learning_starts": 200}']
    args += ["--out", str(tmp_path), "--run-name", "stopped"]
    proc = _Streamed(args, tmp_path / "stderr")
    try:
        deadline = time.monotonic() + TIMEOUT
        while not any(line.startswith("validation at") for _, line in proc.lines):
            assert proc.proc.poll() is None and time.monotonic() < deadline, "no validation line"
            time.sleep(0.2)
        proc.proc.send_signal(signal.SIGTERM)
        returncode, err = proc.wait(timeout=TIMEOUT)
    finally:
        proc.kill()
    assert returncode == 0, err[-3000:]
    run = tmp_path / "stopped"
    report = json.loads((run / "report.json").read_text())
    training = report["training"]
    assert training["interrupted"] is True
    assert 500 <= training["total_timesteps_trained"] < 1_000_000
    assert f"interrupted after {training['total_timesteps_trained']} of 1000000" in " ".join(
        training["warnings"]
    )
    assert (run / "final_model.zip").is_file() and (run / "model.zip").is_file()
    assert "agent" in report["controllers"]
    assert any("SIGTERM: stopping training" in line for _, line in proc.lines)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_rl_zoo_files_are_the_state_presets(algo: str) -> None:
    """hyperparams/ALGO.yml (RL Zoo) holds exactly the ALGO-state preset of train.py."""
    import ast

    import yaml

    from training.run.presets import ACTION_NOISE_STD, PRESETS

    preset = PRESETS[f"{algo}-state"]
    (zoo,) = yaml.safe_load((REPO / "hyperparams" / f"{algo}.yml").read_text()).values()
    assert zoo.pop("n_envs") == preset["n_envs"]
    assert zoo.pop("n_timesteps") == preset["total_timesteps"]
    assert zoo.pop("policy") == "MlpPolicy"
    normalize = zoo.pop("normalize", None)
    if preset["norm_obs"] or preset["norm_reward"]:
        assert ast.literal_eval(normalize) == {
            "norm_obs": preset["norm_obs"],
            "norm_reward": preset["norm_reward"],
        }
    else:
        assert normalize is None
    hyper = dict(preset["hyperparams"])
    std = hyper.pop(ACTION_NOISE_STD, None)
    if std:
        assert (zoo.pop("noise_type"), zoo.pop("noise_std")) == ("normal", std)
    kwargs = zoo.pop("policy_kwargs")
    assert kwargs.startswith("dict(") and kwargs.endswith(")")
    call = ast.parse(kwargs, mode="eval").body
    assert {k.arg: ast.literal_eval(k.value) for k in call.keywords} == hyper.pop("policy_kwargs")
    assert zoo == hyper
