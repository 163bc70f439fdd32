"""The baselines each evaluation runs, by name: every vehicle's, and the QuarterCar-v0 table's.

The registry both command lines, their figures and
:func:`baselines.evaluation.scoring.score` read the controllers from; it imports the
policies and :mod:`baselines.evaluation.common`, no other evaluation module.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from baselines.evaluation.common import ControllerSpec
from baselines.mpc import MPCPolicy
from baselines.observer import SensorLQGPolicy
from baselines.policies import (
    ClairvoyantPolicy,
    ConstrainedClairvoyantPolicy,
    FullInformationPolicy,
    LQRPolicy,
    PassivePolicy,
    PreviewPolicy,
    SkyhookPolicy,
)
from baselines.semi_active import ACTIVE_REFERENCES, semi_active_controllers
from baselines.state_lqg import StateLQGPolicy
from gym_suspension import ENV_ID

Registry = dict[str, ControllerSpec]

QUARTER_SKYHOOK_TOLERANCE = 1e-5
"""The ``QuarterCar-v0`` table's skyhook searches ``log c`` to scipy's default ``xatol``,
1e-5 (every other evaluation to the policy's default, 1e-4), so its damping and its
table do not move."""


# ----- the QuarterCar-v0 table ---------------------------------------------------------------
def quarter_controllers() -> Registry:
    """Every analytic baseline of the ``QuarterCar-v0`` table, each in the observation mode
    it needs (the laws of :func:`baseline_controllers`, with that table's labels, its
    skyhook tolerance and its oracle within the force limits)."""
    return {
        "passive": ControllerSpec("state", PassivePolicy, "open loop"),
        "skyhook": ControllerSpec(
            "state",
            lambda e: SkyhookPolicy(e, tolerance=QUARTER_SKYHOOK_TOLERANCE),
            "skyhook (tuned)",
        ),
        "lqr": ControllerSpec("state", LQRPolicy, "discrete LQR on x"),
        "lqr_alpha1": ControllerSpec(
            "state",
            lambda e: LQRPolicy(e, discrete=False, alpha=1.0),
            "continuous LQ on x, alpha = 1",
        ),
        "preview_lq": ControllerSpec("preview", PreviewPolicy, "discrete LQ preview"),
        "optimal_alpha0": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="exact", alpha=0.0),
            "Theorem 1, alpha = 0 (ordinary optimal)",
        ),
        "published_alpha1": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="published", alpha=1.0),
            "Theorem 1 as published, alpha = 1",
        ),
        "exact_alpha1": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="exact", alpha=1.0),
            "Theorem 1 corrected, alpha = 1",
        ),
        "full_information_discrete": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="discrete"),
            "discrete full-information LQ",
        ),
        "sensor_lqg": ControllerSpec(
            "sensors",
            SensorLQGPolicy,
            "LQG from body acc + susp defl (Kalman filter on car + road)",
        ),
        "state_lqg": ControllerSpec(
            "state",
            StateLQGPolicy,
            "LQG from the state (Kalman filter on car + road): J° of the state",
        ),
        "clairvoyant": ControllerSpec(
            "state",
            lambda e: ClairvoyantPolicy(e, within_limits=True),
            "clairvoyant optimum (oracle)",
        ),
    }


CAUSAL = (
    "passive",
    "skyhook",
    "lqr",
    "lqr_alpha1",
    "state_lqg",
    "preview_lq",
    "optimal_alpha0",
    "sensor_lqg",
)
"""The baselines that see no future road (no oracle, no full information), and the
ordinary optimal full-information law (causal in the ``full`` observation)."""


def best_causal(document: Mapping[str, Any], obs_mode: str | None = None) -> str:
    """The causal baseline of an evaluation ``document`` with the lowest mean cost (among
    those of ``obs_mode`` if given)."""
    specs = {**baseline_controllers(), **quarter_controllers()}
    present = [
        c
        for c in CAUSAL
        if c in document["controllers"] and (obs_mode is None or specs[c].obs_mode == obs_mode)
    ]
    if not present:
        raise ValueError(f"no causal baseline for obs_mode={obs_mode!r} in the document")
    return min(present, key=lambda c: document["controllers"][c]["mean_cost"]["mean"])


def quarter_limited_controllers() -> Registry:
    """MPC in each information mode (:mod:`baselines.mpc`): added to the ``QuarterCar-v0``
    table when ``max_force`` binds."""
    return {
        "mpc_state": ControllerSpec("state", MPCPolicy, "MPC (horizon 50) on x"),
        "mpc_preview": ControllerSpec("preview", MPCPolicy, "MPC (horizon 50) with the preview"),
        "mpc_full": ControllerSpec("full", MPCPolicy, "MPC (horizon 50), full information"),
    }


# ----- every vehicle's evaluation ------------------------------------------------------------
def baseline_controllers() -> Registry:
    """Every analytic baseline of the vehicles, each in the observation mode it needs."""
    return {
        "passive": ControllerSpec("state", PassivePolicy, "open loop"),
        "skyhook": ControllerSpec(
            "state", SkyhookPolicy, "skyhook at every station, one c (exact cost)"
        ),
        "lqr": ControllerSpec(
            "state", LQRPolicy, "discrete LQR on x and the heights under the contacts"
        ),
        "lqr_x": ControllerSpec(
            "state",
            lambda e: LQRPolicy(e, road=False),
            "discrete LQR on x alone (the road taken as 0)",
        ),
        "lqr_alpha1": ControllerSpec(
            "state",
            lambda e: LQRPolicy(e, discrete=False, alpha=1.0),
            "continuous LQ with alpha = 1 on x and the heights under the contacts",
        ),
        "preview_lq": ControllerSpec(
            "preview", PreviewPolicy, "discrete LQ preview (wheelbase preview)"
        ),
        "optimal_alpha0": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="exact", alpha=0.0),
            "Theorem 1, alpha = 0 (ordinary optimal, continuous design)",
        ),
        "published_alpha1": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="published", alpha=1.0),
            "Theorem 1 as published, alpha = 1",
        ),
        "exact_alpha1": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="exact", alpha=1.0),
            "Theorem 1 corrected, alpha = 1",
        ),
        "full_information_discrete": ControllerSpec(
            "full",
            lambda e: FullInformationPolicy(e, form="discrete"),
            "discrete full-information LQ (road-height terms included)",
        ),
        "sensor_lqg": ControllerSpec(
            "sensors",
            SensorLQGPolicy,
            "LQG from body accelerations + suspension deflections (Kalman filter on vehicle "
            "+ per-track road)",
        ),
        "state_lqg": ControllerSpec(
            "state",
            StateLQGPolicy,
            "LQG from the state and heights (Kalman filter on vehicle + per-track road): J° "
            "of the state",
        ),
        "clairvoyant": ControllerSpec(
            "state", ClairvoyantPolicy, "clairvoyant optimum J* (oracle, unconstrained)"
        ),
    }


def limited_controllers() -> Registry:
    """The controllers added when ``max_force`` binds: MPC per information, the J*_c replay."""
    return {
        "mpc_state": ControllerSpec(
            "state", MPCPolicy, "MPC (horizon 50), x and the heights under the contacts"
        ),
        "mpc_preview": ControllerSpec(
            "preview", MPCPolicy, "MPC (horizon 50) with the preview road"
        ),
        "mpc_full": ControllerSpec(
            "full", MPCPolicy, "MPC (horizon 50) with full road information"
        ),
        "clairvoyant_constrained": ControllerSpec(
            "state", ConstrainedClairvoyantPolicy, "replays J*_c (oracle within max_force)"
        ),
    }


def is_semi_active(env_kwargs: Mapping[str, Any] | None) -> bool:
    """Whether ``env_kwargs`` ask for semi-active dampers (``actuator="semi_active"``)."""
    return (env_kwargs or {}).get("actuator") == "semi_active"


def semi_active_evaluation_controllers() -> Registry:
    """The controllers of a semi-active env: its laws, the clairvoyant semi-active best
    and the active references (:mod:`baselines.semi_active`)."""
    return {**semi_active_controllers(), **ACTIVE_REFERENCES}


# ----- which evaluation, with which defaults -----------------------------------------------
def family_only_options() -> frozenset[str]:
    """Env options that only the family's code takes (actuator variants, nonlinear elements)."""
    from gym_suspension.envs.config import VehicleConfig
    from gym_suspension.envs.quarter_config import EnvConfig

    family = {f.name for f in dataclasses.fields(VehicleConfig)}
    return frozenset(family - {f.name for f in dataclasses.fields(EnvConfig)})


def uses_family_evaluation(env_id: str, env_kwargs: Mapping[str, Any] | None) -> bool:
    """Whether :mod:`baselines.evaluation.vehicles` scores ``env_id``: every vehicle but the
    quarter car, and the quarter car with a family-only option (e.g. semi-active dampers)."""
    return env_id != ENV_ID or bool(family_only_options() & set(env_kwargs or {}))


def default_controllers(
    env_id: str, env_kwargs: Mapping[str, Any] | None
) -> tuple[Registry, Registry]:
    """``(baselines, limited)`` an evaluation of ``env_id`` runs by default: every baseline,
    and those that join when ``max_force`` binds (none for semi-active dampers, whose laws
    command dampings, not forces)."""
    if not uses_family_evaluation(env_id, env_kwargs):
        return quarter_controllers(), quarter_limited_controllers()
    if is_semi_active(env_kwargs):
        return semi_active_evaluation_controllers(), {}
    return baseline_controllers(), limited_controllers()


def available_controllers(env_id: str, env_kwargs: Mapping[str, Any] | None) -> Registry:
    """Every controller name an evaluation of ``env_id`` with ``env_kwargs`` accepts."""
    baselines, limited = default_controllers(env_id, env_kwargs)
    return {**baselines, **limited}


__all__ = [
    "CAUSAL",
    "QUARTER_SKYHOOK_TOLERANCE",
    "available_controllers",
    "baseline_controllers",
    "best_causal",
    "default_controllers",
    "family_only_options",
    "is_semi_active",
    "limited_controllers",
    "quarter_controllers",
    "quarter_limited_controllers",
    "semi_active_evaluation_controllers",
    "uses_family_evaluation",
]
