"""``python sweep.py``: the task suite, sweeps on Ray Tune, resumption, the leaderboard.

The sweeps here are tiny (a few thousand steps of 2 cars on 100 m roads, 2 test roads:
about 6 s per train.py run) and share one local Ray instance (2 CPUs, no dashboard),
started once for the module: starting Ray takes a few seconds. The
tests that need no Ray (bad input, the suite, aggregation of synthetic trials) do not
start it.
"""

from __future__ import annotations

import dataclasses
import json
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from training.protocol.tasks import (
    PASSIVE,
    SUITE,
    SUITE_VERSION,
    YARDSTICK,
    Task,
    check_task,
    run_scores,
)

REPO = Path(__file__).resolve().parents[2]
TINY = dataclasses.replace(
    SUITE["quarter-state"],
    name="tiny-state",
    total_timesteps=4096,
    env_kwargs={"road_length": 100, "n_harmonics": 50},
    test_episodes=2,
    eval_freq=2048,
    eval_episodes=1,
    n_envs=2,
    description="test-only: quarter-state on short roads, a few thousand steps",
)
# Fails in train.py's own check of the env options, before any training.
BROKEN = dataclasses.replace(TINY, name="tiny-broken", env_kwargs={"speed": -1.0})
# Sixteen times the steps: still training when a tiny-state trial beside it has finished
# and the sweep stops (four times was not always enough on an idle machine).
SLOW = dataclasses.replace(TINY, name="tiny-slow", total_timesteps=65536, eval_freq=16384)
TEST_SUITE = {t.name: t for t in (TINY, BROKEN, SLOW)}
SCENARIO_TASKS = ("quarter-speed-bump", "half-speed-bump", "full-pothole")
REPS = 300  # bootstrap replications: enough to exercise the CIs, cheap


