"""Transient metrics of an episode over a road with events (a bump, a pothole, a kerb).

On a road scenario (:mod:`gym_suspension.road.scenarios`) engineers read the response
to the event, not an RMS over the road. Per episode (:func:`transient_metrics`):

- ``peak_<body>``: the peak ``|a|`` of every body acceleration the vehicle has over the
  episode: ``peak_heave_acc`` (m/s², the quarter car's ``body_acc``), ``peak_pitch_acc``
  and ``peak_roll_acc`` (rad/s²);
- ``vdv_heave``: the vibration dose value of the heave acceleration, ISO 2631-1 Wk
  weighted (m/s^1.75, :func:`gym_suspension.comfort.vdv`);
- ``settling_time``: seconds from the end of the last event (:func:`event_span`) until
  the heave acceleration stays within the band ``max(5 % of its peak |a|, 0.05 m/s²)``
  to the end of the episode (:func:`settling_time`); NaN when it has not settled at least
  0.5 s before the episode ends (on a random road it need not settle at all);
- ``peak_travel_ratio``: the largest ``max |suspension deflection| / rattle_space`` over
  the stations (1 reaches the bump stops); every station's ratio is
  :func:`travel_ratios`;
- ``airborne_time``: seconds with at least one wheel off the road (the env's
  ``info["tire_liftoff"]`` flags) when ``tire_contact="unilateral"``, else 0 (a bilateral
  tyre never leaves the road).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from baselines.evaluation.metrics import episode_metrics
from baselines.evaluation.rollout import Trajectory

FloatArray = npt.NDArray[np.float64]

SETTLING_FRACTION = 0.05
"""The settling band as a fraction of the peak ``|a|``."""
SETTLING_FLOOR = 0.05
"""The narrowest settling band (m/s²): below it the band would be numerical noise."""
SETTLING_HOLD = 0.5
"""Seconds the signal must stay in its band before the record ends to count as settled
(a slow oscillation that merely crosses zero at the end has not settled)."""

BODY_PEAKS = {"body_acc": "peak_heave_acc", "pitch_acc": "peak_pitch_acc",
              "roll_acc": "peak_roll_acc"}  # fmt: skip
"""Output kind of a body acceleration -> the name of its peak."""
TRANSIENT_TAIL = ("vdv_heave", "settling_time", "peak_travel_ratio", "airborne_time")
"""The transient metrics after the peaks, every vehicle the same."""


def _signal(values: npt.ArrayLike, name: str) -> FloatArray:
    array = np.asarray(values)
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be a real numeric array, got dtype {array.dtype}")
    array = array.astype(float)
    if array.ndim != 1 or array.size < 1 or not np.all(np.isfinite(array)):
        raise ValueError(
            f"{name} must be a finite 1-d array with at least one sample, got shape {array.shape}"
        )
    return array


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def peak_abs(values: npt.ArrayLike) -> float:
    """The largest ``|value|`` of a 1-d signal (its units)."""
    return float(np.max(np.abs(_signal(values, "values"))))


def settling_time(
    acc: npt.ArrayLike,
    dt: float,
    event_end: float,
    *,
    fraction: float = SETTLING_FRACTION,
    floor: float = SETTLING_FLOOR,
    hold: float = SETTLING_HOLD,
) -> float:
    """Seconds after ``event_end`` until ``acc`` (sampled at ``k dt``) stays in its band.

    The band is ``max(fraction * peak |acc|, floor)`` (m/s² for an acceleration). With
    ``j`` the last sample outside the band, the signal has settled at ``(j + 1) dt``; the
    settling time is ``max(0, (j + 1) dt - event_end)`` (0 when no sample is outside).
    It is NaN (not settled within the record) when the samples after ``j`` span less
    than ``hold`` seconds: ``(N - 1) dt - (j + 1) dt < hold`` for ``N`` samples.
    """
    a = np.abs(_signal(acc, "acc"))
    dt = _positive("dt", dt)
    if isinstance(event_end, bool) or not isinstance(event_end, numbers.Real):
        raise TypeError(f"event_end must be a real number (s), got {type(event_end).__name__}")
    if not math.isfinite(event_end) or event_end < 0:
        raise ValueError(f"event_end must be finite and >= 0 s, got {event_end!r}")
    band = max(_positive("fraction", fraction) * float(np.max(a)), _positive("floor", floor))
    hold = _positive("hold", hold)
    outside = np.flatnonzero(a > band)
    if outside.size == 0:
        return 0.0
    settled_at = (outside[-1] + 1) * dt
    if (a.size - 1) * dt - settled_at < hold - 1e-9 * dt:
        return math.nan
    return max(0.0, settled_at - float(event_end))


def airborne_time(liftoff: npt.ArrayLike, dt: float, unilateral: bool) -> float:
    """Seconds with a wheel in the air: ``dt`` per step flagged in ``liftoff`` (a wheel off
    the road) with a unilateral tyre, else 0."""
    flags = np.asarray(liftoff)
    if flags.dtype != bool:
        raise TypeError(f"liftoff must be a boolean array of flags, got dtype {flags.dtype}")
    dt = _positive("dt", dt)
    return float(np.count_nonzero(flags) * dt) if unilateral else 0.0


def travel_ratios(susp_defl: npt.ArrayLike, rattle_space: float) -> FloatArray:
    """``max |deflection| / rattle_space`` per station: ``susp_defl`` (T, stations) in m."""
    defl = np.asarray(susp_defl, dtype=float)
    if defl.ndim == 1:
        defl = defl[:, None]
    if defl.ndim != 2 or defl.shape[0] < 1 or not np.all(np.isfinite(defl)):
        raise ValueError(
            f"susp_defl must be finite, (T,) or (T, stations) with T >= 1, got shape "
            f"{np.shape(susp_defl)}"
        )
    return np.max(np.abs(defl), axis=0) / _positive("rattle_space", rattle_space)


def event_extent(scenario: Any) -> tuple[float, float]:
    """``(first start, last end)`` in m of a scenario's events along the road; a piece
    that never ends (a kerb, the held end of a profile) ends where it starts."""
    pieces = getattr(scenario, "pieces", None)
    if not pieces:
        raise ValueError(f"scenario must be a Scenario with at least one event, got {scenario!r}")
    ends = [p.end if math.isfinite(p.end) else p.start for p in pieces]
    return float(min(p.start for p in pieces)), float(max(ends))


def event_span(config: Any, vehicle: Any) -> tuple[float, float]:
    """``(start, end)`` in s of an env's events: from the front contact reaching the first
    event to the rearmost contact leaving the last (``config.scenario``, one per track)."""
    scenarios = getattr(config, "scenario", None)
    if not scenarios:
        raise ValueError("the env's road has no events (config.scenario is None)")
    extents = [event_extent(s) for s in scenarios]
    rear = max(c.offset for c in vehicle.contacts)
    start = min(e[0] for e in extents) / config.speed
    return start, (max(e[1] for e in extents) + rear) / config.speed


def has_events(env: gym.Env) -> bool:
    """Whether the env's road holds events (a scenario on some track)."""
    return getattr(env.unwrapped.config, "scenario", None) is not None


