"""The paper's Section 4: its setting and controllers, its claims, and ``paper.md``.

For the QuarterCar-v0 table :func:`write_quarter_paper_report` reads Section 4 off the
metrics document (the open loop, the ordinary optimal controller and both alpha = 1 forms,
Theorem 1, the robustness sweep, the figures). For the family's, :func:`section4` tests
the paper's claim on the vehicle, :func:`stationary_section4` repeats it without start
transients, and :func:`section4_markdown` is the Markdown of both.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.control import (
    exosystem_feedforward,
    stationary_rms,
    theorem1,
    vehicle_exosystem,
    without_pitch,
)
from baselines.evaluation.common import markdown_header, markdown_row
from baselines.evaluation.metrics import BODY_METRICS, metric_columns
from baselines.lq import continuous_lq
from gym_suspension.physics.discrete import VehicleModel

FloatArray = npt.NDArray[np.float64]

PAPER_SETTING: dict[str, Any] = {
    "road_standard": "paper",
    "road_class": "D",
    "speed": 20.0,
    "dt": 0.01,
}
"""The paper's Section 4 (with the env's 400 m road of 200 harmonics): the CLI defaults."""
PAPER_SET = ("passive", "optimal_alpha0", "published_alpha1", "exact_alpha1")
"""The paper's Section 4: the open loop, the ordinary optimum and both alpha = 1 forms."""
PAPER_LABELS = {
    "passive": "open loop",
    "optimal_alpha0": "ordinary optimal (α = 0)",
    "published_alpha1": "α = 1, as published",
    "exact_alpha1": "α = 1, exact",
}
PAPER_FIGURES = (
    ("fig2_road", "Fig. 2: road displacement"),
    ("fig3_body_acc", "Fig. 3: sprung-mass acceleration"),
    ("fig4_susp_defl", "Fig. 4: suspension deflection"),
    ("fig5_tire_defl", "Fig. 5: wheel (tyre) deflection"),
    ("fig6_force", "Fig. 6: control force"),
    ("psd_body_acc", "body-acceleration PSD with the ISO 2631-1 Wk weighting"),
    ("robustness_ms", "robustness to the sprung mass"),
)
"""The quarter car's figures of Section 4 (key of ``document["figures"]``, caption)."""
STATIONARY_SECTION4 = {
    "passive": "open loop",
    "optimal_alpha0": "ordinary optimal (α = 0)",
    "published_alpha1": "α = 1 as published, t → ∞ (its feedforward faded: LQ α = 1)",
    "exact_alpha1": "α = 1, exact",
}
"""Row names of the stationary Section 4 (:func:`stationary_section4`)."""


