"""Actuator dynamics as a transform of a :class:`LinearVehicle`.

An ideal actuator applies the commanded force at once. A real one (a hydraulic or
electromagnetic actuator) follows its command with a lag; the simplest model is a
first-order lag per actuator,

    df/dt = (u_cmd - f) / tau,

with the physical force ``f`` acting where the command acted before. The transform
:func:`with_actuator_lag` appends the ``m`` force states to the vehicle's state, so
everything downstream (the exact zero-order-hold discretisation, the exact road inputs,
the envs, the compiled step, every baseline and the clairvoyant bound J*) works unchanged
on the augmented vehicle: the action becomes the force *command* ``u_cmd``.

The lag is an option of the vehicle family's envs (``actuator="lag"`` and
``actuator_time_constant`` of :class:`gym_suspension.envs.config.VehicleConfig`);
the quarter car's v1 env (``QuarterCar-v0``) keeps its ideal actuator.
"""

from __future__ import annotations

import math

import numpy as np

from gym_suspension.vehicles.description import LinearVehicle, TireForce

ACTUATORS = ("ideal", "lag")
"""Actuator models: "ideal" (the force is the command) or "lag" (first-order lag)."""

DEFAULT_TIME_CONSTANT = 0.02
"""Default lag time constant (s): a bandwidth of 1 / (2 pi tau) ~ 8 Hz, the order of
the force bandwidth of the hydraulic and electromagnetic suspension actuators, above the
body modes (~1-2 Hz) and near the wheel hop (~10 Hz), where a lag matters."""


TIME_CONSTANT_RANGE = (1e-5, 1e3)
"""Allowed ``actuator_time_constant`` (s), ends included. 10 us is a bandwidth of ~16 kHz,
a hundred times the fastest (electromagnetic, ~1 ms) suspension actuators: a faster lag is
the ideal actuator (``actuator="ideal"``). 1000 s is a force that takes hours to follow its
command: no actuator at all. Beyond these ends the augmented vehicle's poles (-1/tau) fall
outside what its stability check can resolve: 1e200 s puts a pole at -1e-200, 1e-200 s one
so fast that rounding hides the body's damping."""


def check_time_constant(tau: object) -> float:
    """``tau`` as a float, or a ValueError naming the argument, its value and what is allowed.

    A 0-d array is one number (what ``np.asarray`` or a numpy reduction gives).

    Parameters
    ----------
    tau : object
        The actuator time constant (s).

    Returns
    -------
    float
        ``tau``, within :data:`TIME_CONSTANT_RANGE`.
    """
    low, high = TIME_CONSTANT_RANGE
    allowed = f"in [{low:g}, {high:g}] s (faster: use actuator='ideal'; slower: no actuator)"
    value = tau[()] if isinstance(tau, np.ndarray) and tau.ndim == 0 else tau
    number = math.nan  # what is not a real number fails as NaN does
    if not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        message = f"a finite number > 0 (s), got {tau!r}; allowed: {allowed}"
        raise ValueError(f"actuator_time_constant must be {message}")
    if not low <= number <= high:
        raise ValueError(f"actuator_time_constant must be {allowed}, got {tau!r}")
    return number


def lag_state_name(actuator: str) -> str:
    """The name of the lag's force state of actuator ``actuator``: ``"force_<actuator>"``.

    The quarter car's one actuator is itself named ``"force"``; its state is
    ``"actuator_force"``, not the stuttering ``"force_force"``.
    """
    return "actuator_force" if actuator == "force" else f"force_{actuator}"


def lag_state_names(vehicle: LinearVehicle) -> tuple[str, ...]:
    """The names of the lag's force states of ``vehicle``'s actuators, in input order."""
    return tuple(lag_state_name(name) for name in vehicle.inputs)


