"""The record of a hyperparameter search: ``search.json`` and ``search.md``.

Built from the trial folders (``trial.json``, the ``train.py`` run's ``report.json`` and
``learning_curve.json``) and Ray Tune's last result of each trial; see
:mod:`training.sweep.tune` for the layout.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from training.protocol.trial_files import RUN_NAME, TRIAL_FILE, TRIALS_DIR
from training.sweep.search_space import decode

SEARCH_FILE = "search.json"
SEARCH_MD = "search.md"
ORPHAN_WAIT_S = 300.0
"""How long to wait for the train.py of stopped trials to finish their final report."""


def _read(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def _running(pid: int | None, folder: Path) -> bool:
    if pid is None:
        return False
    try:
        return str(folder).encode() in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def wait_for_stopped_runs(trials_dir: Path, timeout: float = ORPHAN_WAIT_S) -> None:
    """Wait until the train.py runs of stopped trials exit (they write their report)."""
    deadline = time.monotonic() + timeout
    for folder in sorted(Path(trials_dir).glob("*")):
        for attempt in _read(folder / TRIAL_FILE).get("attempts", []):
            while _running(attempt.get("pid"), folder) and time.monotonic() < deadline:
                time.sleep(1.0)


def _row(folder: Path, spec: Any, tune_row: Any) -> dict[str, Any]:
    """The record's row of one trial folder (with Tune's result row, if any)."""
    state = _read(folder / TRIAL_FILE)
    run = folder / RUN_NAME
    curve = _learning_curve(folder)
    config = state.get("config") or (tune_row.config if tune_row is not None else {})
    overrides, norm_reward = decode(spec.algo, config) if config else ({}, None)
    report, source = _report(run)
    training = report.get("training", {})
    metrics = dict(tune_row.metrics) if tune_row is not None and tune_row.metrics else {}
    error = None if tune_row is None or tune_row.error is None else str(tune_row.error)
    steps = training.get("total_timesteps_trained") or (curve[-1]["timesteps"] if curve else 0)
    trained_all = report and not training.get("interrupted") and steps >= spec.max_steps
    if trained_all or (state.get("status") == "finished" and not training.get("interrupted")):
        stop = "completed"
    elif error is not None or state.get("status") == "failed":
        stop = "failed: " + (state.get("error") or (error or "").strip().splitlines()[-1])
    else:
        stop = f"stopped by ASHA at {curve[-1]['timesteps'] if curve else 0} steps"
    row: dict[str, Any] = {
        "trial_id": folder.name,
        "config": config,
        "hyperparams": overrides,
        "norm_reward": norm_reward,
        "stop": stop,
        "timesteps": int(steps),
        "validation": [[p["timesteps"], p["optimality_ratio"]] for p in curve],
        "last_validation_ratio": curve[-1]["optimality_ratio"] if curve else None,
        "best_validation_ratio": min(p["optimality_ratio"] for p in curve) if curve else None,
        "wall_time_s": metrics.get("time_total_s", state.get("seconds")),
        "command_line": state.get("command_line"),
        "started": (state.get("attempts") or [{}])[-1].get("started"),
        "test": None,
    }
    if report.get("controllers"):
        row["test"] = {**_test_scores(report, spec.task), "source": source}
    return row


def score_summary(scores: Mapping[str, Any]) -> dict[str, Any]:
    """A trial's test scores as a search record keeps them (from :func:`run_scores`)."""
    ref = scores["reference"]
    return {
        "optimality_ratio": scores["optimality_ratio"],
        "reference": ref["name"],
        "reference_ratio": ref["optimality_ratio"],
        "ratio_to_reference": scores["mean_cost"] / ref["mean_cost"],
        "normalised_score": scores["normalised_score"],
    }


def _learning_curve(folder: Path) -> list[dict[str, Any]]:
    """The run's validation points: its learning_curve.json, else its log's lines."""
    path = folder / RUN_NAME / "learning_curve.json"
    curve = json.loads(path.read_text()) if path.is_file() else []
    return curve or _curve_from_log(folder / "train.log")


def _report(run: Path) -> tuple[dict[str, Any], str]:
    """The run's report and where it came from."""
    report = _read(run / "report.json")
    if not report and (run / "reevaluation" / "report.json").is_file():
        # The run was killed before its report; its model.zip evaluated by --eval-only.
        return _read(run / "reevaluation" / "report.json"), (
            "reevaluation/report.json (train.py --eval-only: the run was killed before it reported)"
        )
    return report, "report.json"


def _test_scores(report: Mapping[str, Any], task: Any) -> dict[str, Any]:
    """The trial's scores on the task's test roads, against the task's reference."""
    from training.protocol.tasks import run_scores

    training = report.get("training", {})
    return {
        **score_summary(run_scores(report, task)),
        "interrupted": bool(training.get("interrupted")),
        "model_timesteps": training.get("model_timesteps"),
        "train_time_s": training.get("train_time_s"),
    }


_LINE = "validation at "


