"""Skyhook at every station, one damping minimising the exact stationary cost."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.optimize

from baselines.control.common import FloatArray, checked_model
from baselines.control.frequency import stationary_cost
from gym_suspension.physics.discrete import VehicleModel


def skyhook_gain(
    model: VehicleModel,
    amplitudes: npt.ArrayLike,
    coherent_tracks: bool = False,
    bounds: tuple[float, float] = (10.0, 1e6),
    xatol: float = 1e-4,
) -> tuple[float, FloatArray]:
    """One skyhook damping ``c`` (N s/m) for every station and its gain ``K = c Bv``.

    ``u_i = -c (body_velocity @ x)_i``: a damper from the body point above actuator i to
    the inertial "sky". ``c`` minimises the exact stationary mean cost
    (:func:`stationary_cost`) of the env's road, a bounded 1-D search on ``log c`` to
    ``xatol`` (the QuarterCar-v0 table searches to scipy's default, 1e-5:
    :data:`baselines.evaluation.controllers.QUARTER_SKYHOOK_TOLERANCE`).

    Returns ``(c, K (m, n))``.
    """
    m = checked_model(model)
    Bv = m.vehicle.body_velocity
    low, high = bounds
    if not (0 < low < high and np.isfinite(high)):
        raise ValueError(f"bounds must satisfy 0 < low < high < inf (N s/m), got {bounds!r}")

    def cost(log_c: float) -> float:
        return stationary_cost(m, np.exp(log_c) * Bv, None, amplitudes, coherent_tracks)

    best = scipy.optimize.minimize_scalar(
        cost, bounds=(np.log(low), np.log(high)), method="bounded", options={"xatol": xatol}
    )
    c = float(np.exp(best.x))
    return c, c * Bv


__all__ = [
    "skyhook_gain",
]
