"""Evaluate every analytic baseline of the half car, full car or tracked vehicle.

    python -m baselines.evaluate --env-id gym_suspension/HalfCar-v0
    python -m baselines.evaluate --env-id gym_suspension/TrackedVehicle-v0 --episodes 5 --paper
    python -m baselines.vehicle_evaluate --env-id gym_suspension/FullCar-v0 --no-figures

Paired rollouts: every controller drives the same seeded roads
(``reset(options={"road_seed": s})``). Each episode starts as the env starts it, at rest
on its road (``LinearVehicle.at_rest_on``: ``-A^-1 Eh r(0)``, what the quarter car's
``x = 0`` is in its deflection coordinates); ``--start flat`` sets ``x0 = 0`` instead, a
body and wheels at height 0 on a road at ``r(0)`` (a step of up to a few centimetres under
each wheel at t = 0 for vehicles in absolute coordinates).

Writes ``metrics.json`` (``{"config", "designs", "stationary_cost", "optimum",
"controllers": {NAME: {metric: {mean, std, min, max}}}, "section4", ...}``),
``metrics.md``, with ``--paper`` also ``paper.md`` (the paper's Section 4 for this
vehicle), and the figures ``transmissibility.png`` and ``psd_heave_acc.png``
(``psd_body_acc.png`` for the quarter car; :mod:`baselines.vehicle_figures`) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import gym_suspension
from baselines.controllers import (
    is_semi_active,
    semi_active_evaluation_controllers,
    vehicle_controllers,
)
from baselines.controllers import vehicle_limited_controllers as limited_controllers
from baselines.evaluation_common import (
    EVAL_SEED_BASE,
    PAPER_LABELS,
    PAPER_SET,
    SCORED_ENV_IDS,
    HelpFormatter,
    check_selection,
    env_id_vehicle,
    env_items,
    jsonable,
    markdown_header,
    markdown_row,
    parse_env_items,
    resolve_params,
    road_kwargs,
    road_seeds_of,
)
from baselines.lq import continuous_lq
from baselines.rollout import ControllerSpec, Progress
from baselines.semi_active import ACTIVE_REFERENCES, active_twin_kwargs, semi_active_controllers
from baselines.user_policy import AgentLoader, add_policy_arguments, cli_controllers
from baselines.vehicle_control import (
    exosystem_feedforward,
    stationary_cost,
    stationary_rms,
    theorem1,
    vehicle_exosystem,
    without_pitch,
)
from baselines.vehicle_policies import (
    VehicleFullInformationPolicy,
    VehicleLQRPolicy,
    VehiclePreviewPolicy,
    VehicleSkyhookPolicy,
    episode_optimum,
)
from gym_suspension import comfort
from gym_suspension.physics.discrete import VehicleModel

FloatArray = npt.NDArray[np.float64]

VEHICLE_ENV_IDS: dict[str, str] = dict(gym_suspension.VEHICLE_ENV_IDS)
"""Vehicle name -> env id of the vehicles this module evaluates."""
STARTS = ("rest", "flat")
DEFAULTS: dict[str, Any] = {
    "road_standard": "paper",
    "road_class": "D",
    "speed": 20.0,
    "dt": 0.01,
    "road_length": 400.0,
}
"""The CLI's environment defaults: the quarter car's (the paper's Section 4)."""
PROG = "python -m baselines.evaluate"


def episode_yardsticks(
    env_id: str, env_kwargs: Mapping[str, Any], seeds: Sequence[int], start: str = "rest"
) -> dict[str, Any]:
    """Per road seed ``J*`` and, where ``max_force`` binds on some road, ``J*_c``.

    ``max_force`` binds when some force of ``J*`` exceeds its actuator's limit on some
    road; then ``J*_c`` (:func:`baselines.constrained.vehicle_constrained_plan`) is
    computed once per road. Returns ``{"optimum": {seed: (J*/T, peak force)}, "binds":
    bool, "constrained": {seed: J*_c/T} (None unless binding), "solve_time_s": {seed: s},
    "n_force_active": {seed: forces at their limit}}``.
    """
    env = gym.make(env_id, obs_mode="state", **dict(env_kwargs))
    limits = env.unwrapped.config.max_forces

    def reset(seed: int) -> None:
        options: dict[str, Any] = {"road_seed": int(seed)}
        if start == "flat":
            options["x0"] = np.zeros(env.unwrapped.vehicle.n_states)
        env.reset(seed=int(seed), options=options)

    optimum, binds = {}, False
    for seed in seeds:
        reset(seed)
        solution = episode_optimum(env)
        optimum[seed] = (solution.mean_cost, float(np.max(np.abs(solution.forces))))
        binds = binds or bool(np.any(np.abs(solution.forces) > limits))
    plans = {}
    if binds:
        from baselines.constrained import vehicle_constrained_plan

        for seed in seeds:
            reset(seed)
            plans[seed] = vehicle_constrained_plan(env)
    env.close()
    return {
        "optimum": optimum,
        "binds": binds,
        "constrained": {s: p.mean_cost for s, p in plans.items()} if binds else None,
        "solve_time_s": {s: p.solve_time for s, p in plans.items()},
        "n_force_active": {s: p.n_force_active for s, p in plans.items()},
    }


# ----- rollouts ---------------------------------------------------------------------------
@dataclass
class VehicleTrajectory:
    """One episode (each row the start of a step, SI units).

    ``outputs`` (T, p) in the vehicle's output order, ``force`` (T, m), ``cost`` (T,),
    flags (T,), and the episode's clairvoyant optimum (mean cost and peak force).
    """

    time: FloatArray
    outputs: FloatArray
    force: FloatArray
    cost: FloatArray
    bump_stop: npt.NDArray[np.bool_]
    tire_liftoff: npt.NDArray[np.bool_]
    optimal_mean_cost: float
    optimal_peak_force: float


def rollout(
    env: gym.Env,
    policy: Any,
    road_seed: int,
    *,
    start: str = "rest",
    optimum: tuple[float, float] | None = None,
) -> VehicleTrajectory:
    """One episode of ``policy`` on the road of ``road_seed``.

    ``optimum`` is the episode's ``(J*/T, peak force)`` if already known (it depends on
    the road and the start only); else it is computed here.
    """
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    options: dict[str, Any] = {"road_seed": int(road_seed)}
    if start == "flat":
        options["x0"] = np.zeros(env.unwrapped.vehicle.n_states)
    obs, _ = env.reset(seed=int(road_seed), options=options)
    u = env.unwrapped
    if optimum is None:
        solution = episode_optimum(env)
        optimum = (solution.mean_cost, float(np.max(np.abs(solution.forces))))
    v, T = u.vehicle, u.n_episode_steps
    outputs = np.empty((T, v.n_outputs))
    force = np.empty((T, v.n_inputs))
    cost = np.empty(T)
    bump = np.zeros(T, dtype=bool)
    lift = np.zeros(T, dtype=bool)
    steps = 0
    for k in range(T):
        action, _ = policy.predict(obs, state=None, episode_start=np.array([k == 0]))
        obs, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        outputs[k] = [info[name] for name in v.outputs]
        force[k] = info["force"]
        cost[k] = info["cost"]
        bump[k], lift[k] = info["bump_stop"], info["tire_liftoff"]
        steps = k + 1
        if terminated or truncated:
            break
    cut = slice(0, steps)
    return VehicleTrajectory(
        time=u.config.dt * np.arange(steps),
        outputs=outputs[cut],
        force=force[cut],
        cost=cost[cut],
        bump_stop=bump[cut],
        tire_liftoff=lift[cut],
        optimal_mean_cost=float(optimum[0]),
        optimal_peak_force=float(optimum[1]),
    )


BODY_METRICS = {"body_acc": "heave_acc", "pitch_acc": "pitch_acc", "roll_acc": "roll_acc"}


def metric_names(vehicle: Any) -> tuple[str, ...]:
    """The per-episode metrics of ``vehicle`` (body accelerations of its DOFs only)."""
    body = [f"rms_{BODY_METRICS[k]}" for k in BODY_METRICS if k in vehicle.output_kinds]
    return (
        "mean_cost",
        "optimality_ratio",
        *body,
        "wk_rms_heave_acc",
        "rms_susp_defl",
        "max_susp_defl",
        "rms_tire_defl",
        "rms_force",
        "max_force",
        "bump_stop_steps",
        "liftoff_steps",
    )


def episode_metrics(traj: VehicleTrajectory, vehicle: Any, dt: float) -> dict[str, float]:
    """Metrics of :func:`metric_names`: RMS over time and over every output of a kind."""
    y = traj.outputs
    kinds = np.asarray(vehicle.output_kinds)

    def of_kind(kind: str) -> FloatArray:
        return y[:, kinds == kind]

    mean_cost = float(np.mean(traj.cost))
    out = {"mean_cost": mean_cost, "optimality_ratio": mean_cost / traj.optimal_mean_cost}
    for kind, label in BODY_METRICS.items():
        if kind in vehicle.output_kinds:
            out[f"rms_{label}"] = float(comfort.rms(of_kind(kind).ravel()))
    heave = of_kind("body_acc")[:, 0]
    out["wk_rms_heave_acc"] = float(comfort.weighted_rms(heave, dt)) if heave.size > 1 else 0.0
    susp = of_kind("susp_defl")
    out.update(
        rms_susp_defl=float(np.sqrt(np.mean(susp**2))),
        max_susp_defl=float(np.max(np.abs(susp))),
        rms_tire_defl=float(np.sqrt(np.mean(of_kind("tire_defl") ** 2))),
        rms_force=float(np.sqrt(np.mean(traj.force**2))),
        max_force=float(np.max(np.abs(traj.force))),
        bump_stop_steps=float(np.sum(traj.bump_stop)),
        liftoff_steps=float(np.sum(traj.tire_liftoff)),
    )
    return out


def summarize(
    per_episode: Sequence[Mapping[str, float]], names: Sequence[str]
) -> dict[str, dict[str, float]]:
    """Mean, standard deviation (ddof 1), min and max over episodes of every metric."""
    out = {}
    for name in names:
        values = np.array([ep[name] for ep in per_episode], dtype=float)
        out[name] = {
            "mean": float(values.mean()),
            "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
            "min": float(values.min()),
            "max": float(values.max()),
        }
    return out


def _env_id(env_id: str) -> str:
    env_id_vehicle(env_id)  # a ValueError listing the ids for any other
    return env_id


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
    """Evaluate ``controllers`` (default all) on ``episodes`` paired roads of ``env_id``.

    The roads are ``road_seeds`` if given, else ``episodes`` consecutive seeds from
    ``seed_base`` (:func:`baselines.evaluation_common.road_seeds_of`).

    With ``actuator="semi_active"`` in ``env_kwargs`` the default controllers are
    :func:`semi_active_evaluation_controllers`; J/J* (and J/J*_c where ``max_force`` binds)
    is over the active optimum, a lower bound; with ``references`` (default) the
    clairvoyant semi-active best found (``semi_active_best``) joins and every controller
    gets ``sa_best_ratio`` (J over it), an upper reference. The true semi-active optimum
    lies between. The :data:`baselines.semi_active.ACTIVE_REFERENCES` run on the
    ideal-actuator twin of the same model (:func:`baselines.semi_active.active_twin_kwargs`).

    When ``max_force`` binds (:func:`episode_yardsticks`), every controller also gets
    ``constrained_ratio`` (J/J*_c, J*_c computed once per road) and the ``limited``
    controllers join (default with the default controllers: :func:`limited_controllers`).

    Returns the metrics.json document; ``document["_policies"]`` holds the built policies
    (for the figures).
    """
    env_id = _env_id(env_id)
    semi = is_semi_active(env_kwargs)
    if semi:
        controllers = dict(semi_active_evaluation_controllers() if controllers is None
                           else controllers)  # fmt: skip
        limited = {} if limited is None else limited  # MPC etc. command forces, not c
        if references:
            best = semi_active_controllers()["semi_active_best"]
            controllers.setdefault("semi_active_best", best)
    if limited is None and controllers is None:
        limited = limited_controllers()
    controllers = dict(vehicle_controllers() if controllers is None else controllers)
    if not controllers:
        raise ValueError("controllers must name at least one controller")
    seeds = road_seeds_of(episodes, seed_base, road_seeds)
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    kwargs = resolve_params(env_id, env_kwargs or {})
    kwargs.pop("obs_mode", None)
    began = time.perf_counter()
    yardsticks = episode_yardsticks(env_id, kwargs, seeds, start)
    optimum: dict[int, tuple[float, float]] = dict(yardsticks["optimum"])
    constrained = yardsticks["constrained"]
    if constrained is not None:
        for name, spec in (limited or {}).items():
            controllers.setdefault(name, spec)
    per_episode: dict[str, list[dict[str, float]]] = {}
    policies: dict[str, Any] = {}
    bar = Progress(len(controllers) * len(seeds), progress)
    vehicle = config = None
    twin = active_twin_kwargs(env_id_vehicle(env_id), kwargs) if semi else kwargs
    for name, spec in controllers.items():
        made = twin if semi and name in ACTIVE_REFERENCES else kwargs
        env = gym.make(env_id, obs_mode=spec.obs_mode, **made)
        if made is kwargs or config is None:
            vehicle, config = env.unwrapped.vehicle, env.unwrapped.config
        policy = spec.build(env)
        policies[name] = policy
        per_episode[name] = []
        for seed in seeds:
            traj = rollout(env, policy, seed, start=start, optimum=optimum.get(seed))
            optimum[seed] = (traj.optimal_mean_cost, traj.optimal_peak_force)
            metrics = episode_metrics(traj, vehicle, config.dt)
            if constrained is not None:
                metrics["constrained_ratio"] = metrics["mean_cost"] / constrained[seed]
            per_episode[name].append(metrics)
            bar.update(1, name)
        env.close()
    bar.close()
    names = metric_names(vehicle)
    if constrained is not None:
        names = (*names[:2], "constrained_ratio", *names[2:])
    if semi and "semi_active_best" in per_episode:
        best = [ep["mean_cost"] for ep in per_episode["semi_active_best"]]
        for runs in per_episode.values():
            for ep, reference in zip(runs, best, strict=True):
                ep["sa_best_ratio"] = ep["mean_cost"] / reference
        names = (*names[:2], "sa_best_ratio", *names[2:])
    model = config.vehicle_model
    stationary = {}
    for name, policy in policies.items():
        law = getattr(policy, "linear_law", None)
        if law is not None:
            stationary[name] = stationary_cost(
                model, law[0], law[1], config.amplitudes, config.coherent_tracks
            )
    peak = max(p for _, p in optimum.values())
    document: dict[str, Any] = {
        "config": config_summary(env_id, config, seeds, start),
        "designs": design_summary(policies),
        "stationary_cost": stationary,
        "optimum": {
            "mean_cost": {str(s): optimum[s][0] for s in seeds},
            "peak_force": peak,
            "max_force": [float(f) for f in config.max_forces],
            "exceeds_max_force": bool(peak > float(np.min(config.max_forces))),
        },
        "controllers": {name: summarize(eps, names) for name, eps in per_episode.items()},
        "labels": {name: spec.label or name for name, spec in controllers.items()},
        "wall_time_s": time.perf_counter() - began,
        "_policies": policies,
    }
    if semi:
        best_policy = policies.get("semi_active_best")
        document["semi_active"] = {
            "damping_range": list(config.damping_range),
            "passive_damping": [float(b) for b in config.damper.passive_damping],
            "semi_active_best_solve_time_s": getattr(best_policy, "solve_times", []),
            "note": "J/J* (J/J*_c): over the active optimum, a lower bound; sa_best_ratio: "
            "over the clairvoyant semi-active best found, an upper reference; the true "
            "semi-active optimum lies between",
        }
    if constrained is not None:
        document["constrained_optimum"] = {
            "mean_cost": {str(s): constrained[s] for s in seeds},
            "solve_time_s": {str(s): yardsticks["solve_time_s"][s] for s in seeds},
            "n_force_active": {str(s): yardsticks["n_force_active"][s] for s in seeds},
        }
    if config.nonlinear:
        document["nonlinear"] = nonlinear_summary(config)
    if all(name in document["controllers"] for name in PAPER_SET):
        document["section4"] = section4(document)
        document["section4_stationary"] = stationary_section4_report(config)
    return document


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
        if isinstance(p, VehicleSkyhookPolicy):
            out[name] = {"damping_N_s_per_m": p.damping}
        elif isinstance(p, VehicleFullInformationPolicy) and p.form != "discrete":
            out[name] = {
                "alpha": design.alpha,
                "form": design.form,
                "finite_horizon_limit": design.finite_horizon_limit,
                "max_real_closed_loop_pole": float(np.max(design.poles.real)),
                "sylvester_residual": design.residual,
            }
        elif isinstance(p, VehiclePreviewPolicy):
            out[name] = {"known_steps": design.steps, "preview_points": int(design.offsets.size)}
        elif isinstance(p, VehicleLQRPolicy):
            poles = np.asarray(design.poles)
            out[name] = (
                {"spectral_radius": float(np.max(np.abs(poles)))}
                if design.discrete
                else {"max_real_closed_loop_pole": float(np.max(poles.real))}
            )
            out[name]["uses_road_heights"] = p.road
    return out


def section4(document: Mapping[str, Any]) -> dict[str, Any]:
    """The paper's claim on this vehicle: does alpha = 1 beat alpha = 0?

    The paper's Section 4 says the proposed controller (alpha = 1) reduces the
    acceleration and the deflections more than the ordinary optimal one (alpha = 0) and
    needs less force. For each alpha = 1 form: the relative change of every RMS metric
    against the open loop, and per claim whether it holds (lower than alpha = 0).
    """
    c = document["controllers"]
    keys = [k for k in next(iter(c.values())) if k.startswith("rms_")]
    change = {
        name: {k: c[name][k]["mean"] / c["passive"][k]["mean"] - 1.0 for k in keys
               if k != "rms_force" and c["passive"][k]["mean"] > 0}
        for name in PAPER_SET[1:]
    }  # fmt: skip
    base = c["optimal_alpha0"]
    claims = {}
    for name in ("published_alpha1", "exact_alpha1"):
        mine = c[name]
        acc = [k for k in keys if k.endswith("_acc")]
        claims[name] = {
            "less_acceleration": {k: mine[k]["mean"] < base[k]["mean"] for k in acc},
            "less_suspension_deflection": mine["rms_susp_defl"]["mean"]
            < base["rms_susp_defl"]["mean"],
            "less_tyre_deflection": mine["rms_tire_defl"]["mean"] < base["rms_tire_defl"]["mean"],
            "less_force": mine["rms_force"]["mean"] < base["rms_force"]["mean"],
        }
    return {"change_vs_open_loop": change, "claims_vs_alpha0": claims}


STATIONARY_SECTION4 = {
    "passive": "open loop",
    "optimal_alpha0": "ordinary optimal (α = 0)",
    "published_alpha1": "α = 1 as published, t → ∞ (its feedforward faded: LQ α = 1)",
    "exact_alpha1": "α = 1, exact",
}


def stationary_section4(model: VehicleModel, amplitudes: FloatArray, coherent: bool = False):
    """Section 4 without start transients: exact stationary RMS of the laws on the road.

    The continuous Theorem 1 laws held over each step, analysed in the exact discrete
    closed loop (:func:`baselines.vehicle_control.stationary_rms`). The published alpha = 1
    law fades its feedforward by ``exp(-t)``; its stationary limit is the LQ with alpha = 1.
    Returns ``{name: {"rms_<kind>": ..., "rms_force": ..., "cost": ...}}``.
    """
    v = model.vehicle
    exo = vehicle_exosystem(model)
    laws: dict[str, Any] = {"passive": (None, None)}
    for name, alpha in (("optimal_alpha0", 0.0), ("exact_alpha1", 1.0)):
        design = theorem1(model, exo, alpha=alpha)
        laws[name] = (design.K, exosystem_feedforward(exo, design.Kw, v.n_tracks))
    laws["published_alpha1"] = (continuous_lq(v.A, v.B, model.Q, model.R, model.N, 1.0).K, None)
    kinds = np.asarray(v.output_kinds)
    out = {}
    for name in PAPER_SET:
        K, ff = laws[name]
        rms = stationary_rms(model, K, ff, amplitudes, coherent)
        y = rms["outputs"]
        entry = {}
        for kind, label in BODY_METRICS.items():
            if kind in v.output_kinds:
                entry[f"rms_{label}"] = float(np.sqrt(np.mean(y[kinds == kind] ** 2)))
        for kind in ("susp_defl", "tire_defl"):
            entry[f"rms_{kind}"] = float(np.sqrt(np.mean(y[kinds == kind] ** 2)))
        entry["rms_force"] = float(np.sqrt(np.mean(rms["forces"] ** 2)))
        entry["cost"] = float(rms["cost"])
        out[name] = entry
    return out


def stationary_section4_report(config: Any) -> dict[str, Any]:
    """:func:`stationary_section4` of the vehicle and, if it pitches, of its pitch-locked twin."""
    model = config.vehicle_model
    report = {config.description.name: stationary_section4(
        model, config.amplitudes, config.coherent_tracks)}  # fmt: skip
    if "pitch" in config.description.states:
        twin = VehicleModel.build(without_pitch(config.description), model.dt, model.weights,
                                  model.frequencies, model.speed)  # fmt: skip
        report[twin.vehicle.name] = stationary_section4(
            twin, config.amplitudes, config.coherent_tracks
        )
    return report


# ----- reports ------------------------------------------------------------------------------
def _columns(names: Sequence[str]) -> list[tuple[str, str, str, float]]:
    titles = {
        "mean_cost": ("mean cost", "{:.4f}", 1.0),
        "optimality_ratio": ("J/J*", "{:.3f}", 1.0),
        "constrained_ratio": ("J/J*_c", "{:.3f}", 1.0),
        "sa_best_ratio": ("J/J_sa_best (upper ref.)", "{:.3f}", 1.0),
        "rms_heave_acc": ("RMS heave acc (m/s²)", "{:.3f}", 1.0),
        "rms_pitch_acc": ("RMS pitch acc (rad/s²)", "{:.3f}", 1.0),
        "rms_roll_acc": ("RMS roll acc (rad/s²)", "{:.3f}", 1.0),
        "wk_rms_heave_acc": ("Wk RMS heave acc", "{:.3f}", 1.0),
        "rms_susp_defl": ("RMS susp (mm)", "{:.2f}", 1e3),
        "max_susp_defl": ("max susp (mm)", "{:.1f}", 1e3),
        "rms_tire_defl": ("RMS tyre (mm)", "{:.2f}", 1e3),
        "rms_force": ("RMS force (N)", "{:.0f}", 1.0),
        "max_force": ("max force (N)", "{:.0f}", 1.0),
        "bump_stop_steps": ("bump stops", "{:.0f}", 1.0),
        "liftoff_steps": ("lift-offs", "{:.0f}", 1.0),
    }
    return [(k, *titles[k]) for k in names]


def markdown_table(document: Mapping[str, Any]) -> str:
    """Every controller's metrics (mean ± std over episodes) as a Markdown table."""
    controllers = document["controllers"]
    columns = _columns(list(next(iter(controllers.values()))))
    if "nonlinear" in document:  # the linear optimum is no bound of a nonlinear vehicle
        retitle = {"optimality_ratio": "J/J* (linear reference)",
                   "constrained_ratio": "J/J*_c (linear reference)"}  # fmt: skip
        columns = [(k, retitle.get(k, t), f, x) for k, t, f, x in columns]
    stationary = document.get("stationary_cost", {})
    header = ["controller", *[t for _, t, _, _ in columns], "stationary cost"]
    lines = markdown_header(header)
    rows = sorted(controllers.items(), key=lambda item: -item[1]["mean_cost"]["mean"])
    for name, metrics in rows:
        cells = [name]
        for key, _, fmt, factor in columns:
            text = fmt.format(metrics[key]["mean"] * factor)
            ratio = key in ("mean_cost", "optimality_ratio", "constrained_ratio", "sa_best_ratio")
            if ratio and metrics[key]["std"] > 0:
                text += " ± " + fmt.format(metrics[key]["std"] * factor)
            cells.append(text)
        cells.append(f"{stationary[name]:.4f}" if name in stationary else "–")
        lines.append(markdown_row(cells))
    return "\n".join(lines)


def section4_markdown(document: Mapping[str, Any]) -> str:
    """The paper's Section 4 on this vehicle: table, reductions and the claims."""
    c = document["controllers"]
    s4 = document["section4"]
    keys = [k for k in c["passive"] if k.startswith("rms_")] + ["mean_cost", "optimality_ratio"]
    columns = _columns(keys)
    lines = [
        *markdown_header(["controller", "name", *(t for _, t, _, _ in columns)]),
    ]
    for name in PAPER_SET:
        cells = [fmt.format(c[name][k]["mean"] * f) for k, _, fmt, f in columns]
        lines.append(markdown_row([PAPER_LABELS[name], f"`{name}`", *cells]))
    change_keys = list(next(iter(s4["change_vs_open_loop"].values())))
    lines += [
        "",
        "Change against the open loop (negative: lower than the passive vehicle):",
        "",
        *markdown_header(["controller", *change_keys]),
    ]
    for name, change in s4["change_vs_open_loop"].items():
        cells = [f"{100.0 * change[k]:+.0f} %" for k in change_keys]
        lines.append(markdown_row([PAPER_LABELS[name], *cells]))
    lines += ["", "The paper's claim for α = 1 against α = 0 (true: it holds here):", ""]
    for name, claim in s4["claims_vs_alpha0"].items():
        acc = ", ".join(f"{k}: {v}" for k, v in claim["less_acceleration"].items())
        lines.append(
            f"- {PAPER_LABELS[name]}: less acceleration ({acc}); less suspension deflection: "
            f"{claim['less_suspension_deflection']}; less tyre deflection: "
            f"{claim['less_tyre_deflection']}; less force: {claim['less_force']}."
        )
    stationary = document.get("section4_stationary", {})
    if stationary:
        lines += [
            "",
            "Without the start transient: the exact stationary RMS of the laws on the road "
            "spectrum, for the vehicle and its twin with the body pitch locked (`_no_pitch`):",
            "",
        ]
        for vehicle, laws in stationary.items():
            keys = list(next(iter(laws.values())))
            lines += markdown_header([vehicle, *keys])
            for name, entry in laws.items():
                cells = [f"{entry[k] * (1e3 if k.endswith('_defl') else 1.0):.4g}" for k in keys]
                lines.append(markdown_row([STATIONARY_SECTION4[name], *cells]))
            lines.append("")
        lines.append("(deflections in mm, forces in N, accelerations in m/s² and rad/s²)")
        lines.append("")
    for name in ("optimal_alpha0", "exact_alpha1"):
        d = document.get("designs", {}).get(name)
        if d:
            lines.append(
                f"- `{name}`: slowest closed-loop pole {d['max_real_closed_loop_pole']:.3f} 1/s; "
                f"P2 the limit of the finite-horizon solution (Re < -2 alpha): "
                f"{d['finite_horizon_limit']}."
            )
    return "\n".join(lines)


def write_report(document: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """``metrics.json`` and ``metrics.md`` (and ``paper.md`` in paper mode) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    public = {k: v for k, v in document.items() if not k.startswith("_")}
    (out / "metrics.json").write_text(json.dumps(public, indent=2, default=jsonable))
    cfg = document["config"]
    opt = document["optimum"]
    title = (
        f"# {cfg['vehicle']} ({cfg['env_id']}): controllers on {cfg['road_standard']} class "
        f"{cfg['road_class']} roads, {cfg['speed']} m/s, {len(cfg['road_seeds'])} paired "
        f"episodes (start: {cfg['start']})\n\n"
    )
    legend = "\n".join(f"- `{k}`: {v}" for k, v in document.get("labels", {}).items())
    notes = (
        "\n\nMean ± standard deviation over episodes where shown; J/J* is the episode's mean "
        "cost over the clairvoyant optimum J* of the same road and start ("
        + (
            "of the linear vehicle: a linear reference"
            if "nonlinear" in document
            else ">= 1 for every controller"
        )
        + "). Stationary cost: the exact mean stage cost of the law on the road "
        "spectrum (frequency domain, no start transient, no force clipping; laws linear and "
        f"time invariant only). Peak force of J* over the episodes: {opt['peak_force']:.0f} N "
        f"(max_force {min(opt['max_force']):.0f} N"
        + (
            ": J* exceeds it, so the replayed oracle is clipped and costs more than J*)"
            if opt["exceeds_max_force"]
            else ")"
        )
        + ".\n\n"
    )
    if "constrained_optimum" in document:
        solve = document["constrained_optimum"]["solve_time_s"].values()
        notes += (
            "max_force binds: J/J*_c is the mean cost over the constrained clairvoyant "
            "optimum J*_c of the same road (the minimum within the force limits, a QP per "
            f"road solved by PIQP in {1e3 * min(solve):.0f}-{1e3 * max(solve):.0f} ms; >= 1 "
            "for every controller, whose forces the env clips to the limits).\n\n"
        )
    if "nonlinear" in document:
        nl = document["nonlinear"]
        notes += (
            f"Nonlinear vehicle (bump stops: {nl['bump_stops']}, tyre contact: "
            f"{nl['tire_contact']}, rattle space {1e3 * nl['rattle_space']:.0f} mm): J* and "
            "J*_c are the optima of the LINEAR vehicle, a linear reference and NOT a bound "
            "here (a controller may beat it, and the J* replay is not optimal); every "
            "rollout runs through the exact nonlinear step.\n\n"
        )
    if "semi_active" in document:
        notes += (
            "Semi-active dampers: J/J* (and J/J*_c) is over the active optimum, a LOWER "
            "bound of the semi-active optimum (every dissipative force is also an active "
            "one); J/J_sa_best is over the clairvoyant semi-active best found (L-BFGS-B on "
            "the damping sequence from several starts), an UPPER reference. The true "
            "semi-active optimum lies between. `active_lqr` runs on the ideal-actuator "
            "twin of the same model (passive dampers removed).\n\n"
        )
    body = title + markdown_table(document) + notes + legend + "\n"
    if "section4" in document:
        body += (
            "\n## The paper's Section 4 on this vehicle\n\n" + section4_markdown(document) + "\n"
        )
    (out / "metrics.md").write_text(body)
    written = [out / "metrics.json", out / "metrics.md"]
    if document.get("mode") == "paper":
        (out / "paper.md").write_text(
            f"# The paper's Section 4 on the {cfg['vehicle']} vehicle\n\n"
            + section4_markdown(document)
            + "\n"
        )
        written.append(out / "paper.md")
    return written


# ----- command line -----------------------------------------------------------------------
def build_parser(prog: str = PROG, agents: bool = False) -> argparse.ArgumentParser:
    """The parser of ``prog --env-id <vehicle env id>`` (with ``agents``: ``--model`` and
    ``--algo``, as ``python -m training.evaluate`` takes them)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Score the analytic baselines of a vehicle of the family, your own "
        "policies" + (" and trained SB3 agents" if agents else "") + " on the same seeded "
        "test roads.",
        formatter_class=HelpFormatter,
        allow_abbrev=False,  # "--env" must not silently mean "--env-id"
    )
    parser.add_argument(
        "--env-id",
        required=True,
        choices=SCORED_ENV_IDS,
        metavar="ENV_ID",
        help=f"vehicle env, one of {list(SCORED_ENV_IDS)} (required; QuarterCar-v0's own "
        "evaluation: leave --env-id out)",
    )
    parser.add_argument(
        "--out", default=None, help="output folder (default: results/evaluate_<vehicle>)"
    )
    parser.add_argument("--episodes", type=int, default=10, help="paired roads per controller")
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"subset of {sorted({**vehicle_controllers(), **limited_controllers()})} "
        "(default: all; the MPC and J*_c replay only when max_force binds); with --env "
        f"actuator=semi_active of {sorted(semi_active_evaluation_controllers())}",
    )
    add_policy_arguments(parser, agents=agents)
    parser.add_argument(
        "--max-force",
        type=float,
        nargs="+",
        default=None,
        metavar="N",
        help="force limit (N): one for every actuator or one per actuator (default: the "
        "env's, 2000 N)",
    )
    _add_road_arguments(parser)
    parser.add_argument(
        "--paper", action="store_true", help="also write paper.md (the paper's Section 4)"
    )
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--env",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="extra env keyword arguments, VALUE as JSON (else a string), e.g. --env "
        "actuator=semi_active 'damping_range=[300, 5000]' 'params={\"ms\": 1200}' (params: "
        "the vehicle's parameter fields to change)",
    )
    return parser


