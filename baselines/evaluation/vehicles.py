"""The evaluation of every vehicle (QuarterCar-v1, the half car, full car, tracked vehicle,
and QuarterCar-v0 with family-only options): every baseline on paired roads, against J* and J*_c.

Paired rollouts (:mod:`baselines.evaluation.paired`): every controller drives the same
seeded roads (``reset(options={"road_seed": s})``). Each episode starts as the env starts
it, at rest on its road (``LinearVehicle.at_rest_on``: ``-A^-1 Eh r(0)``, what the quarter car's
``x = 0`` is in its deflection coordinates); ``start="flat"`` sets ``x0 = 0`` instead, a
body and wheels at height 0 on a road at ``r(0)`` (a step of up to a few centimetres under
each wheel at t = 0 for vehicles in absolute coordinates).

:func:`run_evaluation` returns the metrics document (``{"config", "designs",
"stationary_cost", "optimum", "controllers": {NAME: {metric: {mean, std, min, max}}},
"information_optimum", "section4", ...}``; J/J° and J° per observation mode:
:mod:`baselines.evaluation.information`); :mod:`baselines.evaluation.report` writes it and
:mod:`baselines.evaluation.figures` draws its figures.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from baselines.control import stationary_cost
from baselines.evaluation.common import (
    EVAL_SEED_BASE,
    ControllerSpec,
    env_id_vehicle,
    resolve_params,
    road_seeds_of,
)
from baselines.evaluation.controllers import (
    baseline_controllers,
    is_semi_active,
    limited_controllers,
    semi_active_evaluation_controllers,
)
from baselines.evaluation.information import information_columns, with_information
from baselines.evaluation.metrics import episode_metrics, measured_names, metric_names, summarize
from baselines.evaluation.paired import (
    PairedRuns,
    constrained_summary,
    episode_yardsticks,
    paired_rollouts,
)
from baselines.evaluation.paper import PAPER_SET, section4, stationary_section4_report
from baselines.evaluation.rollout import STARTS
from baselines.evaluation.transients import (
    road_has_events,
    transient_names,
    transient_summary,
    with_transients,
)
from baselines.policies import (
    FullInformationPolicy,
    LQRPolicy,
    PreviewPolicy,
    SkyhookPolicy,
)
from baselines.semi_active import semi_active_controllers


def selection(
    controllers: Mapping[str, ControllerSpec] | None,
    limited: Mapping[str, ControllerSpec] | None,
    env_kwargs: Mapping[str, Any] | None,
    references: bool = True,
) -> tuple[dict[str, ControllerSpec], dict[str, ControllerSpec]]:
    """``(controllers, limited)`` of an evaluation: those given, else the defaults.

    The defaults are every vehicle baseline and, when ``max_force`` binds, the
    :func:`~baselines.evaluation.controllers.limited_controllers` (only with the
    default controllers); with semi-active dampers the semi-active laws and references and
    none that joins (MPC etc. command forces, not dampings), and with ``references`` the
    clairvoyant semi-active best.
    """
    if is_semi_active(env_kwargs):
        controllers = dict(semi_active_evaluation_controllers() if controllers is None
                           else controllers)  # fmt: skip
        limited = {} if limited is None else limited
        if references:
            best = semi_active_controllers()["semi_active_best"]
            controllers.setdefault("semi_active_best", best)
    if limited is None and controllers is None:
        limited = limited_controllers()
    controllers = dict(baseline_controllers() if controllers is None else controllers)
    if not controllers:
        raise ValueError("controllers must name at least one controller")
    return controllers, dict(limited or {})


def run_evaluation(
    env_id: str,
    controllers: Mapping[str, ControllerSpec] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    episodes: int = 10,
    seed_base: int = EVAL_SEED_BASE,
    start: str = "rest",
    progress: bool = False,
    limited: Mapping[str, ControllerSpec] | None = None,
    references: bool = True,
    road_seeds: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Evaluate ``controllers`` (default: :func:`selection`) on ``episodes`` paired roads of
    ``env_id``: ``road_seeds`` if given, else ``episodes`` seeds from ``seed_base``.

    J/J* is over the clairvoyant optimum J* of each road and start. When ``max_force``
    binds (:func:`episode_yardsticks`), every controller also gets ``constrained_ratio``
    (J/J*_c, J*_c once per road) and the ``limited`` controllers join. With
    ``actuator="semi_active"`` J* is the active optimum, a lower bound, and
    ``sa_best_ratio`` (:func:`ratio_columns`) is over an upper reference; the true
    semi-active optimum lies between. On a road with events every controller also gets
    the transient metrics (:func:`add_transients`).

    Returns the metrics.json document (``"_policies"``: the built policies, for figures).
    """
    env_id_vehicle(env_id)  # a ValueError listing the ids for any other
    controllers, limited = selection(controllers, limited, env_kwargs, references)
    seeds = road_seeds_of(episodes, seed_base, road_seeds)
    kwargs = evaluation_kwargs(env_id, env_kwargs, start)
    began = time.perf_counter()
    yardsticks = episode_yardsticks(env_id, kwargs, seeds, start)
    if yardsticks["constrained"] is not None:  # the limited laws join, after the others
        controllers = {**controllers, **{k: v for k, v in limited.items() if k not in controllers}}
    optimum: dict[int, tuple[float, float]] = dict(yardsticks["optimum"])
    events = road_has_events(env_id, kwargs)
    runs = paired_rollouts(
        env_id, controllers, kwargs, seeds,
        start=start, optimum=optimum, constrained=yardsticks["constrained"], progress=progress,
        metrics=with_transients if events else episode_metrics, keep_trajectories=events,
    )  # fmt: skip
    per_episode = runs.per_episode
    semi = is_semi_active(kwargs)
    extra = transient_names(runs.vehicle) if events else ()
    measured = tuple(dict.fromkeys(metric_names(runs.vehicle) + extra))  # VDV in both
    names = ratio_columns(measured, per_episode, yardsticks["constrained"], semi)
    information = None
    if not semi:  # J° per obs mode: the active laws' information, not a damper's
        information = information_optimum(
            env_id, kwargs, seeds, start, runs, controllers, yardsticks
        )
        names = information_columns(names)
    document = evaluation_document(env_id, seeds, start, runs, names, controllers, optimum,
                                   time.perf_counter() - began)  # fmt: skip
    if information is not None:
        document["information_optimum"] = information
    add_references(document, runs.config, yardsticks, seeds, semi)
    if events:
        add_transients(document, runs)
    return document


