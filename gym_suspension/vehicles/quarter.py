"""The quarter car (paper eq. 6, corrected) as a :class:`LinearVehicle`.

Deflection coordinates ``x = [xs - xu, xu - xr, dxs, dxu]``: the road enters through its
velocity only, one contact, one actuator. The matrices are those of
:mod:`gym_suspension.physics.quarter_dynamics`, so every v1 number is unchanged.
"""

from __future__ import annotations

import numpy as np

from gym_suspension.physics.quarter_dynamics import (
    OUTPUT_NAMES,
    STATE_NAMES,
    continuous_matrices,
    output_matrices,
)
from gym_suspension.vehicles.description import Contact, LinearVehicle, TireForce
from gym_suspension.vehicles.quarter_params import QuarterCarParams


def quarter_car(params: QuarterCarParams | None = None) -> LinearVehicle:
    """The quarter car of ``params`` (default: the paper's Table 2)."""
    params = QuarterCarParams() if params is None else params
    if not isinstance(params, QuarterCarParams):
        raise TypeError(f"params must be a QuarterCarParams, got {params!r}")
    A, B, D = continuous_matrices(params)
    C, Du = output_matrices(params)
    return LinearVehicle(
        name="quarter",
        A=A,
        B=B[:, None],
        E=D[:, None],
        Eh=np.zeros((4, 1)),
        C=C,
        Du=Du[:, None],
        Dr=np.zeros((3, 1)),
        states=STATE_NAMES,
        inputs=("force",),
        outputs=OUTPUT_NAMES,
        output_kinds=("body_acc", "susp_defl", "tire_defl"),
        contacts=(Contact("wheel", track=0, offset=0.0),),
        actuator_velocity=np.array([[0.0, 0.0, 1.0, -1.0]]),
        body_velocity=np.array([[0.0, 0.0, 1.0, 0.0]]),
        body_acc_at_actuators=(C[:1], Du[:1, None]),
        tire=TireForce(
            Tx=np.array([[0.0, params.kt, 0.0, params.bt]]),
            Th=np.zeros((1, 1)),
            Tv=np.array([[-params.bt]]),
            static_load=np.array([params.static_tire_load]),
        ),
        params=params,
    )
