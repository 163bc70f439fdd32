"""The reset option ``road`` given as a scenario: one episode on a road of the ``road=`` kind.

An episode drives the random road of its phases (a :class:`TrackRoads`) and, on each
track, a scenario (:mod:`gym_suspension.road.scenarios`): by default the configured one,
``config.scenario`` of the ``road=`` keyword. The reset option ``road`` takes, besides a
``TrackRoads`` of the env's spectrum (its phases, with the configured scenario), whatever
``road=`` takes (:mod:`gym_suspension.road.spec`: a ``Scenario``, a spec string, the path
of a measured profile, one per track), for that episode only:

- a spec string that names a random road (``"iso8608:C+bump(at=50)"``) drives the env's
  random road (drawn as usual) with its events; the random road must be the env's own
  (its spectrum fixes the model's harmonics and the observation units);
- anything else drives the scenario alone (the phases are drawn all the same, so the
  episode is bit for bit the one of an env built with ``road=`` that value).

The road must stay within the observation space's road bound (set at construction by the
env's road) when the observation holds road heights, and the nonlinear elements' step
(bump stops, unilateral tyres) drives random roads only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gym_suspension.road.scenarios import Scenario
from gym_suspension.road.spec import parse_road
from gym_suspension.validation import short_repr

SCENARIO_KINDS = (str, Path, Scenario)
"""What ``road=`` takes on a track (a spec string, a profile path, a Scenario)."""
ALLOWED = (
    "a TrackRoads of this env's spectrum (env.unwrapped.road_from_seed(seed)), or what the "
    "road= keyword takes: a Scenario, a spec string such as "
    "'bump(height=0.08,length=0.5,at=20)' or 'iso8608:C+bump(height=0.08,length=0.5,at=50)', "
    "the path of a .csv/.npy/.npz profile, or one of those per track"
)


@dataclass(frozen=True)
class EpisodeScenario:
    """An episode's scenario: each track's (a tuple, one per track; None: no events) and
    whether the random road is driven too."""

    tracks: tuple[Scenario, ...] | None
    random_road: bool


def configured_scenario(config: Any) -> EpisodeScenario:
    """The scenario of the env's ``road=`` keyword (none without it, on the random road)."""
    return EpisodeScenario(config.scenario, config.random_road)


def is_scenario_road(value: Any) -> bool:
    """Whether ``value`` is a road of the ``road=`` kind: a Scenario, a spec string, a path,
    or a non-empty list or tuple of those (one per track)."""
    if isinstance(value, SCENARIO_KINDS):
        return True
    return (isinstance(value, (list, tuple)) and len(value) > 0
            and all(isinstance(v, SCENARIO_KINDS) for v in value))  # fmt: skip


def road_bound(config: Any, scenario: EpisodeScenario) -> float:
    """An upper bound (m) of the road height an episode of ``scenario`` drives: the random
    road's ``sum a_j`` (if driven) plus the largest bound of a track's scenario."""
    random = np.sum(config.amplitudes) if scenario.random_road else 0.0  # |x_r| <= sum a_j
    tracks = scenario.tracks
    events = max((road.bound() for road in tracks), default=0.0) if tracks else 0.0
    return random + events


def wrong_road_kind(value: Any) -> TypeError:
    """The error of a reset option ``road`` of no kind the family's envs take."""
    return TypeError(f"reset option road must be {ALLOWED}; got {short_repr(value)}")


def reset_scenario(value: Any, config: Any, n_tracks: int) -> EpisodeScenario:
    """The :class:`EpisodeScenario` of the reset option ``road`` = ``value`` (a road of the
    ``road=`` kind, see :func:`is_scenario_road`) on an env of ``config``, or an error that
    names the option, shows the value and says what is allowed."""
    try:
        choice = parse_road(value, n_tracks)
    except ValueError as e:  # parse_road's messages start with "road ..."
        raise ValueError(f"reset option {e}") from None
    shown = short_repr(value)
    own = (config.road_standard, config.road_class)
    if choice.standard is not None and (choice.standard, choice.road_class) != own:
        raise ValueError(
            f"reset option road {shown} names the random road {choice.standard}:"
            f"{choice.road_class}, but this env's is {own[0]}:{own[1]} (its spectrum fixes the "
            f"model's harmonics and the observation units): name {own[0]}:{own[1]} or none, "
            f"or build the env with road={shown}"
        )
    scenario = EpisodeScenario(choice.tracks, choice.standard is not None or not choice.tracks)
    if config.nonlinear and scenario.tracks is not None:
        raise ValueError(
            f"reset option road {shown}: road scenarios are not available with bump_stops=True "
            "or tire_contact='unilateral' (their event-driven step integrates the random road "
            "only); give a TrackRoads, a road_seed, or a spec naming the random road alone"
        )
    _check_bound(config, scenario, shown)
    return scenario


def _check_bound(config: Any, scenario: EpisodeScenario, shown: str) -> None:
    """Refuse a road the observation space cannot hold (its heights are observed)."""
    observed = config.obs_mode == "preview" or config.road_in_state_obs
    limit = road_bound(config, configured_scenario(config))
    bound = road_bound(config, scenario)
    if observed and bound > limit:
        raise ValueError(
            f"reset option road {shown}: its heights reach {bound:.4g} m, beyond the "
            f"{limit:.4g} m the observation space holds (obs_mode={config.obs_mode!r} observes "
            f"the road; the env's road sets the bound): build the env with road={shown}, or "
            "one at least as high"
        )


def per_car_scenario_roads(value: Any, num_envs: int) -> list[Any] | None:
    """The vector env's reset option ``road`` as one entry per car when it is one road of
    the ``road=`` kind for every car, else None (a TrackRoads, or a sequence per car)."""
    if isinstance(value, SCENARIO_KINDS):
        return [value] * num_envs
    if is_scenario_road(value) and len(value) != num_envs:
        raise ValueError(
            f"reset option road must be one road or a sequence of {num_envs} (one per car: "
            f"a TrackRoads, a road of the road= kind, or None for a random road; a road "
            f"per track goes inside a car's entry), got {short_repr(value)}"
        )
    return None


__all__ = [
    "ALLOWED",
    "EpisodeScenario",
    "configured_scenario",
    "is_scenario_road",
    "per_car_scenario_roads",
    "reset_scenario",
    "road_bound",
    "wrong_road_kind",
]