@pytest.fixture(scope="module")
def ray_local() -> Iterator[None]:
    pytest.importorskip("ray.tune")
    pytest.importorskip("rliable")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _load(name: str, path: Path) -> Any:
    """A top-level script (train.py, sweep.py) as a module, however pytest was started."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    assert spec and spec.loader
    if name not in sys.modules:
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while being built
        spec.loader.exec_module(module)
    return sys.modules[name]


def _cli() -> Any:
    return _load("sweep_script", REPO / "sweep.py")


def _sweep(out: Path, **kwargs: Any) -> Any:
    from training.sweep.driver import run_sweep

    options = {"algos": ["ppo"], "seeds": 2, "verbose": 0, "bootstrap_reps": REPS}
    return run_sweep(out, suite=TEST_SUITE, **{**options, **kwargs})


def _trial(out: Path, name: str) -> dict[str, Any]:
    return json.loads((out / "trials" / name / "trial.json").read_text())


@pytest.fixture(scope="module")
def finished_sweep(ray_local: None, tmp_path_factory: pytest.TempPathFactory) -> Any:
    """One task of 2 seeds that trains, one that fails in every attempt."""
    out = tmp_path_factory.mktemp("sweep") / "out"
    return _sweep(out, tasks=["tiny-state", "tiny-broken"], max_failures=1)


# ----------------------------------------------------------------- sweeps on Ray


def test_tiny_sweep_trains_every_seed_and_builds_the_leaderboard(finished_sweep: Any) -> None:
    out = finished_sweep.out
    rows = {r["trial"]: r for r in finished_sweep.rows}
    assert sorted(rows) == [
        "tiny-broken__ppo__seed0",
        "tiny-broken__ppo__seed1",
        "tiny-state__ppo__seed0",
        "tiny-state__ppo__seed1",
    ]
    for seed in (0, 1):
        row = rows[f"tiny-state__ppo__seed{seed}"]
        assert row["status"] == "finished" and row["attempts"] == 1
        assert row["optimality_ratio"] >= 1.0
        assert row["normalised_score"] <= 1.0
        assert row["timesteps_trained"] == 4096
        assert row["reference"]["name"] == "state_lqg"
        # The scores are those of the run's own report, on its fixed test roads.
        report = json.loads((out / row["run_dir"] / "report.json").read_text())
        agent = report["controllers"]["agent"]
        assert row["optimality_ratio"] == agent["optimality_ratio"]["mean"]
        assert report["config"]["road_seeds"] == [1_000_000, 1_000_001]
        assert report["training"]["seed"] == seed
        assert report["training"]["kernel_threads"] == 1  # trials share the cores
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["sweep"]["suite_version"] == SUITE_VERSION
    assert board["trials"] == {"finished": 2, "failed": 2, "unfinished": 0, "pending": 0}
    state_row, broken_row = board["rows"]
    ratios = sorted(rows[f"tiny-state__ppo__seed{s}"]["optimality_ratio"] for s in (0, 1))
    assert (state_row["task"], state_row["algo"], state_row["seeds"]) == ("tiny-state", "ppo", 2)
    assert state_row["iqm"] == pytest.approx(sum(ratios) / 2)  # IQM of two runs: their mean
    low, high = state_row["ci"]
    assert ratios[0] - 1e-12 <= low <= state_row["iqm"] <= high <= ratios[1] + 1e-12
    assert state_row["normalised_ci"][0] <= state_row["normalised_iqm"]
    assert state_row["reference"]["name"] == "state_lqg"
    assert 1.0 < state_row["reference"]["optimality_ratio"] < 2.0
    assert state_row["wall_time_s"] > 0 and state_row["ci_note"] is None
    assert broken_row["seeds"] == 0 and broken_row["failed"] == 2 and broken_row["iqm"] is None
    md = (out / "leaderboard.md").read_text()
    assert "| tiny-state | ppo (sb3) | 2 |" in md and "## Failed trials" in md
    assert (out / "figures" / "performance_profile_tiny-state.png").stat().st_size > 0
    assert not (out / "figures" / "performance_profile_tiny-broken.png").exists()


def test_a_failing_trial_is_retried_then_reported_as_failed(finished_sweep: Any) -> None:
    for seed in (0, 1):
        state = _trial(finished_sweep.out, f"tiny-broken__ppo__seed{seed}")
        assert state["status"] == "failed"
        assert len(state["attempts"]) == 2  # max_failures=1: one retry
        assert "speed must be > 0, got -1.0" in state["error"]
    results = json.loads((finished_sweep.out / "results.json").read_text())
    failed = [r for r in results if r["status"] == "failed"]
    assert [r["trial"] for r in failed] == ["tiny-broken__ppo__seed0", "tiny-broken__ppo__seed1"]
    assert all("speed must be > 0" in r["error"] for r in failed)


def test_aggregate_rebuilds_the_same_leaderboard(
    finished_sweep: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = _cli()
    out = finished_sweep.out
    before = json.loads((out / "leaderboard.json").read_text())
    (out / "leaderboard.json").unlink()
    (out / "leaderboard.md").unlink()
    rc = sweep.main(["--aggregate", str(out), "--bootstrap-reps", str(REPS)])
    assert rc == 0
    assert "| tiny-state | ppo (sb3) | 2 |" in capsys.readouterr().out
    assert json.loads((out / "leaderboard.json").read_text()) == before


def test_a_trial_reproduces_alone_from_its_recorded_command(
    finished_sweep: Any, tmp_path: Path
) -> None:
    state = _trial(finished_sweep.out, "tiny-state__ppo__seed1")
    command = list(state["command"])
    assert command[1] == str(REPO / "train.py")
    command[command.index("--out") + 1] = str(tmp_path)
    subprocess.run(command, cwd=REPO, check=True, capture_output=True, timeout=300)
    again = json.loads((tmp_path / "run" / "report.json").read_text())
    assert again["controllers"]["agent"]["mean_cost"]["mean"] == state["result"]["mean_cost"]


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().find(b"train.py") >= 0
    except FileNotFoundError:
        return False


# Ray Tune leaves the result files of a trial it interrupts open (its bug, not ours):
# the garbage collector reports them as unraisable ResourceWarnings.
@pytest.mark.filterwarnings(
    r"ignore:Exception ignored in. <_io.FileIO name='[^']*/driver_artifacts/"
    ":pytest.PytestUnraisableExceptionWarning"
)
def test_an_interrupted_sweep_resumes_without_rerunning_finished_trials(
    ray_local: None, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    fast, slow = "tiny-state__ppo__seed0", "tiny-slow__ppo__seed0"
    options = {"tasks": ["tiny-state", "tiny-slow"], "seeds": 1}
    # Both start; the sweep stops (as on Ctrl-C) when the fast one ends, mid-way the slow one.
    first = _sweep(out, **options, max_concurrent=2, stop_after=1)
    assert not first.resumed
    assert {r["trial"]: r["status"] for r in first.rows} == {fast: "finished", slow: "unfinished"}
    kept = _trial(out, fast)
    report = out / "trials" / fast / "run" / "report.json"
    mtime = report.stat().st_mtime_ns
    (interrupted,) = _trial(out, slow)["attempts"]
    deadline = time.monotonic() + 30
    while _alive(interrupted["pid"]) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(interrupted["pid"]), "the interrupted trial's train.py still runs"
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["trials"] == {"finished": 1, "failed": 0, "unfinished": 1, "pending": 0}
    assert board["rows"][0]["seeds"] == 1 and board["rows"][0]["ci"] is None
    assert board["rows"][0]["ci_note"] == "CI undefined with fewer than 2 finished seeds"

    second = _sweep(out, **options)
    assert second.resumed
    assert {r["trial"]: r["status"] for r in second.rows} == {fast: "finished", slow: "finished"}
    assert _trial(out, fast)["attempts"] == kept["attempts"]  # not run again
    assert report.stat().st_mtime_ns == mtime
    attempts = _trial(out, slow)["attempts"]
    assert [a["attempt"] for a in attempts] == [1, 2]
    assert attempts[0]["interrupted"] and attempts[1]["returncode"] == 0
    rows = json.loads((out / "leaderboard.json").read_text())["rows"]
    assert [(r["task"], r["seeds"]) for r in rows] == [("tiny-state", 1), ("tiny-slow", 1)]


# ----------------------------------------------------------------- bad input


def test_unknown_names_and_counts_are_refused_with_what_exists(tmp_path: Path) -> None:
    from training.protocol.trial_files import SweepError
    from training.sweep.driver import plan_sweep

    with pytest.raises(ValueError, match=r"unknown task 'nope'.*quarter-state, quarter-preview"):
        plan_sweep(tmp_path / "a", tasks=["nope"])
    with pytest.raises(SweepError, match=r"unknown algorithm 'dqn'.*ppo, sac, td3"):
        plan_sweep(tmp_path / "a", algos=["dqn"])
    with pytest.raises(SweepError, match=r"--seeds must be an integer >= 1, got 0"):
        plan_sweep(tmp_path / "a", seeds=0)
    with pytest.raises(SweepError, match=r"--total-timesteps must be an integer >= 1"):
        plan_sweep(tmp_path / "a", total_timesteps=-5)
    assert not (tmp_path / "a").exists()


def _synthetic_sweep(out: Path, algos: list[str], costs: dict[str, list[float]]) -> None:
    from training.protocol.trial_files import SPEC_FILE, SweepSpec

    spec = SweepSpec(tasks={"tiny-state": TINY}, algos=algos, seeds=[0, 1])
    out.mkdir(parents=True)
    (out / SPEC_FILE).write_text(json.dumps(spec.to_json()))
    for algo, values in costs.items():
        for seed, cost in enumerate(values):
            folder = out / "trials" / f"tiny-state__{algo}__seed{seed}"
            folder.mkdir(parents=True)
            result = {**run_scores(_report(cost), TINY), "run_dir": "trials/x/run"}
            state = {"status": "finished", "attempts": [{}], "result": result}
            (folder / "trial.json").write_text(json.dumps(state))


def test_sweeps_in_subfolders_make_one_leaderboard(tmp_path: Path) -> None:
    pytest.importorskip("rliable")
    from training.protocol.trial_files import SweepError
    from training.sweep.leaderboard import write_leaderboard

    _synthetic_sweep(tmp_path / "board" / "ppo", ["ppo"], {"ppo": [0.2, 0.2]})
    _synthetic_sweep(tmp_path / "board" / "off", ["sac", "td3"],
                     {"sac": [0.24, 0.26], "td3": [0.3, 0.3]})  # fmt: skip
    board = write_leaderboard(tmp_path / "board", reps=REPS)
    assert [(r["algo"], r["seeds"], r["iqm"]) for r in board["rows"]] == [
        ("ppo", 2, pytest.approx(2.0)), ("sac", 2, pytest.approx(2.5)),
        ("td3", 2, pytest.approx(3.0)),
    ]  # fmt: skip
    assert board["sweeps"] == ["off", "ppo"]
    assert {r["run_dir"] for r in board["results"]} == {"off/trials/x/run", "ppo/trials/x/run"}
    md = (tmp_path / "board" / "leaderboard.md").read_text()
    assert f"| tiny-state | sac (sb3) | 2 | {TINY.budget('sac')} |" in md
    # Each sweep's own leaderboard is rebuilt with it, with the same bootstrap: same rows.
    rows = {(r["task"], r["algo"]): r for r in board["rows"]}
    for part, algos in (("ppo", ["ppo"]), ("off", ["sac", "td3"])):
        own = json.loads((tmp_path / "board" / part / "leaderboard.json").read_text())
        assert own["bootstrap_reps"] == REPS and own["sweeps"] == ["."]
        assert [r["algo"] for r in own["rows"]] == algos
        assert all(r == rows[r["task"], r["algo"]] for r in own["rows"])
        assert (tmp_path / "board" / part / "leaderboard.md").is_file()
    _synthetic_sweep(tmp_path / "board" / "again", ["ppo"], {"ppo": [0.2]})
    with pytest.raises(SweepError, match=r"task 'tiny-state' with algo 'ppo' \(sb3\) is in sweeps "
                                         r"again and ppo: keep one"):  # fmt: skip
        write_leaderboard(tmp_path / "board", reps=REPS)


def test_cli_errors_name_the_option(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    sweep = _cli()
    assert sweep.main(["--tasks", "nope", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "sweep.py: error: --tasks: unknown task 'nope'" in err and "quarter-sensors" in err
    assert sweep.main(["--seeds", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--seeds must be an integer >= 1, got 0" in capsys.readouterr().err
    assert sweep.main(["--aggregate", str(tmp_path)]) == 2
    assert "holds no sweep.json, nor subfolders with one" in capsys.readouterr().err


def test_help_documents_every_flag_with_its_default(capsys: pytest.CaptureFixture[str]) -> None:
    sweep = _cli()
    with pytest.raises(SystemExit):
        sweep.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for f in dataclasses.fields(sweep.SweepArgs):
        assert "--" + f.name.replace("_", "-") in text
    assert text.count("(default:") == len(dataclasses.fields(sweep.SweepArgs))
    for flag in ("--tasks", "--algos", "--seeds", "--total-timesteps", "--out", "--address"):
        assert flag in text
    assert "--max-concurrent" in text and "(default: results/sweep)" in text


def _sweep_folder(tmp_path: Path, **overrides: Any) -> Path:
    from training.protocol.trial_files import SPEC_FILE, SweepSpec

    out = tmp_path / "existing"
    (out / "trials").mkdir(parents=True)
    spec = SweepSpec(tasks={"tiny-state": TINY}, algos=["ppo"], seeds=[0, 1], **overrides)
    (out / SPEC_FILE).write_text(json.dumps(spec.to_json()))
    return out


def test_a_folder_with_a_different_sweep_is_refused_and_left_alone(tmp_path: Path) -> None:
    from training.protocol.trial_files import SweepError
    from training.sweep.driver import plan_sweep

    out = _sweep_folder(tmp_path)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    with pytest.raises(SweepError, match=r"holds a different sweep \(seeds \[0, 1\] here, "
                                         r"\[0, 1, 2\] asked for\).*--resume"):  # fmt: skip
        plan_sweep(out, tasks=["tiny-state"], algos=["ppo"], seeds=3, suite=TEST_SUITE)
    with pytest.raises(SweepError, match=r"algos \['ppo'\] here, \['ppo', 'sac'\] asked for"):
        plan_sweep(out, tasks=["tiny-state"], algos=["ppo", "sac"], seeds=2, suite=TEST_SUITE)
    changed = {"tiny-state": dataclasses.replace(TINY, total_timesteps=8192)}
    with pytest.raises(SweepError, match=r"task 'tiny-state' differs in \['total_timesteps'\]"):
        plan_sweep(out, tasks=["tiny-state"], algos=["ppo"], seeds=2, suite=changed)
    # The same sweep resumes; --resume takes it as stored; options must agree with it.
    spec, resuming = plan_sweep(out, tasks=["tiny-state"], algos=["ppo"], seeds=2, suite=TEST_SUITE)
    assert resuming and spec.seeds == [0, 1]
    spec, resuming = plan_sweep(out, resume=True)
    assert resuming and list(spec.tasks) == ["tiny-state"] and spec.tasks["tiny-state"] == TINY
    with pytest.raises(SweepError, match=r"--resume: the sweep in .* seeds \[0, 1\] here"):
        plan_sweep(out, resume=True, seeds=4)
    with pytest.raises(SweepError, match=r"--resume: .* holds no sweep to resume"):
        plan_sweep(tmp_path / "empty", resume=True)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match=r"is not empty and holds no sweep.json"):
        plan_sweep(other)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_an_unreachable_address_is_reported_before_anything_is_written(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from training.protocol.trial_files import SweepError
    from training.sweep.driver import run_sweep

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    with pytest.raises(SweepError, match=rf"--address 127.0.0.1:{port}: no Ray cluster answers"):
        run_sweep(out, tasks=["tiny-state"], algos=["ppo"], seeds=1, suite=TEST_SUITE,
                  address=f"127.0.0.1:{port}")  # fmt: skip
    assert not out.exists()
    with pytest.raises(SweepError, match=r"--address must be 'auto', HOST:PORT"):
        run_sweep(out, tasks=["tiny-state"], algos=["ppo"], seeds=1, suite=TEST_SUITE,
                  address="nowhere")  # fmt: skip


# ----------------------------------------------------------------- the suite and scores


def test_the_suite_is_valid_and_every_task_is_an_accepted_train_py_run(tmp_path: Path) -> None:
    from training.run import session as training

    train = _load("train_script", REPO / "train.py")

    assert list(SUITE) == ["quarter-state", "quarter-preview", "quarter-sensors",
                           "quarter-preview-f150", "quarter-semi-active",
                           "quarter-semi-active-force", "half-state", "full-state",
                           "tracked-state", *SCENARIO_TASKS]  # fmt: skip
    references = {"quarter-state": "state_lqg", "quarter-preview": "preview_lq",
                  "quarter-sensors": "sensor_lqg", "quarter-preview-f150": "mpc_preview",
                  "quarter-semi-active": "clipped_lqr",
                  "quarter-semi-active-force": "clipped_lqr", "half-state": "state_lqg",
                  "full-state": "state_lqg", "tracked-state": "state_lqg",
                  "quarter-speed-bump": "state_lqg", "half-speed-bump": "lqr_x",
                  "full-pothole": "mpc_state"}  # fmt: skip
    assert SUITE["quarter-preview-f150"].yardstick == "constrained"
    assert SUITE["quarter-semi-active"].yardstick == "semi_active_best"
    force = SUITE["quarter-semi-active-force"]
    assert force.yardstick == "semi_active_best" and force.env_id.endswith("QuarterCar-v1")
    assert force.env_kwargs == {"actuator": "semi_active", "damper_command": "force"}
    assert SUITE["full-pothole"].yardstick == "constrained"
    for name, task in SUITE.items():
        check_task(task)
        roads = 1 if name in SCENARIO_TASKS else 10  # an event alone: one road, the same
        assert task.reference == references[name] and task.test_episodes == roads
        for algo in ("ppo", "sac", "td3"):
            args = train.parse_args([*task.train_args(algo, 3), "--out", str(tmp_path)])
            plan = training.plan_run(args)
            assert (plan.algo, plan.obs_mode, plan.seed) == (algo, task.obs_mode, 3)
            assert plan.total_timesteps == task.budget(algo) and plan.final_episodes == roads
        assert task.budget("ppo") == task.total_timesteps
        assert task.budget("sac") == task.budget("td3") == 300_000
    with pytest.raises(ValueError, match=r"reference must be an analytic controller with obs "
                                         r"mode 'state'.*'lqr'.*got 'preview_lq'"):  # fmt: skip
        check_task(dataclasses.replace(TINY, reference="preview_lq"))
    with pytest.raises(ValueError, match=r"env_id must be one of \('gym_suspension/QuarterCar"):
        check_task(dataclasses.replace(TINY, env_id="CartPole-v1"))
    assert Task.from_dict(TINY.to_dict()) == TINY
    with pytest.raises(ValueError, match=r"algo_budgets\['sac'\] must be an integer >= 1, got 0"):
        check_task(dataclasses.replace(TINY, algo_budgets={"sac": 0}))
    yardsticks = r"\('clairvoyant', 'constrained', 'semi_active_best'\)"
    with pytest.raises(ValueError, match=rf"yardstick must be one of {yardsticks}, got 'J'"):
        check_task(dataclasses.replace(TINY, yardstick="J"))
    with pytest.raises(ValueError, match=r"yardstick 'semi_active_best' goes with env_kwargs "
                                         r"actuator='semi_active'.*actuator None"):  # fmt: skip
        check_task(dataclasses.replace(TINY, yardstick="semi_active_best"))
    semi = SUITE["quarter-semi-active"]
    with pytest.raises(ValueError, match=r"yardstick 'clairvoyant' with actuator 'semi_active'"):
        check_task(dataclasses.replace(semi, yardstick="clairvoyant"))
    with pytest.raises(ValueError, match=r"reference must be an analytic controller with obs "
                                         r"mode 'state'.*'clipped_lqr'.*got 'lqr'"):  # fmt: skip
        check_task(dataclasses.replace(semi, reference="lqr"))  # not a semi-active law


def test_suite_version_5_adds_the_scenario_tasks_and_keeps_version_4() -> None:
    """The scenario tasks are the yardsticks' scenarios (baselines.evaluation.scenario_tasks)
    as suite tasks; every task of version 4 is as the committed results define it but the
    state tasks' reference (and its name in the description): the state LQG, which beats
    the LQR with the same observation (the semi-active task keeps its clipped LQR). The
    committed sweeps of version 5 hold only tasks no earlier sweep holds, so that one
    leaderboard joins them (a task defined one way in every sweep that has it)."""
    from baselines.evaluation.scenario_tasks import SCENARIOS

    assert SUITE_VERSION == "5"
    for name in SCENARIO_TASKS:
        task, case = SUITE[name], SCENARIOS[name]
        assert (task.env_id, task.env_kwargs) == (case.env_id, case.env_kwargs)
    committed = REPO / "results" / "leaderboard"
    specs = sorted(committed.glob("*/sweep.json"))
    assert specs, "no committed sweeps"
    versions, tasks_of = set(), {}
    for path in specs:
        spec = json.loads(path.read_text())
        versions.add(spec["suite_version"])
        tasks_of.setdefault(spec["suite_version"], set()).update(spec["tasks"])
        for name, task in spec["tasks"].items():
            old, now = Task.from_dict(task), SUITE[name]
            if now.reference == "state_lqg":
                assert (old.reference, now.reference) == ("lqr", "state_lqg"), name
                assert "LQR" in old.description and "state LQG" in now.description, name
                old = dataclasses.replace(old, reference=now.reference,
                                          description=now.description)  # fmt: skip
            assert old == now, name  # otherwise unchanged in version 5
    assert "4" in versions and "5" in versions
    earlier = set().union(*(names for v, names in tasks_of.items() if v != "5"))
    assert not tasks_of.get("5", set()) & earlier


def test_run_scores_against_the_constrained_optimum() -> None:
    limited = dataclasses.replace(TINY, yardstick="constrained")
    report = _report(0.2)
    with pytest.raises(ValueError, match="scored against J\\*_c, but report.json has no"):
        run_scores(report, limited)
    for entry, j in zip(report["controllers"].values(), (0.2, 0.3, 0.1, 0.15), strict=True):
        entry["constrained_ratio"] = {"mean": j / 0.125}
    report["constrained_optimum"] = {"mean_cost": {"1000000": 0.125}}
    scores = run_scores(report, limited)
    assert scores["optimality_ratio"] == pytest.approx(1.6)  # 0.2 / 0.125
    assert scores["normalised_score"] == pytest.approx(0.1 / 0.175)  # (0.3-0.2)/(0.3-0.125)
    assert scores["reference"]["optimality_ratio"] == pytest.approx(1.2)
    assert scores["yardstick"] == "constrained" and scores["yardstick_cost"] == 0.125


def test_run_scores_of_a_semi_active_task_between_its_two_references() -> None:
    """Scored over the semi-active best found (upper reference); J* (lower bound) beside."""
    semi = dataclasses.replace(TINY, env_kwargs={"actuator": "semi_active"},
                               yardstick="semi_active_best", reference="clipped_lqr")  # fmt: skip
    star, best = 0.05, 0.1

    def entry(cost: float) -> dict:
        return {"mean_cost": {"mean": cost}, "optimality_ratio": {"mean": cost / star},
                "sa_best_ratio": {"mean": cost / best}}  # fmt: skip

    controllers = {"agent": entry(0.12), PASSIVE: entry(0.3),
                   "semi_active_best": entry(best), "clipped_lqr": entry(0.14)}  # fmt: skip
    report = {"controllers": controllers}
    scores = run_scores(report, semi)
    assert scores["optimality_ratio"] == pytest.approx(1.2)  # 0.12 / 0.1
    assert scores["normalised_score"] == pytest.approx(0.18 / 0.2)  # (0.3-0.12)/(0.3-0.1)
    assert scores["yardstick"] == "semi_active_best" and scores["yardstick_cost"] == best
    assert scores["lower_bound"] == {"name": "J*", "optimality_ratio": pytest.approx(2.4),
                                     "reference_ratio": pytest.approx(2.8)}  # fmt: skip
    assert scores["reference"]["optimality_ratio"] == pytest.approx(1.4)
    report["controllers"]["agent"].pop("sa_best_ratio")
    with pytest.raises(ValueError, match="no sa_best_ratio"):
        run_scores(report, semi)
    del report["controllers"]["semi_active_best"]
    with pytest.raises(ValueError, match=r"no controller\(s\) \['semi_active_best'\]"):
        run_scores(report, semi)


def _report(agent: float, passive: float = 0.3, star: float = 0.1, ref: float = 0.15) -> dict:
    def entry(cost: float) -> dict:
        return {"mean_cost": {"mean": cost}, "optimality_ratio": {"mean": cost / star}}

    return {
        "config": {"road_seeds": [1_000_000]},
        "controllers": {
            "agent": entry(agent),
            PASSIVE: entry(passive),
            YARDSTICK: entry(star),
            "state_lqg": entry(ref),  # TINY's reference, quarter-state's
        },  # fmt: skip
    }


def test_run_scores_normalise_between_passive_and_the_optimum() -> None:
    scores = run_scores(_report(0.2), TINY)
    assert scores["optimality_ratio"] == pytest.approx(2.0)
    assert scores["normalised_score"] == pytest.approx(0.5)  # (0.3 - 0.2) / (0.3 - 0.1)
    assert scores["reference"] == {"name": "state_lqg", "optimality_ratio": pytest.approx(1.5),
                                   "normalised_score": pytest.approx(0.75),
                                   "mean_cost": 0.15}  # fmt: skip
    assert run_scores(_report(0.1), TINY)["normalised_score"] == pytest.approx(1.0)
    assert run_scores(_report(0.4), TINY)["normalised_score"] == pytest.approx(-0.5)  # unclipped
    with pytest.raises(ValueError, match=r"no controller\(s\) \['state_lqg'\]"):
        run_scores({"controllers": {k: v for k, v in _report(0.2)["controllers"].items()
                                    if k != "state_lqg"}}, TINY)  # fmt: skip


def test_leaderboard_of_synthetic_trials_handles_one_seed_and_compares_algorithms(
    tmp_path: Path,
) -> None:
    pytest.importorskip("rliable")
    from training.protocol.trial_files import SPEC_FILE, SweepSpec
    from training.sweep.leaderboard import write_leaderboard

    out = tmp_path / "sweep"
    spec = SweepSpec(tasks={"tiny-state": TINY}, algos=["ppo", "sac"], seeds=[0, 1, 2])
    out.mkdir()
    (out / SPEC_FILE).write_text(json.dumps(spec.to_json()))
    costs = {"ppo": [0.2, 0.22, 0.18], "sac": [0.25]}  # sac: one finished seed
    for algo, values in costs.items():
        for seed, cost in enumerate(values):
            folder = out / "trials" / f"tiny-state__{algo}__seed{seed}"
            folder.mkdir(parents=True)
            result = {**run_scores(_report(cost), TINY), "trial_time_s": 10.0}
            state = {"status": "finished", "attempts": [{}], "result": result}
            (folder / "trial.json").write_text(json.dumps(state))
    failed = out / "trials" / "tiny-state__sac__seed1"
    failed.mkdir()
    (failed / "trial.json").write_text(json.dumps({"status": "failed", "error": "boom",
                                                   "attempts": [{}, {}]}))  # fmt: skip
    board = write_leaderboard(out, reps=REPS)
    ppo, sac = board["rows"]
    assert ppo["seeds"] == 3 and ppo["iqm"] == pytest.approx(2.0) and ppo["ci"] is not None
    assert ppo["normalised_iqm"] == pytest.approx(0.5)
    assert sac["seeds"] == 1 and sac["iqm"] == pytest.approx(2.5)
    assert sac["ci"] is None and sac["normalised_ci"] is None
    assert sac["ci_note"] == "CI undefined with fewer than 2 finished seeds"
    assert (sac["failed"], sac["unfinished"]) == (1, 1)
    assert (ppo["label"], sac["label"]) == ("ppo (sb3)", "sac (sb3)")  # runs without backend
    pairs = {(p["x"], p["y"]): p for p in board["probability_of_improvement"]["pairs"]}
    assert pairs["ppo (sb3)", "sac (sb3)"]["p"] == pytest.approx(1.0)  # every ppo run beats sac's
    assert pairs["sac (sb3)", "ppo (sb3)"]["p"] == pytest.approx(0.0)
    assert pairs["ppo (sb3)", "sac (sb3)"]["ci"] is None  # sac has one run
    assert {r["status"] for r in board["results"]} == {"finished", "failed", "pending"}
    md = (out / "leaderboard.md").read_text()
    assert "CI undefined with fewer than 2 finished seeds; 1 failed; 1 not finished" in md
    assert "| ppo (sb3) | sac (sb3) | 1.000 |" in md
    assert (out / "figures" / "probability_of_improvement.png").stat().st_size > 0


def test_leaderboard_rows_of_a_semi_active_task_show_both_references(tmp_path: Path) -> None:
    pytest.importorskip("rliable")
    from training.protocol.trial_files import SPEC_FILE, SweepSpec
    from training.sweep.leaderboard import write_leaderboard

    semi = dataclasses.replace(TINY, name="tiny-semi", env_kwargs={"actuator": "semi_active"},
                               yardstick="semi_active_best", reference="clipped_lqr")  # fmt: skip
    out = tmp_path / "sweep"
    out.mkdir()
    spec = SweepSpec(tasks={"tiny-semi": semi}, algos=["ppo"], seeds=[0, 1])
    (out / SPEC_FILE).write_text(json.dumps(spec.to_json()))
    for seed, agent in enumerate((0.12, 0.13)):
        scores = {"optimality_ratio": agent / 0.1, "normalised_score": 0.5,
                  "reference": {"name": "clipped_lqr", "optimality_ratio": 1.4,
                                "normalised_score": 0.8},
                  "lower_bound": {"name": "J*", "optimality_ratio": agent / 0.05,
                                  "reference_ratio": 2.8}}  # fmt: skip
        folder = out / "trials" / f"tiny-semi__ppo__seed{seed}"
        folder.mkdir(parents=True)
        state = {"status": "finished", "attempts": [{}], "result": scores}
        (folder / "trial.json").write_text(json.dumps(state))
    (row,) = write_leaderboard(out, reps=REPS)["rows"]
    assert row["yardstick"] == "semi_active_best"
    assert row["lower_bound"] == {"name": "J*", "mean": pytest.approx(2.5),
                                  "reference": pytest.approx(2.8)}  # fmt: skip
    md = (out / "leaderboard.md").read_text()
    assert (
        "J/J_sa_best: over the clairvoyant semi-active best found (upper reference); over "
        "the active optimum J* (lower bound): mean 2.500, reference 2.800"
    ) in md


def test_bootstrap_intervals_do_not_depend_on_numpys_global_generator() -> None:
    """rliable's stratified bootstrap draws from numpy's global generator; the leaderboard's
    draws the same stream from its own seeded one: the same data give the same CI whatever
    the global generator holds, and it is left as it was."""
    from scipy import stats

    from training.sweep import bootstrap

    scores = np.array([[1.09], [1.10], [1.08], [1.12], [1.095]])
    intervals = []
    for seed in (1, 2):
        np.random.seed(seed)  # noqa: NPY002 (the global generator is the point)
        before = np.random.get_state()[1].copy()  # noqa: NPY002
        intervals.append(bootstrap.interval([scores], bootstrap.iqm_and_mean, 500))
        assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    np.testing.assert_array_equal(intervals[0], intervals[1])
    assert intervals[0][0, 0] <= stats.trim_mean(scores, 0.25, axis=None) <= intervals[0][1, 0]


def test_importing_the_env_package_stays_light() -> None:
    code = (
        "import sys, gym_suspension, training, training.protocol.tasks; "
        "heavy = {'ray', 'rliable', 'optuna', 'torch', 'matplotlib'} & set(sys.modules); "
        "assert not heavy, heavy"
    )
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True, timeout=120)


def test_a_trial_is_the_same_run_from_another_checkout_or_folder() -> None:
    from training.sweep.trial_process import same_run

    here = ["/a/python", "/a/train.py", "--seed", "1", "--out", "/a/sw/trials/x", "--no-progress"]
    there = ["/b/python", "/b/train.py", "--seed", "1", "--out", "/b/s/trials/x", "--no-progress"]
    assert same_run(here, there)
    assert not same_run(here, [*there[:3], "2", *there[4:]])
    assert not same_run(here, there[:-1])
    assert not same_run(None, there)
