"""The vector env's reset options, checked: what each vehicle's new episode starts from.

:func:`parse_vector_options` turns ``reset(options=...)`` of
:class:`~gym_suspension.envs.vector.VehicleVectorEnv` into a :class:`ResetRequest`
(the start states, each vehicle's road, the vehicles to reset), refusing anything else
with an error that names the option, the value and what is allowed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.checks import check_option_keys, check_road_seeds, check_x0
from gym_suspension.envs.reset_road import (
    EpisodeScenario,
    is_scenario_road,
    per_car_scenario_roads,
)
from gym_suspension.validation import short_repr

FloatArray = npt.NDArray[np.float64]
VECTOR_RESET_OPTIONS = ("x0", "road", "road_seed", "reset_mask")

Road = None | int | FloatArray
"""One vehicle's road at a reset: None (drawn from the env's generator), an int (a road
seed, as the single env's ``road_seed``) or its phases (n_tracks, h)."""


@dataclass(frozen=True)
class ResetRequest:
    """What a reset starts: ``x0`` (n, num_envs) or None (each vehicle at rest on its
    road), one :data:`Road` per vehicle, ``mask`` (bool (num_envs,): reset only those
    vehicles) or None (all), and each vehicle's scenario (None: the configured one; None
    for the list: every vehicle's)."""

    x0: FloatArray | None
    roads: list[Road]
    mask: npt.NDArray[np.bool_] | None
    scenarios: list[EpisodeScenario | None] | None = None


def parse_vector_options(options: Any, num_envs: int, n_states: int, kind: type,
                         check_road: Callable[[Any], FloatArray],
                         check_scenario: Callable[[Any], EpisodeScenario] | None = None,
                         ) -> ResetRequest:  # fmt: skip
    """The :class:`ResetRequest` of ``options``, or a clear error.

    ``x0`` is (n_states,) or (num_envs, n_states); ``road`` one road of type ``kind`` or
    a sequence of num_envs (a ``kind`` or None each), each turned into its phases by
    ``check_road``; with ``check_scenario``, a road of the ``road=`` kind too
    (:func:`~gym_suspension.envs.reset_road.is_scenario_road`: one for every vehicle, or
    one vehicle's entry), turned into its scenario by ``check_scenario``; ``road_seed`` an
    int or a sequence of num_envs (an int >= 0 or None each); ``reset_mask`` bool
    (num_envs,) with at least one True.
    """
    options = check_option_keys(options, VECTOR_RESET_OPTIONS)
    n = num_envs
    x0 = None
    if options.get("x0") is not None:
        given = check_x0(options["x0"], n_states, n)
        x0 = np.empty((n_states, n))
        x0[:] = given.T if given.ndim == 2 else given[:, None]
    road, seed = options.get("road"), options.get("road_seed")
    if road is not None and seed is not None:
        raise ValueError("give at most one of the reset options 'road' and 'road_seed'")
    roads: list[Road] = [None] * n
    scenarios: list[EpisodeScenario | None] | None = None
    if road is not None and check_scenario is not None:
        items = per_car_scenario_roads(road, n) or per_car_roads(road, kind, n, True)
        scenarios = car_scenarios(items, check_scenario)
        roads = [None if r is None or is_scenario_road(r) else check_road(r) for r in items]
    elif road is not None:
        roads = [None if r is None else check_road(r) for r in per_car_roads(road, kind, n)]
    elif seed is not None:
        roads = list(check_road_seeds(seed, n))
    mask = check_reset_mask(options.get("reset_mask"), n)
    return ResetRequest(x0, roads, mask, scenarios)


def per_car_roads(value: Any, kind: type, n: int, scenarios: bool = False) -> list[Any]:
    """The reset option ``road`` as one entry per vehicle (one road repeated, or the list);
    ``scenarios``: the env takes roads of the ``road=`` kind too (the error says so)."""
    if isinstance(value, kind):
        return [value] * n
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != n:
        also = (
            "; or a road of the road= kind (a Scenario, a spec string, a profile path) for "
            "every car or as a car's entry" * scenarios
        )
        raise ValueError(
            f"reset option road must be one {kind.__name__} or a sequence of {n} (one per "
            f"car: a {kind.__name__}, or None for a random road){also}, got {short_repr(value)}"
        )
    return list(value)


def car_scenarios(
    items: list[Any], check_scenario: Callable[[Any], EpisodeScenario]
) -> list[EpisodeScenario | None]:
    """Each car's scenario of its ``road`` entry (None: not of the ``road=`` kind); one
    entry given for many cars (the same object) is checked once and shared."""
    parsed: dict[int, EpisodeScenario] = {}
    out: list[EpisodeScenario | None] = []
    for item in items:
        if not is_scenario_road(item):
            out.append(None)
            continue
        if id(item) not in parsed:
            parsed[id(item)] = check_scenario(item)
        out.append(parsed[id(item)])
    return out


def check_reset_mask(value: Any, n: int) -> npt.NDArray[np.bool_] | None:
    """The reset option ``reset_mask`` as a bool (n,) array (None when not given)."""
    if value is None:
        return None
    mask = np.asarray(value)
    if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
        raise ValueError(
            f"reset option reset_mask must be a bool array of shape ({n},) with at "
            f"least one True, got {short_repr(value)}"
        )
    return mask
