"""Exact frequency-domain figures of every vehicle's linear baselines.

(a) :func:`transmissibility_figure`: every kind of output's response to the road of
track 0 (the front road; every contact of that track sees it delayed), per law that is
linear and time invariant in ``x`` and the measured road (passive, skyhook, LQR, LQ with
alpha = 1, preview LQ), from the sampled closed loop
(:func:`baselines.control.transmissibility`), 0.1-20 Hz on log axes.

(b) :func:`psd_figure`: the exact PSD of the heave (CG) acceleration on the env's road,
``|H(f)|^2`` times the road's PSD at its harmonics, summed over independent tracks
(:func:`baselines.control.heave_acc_psd`), for every stationary linear law
(the full-information laws too: they are defined at the road's harmonics). It replaces a
periodogram of one episode by its expectation over the random phases.

Styles from :func:`baselines.evaluation.figure_style.style`, legends under the axes,
plain decimal log ticks (:func:`baselines.evaluation.figure_style.plain_log_axis`). The
quarter car's figures of the paper's Section 4 are :mod:`baselines.evaluation.paper_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.control import Feedforward, heave_acc_psd, transmissibility
from baselines.evaluation.figure_style import (
    legend_below,
    plain_log_axis,
    pyplot,
    save_figure,
    style,
)
from gym_suspension.physics.discrete import VehicleModel

FloatArray = npt.NDArray[np.float64]
Law = tuple[FloatArray, Feedforward | None]

TRANSMISSIBILITY_SET = ("passive", "skyhook", "lqr_x", "lqr", "lqr_alpha1", "preview_lq")
"""Laws of figure (a): linear and time invariant at every frequency."""
FREQUENCY_RANGE_HZ = (0.1, 20.0)
_UNITS = {
    "body_acc": "heave acc / road acc",
    "pitch_acc": "pitch acc / road acc (rad/m)",
    "roll_acc": "roll acc / road acc (rad/m)",
    "susp_defl": "susp. deflection / road (m/m)",
    "tire_defl": "tyre deflection / road (m/m)",
    "weighted_body_acc": "Wk-weighted heave acc / road acc",
    "weighted_pitch_acc": "We-weighted pitch acc / road acc (rad/m)",
    "weighted_roll_acc": "We-weighted roll acc / road acc (rad/m)",
}


def transmissibility_outputs(model: VehicleModel, track: int = 0) -> list[str]:
    """The outputs of figure (a): every body acceleration, then the suspension and the
    tyre deflection at the front and the rear contact of ``track``."""
    v = model.vehicle
    names = [o for o, k in zip(v.outputs, v.output_kinds, strict=True) if k.endswith("_acc")]
    on_track = [c for c in range(v.n_contacts) if v.contacts[c].track == track]
    front = min(on_track, key=lambda c: v.contacts[c].offset)
    rear = max(on_track, key=lambda c: v.contacts[c].offset)
    for kind in ("susp_defl", "tire_defl"):
        index = v.outputs_of_kind(kind)
        for c in dict.fromkeys((front, rear)):
            names.append(v.outputs[int(index[c])])
    return names


def transmissibility_figure(
    model: VehicleModel,
    laws: Mapping[str, Law],
    out: str | Path,
    *,
    track: int = 0,
    n_points: int = 300,
) -> Path:
    """Figure (a) into ``out/transmissibility.png``; ``laws`` name -> ``(K, feedforward)``."""
    plt = pyplot()
    v = model.vehicle
    f = np.logspace(*np.log10(FREQUENCY_RANGE_HZ), n_points)
    names = transmissibility_outputs(model, track)
    curves = {
        name: transmissibility(model, f, K, ff, track=track)
        for name, (K, ff) in laws.items()
        if name in TRANSMISSIBILITY_SET
    }
    if not curves:
        raise ValueError(f"laws must hold one of {TRANSMISSIBILITY_SET}, got {sorted(laws)}")
    cols = 2 if len(names) <= 6 else 3
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.9 * rows), layout="constrained")
    axes = np.atleast_1d(axes).ravel()
    handles = {}
    for ax, output in zip(axes, names, strict=False):
        kind = v.output_kinds[v.outputs.index(output)]
        for law, curve in curves.items():
            (handles[law],) = ax.loglog(f, curve[output], lw=1.1, label=law, **style(law))
        ax.set_title(output, fontsize=9)
        ax.set_xlabel("frequency (Hz)", fontsize=8)
        ax.set_ylabel(_UNITS[kind], fontsize=8)
        ax.set_xlim(*FREQUENCY_RANGE_HZ)
        ax.grid(alpha=0.3, which="both")
        plain_log_axis(ax.xaxis)
        plain_log_axis(ax.yaxis)
        ax.tick_params(labelsize=7, which="both")
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    road = "front road" if v.n_tracks == 1 else f"road of track {track} (other track flat)"
    fig.suptitle(
        f"{v.name}: exact closed-loop transmissibility to the {road}, every contact delayed "
        f"(dt {model.dt:g} s, {model.speed:g} m/s)",
        fontsize=10,
    )
    legend_below(fig, list(handles.values()), ncol=len(handles))
    return Path(save_figure(fig, Path(out) / "transmissibility.png"))


def psd_figure(
    model: VehicleModel,
    laws: Mapping[str, Law],
    amplitudes: npt.ArrayLike,
    out: str | Path,
    *,
    coherent_tracks: bool = False,
    output: str | None = None,
) -> Path:
    """Figure (b) into ``out/psd_<output>.png``: exact PSD of ``output`` per law (by default
    the body's vertical acceleration: ``heave_acc``, the quarter car's ``body_acc``)."""
    output = output or vertical_acceleration(model)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.8), layout="constrained")
    top = 0.0
    for name, (K, ff) in laws.items():
        f, psd = heave_acc_psd(model, K, ff, amplitudes, coherent_tracks, output=output)
        ax.loglog(f, psd, lw=1.1, label=name, **style(name))
        top = max(top, float(psd.max()))
    ax.set_ylim(top * 1e-6, top * 3)
    ax.set(xlabel="frequency (Hz)", ylabel=f"{output} PSD ((m/s²)²/Hz)")
    ax.grid(alpha=0.3, which="both")
    plain_log_axis(ax.xaxis)
    plain_log_axis(ax.yaxis)
    v = model.vehicle
    tracks = (
        ""
        if v.n_tracks == 1
        else (", identical tracks" if coherent_tracks else ", independent tracks")
    )
    ax.set_title(
        f"{v.name}: exact {output} PSD, |H|² x road PSD at the road's harmonics{tracks}",
        fontsize=10,
    )
    legend_below(fig, ax.get_lines(), ncol=min(len(laws), 5))
    return Path(save_figure(fig, Path(out) / f"psd_{output}.png"))


def vertical_acceleration(model: VehicleModel) -> str:
    """The name of the vehicle's vertical body acceleration (its first output of that kind)."""
    v = model.vehicle
    return v.outputs[int(v.outputs_of_kind("body_acc")[0])]


