"""Per-episode metrics of a rollout, and their statistics over the paired episodes.

Every vehicle has one metric per kind of output it has (:func:`metric_names`,
:func:`episode_metrics`: RMS over time and over every output of that kind); the quarter
car's ``QuarterCar-v0`` table keeps its own set (:data:`METRICS`,
:func:`quarter_episode_metrics`, with its comfort and tyre-load columns). Both summarise
the episodes the same way (:func:`statistics`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from baselines.evaluation.rollout import Trajectory
from gym_suspension import comfort
from gym_suspension.physics.quarter_dynamics import tire_force

FloatArray = npt.NDArray[np.float64]

METRICS = (
    "mean_cost",
    "optimality_ratio",
    "rms_body_acc",
    "wk_rms_body_acc",
    "vdv",
    "rms_susp_defl",
    "max_susp_defl",
    "rms_tire_defl",
    "rms_tire_load_ratio",
    "rms_force",
    "max_force",
    "bump_stop_steps",
    "liftoff_steps",
)
"""The quarter car's per-episode metrics (:func:`quarter_episode_metrics`)."""

BODY_METRICS = {"body_acc": "heave_acc", "pitch_acc": "pitch_acc", "roll_acc": "roll_acc"}
"""Output kind of a body acceleration -> its name in the family's metrics (``rms_<name>``)."""

COLUMNS: dict[str, tuple[str, str, float]] = {
    "mean_cost": ("mean cost", "{:.4f}", 1.0),
    "optimality_ratio": ("J/J*", "{:.3f}", 1.0),
    "constrained_ratio": ("J/J*_c", "{:.3f}", 1.0),
    "information_ratio": ("J/J°", "{:.3f}", 1.0),
    "sa_best_ratio": ("J/J_sa_best (upper ref.)", "{:.3f}", 1.0),
    "rms_body_acc": ("RMS acc (m/s²)", "{:.3f}", 1.0),
    "wk_rms_body_acc": ("Wk RMS acc", "{:.3f}", 1.0),
    "vdv": ("VDV (m/s^1.75)", "{:.3f}", 1.0),
    "rms_heave_acc": ("RMS heave acc (m/s²)", "{:.3f}", 1.0),
    "rms_pitch_acc": ("RMS pitch acc (rad/s²)", "{:.3f}", 1.0),
    "rms_roll_acc": ("RMS roll acc (rad/s²)", "{:.3f}", 1.0),
    "wk_rms_heave_acc": ("Wk RMS heave acc", "{:.3f}", 1.0),
    "rms_susp_defl": ("RMS susp (mm)", "{:.2f}", 1e3),
    "max_susp_defl": ("max susp (mm)", "{:.1f}", 1e3),
    "rms_tire_defl": ("RMS tyre (mm)", "{:.2f}", 1e3),
    "rms_tire_load_ratio": ("RMS tyre load", "{:.3f}", 1.0),
    "rms_force": ("RMS force (N)", "{:.0f}", 1.0),
    "max_force": ("max force (N)", "{:.0f}", 1.0),
    "bump_stop_steps": ("bump stops", "{:.0f}", 1.0),
    "liftoff_steps": ("lift-offs", "{:.0f}", 1.0),
    # The transients of an event road (baselines.evaluation.transients).
    "peak_heave_acc": ("peak heave acc (m/s²)", "{:.3f}", 1.0),
    "peak_pitch_acc": ("peak pitch acc (rad/s²)", "{:.3f}", 1.0),
    "peak_roll_acc": ("peak roll acc (rad/s²)", "{:.3f}", 1.0),
    "vdv_heave": ("VDV heave, Wk (m/s^1.75)", "{:.3f}", 1.0),
    "settling_time": ("settling time (s)", "{:.2f}", 1.0),
    "peak_travel_ratio": ("peak travel / rattle space", "{:.3f}", 1.0),
    "airborne_time": ("wheel airborne (s)", "{:.2f}", 1.0),
    # ISO 2631-1 comfort (the family's comfort table, baselines.evaluation.comfort_report).
    "we_rms_pitch_acc": ("We RMS pitch acc (rad/s²)", "{:.3f}", 1.0),
    "we_rms_roll_acc": ("We RMS roll acc (rad/s²)", "{:.3f}", 1.0),
    "total_value": ("a_v (m/s²)", "{:.3f}", 1.0),
}
"""How the tables print every metric of either evaluation: title, format, scale (SI
metres to mm)."""
SPREAD_SHOWN = (
    "mean_cost",
    "optimality_ratio",
    "constrained_ratio",
    "sa_best_ratio",
    "information_ratio",
)
"""The metrics whose tables cells add ``± std`` (when it is not 0)."""