def _add_road_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--road-standard", default=DEFAULTS["road_standard"],
                        choices=["paper", "iso8608"], help="road spectra")  # fmt: skip
    parser.add_argument("--road-class", default=DEFAULTS["road_class"], help="road class letter")
    parser.add_argument("--speed", type=float, default=DEFAULTS["speed"], help="speed (m/s)")
    parser.add_argument("--dt", type=float, default=DEFAULTS["dt"], help="time step (s)")
    parser.add_argument(
        "--road-length", type=float, default=DEFAULTS["road_length"], help="road length (m)"
    )
    parser.add_argument(
        "--n-harmonics", type=int, default=None, help="road harmonics (default: the env's, 200)"
    )
    parser.add_argument(
        "--start",
        default="rest",
        choices=STARTS,
        help="episode start: at rest on the road (the env's default), or x0 = 0",
    )


def main(
    argv: Sequence[str] | None = None,
    agent_loader: AgentLoader | None = None,
    prog: str = PROG,
) -> dict[str, Any]:
    """Run the evaluation of the command line ``argv``; returns the document.

    ``agent_loader`` loads ``--model`` paths (:data:`baselines.user_policy.AgentLoader`).
    """
    args = build_parser(prog, agents=agent_loader is not None).parse_args(argv)
    extra = env_items(args.env)
    available = {**vehicle_controllers(), **limited_controllers()}
    if is_semi_active(extra):
        available = semi_active_evaluation_controllers()
    names = args.controllers or list(available if is_semi_active(extra) else vehicle_controllers())
    check_selection(names, available, args.episodes)
    env_kwargs = _env_kwargs(args, extra)
    controllers = None if args.controllers is None else {n: available[n] for n in names}
    limited = None
    added = cli_controllers(args, agent_loader, taken=available)
    if added:  # the defaults spelled out, then the user's rows
        if controllers is None:
            controllers = dict(vehicle_controllers())
            limited = limited_controllers()
            if is_semi_active(extra):
                controllers, limited = dict(semi_active_evaluation_controllers()), {}
        controllers.update(added)
    document = run_evaluation(
        args.env_id,
        controllers,
        env_kwargs,
        episodes=args.episodes,
        start=args.start,
        progress=not args.no_progress,
        limited=limited,
    )
    _write_outputs(document, args)
    return document


