"""Semi-active dampers: a controllable damper per station in place of the passive one.

A semi-active damper (magnetorheological, or a valve-controlled hydraulic damper) sets
its damping coefficient ``c``, not its force. At station ``i`` it pushes body and wheel
apart with

    f_i = -c_i v_i,        v_i = (actuator_velocity x)_i,        c_i in [c_min, c_max],

``v_i`` the relative velocity across the station, body point minus wheel (the
:class:`~gym_suspension.vehicles.description.LinearVehicle`'s ``actuator_velocity``
rows), so ``f_i v_i = -c_i v_i^2 <= 0``: it can only dissipate. With a force limit
``max_force`` the force is also clipped to ``|f_i| <= max_force_i``, which scales it
towards zero and keeps it dissipative.

The damper *replaces* the passive damper of its station: the vehicle's description is
built with that passive damping set to zero (:func:`semi_active_vehicle`), and the
damper's force acts where the actuator's force acted, so it enters as the force input
``u``. To keep the exact linear step, the force is computed from the state at the start
of each step and held over the step, as the active force is (a zero-order hold at the
control rate): within a step the true relative velocity changes while the force does
not, so the dissipation inequality holds at the sampling instants, where the env reports
it.

What the action commands is the env option ``damper_command`` (:data:`DAMPER_COMMANDS`):

- ``"damping"`` (default): ``a_i`` in [-1, 1] maps affinely to ``c_i``, ``-1 -> c_min``,
  ``1 -> c_max`` (:func:`damping_of_action`).
- ``"force"``: ``a_i`` is a force demand added to the passive damper's force,
  ``f_i = -b_i v_i + a_i max_force_i`` (``b_i`` the passive damping replaced), and the
  damper realises the dissipative force closest to it,
  ``c_i = clip(b_i - a_i max_force_i / v_i, c_min, c_max)`` (``clip(b_i)`` where
  ``v_i = 0``, where every ``c`` gives the force 0; :func:`damping_of_force_demand`), the
  rule of the clipped laws (continuous skyhook, clipped LQR). Action 0 is the passive
  damper. A policy linear in the state is a linear force law, where under ``"damping"``
  it is a damping odd in the state, to which the road's sign symmetry leaves no
  first-order gain (docs/semi_active.md). Every force the damper can apply,
  ``clip(-c v, -max_force, max_force)`` for ``c`` in range, is the one of some action
  (:func:`action_of_damping`) while ``|v_i| <= max_force_i / (b_i - c_min)`` (2.5 m/s for
  the quarter car's defaults); faster, the softest damping reached is
  ``b_i - max_force_i / |v_i|``.

:func:`semi_active_forces` is the one place the force is computed; the single env and the
vector env both call it, on a trailing axis of B vehicles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.vehicles.description import LinearVehicle, undamped_allowed
from gym_suspension.vehicles.registry import vehicle_spec

FloatArray = npt.NDArray[np.float64]

DEFAULT_DAMPING_RANGE = (300.0, 5000.0)
"""Default ``(c_min, c_max)`` of every semi-active damper, N s/m: from a nearly open valve
to about 4.5 times the quarter car's passive 1095 N s/m, the range of production
magnetorheological dampers of a car corner."""

DAMPER_FIELDS: dict[str, tuple[str, ...]] = {
    "quarter": ("bs",),
    "half": ("bsf", "bsr"),
    "full": ("bsf", "bsr"),
    "tracked": ("bs",),
}
"""The parameter fields of each vehicle holding its stations' passive suspension damping."""

DAMPER_COMMANDS = ("damping", "force")
"""The ``damper_command`` options: what a semi-active env's action sets (module docstring)."""

_RESIDUAL_TOL = 1e-9  # relative: the passive damping must be a damper across each station


def check_damping_range(value: object) -> tuple[float, float]:
    """``value`` as ``(c_min, c_max)``, or a ValueError naming it, its value and what is allowed.

    Parameters
    ----------
    value : object
        A pair of finite numbers, N s/m, with ``0 <= c_min <= c_max`` and ``c_max > 0``.

    Returns
    -------
    tuple of float
        ``(c_min, c_max)``.
    """
    allowed = "a pair (c_min, c_max) of finite numbers with 0 <= c_min <= c_max, c_max > 0 (N s/m)"
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list, np.ndarray)):
        raise ValueError(f"damping_range must be {allowed}, got {value!r}")
    if len(value) != 2:
        raise ValueError(f"damping_range must be {allowed}, got {len(value)} values {value!r}")
    pair = []
    for name, v in zip(("c_min", "c_max"), value, strict=True):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ValueError(f"damping_range must be {allowed}; {name} is {v!r}")
        f = float(v)
        if not math.isfinite(f):
            raise ValueError(f"damping_range must be {allowed}; {name} is {v!r}")
        if f < 0.0:
            raise ValueError(
                f"damping_range must be {allowed}; {name} = {v!r} is negative (a damper "
                "cannot have negative damping: that would supply energy)"
            )
        pair.append(f)
    c_min, c_max = pair
    if c_min > c_max:
        raise ValueError(f"damping_range must be {allowed}; got c_min = {c_min} > c_max = {c_max}")
    if c_max == 0.0:
        raise ValueError(f"damping_range must be {allowed}; got c_max = 0 (no damper)")
    return c_min, c_max


