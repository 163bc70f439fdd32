"""``python -m baselines.evaluate``: the end-to-end report and its function API."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.evaluation.cli import main
from baselines.evaluation.common import EVAL_SEED_BASE
from baselines.evaluation.controllers import CAUSAL, quarter_controllers
from baselines.evaluation.metrics import METRICS
from baselines.evaluation.quarter import run_evaluation
from baselines.evaluation.report import quarter_markdown_table, write_quarter_report

REPO = Path(__file__).resolve().parents[2]
FIGURES = (
    "fig2_road",
    "fig3_body_acc",
    "fig4_susp_defl",
    "fig5_tire_defl",
    "fig6_force",
    "psd_body_acc",
    "robustness_ms",
)
STATS = {"mean", "std", "min", "max"}
SUBSET = ("passive", "lqr", "clairvoyant")


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "baselines.evaluate", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    """Every baseline, 2 episodes, figures with the quick robustness sweep (~20 s)."""
    out = tmp_path_factory.mktemp("evaluate")
    proc = _run("--episodes", "2", "--quick", "--no-progress", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out, proc


def _check_schema(document: dict[str, Any], names: Any) -> None:
    assert {"config", "controllers"} <= set(document)
    assert set(document["controllers"]) == set(names)
    for name, metrics in document["controllers"].items():
        assert set(metrics) == set(METRICS), name
        for metric, stats in metrics.items():
            assert set(stats) == STATS, (name, metric)
            assert all(isinstance(v, float) for v in stats.values()), (name, metric)
            assert stats["min"] <= stats["mean"] <= stats["max"], (name, metric)
            assert stats["std"] >= 0.0


def test_cli_writes_every_artefact(cli_run: tuple[Path, Any]) -> None:
    out, proc = cli_run
    assert (out / "metrics.json").is_file()
    assert (out / "metrics.md").is_file()
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.is_file(), name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "metrics.json" in proc.stdout
    document = json.loads((out / "metrics.json").read_text())
    assert set(document["figures"]) == set(FIGURES)


def test_cli_json_schema_and_optimality(cli_run: tuple[Path, Any]) -> None:
    out, _ = cli_run
    document = json.loads((out / "metrics.json").read_text())
    _check_schema(document, quarter_controllers())
    config = document["config"]
    assert config["road_seeds"] == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    assert config["road_standard"] == "paper" and config["road_class"] == "D"
    assert config["episode_steps"] == 2000
    c = document["controllers"]
    causal = {name: c[name]["mean_cost"]["mean"] for name in CAUSAL}
    assert min(causal, key=causal.get) == "optimal_alpha0"
    assert c["clairvoyant"]["optimality_ratio"]["mean"] == pytest.approx(1.0, abs=1e-9)
    assert c["clairvoyant"]["optimality_ratio"]["max"] == pytest.approx(1.0, abs=1e-9)
    for name, metrics in c.items():
        assert metrics["optimality_ratio"]["min"] >= 1.0 - 1e-9, name
    markdown = (out / "metrics.md").read_text()
    for name in quarter_controllers():
        assert f"| {name} |" in markdown


def test_function_api_on_a_subset(tmp_path: Path, cli_run: tuple[Path, Any]) -> None:
    available = quarter_controllers()
    controllers = {name: available[name] for name in SUBSET}
    document = run_evaluation(controllers, {}, episodes=1, progress=False)
    _check_schema(document, SUBSET)
    assert document["config"]["road_seeds"] == [EVAL_SEED_BASE]
    for metrics in document["controllers"].values():
        assert metrics["mean_cost"]["std"] == 0.0  # one episode
    # Same seeds, another process: the first road of the CLI run gives the same numbers.
    cli = json.loads((cli_run[0] / "metrics.json").read_text())["controllers"]
    for name in SUBSET:
        ours = document["controllers"][name]["mean_cost"]["mean"]
        assert ours in (cli[name]["mean_cost"]["min"], cli[name]["mean_cost"]["max"]), name

    out = write_quarter_report(document, tmp_path / "report", stem="subset")
    assert out == tmp_path / "report"
    written = json.loads((out / "subset.json").read_text())
    assert written["controllers"] == document["controllers"]
    text = (out / "subset.md").read_text()
    table = quarter_markdown_table(document)
    assert table in text
    for name in SUBSET:
        assert name in table
    # Rows sorted from the worst to the best mean cost.
    rows = [line.split("|")[1].strip() for line in table.splitlines()[2:]]
    assert rows == ["passive", "lqr", "clairvoyant"]


def test_run_evaluation_ignores_obs_mode_and_keeps_trajectories() -> None:
    controllers = {"lqr": quarter_controllers()["lqr"]}
    document = run_evaluation(
        controllers,
        {"obs_mode": "full", "road_class": "C"},
        episodes=1,
        progress=False,
        keep_trajectories=True,
    )
    assert document["config"]["road_class"] == "C"
    (traj,) = document["_trajectories"]["lqr"]
    assert traj.states.shape == (2000, 4)


@pytest.mark.parametrize("episodes", [0, -1, True, 1.5])
def test_run_evaluation_rejects_bad_episode_counts(episodes: Any) -> None:
    with pytest.raises(ValueError, match="episodes"):
        run_evaluation({"lqr": quarter_controllers()["lqr"]}, episodes=episodes, progress=False)


def test_run_evaluation_rejects_no_controllers() -> None:
    with pytest.raises(ValueError, match="controllers"):
        run_evaluation({}, episodes=1, progress=False)


@pytest.mark.parametrize(
    ("env_kwargs", "error", "match"),
    [
        ({"road_class": "Z"}, ValueError, "road_class"),
        ({"speed": -3.0}, ValueError, "speed"),
        ({"warp": 9}, TypeError, "warp"),
    ],
)
def test_run_evaluation_rejects_bad_env_options(
    env_kwargs: dict[str, Any], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        run_evaluation({"lqr": quarter_controllers()["lqr"]}, env_kwargs, progress=False)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--controllers", "lqr", "nonsense"], r"unknown controller\(s\) \['nonsense'\]"),
        (["--episodes", "0"], "--episodes must be >= 1"),
        (["--road-class", "Z"], "invalid environment option.*road_class"),
        (["--speed", "-5"], "invalid environment option.*speed"),
        (["--dt", "0.5"], "invalid environment option.*dt"),
        (["--road", "hump(at=3)"], "invalid environment option.*road must be a Scenario"),
        (["--road", "bump()"], "QuarterCar-v0 does not take road=.*QuarterCar-v1"),
        (["--road", "bump()", "--env", "road=pothole()"], "give the road once: --road"),
    ],
)
def test_main_rejects_bad_arguments(argv: list[str], match: str, tmp_path: Path) -> None:
    out = tmp_path / "never"
    with pytest.raises(SystemExit, match=match):
        main([*argv, "--out", str(out), "--no-progress", "--no-figures"])
    assert not out.exists()


def test_road_option_is_the_env_road_keyword() -> None:
    """``--road SPEC`` is ``--env road=SPEC``, and runs the family's evaluation."""
    from baselines.evaluation.cli import build_parser, family_env_items, uses_vehicle_evaluation

    spec = "iso8608:C+bump(height=0.08,length=0.5,at=50)"
    parser = build_parser()
    by_road = parser.parse_args(["--road", spec, "--env", "cost_weighting=iso2631"])
    by_env = parser.parse_args(["--env", f"road={spec}", "cost_weighting=iso2631"])
    expected = {"road": spec, "cost_weighting": "iso2631"}
    assert family_env_items(by_road) == family_env_items(by_env) == expected
    assert uses_vehicle_evaluation(by_road) and not uses_vehicle_evaluation(parser.parse_args([]))
    assert family_env_items(parser.parse_args([])) == {}


