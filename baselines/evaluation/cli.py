"""``python -m baselines.evaluate``: score controllers on the same seeded roads of any vehicle.

    python -m baselines.evaluate                      # every baseline, 10 roads, figures
    python -m baselines.evaluate --episodes 3 --quick # a fast look
    python -m baselines.evaluate --paper --out results/paper   # the paper's Section 4
    python -m training.evaluate --model runs/x/model.zip    # the same, with a trained agent
    python -m baselines.evaluate --policy my_policy:skyhook # your own policy beside them
    python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0  # the family's evaluation

:func:`main` runs the quarter car's own evaluation (:mod:`baselines.evaluation.quarter`)
unless ``--env-id`` names another vehicle or a family option is given; then the family's
command line runs (:mod:`baselines.evaluation.vehicle_cli`). From Python,
:func:`baselines.evaluation.scoring.score` scores any policy on any env id the same way.

Writes ``metrics.json`` (``{"config", "controllers": {NAME: {metric: {mean, std, min,
max}}}}``), ``metrics.md`` and PNG figures to ``--out``; ``--paper`` adds ``paper.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation.common import SCORED_ENV_IDS
from baselines.evaluation.controllers import (
    baseline_controllers,
    limited_controllers,
    semi_active_evaluation_controllers,
    vehicle_controllers,
    vehicle_limited_controllers,
)
from baselines.evaluation.options import (
    PROG,
    AgentLoader,
    HelpFormatter,
    add_policy_arguments,
    check_selection,
    cli_controllers,
    road_kwargs,
)
from baselines.evaluation.paper import PAPER_SETTING, write_paper_report
from baselines.evaluation.quarter import run_evaluation
from baselines.evaluation.report import markdown_table, write_report
from gym_suspension import ENV_ID
from gym_suspension.envs.quarter_config import make_quarter_config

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
        "baselines.evaluation.vehicles",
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
    """``argv`` for the family's command line (:mod:`baselines.evaluation.vehicle_cli`), or None.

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
        from baselines.evaluation.vehicle_cli import main as vehicle_main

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
        make_quarter_config(env_kwargs)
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
        from baselines.evaluation import figures

        document["figures"] = figures.write_all(
            document, env_kwargs, out, quick=args.quick, progress=not args.no_progress
        )
    write_report(document, out)
    written = [out / "metrics.json", out / "metrics.md"]
    if args.paper:
        written.append(write_paper_report(document, out))
    print(markdown_table(document))
    print(f"\nwrote {', '.join(map(str, written[:-1]))} and {written[-1]}")


__all__ = [
    "FAMILY_OPTIONS",
    "build_parser",
    "controllers_help",
    "family_argv",
    "main",
    "parse_args",
]