def _env_kwargs(args: argparse.Namespace, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The env options of the command line, validated (SystemExit naming what is wrong)."""
    env_kwargs: dict[str, Any] = {**road_kwargs(args), "road_length": args.road_length}
    if args.n_harmonics is not None:
        env_kwargs["n_harmonics"] = args.n_harmonics
    env_kwargs.update(extra)
    if args.max_force is not None:
        if "max_force" in extra:
            raise SystemExit(
                f"give the force limit once: --max-force {args.max_force} or --env "
                f"max_force={extra['max_force']}, not both"
            )
        limit = args.max_force
        env_kwargs["max_force"] = limit[0] if len(limit) == 1 else tuple(limit)
    if args.paper:
        paper = {k: DEFAULTS[k] for k in ("road_standard", "road_class", "speed", "dt")}
        changed = {k: env_kwargs[k] for k in paper if env_kwargs[k] != paper[k]}
        if changed or args.controllers is not None:
            raise SystemExit(
                f"--paper uses the paper's setting {paper} and every baseline; got {changed}"
                + (f" and --controllers {args.controllers}" if args.controllers else "")
            )
    try:
        env_kwargs = resolve_params(args.env_id, env_kwargs)
        gym.make(args.env_id, **env_kwargs).close()
    except (TypeError, ValueError) as e:
        raise SystemExit(f"invalid environment option: {e}") from e
    return env_kwargs


def _write_outputs(document: dict[str, Any], args: argparse.Namespace) -> None:
    """Figures, metrics.json/.md (and paper.md) into ``--out``; the tables to stdout."""
    if args.paper:
        document["mode"] = "paper"
    vehicle = document["config"]["vehicle"]
    out = Path(args.out or f"results/evaluate_{vehicle}")
    if not args.no_figures:
        from baselines import vehicle_figures

        document["figures"] = vehicle_figures.write_all(document, out)
    written = write_report(document, out)
    print(markdown_table(document))
    if "section4" in document:
        print("\n" + section4_markdown(document))
    print(f"\nwrote {', '.join(map(str, written))}" + (
        f" and {', '.join(Path(p).name for p in document['figures'].values())}"
        if "figures" in document else ""))  # fmt: skip


if __name__ == "__main__":
    main(prog="python -m baselines.vehicle_evaluate")

__all__ = [
    "EVAL_SEED_BASE",
    "PAPER_SET",
    "STARTS",
    "VEHICLE_ENV_IDS",
    "VehicleTrajectory",
    "build_parser",
    "episode_metrics",
    "env_id_vehicle",
    "episode_yardsticks",
    "is_semi_active",
    "limited_controllers",
    "main",
    "markdown_table",
    "parse_env_items",
    "rollout",
    "run_evaluation",
    "section4",
    "semi_active_evaluation_controllers",
    "stationary_section4",
    "vehicle_controllers",
    "write_report",
]
