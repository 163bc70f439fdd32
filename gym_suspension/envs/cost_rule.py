"""Cost weights from the passive vehicle's RMS: the rule behind the vehicles' v1 defaults.

Bryson's rule weighs each quantity by one over the square of its acceptable size; here that
size is what the passive vehicle already does. Each output kind (heave, pitch and roll
acceleration, suspension deflection, tyre deflection) weighs ``1 / mean_i(RMS_i^2)`` over
its outputs i, their exact stationary RMS on the configured road with the actuators off,
and the force ``1 / mean(max_force^2)``: every output at its passive RMS then costs about
1 per step, and so does a force at its limit.
:data:`~gym_suspension.physics.cost.VEHICLE_COST_WEIGHTS` holds the rule's rounded values
on the default road, the defaults of ``HalfCar-v1``, ``FullCar-v1`` and
``TrackedVehicle-v1``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.physics.cost import WEIGHT_LIMIT, CostWeights
from gym_suspension.validation import integer


def output_scales(vehicle: str, **kwargs: Any) -> dict[str, float]:
    """The passive vehicle's RMS of each output kind it weighs, ``sqrt(mean_i RMS_i^2)``.

    ``kwargs`` are the env's keywords (``road_class``, ``speed``, ``params``, ...; default:
    the default road). Under ``cost_weighting="iso2631"`` a kind's weight applies to its
    weighted accelerations (the raw ones weigh 0), so those are its scale.

    Returns
    -------
    dict
        Kind (``body_acc``, ``pitch_acc``, ``roll_acc``, ``susp_defl``, ``tire_defl``) ->
        RMS in its SI unit, for the kinds the vehicle has.
    """
    config = make_vehicle_config(kwargs, "output_scales", vehicle)
    model = config.passive_model
    rms = model.passive_rms(config.amplitudes, config.coherent_tracks)["outputs"]
    kinds = model.vehicle.output_kinds
    weighted = {k.removeprefix("weighted_") for k in kinds if k.startswith("weighted_")}
    squares: dict[str, list[float]] = {}
    for value, kind in zip(rms, kinds, strict=True):
        if kind in weighted:
            continue  # weighs 0: its weighted twin carries the kind's weight
        squares.setdefault(kind.removeprefix("weighted_"), []).append(float(value) ** 2)
    return {kind: math.sqrt(float(np.mean(s))) for kind, s in squares.items()}


def round_significant(value: float, digits: int) -> float:
    """``value`` rounded to ``digits`` significant figures (2.6e4 for 25 731 at 2)."""
    return float(f"{value:.{digits - 1}e}")


def kind_weight(kind: str, scale: float) -> float:
    """``1 / scale^2``, or a ValueError when the road leaves ``kind`` (nearly) unexcited."""
    if not scale > 0.0 or 1.0 / scale**2 > WEIGHT_LIMIT:
        raise ValueError(
            f"the passive RMS of {kind} is {scale!r}, so small that its weight 1 / RMS^2 "
            f"would exceed {WEIGHT_LIMIT:g}: this road hardly excites it (identical tracks "
            "leave the roll still); pass cost_weights to gym.make instead"
        )
    return 1.0 / scale**2


def passive_rms_weights(vehicle: str, significant: int | None = 2, **kwargs: Any) -> CostWeights:
    """The :class:`CostWeights` of the passive-RMS rule (see the module docstring).

    Parameters
    ----------
    vehicle : str
        ``"quarter"``, ``"half"``, ``"full"`` or ``"tracked"``.
    significant : int or None
        Significant figures each weight is rounded to (default 2, as
        :data:`~gym_suspension.physics.cost.VEHICLE_COST_WEIGHTS`); None: unrounded.
    **kwargs
        The env's keywords (the road, the speed, ``max_force``, ...): the rule on that
        configuration. ``cost_weights`` is not one of them (the rule replaces it).

    Returns
    -------
    CostWeights
        A kind the vehicle lacks keeps its :class:`CostWeights` default (it weighs nothing).
    """
    if "cost_weights" in kwargs:
        raise TypeError("passive_rms_weights() got the keyword 'cost_weights': the rule sets it")
    if significant is not None:
        significant = integer("significant", significant, low=1, high=15)
    config = make_vehicle_config(kwargs, "passive_rms_weights", vehicle)
    scales = output_scales(vehicle, **kwargs)
    weights: Mapping[str, float] = {kind: kind_weight(kind, s) for kind, s in scales.items()}
    weights = {**weights, "force": 1.0 / float(np.mean(config.max_forces**2))}
    if significant is not None:
        weights = {k: round_significant(w, significant) for k, w in weights.items()}
    return dataclasses.replace(CostWeights(), **weights)


__all__ = ["kind_weight", "output_scales", "passive_rms_weights", "round_significant"]
