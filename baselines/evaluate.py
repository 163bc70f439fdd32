"""Compare controllers on the same seeded roads: tables, figures, the paper's Section 4.

    python -m baselines.evaluate                      # every baseline, 10 roads, figures
    python -m baselines.evaluate --episodes 3 --quick # a fast look
    python -m baselines.evaluate --paper --out results/paper   # the paper's Section 4
    python -m training.evaluate --model runs/x/model.zip    # the same, with a trained agent
    python -m baselines.evaluate --policy my_policy:skyhook # your own policy beside them
    python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0  # baselines.vehicle_evaluate

From Python, :func:`baselines.scoring.score` scores any policy on any env id the same way.

Writes ``metrics.json`` (``{"config", "controllers": {NAME: {metric: {mean, std, min,
max}}}}``), ``metrics.md`` and PNG figures to ``--out``; ``--paper`` adds ``paper.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.controllers import (
    CAUSAL,
    baseline_controllers,
    limited_controllers,
    semi_active_evaluation_controllers,
    vehicle_controllers,
    vehicle_limited_controllers,
)
from baselines.evaluation_common import (
    EVAL_SEED_BASE,
    SCORED_ENV_IDS,
    HelpFormatter,
    check_selection,
    jsonable,
    markdown_header,
    markdown_row,
    resolve_params,
    road_kwargs,
    road_seeds_of,
)
from baselines.rollout import (
    METRICS,
    ControllerSpec,
    evaluate_controllers,
    summarize,
)
from baselines.user_policy import AgentLoader, add_policy_arguments, cli_controllers
from gym_suspension import ENV_ID
from gym_suspension.envs.quarter_config import make_config

PAPER_SETTING: dict[str, Any] = {
    "road_standard": "paper",
    "road_class": "D",
    "speed": 20.0,
    "dt": 0.01,
}
"""The paper's Section 4 (with the env's 400 m road of 200 harmonics): the CLI defaults."""
PAPER_FIGURES = (
    ("fig2_road", "Fig. 2: road displacement"),
    ("fig3_body_acc", "Fig. 3: sprung-mass acceleration"),
    ("fig4_susp_defl", "Fig. 4: suspension deflection"),
    ("fig5_tire_defl", "Fig. 5: wheel (tyre) deflection"),
    ("fig6_force", "Fig. 6: control force"),
    ("psd_body_acc", "body-acceleration PSD with the ISO 2631-1 Wk weighting"),
    ("robustness_ms", "robustness to the sprung mass"),
)


def constrained_yardstick(env_kwargs: Mapping[str, Any], seeds: Sequence[int]) -> dict | None:
    """``J*_c`` per road seed when ``max_force`` binds on some road (None otherwise).

    It binds when some force of the unconstrained ``J*`` exceeds the limit; then
    :func:`baselines.constrained.constrained_plan` solves each road once. Returns
    ``{"mean_cost": {seed: J*_c/T}, "solve_time_s": {...}, "n_force_active": {...}}``.
    """
    from baselines.policies import optimal_plan
    from baselines.rollout import make_env

    env = make_env(env_kwargs, "state")
    limit = float(env.unwrapped.config.max_force)
    binds = False
    for seed in seeds:
        env.reset(seed=int(seed), options={"road_seed": int(seed)})
        if np.abs(optimal_plan(env).forces).max() > limit:
            binds = True
            break
    out = None
    if binds:
        from baselines.constrained import constrained_plan

        out = {"mean_cost": {}, "solve_time_s": {}, "n_force_active": {}}
        for seed in seeds:
            env.reset(seed=int(seed), options={"road_seed": int(seed)})
            plan = constrained_plan(env)
            out["mean_cost"][int(seed)] = plan.mean_cost
            out["solve_time_s"][int(seed)] = plan.solve_time
            out["n_force_active"][int(seed)] = plan.n_force_active
    env.close()
    return out


def run_evaluation(
    controllers: Mapping[str, ControllerSpec],
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    episodes: int = 10,
    seed_base: int = EVAL_SEED_BASE,
    progress: bool = True,
    keep_trajectories: bool = False,
    limited: Mapping[str, ControllerSpec] | None = None,
    road_seeds: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Evaluate ``controllers`` on ``episodes`` paired roads; the metrics.json document.

    The roads are ``road_seeds`` if given, else ``episodes`` consecutive seeds from
    ``seed_base`` (:func:`baselines.evaluation_common.road_seeds_of`).

    When ``max_force`` binds (:func:`constrained_yardstick`), every controller also gets
    ``constrained_ratio`` (J/J*_c, J*_c once per road) and the ``limited`` controllers
    (e.g. :func:`limited_controllers`) join.
    """
    env_kwargs = resolve_params(ENV_ID, env_kwargs or {})
    env_kwargs.pop("obs_mode", None)
    seeds = road_seeds_of(episodes, seed_base, road_seeds)
    config = make_config(env_kwargs)  # validates before any rollout
    start = time.perf_counter()
    constrained = constrained_yardstick(env_kwargs, seeds)
    if constrained is not None:
        controllers = {**controllers, **{k: v for k, v in (limited or {}).items()
                                         if k not in controllers}}  # fmt: skip
    per_episode, trajectories = evaluate_controllers(
        controllers, env_kwargs, seeds, progress=progress, keep_trajectories=keep_trajectories
    )
    summaries = {name: summarize(eps) for name, eps in per_episode.items()}
    if constrained is not None:
        for name, eps in per_episode.items():
            jc = [constrained["mean_cost"][s] for s in seeds]
            ratios = [ep["mean_cost"] / j for ep, j in zip(eps, jc, strict=True)]
            summaries[name] = _with_constrained_ratio(summaries[name], np.array(ratios))
    document: dict[str, Any] = {
        "config": config_summary(config, seeds),
        "theorem1": theorem1_report(config),
        "controllers": summaries,
        "labels": {name: spec.label or name for name, spec in controllers.items()},
        "wall_time_s": time.perf_counter() - start,
    }
    if constrained is not None:
        document["constrained_optimum"] = {
            key: {str(s): v for s, v in values.items()} for key, values in constrained.items()
        }
    if keep_trajectories:
        document["_trajectories"] = trajectories
    return document