def test_cli_bad_arguments_exit_nonzero_with_a_message(tmp_path: Path) -> None:
    out = tmp_path / "never"
    proc = _run("--controllers", "warp_drive", "--out", str(out), timeout=60)
    assert proc.returncode != 0
    assert "unknown controller" in proc.stderr and "warp_drive" in proc.stderr
    proc = _run("--road-standard", "moon", "--out", str(out), timeout=60)
    assert proc.returncode == 2 and "moon" in proc.stderr
    assert not out.exists()


def test_theorem1_report_flags_existence_and_the_finite_horizon_limit() -> None:
    from baselines.evaluation.quarter import theorem1_report
    from gym_suspension.envs.quarter_config import make_quarter_config

    report = theorem1_report(make_quarter_config({}), alphas=(0.0, 1.0, 3.0))
    for key, entry in report.items():
        alpha = float(key.split("=")[1])
        assert entry["exists"] is True
        # The limit holds exactly when the slowest closed-loop pole is faster than 2 alpha.
        assert entry["finite_horizon_limit"] == (entry["max_real_closed_loop_pole"] < -2 * alpha)
    assert report["alpha=0"]["finite_horizon_limit"] and report["alpha=1"]["finite_horizon_limit"]
    assert report["alpha=0"]["max_real_closed_loop_pole"] < 0


