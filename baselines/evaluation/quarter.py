"""The quarter car's own evaluation (``QuarterCar-v0``): paired rollouts, J*, J*_c, Theorem 1.

:func:`run_evaluation` returns the metrics document (what ``metrics.json`` holds:
``{"config", "theorem1", "controllers": {NAME: {metric: {mean, std, min, max}}}, ...}``);
:mod:`baselines.evaluation.report` writes it, :mod:`baselines.evaluation.cli` is its
command line. The family's evaluation (every other vehicle, and the quarter car with
family-only options) is :mod:`baselines.evaluation.vehicles`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from baselines.evaluation.common import (
    EVAL_SEED_BASE,
    ControllerSpec,
    Progress,
    resolve_params,
    road_seeds_of,
)
from baselines.evaluation.metrics import episode_metrics, summarize, with_metric
from baselines.evaluation.rollout import Trajectory, make_env, rollout
from gym_suspension import ENV_ID
from gym_suspension.envs.quarter_config import make_quarter_config


def evaluate_controllers(
    controllers: Mapping[str, ControllerSpec],
    env_kwargs: Mapping[str, Any],
    road_seeds: Sequence[int],
    *,
    progress: bool = True,
    keep_trajectories: bool = False,
) -> tuple[dict[str, list[dict[str, float]]], dict[str, list[Trajectory]]]:
    """Run every controller on every road seed (paired); metrics per episode.

    Returns ``(metrics, trajectories)``: ``metrics[name]`` is a list with one dict per
    seed, ``trajectories[name]`` the rollouts when ``keep_trajectories``.
    """
    if not controllers:
        raise ValueError("controllers must name at least one controller")
    if len(road_seeds) == 0:
        raise ValueError("road_seeds must hold at least one seed")
    bar = Progress(len(controllers) * len(road_seeds), progress)
    metrics: dict[str, list[dict[str, float]]] = {}
    trajectories: dict[str, list[Trajectory]] = {}
    for name, spec in controllers.items():
        env = make_env(env_kwargs, spec.obs_mode)
        policy = spec.build(env)
        metrics[name] = []
        trajectories[name] = []
        for seed in road_seeds:
            traj = rollout(env, policy, int(seed))
            metrics[name].append(episode_metrics(traj, env))
            if keep_trajectories:
                trajectories[name].append(traj)
            bar.update(1, name)
        env.close()
    bar.close()
    return metrics, trajectories


def constrained_yardstick(env_kwargs: Mapping[str, Any], seeds: Sequence[int]) -> dict | None:
    """``J*_c`` per road seed when ``max_force`` binds on some road (None otherwise).

    It binds when some force of the unconstrained ``J*`` exceeds the limit; then
    :func:`baselines.constrained.constrained_plan` solves each road once. Returns
    ``{"mean_cost": {seed: J*_c/T}, "solve_time_s": {...}, "n_force_active": {...}}``.
    """
    from baselines.policies import optimal_plan

    env = make_env(env_kwargs, "state")
    limit = float(env.unwrapped.config.max_force)
    binds = False
    for seed in seeds:
        env.reset(seed=int(seed), options={"road_seed": int(seed)})
        if np.abs(optimal_plan(env).forces).max() > limit:
            binds = True
            break
    out = None
    if binds:
        from baselines.constrained import constrained_plan

        out = {"mean_cost": {}, "solve_time_s": {}, "n_force_active": {}}
        for seed in seeds:
            env.reset(seed=int(seed), options={"road_seed": int(seed)})
            plan = constrained_plan(env)
            out["mean_cost"][int(seed)] = plan.mean_cost
            out["solve_time_s"][int(seed)] = plan.solve_time
            out["n_force_active"][int(seed)] = plan.n_force_active
    env.close()
    return out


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
    ``seed_base`` (:func:`baselines.evaluation.common.road_seeds_of`).

    When ``max_force`` binds (:func:`constrained_yardstick`), every controller also gets
    ``constrained_ratio`` (J/J*_c, J*_c once per road) and the ``limited`` controllers
    (e.g. :func:`baselines.evaluation.controllers.limited_controllers`) join.
    """
    env_kwargs = resolve_params(ENV_ID, env_kwargs or {})
    env_kwargs.pop("obs_mode", None)
    seeds = road_seeds_of(episodes, seed_base, road_seeds)
    config = make_quarter_config(env_kwargs)  # validates before any rollout
    start = time.perf_counter()
    constrained = constrained_yardstick(env_kwargs, seeds)
    if constrained is not None:
        controllers = {**controllers, **{k: v for k, v in (limited or {}).items()
                                         if k not in controllers}}  # fmt: skip
    per_episode, trajectories = evaluate_controllers(
        controllers, env_kwargs, seeds, progress=progress, keep_trajectories=keep_trajectories
    )
    summaries = {name: summarize(eps) for name, eps in per_episode.items()}
    if constrained is not None:
        jc = [constrained["mean_cost"][s] for s in seeds]
        for name, eps in per_episode.items():
            ratios = [ep["mean_cost"] / j for ep, j in zip(eps, jc, strict=True)]
            summaries[name] = with_metric(summaries[name], "constrained_ratio", ratios)
    document: dict[str, Any] = {
        "config": config_summary(config, seeds),
        "theorem1": theorem1_report(config),
        "controllers": summaries,
        "labels": {name: spec.label or name for name, spec in controllers.items()},
        "wall_time_s": time.perf_counter() - start,
    }
    if constrained is not None:
        document["constrained_optimum"] = {
            key: {str(s): v for s, v in values.items()} for key, values in constrained.items()
        }
    if keep_trajectories:
        document["_trajectories"] = trajectories
    return document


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
    "constrained_yardstick",
    "evaluate_controllers",
    "run_evaluation",
    "theorem1_report",
]