def _check_new_state_names(vehicle: LinearVehicle, force_states: tuple[str, ...]) -> None:
    """Raise when a lag force state's name is already one of ``vehicle``'s states."""
    taken = sorted(set(force_states) & set(vehicle.states))
    if taken:
        raise ValueError(
            f"the {vehicle.name} vehicle already has state(s) {taken}: the lag's force states "
            f"{force_states} must be new names"
        )


def _lagged_dynamics(vehicle: LinearVehicle, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A', B')``: the vehicle's dynamics with the force states and their lag appended."""
    v = vehicle
    n, m = v.n_states, v.n_inputs
    identity = np.eye(m)
    A = np.block([[v.A, v.B], [np.zeros((m, n)), -identity / tau]])
    B = np.vstack([np.zeros((n, m)), identity / tau])
    return A, B


def _pad_columns(matrix: np.ndarray, m: int, extra: np.ndarray | None = None) -> np.ndarray:
    """``[matrix, extra]`` (``extra`` m zero columns by default): rows over the new state."""
    rows = matrix.shape[0]
    return np.hstack([matrix, np.zeros((rows, m)) if extra is None else extra])


def _pad_rows(matrix: np.ndarray, m: int) -> np.ndarray:
    """``[[matrix], [0]]``: m zero rows for the force states, which the road does not drive."""
    return np.vstack([matrix, np.zeros((m, matrix.shape[1]))])


def with_actuator_lag(vehicle: LinearVehicle, tau: float) -> LinearVehicle:
    """The vehicle with a first-order lag ``df/dt = (u - f) / tau`` on every actuator.

    The state gains one force state per actuator, named by :func:`lag_state_name`
    (``"force_<actuator>"``; the quarter car's ``"actuator_force"``) (N), the physical
    force, acting where the command acted on ``vehicle``:

        A' = [[A, B], [0, -I/tau]],  B' = [[0], [I/tau]],  E' = [[E], [0]],  Eh' = [[Eh], [0]]

    The outputs see the physical force: ``C' = [C, Du]``, ``Du' = 0``, ``Dr' = Dr``. The
    actuator and body velocities and the tyre forces do not depend on the force (their rows
    gain zero columns); the body acceleration above the actuators does, through the force
    state: ``Ca' = [Ca, Da]``, ``Da' = 0``.

    Parameters
    ----------
    vehicle : LinearVehicle
        The vehicle with ideal actuators.
    tau : float
        Time constant (s), in :data:`TIME_CONSTANT_RANGE`.

    Returns
    -------
    LinearVehicle
        The augmented vehicle, ``n + m`` states, same inputs (now the force commands),
        outputs and contacts. Its name is ``vehicle.name``; its params are the vehicle's.

    Raises
    ------
    ValueError
        If ``tau`` is not in :data:`TIME_CONSTANT_RANGE`, or a force state's name is already
        a state's.
    """
    tau = check_time_constant(tau)
    v = vehicle
    m = v.n_inputs
    force_states = lag_state_names(v)
    _check_new_state_names(v, force_states)
    A, B = _lagged_dynamics(v, tau)
    Ca, Da = v.body_acc_at_actuators
    return LinearVehicle(
        name=v.name,
        A=A,
        B=B,
        E=_pad_rows(v.E, m),
        Eh=_pad_rows(v.Eh, m),
        C=_pad_columns(v.C, m, v.Du),
        Du=np.zeros((v.n_outputs, m)),
        Dr=v.Dr,
        states=(*v.states, *force_states),
        inputs=v.inputs,
        outputs=v.outputs,
        output_kinds=v.output_kinds,
        contacts=v.contacts,
        actuator_velocity=_pad_columns(v.actuator_velocity, m),
        body_velocity=_pad_columns(v.body_velocity, m),
        body_acc_at_actuators=(_pad_columns(Ca, m, Da), np.zeros((m, m))),
        tire=TireForce(_pad_columns(v.tire.Tx, m), v.tire.Th, v.tire.Tv, v.tire.static_load),
        params=v.params,
    )
