"""The quarter car's figures of the paper's Section 4 (``QuarterCar-v0``): Figs 2-6, the
body-acceleration PSD of the first test road, and the robustness sweep.

Styles and helpers from :mod:`baselines.evaluation.figure_style`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.evaluation.common import EVAL_SEED_BASE
from baselines.evaluation.controllers import quarter_controllers
from baselines.evaluation.figure_style import (
    controller_style,
    legend_below,
    plain_log_axis,
    pyplot,
    save_figure,
)
from baselines.evaluation.metrics import summarize
from baselines.evaluation.paper import PAPER_LABELS, PAPER_SET
from baselines.evaluation.quarter import quarter_rollouts
from baselines.evaluation.rollout import Trajectory
from gym_suspension import comfort
from gym_suspension.envs.quarter_config import make_quarter_config

FloatArray = npt.NDArray[np.float64]

ROBUSTNESS_SET = (
    "passive",
    "lqr",
    "preview_lq",
    "optimal_alpha0",
    "published_alpha1",
    "exact_alpha1",
)


def write_all(
    document: dict[str, Any],
    env_kwargs: Mapping[str, Any],
    out_dir: str | Path,
    *,
    quick: bool = False,
    progress: bool = True,
) -> dict[str, str]:
    """Every figure into ``out_dir``; adds ``document["robustness"]``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajectories = document.get("_trajectories", {})
    controllers = quarter_controllers()
    first_seed = document["config"]["road_seeds"][0]
    paper = {name: trajectories[name][0] for name in PAPER_SET if trajectories.get(name)}
    missing = {n: controllers[n] for n in PAPER_SET if n not in paper}
    if missing:
        extra = quarter_rollouts(missing, env_kwargs, [first_seed], keep_trajectories=True)
        paper.update({name: runs[0] for name, runs in extra.trajectories.items()})
    paper = {name: paper[name] for name in PAPER_SET}
    paths = {}
    paths.update(paper_figures(paper, out))
    first = {name: runs[0] for name, runs in trajectories.items() if runs}
    if first:
        paths["psd_body_acc"] = str(psd_figure(first, make_quarter_config(env_kwargs).dt, out))
    sweep = robustness_sweep(env_kwargs, quick=quick, progress=progress)
    document["robustness"] = sweep
    paths["robustness_ms"] = str(robustness_figure(sweep, out))
    return paths


def paper_figures(paper: Mapping[str, Any], out: Path) -> dict[str, str]:
    """Figs 2-6 of the paper: road, body acceleration, deflections, force."""
    plt = pyplot()
    reference = next(iter(paper.values()))
    t = reference.time
    paths = {}
    fig, ax = plt.subplots(figsize=(8, 3), layout="constrained")
    ax.plot(t, reference.road_height[:, 0] * 1e3, color="saddlebrown", lw=0.9)
    ax.set(xlabel="time (s)", ylabel="road height (mm)", title="Fig. 2: road displacement")
    ax.grid(alpha=0.3)
    paths["fig2_road"] = save_figure(fig, out / "fig2_road.png")
    panels = (
        ("fig3_body_acc", "body_acc", 1.0, "sprung-mass acceleration (m/s²)", "Fig. 3"),
        ("fig4_susp_defl", "susp_defl", 1e3, "suspension deflection (mm)", "Fig. 4"),
        ("fig5_tire_defl", "tire_defl", 1e3, "wheel (tyre) deflection (mm)", "Fig. 5"),
        ("fig6_force", "force", 1.0, "control force (N)", "Fig. 6"),
    )
    # The ordinary optimum is drawn last (on top), a little thicker, so that it stays
    # visible among the lines it is compared with; the legend keeps the paper's order.
    drawn = sorted(paper, key=lambda name: name == "optimal_alpha0")
    for key, attr, scale, label, number in panels:
        fig, ax = plt.subplots(figsize=(8, 3.6), layout="constrained")
        lines = {}
        for name in drawn:
            if attr == "force" and name == "passive":
                continue
            traj = paper[name]
            (lines[name],) = ax.plot(
                traj.time,
                figure_column(traj, attr) * scale,
                lw=1.3 if name == "optimal_alpha0" else 0.8,
                label=PAPER_LABELS.get(name, name),
                **controller_style(name),
            )
        ax.set(xlabel="time (s)", ylabel=label, title=f"{number}: {label}")
        ax.grid(alpha=0.3)
        shown = [lines[name] for name in paper if name in lines]
        legend_below(fig, shown, ncol=len(shown))
        paths[key] = save_figure(fig, out / f"{key}.png")
    return paths