# ----- --paper: the paper's Section 4 (what `make paper` runs) ---------------------------


def _make_paper_args() -> list[str]:
    """The arguments the Makefile's ``paper`` target passes to baselines.evaluate."""
    recipe = (REPO / "Makefile").read_text().split("\npaper:", 1)[1].splitlines()[1]
    args = recipe.split("-m baselines.evaluate", 1)[1].split()
    return [a for a in args if a != "$(ARGS)"]


def test_make_paper_arguments_parse() -> None:
    from baselines.evaluation.cli import parse_args

    args = parse_args(_make_paper_args())
    assert args.paper is True
    assert args.out == "results/paper"


def test_cli_paper_writes_the_section4_outputs(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    argv = [a if a != "results/paper" else str(out) for a in _make_paper_args()]
    # The cheap run: one road, the coarse robustness sweep (about 10 s).
    proc = _run(*argv, "--episodes", "1", "--quick", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    from baselines.evaluation.paper import PAPER_SET, PAPER_SETTING

    for name in ("metrics.json", "metrics.md", "paper.md"):
        assert (out / name).is_file(), name
    for name in FIGURES:
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    document = json.loads((out / "metrics.json").read_text())
    assert document["mode"] == "paper"
    config = document["config"]
    assert {k: config[k] for k in PAPER_SETTING} == PAPER_SETTING
    assert (config["road_length"], config["n_harmonics"]) == (400.0, 200)
    assert config["road_seeds"] == [EVAL_SEED_BASE]
    assert set(document["controllers"]) == set(quarter_controllers())
    assert set(document["figures"]) == set(FIGURES)
    assert set(document["theorem1"]) == {"alpha=0", "alpha=1"}
    assert document["robustness"]["ms_factor"] == [0.8, 1.0, 1.4]  # --quick
    paper = (out / "paper.md").read_text()
    c = document["controllers"]
    for name in PAPER_SET:
        row = next(line for line in paper.splitlines() if f"| `{name}` |" in line)
        assert f"| {c[name]['rms_body_acc']['mean']:.3f} |" in row, row
    assert "## Theorem 1" in paper and "alpha=1: stationary feedforward exists: True" in paper
    assert "## Robustness" in paper
    for name in FIGURES:
        assert f"`{name}.png`" in paper
    assert "paper.md" in proc.stdout


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--speed", "30"], r"--paper .*--speed must be 20\.0 .*got 30\.0"),
        (["--road-class", "C"], r"--road-class must be 'D' .*got 'C'"),
        (["--road-standard", "iso8608"], r"--road-standard must be 'paper' .*got 'iso8608'"),
        (["--dt", "0.02"], r"--dt must be 0\.01 .*got 0\.02"),
        (["--controllers", "lqr"], r"--paper evaluates every baseline.*\['lqr'\]"),
        (["--no-figures"], r"--paper writes the paper's figures"),
    ],
)
def test_main_paper_refuses_options_that_change_the_setting(
    argv: list[str], match: str, tmp_path: Path
) -> None:
    out = tmp_path / "never"
    with pytest.raises(SystemExit, match=match):
        main(["--paper", *argv, "--out", str(out), "--no-progress"])
    assert not out.exists()