def _with_constrained_ratio(
    summary: Mapping[str, dict[str, float]], ratios: np.ndarray
) -> dict[str, dict[str, float]]:
    """``summary`` with ``constrained_ratio`` (J/J*_c) right after ``optimality_ratio``."""
    out: dict[str, dict[str, float]] = {}
    for key, value in summary.items():
        out[key] = value
        if key == "optimality_ratio":
            out["constrained_ratio"] = {
                "mean": float(ratios.mean()),
                "std": float(ratios.std(ddof=1)) if ratios.size > 1 else 0.0,
                "min": float(ratios.min()),
                "max": float(ratios.max()),
            }
    return out


def theorem1_report(config: Any, alphas: Sequence[float] = (0.0, 1.0)) -> dict[str, Any]:
    """Existence of the stationary feedforward and of its finite-horizon limit per alpha.

    NOTES.md item 6: P2 exists and is unique when no eigenvalue of (A + aI - S P1) is
    minus one of (G + aI); it is the limit of the finite-horizon solution when
    Re eig(A - S P1) < -2 alpha.
    """
    from baselines.lq import exact_feedforward
    from gym_suspension.road.random_phase import exosystem_matrices

    m = config.model
    G, F = exosystem_matrices(config.frequencies)
    report = {}
    for alpha in alphas:
        design = exact_feedforward(m.A, m.B, m.D, G, F, m.Q, m.R, m.N, alpha=alpha)
        poles = np.asarray(design.poles)
        report[f"alpha={alpha:g}"] = {
            "exists": bool(design.exists),
            "finite_horizon_limit": bool(design.finite_horizon_limit),
            "max_real_closed_loop_pole": float(np.max(poles.real)),
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in poles],
        }
    return report


