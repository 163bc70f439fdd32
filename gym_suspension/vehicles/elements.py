"""Where the nonlinear elements act on a :class:`LinearVehicle`: bump stops and tyre lift-off.

Both elements are forces the linear description already has a place for:

- a **bump stop** at station i is a stiff spring ``k_i`` that acts along the suspension
  beyond the rattle space ``r``, ``u_bs,i = -k_i (s_i - r)`` for ``s_i > r`` and
  ``-k_i (s_i + r)`` for ``s_i < -r`` (``s_i`` the suspension deflection, extension +).
  It acts where the actuator's physical force acts: through ``B`` (ideal actuator) or
  through the force state's column of ``A`` (actuator lag), so :func:`force_columns`;
- a **unilateral tyre** carries ``max(0, L_c - f_c)``, ``L_c`` the static load and
  ``f_c = Tx x + Th r + Tv p`` the dynamic tyre force of the description (positive when it
  unloads the tyre). The linear model applies ``-f_c`` to the wheel through the column
  ``G_c`` of :func:`wheel_force_columns` (a unit upward force on wheel c); in the air the
  tyre term is replaced by ``-L_c`` (the wheel's share of gravity is no longer carried).

docs/nonlinear.md derives the static loads and the mode matrices of
:mod:`gym_suspension.physics.piecewise`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.validation import short_repr
from gym_suspension.vehicles.actuators import lag_state_names
from gym_suspension.vehicles.description import LinearVehicle
from gym_suspension.vehicles.full import full_car_mechanics
from gym_suspension.vehicles.half import half_car_mechanics
from gym_suspension.vehicles.tracked import tracked_mechanics

FloatArray = npt.NDArray[np.float64]

BUMP_STOP_RATIO = 10.0
"""Default bump-stop stiffness per station, in multiples of that station's suspension
spring ``ks``: stiff enough that the stop holds the deflection within ~1 cm of the rattle
space under the largest dynamic loads of the default roads, soft enough (a wheel-hop
frequency on the stop of ~sqrt(10 ks / mu)) that the exact event-driven integration needs
no tiny steps. Production rubber/polyurethane stops are progressive, reaching 5-20 ks."""

TIRE_CONTACTS = ("bilateral", "unilateral")
"""Tyre contact models: "bilateral" (linear, the tyre can pull) or "unilateral" (lift-off)."""


def station_stiffness(vehicle: LinearVehicle) -> FloatArray:
    """(m,) suspension spring stiffness of each station (N/m), from the vehicle's params."""
    params = vehicle.params
    if vehicle.name == "quarter":
        return np.array([float(params.ks)])
    builders = {"half": half_car_mechanics, "full": full_car_mechanics,
                "tracked": tracked_mechanics}  # fmt: skip
    if vehicle.name not in builders:
        raise ValueError(
            f"no default bump-stop stiffness for the {vehicle.name!r} vehicle; give "
            "bump_stop_stiffness (N/m) explicitly"
        )
    return np.array([float(s.ks) for s in builders[vehicle.name](params).stations])


BUMP_STOP_STIFFNESS_LIMIT = 1e8
"""Largest ``bump_stop_stiffness`` taken (N/m, per station): 100 kN/mm, over a hundred times
the defaults (10 ks, 3e5-9e5 N/m) and fifty times the end rate of the stiffest progressive
stops. Stiffer stops bounce a wheel at thousands of rad/s: at 1e9 N/m a wheel pressed into
a 3 mm rattle space switches its stops over 200 times in a 0.05 s step (the event-driven
step's cap), and at 1e200 N/m the step cannot even allocate its guard samples."""


def check_bump_stop_stiffness(value: Any, n_stations: int) -> FloatArray:
    """``value`` (one number or one per station, N/m) as (m,) floats in
    (0, :data:`BUMP_STOP_STIFFNESS_LIMIT`], or a ValueError naming the argument.

    A 0-d array is one number (as ``max_force`` takes it).
    """
    allowed = (f"a finite number > 0 and <= {BUMP_STOP_STIFFNESS_LIMIT:.0e} N/m, or "
               f"{n_stations} of them (one per station)").replace("e+0", "e")  # fmt: skip
    per_station = isinstance(value, (tuple, list)) or (
        isinstance(value, np.ndarray) and value.ndim > 0
    )
    values = value if per_station else [value]
    if (isinstance(value, np.ndarray) and value.ndim > 1) or len(values) not in (1, n_stations):
        raise ValueError(f"bump_stop_stiffness must be {allowed}, got {short_repr(value)}")
    out = [_one_stiffness(v, value, allowed) for v in values]
    return np.broadcast_to(np.array(out), (n_stations,)).copy()