def information_optimum(
    env_id: str,
    kwargs: Mapping[str, Any],
    seeds: Sequence[int],
    start: str,
    runs: Any,
    controllers: Mapping[str, ControllerSpec],
    yardsticks: Mapping[str, Any],
) -> dict[str, Any]:
    """J° of each observation mode on the evaluation's roads (:func:`with_information`),
    its law rolled out on the same roads when it is not among ``controllers``."""
    constrained = yardsticks["constrained"]
    optimum = dict(yardsticks["optimum"])
    return with_information(
        runs.per_episode, controllers, runs.policies, constrained is not None,
        lambda laws: paired_rollouts(
            env_id, laws, kwargs, seeds, start=start, optimum=optimum, constrained=constrained,
        ),
        baseline_controllers(),
    )  # fmt: skip


def evaluation_document(
    env_id: str,
    seeds: Sequence[int],
    start: str,
    runs: Any,
    names: Sequence[str],
    controllers: Mapping[str, ControllerSpec],
    optimum: Mapping[int, tuple[float, float]],
    wall_time_s: float,
) -> dict[str, Any]:
    """The metrics.json document of the paired ``runs`` (``"_policies"`` for figures)."""
    policies, config = runs.policies, runs.config
    return {
        "config": config_summary(env_id, config, seeds, start),
        "designs": design_summary(policies),
        "stationary_cost": stationary_costs(policies, config),
        "optimum": optimum_summary(optimum, seeds, config),
        "controllers": {
            name: summarize(eps, measured_names(names, eps))
            for name, eps in runs.per_episode.items()
        },  # fmt: skip
        "labels": {name: spec.label or name for name, spec in controllers.items()},
        "wall_time_s": wall_time_s,
        "_policies": policies,
    }