def config_summary(config: Any, seeds: Sequence[int]) -> dict[str, Any]:
    w = config.cost_weights
    return {
        "params": {k: getattr(config.params, k) for k in config.params.field_names()},
        "road_standard": config.road_standard,
        "road_class": config.road_class,
        "speed": config.speed,
        "road_length": config.road_length,
        "n_harmonics": config.n_harmonics,
        "dt": config.dt,
        "max_force": config.max_force,
        "cost_weights": {
            "body_acc": w.body_acc,
            "susp_defl": w.susp_defl,
            "tire_defl": w.tire_defl,
            "force": w.force,
        },
        "reward_scale": config.reward_scale,
        "preview_distance": config.preview_distance,
        "preview_points": config.preview_points,
        "param_ranges": config.param_ranges,
        "episode_steps": config.n_episode_steps,
        "road_seeds": [int(s) for s in seeds],
    }


_TABLE_COLUMNS = (
    ("mean_cost", "mean cost", "{:.4f}"),
    ("optimality_ratio", "J/J*", "{:.3f}"),
    ("rms_body_acc", "RMS acc (m/s²)", "{:.3f}"),
    ("wk_rms_body_acc", "Wk RMS acc", "{:.3f}"),
    ("vdv", "VDV (m/s^1.75)", "{:.3f}"),
    ("rms_susp_defl", "RMS susp (mm)", "{:.2f}"),
    ("max_susp_defl", "max susp (mm)", "{:.1f}"),
    ("rms_tire_defl", "RMS tyre (mm)", "{:.2f}"),
    ("rms_tire_load_ratio", "RMS tyre load", "{:.3f}"),
    ("rms_force", "RMS force (N)", "{:.0f}"),
    ("max_force", "max force (N)", "{:.0f}"),
    ("bump_stop_steps", "bump stops", "{:.0f}"),
    ("liftoff_steps", "lift-offs", "{:.0f}"),
)
_MILLI = {"rms_susp_defl", "max_susp_defl", "rms_tire_defl"}


def markdown_table(document: Mapping[str, Any]) -> str:
    """The controllers' metrics (mean ± std over episodes) as a Markdown table.

    With a binding force limit (``constrained_ratio`` in the metrics) a J/J*_c column
    follows J/J*.
    """
    columns = list(_TABLE_COLUMNS)
    if "constrained_ratio" in next(iter(document["controllers"].values())):
        columns.insert(2, ("constrained_ratio", "J/J*_c", "{:.3f}"))
    header = ["controller"] + [title for _, title, _ in columns]
    lines = markdown_header(header)
    rows = sorted(document["controllers"].items(), key=lambda item: -item[1]["mean_cost"]["mean"])
    for name, metrics in rows:
        cells = [name]
        for key, _, fmt in columns:
            factor = 1e3 if key in _MILLI else 1.0
            mean = metrics[key]["mean"] * factor
            std = metrics[key]["std"] * factor
            text = fmt.format(mean)
            if key in ("mean_cost", "optimality_ratio", "constrained_ratio") and std > 0:
                text += " ± " + fmt.format(std)
            cells.append(text)
        lines.append(markdown_row(cells))
    return "\n".join(lines)


