"""The metrics documents as files: ``metrics.json`` and the Markdown of ``metrics.md``.

Both evaluations print the same table (a row per controller, worst first, mean ± standard
deviation of the ratios over the episodes, the columns of
:data:`baselines.evaluation.metrics.COLUMNS`) above notes saying what the ratios are over.
Every vehicle's table is :func:`markdown_table` (:func:`write_report` its files), the
QuarterCar-v0 table :func:`quarter_markdown_table` (:func:`write_quarter_report`); every
vehicle's ``metrics.md`` adds, below it, the transients of an event road, the ISO 2631-1
comfort table (:func:`comfort_markdown_table`) and the paper's Section 4 on the vehicle
when it ran (:mod:`baselines.evaluation.paper`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluation.common import markdown_header, markdown_row, public
from baselines.evaluation.metrics import COMFORT_METRICS, METRICS, SPREAD_SHOWN, metric_columns
from baselines.evaluation.paper import section4_markdown, write_paper_report
from baselines.evaluation.transients import BODY_PEAKS, TRANSIENT_TAIL, scenario_label
from gym_suspension.comfort import comfort_reaction

Column = tuple[str, str, str, float]
"""``(metric, title, format, scale)``."""


def jsonable(value: Any) -> Any:
    """``json.dumps``'s ``default``: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot serialise {type(value).__name__}")


def json_safe(value: Any) -> Any:
    """``value`` with every NaN or infinite float (a settling time that never came, say) as
    None, in dicts, lists and tuples at any depth: JSON has no NaN (``null`` instead)."""
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        return json_safe(value.tolist())
    return value


def json_text(document: Mapping[str, Any], default: Any = jsonable) -> str:
    """``document`` as strict JSON text (no NaN: :func:`json_safe`), indented."""
    return json.dumps(json_safe(document), indent=2, default=default, allow_nan=False)


def write_json(document: Mapping[str, Any], path: Path) -> None:
    """The public part of ``document`` (:func:`baselines.evaluation.common.public`) as JSON
    (no NaN: a value that does not exist is null)."""
    path.write_text(json_text(public(document)))


NOT_A_NUMBER = {"settling_time": "never"}
"""How a table shows a metric whose value is NaN (others: "—")."""


def cell(key: str, value: float, fmt: str) -> str:
    """A table cell of metric ``key``: ``fmt`` of ``value``, or :data:`NOT_A_NUMBER`'s
    word where it is NaN (a settling time that never came)."""
    return NOT_A_NUMBER.get(key, "—") if math.isnan(value) else fmt.format(value)


def metrics_table(
    controllers: Mapping[str, Mapping[str, Mapping[str, float]]],
    columns: Sequence[Column],
    extra: tuple[str, Mapping[str, float | str]] | None = None,
) -> str:
    """A Markdown table of ``controllers`` (highest mean cost first) in ``columns``; with
    ``extra = (title, {name: value})`` a last column of those values (numbers to four
    decimals, text as it is, "–" where none)."""
    header = ["controller", *[title for _, title, _, _ in columns]]
    lines = markdown_header(header if extra is None else [*header, extra[0]])
    rows = sorted(controllers.items(), key=lambda item: -item[1]["mean_cost"]["mean"])
    for name, metrics in rows:
        cells = [name]
        for key, _, fmt, factor in columns:
            text = cell(key, metrics[key]["mean"] * factor, fmt)
            if key in SPREAD_SHOWN and metrics[key]["std"] > 0:
                text += " ± " + fmt.format(metrics[key]["std"] * factor)
            cells.append(text)
        if extra is not None:
            value = extra[1].get(name)
            cells.append(
                "–" if value is None else value if isinstance(value, str) else f"{value:.4f}"
            )
        lines.append(markdown_row(cells))
    return "\n".join(lines)


def legend(document: Mapping[str, Any]) -> str:
    """One line per controller: its name and what it is (``document["labels"]``)."""
    return "\n".join(f"- `{k}`: {v}" for k, v in document.get("labels", {}).items())


def solve_times_ms(document: Mapping[str, Any]) -> str:
    """The range of the J*_c solve times over the roads, ``"12-30"`` (ms)."""
    solve = document["constrained_optimum"]["solve_time_s"].values()
    return f"{1e3 * min(solve):.0f}-{1e3 * max(solve):.0f}"


# ----- the quarter car's own evaluation ----------------------------------------------------
def quarter_markdown_table(document: Mapping[str, Any]) -> str:
    """The controllers' metrics (mean ± std over episodes) as a Markdown table.

    With a binding force limit (``constrained_ratio`` in the metrics) a J/J*_c column
    follows J/J*.
    """
    names = list(METRICS)
    if "constrained_ratio" in next(iter(document["controllers"].values())):
        names.insert(2, "constrained_ratio")
    return metrics_table(document["controllers"], metric_columns(names))