def check_damper_command(value: object) -> str:
    """``value`` if it is one of :data:`DAMPER_COMMANDS`, else a ValueError naming it."""
    if not isinstance(value, str) or value not in DAMPER_COMMANDS:
        raise ValueError(f"damper_command must be one of {DAMPER_COMMANDS}, got {value!r}")
    return value


@dataclass(frozen=True, eq=False)
class SemiActiveDamper:
    """The semi-active dampers of a vehicle: what :func:`semi_active_forces` needs.

    Attributes
    ----------
    velocity : (m, n) ndarray
        Relative velocity across each station, body point minus wheel (m/s per state).
    c_min, c_max : float
        Damping range of every damper, N s/m.
    max_forces : (m,) ndarray
        Force limit of each damper, N.
    passive_damping : (m,) ndarray
        The passive damping each damper replaces, N s/m (the vehicle's nominal ``bs``).
    command : str
        What the action sets, one of :data:`DAMPER_COMMANDS` (the env's ``damper_command``).
    """

    velocity: FloatArray
    c_min: float
    c_max: float
    max_forces: FloatArray
    passive_damping: FloatArray
    command: str = "damping"


def damping_of_action(damper: SemiActiveDamper, actions: npt.ArrayLike) -> FloatArray:
    """``c = c_min + (clip(a, -1, 1) + 1) / 2 (c_max - c_min)``, N s/m, same shape as ``a``."""
    a = np.minimum(np.maximum(np.asarray(actions, dtype=float), -1.0), 1.0)  # clip, faster
    return damper.c_min + 0.5 * (a + 1.0) * (damper.c_max - damper.c_min)


def damping_of_force_demand(
    damper: SemiActiveDamper, actions: npt.ArrayLike, velocity: npt.ArrayLike
) -> FloatArray:
    """``c = clip(b - clip(a, -1, 1) max_force / v, c_min, c_max)`` (``clip(b)`` at ``v = 0``).

    The damping whose force ``-c v`` is closest to the demand ``-b v + a max_force``, ``b``
    the passive damping; ``actions`` and ``velocity`` (m/s) are (m, B), and so is the
    result, N s/m.
    """
    a = np.minimum(np.maximum(np.asarray(actions, dtype=float), -1.0), 1.0)
    v = np.asarray(velocity, dtype=float)
    extra = a * damper.max_forces[:, None]
    b = np.broadcast_to(damper.passive_damping[:, None], extra.shape)
    ratio = np.divide(-extra, v, out=np.zeros(extra.shape), where=v != 0.0) + b
    return np.minimum(np.maximum(ratio, damper.c_min), damper.c_max)


def damping_of_command(
    damper: SemiActiveDamper, actions: npt.ArrayLike, velocity: npt.ArrayLike
) -> FloatArray:
    """The damping (m, B) that the actions (m, B) set under ``damper.command``, N s/m."""
    if damper.command == "force":
        return damping_of_force_demand(damper, actions, velocity)
    return damping_of_action(damper, actions)


def action_of_damping(
    damper: SemiActiveDamper, damping: npt.ArrayLike, velocity: npt.ArrayLike | None = None
) -> FloatArray:
    """The action that sets damping ``c`` (clipped to the range) under ``damper.command``.

    ``"damping"``: the inverse of :func:`damping_of_action`. ``"force"``: the demand of the
    force ``-c v`` over the passive damper's, ``clip((b - c) v / max_force, -1, 1)``, which
    needs the relative velocity ``velocity`` (m/s, broadcast with ``damping``, the stations
    on the trailing axis); where the clip binds it realises the same clipped force as
    ``c`` (up to the bound on ``|v|`` of the module docstring).
    """
    c = np.clip(np.asarray(damping, dtype=float), damper.c_min, damper.c_max)
    if damper.command == "force":
        if velocity is None:
            raise ValueError("damper_command='force': action_of_damping needs the velocity")
        extra = (damper.passive_damping - c) * np.asarray(velocity, dtype=float)
        return np.clip(extra / damper.max_forces, -1.0, 1.0)
    span = damper.c_max - damper.c_min
    if span == 0.0:
        return np.zeros_like(c)
    return np.clip(2.0 * (c - damper.c_min) / span - 1.0, -1.0, 1.0)