def write_report(document: Mapping[str, Any], out_dir: str | Path, stem: str = "metrics") -> Path:
    """Write ``<stem>.json`` and ``<stem>.md`` to ``out_dir``; returns the folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    public = {k: v for k, v in document.items() if not k.startswith("_")}
    (out / f"{stem}.json").write_text(json.dumps(public, indent=2, default=jsonable))
    cfg = document["config"]
    title = (
        f"# Controllers on {cfg['road_standard']} class {cfg['road_class']} roads, "
        f"{cfg['speed']} m/s, {len(cfg['road_seeds'])} paired episodes\n\n"
    )
    legend = "\n".join(f"- `{k}`: {v}" for k, v in document.get("labels", {}).items())
    for key, t1 in document.get("theorem1", {}).items():
        legend += (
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
        solve = document["constrained_optimum"]["solve_time_s"].values()
        notes += (
            f"max_force = {cfg['max_force']:g} N binds: J/J*_c is the mean cost over the "
            "constrained clairvoyant optimum J*_c of the same road (the minimum within the "
            f"limit; one QP per road, PIQP, {1e3 * min(solve):.0f}-{1e3 * max(solve):.0f} ms). "
            "Every controller's forces are clipped to the limit by the env; the clairvoyant "
            "oracle replays J*_c (J/J*_c = 1).\n\n"
        )
    (out / f"{stem}.md").write_text(title + markdown_table(document) + notes + legend + "\n")
    return out


def best_causal(document: Mapping[str, Any], obs_mode: str | None = None) -> str:
    """The causal baseline with the lowest mean cost (among those of ``obs_mode`` if given)."""
    specs = baseline_controllers()
    present = [
        c
        for c in CAUSAL
        if c in document["controllers"] and (obs_mode is None or specs[c].obs_mode == obs_mode)
    ]
    if not present:
        raise ValueError(f"no causal baseline for obs_mode={obs_mode!r} in the document")
    return min(present, key=lambda c: document["controllers"][c]["mean_cost"]["mean"])


def write_paper_report(document: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``paper.md``: the paper's Section 4 read off an evaluation ``document``.

    The open loop, the ordinary optimal controller (alpha = 0) and the proposed one
    (alpha = 1, as published and exact) with their reductions against the open loop,
    the conditions of Theorem 1 per alpha, the robustness sweep when the document holds
    one, and the figures. Returns the path of the file.
    """
    from baselines.evaluation_common import PAPER_LABELS, PAPER_SET

    c = document["controllers"]
    missing = [name for name in PAPER_SET if name not in c]
    if missing:
        raise ValueError(f"document must hold the controllers {list(PAPER_SET)}; missing {missing}")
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
    lines += ["", "## Theorem 1", ""]
    for key, t1 in document.get("theorem1", {}).items():
        alpha = float(key.split("=")[1])
        lines.append(
            f"- {key}: stationary feedforward exists: {t1['exists']}; limit of the "
            f"finite-horizon solution: {t1['finite_horizon_limit']} (slowest closed-loop "
            f"pole {t1['max_real_closed_loop_pole']:.3f} s⁻¹ against -2 alpha = "
            f"{-2.0 * alpha + 0.0:g})."
        )
    sweep = document.get("robustness")
    if sweep:
        changes = [f"{100.0 * (f - 1.0):+.0f} %" for f in sweep["ms_factor"]]
        lines += [
            "",
            "## Robustness: J/J* against the sprung-mass change (nominal designs)",
            "",
            *markdown_header(["controller", *changes]),
        ]
        for name, entry in sweep["controllers"].items():
            lines.append(markdown_row([name, *(f"{r:.3f}" for r in entry["ratio"])]))
    figures = document.get("figures", {})
    if figures:
        lines += ["", "## Figures", ""]
        for key, title in PAPER_FIGURES:
            if key in figures:
                lines.append(f"- `{Path(figures[key]).name}`: {title}")
    path = Path(out_dir) / "paper.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


PROG = "python -m baselines.evaluate"
FAMILY_OPTIONS = ("--env", "--start")
"""Options only the family's evaluation takes: given for the quarter car, it runs there."""