def quarter_tire_force(traj: Trajectory, env: gym.Env) -> FloatArray:
    """The quarter car's dynamic tyre force (T,) over an episode, N (positive unloading):
    the env's own (its lift-off rule: above the static load), not a copy."""
    p = env.unwrapped.episode_params
    return np.asarray(tire_force(traj.states.T, traj.road_velocity[:, 0], p), dtype=float)


def quarter_episode_metrics(traj: Trajectory, env: gym.Env) -> dict[str, float]:
    """The metrics of :data:`METRICS` for one episode of the quarter car."""
    unwrapped = env.unwrapped
    dt = unwrapped.dt
    p = unwrapped.episode_params
    mean_cost = float(np.mean(traj.cost))
    acc = traj.output("body_acc")
    susp, tyre_defl, force = traj.states[:, 0], traj.states[:, 1], traj.force[:, 0]
    tyre = quarter_tire_force(traj, env)
    return {
        "mean_cost": mean_cost,
        "optimality_ratio": mean_cost / traj.optimal_mean_cost,
        "rms_body_acc": float(comfort.rms(acc)),
        "wk_rms_body_acc": float(comfort.weighted_rms(acc, dt)),
        "vdv": float(comfort.vdv(acc, dt)),
        "rms_susp_defl": float(comfort.rms(susp)),
        "max_susp_defl": float(np.max(np.abs(susp))),
        "rms_tire_defl": float(comfort.rms(tyre_defl)),
        "rms_tire_load_ratio": float(comfort.rms(tyre / p.static_tire_load)),
        "rms_force": float(comfort.rms(force)),
        "max_force": float(np.max(np.abs(force))),
        "bump_stop_steps": float(np.sum(traj.bump_stop)),
        # The env's info["tire_liftoff"] flags, i.e. tire_force > static load.
        "liftoff_steps": float(np.sum(traj.tire_liftoff)),
    }


COMFORT_METRICS = ("vdv_heave", "we_rms_pitch_acc", "we_rms_roll_acc", "total_value")
"""The family's ISO 2631-1 metrics beyond ``wk_rms_heave_acc``: the comfort table's."""


def comfort_names(vehicle: Any) -> tuple[str, ...]:
    """The :data:`COMFORT_METRICS` of ``vehicle`` (pitch and roll where it has them)."""
    kinds = vehicle.output_kinds
    has = {"we_rms_pitch_acc": "pitch_acc" in kinds, "we_rms_roll_acc": "roll_acc" in kinds}
    return tuple(k for k in COMFORT_METRICS if has.get(k, True))


def comfort_values(
    wk_heave: FloatArray | None, pitch: FloatArray, roll: FloatArray, dt: float
) -> dict[str, float]:
    """ISO 2631-1 values of one episode: the VDV of the body's Wk-weighted heave
    acceleration ``wk_heave`` (None for a record too short to weight), the We RMS of its
    (first) pitch and roll accelerations (empty arrays where the vehicle has none), and
    the vibration total value ``a_v`` of the three with the seat-surface comfort factors
    (:data:`gym_suspension.comfort.SEAT_COMFORT_FACTORS`)."""
    short = wk_heave is None
    axes = {"z": 0.0 if short else comfort.rms(wk_heave)}
    out = {"vdv_heave": 0.0 if short else float(comfort.vdv(wk_heave, dt, weighted=False))}
    for axis, acc in (("pitch", pitch), ("roll", roll)):
        if acc.size:
            axes[axis] = comfort.weighted_rms(acc, dt, "We") if acc.size > 1 else 0.0
            out[f"we_rms_{axis}_acc"] = float(axes[axis])
    out["total_value"] = float(comfort.vibration_total_value(axes))
    return out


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
        *comfort_names(vehicle),
    )


