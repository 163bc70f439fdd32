"""The time response over a road's events: passive, LQR, preview LQ and the clairvoyant optimum.

One page per scenario (:func:`transient_response_figure`, ``transient_response.png``):
one panel per body acceleration (heave, and pitch and roll where the vehicle has them),
then the suspension and the tyre deflection and the actuator force at the front station
(the first of each kind; the panel's title names it), all on one shared time axis with
the events' span shaded (:func:`baselines.evaluation.transients.event_span`), from 1 s
before the events to 4 s after them (:data:`WINDOW_S`), and one legend under the
panels. :func:`scenario_response_figure` runs the episodes itself; the evaluation
(:func:`write_transient_figure`) draws the episodes it kept.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.evaluation.common import EVAL_SEED_BASE
from baselines.evaluation.figure_style import legend_below, pyplot, save_figure, style
from baselines.evaluation.rollout import Trajectory
from baselines.evaluation.transients import event_span, scenario_label

WINDOW_S = (1.0, 4.0)
"""The time axis shows from this long before the events (s) to this long after them."""
FIGURE_SET = ("passive", "lqr", "preview_lq", "clairvoyant")
"""The controllers of the figure, in drawing order."""
FILE_NAME = "transient_response.png"
_UNITS = {
    "body_acc": ("heave acc", "m/s²", 1.0),
    "pitch_acc": ("pitch acc", "rad/s²", 1.0),
    "roll_acc": ("roll acc", "rad/s²", 1.0),
    "susp_defl": ("susp. deflection", "mm", 1e3),
    "tire_defl": ("tyre deflection", "mm", 1e3),
}
"""Output kind -> (what it is, unit, scale from SI)."""

Panel = tuple[str, int | None, str, str, float]
"""``(title, output index or None for the force, y label, unit, scale)``."""


def response_panels(vehicle: Any) -> list[Panel]:
    """The figure's panels for ``vehicle``: each body acceleration, the front station's
    suspension and tyre deflection, then the first actuator's force."""
    panels: list[Panel] = []
    for kind in ("body_acc", "pitch_acc", "roll_acc", "susp_defl", "tire_defl"):
        if kind not in vehicle.output_kinds:
            continue
        index = vehicle.output_kinds.index(kind)
        what, unit, scale = _UNITS[kind]
        panels.append((vehicle.outputs[index], index, what, unit, scale))
    actuator = vehicle.inputs[0]
    panels.append(("force" if actuator == "force" else f"force {actuator}", None, "force",
                   "N", 1.0))  # fmt: skip
    return panels


def _panel_data(traj: Trajectory, panel: Panel) -> np.ndarray:
    _, index, _, _, scale = panel
    column = traj.force[:, 0] if index is None else traj.outputs[:, index]
    return np.asarray(column, dtype=float) * scale


def build_transient_figure(
    trajectories: Mapping[str, Trajectory],
    vehicle: Any,
    span: tuple[float, float],
    title: str = "",
) -> Any:
    """The figure (not saved) of one episode per controller, ``trajectories`` name ->
    :class:`Trajectory` (drawn in that order, whole); ``span`` (s) is shaded and the time
    axis shows :data:`WINDOW_S` around it (within the episode)."""
    if not trajectories:
        raise ValueError("trajectories must hold at least one controller's episode")
    plt = pyplot()
    panels = response_panels(vehicle)
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.5, 1.75 * len(panels) + 1.2),
                             sharex=True, layout="constrained")  # fmt: skip
    axes = np.atleast_1d(axes)
    for ax, panel in zip(axes, panels, strict=True):
        for name, traj in trajectories.items():
            ax.plot(traj.time, _panel_data(traj, panel), lw=1.1, label=name, **style(name))
        ax.axvspan(*span, color="0.85", zorder=0, lw=0)
        ax.set_ylabel(f"{panel[2]} ({panel[3]})", fontsize=8)
        ax.set_title(panel[0], fontsize=8, loc="left")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    end = max(float(traj.time[-1]) for traj in trajectories.values())
    axes[-1].set_xlim(max(0.0, span[0] - WINDOW_S[0]), min(end, span[1] + WINDOW_S[1]))
    axes[-1].set_xlabel("time (s)", fontsize=8)
    fig.suptitle(title or f"{vehicle.name}: response to the road's events (shaded)", fontsize=10)
    legend_below(fig, axes[0].get_lines(), ncol=len(trajectories))
    return fig


def transient_response_figure(
    trajectories: Mapping[str, Trajectory],
    vehicle: Any,
    span: tuple[float, float],
    out: str | Path,
    title: str = "",
) -> Path:
    """:func:`build_transient_figure` into ``out/transient_response.png``; its path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig = build_transient_figure(trajectories, vehicle, span, title)
    return Path(save_figure(fig, out / FILE_NAME))


def write_transient_figure(document: Mapping[str, Any], out: str | Path) -> Path:
    """The figure of an evaluation ``document`` on an event road: the first episode of
    each controller of :data:`FIGURE_SET` it ran (``document["_trajectories"]``)."""
    kept = document.get("_trajectories")
    if not kept or "transients" not in document:
        raise ValueError("document must be an evaluation on a road with events (transients)")
    runs = {n: kept[n][0] for n in FIGURE_SET if kept.get(n)}
    if not runs:
        raise ValueError(f"the document ran none of {FIGURE_SET}")
    policy = next(iter(document["_policies"].values()))
    cfg = document["config"]
    title = (f"{cfg['env_id'].split('/')[-1]} at {cfg['speed']:g} m/s over "
             f"{scenario_label(document['transients'])} (events shaded)")  # fmt: skip
    span = tuple(document["transients"]["event_span_s"])
    return transient_response_figure(runs, policy.model.vehicle, span, out, title)  # type: ignore[arg-type]


def scenario_response_figure(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    out: str | Path,
    *,
    road_seed: int = EVAL_SEED_BASE,
    controllers: Sequence[str] = FIGURE_SET,
) -> Path:
    """Run ``controllers`` (baselines) on one road of ``env_id`` with ``env_kwargs`` (whose
    ``road`` has events) and write their figure to ``out/transient_response.png``."""
    from baselines.evaluation.controllers import baseline_controllers
    from baselines.evaluation.paired import paired_rollouts

    available = baseline_controllers()
    unknown = sorted(set(controllers) - set(available))
    if unknown or not controllers:
        raise ValueError(f"controllers must be baselines of {sorted(available)}, got {unknown}")
    runs = paired_rollouts(env_id, {n: available[n] for n in controllers}, env_kwargs,
                           [road_seed], keep_trajectories=True)  # fmt: skip
    env = gym.make(env_id, **dict(env_kwargs))
    span = event_span(env.unwrapped.config, env.unwrapped.vehicle)
    env.close()
    trajectories = {name: runs.trajectories[name][0] for name in controllers}
    return transient_response_figure(trajectories, runs.vehicle, span, out)


__all__ = [
    "FIGURE_SET",
    "FILE_NAME",
    "WINDOW_S",
    "build_transient_figure",
    "response_panels",
    "scenario_response_figure",
    "transient_response_figure",
    "write_transient_figure",
]
