"""J°, the information-limited optimum of each observation mode, and every controller's J/J°.

J* (the clairvoyant optimum) knows the whole road; no causal law reaches it. J° of an
observation mode is the cost of the best causal law with that mode's observations
(:data:`J_OPTIMUM_LAWS`): the state's LQG with a road estimator
(:class:`baselines.state_lqg.StateLQGPolicy`), LQ preview, full information, the sensors'
LQG. Each controller's ``information_ratio`` is its cost over J° of its own observation
mode on the same road: below 1 it beats the best law of its information (an oracle's is
below 1 by construction), at 1 it matches it. Where ``max_force`` binds, J° of a mode is
the lower mean cost of its law (clipped by the env) and its MPC (:data:`LIMITED_LAWS`) when
both ran. The document's ``information_optimum`` records per mode the law, its mean cost
on the test roads and its exact stationary expected cost (:func:`stationary_of`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from baselines.control import DynamicLaw, gauss_markov_cost, stationary_cost
from baselines.evaluation.common import ControllerSpec
from baselines.kalman import single_blas_thread
from baselines.policies import LQRPolicy

J_OPTIMUM_LAWS = {
    "state": "state_lqg",
    "preview": "preview_lq",
    "full": "full_information_discrete",
    "sensors": "sensor_lqg",
}
"""Observation mode -> the controller whose cost is J° of that mode."""

LIMITED_LAWS = {"state": "mpc_state", "preview": "mpc_preview", "full": "mpc_full"}
"""Observation mode -> its law under a binding force limit (MPC), J° where it costs less."""

RATIO = "information_ratio"
"""The per-episode metric J/J°."""


def information_laws(
    per_episode: Mapping[str, list[dict[str, float]]], binds: bool
) -> dict[str, str]:
    """Observation mode -> the controller of ``per_episode`` whose cost is its J°.

    The mode's :data:`J_OPTIMUM_LAWS` entry; where ``max_force`` binds (``binds``) the
    lower mean cost of it and the mode's :data:`LIMITED_LAWS` entry, of those that ran.
    Modes with neither are left out.
    """

    def mean(name: str) -> float:
        return float(np.mean([ep["mean_cost"] for ep in per_episode[name]]))

    laws = {}
    for mode, law in J_OPTIMUM_LAWS.items():
        candidates = [law, LIMITED_LAWS[mode]] if binds and mode in LIMITED_LAWS else [law]
        present = [name for name in candidates if name in per_episode]
        if present:
            laws[mode] = min(present, key=mean)
    return laws


def add_information_ratio(
    per_episode: Mapping[str, list[dict[str, float]]],
    specs: Mapping[str, ControllerSpec],
    laws: Mapping[str, str],
    references: Mapping[str, list[dict[str, float]]] | None = None,
) -> None:
    """Add ``information_ratio`` (J over J° of its mode on the same road) to every episode
    of every controller whose observation mode has a J° law in ``laws`` (its episodes in
    ``references``, default ``per_episode``)."""
    references = per_episode if references is None else references
    for name, episodes in per_episode.items():
        law = laws.get(specs[name].obs_mode)
        if law is None:
            continue
        for ep, reference in zip(episodes, references[law], strict=True):
            ep[RATIO] = ep["mean_cost"] / reference["mean_cost"]


def stationary_of(policy: Any) -> dict[str, Any] | None:
    """The exact stationary expected cost of a J° law, and the road it is taken on.

    A law linear in the state and the road (``linear_law``): on the random-phase road's
    spectrum (:func:`baselines.control.stationary_cost`, ``"road": "harmonic"``). A Kalman
    filter's law (``dynamic_law``): on the Gaussian road its filter is designed for, each
    harmonic a narrow-band process of time constant ``road_time_constant``
    (:func:`baselines.control.gauss_markov_cost`, ``"road": "gauss_markov"``; there the
    law is the H2 optimum), with the discrete LQR's cost on that same road beside it for
    the state. None for a law that is neither (MPC).
    """
    config = policy.config
    model, amplitudes, coherent = policy.model, config.amplitudes, config.coherent_tracks
    law = getattr(policy, "dynamic_law", None)
    if isinstance(law, DynamicLaw):
        tau = float(policy.road_time_constant)
        with single_blas_thread():
            cost = gauss_markov_cost(model, law, amplitudes, tau, coherent)
            out = {"cost": cost, "road": "gauss_markov", "road_time_constant": tau}
            if config.obs_mode == "state":
                out["lqr_cost_same_road"] = gauss_markov_cost(
                    model, _lqr_law(policy), amplitudes, tau, coherent
                )
        return out
    linear = policy.linear_law
    if linear is None:
        return None
    return {"cost": stationary_cost(model, linear[0], linear[1], amplitudes, coherent),
            "road": "harmonic"}  # fmt: skip


def _lqr_law(policy: Any) -> DynamicLaw:
    """The discrete LQR of ``policy``'s env (heights where observed) as a static
    :class:`DynamicLaw` (no state of its own)."""
    lqr = LQRPolicy(policy.config)
    m, n, q = lqr.K.shape[0], lqr.K.shape[1], lqr.Kr.shape[1]
    return DynamicLaw(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((0, q)), np.zeros((m, 0)),
                      lqr.K, lqr.Kr)  # fmt: skip


def information_summary(
    per_episode: Mapping[str, list[dict[str, float]]],
    laws: Mapping[str, str],
    policies: Mapping[str, Any],
) -> dict[str, dict[str, Any]]:
    """The document's ``information_optimum``: per mode the J° law, its mean cost over the
    test roads (``mean_cost``) and its exact stationary expected cost
    (:func:`stationary_of`; ``stationary_cost`` None where there is none)."""
    out = {}
    for mode, law in laws.items():
        stationary = stationary_of(policies[law])
        cost = None if stationary is None else stationary.pop("cost")
        entry = {
            "controller": law,
            "mean_cost": float(np.mean([ep["mean_cost"] for ep in per_episode[law]])),
            "stationary_cost": cost if cost is None or np.isfinite(cost) else None,  # JSON
        }
        if stationary is not None:
            entry["stationary_road"] = stationary.pop("road")
            entry.update({k: v if np.isfinite(v) else None for k, v in stationary.items()})
        out[mode] = entry
    return out


def with_information(
    per_episode: Mapping[str, list[dict[str, float]]],
    specs: Mapping[str, ControllerSpec],
    policies: Mapping[str, Any],
    binds: bool,
    run_laws: Callable[[dict[str, ControllerSpec]], Any],
    registry: Mapping[str, ControllerSpec],
) -> dict[str, dict[str, Any]]:
    """J/J° on every episode (:func:`add_information_ratio`) and the document's
    ``information_optimum`` (:func:`information_summary`).

    J° is a yardstick like J*: the J° law of every observation mode among ``specs`` that
    did not run among them is rolled out on the same roads by ``run_laws`` (``{name: spec}
    -> PairedRuns``, its spec from ``registry``) and kept out of the controllers (its entry
    says ``"in_table": false``), so a controller's J/J° does not depend on which others ran.
    """
    modes = {spec.obs_mode for spec in specs.values()}
    missing = {J_OPTIMUM_LAWS[m]: registry[J_OPTIMUM_LAWS[m]] for m in sorted(modes)
               if m in J_OPTIMUM_LAWS and J_OPTIMUM_LAWS[m] not in per_episode}  # fmt: skip
    every, built = dict(per_episode), dict(policies)
    if missing:
        extra = run_laws(missing)
        every.update(extra.per_episode)
        built.update(extra.policies)
    laws = information_laws(every, binds)
    add_information_ratio(per_episode, specs, laws, every)
    summary = information_summary(every, laws, built)
    for entry in summary.values():
        entry["in_table"] = entry["controller"] in per_episode
    return summary


def information_columns(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` with :data:`RATIO` after the last of J/J*, J/J*_c and J/J_sa_best."""
    ratios = [i for i, k in enumerate(names)
              if k in ("optimality_ratio", "constrained_ratio", "sa_best_ratio")]  # fmt: skip
    at = ratios[-1] + 1 if ratios else len(names)
    return (*names[:at], RATIO, *names[at:])


