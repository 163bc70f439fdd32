"""The evaluation core every vehicle runs: the yardsticks of each test road and the paired rollouts.

Paired rollouts: every controller drives the same seeded roads
(``reset(options={"road_seed": s})``), each episode from the same start
(:data:`~baselines.evaluation.rollout.STARTS`). :func:`episode_yardsticks` gives each
road's clairvoyant optimum ``J*`` and, where ``max_force`` binds, ``J*_c``;
:func:`paired_rollouts` runs the controllers and measures every episode. The family's
document (:mod:`baselines.evaluation.vehicles`) and the quarter car's ``QuarterCar-v0``
document (:mod:`baselines.evaluation.quarter`) are both built from them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.evaluation.common import ControllerSpec, Progress, env_id_vehicle
from baselines.evaluation.controllers import is_semi_active
from baselines.evaluation.metrics import episode_metrics
from baselines.evaluation.rollout import (
    OptimumOf,
    Trajectory,
    optimum_summary,
    reset_on_road,
    rollout,
)
from baselines.policies import episode_optimum
from baselines.semi_active import ACTIVE_REFERENCES, active_twin_kwargs

EpisodeMetrics = Callable[[Trajectory, gym.Env], dict[str, float]]
ConstrainedOf = Callable[[gym.Env], Any]
"""``J*_c`` of a reset env's episode (an object with ``mean_cost``, ``solve_time`` and
``n_force_active``)."""


def episode_yardsticks(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    seeds: Sequence[int],
    start: str = "rest",
    *,
    optimum_of: OptimumOf = episode_optimum,
    constrained_of: ConstrainedOf | None = None,
) -> dict[str, Any]:
    """Per road seed ``J*`` (``optimum_of``) and, where ``max_force`` binds on some road, ``J*_c``.

    ``max_force`` binds when some force of ``J*`` exceeds its actuator's limit on some
    road; then ``J*_c`` (``constrained_of``, default
    :func:`baselines.constrained.vehicle_constrained_plan`) is computed once per road.
    Returns ``{"optimum": {seed: (J*/T, peak force)}, "binds":
    bool, "constrained": {seed: J*_c/T} (None unless binding), "solve_time_s": {seed: s},
    "n_force_active": {seed: forces at their limit}}``.
    """
    env = gym.make(env_id, obs_mode="state", **dict(env_kwargs))
    limits = env.unwrapped.config.max_forces
    optimum, binds = {}, False
    for seed in seeds:
        reset_on_road(env, seed, start)
        solution = optimum_of(env)
        optimum[seed] = optimum_summary(solution)
        forces = np.reshape(solution.forces, (-1, limits.size))
        binds = binds or bool(np.any(np.abs(forces) > limits))
    plans = {}
    if binds:
        if constrained_of is None:
            from baselines.constrained import vehicle_constrained_plan as constrained_of
        for seed in seeds:
            reset_on_road(env, seed, start)
            plans[seed] = constrained_of(env)
    env.close()
    return {
        "optimum": optimum,
        "binds": binds,
        "constrained": {s: p.mean_cost for s, p in plans.items()} if binds else None,
        "solve_time_s": {s: p.solve_time for s, p in plans.items()},
        "n_force_active": {s: p.n_force_active for s, p in plans.items()},
    }


def constrained_summary(yardsticks: Mapping[str, Any], seeds: Sequence[int]) -> dict[str, Any]:
    """``J*_c``, its solve time and its forces at the limits per road (string seeds), as
    metrics.json records them; ``yardsticks`` of :func:`episode_yardsticks` that bind."""
    return {
        "mean_cost": {str(s): yardsticks["constrained"][s] for s in seeds},
        "solve_time_s": {str(s): yardsticks["solve_time_s"][s] for s in seeds},
        "n_force_active": {str(s): yardsticks["n_force_active"][s] for s in seeds},
    }


@dataclass
class PairedRuns:
    """What :func:`paired_rollouts` measured: per controller its episodes' metrics, its
    built policy and (when kept) its trajectories; ``vehicle`` and ``config`` are those
    of the env asked for."""

    per_episode: dict[str, list[dict[str, float]]] = field(default_factory=dict)
    policies: dict[str, Any] = field(default_factory=dict)
    trajectories: dict[str, list[Trajectory]] = field(default_factory=dict)
    vehicle: Any = None
    config: Any = None


def paired_rollouts(
    env_id: str,
    controllers: Mapping[str, ControllerSpec],
    env_kwargs: Mapping[str, Any],
    seeds: Sequence[int],
    *,
    start: str = "rest",
    optimum: dict[int, tuple[float, float]] | None = None,
    constrained: Mapping[int, float] | None = None,
    progress: bool = False,
    metrics: EpisodeMetrics = episode_metrics,
    optimum_of: OptimumOf = episode_optimum,
    keep_trajectories: bool = False,
) -> PairedRuns:
    """Every controller on every road of ``seeds``, its episodes measured by ``metrics``.

    ``optimum`` (seed -> ``(J*/T, peak force)``) is read and completed (by ``optimum_of``); with
    ``constrained`` (seed -> J*_c/T) every episode gets ``constrained_ratio``. With
    semi-active dampers the active references drive the ideal-actuator twin.
    """
    if not controllers:
        raise ValueError("controllers must name at least one controller")
    optimum = {} if optimum is None else optimum
    semi = is_semi_active(env_kwargs)
    twin = active_twin_kwargs(env_id_vehicle(env_id), env_kwargs) if semi else env_kwargs
    runs = PairedRuns()
    bar = Progress(len(controllers) * len(seeds), progress)
    for name, spec in controllers.items():
        made = twin if semi and name in ACTIVE_REFERENCES else env_kwargs
        env = gym.make(env_id, obs_mode=spec.obs_mode, **made)
        if made is env_kwargs or runs.config is None:
            runs.vehicle, runs.config = env.unwrapped.vehicle, env.unwrapped.config
        policy = runs.policies[name] = spec.build(env)
        runs.per_episode[name], runs.trajectories[name] = [], []
        for seed in seeds:
            traj = rollout(
                env, policy, seed, start=start, optimum=optimum.get(seed), optimum_of=optimum_of
            )
            optimum[seed] = (traj.optimal_mean_cost, traj.optimal_peak_force)
            measured = metrics(traj, env)
            if constrained is not None:
                measured["constrained_ratio"] = measured["mean_cost"] / constrained[seed]
            runs.per_episode[name].append(measured)
            if keep_trajectories:
                runs.trajectories[name].append(traj)
            bar.update(1, name)
        env.close()
    bar.close()
    return runs


__all__ = [
    "ConstrainedOf",
    "EpisodeMetrics",
    "PairedRuns",
    "constrained_summary",
    "episode_yardsticks",
    "paired_rollouts",
]