def _curve_from_log(log: Path) -> list[dict[str, Any]]:
    from training.sweep.trial_process import validation_metrics

    if not log.is_file():
        return []
    points = []
    for line in log.read_text().splitlines():
        if line.startswith("=== attempt"):
            points = []  # a new attempt starts afresh
        metrics = validation_metrics(line) if line.startswith(_LINE) else None
        if metrics is not None:
            points.append(
                {"timesteps": metrics["timesteps"], "optimality_ratio": metrics["validation_ratio"]}
            )
    return points


def _rank_key(row: Mapping[str, Any]) -> tuple:
    test = row["test"]
    full = row["stop"] == "completed"
    best = row["best_validation_ratio"]
    return (
        0 if full else 1,
        test["optimality_ratio"] if full and test else math.inf,
        best if best is not None else math.inf,
    )


def write_record(
    out: Path,
    spec: Any,
    tune_rows: Mapping[str, Any],
    *,
    seconds: float,
    time_budget_hit: bool = False,
) -> dict:
    """Write ``search.json`` and ``search.md`` of the search in ``out``; the document.

    With ``time_budget_hit`` the trial that ran last and did not complete is labelled as
    stopped by the search's time budget (not by ASHA).
    """
    out = Path(out)
    trials_dir = out / TRIALS_DIR
    wait_for_stopped_runs(trials_dir)
    folders = sorted(p for p in trials_dir.glob("*") if p.is_dir()) if trials_dir.is_dir() else []
    rows = [_row(f, spec, tune_rows.get(f.name)) for f in folders]
    if time_budget_hit:
        stopped = [(r["started"], r) for r in rows if r["stop"].startswith("stopped")]
        if stopped:
            last = max(stopped, key=lambda pair: pair[0] or "")[1]
            last["stop"] = f"stopped by the search's time budget at {last['timesteps']} steps"
    rows.sort(key=_rank_key)
    stored = _read(out / SEARCH_FILE)
    elapsed = (
        float(stored.get("search_time_s", 0.0)) + seconds if stored.get("trial_rows") else seconds
    )
    document = {
        **spec.to_json(),
        "metric": "validation J/J* (mean over the validation roads) for ASHA; ranking: "
        "test-road J/J* of the trials that trained the full budget",
        "search_time_s": elapsed,
        "trial_rows": rows,
        "best": rows[0] if rows else None,
    }
    (out / SEARCH_FILE).write_text(json.dumps(document, indent=2))
    (out / SEARCH_MD).write_text(markdown(document))
    return document


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}" if abs(value) >= 1e-3 else f"{value:.2e}"
    return str(value)


def markdown(document: Mapping[str, Any]) -> str:
    """``search.md``: the trials best first, then the best configuration."""
    task = document["task"]
    lines = [
        f"# Search: {document['algo'].upper()} on `{task['name']}`",
        "",
        f"{len(document['trial_rows'])} of {document['trials']} trials, up to "
        f"{document['max_steps']} steps each; Optuna TPE (seed {document['seed']}), ASHA on the "
        f"validation J/J* ({document['eval_episodes']} roads every {document['eval_freq']} "
        f"steps; grace {document['grace_steps']} steps, reduction {document['reduction']}); "
        f"search time {document['search_time_s'] / 60:.1f} min. Test J/J*: the run's final "
        f"comparison on {task['test_episodes']} test roads (of the model that scored best on "
        "validation); x ref: its cost over the reference's "
        f"(`{task['reference']}`).",
        "",
        "| rank | trial | stop | steps | best val J/J* | test J/J* | x ref | wall s | config |",
        "|---:|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for i, row in enumerate(document["trial_rows"], 1):
        test = row["test"] or {}
        config = ", ".join(f"{k}={_fmt(v, 3)}" for k, v in sorted(row["config"].items()))
        lines.append(
            f"| {i} | {row['trial_id']} | {row['stop']} | {row['timesteps']} | "
            f"{_fmt(row['best_validation_ratio'])} | {_fmt(test.get('optimality_ratio'))}"
            f"{'*' if test.get('source', '').startswith('reevaluation') else ''} | "
            f"{_fmt(test.get('ratio_to_reference'))} | {_fmt(row['wall_time_s'], 0)} | "
            f"{config} |"
        )
    if any(
        (r["test"] or {}).get("source", "").startswith("reevaluation")
        for r in document["trial_rows"]
    ):
        lines += [
            "",
            "\\* Ray killed this run's train.py before it wrote its report; its test J/J* comes "
            "from `train.py --eval-only` of the run's model.zip (the best on validation).",
        ]
    best = document.get("best")
    if best:
        lines += [
            "",
            "## Best configuration",
            "",
            f"Trial {best['trial_id']} ({best['stop']}): train.py "
            f"`--hyperparams '{json.dumps(best['hyperparams'], sort_keys=True)}'` "
            f"{'--norm-reward' if best['norm_reward'] else '--no-norm-reward'}",
        ]
        if best["test"]:
            t = best["test"]
            lines.append(
                f"\nTest J/J* {t['optimality_ratio']:.4f}; the reference `{t['reference']}` "
                f"{t['reference_ratio']:.4f}: {t['ratio_to_reference']:.4f} x its cost."
            )
    return "\n".join(lines) + "\n"
