"""ISO 2631-1 comfort weighting in the cost: the Wk filter as linear states of the vehicle.

``cost_weighting="iso2631"`` weighs the vertical body acceleration the way ISO 2631-1 judges
comfort, through the Wk frequency weighting, and keeps the problem linear: the filter
(:func:`gym_suspension.comfort.wk_state_space`, 8 states) is appended to the description,
driven by each vertical body acceleration ``a = C_a x + Du_a u + Dr_a r``:

    dz/dt = Af z + Bf a,      a_w = Cf z + Df a,

and ``a_w`` becomes an output of kind ``"weighted_body_acc"``, which takes the cost weight
``body_acc`` while the unweighted acceleration keeps its place in ``info`` with weight 0.
Every LQ law, the clairvoyant optimum J* and the constrained optimum are then designed for
the weighted cost, exactly. Pitch and roll accelerations stay unweighted.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gym_suspension.comfort import wk_state_space
from gym_suspension.vehicles.description import LinearVehicle, TireForce

FloatArray = npt.NDArray[np.float64]

COST_WEIGHTINGS = ("none", "iso2631")
"""``cost_weighting``: the raw outputs, or the vertical acceleration through ISO 2631-1's Wk."""


def _pad(matrix: FloatArray, columns: int) -> FloatArray:
    return np.hstack([matrix, np.zeros((matrix.shape[0], columns))])


def with_comfort_weighting(vehicle: LinearVehicle) -> LinearVehicle:
    """The vehicle with a Wk filter on each vertical body acceleration (see module doc).

    The new states are ``"<output>_wk1"`` ... ``"<output>_wk8"``, the new outputs
    ``"<output>_wk"`` (kind ``"weighted_body_acc"``), after the vehicle's own.
    """
    v = vehicle
    Af, Bf, Cf, Df = wk_state_space()
    nf = Af.shape[0]
    accs = [int(i) for i in v.outputs_of_kind("body_acc")]
    if not accs:
        raise ValueError(f"the {v.name} vehicle has no vertical body acceleration to weigh")
    k = len(accs)
    n, m, q = v.n_states, v.n_inputs, v.n_contacts
    A = np.zeros((n + k * nf, n + k * nf))
    A[:n, :n] = v.A
    B = np.vstack([v.B, np.zeros((k * nf, m))])
    Eh = np.vstack([v.Eh, np.zeros((k * nf, q))])
    C_new, Du_new, Dr_new = [], [], []
    for j, i in enumerate(accs):
        rows = slice(n + j * nf, n + (j + 1) * nf)
        A[rows, :n] = Bf @ v.C[i : i + 1]
        A[rows, rows] = Af
        B[rows] = Bf @ v.Du[i : i + 1]
        Eh[rows] = Bf @ v.Dr[i : i + 1]
        row = np.zeros((1, n + k * nf))
        row[:, :n] = Df @ v.C[i : i + 1]
        row[:, rows] = Cf
        C_new.append(row)
        Du_new.append(Df @ v.Du[i : i + 1])
        Dr_new.append(Df @ v.Dr[i : i + 1])
    extra = k * nf
    Ca, Da = v.body_acc_at_actuators
    names = [f"{v.outputs[i]}_wk{s + 1}" for i in accs for s in range(nf)]
    return LinearVehicle(
        name=v.name,
        A=A,
        B=B,
        E=np.vstack([v.E, np.zeros((extra, q))]),
        Eh=Eh,
        C=np.vstack([_pad(v.C, extra), *C_new]),
        Du=np.vstack([v.Du, *Du_new]),
        Dr=np.vstack([v.Dr, *Dr_new]),
        states=(*v.states, *names),
        inputs=v.inputs,
        outputs=(*v.outputs, *(f"{v.outputs[i]}_wk" for i in accs)),
        output_kinds=(*v.output_kinds, *("weighted_body_acc",) * k),
        contacts=v.contacts,
        actuator_velocity=_pad(v.actuator_velocity, extra),
        body_velocity=_pad(v.body_velocity, extra),
        body_acc_at_actuators=(_pad(Ca, extra), Da),
        tire=TireForce(_pad(v.tire.Tx, extra), v.tire.Th, v.tire.Tv, v.tire.static_load),
        params=v.params,
    )
