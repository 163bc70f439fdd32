"""The quarter car's ``QuarterCar-v0`` document: its table, J*, J*_c and Theorem 1.

The paired rollouts and yardsticks are every vehicle's (:mod:`baselines.evaluation.paired`);
what is the quarter car's own is its metric set
(:data:`~baselines.evaluation.metrics.METRICS`), its optima on the plain quarter-car
matrices (:func:`quarter_optimum`; J*_c by :func:`baselines.constrained.constrained_plan`),
its configuration summary and the paper's Theorem 1 report. :func:`run_evaluation`
returns the metrics document (what ``metrics.json`` holds: ``{"config", "theorem1",
"controllers": {NAME: {metric: {mean, std, min, max}}}, ...}``);
:mod:`baselines.evaluation.report` writes it, :mod:`baselines.evaluation.cli` is its
command line. Every other vehicle, and the quarter car with family-only options, has
:mod:`baselines.evaluation.vehicles`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.constrained import constrained_plan
from baselines.evaluation.common import (
    EVAL_SEED_BASE,
    ControllerSpec,
    resolve_params,
    road_seeds_of,
)
from baselines.evaluation.controllers import quarter_controllers
from baselines.evaluation.information import information_columns, with_information
from baselines.evaluation.metrics import (
    METRICS,
    measured_names,
    quarter_episode_metrics,
    summarize,
)
from baselines.evaluation.paired import (
    PairedRuns,
    constrained_summary,
    episode_yardsticks,
    paired_rollouts,
)
from baselines.riccati import ClairvoyantSolution, matrix_clairvoyant_optimum
from gym_suspension import ENV_ID
from gym_suspension.envs.quarter_config import make_quarter_config


def run_evaluation(
    controllers: Mapping[str, ControllerSpec],
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    episodes: int = 10,
    seed_base: int = EVAL_SEED_BASE,
    progress: bool = True,
    keep_trajectories: bool = False,
    limited: Mapping[str, ControllerSpec] | None = None,
    road_seeds: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Evaluate ``controllers`` on ``episodes`` paired roads; the metrics.json document.

    The roads are ``road_seeds`` if given, else ``episodes`` consecutive seeds from
    ``seed_base`` (:func:`baselines.evaluation.common.road_seeds_of`). The paired rollouts
    and yardsticks are every vehicle's (:mod:`baselines.evaluation.paired`), measured by
    :func:`~baselines.evaluation.metrics.quarter_episode_metrics`, with the table's own
    optima: :func:`quarter_optimum` and :func:`baselines.constrained.constrained_plan`.

    When ``max_force`` binds, every controller also gets ``constrained_ratio`` (J/J*_c, J*_c
    once per road) and the ``limited`` controllers (e.g. ``quarter_limited_controllers``) join.
    """
    env_kwargs = resolve_params(ENV_ID, env_kwargs or {})
    env_kwargs.pop("obs_mode", None)
    seeds = road_seeds_of(episodes, seed_base, road_seeds)
    config = make_quarter_config(env_kwargs)  # validates before any rollout
    start = time.perf_counter()
    yardsticks = episode_yardsticks(
        ENV_ID, env_kwargs, seeds, optimum_of=quarter_optimum, constrained_of=constrained_plan
    )
    constrained = yardsticks["constrained"]
    names: tuple[str, ...] = METRICS
    if constrained is not None:
        controllers = {**controllers, **{k: v for k, v in (limited or {}).items()
                                         if k not in controllers}}  # fmt: skip
        names = (*METRICS[:2], "constrained_ratio", *METRICS[2:])
    runs = paired_rollouts(
        ENV_ID, controllers, env_kwargs, seeds,
        optimum=dict(yardsticks["optimum"]), constrained=constrained, progress=progress,
        metrics=quarter_episode_metrics, optimum_of=quarter_optimum,
        keep_trajectories=keep_trajectories,
    )  # fmt: skip
    information = quarter_information_optimum(env_kwargs, seeds, runs, controllers, yardsticks)
    names = information_columns(names)
    document: dict[str, Any] = {
        "config": config_summary(config, seeds),
        "theorem1": theorem1_report(config),
        "controllers": {
            name: summarize(eps, measured_names(names, eps))
            for name, eps in runs.per_episode.items()
        },  # fmt: skip
        "labels": {name: spec.label or name for name, spec in controllers.items()},
        "wall_time_s": time.perf_counter() - start,
        "information_optimum": information,
    }
    if constrained is not None:
        document["constrained_optimum"] = constrained_summary(yardsticks, seeds)
    if keep_trajectories:
        document["_trajectories"] = runs.trajectories
    return document


