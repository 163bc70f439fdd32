"""What every evaluation shares: test roads, env ids, Markdown, JSON and command-line helpers.

A leaf of :mod:`baselines`: the quarter car's evaluation (:mod:`baselines.evaluate`), the
family's (:mod:`baselines.vehicle_evaluate`), their figures and :mod:`baselines.scoring`
all import it, and it imports none of them (so none of them imports another in a circle).
"""

from __future__ import annotations

import argparse
import json
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gym_suspension import ENV_ID, VEHICLE_ENV_IDS

EVAL_SEED_BASE = 1_000_000
"""Evaluation roads use seeds from here on; training never draws roads from them."""

ENV_IDS: dict[str, str] = dict(VEHICLE_ENV_IDS)
"""Vehicle name -> the family's env id of every vehicle (``QuarterCar-v1`` for the quarter)."""

SCORED_ENV_IDS: tuple[str, ...] = tuple(sorted({ENV_ID, *ENV_IDS.values()}))
"""Every env id the evaluations score: the family's and ``QuarterCar-v0``."""

PAPER_SET = ("passive", "optimal_alpha0", "published_alpha1", "exact_alpha1")
"""The paper's Section 4: the open loop, the ordinary optimum and both alpha = 1 forms."""
PAPER_LABELS = {
    "passive": "open loop",
    "optimal_alpha0": "ordinary optimal (α = 0)",
    "published_alpha1": "α = 1, as published",
    "exact_alpha1": "α = 1, exact",
}


def road_seeds_of(
    episodes: int, seed_base: int = EVAL_SEED_BASE, road_seeds: Sequence[int] | None = None
) -> list[int]:
    """The test roads of an evaluation: ``road_seeds`` if given, else ``episodes``
    consecutive seeds from ``seed_base``; a ValueError names a bad count or seed."""
    if road_seeds is not None:
        seeds = list(road_seeds)
        bad = [s for s in seeds if isinstance(s, bool) or not isinstance(s, numbers.Integral)]
        if not seeds or bad:
            raise ValueError(f"road_seeds must be a non-empty sequence of ints, got {road_seeds!r}")
        return [int(s) for s in seeds]
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    return list(range(seed_base, seed_base + episodes))


def env_id_vehicle(env_id: str) -> str:
    """The vehicle name of an env id (``"quarter"`` for QuarterCar-v0 and -v1); a ValueError
    listing the ids for any other."""
    if env_id == ENV_ID:
        return "quarter"
    for vehicle, vehicle_id in ENV_IDS.items():
        if vehicle_id == env_id:
            return vehicle
    raise ValueError(f"env_id must be one of {list(SCORED_ENV_IDS)}, got {env_id!r}")


def resolve_params(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` with a ``params`` dict of field overrides turned into the vehicle's
    params class (its defaults with those fields replaced); other values unchanged.

    A ValueError names unknown fields and lists the allowed ones, e.g. for
    ``{"params": {"ms": 1200}}`` on HalfCar-v0: ``HalfCarParams(ms=1200.0, ...)``.
    """
    out = dict(env_kwargs)
    fields = out.get("params")
    if not isinstance(fields, Mapping):
        return out
    from gym_suspension.vehicles.registry import vehicle_spec

    cls = vehicle_spec(env_id_vehicle(env_id)).params
    unknown = sorted(set(fields) - set(cls.field_names()))
    if unknown:
        raise ValueError(
            f"params: unknown {cls.__name__} field(s) {unknown} for {env_id}; "
            f"allowed: {list(cls.field_names())}"
        )
    out["params"] = cls().replace(**dict(fields))
    return out


def markdown_row(cells: Sequence[str]) -> str:
    """One row of a Markdown table: ``| a | b |``."""
    return "| " + " | ".join(cells) + " |"


def markdown_header(titles: Sequence[str]) -> list[str]:
    """A Markdown table's header: its titles' row and the separator row."""
    return [markdown_row(titles), "|" + "---|" * len(titles)]


def jsonable(value: Any) -> Any:
    """``json.dumps``'s ``default``: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot serialise {type(value).__name__}")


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


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in --help; help that states its own default keeps it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.help and "default:" in action.help:
            return action.help
        return super()._get_help_string(action)


__all__ = [
    "ENV_IDS",
    "SCORED_ENV_IDS",
    "EVAL_SEED_BASE",
    "PAPER_LABELS",
    "PAPER_SET",
    "HelpFormatter",
    "check_selection",
    "env_id_vehicle",
    "env_items",
    "jsonable",
    "markdown_header",
    "markdown_row",
    "parse_env_items",
    "resolve_params",
    "road_seeds_of",
    "road_kwargs",
]