def road_has_events(env_id: str, env_kwargs: Mapping[str, Any]) -> bool:
    """Whether the ``road`` option of ``env_kwargs`` holds events on ``env_id``'s vehicle
    (:func:`gym_suspension.road.spec.parse_road`); False without a ``road`` option."""
    road = env_kwargs.get("road")
    if road is None:
        return False
    from baselines.evaluation.common import env_id_vehicle
    from gym_suspension.road.spec import parse_road
    from gym_suspension.vehicles.registry import vehicle_spec

    spec = vehicle_spec(env_id_vehicle(env_id))
    return parse_road(road, spec.build(spec.params()).n_tracks).tracks is not None


def transient_names(vehicle: Any) -> tuple[str, ...]:
    """The transient metrics of ``vehicle``: a peak per body acceleration it has, then
    :data:`TRANSIENT_TAIL`."""
    peaks = tuple(name for kind, name in BODY_PEAKS.items() if kind in vehicle.output_kinds)
    return (*peaks, *TRANSIENT_TAIL)


def transient_metrics(traj: Trajectory, env: gym.Env) -> dict[str, float]:
    """The metrics of :func:`transient_names` for one episode on an event road, but for
    ``vdv_heave``: every family episode has it already
    (:func:`~baselines.evaluation.metrics.episode_metrics`)."""
    unwrapped = env.unwrapped
    config, vehicle, dt = unwrapped.config, unwrapped.vehicle, unwrapped.config.dt
    kinds = np.asarray(vehicle.output_kinds)
    out = {name: peak_abs(traj.outputs[:, kinds == kind].ravel())
           for kind, name in BODY_PEAKS.items() if kind in vehicle.output_kinds}  # fmt: skip
    heave = traj.outputs[:, int(np.flatnonzero(kinds == "body_acc")[0])]
    out["settling_time"] = settling_time(heave, dt, event_span(config, vehicle)[1])
    ratios = travel_ratios(traj.outputs[:, kinds == "susp_defl"], config.rattle_space)
    out["peak_travel_ratio"] = float(np.max(ratios))
    unilateral = config.tire_contact == "unilateral"
    out["airborne_time"] = airborne_time(np.asarray(traj.tire_liftoff, bool), dt, unilateral)
    return out