def quarter_information_optimum(
    env_kwargs: Mapping[str, Any],
    seeds: Sequence[int],
    runs: PairedRuns,
    controllers: Mapping[str, ControllerSpec],
    yardsticks: Mapping[str, Any],
) -> dict[str, Any]:
    """J° of each observation mode on the table's roads (:func:`with_information`), its law
    rolled out on the same roads when it is not among ``controllers``."""
    constrained = yardsticks["constrained"]
    return with_information(
        runs.per_episode, controllers, runs.policies, constrained is not None,
        lambda laws: paired_rollouts(
            ENV_ID, laws, env_kwargs, seeds, optimum=dict(yardsticks["optimum"]),
            constrained=constrained, metrics=quarter_episode_metrics, optimum_of=quarter_optimum,
        ),
        quarter_controllers(),
    )  # fmt: skip


def quarter_optimum(env: gym.Env) -> ClairvoyantSolution:
    """``J*`` of a ``QuarterCar-v0`` episode on its plain quarter-car matrices.

    The table's yardstick since v0: the optimum of :func:`baselines.policies.episode_optimum`
    to rounding (about 1e-16 relative), kept so that the table's J/J* columns stay what they
    were to the last digit (J*_c likewise: :func:`baselines.constrained.constrained_plan`).
    """
    u = env.unwrapped
    m = u.model
    d = u.episode_inputs.disturbance[: u.n_episode_steps]
    return matrix_clairvoyant_optimum(m.Ad, m.Bd, m.Q, m.R, m.N, d, u.state)


def quarter_rollouts(
    controllers: Mapping[str, ControllerSpec],
    env_kwargs: Mapping[str, Any],
    road_seeds: Sequence[int],
    *,
    progress: bool = False,
    keep_trajectories: bool = False,
) -> PairedRuns:
    """Paired rollouts of ``QuarterCar-v0`` on ``road_seeds``, measured by its table's
    metrics (:func:`~baselines.evaluation.metrics.quarter_episode_metrics`)."""
    return paired_rollouts(
        ENV_ID, controllers, env_kwargs, road_seeds,
        progress=progress, metrics=quarter_episode_metrics, optimum_of=quarter_optimum,
        keep_trajectories=keep_trajectories,
    )  # fmt: skip


def theorem1_report(config: Any, alphas: Sequence[float] = (0.0, 1.0)) -> dict[str, Any]:
    """Existence of the stationary feedforward and of its finite-horizon limit per alpha.

    NOTES.md item 6: P2 exists and is unique when no eigenvalue of (A + aI - S P1) is
    minus one of (G + aI); it is the limit of the finite-horizon solution when
    Re eig(A - S P1) < -2 alpha.
    """
    from baselines.lq import exact_feedforward
    from gym_suspension.road.random_phase import exosystem_matrices

    m = config.model
    G, F = exosystem_matrices(config.frequencies)
    report = {}
    for alpha in alphas:
        design = exact_feedforward(m.A, m.B, m.D, G, F, m.Q, m.R, m.N, alpha=alpha)
        poles = np.asarray(design.poles)
        report[f"alpha={alpha:g}"] = {
            "exists": bool(design.exists),
            "finite_horizon_limit": bool(design.finite_horizon_limit),
            "max_real_closed_loop_pole": float(np.max(poles.real)),
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in poles],
        }
    return report


def config_summary(config: Any, seeds: Sequence[int]) -> dict[str, Any]:
    """The settings of a quarter-car evaluation, as metrics.json records them."""
    w = config.cost_weights
    return {
        "params": {k: getattr(config.params, k) for k in config.params.field_names()},
        "road_standard": config.road_standard,
        "road_class": config.road_class,
        "speed": config.speed,
        "road_length": config.road_length,
        "n_harmonics": config.n_harmonics,
        "dt": config.dt,
        "max_force": config.max_force,
        "cost_weights": {
            "body_acc": w.body_acc,
            "susp_defl": w.susp_defl,
            "tire_defl": w.tire_defl,
            "force": w.force,
        },
        "reward_scale": config.reward_scale,
        "preview_distance": config.preview_distance,
        "preview_points": config.preview_points,
        "param_ranges": config.param_ranges,
        "episode_steps": config.n_episode_steps,
        "road_seeds": [int(s) for s in seeds],
    }


__all__ = [
    "config_summary",
    "quarter_optimum",
    "quarter_rollouts",
    "run_evaluation",
    "theorem1_report",
]