def build_parser(prog: str = PROG, agents: bool = False) -> argparse.ArgumentParser:
    """The command-line parser of ``prog`` (``python -m baselines.evaluate``, or with
    ``agents`` the ``--model`` and ``--algo`` of ``python -m training.evaluate``)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Score analytic baselines, your own policies"
        + (" and trained SB3 agents" if agents else "")
        + " on the same seeded test roads of any vehicle. The quarter car's own evaluation "
        "runs unless --env-id names another vehicle or a family option (--env, --start) "
        f"is given; then the family's evaluation runs ({prog} --env-id ID --help).",
        formatter_class=HelpFormatter,
        allow_abbrev=False,  # "--env" must not silently mean "--env-id"
    )
    parser.add_argument(
        "--env-id",
        default=ENV_ID,
        choices=SCORED_ENV_IDS,
        metavar="ENV_ID",
        help=f"the vehicle, one of {list(SCORED_ENV_IDS)}; every one but QuarterCar-v0 "
        "(and QuarterCar-v0 with --env or --start) runs the family's evaluation, "
        "baselines.vehicle_evaluate",
    )
    parser.add_argument(
        "--out",
        default="results/evaluate",
        help="output folder (the family's evaluation: results/evaluate_<vehicle>)",
    )
    parser.add_argument("--episodes", type=int, default=10, help="paired roads per controller")
    parser.add_argument(
        "--paper",
        action="store_true",
        help="the paper's Section 4: its setting (paper grade D, 20 m/s, dt 0.01 s, 400 m, "
        "200 harmonics; other values are refused), every baseline, Figs. 2-6 (open loop, "
        "alpha = 0, alpha = 1 as published and exact), the PSD, the robustness sweep, "
        "the Theorem 1 report and paper.md",
    )
    parser.add_argument(
        "--controllers", nargs="+", default=None, metavar="NAME", help=controllers_help()
    )
    add_policy_arguments(parser, agents=agents)
    _add_road_arguments(parser)
    parser.add_argument(
        "--max-force",
        type=float,
        default=None,
        help="force limit in N (default: the env's, 2000 N; the family's evaluation takes "
        "one per actuator too); when it binds the table gains J/J*_c and MPC in each "
        "information mode",
    )
    _add_family_arguments(parser)
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="coarse robustness sweep: 3 sprung masses on 1 road instead of 7 on 2 (the "
        "quarter car's own evaluation)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def controllers_help() -> str:
    """``--controllers``' help: every name either evaluation accepts, and when."""
    quarter = sorted(baseline_controllers())
    vehicle = sorted(set(vehicle_controllers()) - set(quarter))
    limited = sorted({**limited_controllers(), **vehicle_limited_controllers()})
    return (
        f"subset of the baselines {quarter}, for the other vehicles also {vehicle}; "
        f"of {limited} (added by default when max_force binds; clairvoyant_constrained "
        "in the family's evaluation); with --env actuator=semi_active the semi-active laws "
        f"{sorted(semi_active_evaluation_controllers())} (default: all)"
    )


def _add_road_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--road-standard",
        default=PAPER_SETTING["road_standard"],
        choices=["paper", "iso8608"],
        help="road spectra: the paper's grades or ISO 8608 classes",
    )
    parser.add_argument(
        "--road-class", default=PAPER_SETTING["road_class"], help="road grade/class letter"
    )
    parser.add_argument(
        "--speed", type=float, default=PAPER_SETTING["speed"], help="driving speed (m/s)"
    )
    parser.add_argument("--dt", type=float, default=PAPER_SETTING["dt"], help="time step (s)")
    parser.add_argument(
        "--road-length", type=float, default=None, help="road length in m (default: 400)"
    )
    parser.add_argument(
        "--n-harmonics", type=int, default=None, help="road harmonics (default: the env's, 200)"
    )


