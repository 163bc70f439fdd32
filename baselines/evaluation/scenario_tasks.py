"""Scenario yardsticks: J* and the transient metrics of three event roads.

The yardsticks of the training suite's scenario tasks (version 5 of
:data:`training.protocol.tasks.SUITE`, the same names and env kwargs): per scenario of
:data:`SCENARIOS` the exact clairvoyant optimum ``J*`` over that road and the transient
metrics (:mod:`baselines.evaluation.transients`) of passive, LQR, preview LQ and the
clairvoyant optimum (:func:`scenario_yardstick`).

- ``quarter-speed-bump``: the quarter car (``QuarterCar-v1``) over a round-top speed bump
  (75 mm over 3.7 m) at 10 m/s;
- ``half-speed-bump``: the half car over the same bump at 10 m/s;
- ``full-pothole``: the full car through a pothole (50 mm deep, 0.6 m long) under both
  tracks at 10 m/s.

Each road is the event alone (no random road), 10 m in, 150 m long (15 s: the passive
quarter car's body mode needs about 10 s to settle after the bump). Where ``J*`` needs
more force than the actuators' 2000 N (the pothole), ``J*_c``, the constrained optimum,
is the yardstick.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from baselines.evaluation.transient_figures import FIGURE_SET


@dataclass(frozen=True)
class ScenarioCase:
    """A vehicle and an event road: ``env_id`` with ``env_kwargs`` (holding ``road``)."""

    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""


_AT_10_M_S = {"speed": 10.0, "road_length": 150.0}
SCENARIOS: dict[str, ScenarioCase] = {
    "quarter-speed-bump": ScenarioCase(
        "gym_suspension/QuarterCar-v1",
        {"road": "speed_bump(at=10)", **_AT_10_M_S},
        "quarter car over a 75 mm, 3.7 m speed bump at 10 m/s",
    ),
    "half-speed-bump": ScenarioCase(
        "gym_suspension/HalfCar-v0",
        {"road": "speed_bump(at=10)", **_AT_10_M_S},
        "half car over a 75 mm, 3.7 m speed bump at 10 m/s",
    ),
    "full-pothole": ScenarioCase(
        "gym_suspension/FullCar-v0",
        {"road": "pothole(depth=0.05,length=0.6,at=10)", **_AT_10_M_S},
        "full car through a 50 mm deep, 0.6 m long pothole under both tracks at 10 m/s",
    ),
}
"""The scenarios, by name."""


def scenario_yardstick(
    name: str,
    controllers: tuple[str, ...] = FIGURE_SET,
    env_overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """J* and the transient metrics of the scenario ``name`` of :data:`SCENARIOS`.

    ``controllers`` are baselines of
    :func:`baselines.evaluation.controllers.baseline_controllers`; ``env_overrides``
    change the scenario's env keyword arguments (e.g. a shorter ``road_length`` in a
    test). Returns ``{"scenario", "env_id", "env_kwargs", "optimal_mean_cost" (J*/T),
    "constrained_mean_cost" (J*_c/T where J* needs more than ``max_force``, else None),
    "transients" (the evaluation's summary), "controllers": {NAME: {metric: mean}}}``
    with every metric of the evaluation (J/J*, the RMS columns, the transient metrics);
    where the limit binds ``clairvoyant_constrained`` (the J*_c replay) joins the rows.
    """
    from baselines.evaluation.controllers import baseline_controllers, limited_controllers
    from baselines.evaluation.vehicles import run_evaluation

    if name not in SCENARIOS:
        raise ValueError(f"name must be one of {sorted(SCENARIOS)}, got {name!r}")
    available = baseline_controllers()
    unknown = sorted(set(controllers) - set(available))
    if unknown or not controllers:
        raise ValueError(
            f"controllers must be baselines of {sorted(available)}, got {list(controllers)}"
        )
    case = SCENARIOS[name]
    kwargs = {**case.env_kwargs, **dict(env_overrides or {})}
    replay = {"clairvoyant_constrained": limited_controllers()["clairvoyant_constrained"]}
    document = run_evaluation(case.env_id, {n: available[n] for n in controllers}, kwargs,
                              episodes=1, limited=replay)  # fmt: skip
    (j_star,) = document["optimum"]["mean_cost"].values()
    constrained = document.get("constrained_optimum", {}).get("mean_cost", {})
    return {
        "scenario": name,
        "env_id": case.env_id,
        "env_kwargs": kwargs,
        "optimal_mean_cost": float(j_star),
        "constrained_mean_cost": next(iter(constrained.values()), None),
        "transients": document["transients"],
        "controllers": {
            n: {metric: stats["mean"] for metric, stats in metrics.items()}
            for n, metrics in document["controllers"].items()
        },
    }


__all__ = ["SCENARIOS", "ScenarioCase", "scenario_yardstick"]