def figure_column(traj: Trajectory, name: str) -> FloatArray:
    """The quarter car's trajectory column ``name``: its force (N) or one of its outputs."""
    return traj.force[:, 0] if name == "force" else traj.output(name)


def psd_figure(first: Mapping[str, Any], dt: float, out: Path) -> Path:
    """PSD of body acceleration per controller, with the ISO 2631-1 Wk weighting."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.8), layout="constrained")
    for name, traj in first.items():
        f, psd = comfort.acceleration_psd(traj.output("body_acc"), dt)
        keep = f > 0
        ax.loglog(f[keep], psd[keep], lw=1.0, label=name, **controller_style(name))
    top = max(np.max(comfort.acceleration_psd(t.output("body_acc"), dt)[1]) for t in first.values())
    # The road has no harmonics above its band: show five decades below the peak.
    ax.set_ylim(top * 1e-5, top * 3)
    ax.set(xlabel="frequency (Hz)", ylabel="body acceleration PSD ((m/s²)²/Hz)")
    ax.grid(alpha=0.3, which="both")
    wk = ax.twinx()
    f = np.logspace(-1, np.log10(0.5 / dt), 200)
    wk.semilogx(f, comfort.wk_weighting(f), color="0.6", lw=3.0, alpha=0.6, label="ISO 2631-1 Wk")
    wk.set_ylabel("Wk weighting |W(f)|")
    wk.set_ylim(0, 1.2)
    ax.set_zorder(wk.get_zorder() + 1)  # the spectra above the weighting curve
    ax.patch.set_visible(False)
    fig.legend(handles=ax.get_lines() + wk.get_lines(), loc="outside right upper", fontsize=8)
    ax.set_title("Body acceleration spectrum (first evaluation road)")
    return Path(save_figure(fig, out / "psd_body_acc.png"))


def robustness_sweep(
    env_kwargs: Mapping[str, Any], *, quick: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Sprung mass -20 %..+40 %, controllers designed for the nominal car.

    The plant's ``ms`` is set through a degenerate ``param_ranges`` interval, so the
    observation scaling and every controller stay those of the nominal configuration.
    """
    factors = [0.8, 1.0, 1.4] if quick else [0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]
    seeds = [EVAL_SEED_BASE] if quick else [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    available = quarter_controllers()
    controllers = {n: available[n] for n in ROBUSTNESS_SET}
    nominal = make_quarter_config(env_kwargs).params
    results: dict[str, Any] = {"ms_factor": factors, "controllers": {}}
    for factor in factors:
        kwargs = dict(env_kwargs)
        ms = nominal.ms * factor
        kwargs["param_ranges"] = {"ms": (ms, ms)}
        runs = quarter_rollouts(controllers, kwargs, seeds)
        for name, episodes in runs.per_episode.items():
            summary = summarize(episodes)
            entry = results["controllers"].setdefault(name, {"mean_cost": [], "ratio": []})
            entry["mean_cost"].append(summary["mean_cost"]["mean"])
            entry["ratio"].append(summary["optimality_ratio"]["mean"])
    return results


def robustness_figure(sweep: Mapping[str, Any], out: Path) -> Path:
    """Mean cost and J/J* against the sprung-mass change, one legend below both panels."""
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.4), layout="constrained")
    x = 100.0 * (np.asarray(sweep["ms_factor"]) - 1.0)
    for name, entry in sweep["controllers"].items():
        style = controller_style(name)
        ax1.plot(x, entry["mean_cost"], marker="o", label=name, **style)
        if name != "passive":
            ax2.plot(x, entry["ratio"], marker="o", label=name, **style)
    ax1.set(xlabel="sprung-mass change (%)", ylabel="mean stage cost", yscale="log")
    ax2.set(xlabel="sprung-mass change (%)", ylabel="J / J* (optimum of the actual car)")
    plain_log_axis(ax1.yaxis)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
    handles = ax1.get_lines()
    legend_below(fig, handles, ncol=len(handles))
    fig.suptitle("Robustness: controllers designed for the nominal car")
    return Path(save_figure(fig, out / "robustness_ms.png"))