def episode_metrics(traj: Trajectory, env: gym.Env) -> dict[str, float]:
    """Metrics of :func:`metric_names`: RMS over time and over every output of a kind."""
    vehicle, dt = env.unwrapped.vehicle, env.unwrapped.config.dt
    y = traj.outputs
    kinds = np.asarray(vehicle.output_kinds)

    def of_kind(kind: str) -> FloatArray:
        return y[:, kinds == kind]

    mean_cost = float(np.mean(traj.cost))
    out = {"mean_cost": mean_cost, "optimality_ratio": mean_cost / traj.optimal_mean_cost}
    for kind, label in BODY_METRICS.items():
        if kind in vehicle.output_kinds:
            out[f"rms_{label}"] = float(comfort.rms(of_kind(kind).ravel()))
    heave = of_kind("body_acc")[:, 0]  # weighted once: its Wk RMS here, its VDV below
    wk_heave = comfort.weighted_acceleration(heave, dt) if heave.size > 1 else None
    out["wk_rms_heave_acc"] = 0.0 if wk_heave is None else float(comfort.rms(wk_heave))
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
    first = [of_kind(kind)[:, :1].ravel() for kind in ("pitch_acc", "roll_acc")]
    out.update(comfort_values(wk_heave, *first, dt))
    return out


def metric_columns(names: Sequence[str]) -> list[tuple[str, str, str, float]]:
    """``(name, title, format, scale)`` of the metrics ``names``, from :data:`COLUMNS`."""
    return [(k, *COLUMNS[k]) for k in names]


def statistics(values: npt.ArrayLike) -> dict[str, float]:
    """Mean, standard deviation (ddof 1; 0 for one value), min and max of ``values``."""
    values = np.asarray(values, dtype=float)
    return {
        "mean": float(np.mean(values)),
        "std": float(np.std(values, ddof=1)) if values.size > 1 else 0.0,
        "min": float(np.min(values)),
        "max": float(np.max(values)),
    }


def summarize(
    per_episode: Sequence[Mapping[str, float]], names: Sequence[str] = METRICS
) -> dict[str, dict[str, float]]:
    """:func:`statistics` over the episodes of every metric of ``names``."""
    return {name: statistics([ep[name] for ep in per_episode]) for name in names}


def measured_names(names: Sequence[str], episodes: Sequence[Mapping[str, float]]) -> list[str]:
    """The metrics of ``names`` the ``episodes`` have (J/J° only where the controller's
    observation mode has a J° law in the evaluation)."""
    return [name for name in names if name in episodes[0]]


def with_metric(
    summary: Mapping[str, dict[str, float]], name: str, values: npt.ArrayLike
) -> dict[str, dict[str, float]]:
    """``summary`` with the :func:`statistics` of ``values`` as ``name``, right after
    ``optimality_ratio`` (e.g. ``constrained_ratio``, J/J*_c)."""
    out: dict[str, dict[str, float]] = {}
    for key, value in summary.items():
        out[key] = value
        if key == "optimality_ratio":
            out[name] = statistics(values)
    return out


__all__ = [
    "BODY_METRICS",
    "COLUMNS",
    "COMFORT_METRICS",
    "comfort_names",
    "comfort_values",
    "METRICS",
    "SPREAD_SHOWN",
    "episode_metrics",
    "quarter_episode_metrics",
    "quarter_tire_force",
    "measured_names",
    "metric_columns",
    "metric_names",
    "statistics",
    "summarize",
    "with_metric",
]
