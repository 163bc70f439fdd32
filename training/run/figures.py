"""Figures of a training run: the learning curve and a time history against a baseline."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from baselines.evaluation.controllers import best_causal
from baselines.evaluation.figure_style import (
    controller_style,
    legend_below,
    plain_log_axis,
    pyplot,
    save_figure,
)
from baselines.evaluation.paper_figures import figure_column

_REFERENCE_LINES = {
    "lqr": "discrete LQR (state)",
    "state_lqg": "state LQG (J° of the state)",
    "preview_lq": "preview LQ",
    "optimal_alpha0": "full-information optimum (α = 0)",
    "skyhook": "skyhook",
    "sensor_lqg": "sensor LQG",
}


def learning_curve(document: Mapping[str, Any], path: Path) -> str:
    """Validation J/J* against training steps, baselines as horizontal lines."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5.2), layout="constrained")
    curve = document.get("learning_curve", [])
    if curve:
        steps = [p["timesteps"] for p in curve]
        ratios = [p["optimality_ratio"] for p in curve]
        ax.plot(
            steps,
            ratios,
            marker="o",
            lw=1.8,
            label="agent (validation roads)",
            **controller_style("agent"),
        )
    controllers = document["controllers"]
    for name, label in _REFERENCE_LINES.items():
        if name in controllers:
            value = controllers[name]["optimality_ratio"]["mean"]
            ax.axhline(value, label=f"{label}: {value:.3f}", **controller_style(name))
    ax.axhline(1.0, lw=0.8, label="clairvoyant optimum J*", **controller_style("clairvoyant"))
    ax.set(xlabel="training steps", ylabel="J / J*", yscale="log")
    plain_log_axis(ax.yaxis)
    ax.set_title(
        f"Learning curve ({document['training'].get('algo', '?')}, "
        f"{document['training'].get('obs_mode', '?')})"
    )
    ax.grid(alpha=0.3, which="both")
    legend_below(fig, ax.get_lines(), ncol=3)
    return save_figure(fig, path)


def time_history(document: Mapping[str, Any], trajectories: Mapping[str, Any], path: Path) -> str:
    """The agent against the best causal baseline of its obs mode on the first test road."""
    plt = pyplot()
    best = best_causal(document, document["training"].get("obs_mode"))
    shown = ("passive", best, "agent")
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.4), sharex=True, layout="constrained")
    rows = (
        ("body_acc", 1.0, "body acc (m/s²)"),
        ("susp_defl", 1e3, "susp defl (mm)"),
        ("force", 1.0, "force (N)"),
    )
    for ax, (attr, scale, label) in zip(axes, rows, strict=True):
        for name in shown:
            if not trajectories.get(name):
                continue
            traj = trajectories[name][0]
            style = controller_style(name)
            ax.plot(traj.time, figure_column(traj, attr) * scale, lw=0.8, label=name, **style)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles = axes[0].get_lines()
    legend_below(fig, handles, ncol=len(handles))
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Agent vs {best} (best baseline with the same observations), first test road")
    return save_figure(fig, path)