def information_markdown(document: Mapping[str, Any]) -> str:
    """The note under a table on J/J° and J° per mode; "" without ``information_optimum``."""
    info = document.get("information_optimum")
    if not info:
        return ""
    lines = []
    for mode, entry in info.items():
        text = f"- {mode}: `{entry['controller']}`, mean cost {entry['mean_cost']:.4f}"
        if entry.get("stationary_cost") is not None:
            text += f", stationary {entry['stationary_cost']:.4f}"
            if entry.get("stationary_road") == "gauss_markov":
                text += (
                    f" (on the Gaussian road of the filter, time constant "
                    f"{entry['road_time_constant']:g} s"
                )
                if "lqr_cost_same_road" in entry:
                    text += f"; the discrete LQR there: {entry['lqr_cost_same_road']:.4f}"
                text += ")"
        lines.append(text)
    return (
        "J/J° is the episode's mean cost over J° of the controller's observation mode on the "
        "same road: the cost of the best causal law with those observations (below 1: it "
        "beats that law; an oracle's is below 1 by construction). J° per mode (stationary: "
        "the exact expected cost, on the road spectrum for a law linear in the state and "
        "road, on the Gaussian road a filter is designed for otherwise):\n\n"
        + "\n".join(lines)
        + "\n\n"
    )


__all__ = [
    "J_OPTIMUM_LAWS",
    "LIMITED_LAWS",
    "RATIO",
    "add_information_ratio",
    "information_columns",
    "information_laws",
    "information_markdown",
    "information_summary",
    "stationary_of",
    "with_information",
]
