"""What every evaluation shares: the test roads, the env ids, the controller spec, Markdown.

A leaf of :mod:`baselines.evaluation`: the quarter car's evaluation
(:mod:`baselines.evaluation.quarter`), the family's (:mod:`baselines.evaluation.vehicles`),
their reports, figures and command lines all import it, and it imports none of them.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from gym_suspension import ENV_ID, FAMILY_ENV_IDS, VEHICLE_ENV_IDS
from gym_suspension.vehicles.registry import vehicle_of_env_id

EVAL_SEED_BASE = 1_000_000
"""Evaluation roads use seeds from here on; training never draws roads from them."""

ENV_IDS: dict[str, str] = dict(VEHICLE_ENV_IDS)
"""Vehicle name -> the family's first env id of every vehicle (``QuarterCar-v1`` for the
quarter, ``HalfCar-v0``, ...): the evaluation's ``--vehicle`` and the committed results."""

SCORED_ENV_IDS: tuple[str, ...] = tuple(sorted({ENV_ID, *FAMILY_ENV_IDS}))
"""Every env id the evaluations score: every version of the family's and ``QuarterCar-v0``."""

PolicyFactory = Callable[[gym.Env], Any]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller to evaluate: the observation mode it needs and how to build it."""

    obs_mode: str
    build: PolicyFactory
    label: str = ""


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
    """The vehicle name of an env id, any version (``"quarter"`` for QuarterCar-v0 and -v1,
    ``"half"`` for HalfCar-v0 and -v1); a ValueError listing the ids for any other."""
    if env_id == ENV_ID:
        return "quarter"
    vehicle = vehicle_of_env_id(env_id) if env_id in FAMILY_ENV_IDS else None
    if vehicle is not None:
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


def public(document: Mapping[str, Any]) -> dict[str, Any]:
    """``document`` without its private entries (keys starting with ``_``: trajectories,
    built policies), as metrics.json holds it."""
    return {k: v for k, v in document.items() if not k.startswith("_")}


def markdown_row(cells: Sequence[str]) -> str:
    """One row of a Markdown table: ``| a | b |``."""
    return "| " + " | ".join(cells) + " |"


def markdown_header(titles: Sequence[str]) -> list[str]:
    """A Markdown table's header: its titles' row and the separator row."""
    return [markdown_row(titles), "|" + "---|" * len(titles)]


class Progress:
    """A tqdm bar when tqdm is installed and wanted, else a quiet counter."""

    def __init__(self, total: int, enabled: bool) -> None:
        self._bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, desc="episodes", unit="ep")
            except ImportError:
                self._bar = None

    def update(self, n: int, name: str) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(name)
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


__all__ = [
    "ENV_IDS",
    "EVAL_SEED_BASE",
    "SCORED_ENV_IDS",
    "ControllerSpec",
    "PolicyFactory",
    "Progress",
    "env_id_vehicle",
    "markdown_header",
    "markdown_row",
    "public",
    "resolve_params",
    "road_seeds_of",
]