def semi_active_forces(
    damper: SemiActiveDamper, actions: npt.ArrayLike, states: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Damping and force of every damper of B vehicles: the semi-active actuator's physics.

    Parameters
    ----------
    damper : SemiActiveDamper
    actions : (m, B) array_like
        Actions in [-1, 1] (clipped), one per damper, read as ``damper.command`` says.
    states : (n, B) array_like
        The vehicles' states at the start of the step.

    Returns
    -------
    damping : (m, B) ndarray
        ``c`` of each damper, N s/m, in ``[c_min, c_max]``.
    forces : (m, B) ndarray
        ``clip(-c v, -max_force, max_force)``, N, held over the step; ``f v <= 0``.
    """
    v = damper.velocity @ np.asarray(states, dtype=float)
    c = damping_of_command(damper, actions, v)
    limit = damper.max_forces[:, None]
    return c, np.minimum(np.maximum(-c * v, -limit), limit)


def _check_station_velocities(vehicle: str, nominal: LinearVehicle) -> None:
    """Raise when some station has no relative velocity across it (a zero velocity row)."""
    V = nominal.actuator_velocity
    for i, name in enumerate(nominal.inputs):
        if not np.any(V[i]):
            raise ValueError(
                f"actuator='semi_active' needs a damper across every station; the "
                f"{vehicle} vehicle's station {name!r} has no relative velocity (its "
                "actuator_velocity row is zero)"
            )


def _station_damping(vehicle: str, nominal: LinearVehicle, stripped: LinearVehicle) -> FloatArray:
    """The damping ``b`` (m,) with ``A_nominal - A_0 = -B diag(b) V``; rounding-level entries 0."""
    m = nominal.n_inputs
    V, B = nominal.actuator_velocity, nominal.B
    # A_nominal - A_0 = -sum_i b_i B_i V_i: least squares for b, then an exact check.
    basis = np.stack([-np.outer(B[:, i], V[i]).ravel() for i in range(m)], axis=1)
    diff = (nominal.A - stripped.A).ravel()
    b = np.linalg.lstsq(basis, diff, rcond=None)[0]
    scale = max(float(np.max(np.abs(nominal.A))), 1.0)
    if np.max(np.abs(basis @ b - diff), initial=0.0) > _RESIDUAL_TOL * scale:
        raise ValueError(
            f"the {vehicle} vehicle's passive damping {DAMPER_FIELDS[vehicle]} is not a "
            "damper across its actuators: actuator='semi_active' cannot replace it"
        )
    return np.where(np.abs(b) < _RESIDUAL_TOL * np.max(np.abs(b), initial=1.0), 0.0, b)


def _check_every_station_damped(vehicle: str, nominal: LinearVehicle, b: FloatArray) -> None:
    """Raise when some station has no passive damping (``b_i <= 0``) to replace."""
    for i, name in enumerate(nominal.inputs):
        if b[i] <= 0.0:
            raise ValueError(
                f"actuator='semi_active' replaces the passive damper of every station; the "
                f"{vehicle} vehicle has none at station {name!r} (its passive damping "
                f"{DAMPER_FIELDS[vehicle]} is {b[i]:g} N s/m there); give params with "
                "damping > 0 at every station"
            )


def semi_active_vehicle(vehicle: str, params: Any) -> tuple[LinearVehicle, FloatArray]:
    """``vehicle`` of ``params`` with every station's passive damper removed.

    The stations' passive damping comes from the fields :data:`DAMPER_FIELDS`; the
    vehicle is rebuilt with them 0, and the difference of the two descriptions is checked
    to be exactly a damper across each station, ``A_nominal - A_0 = -B diag(b) V`` with
    ``V`` the ``actuator_velocity`` rows, so the semi-active force ``-c V x`` entering as
    ``u`` is the damper that was removed, with ``c`` in place of ``b``.

    Parameters
    ----------
    vehicle : str
        A vehicle of :data:`gym_suspension.vehicles.registry.VEHICLES`.
    params : the vehicle's parameter set
        The nominal parameters.

    Returns
    -------
    LinearVehicle
        The vehicle without its passive dampers (its ``params`` the zeroed set).
    ndarray, shape (m,)
        The passive damping ``b`` of each station (N s/m) that the dampers replace.

    The vehicle given must be stable open loop; the stripped one may be undamped (zero
    tyre damping leaves no damping once the dampers are removed): the semi-active dampers
    close its loop.

    Raises
    ------
    ValueError
        If the vehicle has no damper at some station (zero passive damping, or no
        relative velocity across it) or its damping is not a damper across the stations.
    """
    spec = vehicle_spec(vehicle)
    if vehicle not in DAMPER_FIELDS:
        raise ValueError(f"the {vehicle} vehicle has no semi-active dampers defined")
    nominal = spec.build(params)  # the vehicle given: stable open loop (checked)
    stripped_params = params.replace(**{name: 0.0 for name in DAMPER_FIELDS[vehicle]})
    # Without tyre damping nothing damps the stripped model: its modes sit on the imaginary
    # axis. It is only the plant the dampers' force enters; what needs a stable vehicle
    # (the observation units, the passive references) uses the nominal one.
    with undamped_allowed():
        stripped = spec.build(stripped_params)
    _check_station_velocities(vehicle, nominal)
    b = _station_damping(vehicle, nominal, stripped)
    _check_every_station_damped(vehicle, nominal, b)
    return stripped, b


__all__ = [
    "DAMPER_COMMANDS",
    "DAMPER_FIELDS",
    "DEFAULT_DAMPING_RANGE",
    "SemiActiveDamper",
    "action_of_damping",
    "check_damper_command",
    "check_damping_range",
    "damping_of_action",
    "damping_of_command",
    "damping_of_force_demand",
    "semi_active_forces",
    "semi_active_vehicle",
]
