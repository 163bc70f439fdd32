"""``python -m baselines.evaluate``: score controllers on the same seeded roads of any vehicle.

    python -m baselines.evaluate                      # every baseline, 10 roads, figures
    python -m baselines.evaluate --episodes 3 --quick # a fast look
    python -m baselines.evaluate --paper --out results/paper   # the paper's Section 4
    python -m training.evaluate --model runs/x/model.zip    # the same, with a trained agent
    python -m baselines.evaluate --policy my_policy:skyhook # your own policy beside them
    python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0  # the family's evaluation

:func:`main` parses one command line for every env id. ``QuarterCar-v0`` gets its own
table (:mod:`baselines.evaluation.quarter`, the paper's Section 4 with ``--paper``), every
other env id, and ``QuarterCar-v0`` with an option only the vehicles' evaluation has
(``--env``, ``--start``), gets :mod:`baselines.evaluation.vehicles`. From Python,
:func:`baselines.evaluation.scoring.score` scores any policy on any env id the same way.

Writes ``metrics.json`` (``{"config", "controllers": {NAME: {metric: {mean, std, min,
max}}}}``), ``metrics.md`` and PNG figures to ``--out`` (the quarter car's table: the
paper's figures, :mod:`baselines.evaluation.paper_figures`; every other evaluation:
``transmissibility.png`` and the exact PSD, :mod:`baselines.evaluation.figures`);
``--paper`` adds ``paper.md``. On a road with events (``--road SPEC``, the same as
``--env road=SPEC``, e.g. ``--road 'speed_bump(at=10)'``) the family's evaluation adds the
transient metrics
(:mod:`baselines.evaluation.transients`) as a second table and ``transient_response.png``
(:mod:`baselines.evaluation.transient_figures`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from baselines.evaluation import quarter, vehicles
from baselines.evaluation.common import SCORED_ENV_IDS, resolve_params
from baselines.evaluation.controllers import (
    baseline_controllers,
    is_semi_active,
    limited_controllers,
    quarter_controllers,
    quarter_limited_controllers,
    semi_active_evaluation_controllers,
)
from baselines.evaluation.options import (
    PROG,
    AgentLoader,
    HelpFormatter,
    add_policy_arguments,
    check_selection,
    cli_controllers,
    env_items,
    road_kwargs,
)
from baselines.evaluation.paper import PAPER_SETTING, section4_markdown, write_quarter_paper_report
from baselines.evaluation.report import (
    comfort_markdown_table,
    markdown_table,
    quarter_markdown_table,
    transient_markdown_table,
    write_quarter_report,
    write_report,
)
from baselines.evaluation.rollout import STARTS
from gym_suspension import ENV_ID
from gym_suspension.envs.quarter_config import make_quarter_config

FAMILY_OPTIONS = ("--env", "--start", "--road")
"""Options only the vehicles' evaluation takes: given for the quarter car, it runs there."""
QUARTER_OUT = "results/evaluate"
"""``--out`` of the QuarterCar-v0 table; every other evaluation writes to
``results/evaluate_<vehicle>``."""
ROAD_LENGTH = 400.0
"""The road length (m) of the vehicles' evaluation unless ``--road-length`` is given."""


