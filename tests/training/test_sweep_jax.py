"""``sweep.py --backend jax``: a trial per (task, algo) that trains all its seeds at once.

One real sweep through the driver (2 seeds of PPO on 100 m roads, one rollout, one
``train.py --backend jax`` call), resumed once; the refusals need neither Ray nor training;
the leaderboard of an SB3 and a JAX sweep side by side uses synthetic trials.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from training.protocol.tasks import PASSIVE, SUITE, YARDSTICK, run_scores

# One rollout of the preset's 8 cars (16384 steps, a second of training), on short roads.
TINY = dataclasses.replace(
    SUITE["quarter-state"],
    name="tiny-state",
    total_timesteps=16384,
    env_kwargs={"road_length": 100, "n_harmonics": 50},
    test_episodes=2,
    eval_freq=16384,
    eval_episodes=1,
    description="test-only: quarter-state on short roads, one rollout",
)
TEST_SUITE = {TINY.name: TINY, "quarter-speed-bump": SUITE["quarter-speed-bump"]}
TRIAL = "tiny-state__ppo__all-seeds"
REPS = 300


@pytest.fixture(scope="module")
def jax_sweep(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """The tiny JAX sweep, run once (Ray started for it and stopped after the module)."""
    pytest.importorskip("rejax")
    pytest.importorskip("ray.tune")
    pytest.importorskip("rliable")
    import ray

    from training.sweep.driver import run_sweep

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    out = tmp_path_factory.mktemp("jax_sweep") / "out"
    options = {"tasks": ["tiny-state"], "algos": ["ppo"], "seeds": 2, "verbose": 0}
    first = run_sweep(out, backend="jax", bootstrap_reps=REPS, suite=TEST_SUITE, **options)
    yield first, options
    ray.shutdown()


def _trial(out: Path) -> dict[str, Any]:
    return json.loads((out / "trials" / TRIAL / "trial.json").read_text())


def test_one_trial_trains_both_seeds_and_the_leaderboard_reads_them(jax_sweep: Any) -> None:
    outcome, _ = jax_sweep
    out = outcome.out
    assert json.loads((out / "sweep.json").read_text())["backend"] == "jax"
    assert sorted(p.name for p in (out / "trials").iterdir()) == [TRIAL]
    state = _trial(out)
    assert state["status"] == "finished" and len(state["attempts"]) == 1
    command = state["command"]
    assert command[command.index("--backend") + 1] == "jax"
    assert command[command.index("--seeds") + 1] == "0-1" and "--seed" not in command
    assert sorted(state["results"]) == ["0", "1"]
    for seed in (0, 1):
        result = state["results"][str(seed)]
        report = json.loads((out / result["run_dir"] / "report.json").read_text())
        assert result["run_dir"] == f"trials/{TRIAL}/run__{seed}"
        assert report["training"]["backend"] == "jax" and report["training"]["seed"] == seed
        assert report["training"]["seeds_in_call"] == 2
        assert result["library"] == "rejax" and result["timesteps_trained"] == 16384
        agent = report["controllers"]["agent"]
        assert result["optimality_ratio"] == agent["optimality_ratio"]["mean"]
    assert [(r["trial"], r["seed"], r["status"]) for r in outcome.rows] == [
        (TRIAL, 0, "finished"), (TRIAL, 1, "finished")]  # fmt: skip
    board = json.loads((out / "leaderboard.json").read_text())
    (row,) = board["rows"]
    assert (row["label"], row["algo"], row["library"], row["seeds"]) == ("ppo (rejax)", "ppo",
                                                                          "rejax", 2)  # fmt: skip
    assert row["ci"] is not None  # two runs: a bootstrap CI
    assert "| tiny-state | ppo (rejax) | 2 | 16384 |" in (out / "leaderboard.md").read_text()


def test_a_finished_jax_trial_is_kept_on_resume(jax_sweep: Any) -> None:
    from training.sweep.driver import run_sweep

    outcome, options = jax_sweep
    out = outcome.out
    before = _trial(out)
    report = out / "trials" / TRIAL / "run__1" / "report.json"
    mtime = report.stat().st_mtime_ns
    with pytest.raises(ValueError, match=r"--backend 'jax' here, 'sb3' asked for"):
        run_sweep(out, backend="sb3", resume=True, suite=TEST_SUITE, **options)
    again = run_sweep(out, resume=True, bootstrap_reps=REPS, suite=TEST_SUITE, **options)
    assert again.resumed and again.spec.backend == "jax"  # the sweep's, without --backend
    assert _trial(out)["attempts"] == before["attempts"]  # not trained again
    assert report.stat().st_mtime_ns == mtime
    assert [r["status"] for r in again.rows] == ["finished", "finished"]


def test_a_task_the_jax_env_cannot_run_is_refused_before_ray(tmp_path: Path) -> None:
    pytest.importorskip("rejax")
    from training.protocol.trial_files import SweepError
    from training.sweep.driver import plan_sweep

    out = tmp_path / "out"
    refused = r"--backend jax: task 'quarter-speed-bump' with --algos ppo cannot run on it: "
    with pytest.raises(SweepError, match=refused + r".*road scenarios"):
        plan_sweep(out, tasks=["quarter-speed-bump"], algos=["ppo"], backend="jax")
    with pytest.raises(SweepError, match=r"--backend must be one of sb3, jax, got 'tf'"):
        plan_sweep(out, tasks=["tiny-state"], backend="tf", suite=TEST_SUITE)
    assert not out.exists()
    spec, resumes = plan_sweep(out, tasks=["tiny-state"], backend="jax", suite=TEST_SUITE)
    assert (spec.backend, spec.algos, resumes) == ("jax", ["ppo", "sac", "td3"], False)


def _report(agent: float, backend: str | None) -> dict[str, Any]:
    controllers = {"agent": agent, YARDSTICK: 0.1, PASSIVE: 0.3, "state_lqg": 0.15}
    training = {} if backend is None else {"backend": backend}
    return {"config": {"road_seeds": [1_000_000]}, "training": training, "controllers": {
        name: {"mean_cost": {"mean": cost}, "optimality_ratio": {"mean": cost / 0.1}}
        for name, cost in controllers.items()}}  # fmt: skip


def _synthetic(out: Path, backend: str, costs: list[float]) -> None:
    """A finished sweep of ppo on TINY: SB3 trials per seed, or one JAX trial of them all."""
    from training.protocol.trial_files import SPEC_FILE, SweepSpec, run_library

    spec = SweepSpec(tasks={TINY.name: TINY}, algos=["ppo"], seeds=[0, 1], backend=backend)
    out.mkdir(parents=True)
    (out / SPEC_FILE).write_text(json.dumps(spec.to_json()))
    reports = [_report(c, None if backend == "sb3" else backend) for c in costs]
    results = [{**run_scores(r, TINY), "library": run_library(r)} for r in reports]
    if backend == "sb3":  # trials from before --backend: no library recorded
        for seed, result in enumerate(results):
            del result["library"]
            (out / "trials" / f"tiny-state__ppo__seed{seed}").mkdir(parents=True)
            state = {"status": "finished", "attempts": [{}], "result": result}
            (out / "trials" / f"tiny-state__ppo__seed{seed}" / "trial.json").write_text(
                json.dumps(state)
            )
        return
    (out / "trials" / TRIAL).mkdir(parents=True)
    by_seed = {str(seed): result for seed, result in enumerate(results)}
    state = {"status": "finished", "attempts": [{}], "results": by_seed}
    (out / "trials" / TRIAL / "trial.json").write_text(json.dumps(state))


def test_an_sb3_and_a_jax_sweep_of_one_algorithm_are_a_row_each(tmp_path: Path) -> None:
    pytest.importorskip("rliable")
    from training.sweep.leaderboard import write_leaderboard

    _synthetic(tmp_path / "board" / "sb3", "sb3", [0.2, 0.2])
    _synthetic(tmp_path / "board" / "jax", "jax", [0.25, 0.25])
    board = write_leaderboard(tmp_path / "board", reps=REPS)
    assert [(r["label"], r["seeds"], r["iqm"]) for r in board["rows"]] == [
        ("ppo (sb3)", 2, pytest.approx(2.0)), ("ppo (rejax)", 2, pytest.approx(2.5))]  # fmt: skip
    assert board["sweep"]["backend"] == "jax+sb3"
    pairs = {(p["x"], p["y"]): p["p"] for p in board["probability_of_improvement"]["pairs"]}
    assert pairs == {("ppo (sb3)", "ppo (rejax)"): 1.0, ("ppo (rejax)", "ppo (sb3)"): 0.0}
    md = (tmp_path / "board" / "leaderboard.md").read_text()
    assert "| tiny-state | ppo (sb3) | 2 |" in md and "| tiny-state | ppo (rejax) | 2 |" in md