def test_cli_help_shows_every_default() -> None:
    proc = _run("--help", timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())  # argparse wraps long help lines
    for shown in (
        "--out OUT output folder (the family's evaluation: results/evaluate_<vehicle>) "
        "(default: results/evaluate)",
        "paired roads per controller (default: 10)",
        "(default: paper)",
        "grade/class letter (default: D)",
        "driving speed (m/s) (default: 20.0)",
        "time step (s) (default: 0.01)",
        "(default: all)",
        "(default: none)",
        "tables only (default: False)",
    ):
        assert shown in text, shown
    from baselines.evaluation.cli import build_parser

    options = [a for a in build_parser()._actions if a.dest != "help"]
    assert text.count("(default: ") == len(options)


# ----- tyre lift-off: the env's rule, counted as the env flags it ------------------------


def test_rollout_counts_the_liftoffs_the_env_flags() -> None:
    import gymnasium as gym
    import numpy as np

    from baselines.evaluation.metrics import quarter_episode_metrics, quarter_tire_force
    from baselines.evaluation.rollout import rollout
    from baselines.policies import PassivePolicy
    from gym_suspension import ENV_ID, comfort

    # A very rough road at speed: the passive wheel leaves the road on about a third of
    # the 200 steps.
    kwargs = {"road_standard": "iso8608", "road_class": "G", "speed": 30.0, "road_length": 60.0}
    seed = 7
    env = gym.make(ENV_ID, **kwargs, obs_mode="state")
    flags = []
    env.reset(seed=seed, options={"road_seed": seed})
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        flags.append(info["tire_liftoff"])
        if terminated or truncated:
            break
    flags = np.array(flags)
    assert 0 < flags.sum() < flags.size

    traj = rollout(env, PassivePolicy(env.unwrapped.config), seed)
    metrics = quarter_episode_metrics(traj, env)
    tyre = quarter_tire_force(traj, env)
    assert metrics["liftoff_steps"] == flags.sum()
    np.testing.assert_array_equal(traj.tire_liftoff, flags)
    # The tyre force of the trajectory is the env's (lift-off above the static load);
    # the opposite sign would count other steps.
    load = env.unwrapped.episode_params.static_tire_load
    np.testing.assert_array_equal(tyre > load, flags)
    assert np.sum(-tyre > load) != flags.sum()
    assert metrics["rms_tire_load_ratio"] == pytest.approx(
        float(comfort.rms(tyre / load)), rel=1e-15
    )
    env.close()


def test_family_comfort_table_is_iso_2631s_total_value_and_annex_c_band() -> None:
    """Each controller's a_v is the root-sum-of-squares of its Wk heave and We pitch RMS
    with the seat factors (1 and 0.40 m/rad), its reaction Annex C's for that a_v; the
    main table keeps its columns, and the pitch-free quarter car gets no pitch column."""
    from baselines.evaluation.controllers import baseline_controllers
    from baselines.evaluation.report import comfort_markdown_table, markdown_table
    from baselines.evaluation.vehicles import run_evaluation as vehicle_evaluation
    from gym_suspension.comfort import comfort_reaction

    laws = {k: v for k, v in baseline_controllers().items() if k in ("passive", "lqr")}
    document = vehicle_evaluation(
        "gym_suspension/HalfCar-v0", laws, {"road_length": 40.0}, episodes=1
    )
    table = comfort_markdown_table(document)
    for m in document["controllers"].values():
        wk, we = m["wk_rms_heave_acc"]["mean"], m["we_rms_pitch_acc"]["mean"]
        assert m["total_value"]["mean"] == pytest.approx(np.hypot(wk, 0.40 * we), rel=1e-12)
        assert " / ".join(comfort_reaction(m["total_value"]["mean"])) in table
        assert m["vdv_heave"]["mean"] > wk  # VDV over 2 s of a ~stationary signal
    assert "a_v (m/s²)" in table and "a_v" not in markdown_table(document)
    quarter = vehicle_evaluation(
        "gym_suspension/QuarterCar-v1", laws, {"road_length": 40.0}, episodes=1
    )
    assert "We RMS pitch" not in comfort_markdown_table(quarter)
