"""The ``road`` option: a random road, a scenario, or both, from one argument.

``road`` takes

- a :class:`~gym_suspension.road.scenarios.Scenario` (``scenarios.bump(...) +
  scenarios.step(...)``), on every track;
- a spec string: events joined by ``+``, each ``name(key=value, ...)`` with the keyword
  arguments of :mod:`gym_suspension.road.scenarios` (``"bump(height=0.08,length=0.5,at=20)"``),
  optionally after a random road ``"<standard>:<class>"`` (``"iso8608:C+bump(at=50)"``,
  ``"paper:D"``); without one the road is the scenario alone;
- the path of a measured profile (``.csv`` with ``distance,height`` rows in m, ``.npy`` or
  ``.npz``), also as a term of a spec string;
- a list with one of the above (no random road) per track, for vehicles whose tracks differ.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gym_suspension.road.random_phase import ROAD_STANDARDS, road_classes
from gym_suspension.road.scenarios import EVENTS, Scenario, load_profile

PROFILE_SUFFIXES = (".csv", ".npy", ".npz")
_EVENT = re.compile(r"^([a-z_]+)\((.*)\)$", re.DOTALL)


@dataclass(frozen=True)
class RoadChoice:
    """What a ``road`` option asks for: the random road (``standard``, ``road_class``; None
    for none) and the scenario of each track (None for none)."""

    standard: str | None
    road_class: str | None
    tracks: tuple[Scenario, ...] | None


def _usage(value: Any) -> str:
    text = value if isinstance(value, str) else repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return (
        f"road must be a Scenario, a spec string such as 'bump(height=0.08,length=0.5,at=20)' "
        f"or 'iso8608:C+bump(height=0.08,length=0.5,at=50)' (events: {sorted(EVENTS)}; random "
        f"roads: <standard>:<class> with standard in {ROAD_STANDARDS}), the path of a "
        f"{'/'.join(PROFILE_SUFFIXES)} profile, or one of those per track; got {text}"
    )


def _event(term: str) -> Scenario:
    """One event term ``name(key=value, ...)``, or a profile path."""
    if term.endswith(PROFILE_SUFFIXES):
        return load_profile(term)
    match = _EVENT.match(term)
    if match is None or match.group(1) not in EVENTS:
        raise ValueError(_usage(term))
    name, args = match.groups()
    kwargs: dict[str, Any] = {}
    for item in filter(None, (a.strip() for a in args.split(","))):
        key, sep, text = item.partition("=")
        try:
            value = ast.literal_eval(text.strip()) if sep else None
        except (ValueError, SyntaxError):
            value = None
        if not sep or value is None:
            raise ValueError(f"road event {term!r}: {item!r} is not key=number")
        kwargs[key.strip()] = value
    try:
        return EVENTS[name](**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"road event {term!r}: {e}") from None


def _random_part(term: str) -> tuple[str, str] | None:
    standard, sep, road_class = term.partition(":")
    if not sep or "(" in term:
        return None
    if standard not in ROAD_STANDARDS:
        raise ValueError(f"road {term!r}: a random road's standard is one of {ROAD_STANDARDS}")
    if road_class not in road_classes(standard):
        raise ValueError(
            f"road {term!r}: the {standard} classes are {road_classes(standard)}, "
            f"got {road_class!r}"
        )
    return standard, road_class


def parse_spec(spec: str) -> RoadChoice:
    """A spec string's random road and scenario (the same on every track)."""
    terms = [t.strip() for t in spec.split("+")]
    if not spec.strip() or not all(terms):
        raise ValueError(_usage(spec))
    random = _random_part(terms[0])
    events = terms[1:] if random else terms
    scenario = None
    for term in events:
        one = _event(term)
        scenario = one if scenario is None else scenario + one
    standard, road_class = random if random else (None, None)
    return RoadChoice(standard, road_class, None if scenario is None else (scenario,))


def _track_scenario(value: Any) -> Scenario:
    if isinstance(value, Scenario):
        return value
    if isinstance(value, Path):
        return load_profile(value)
    if isinstance(value, str):
        choice = parse_spec(value)
        if choice.standard is not None or choice.tracks is None:
            raise ValueError(f"road per track: each track takes a scenario, got {value!r}")
        return choice.tracks[0]
    raise ValueError(_usage(value))


def parse_road(value: Any, n_tracks: int) -> RoadChoice:
    """The :class:`RoadChoice` of a ``road`` option for a vehicle of ``n_tracks`` tracks."""
    if isinstance(value, Scenario | Path):
        return RoadChoice(None, None, (_track_scenario(value),) * n_tracks)
    if isinstance(value, str):
        choice = parse_spec(value)
        tracks = None if choice.tracks is None else choice.tracks * n_tracks
        return RoadChoice(choice.standard, choice.road_class, tracks)
    if isinstance(value, Sequence) and not isinstance(value, bytes):
        if len(value) != n_tracks:
            raise ValueError(
                f"road per track needs {n_tracks} entries (one per track), got {len(value)}"
            )
        return RoadChoice(None, None, tuple(_track_scenario(v) for v in value))
    raise ValueError(_usage(value))