def build_parser(prog: str = PROG, agents: bool = False) -> argparse.ArgumentParser:
    """The command-line parser of ``prog`` (``python -m baselines.evaluate``, or with
    ``agents`` the ``--model`` and ``--algo`` of ``python -m training.evaluate``)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Score analytic baselines, your own policies"
        + (" and trained SB3 agents" if agents else "")
        + " on the same seeded test roads of any vehicle. The quarter car's own evaluation "
        "runs unless --env-id names another vehicle or a family option (--env, --start, "
        "--road) is given; then the family's evaluation runs (baselines.evaluation.vehicles).",
        formatter_class=HelpFormatter,
        allow_abbrev=False,  # "--env" must not silently mean "--env-id"
    )
    parser.add_argument(
        "--env-id",
        default=ENV_ID,
        choices=SCORED_ENV_IDS,
        metavar="ENV_ID",
        help=f"the vehicle, one of {list(SCORED_ENV_IDS)}; every one but QuarterCar-v0 "
        "(and QuarterCar-v0 with --env, --start or --road) runs the family's evaluation, "
        "baselines.evaluation.vehicles",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="output folder (the family's evaluation: results/evaluate_<vehicle>) "
        f"(default: {QUARTER_OUT})",
    )
    parser.add_argument("--episodes", type=int, default=10, help="paired roads per controller")
    parser.add_argument(
        "--paper",
        action="store_true",
        help="the paper's Section 4: its setting (paper grade D, 20 m/s, dt 0.01 s, 400 m, "
        "200 harmonics; other values are refused), every baseline, Figs. 2-6 (open loop, "
        "alpha = 0, alpha = 1 as published and exact), the PSD, the robustness sweep, "
        "the Theorem 1 report and paper.md (the family's evaluation: paper.md, the "
        "Section 4 on that vehicle)",
    )
    parser.add_argument(
        "--controllers", nargs="+", default=None, metavar="NAME", help=controllers_help()
    )
    add_policy_arguments(parser, agents=agents)
    _add_road_arguments(parser)
    parser.add_argument(
        "--max-force",
        type=float,
        nargs="+",
        default=None,
        metavar="N",
        help="force limit in N (default: the env's, 2000 N; the family's evaluation takes "
        "one per actuator too); when it binds the table gains J/J*_c and MPC in each "
        "information mode",
    )
    _add_family_arguments(parser)
    _add_output_arguments(parser)
    return parser


def _add_output_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="coarse robustness sweep: 3 sprung masses on 1 road instead of 7 on 2 (the "
        "quarter car's own evaluation)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def controllers_help() -> str:
    """``--controllers``' help: every name either evaluation accepts, and when."""
    quarter = sorted(quarter_controllers())
    vehicle = sorted(set(baseline_controllers()) - set(quarter))
    limited = sorted({**quarter_limited_controllers(), **limited_controllers()})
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
        default=None,
        choices=STARTS,
        help="episode start of the family's evaluation: at rest on the road (the env's), or "
        "x0 = 0 (default: rest)",
    )
    parser.add_argument(
        "--road",
        default=None,
        metavar="SPEC",
        help="the road of the family's evaluation, as the envs' road keyword takes it (the "
        "same as --env road=SPEC): events such as 'bump(height=0.08,length=0.5,at=20)', on "
        "a random road 'iso8608:C+bump(height=0.08,length=0.5,at=50)', or the path of a "
        ".csv/.npy/.npz profile; with events the transient table and figure are added "
        "(default: the random road of --road-standard/--road-class)",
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


def uses_vehicle_evaluation(args: argparse.Namespace) -> bool:
    """Whether :mod:`baselines.evaluation.vehicles` scores the command line ``args``: every
    env id but QuarterCar-v0, and QuarterCar-v0 with an option of :data:`FAMILY_OPTIONS`
    (actuator variants and nonlinear elements are the vehicles' evaluation's)."""
    return (args.env_id != ENV_ID or args.env is not None or args.start is not None
            or args.road is not None)  # fmt: skip


def family_env_items(args: argparse.Namespace) -> dict[str, Any]:
    """``--env`` items with ``--road`` as their ``road`` (SystemExit if both give one)."""
    extra = env_items(args.env)
    if args.road is not None:
        if "road" in extra:
            raise SystemExit(
                f"give the road once: --road {args.road!r} or --env road={extra['road']!r}, "
                "not both"
            )
        extra["road"] = args.road
    return extra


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
    args = build_parser(prog, agents=agent_loader is not None).parse_args(argv)
    if uses_vehicle_evaluation(args):
        return _vehicle_main(args, agent_loader)
    return _quarter_main(args, agent_loader)


def _quarter_main(args: argparse.Namespace, agent_loader: AgentLoader | None) -> dict[str, Any]:
    """The QuarterCar-v0 table of the command line ``args``."""
    available = {**quarter_controllers(), **quarter_limited_controllers()}
    if args.paper:
        _check_paper_args(args)
    names = args.controllers or list(quarter_controllers())
    check_selection(names, available, args.episodes)
    env_kwargs = _quarter_env_kwargs(args)
    controllers = {n: available[n] for n in names}
    controllers.update(cli_controllers(args, agent_loader, taken=controllers))
    document = quarter.run_evaluation(
        controllers,
        env_kwargs,
        episodes=args.episodes,
        progress=not args.no_progress,
        keep_trajectories=not args.no_figures,
        limited=quarter_limited_controllers() if args.controllers is None else None,
    )
    _write_quarter_outputs(document, args, env_kwargs)
    return document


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


def _quarter_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env options of the quarter car's command line, validated (SystemExit if not)."""
    env_kwargs = road_kwargs(args)
    for key in ("road_length", "n_harmonics"):
        if getattr(args, key) is not None:
            env_kwargs[key] = getattr(args, key)
    if args.max_force is not None:
        if len(args.max_force) != 1:
            raise SystemExit(
                f"{ENV_ID} has one actuator: give one --max-force, got {args.max_force}"
            )
        env_kwargs["max_force"] = args.max_force[0]
    try:
        make_quarter_config(env_kwargs)
    except (TypeError, ValueError) as e:
        raise SystemExit(f"invalid environment option: {e}") from e
    return env_kwargs


def _write_quarter_outputs(
    document: dict[str, Any], args: argparse.Namespace, env_kwargs: Mapping[str, Any]
) -> None:
    """Figures, metrics.json/.md (and paper.md) into ``--out``; the table to stdout."""
    if args.paper:
        document["mode"] = "paper"
    out = Path(args.out or QUARTER_OUT)
    if not args.no_figures:
        from baselines.evaluation import paper_figures

        document["figures"] = paper_figures.write_all(
            document, env_kwargs, out, quick=args.quick, progress=not args.no_progress
        )
    write_quarter_report(document, out)
    written = [out / "metrics.json", out / "metrics.md"]
    if args.paper:
        written.append(write_quarter_paper_report(document, out))
    print(quarter_markdown_table(document))
    print(f"\nwrote {', '.join(map(str, written[:-1]))} and {written[-1]}")


def _vehicle_main(args: argparse.Namespace, agent_loader: AgentLoader | None) -> dict[str, Any]:
    """The vehicles' evaluation of the command line ``args``."""
    extra = family_env_items(args)
    semi = is_semi_active(extra)
    available = (
        semi_active_evaluation_controllers()
        if semi
        else {**baseline_controllers(), **limited_controllers()}
    )
    names = args.controllers or list(available if semi else baseline_controllers())
    check_selection(names, available, args.episodes)
    env_kwargs = _vehicle_env_kwargs(args, extra)
    controllers = None if args.controllers is None else {n: available[n] for n in names}
    limited = None
    added = cli_controllers(args, agent_loader, taken=available)
    if added:  # the defaults spelled out, then the user's rows
        if controllers is None:
            controllers = dict(baseline_controllers())
            limited = limited_controllers()
            if semi:
                controllers, limited = dict(semi_active_evaluation_controllers()), {}
        controllers.update(added)
    document = vehicles.run_evaluation(
        args.env_id,
        controllers,
        env_kwargs,
        episodes=args.episodes,
        start=args.start or "rest",
        progress=not args.no_progress,
        limited=limited,
    )
    _write_vehicle_outputs(document, args)
    return document


def _vehicle_env_kwargs(args: argparse.Namespace, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The env options of the vehicles' evaluation, validated (SystemExit naming what is wrong)."""
    road_length = ROAD_LENGTH if args.road_length is None else args.road_length
    env_kwargs: dict[str, Any] = {**road_kwargs(args), "road_length": road_length}
    if args.n_harmonics is not None:
        env_kwargs["n_harmonics"] = args.n_harmonics
    env_kwargs.update(extra)
    if args.max_force is not None:
        if "max_force" in extra:
            raise SystemExit(
                f"give the force limit once: --max-force {args.max_force} or --env "
                f"max_force={extra['max_force']}, not both"
            )
        limit = args.max_force
        env_kwargs["max_force"] = limit[0] if len(limit) == 1 else tuple(limit)
    if args.paper:
        _check_vehicle_paper_args(args, env_kwargs)
    try:
        env_kwargs = resolve_params(args.env_id, env_kwargs)
        gym.make(args.env_id, **env_kwargs).close()
    except (TypeError, ValueError) as e:
        raise SystemExit(f"invalid environment option: {e}") from e
    return env_kwargs


def _check_vehicle_paper_args(args: argparse.Namespace, env_kwargs: Mapping[str, Any]) -> None:
    """The vehicles' ``--paper`` (paper.md beside the table) needs the paper's road setting
    and every baseline."""
    paper = dict(PAPER_SETTING)
    changed = {k: env_kwargs[k] for k in paper if env_kwargs[k] != paper[k]}
    if changed or args.controllers is not None:
        raise SystemExit(
            f"--paper uses the paper's setting {paper} and every baseline; got {changed}"
            + (f" and --controllers {args.controllers}" if args.controllers else "")
        )


def _write_vehicle_outputs(document: dict[str, Any], args: argparse.Namespace) -> None:
    """Figures, metrics.json/.md (and paper.md) into ``--out``; the tables to stdout."""
    if args.paper:
        document["mode"] = "paper"
    vehicle = document["config"]["vehicle"]
    out = Path(args.out or f"results/evaluate_{vehicle}")
    if not args.no_figures:
        from baselines.evaluation import figures

        document["figures"] = figures.write_all(document, out)
    written = write_report(document, out)
    print(markdown_table(document))
    if "transients" in document:
        print("\n" + transient_markdown_table(document))
    if comfort_markdown_table(document):
        print("\n" + comfort_markdown_table(document))
    if "section4" in document:
        print("\n" + section4_markdown(document))
    print(f"\nwrote {', '.join(map(str, written))}" + (
        f" and {', '.join(Path(p).name for p in document['figures'].values())}"
        if "figures" in document else ""))  # fmt: skip


__all__ = [
    "FAMILY_OPTIONS",
    "QUARTER_OUT",
    "ROAD_LENGTH",
    "build_parser",
    "controllers_help",
    "family_env_items",
    "main",
    "parse_args",
    "uses_vehicle_evaluation",
]
