"""``python tune.py``: the search spaces, a tiny Optuna + ASHA search on Ray, bad input.

The search here is tiny: 2 TD3 trials of 1024 steps of 2 cars on 100 m roads with one
validation road every 256 steps and one test road (a few seconds per train.py run), on a
local Ray instance with 2 CPUs and one trial at a time. The tests of bad input and of the
spaces start no Ray.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import pytest

from training.protocol.tasks import SUITE

REPO = Path(__file__).resolve().parents[2]
TINY = dataclasses.replace(
    SUITE["quarter-state"],
    name="tiny-state",
    env_kwargs={"road_length": 100, "n_harmonics": 50},
    test_episodes=1,
    n_envs=2,
    description="test-only: quarter-state on short roads",
)
TEST_SUITE = {TINY.name: TINY}


def _cli() -> Any:
    import importlib.util

    if "tune_script" not in sys.modules:
        spec = importlib.util.spec_from_file_location("tune_script", REPO / "tune.py")
        assert spec and spec.loader
        module = importlib.util.module_from_spec(spec)
        sys.modules["tune_script"] = module
        spec.loader.exec_module(module)
    return sys.modules["tune_script"]


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_every_point_of_a_space_is_an_accepted_hyperparams_json(algo: str) -> None:
    """Each choice (and the bounds) decodes to --hyperparams that train.py accepts."""
    from training.run.presets import PRESETS, merge_hyperparams, parse_hyperparams
    from training.sweep.search_space import SEARCH_SPACES, decode, preset_point

    space = SEARCH_SPACES[algo]
    base = preset_point(algo)
    assert set(base) == set(space)
    points = [base]
    for name, (_kind, values) in space.items():
        for value in values:
            points.append({**base, name: value})
    for point in points:
        overrides, norm_reward = decode(algo, point)
        assert isinstance(norm_reward, bool)
        assert parse_hyperparams(json.dumps(overrides), algo) == overrides
        merged = merge_hyperparams(PRESETS[f"{algo}-state"]["hyperparams"], overrides)
        freq, steps = (int(v) for v in str(point["update"]).split("/"))
        assert (merged["train_freq"], merged["gradient_steps"]) == (freq, steps)
        assert steps <= freq  # at most 1 gradient step per 4 transitions of 4 cars
    # The preset point is the preset from before the searches (results/tuning/).
    overrides, norm_reward = decode(algo, base)
    assert norm_reward is False
    assert (overrides["learning_rate"], overrides["train_freq"], overrides["gradient_steps"]) == (
        3e-4,
        8,
        8,
    )
    assert overrides["policy_kwargs"]["net_arch"] == [64, 64]


def test_decode_refuses_a_point_of_another_space() -> None:
    from training.sweep.search_space import decode, preset_point

    with pytest.raises(ValueError, match=r"missing \['action_noise_std'"):
        decode("td3", preset_point("sac"))


def test_bad_input_is_refused_with_what_exists(tmp_path: Path) -> None:
    from training.protocol.trial_files import SweepError
    from training.sweep.tune import plan_search

    with pytest.raises(SweepError, match=r"--task: unknown task 'nope'.*quarter-state"):
        plan_search(tmp_path / "a", task="nope", algo="sac", trials=2)
    with pytest.raises(SweepError, match=r"--algo: no search space for 'ppo'.*sac, td3"):
        plan_search(tmp_path / "a", task="quarter-state", algo="ppo", trials=2)
    for trials in (0, -1, True, 1.5):
        with pytest.raises(SweepError, match=r"--trials must be an integer >= 1"):
            plan_search(tmp_path / "a", task="quarter-state", algo="sac", trials=trials)
    with pytest.raises(SweepError, match=r"--grace-steps 500000 exceeds --max-steps 300000"):
        plan_search(tmp_path / "a", task="quarter-state", algo="sac", trials=2, grace_steps=500_000)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match=r"not empty and holds no search.json"):
        plan_search(foreign, task="quarter-state", algo="sac", trials=2)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]
    with pytest.raises(SweepError, match=r"--resume: .* holds no search"):
        plan_search(tmp_path / "new", task="quarter-state", algo="sac", trials=2, resume=True)
    # A folder with another search: refused, whatever the options.
    spec, resuming = plan_search(tmp_path / "s", task="quarter-state", algo="sac", trials=2)
    assert not resuming and spec.max_steps == SUITE["quarter-state"].budget("sac") == 300_000
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "search.json").write_text(json.dumps(spec.to_json()))
    with pytest.raises(SweepError, match=r"holds a different search \(it differs in algo"):
        plan_search(tmp_path / "s", task="quarter-state", algo="td3", trials=2)
    with pytest.raises(SweepError, match=r"differs in trials"):
        plan_search(tmp_path / "s", task="quarter-state", algo="sac", trials=3, resume=True)
    with pytest.raises(SweepError, match=r"pass --resume"):
        plan_search(tmp_path / "s", task="quarter-state", algo="sac", trials=2)
    _, resuming = plan_search(
        tmp_path / "s", task="quarter-state", algo="sac", trials=2, resume=True
    )
    assert resuming


def test_cli_errors_name_the_option(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    cli = _cli()
    assert cli.main(["--task", "quarter-state", "--algo", "sac", "--trials", "0",
                     "--out", str(tmp_path / "x")]) == 2  # fmt: skip
    assert "tune.py: error: --trials must be an integer >= 1, got 0" in capsys.readouterr().err
    assert cli.main(["--task", "quarter-nope", "--algo", "td3", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown task 'quarter-nope'" in err and "quarter-preview" in err
    assert not (tmp_path / "x").exists()


def test_tiny_search_records_every_trial(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """2 trials on a local Ray: the preset, then TPE; ASHA on the validation J/J*."""
    pytest.importorskip("ray.tune")
    pytest.importorskip("optuna")
    import ray

    from training.sweep.tune import run_search

    out = tmp_path / "search"
    monkeypatch.setenv("RAY_kill_child_processes_on_worker_exit", "false")  # as tune.py
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        doc = run_search(
            out, task="tiny-state", algo="td3", trials=2, max_steps=1024, grace_steps=512,
            eval_freq=256, eval_episodes=1, verbose=0, suite=TEST_SUITE,
        )  # fmt: skip
    finally:
        ray.shutdown()
    stored = json.loads((out / "search.json").read_text())
    assert stored == json.loads(json.dumps(doc))
    rows = doc["trial_rows"]
    assert len(rows) == 2
    assert doc["space"]["update"]["choices"] == ["4/4", "8/8", "16/16", "8/4", "16/8"]
    from training.sweep.search_space import preset_point

    assert preset_point("td3") in [r["config"] for r in rows]
    for row in rows:
        folder = out / "trials" / row["trial_id"]
        report = json.loads((folder / "run" / "report.json").read_text())
        training = report["training"]
        # The trial ran exactly the sampled hyperparameters, over the preset.
        assert training["hyperparams_overrides"] == row["hyperparams"]
        assert training["norm_reward"] == row["norm_reward"]
        assert row["command_line"].count("--hyperparams") == 1
        assert row["validation"] and row["validation"][0][0] >= 256
        assert row["best_validation_ratio"] == min(v for _, v in row["validation"])
        assert row["test"]["reference"] == "state_lqg"
        assert row["test"]["ratio_to_reference"] == pytest.approx(
            report["controllers"]["agent"]["mean_cost"]["mean"]
            / report["controllers"]["state_lqg"]["mean_cost"]["mean"]
        )
        if row["stop"] == "completed":
            assert row["timesteps"] >= 1024 and not training["interrupted"]
        else:  # stopped by ASHA at the first rung: SIGTERM, then train.py's own report
            assert row["stop"].startswith("stopped by ASHA at ")
            # (unless train.py had trained its last steps before the signal came)
            assert training["interrupted"] == (row["timesteps"] < 1024)
    completed = [r for r in rows if r["stop"] == "completed"]
    assert doc["best"] == rows[0] and rows[0] in completed
    assert [r["test"]["optimality_ratio"] for r in completed] == sorted(
        r["test"]["optimality_ratio"] for r in completed
    )
    md = (out / "search.md").read_text()
    assert md.count("\n| ") == 1 + 2 and "## Best configuration" in md
    assert json.dumps(rows[0]["hyperparams"], sort_keys=True) in md
    # The same search again without --resume is refused; the record stays.
    from training.protocol.trial_files import SweepError

    with pytest.raises(SweepError, match="pass --resume"):
        run_search(out, task="tiny-state", algo="td3", trials=2, max_steps=1024,
                   grace_steps=512, eval_freq=256, eval_episodes=1, suite=TEST_SUITE)  # fmt: skip
    assert json.loads((out / "search.json").read_text()) == stored