def _add_family_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the family's evaluation, listed here too: given for the quarter car,
    they send it to that evaluation."""
    parser.add_argument(
        "--start",
        default="rest",
        choices=["rest", "flat"],
        help="episode start of the family's evaluation: at rest on the road (the env's), or x0 = 0",
    )
    parser.add_argument(
        "--env",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="env keyword arguments of the family's evaluation, VALUE as JSON (else a "
        "string), e.g. --env actuator=semi_active 'params={\"ms\": 1200}' (params: the "
        "vehicle's parameter fields to change) (default: none)",
    )


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def _check_paper_args(args: argparse.Namespace) -> None:
    """``--paper`` fixes the setting and the outputs: refuse options that would change them."""
    setting = {**PAPER_SETTING, "road_length": 400.0, "n_harmonics": 200}
    for key, value in setting.items():
        given = getattr(args, key)
        if given is not None and given != value:
            option = "--" + key.replace("_", "-")
            raise SystemExit(
                f"--paper uses the paper's setting: {option} must be {value!r} "
                f"(or left out), got {given!r}"
            )
    if args.controllers is not None:
        raise SystemExit(
            f"--paper evaluates every baseline: leave out --controllers, got {args.controllers}"
        )
    if args.no_figures:
        raise SystemExit("--paper writes the paper's figures: leave out --no-figures")


def family_argv(argv: Sequence[str]) -> list[str] | None:
    """``argv`` for the family's evaluation (:mod:`baselines.vehicle_evaluate`), or None.

    The family's evaluation runs when ``--env-id`` names a vehicle other than the quarter
    car, or when a family option (:data:`FAMILY_OPTIONS`: ``--env``, ``--start``) is given
    (the quarter car's own evaluation has none: actuator variants and nonlinear elements
    are the family's); then ``--env-id`` is added for the quarter car if absent.
    """
    env_id, family = None, False
    for i, arg in enumerate(argv):
        if arg == "--env-id" and i + 1 < len(argv):
            env_id = argv[i + 1]
        elif arg.startswith("--env-id="):
            env_id = arg.split("=", 1)[1]
        option = arg.split("=", 1)[0]
        family = family or option in FAMILY_OPTIONS
    if env_id is not None and env_id != ENV_ID:
        return list(argv)
    if family:
        return list(argv) if env_id is not None else ["--env-id", ENV_ID, *argv]
    return None


def main(
    argv: Sequence[str] | None = None,
    agent_loader: AgentLoader | None = None,
    prog: str = PROG,
) -> dict[str, Any]:
    """``prog`` (``python -m baselines.evaluate``); returns the metrics document.

    ``agent_loader`` turns a ``--model`` path into a :class:`ControllerSpec` (any object
    with ``predict`` behind it): the training side hands its agents in this way
    (``python -m training.evaluate``), so this module never imports it.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    family = family_argv(argv)
    if family is not None:
        from baselines.vehicle_evaluate import main as vehicle_main

        return vehicle_main(family, agent_loader=agent_loader, prog=prog)
    args = build_parser(prog, agents=agent_loader is not None).parse_args(argv)
    available = {**baseline_controllers(), **limited_controllers()}
    if args.paper:
        _check_paper_args(args)
    names = args.controllers or list(baseline_controllers())
    check_selection(names, available, args.episodes)
    env_kwargs = _env_kwargs(args)
    controllers = {n: available[n] for n in names}
    controllers.update(cli_controllers(args, agent_loader, taken=controllers))
    document = run_evaluation(
        controllers,
        env_kwargs,
        episodes=args.episodes,
        progress=not args.no_progress,
        keep_trajectories=not args.no_figures,
        limited=limited_controllers() if args.controllers is None else None,
    )
    _write_outputs(document, args, env_kwargs)
    return document


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env options of the quarter car's command line, validated (SystemExit if not)."""
    env_kwargs = road_kwargs(args)
    for key in ("road_length", "n_harmonics", "max_force"):
        if getattr(args, key) is not None:
            env_kwargs[key] = getattr(args, key)
    try:
        make_config(env_kwargs)
    except (TypeError, ValueError) as e:
        raise SystemExit(f"invalid environment option: {e}") from e
    return env_kwargs


def _write_outputs(
    document: dict[str, Any], args: argparse.Namespace, env_kwargs: Mapping[str, Any]
) -> None:
    """Figures, metrics.json/.md (and paper.md) into ``--out``; the table to stdout."""
    if args.paper:
        document["mode"] = "paper"
    out = Path(args.out)
    if not args.no_figures:
        from baselines import figures

        document["figures"] = figures.write_all(
            document, env_kwargs, out, quick=args.quick, progress=not args.no_progress
        )
    write_report(document, out)
    written = [out / "metrics.json", out / "metrics.md"]
    if args.paper:
        written.append(write_paper_report(document, out))
    print(markdown_table(document))
    print(f"\nwrote {', '.join(map(str, written[:-1]))} and {written[-1]}")


if __name__ == "__main__":
    main()

__all__ = [
    "CAUSAL",
    "EVAL_SEED_BASE",
    "METRICS",
    "PAPER_SETTING",
    "baseline_controllers",
    "best_causal",
    "build_parser",
    "check_selection",
    "family_argv",
    "jsonable",
    "limited_controllers",
    "main",
    "markdown_header",
    "markdown_row",
    "markdown_table",
    "road_kwargs",
    "run_evaluation",
    "write_paper_report",
    "write_report",
]