def write_all(document: dict[str, Any], out_dir: str | Path) -> dict[str, str]:
    """Both figures of an evaluation ``document`` holding ``"_policies"`` (on a road with
    events also :func:`~baselines.evaluation.transient_figures.write_transient_figure`);
    returns paths."""
    policies = document.get("_policies", {})
    laws = {name: p.linear_law for name, p in policies.items() if p.linear_law is not None}
    if not laws:
        raise ValueError("the document holds no policy with a stationary linear law")
    any_policy = next(iter(policies.values()))
    model, config = any_policy.model, any_policy.config
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    if any(name in TRANSMISSIBILITY_SET for name in laws):
        paths["transmissibility"] = str(transmissibility_figure(model, laws, out))
    paths[f"psd_{vertical_acceleration(model)}"] = str(
        psd_figure(model, laws, config.amplitudes, out, coherent_tracks=config.coherent_tracks)
    )
    if "transients" in document:  # a road with events: its time response too
        from baselines.evaluation.transient_figures import write_transient_figure

        paths["transient_response"] = str(write_transient_figure(document, out))
    return paths


__all__ = [
    "FREQUENCY_RANGE_HZ",
    "TRANSMISSIBILITY_SET",
    "psd_figure",
    "transmissibility_figure",
    "transmissibility_outputs",
    "vertical_acceleration",
    "write_all",
]