def write_quarter_report(
    document: Mapping[str, Any], out_dir: str | Path, stem: str = "metrics"
) -> Path:
    """Write ``<stem>.json`` and ``<stem>.md`` to ``out_dir``; returns the folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(document, out / f"{stem}.json")
    cfg = document["config"]
    title = (
        f"# Controllers on {cfg['road_standard']} class {cfg['road_class']} roads, "
        f"{cfg['speed']} m/s, {len(cfg['road_seeds'])} paired episodes\n\n"
    )
    labels = legend(document)
    for key, t1 in document.get("theorem1", {}).items():
        labels += (
            f"\n\nTheorem 1 at {key}: stationary feedforward exists: {t1['exists']}; "
            f"limit of the finite-horizon solution (Re eig(A - S P1) = "
            f"{t1['max_real_closed_loop_pole']:.3f} < -2 alpha): {t1['finite_horizon_limit']}."
        )
    notes = (
        "\n\nMean ± standard deviation over episodes where shown; J/J* is the episode's "
        "mean cost over the clairvoyant optimum of the same road (>= 1 for every "
        "controller; the clairvoyant oracle reaches 1).\n\n"
    )
    if "constrained_optimum" in document:
        notes += (
            f"max_force = {cfg['max_force']:g} N binds: J/J*_c is the mean cost over the "
            "constrained clairvoyant optimum J*_c of the same road (the minimum within the "
            f"limit; one QP per road, PIQP, {solve_times_ms(document)} ms). "
            "Every controller's forces are clipped to the limit by the env; the clairvoyant "
            "oracle replays J*_c (J/J*_c = 1).\n\n"
        )
    (out / f"{stem}.md").write_text(
        title + quarter_markdown_table(document) + notes + labels + "\n"
    )
    return out


# ----- the family's evaluation -------------------------------------------------------------
def markdown_table(document: Mapping[str, Any]) -> str:
    """Every controller's metrics (mean ± std over episodes) and stationary cost as a
    Markdown table; on a nonlinear vehicle the ratios say they are over a linear reference."""
    controllers = document["controllers"]
    apart = (*TRANSIENT_METRICS, *COMFORT_METRICS)  # the transient and comfort tables' own
    shown = [k for k in next(iter(controllers.values())) if k not in apart]
    columns = metric_columns(shown)
    if "nonlinear" in document:  # the linear optimum is no bound of a nonlinear vehicle
        retitle = {"optimality_ratio": "J/J* (linear reference)",
                   "constrained_ratio": "J/J*_c (linear reference)"}  # fmt: skip
        columns = [(k, retitle.get(k, t), f, x) for k, t, f, x in columns]
    stationary = ("stationary cost", document.get("stationary_cost", {}))
    return metrics_table(controllers, columns, stationary)


TRANSIENT_METRICS = (*BODY_PEAKS.values(), *TRANSIENT_TAIL)
"""Every transient metric: :func:`transient_markdown_table`'s, not :func:`markdown_table`'s."""


def transient_markdown_table(document: Mapping[str, Any]) -> str:
    """The transient metrics of an event road (mean over the episodes, highest mean cost
    first) as a Markdown table, its events' span and the settling rule under it; "" for a
    document without ``"transients"``."""
    if "transients" not in document:
        return ""
    controllers = document["controllers"]
    names = [k for k in next(iter(controllers.values())) if k in TRANSIENT_METRICS]
    table = metrics_table(controllers, metric_columns(["mean_cost", *names]))
    info = document["transients"]
    start, end = info["event_span_s"]
    return (
        f"{table}\n\nEvents {scenario_label(info)} from {start:.2f} s to {end:.2f} s "
        f"(front contact on to rearmost contact off). Peak |acceleration| and the Wk-weighted "
        f"VDV of the heave acceleration over the episode; settling time: "
        f"{info['settling_rule']}; peak travel: the largest max |suspension deflection| over "
        f"the stations / rattle space {1e3 * info['rattle_space']:.0f} mm; wheel airborne: "
        f"time with a wheel off the road (tyre contact {info['tire_contact']}; 0 unless "
        "unilateral)."
    )


COMFORT_COLUMNS = ("wk_rms_heave_acc", *COMFORT_METRICS)
"""The comfort table's metrics, in its column order."""