def _one_stiffness(v: Any, value: Any, allowed: str) -> float:
    """One station's stiffness ``v`` (of the option's ``value``) as a float, or an error."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"bump_stop_stiffness must be {allowed}, got {short_repr(value)}")
    k = float(v)
    if not 0.0 < k <= BUMP_STOP_STIFFNESS_LIMIT:  # False for NaN too
        raise ValueError(f"bump_stop_stiffness must be {allowed}, got {short_repr(value)}")
    return k


def _lag_states(vehicle: LinearVehicle) -> int:
    """Number of trailing actuator-force states (``with_actuator_lag``), 0 for ideal."""
    m = vehicle.n_inputs
    return m if vehicle.states[-m:] == lag_state_names(vehicle) else 0


def force_columns(vehicle: LinearVehicle) -> tuple[FloatArray, FloatArray]:
    """``(F (n, m), DF (p, m))``: how a physical force along each suspension enters.

    ``dx/dt += F f`` and ``y += DF f`` for forces ``f`` (N) acting like the actuators'
    (pushing the body up and the wheel down). Ideal actuator: ``F = B``, ``DF = Du``. With
    actuator lag the command drives a force state, and the physical force acts through that
    state's column of ``A`` (the force-state rows excluded) and of ``C``.
    """
    lag = _lag_states(vehicle)
    if not lag:
        return vehicle.B.copy(), vehicle.Du.copy()
    n = vehicle.n_states
    F = vehicle.A[:, n - lag :].copy()
    F[n - lag :] = 0.0
    return F, vehicle.C[:, n - lag :].copy()


def suspension_rows(vehicle: LinearVehicle) -> FloatArray:
    """(m, n) rows ``S`` of the suspension deflections ``s = S x``, one per station.

    Raises ValueError if the deflections are not one pure state function per actuator (the
    stop acts along the actuator of the same index) or their rates are not the actuator
    velocities.
    """
    v = vehicle
    rows = v.outputs_of_kind("susp_defl")
    S = v.C[rows]
    if rows.size != v.n_inputs or np.any(v.Du[rows]) or np.any(v.Dr[rows]):
        raise ValueError(
            f"bump stops need one suspension deflection per actuator, a function of the state "
            f"alone; the {v.name} vehicle has {rows.size} for {v.n_inputs} actuators"
        )
    if not np.allclose(S @ v.A, v.actuator_velocity, rtol=1e-12, atol=1e-12):
        raise ValueError(
            f"the {v.name} vehicle's suspension deflections do not move with its actuator "
            "velocities: the bump stops cannot be placed along its actuators"
        )
    return S


def wheel_force_columns(vehicle: LinearVehicle) -> FloatArray:
    """(n, q) columns ``G_c``: the state derivative of a unit upward force on wheel c (1/N).

    Absolute coordinates (the road height enters through the tyre stiffness):
    ``Eh_c = -G_c Th_cc``, since the tyre term of the wheel's equation is ``-f_c``.
    Deflection coordinates (the quarter car: the tyre deflection is a state ``j``, carried by
    the tyre spring alone): ``A[:, j] = -G_c Tx[c, j]``.
    """
    v, t = vehicle, vehicle.tire
    G = np.zeros((v.n_states, v.n_contacts))
    tire_rows = v.outputs_of_kind("tire_defl")
    for c in range(v.n_contacts):
        if t.Th[c, c] != 0.0:
            G[:, c] = -v.Eh[:, c] / t.Th[c, c]
            continue
        row = v.C[tire_rows[c]] if c < tire_rows.size else np.zeros(v.n_states)
        picked = np.flatnonzero(row)
        if picked.size != 1 or t.Tx[c, picked[0]] == 0.0:
            raise ValueError(
                f"cannot locate the tyre force of contact {v.contacts[c].name!r} of the "
                f"{v.name} vehicle (neither a tyre stiffness on the road height nor a tyre "
                "deflection state)"
            )
        j = picked[0]
        G[:, c] = -v.A[:, j] / t.Tx[c, j]
    return G


def bump_stop(susp_defl: FloatArray | float, rattle_space: float) -> npt.NDArray[np.bool_]:
    """The bump-stop flag: ``|susp_defl| > rattle_space`` (m), the one rule of every step.

    The numpy reference step applies it to the suspension outputs; the compiled step makes
    the same comparison on each float.
    """
    return np.abs(susp_defl) > rattle_space
