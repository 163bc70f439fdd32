"""The step of any vehicle, as pure array functions (the numpy reference step).

Everything is batched over a trailing axis of cars: ``x`` (n, B), ``u`` (m, B), the
road under the contacts ``r``, ``p`` (q, B), the disturbance ``d`` (n, B). One car is
B = 1. The quantities describe the start of the step, as the envs' info does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.vehicles.elements import bump_stop

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class StepResult:
    """One step of B cars: the next state and what the info reports about the step start.

    ``x_next`` (n, B), ``outputs`` (p, B) controlled outputs, ``cost`` (B,) the stage
    cost, ``bump_stop`` (B,) some suspension beyond the rattle space, ``tire_liftoff``
    (B,) some tyre unloaded beyond its static load.
    """

    x_next: FloatArray
    outputs: FloatArray
    cost: FloatArray
    bump_stop: BoolArray
    tire_liftoff: BoolArray


def controlled_outputs(
    model: VehicleModel, x: FloatArray, u: FloatArray, r: FloatArray
) -> FloatArray:
    """``y = C x + Du u + Dr r`` (p, B)."""
    v = model.vehicle
    y = v.C @ x + v.Du @ u
    if v.senses_road_height:
        y = y + v.Dr @ r
    return y


def stage_cost(model: VehicleModel, y: FloatArray, u: FloatArray) -> FloatArray:
    """``c = sum_i W_i y_i^2 + r |u|^2`` (B,); equals ``x'Qx + 2x'Nu + u'Ru`` plus road terms."""
    return model.W @ np.square(y) + model.weights.force * np.sum(np.square(u), axis=0)


def tire_force(model: VehicleModel, x: FloatArray, r: FloatArray, p: FloatArray) -> FloatArray:
    """Dynamic tyre force per contact (q, B), positive when it unloads the tyre (N)."""
    t = model.vehicle.tire
    return t.Tx @ x + t.Th @ r + t.Tv @ p


def vehicle_step(
    model: VehicleModel,
    x: FloatArray,
    u: FloatArray,
    d: FloatArray,
    r: FloatArray,
    p: FloatArray,
    rattle_space: float,
) -> StepResult:
    """``x_{k+1} = Ad x_k + Bd u_k + d_k``, the outputs, the stage cost and the limit flags."""
    v = model.vehicle
    y = controlled_outputs(model, x, u, r)
    susp = y[v.outputs_of_kind("susp_defl")]
    return StepResult(
        x_next=model.Ad @ x + model.Bd @ u + d,
        outputs=y,
        cost=stage_cost(model, y, u),
        bump_stop=np.any(bump_stop(susp, rattle_space), axis=0),
        tire_liftoff=np.any(tire_force(model, x, r, p) > v.tire.static_load[:, None], axis=0),
    )