def station_travel_ratios(traj: Trajectory, env: gym.Env) -> dict[str, float]:
    """:func:`travel_ratios` of one episode by suspension-deflection output name."""
    vehicle, config = env.unwrapped.vehicle, env.unwrapped.config
    index = [i for i, k in enumerate(vehicle.output_kinds) if k == "susp_defl"]
    ratios = travel_ratios(traj.outputs[:, index], config.rattle_space)
    return {vehicle.outputs[i]: float(r) for i, r in zip(index, ratios, strict=True)}


STATION_PREFIX = "travel_ratio:"
"""Per-episode keys of every station's travel ratio (``travel_ratio:<output>``)."""


def with_transients(traj: Trajectory, env: gym.Env) -> dict[str, float]:
    """The family's :func:`~baselines.evaluation.metrics.episode_metrics`, then
    :func:`transient_metrics` and every station's travel ratio (``travel_ratio:<output>``)."""
    out = {**episode_metrics(traj, env), **transient_metrics(traj, env)}
    for station, ratio in station_travel_ratios(traj, env).items():
        out[STATION_PREFIX + station] = ratio
    return out


SETTLING_RULE = (
    f"seconds from the end of the last event (the rearmost contact leaving it) until the "
    f"heave acceleration stays within max({SETTLING_FRACTION:.0%} of its peak |a|, "
    f"{SETTLING_FLOOR} m/s²) to the end of the episode; never (null in metrics.json) when "
    f"not settled {SETTLING_HOLD} s before the episode ends in some episode"
)


def scenario_label(summary: Mapping[str, Any]) -> str:
    """The scenarios of a :func:`transient_summary`, each once (``"pothole"``, or
    ``"bump / pothole"`` where the tracks differ)."""
    return " / ".join(dict.fromkeys(summary["scenario"]))


def transient_summary(
    per_episode: Mapping[str, Sequence[Mapping[str, float]]], config: Any, vehicle: Any
) -> dict[str, Any]:
    """What qualifies the transient metrics of an evaluation: the events' span (s), the
    settling rule, the rattle space and, per controller, each station's mean
    ``max |deflection| / rattle_space`` over the episodes."""
    stations = {
        name: {k[len(STATION_PREFIX) :]: float(np.mean([ep[k] for ep in episodes]))
               for k in episodes[0] if k.startswith(STATION_PREFIX)}
        for name, episodes in per_episode.items()
    }  # fmt: skip
    return {
        "scenario": [s.name for s in config.scenario],
        "event_span_s": list(event_span(config, vehicle)),
        "settling_rule": SETTLING_RULE,
        "rattle_space": float(config.rattle_space),
        "tire_contact": config.tire_contact,
        "travel_ratio_per_station": stations,
    }


__all__ = [
    "BODY_PEAKS",
    "SETTLING_FLOOR",
    "SETTLING_HOLD",
    "SETTLING_FRACTION",
    "TRANSIENT_TAIL",
    "airborne_time",
    "event_extent",
    "event_span",
    "has_events",
    "SETTLING_RULE",
    "STATION_PREFIX",
    "road_has_events",
    "scenario_label",
    "transient_summary",
    "with_transients",
    "peak_abs",
    "settling_time",
    "station_travel_ratios",
    "transient_metrics",
    "transient_names",
    "travel_ratios",
]
