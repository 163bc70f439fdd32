"""The pieces of the command line: help, road and ``--env`` options, the
``--controllers`` check, and ``--policy`` / ``--model`` as controllers.

The command line (:mod:`baselines.evaluation.cli`) imports it; ``train.py`` reads its road
and ``--env`` options the same way.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation.common import ControllerSpec
from baselines.evaluation.user_policy import POLICY_FORMS, load_policy, policy_controller
from gym_suspension.envs.options import OBS_MODES

PROG = "python -m baselines.evaluate"
"""The command every evaluation answers to (``python -m training.evaluate`` names its own)."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in --help; help that states its own default keeps it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.help and "default:" in action.help:
            return action.help
        return super()._get_help_string(action)


def check_selection(names: Sequence[str], available: Mapping[str, Any], episodes: int) -> None:
    """The command line's ``--controllers`` (among ``available``) and ``--episodes`` (>= 1),
    checked; SystemExit naming what is wrong and what is allowed."""
    unknown = sorted(set(names) - set(available))
    if unknown:
        raise SystemExit(f"unknown controller(s) {unknown}; choose from {sorted(available)}")
    if episodes < 1:
        raise SystemExit(f"--episodes must be >= 1, got {episodes}")


def road_kwargs(args: Any) -> dict[str, Any]:
    """The env keyword arguments of the command line's road options (``--road-standard``,
    ``--road-class``, ``--speed``, ``--dt``)."""
    return {
        "road_standard": args.road_standard,
        "road_class": args.road_class,
        "speed": args.speed,
        "dt": args.dt,
    }


def parse_env_items(items: Sequence[str] | None) -> dict[str, Any]:
    """``--env KEY=VALUE`` items as env keyword arguments (VALUE parsed as JSON, else kept as
    a string); a ValueError names an item without a KEY or an ``=``."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(
                f"--env takes KEY=VALUE items (a non-empty KEY; VALUE as JSON, else a string), "
                f"got {item!r}"
            )
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def env_items(items: Sequence[str] | None) -> dict[str, Any]:
    """:func:`parse_env_items` for the command line: SystemExit with its message."""
    try:
        return parse_env_items(items)
    except ValueError as e:
        raise SystemExit(str(e)) from None


AgentLoader = Callable[[str, "str | None", "str | None"], ControllerSpec]
"""How a command line turns ``--model PATH`` into a controller: ``load(path, algo,
obs_mode)``. The evaluations take one as an argument, so :mod:`baselines` never imports
:mod:`training` (``python -m training.evaluate`` hands its loader in)."""


def add_policy_arguments(parser: argparse.ArgumentParser, *, agents: bool) -> None:
    """``--policy`` and ``--obs-mode``, and ``--model`` (with ``agents`` also ``--algo``)."""
    parser.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="MODULE:ATTR",
        help=f"your policy, scored on the same roads as the baselines (row policy:ATTR): "
        f"{POLICY_FORMS}; MODULE is imported from the current folder or the installed "
        "packages; repeat for several (default: none)",
    )
    parser.add_argument(
        "--obs-mode",
        default=None,
        choices=OBS_MODES,
        help="observation mode of every --policy, and of a --model without the run_config.json "
        "of a train.py run (whose own mode is read from it) (default: state)",
    )
    if not agents:
        parser.add_argument(
            "--model",
            action="append",
            default=[],
            metavar="PATH",
            help="trained SB3 agents are scored by python -m training.evaluate --model PATH "
            "(default: none)",
        )
        return
    parser.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="PATH",
        help="SB3 model.zip (or a train.py run folder) to score, with its run's observation "
        "normalisation when saved (row agent:<folder>); repeat for several (default: none)",
    )
    parser.add_argument(
        "--algo",
        default=None,
        choices=ALGORITHM_CHOICES,
        help="the SB3 algorithm of every --model (default: its run_config.json's, else read "
        "from the zip)",
    )


ALGORITHM_CHOICES = ("ppo", "sac", "td3", "a2c", "ddpg")
"""``--algo``'s choices (:data:`training.run.agents.ALGORITHMS`, which a test holds equal)."""


def cli_controllers(
    args: argparse.Namespace,
    agent_loader: AgentLoader | None,
    taken: Mapping[str, Any] | None = None,
) -> dict[str, ControllerSpec]:
    """The command line's ``--policy`` and ``--model`` controllers, by row name.

    SystemExit for ``--model`` without an ``agent_loader``, for a policy that does not
    load, and for a row name given twice (or already ``taken`` by a baseline).
    """
    if args.model and agent_loader is None:
        raise SystemExit(
            "--model: trained agents are loaded by the training side: "
            "python -m training.evaluate --model PATH [options of this script]"
        )
    out: dict[str, ControllerSpec] = {}
    taken = taken or {}
    for reference in args.policy:
        name = f"policy:{reference.partition(':')[2]}"
        try:
            spec = policy_controller(load_policy(reference), args.obs_mode or "state", name)
        except (ImportError, AttributeError, TypeError, ValueError) as e:
            raise SystemExit(str(e)) from e
        _add_row(out, taken, name, spec, f"--policy {reference}")
    for path in args.model:
        name = f"agent:{Path(path).parent.name or Path(path).stem}"
        try:
            spec = agent_loader(path, getattr(args, "algo", None), args.obs_mode)  # type: ignore[misc]
        except (FileNotFoundError, ImportError, ValueError) as e:
            raise SystemExit(f"--model {path}: {e}") from e
        _add_row(out, taken, name, spec, f"--model {path}")
    return out


def _add_row(
    out: dict[str, ControllerSpec],
    taken: Mapping[str, Any],
    name: str,
    spec: ControllerSpec,
    option: str,
) -> None:
    if name in out or name in taken:
        raise SystemExit(f"{option}: its row name {name!r} is already taken; rename it")
    out[name] = spec


__all__ = [
    "ALGORITHM_CHOICES",
    "AgentLoader",
    "PROG",
    "HelpFormatter",
    "add_policy_arguments",
    "check_selection",
    "cli_controllers",
    "env_items",
    "parse_env_items",
    "road_kwargs",
]