def comfort_markdown_table(document: Mapping[str, Any]) -> str:
    """The comfort values of every controller (highest mean cost first) and its Annex C
    reaction as a Markdown table; "" for a document without them (the quarter car's
    ``QuarterCar-v0`` table has its own comfort columns)."""
    controllers = document["controllers"]
    first = next(iter(controllers.values()))
    if "total_value" not in first:
        return ""
    names = [k for k in COMFORT_COLUMNS if k in first]
    reactions = {
        name: " / ".join(comfort_reaction(m["total_value"]["mean"]))
        for name, m in controllers.items()
    }
    table = metrics_table(
        controllers, metric_columns(["mean_cost", *names]), ("ISO 2631-1 Annex C", reactions)
    )
    return (
        f"{table}\n\nBody accelerations at the centre of gravity, weighted as ISO 2631-1 "
        "weights them (Wk vertical, We pitch and roll); a_v is their vibration total value "
        "with the seat-surface factors (k = 1 vertical, 0.40 m/rad pitch, 0.63 m/rad roll), "
        "and the last column the comfort reaction Annex C names for it."
    )


def write_report(document: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """``metrics.json`` and ``metrics.md`` (and ``paper.md`` in paper mode) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(document, out / "metrics.json")
    cfg = document["config"]
    title = (
        f"# {cfg['vehicle']} ({cfg['env_id']}): controllers on {cfg['road_standard']} class "
        f"{cfg['road_class']} roads, {cfg['speed']} m/s, {len(cfg['road_seeds'])} paired "
        f"episodes (start: {cfg['start']})\n\n"
    )
    body = title + markdown_table(document) + report_notes(document)
    body += legend(document) + "\n"
    if "transients" in document:
        body += "\n## Transients over the event\n\n" + transient_markdown_table(document) + "\n"
    comfort = comfort_markdown_table(document)
    if comfort:
        body += "\n## Comfort (ISO 2631-1)\n\n" + comfort + "\n"
    if "section4" in document:
        body += (
            "\n## The paper's Section 4 on this vehicle\n\n" + section4_markdown(document) + "\n"
        )
    (out / "metrics.md").write_text(body)
    written = [out / "metrics.json", out / "metrics.md"]
    if document.get("mode") == "paper":
        written.append(write_paper_report(document, out))
    return written


def report_notes(document: Mapping[str, Any]) -> str:
    """The notes under the family's table: what J/J*, the stationary cost and the peak
    force of J* are, and what a binding limit, a nonlinear vehicle and semi-active
    dampers change."""
    opt = document["optimum"]
    linear = "nonlinear" in document
    notes = (
        "\n\nMean ± standard deviation over episodes where shown; J/J* is the episode's mean "
        "cost over the clairvoyant optimum J* of the same road and start ("
        + ("of the linear vehicle: a linear reference" if linear else ">= 1 for every controller")
        + "). Stationary cost: the exact mean stage cost of the law on the road "
        "spectrum (frequency domain, no start transient, no force clipping; laws linear and "
        f"time invariant only). Peak force of J* over the episodes: {opt['peak_force']:.0f} N "
        f"(max_force {min(opt['max_force']):.0f} N"
        + (
            ": J* exceeds it, so the replayed oracle is clipped and costs more than J*)"
            if opt["exceeds_max_force"]
            else ")"
        )
        + ".\n\n"
    )
    if "constrained_optimum" in document:
        notes += (
            "max_force binds: J/J*_c is the mean cost over the constrained clairvoyant "
            "optimum J*_c of the same road (the minimum within the force limits, a QP per "
            f"road solved by PIQP in {solve_times_ms(document)} ms; >= 1 "
            "for every controller, whose forces the env clips to the limits).\n\n"
        )
    if linear:
        nl = document["nonlinear"]
        notes += (
            f"Nonlinear vehicle (bump stops: {nl['bump_stops']}, tyre contact: "
            f"{nl['tire_contact']}, rattle space {1e3 * nl['rattle_space']:.0f} mm): J* and "
            "J*_c are the optima of the LINEAR vehicle, a linear reference and NOT a bound "
            "here (a controller may beat it, and the J* replay is not optimal); every "
            "rollout runs through the exact nonlinear step.\n\n"
        )
    if "semi_active" in document:
        notes += (
            "Semi-active dampers: J/J* (and J/J*_c) is over the active optimum, a LOWER "
            "bound of the semi-active optimum (every dissipative force is also an active "
            "one); J/J_sa_best is over the clairvoyant semi-active best found (L-BFGS-B on "
            "the damping sequence from several starts), an UPPER reference. The true "
            "semi-active optimum lies between. `active_lqr` runs on the ideal-actuator "
            "twin of the same model (passive dampers removed).\n\n"
        )
    return notes


__all__ = [
    "jsonable",
    "legend",
    "quarter_markdown_table",
    "metrics_table",
    "markdown_table",
    "report_notes",
    "TRANSIENT_METRICS",
    "transient_markdown_table",
    "cell",
    "json_safe",
    "json_text",
    "write_json",
    "write_quarter_report",
    "write_report",
]
