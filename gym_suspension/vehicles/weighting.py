"""ISO 2631-1 comfort weighting in the cost: the Wk and We filters as linear states.

``cost_weighting="iso2631"`` weighs the body accelerations the way ISO 2631-1 judges
comfort and keeps the problem linear: each vertical body acceleration goes through the Wk
frequency weighting (:func:`gym_suspension.comfort.wk_state_space`, 8 states), each pitch
and roll acceleration (rad/s^2) through the rotational weighting We
(:func:`gym_suspension.comfort.we_state_space`, 6 states). Each filter is appended to the
description, driven by its acceleration ``a = C_a x + Du_a u + Dr_a r``:

    dz/dt = Af z + Bf a,      a_w = Cf z + Df a,

and ``a_w`` becomes an output of kind ``"weighted_body_acc"``, ``"weighted_pitch_acc"`` or
``"weighted_roll_acc"``, which takes the cost weight ``body_acc``, ``pitch_acc`` or
``roll_acc`` while the unweighted acceleration keeps its place in ``info`` with weight 0
(:func:`gym_suspension.physics.discrete.output_weights`). Every LQ law, the clairvoyant
optimum J* and the constrained optimum are then designed for the weighted cost, exactly.
The quarter car has only the vertical acceleration, so only Wk.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gym_suspension.comfort import weighting_state_space
from gym_suspension.vehicles.description import LinearVehicle, TireForce

FloatArray = npt.NDArray[np.float64]

COST_WEIGHTINGS = ("none", "iso2631")
"""``cost_weighting``: the raw outputs, or the body accelerations through ISO 2631-1's Wk
(vertical) and We (pitch, roll)."""

WEIGHTED_KINDS = {
    "body_acc": ("Wk", "weighted_body_acc"),
    "pitch_acc": ("We", "weighted_pitch_acc"),
    "roll_acc": ("We", "weighted_roll_acc"),
}
"""Kind of a raw acceleration -> (its ISO 2631-1 weighting, the weighted output's kind)."""


def _pad(matrix: FloatArray, columns: int) -> FloatArray:
    return np.hstack([matrix, np.zeros((matrix.shape[0], columns))])


def _filters(v: LinearVehicle) -> list[tuple[int, str, str, tuple[FloatArray, ...]]]:
    """(output index, weighting, weighted kind, (Af, Bf, Cf, Df)) of every acceleration
    to weigh, vertical first."""
    found = []
    for kind, (weighting, weighted_kind) in WEIGHTED_KINDS.items():
        realisation = weighting_state_space(weighting)
        found += [(int(i), weighting, weighted_kind, realisation) for i in v.outputs_of_kind(kind)]
    return found


def with_comfort_weighting(vehicle: LinearVehicle) -> LinearVehicle:
    """The vehicle with a Wk filter on each vertical body acceleration and a We filter on
    each pitch and roll acceleration (see module doc).

    The new states are ``"<output>_wk1"`` ... ``"<output>_wk8"`` (``_we1`` ... ``_we6``
    for We), the new outputs ``"<output>_wk"`` / ``"<output>_we"``, after the vehicle's
    own, in the order of the weighted outputs.
    """
    v = vehicle
    if not len(v.outputs_of_kind("body_acc")):
        raise ValueError(f"the {v.name} vehicle has no vertical body acceleration to weigh")
    filters = _filters(v)
    n, m, q = v.n_states, v.n_inputs, v.n_contacts
    extra = sum(f[3][0].shape[0] for f in filters)
    A = np.zeros((n + extra, n + extra))
    A[:n, :n] = v.A
    B = np.vstack([v.B, np.zeros((extra, m))])
    Eh = np.vstack([v.Eh, np.zeros((extra, q))])
    C_new, Du_new, Dr_new, names, outputs = [], [], [], [], []
    at = n
    for i, weighting, _, (Af, Bf, Cf, Df) in filters:
        rows = slice(at, at + Af.shape[0])
        at = rows.stop
        A[rows, :n] = Bf @ v.C[i : i + 1]
        A[rows, rows] = Af
        B[rows] = Bf @ v.Du[i : i + 1]
        Eh[rows] = Bf @ v.Dr[i : i + 1]
        row = np.zeros((1, n + extra))
        row[:, :n] = Df @ v.C[i : i + 1]
        row[:, rows] = Cf
        C_new.append(row)
        Du_new.append(Df @ v.Du[i : i + 1])
        Dr_new.append(Df @ v.Dr[i : i + 1])
        tag = weighting.lower()
        names += [f"{v.outputs[i]}_{tag}{s + 1}" for s in range(Af.shape[0])]
        outputs.append(f"{v.outputs[i]}_{tag}")
    Ca, Da = v.body_acc_at_actuators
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
        outputs=(*v.outputs, *outputs),
        output_kinds=(*v.output_kinds, *(f[2] for f in filters)),
        contacts=v.contacts,
        actuator_velocity=_pad(v.actuator_velocity, extra),
        body_velocity=_pad(v.body_velocity, extra),
        body_acc_at_actuators=(_pad(Ca, extra), Da),
        tire=TireForce(_pad(v.tire.Tx, extra), v.tire.Th, v.tire.Tv, v.tire.static_load),
        params=v.params,
    )