# ----- the quarter car's own evaluation ----------------------------------------------------
def write_quarter_paper_report(document: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``paper.md``: the paper's Section 4 read off an evaluation ``document``.

    The open loop, the ordinary optimal controller (alpha = 0) and the proposed one
    (alpha = 1, as published and exact) with their reductions against the open loop,
    the conditions of Theorem 1 per alpha, the robustness sweep when the document holds
    one, and the figures. Returns the path of the file.
    """
    c = document["controllers"]
    missing = [name for name in PAPER_SET if name not in c]
    if missing:
        raise ValueError(f"document must hold the controllers {list(PAPER_SET)}; missing {missing}")
    lines = [
        *paper_tables(document),
        *theorem1_lines(document.get("theorem1", {})),
        *robustness_lines(document.get("robustness")),
        *figure_lines(document.get("figures", {})),
    ]
    path = Path(out_dir) / "paper.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def paper_tables(document: Mapping[str, Any]) -> list[str]:
    """The heading, the table of the paper's controllers and their reductions."""
    c = document["controllers"]
    cfg = document["config"]
    seeds = cfg["road_seeds"]
    roads = (
        f"1 road (seed {seeds[0]})"
        if len(seeds) == 1
        else f"{len(seeds)} paired roads (seeds {seeds[0]}…{seeds[-1]})"
    )
    lines = [
        "# The paper's Section 4: open loop, ordinary optimal (α = 0) and α = 1",
        "",
        f"{cfg['road_standard']} grade {cfg['road_class']}, {cfg['speed']} m/s, "
        f"{cfg['road_length']} m, {cfg['n_harmonics']} harmonics, dt {cfg['dt']} s; "
        f"{roads}; means over the roads. `metrics.md` has every controller.",
        "",
        "| controller | name | RMS acc (m/s²) | RMS susp (mm) | RMS tyre (mm) | RMS force (N) "
        "| max force (N) | mean cost | J/J* |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    columns = (
        ("rms_body_acc", 1.0, "{:.3f}"),
        ("rms_susp_defl", 1e3, "{:.2f}"),
        ("rms_tire_defl", 1e3, "{:.2f}"),
        ("rms_force", 1.0, "{:.0f}"),
        ("max_force", 1.0, "{:.0f}"),
        ("mean_cost", 1.0, "{:.4f}"),
        ("optimality_ratio", 1.0, "{:.3f}"),
    )
    for name in PAPER_SET:
        cells = [fmt.format(c[name][key]["mean"] * f) for key, f, fmt in columns]
        lines.append(markdown_row([PAPER_LABELS[name], f"`{name}`", *cells]))
    lines += [
        "",
        "Reduction against the open loop (negative: lower than the passive car):",
        "",
        "| controller | RMS acc | RMS susp | RMS tyre |",
        "|---|---|---|---|",
    ]
    for name in PAPER_SET[1:]:
        cells = [
            f"{100.0 * (c[name][key]['mean'] / c['passive'][key]['mean'] - 1.0):+.0f} %"
            for key in ("rms_body_acc", "rms_susp_defl", "rms_tire_defl")
        ]
        lines.append(markdown_row([PAPER_LABELS[name], *cells]))
    return lines


def theorem1_lines(theorem1: Mapping[str, Any]) -> list[str]:
    """The section on Theorem 1's conditions per alpha (``document["theorem1"]``)."""
    lines = ["", "## Theorem 1", ""]
    for key, t1 in theorem1.items():
        alpha = float(key.split("=")[1])
        lines.append(
            f"- {key}: stationary feedforward exists: {t1['exists']}; limit of the "
            f"finite-horizon solution: {t1['finite_horizon_limit']} (slowest closed-loop "
            f"pole {t1['max_real_closed_loop_pole']:.3f} s⁻¹ against -2 alpha = "
            f"{-2.0 * alpha + 0.0:g})."
        )
    return lines


def robustness_lines(sweep: Mapping[str, Any] | None) -> list[str]:
    """The robustness section (J/J* per sprung-mass change), empty without a sweep."""
    if not sweep:
        return []
    changes = [f"{100.0 * (f - 1.0):+.0f} %" for f in sweep["ms_factor"]]
    lines = [
        "",
        "## Robustness: J/J* against the sprung-mass change (nominal designs)",
        "",
        *markdown_header(["controller", *changes]),
    ]
    for name, entry in sweep["controllers"].items():
        lines.append(markdown_row([name, *(f"{r:.3f}" for r in entry["ratio"])]))
    return lines


def figure_lines(figures: Mapping[str, str]) -> list[str]:
    """The list of the figures written (``document["figures"]``), empty without any."""
    if not figures:
        return []
    lines = ["", "## Figures", ""]
    for key, title in PAPER_FIGURES:
        if key in figures:
            lines.append(f"- `{Path(figures[key]).name}`: {title}")
    return lines


# ----- the family's evaluation -------------------------------------------------------------
def section4(document: Mapping[str, Any]) -> dict[str, Any]:
    """The paper's claim on this vehicle: does alpha = 1 beat alpha = 0?

    The paper's Section 4 says the proposed controller (alpha = 1) reduces the
    acceleration and the deflections more than the ordinary optimal one (alpha = 0) and
    needs less force. For each alpha = 1 form: the relative change of every RMS metric
    against the open loop, and per claim whether it holds (lower than alpha = 0).
    """
    c = document["controllers"]
    keys = [k for k in next(iter(c.values())) if k.startswith("rms_")]
    change = {
        name: {k: c[name][k]["mean"] / c["passive"][k]["mean"] - 1.0 for k in keys
               if k != "rms_force" and c["passive"][k]["mean"] > 0}
        for name in PAPER_SET[1:]
    }  # fmt: skip
    base = c["optimal_alpha0"]
    claims = {}
    for name in ("published_alpha1", "exact_alpha1"):
        mine = c[name]
        acc = [k for k in keys if k.endswith("_acc")]
        claims[name] = {
            "less_acceleration": {k: mine[k]["mean"] < base[k]["mean"] for k in acc},
            "less_suspension_deflection": mine["rms_susp_defl"]["mean"]
            < base["rms_susp_defl"]["mean"],
            "less_tyre_deflection": mine["rms_tire_defl"]["mean"] < base["rms_tire_defl"]["mean"],
            "less_force": mine["rms_force"]["mean"] < base["rms_force"]["mean"],
        }
    return {"change_vs_open_loop": change, "claims_vs_alpha0": claims}


def stationary_section4(model: VehicleModel, amplitudes: FloatArray, coherent: bool = False):
    """Section 4 without start transients: exact stationary RMS of the laws on the road.

    The continuous Theorem 1 laws held over each step, analysed in the exact discrete
    closed loop (:func:`baselines.control.stationary_rms`). The published alpha = 1
    law fades its feedforward by ``exp(-t)``; its stationary limit is the LQ with alpha = 1.
    Returns ``{name: {"rms_<kind>": ..., "rms_force": ..., "cost": ...}}``.
    """
    v = model.vehicle
    exo = vehicle_exosystem(model)
    laws: dict[str, Any] = {"passive": (None, None)}
    for name, alpha in (("optimal_alpha0", 0.0), ("exact_alpha1", 1.0)):
        design = theorem1(model, exo, alpha=alpha)
        laws[name] = (design.K, exosystem_feedforward(exo, design.Kw, v.n_tracks))
    laws["published_alpha1"] = (continuous_lq(v.A, v.B, model.Q, model.R, model.N, 1.0).K, None)
    kinds = np.asarray(v.output_kinds)
    out = {}
    for name in PAPER_SET:
        K, ff = laws[name]
        rms = stationary_rms(model, K, ff, amplitudes, coherent)
        y = rms["outputs"]
        entry = {}
        for kind, label in BODY_METRICS.items():
            if kind in v.output_kinds:
                entry[f"rms_{label}"] = float(np.sqrt(np.mean(y[kinds == kind] ** 2)))
        for kind in ("susp_defl", "tire_defl"):
            entry[f"rms_{kind}"] = float(np.sqrt(np.mean(y[kinds == kind] ** 2)))
        entry["rms_force"] = float(np.sqrt(np.mean(rms["forces"] ** 2)))
        entry["cost"] = float(rms["cost"])
        out[name] = entry
    return out


def stationary_section4_report(config: Any) -> dict[str, Any]:
    """:func:`stationary_section4` of the vehicle and, if it pitches, of its pitch-locked twin
    (not under ``cost_weighting="iso2631"``: the We filter of the pitch has no twin)."""
    model = config.vehicle_model
    report = {config.description.name: stationary_section4(
        model, config.amplitudes, config.coherent_tracks)}  # fmt: skip
    weighted = any(k.startswith("weighted_") for k in config.description.output_kinds)
    if "pitch" in config.description.states and not weighted:
        twin = VehicleModel.build(without_pitch(config.description), model.dt, model.weights,
                                  model.frequencies, model.speed)  # fmt: skip
        report[twin.vehicle.name] = stationary_section4(
            twin, config.amplitudes, config.coherent_tracks
        )
    return report


def section4_markdown(document: Mapping[str, Any]) -> str:
    """The paper's Section 4 on this vehicle: table, reductions and the claims."""
    c = document["controllers"]
    s4 = document["section4"]
    keys = [k for k in c["passive"] if k.startswith("rms_")] + ["mean_cost", "optimality_ratio"]
    columns = metric_columns(keys)
    lines = [
        *markdown_header(["controller", "name", *(t for _, t, _, _ in columns)]),
    ]
    for name in PAPER_SET:
        cells = [fmt.format(c[name][k]["mean"] * f) for k, _, fmt, f in columns]
        lines.append(markdown_row([PAPER_LABELS[name], f"`{name}`", *cells]))
    change_keys = list(next(iter(s4["change_vs_open_loop"].values())))
    lines += [
        "",
        "Change against the open loop (negative: lower than the passive vehicle):",
        "",
        *markdown_header(["controller", *change_keys]),
    ]
    for name, change in s4["change_vs_open_loop"].items():
        cells = [f"{100.0 * change[k]:+.0f} %" for k in change_keys]
        lines.append(markdown_row([PAPER_LABELS[name], *cells]))
    lines += ["", "The paper's claim for α = 1 against α = 0 (true: it holds here):", ""]
    for name, claim in s4["claims_vs_alpha0"].items():
        acc = ", ".join(f"{k}: {v}" for k, v in claim["less_acceleration"].items())
        lines.append(
            f"- {PAPER_LABELS[name]}: less acceleration ({acc}); less suspension deflection: "
            f"{claim['less_suspension_deflection']}; less tyre deflection: "
            f"{claim['less_tyre_deflection']}; less force: {claim['less_force']}."
        )
    stationary = document.get("section4_stationary", {})
    if stationary:
        lines += [
            "",
            "Without the start transient: the exact stationary RMS of the laws on the road "
            "spectrum, for the vehicle and its twin with the body pitch locked (`_no_pitch`):",
            "",
        ]
        for vehicle, laws in stationary.items():
            keys = list(next(iter(laws.values())))
            lines += markdown_header([vehicle, *keys])
            for name, entry in laws.items():
                cells = [f"{entry[k] * (1e3 if k.endswith('_defl') else 1.0):.4g}" for k in keys]
                lines.append(markdown_row([STATIONARY_SECTION4[name], *cells]))
            lines.append("")
        lines.append("(deflections in mm, forces in N, accelerations in m/s² and rad/s²)")
        lines.append("")
    for name in ("optimal_alpha0", "exact_alpha1"):
        d = document.get("designs", {}).get(name)
        if d:
            lines.append(
                f"- `{name}`: slowest closed-loop pole {d['max_real_closed_loop_pole']:.3f} 1/s; "
                f"P2 the limit of the finite-horizon solution (Re < -2 alpha): "
                f"{d['finite_horizon_limit']}."
            )
    return "\n".join(lines)


def write_paper_report(document: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``paper.md``: :func:`section4_markdown` of a family evaluation ``document``."""
    path = Path(out_dir) / "paper.md"
    path.write_text(
        f"# The paper's Section 4 on the {document['config']['vehicle']} vehicle\n\n"
        + section4_markdown(document)
        + "\n"
    )
    return path


__all__ = [
    "PAPER_FIGURES",
    "PAPER_LABELS",
    "PAPER_SET",
    "PAPER_SETTING",
    "STATIONARY_SECTION4",
    "figure_lines",
    "paper_tables",
    "robustness_lines",
    "section4",
    "section4_markdown",
    "stationary_section4",
    "stationary_section4_report",
    "theorem1_lines",
    "write_quarter_paper_report",
    "write_paper_report",
]