def evaluation_kwargs(
    env_id: str, env_kwargs: Mapping[str, Any] | None, start: str
) -> dict[str, Any]:
    """The env keyword arguments of an evaluation (``params`` resolved, no ``obs_mode``:
    each controller sets its own), after checking ``start``."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    kwargs = resolve_params(env_id, env_kwargs or {})
    kwargs.pop("obs_mode", None)
    return kwargs


def add_transients(document: dict[str, Any], runs: PairedRuns) -> None:
    """Add to ``document`` what an event road adds: ``"transients"``, the events' span,
    the settling rule and each station's travel ratio
    (:func:`baselines.evaluation.transients.transient_summary`; the transient metrics
    themselves are in ``"controllers"``), and ``"_trajectories"`` (the episodes of every
    controller, for :mod:`baselines.evaluation.transient_figures`)."""
    document["transients"] = transient_summary(runs.per_episode, runs.config, runs.vehicle)
    document["_trajectories"] = runs.trajectories


def ratio_columns(
    names: Sequence[str],
    per_episode: Mapping[str, list[dict[str, float]]],
    constrained: Mapping[int, float] | None,
    semi: bool,
) -> tuple[str, ...]:
    """The metrics ``names`` with the ratios of this evaluation after J/J*: J/J*_c when
    ``max_force`` binds, J/J_sa_best (added to every episode here) when a semi-active
    evaluation ran the clairvoyant semi-active best."""
    names = tuple(names)
    if constrained is not None:
        names = (*names[:2], "constrained_ratio", *names[2:])
    if semi and "semi_active_best" in per_episode:
        best = [ep["mean_cost"] for ep in per_episode["semi_active_best"]]
        for runs in per_episode.values():
            for ep, reference in zip(runs, best, strict=True):
                ep["sa_best_ratio"] = ep["mean_cost"] / reference
        names = (*names[:2], "sa_best_ratio", *names[2:])
    return names


def stationary_costs(policies: Mapping[str, Any], config: Any) -> dict[str, float]:
    """The exact mean stage cost on the road spectrum of every policy with a linear,
    time-invariant law (:func:`baselines.control.stationary_cost`)."""
    model = config.vehicle_model
    stationary = {}
    for name, policy in policies.items():
        law = getattr(policy, "linear_law", None)
        if law is not None:
            stationary[name] = stationary_cost(
                model, law[0], law[1], config.amplitudes, config.coherent_tracks
            )
    return stationary


def optimum_summary(
    optimum: Mapping[int, tuple[float, float]], seeds: Sequence[int], config: Any
) -> dict[str, Any]:
    """J* per road, its peak force over the roads, and whether that exceeds a limit."""
    peak = max(p for _, p in optimum.values())
    return {
        "mean_cost": {str(s): optimum[s][0] for s in seeds},
        "peak_force": peak,
        "max_force": [float(f) for f in config.max_forces],
        "exceeds_max_force": bool(peak > float(np.min(config.max_forces))),
    }


def add_references(
    document: dict[str, Any],
    config: Any,
    yardsticks: Mapping[str, Any],
    seeds: Sequence[int],
    semi: bool,
) -> None:
    """Add to ``document`` what qualifies its ratios: the semi-active references, J*_c
    per road when ``max_force`` binds, the nonlinear elements, and the paper's Section 4
    when its controllers ran."""
    if semi:
        best_policy = document["_policies"].get("semi_active_best")
        document["semi_active"] = {
            "damping_range": list(config.damping_range),
            "passive_damping": [float(b) for b in config.damper.passive_damping],
            "semi_active_best_solve_time_s": getattr(best_policy, "solve_times", []),
            "note": "J/J* (J/J*_c): over the active optimum, a lower bound; sa_best_ratio: "
            "over the clairvoyant semi-active best found, an upper reference; the true "
            "semi-active optimum lies between",
        }
    if yardsticks["constrained"] is not None:
        document["constrained_optimum"] = constrained_summary(yardsticks, seeds)
    if config.nonlinear:
        document["nonlinear"] = nonlinear_summary(config)
    if all(name in document["controllers"] for name in PAPER_SET):
        document["section4"] = section4(document)
        document["section4_stationary"] = stationary_section4_report(config)


def nonlinear_summary(config: Any) -> dict[str, Any]:
    """The nonlinear elements of an evaluation: J* (J*_c) is then a linear reference only."""
    return {
        "bump_stops": bool(config.bump_stops),
        "bump_stop_stiffness": None if not config.bump_stops else list(config.bump_stop_stiffness),
        "rattle_space": float(config.rattle_space),
        "tire_contact": config.tire_contact,
        "note": "J* and J*_c are optima of the LINEAR vehicle (no bump stops, a tyre that can "
        "pull): a linear reference, not a bound; the rollouts run through the nonlinear step",
    }


def config_summary(env_id: str, config: Any, seeds: Sequence[int], start: str) -> dict[str, Any]:
    """The settings of an evaluation, as metrics.json records them."""
    w = config.cost_weights
    v = config.description
    return {
        "env_id": env_id,
        "vehicle": v.name,
        "params": {k: getattr(config.params, k) for k in config.params.field_names()},
        "states": list(v.states),
        "outputs": list(v.outputs),
        "road_standard": config.road_standard,
        "road_class": config.road_class,
        "speed": config.speed,
        "road_length": config.road_length,
        "n_harmonics": config.n_harmonics,
        "dt": config.dt,
        "max_force": [float(f) for f in config.max_forces],
        "track_coherence": config.track_coherence,
        "cost_weights": {k: getattr(w, k) for k in
                         ("body_acc", "pitch_acc", "roll_acc", "susp_defl", "tire_defl", "force")},
        "preview_distance": config.preview_distance,
        "preview_points": config.preview_points,
        "episode_steps": config.n_episode_steps,
        "start": start,
        "road_seeds": [int(s) for s in seeds],
    }  # fmt: skip


def design_summary(policies: Mapping[str, Any]) -> dict[str, Any]:
    """What the designs are: skyhook c, LQR poles, Theorem 1's conditions, preview steps."""
    out: dict[str, Any] = {}
    for name, p in policies.items():
        design = getattr(p, "design", None)
        if isinstance(p, SkyhookPolicy):
            out[name] = {"damping_N_s_per_m": p.damping}
        elif isinstance(p, FullInformationPolicy) and p.form != "discrete":
            out[name] = {
                "alpha": design.alpha,
                "form": design.form,
                "finite_horizon_limit": design.finite_horizon_limit,
                "max_real_closed_loop_pole": float(np.max(design.poles.real)),
                "sylvester_residual": design.residual,
            }
        elif isinstance(p, PreviewPolicy):
            out[name] = {"known_steps": design.steps, "preview_points": int(design.offsets.size)}
        elif isinstance(p, LQRPolicy):
            poles = np.asarray(design.poles)
            out[name] = (
                {"spectral_radius": float(np.max(np.abs(poles)))}
                if design.discrete
                else {"max_real_closed_loop_pole": float(np.max(poles.real))}
            )
            out[name]["uses_road_heights"] = p.road
    return out


__all__ = [
    "add_references",
    "add_transients",
    "evaluation_kwargs",
    "config_summary",
    "design_summary",
    "nonlinear_summary",
    "optimum_summary",
    "ratio_columns",
    "run_evaluation",
    "selection",
    "stationary_costs",
]
