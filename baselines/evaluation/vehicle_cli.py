"""The family's command line: ``python -m baselines.evaluate --env-id <vehicle env id>``.

    python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0
    python -m baselines.evaluate --env-id gym_suspension/TrackedVehicle-v0 --episodes 5 --paper
    python -m baselines.evaluate --env-id gym_suspension/FullCar-v0 --no-figures

:mod:`baselines.evaluation.cli` hands the command line here for every vehicle but the
quarter car, and for the quarter car with a family option (``--env``, ``--start``).
Writes ``metrics.json``, ``metrics.md``, with ``--paper`` also ``paper.md`` (the paper's
Section 4 for this vehicle), and the figures ``transmissibility.png`` and
``psd_heave_acc.png`` (``psd_body_acc.png`` for the quarter car;
:mod:`baselines.evaluation.vehicle_figures`) to ``--out``.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from baselines.evaluation.common import SCORED_ENV_IDS, resolve_params
from baselines.evaluation.controllers import (
    is_semi_active,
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
    env_items,
    road_kwargs,
)
from baselines.evaluation.paper import section4_markdown
from baselines.evaluation.report import vehicle_markdown_table, write_vehicle_report
from baselines.evaluation.rollout import STARTS
from baselines.evaluation.vehicles import run_evaluation

DEFAULTS: dict[str, Any] = {
    "road_standard": "paper",
    "road_class": "D",
    "speed": 20.0,
    "dt": 0.01,
    "road_length": 400.0,
}
"""The CLI's environment defaults: the quarter car's (the paper's Section 4)."""


def build_parser(prog: str = PROG, agents: bool = False) -> argparse.ArgumentParser:
    """The parser of ``prog --env-id <vehicle env id>`` (with ``agents``: ``--model`` and
    ``--algo``, as ``python -m training.evaluate`` takes them)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Score the analytic baselines of a vehicle of the family, your own "
        "policies" + (" and trained SB3 agents" if agents else "") + " on the same seeded "
        "test roads.",
        formatter_class=HelpFormatter,
        allow_abbrev=False,  # "--env" must not silently mean "--env-id"
    )
    parser.add_argument(
        "--env-id",
        required=True,
        choices=SCORED_ENV_IDS,
        metavar="ENV_ID",
        help=f"vehicle env, one of {list(SCORED_ENV_IDS)} (required; QuarterCar-v0's own "
        "evaluation: leave --env-id out)",
    )
    parser.add_argument(
        "--out", default=None, help="output folder (default: results/evaluate_<vehicle>)"
    )
    parser.add_argument("--episodes", type=int, default=10, help="paired roads per controller")
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"subset of {sorted({**vehicle_controllers(), **vehicle_limited_controllers()})} "
        "(default: all; the MPC and J*_c replay only when max_force binds); with --env "
        f"actuator=semi_active of {sorted(semi_active_evaluation_controllers())}",
    )
    add_policy_arguments(parser, agents=agents)
    parser.add_argument(
        "--max-force",
        type=float,
        nargs="+",
        default=None,
        metavar="N",
        help="force limit (N): one for every actuator or one per actuator (default: the "
        "env's, 2000 N)",
    )
    _add_road_arguments(parser)
    parser.add_argument(
        "--paper", action="store_true", help="also write paper.md (the paper's Section 4)"
    )
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--env",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="extra env keyword arguments, VALUE as JSON (else a string), e.g. --env "
        "actuator=semi_active 'damping_range=[300, 5000]' 'params={\"ms\": 1200}' (params: "
        "the vehicle's parameter fields to change)",
    )
    return parser


def _add_road_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--road-standard", default=DEFAULTS["road_standard"],
                        choices=["paper", "iso8608"], help="road spectra")  # fmt: skip
    parser.add_argument("--road-class", default=DEFAULTS["road_class"], help="road class letter")
    parser.add_argument("--speed", type=float, default=DEFAULTS["speed"], help="speed (m/s)")
    parser.add_argument("--dt", type=float, default=DEFAULTS["dt"], help="time step (s)")
    parser.add_argument(
        "--road-length", type=float, default=DEFAULTS["road_length"], help="road length (m)"
    )
    parser.add_argument(
        "--n-harmonics", type=int, default=None, help="road harmonics (default: the env's, 200)"
    )
    parser.add_argument(
        "--start",
        default="rest",
        choices=STARTS,
        help="episode start: at rest on the road (the env's default), or x0 = 0",
    )


def main(
    argv: Sequence[str] | None = None,
    agent_loader: AgentLoader | None = None,
    prog: str = PROG,
) -> dict[str, Any]:
    """Run the evaluation of the command line ``argv``; returns the document.

    ``agent_loader`` loads ``--model`` paths (:data:`baselines.evaluation.options.AgentLoader`).
    """
    args = build_parser(prog, agents=agent_loader is not None).parse_args(argv)
    extra = env_items(args.env)
    available = {**vehicle_controllers(), **vehicle_limited_controllers()}
    if is_semi_active(extra):
        available = semi_active_evaluation_controllers()
    names = args.controllers or list(available if is_semi_active(extra) else vehicle_controllers())
    check_selection(names, available, args.episodes)
    env_kwargs = _env_kwargs(args, extra)
    controllers = None if args.controllers is None else {n: available[n] for n in names}
    limited = None
    added = cli_controllers(args, agent_loader, taken=available)
    if added:  # the defaults spelled out, then the user's rows
        if controllers is None:
            controllers = dict(vehicle_controllers())
            limited = vehicle_limited_controllers()
            if is_semi_active(extra):
                controllers, limited = dict(semi_active_evaluation_controllers()), {}
        controllers.update(added)
    document = run_evaluation(
        args.env_id,
        controllers,
        env_kwargs,
        episodes=args.episodes,
        start=args.start,
        progress=not args.no_progress,
        limited=limited,
    )
    _write_outputs(document, args)
    return document


def _env_kwargs(args: argparse.Namespace, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The env options of the command line, validated (SystemExit naming what is wrong)."""
    env_kwargs: dict[str, Any] = {**road_kwargs(args), "road_length": args.road_length}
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
        paper = {k: DEFAULTS[k] for k in ("road_standard", "road_class", "speed", "dt")}
        changed = {k: env_kwargs[k] for k in paper if env_kwargs[k] != paper[k]}
        if changed or args.controllers is not None:
            raise SystemExit(
                f"--paper uses the paper's setting {paper} and every baseline; got {changed}"
                + (f" and --controllers {args.controllers}" if args.controllers else "")
            )
    try:
        env_kwargs = resolve_params(args.env_id, env_kwargs)
        gym.make(args.env_id, **env_kwargs).close()
    except (TypeError, ValueError) as e:
        raise SystemExit(f"invalid environment option: {e}") from e
    return env_kwargs


def _write_outputs(document: dict[str, Any], args: argparse.Namespace) -> None:
    """Figures, metrics.json/.md (and paper.md) into ``--out``; the tables to stdout."""
    if args.paper:
        document["mode"] = "paper"
    vehicle = document["config"]["vehicle"]
    out = Path(args.out or f"results/evaluate_{vehicle}")
    if not args.no_figures:
        from baselines.evaluation import vehicle_figures

        document["figures"] = vehicle_figures.write_all(document, out)
    written = write_vehicle_report(document, out)
    print(vehicle_markdown_table(document))
    if "section4" in document:
        print("\n" + section4_markdown(document))
    print(f"\nwrote {', '.join(map(str, written))}" + (
        f" and {', '.join(Path(p).name for p in document['figures'].values())}"
        if "figures" in document else ""))  # fmt: skip


__all__ = ["DEFAULTS", "build_parser", "main"]
