"""One assembly of a rigid-body vehicle on suspended wheels into a :class:`LinearVehicle`.

The half car, the full car and the tracked vehicle are all one rigid body (mass ``ms``,
pitch inertia ``iy``, optionally roll inertia ``ix``) carried by ``m`` stations; station
``i`` is a suspension element (spring ``ks_i``, damper ``bs_i`` and an actuator) between the
body point ``(x_i, y_i)`` and a wheel of mass ``mu_i``, which stands on the road through a
tyre (spring ``kt_i``, damper ``bt_i``). Only the numbers differ between the vehicles, so
the maths lives here once.

Conventions (SI, absolute coordinates from static equilibrium, gravity balanced)::

    q = [z, theta, (phi), z_u1 .. z_um],      x = [q; dq/dt]

``z`` the heave of the centre of gravity (up +), ``theta`` the pitch (nose up +), ``phi``
the roll (left side up +), positions from the CG with front ``x`` and left ``y`` positive,
so the body point above station i moves by ``z + x_i theta + y_i phi``. Then

    s_i = z + x_i theta + y_i phi - z_ui = (S q)_i       suspension deflection (extension +)
    t_i = z_ui - r_i = (W q - r)_i                       tyre deflection

The potential and Rayleigh dissipation functions

    V = 1/2 sum ks_i s_i^2 + 1/2 sum kt_i (z_ui - r_i)^2
    D = 1/2 sum bs_i (ds_i/dt)^2 + 1/2 sum bt_i (dz_ui/dt - p_i)^2

and the actuators' virtual work ``sum u_i ds_i`` (force ``u_i`` pushes the body up and
the wheel down) give Lagrange's equations

    M q'' + Cd q' + K q = Gamma u + Lk r + Lb p
    M = diag(ms, iy, (ix), mu_1..mu_m),   K = S' Ks S + W' Kt W,   Cd = S' Bs S + W' Bt W,
    Gamma = S',   Lk = W' Kt,   Lb = W' Bt

(``Ks = diag(ks)``, etc.), hence, with ``M`` diagonal,

    A = [[0, I], [-M^-1 K, -M^-1 Cd]],  B = [0; M^-1 Gamma],  Eh = [0; M^-1 Lk],
    E = [0; M^-1 Lb].

Outputs, in this order: the body accelerations (rows of ``A`` and ``B``; no road term,
since the road acts on the wheels only and ``M`` is diagonal), the suspension deflections
``S q`` and the tyre deflections ``W q - r`` (``Dr = -I`` on them).

Absolute coordinates, not deflections: with more contacts than body degrees of freedom
the road under the wheels is not a rigid-body motion of the body; in deflection
coordinates its non-planar part would be a state driven by the road velocity alone, an
uncontrollable integrator. Here the road enters through ``r`` (tyre stiffness) and ``p``
(tyre damping) and every state is a bounded physical displacement or velocity.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.validation import real_number
from gym_suspension.vehicles.description import Contact, LinearVehicle, TireForce

FloatArray = npt.NDArray[np.float64]

GRAVITY = 9.80665
"""Standard gravity (m/s^2), used for the static tyre loads."""

BODY_DOFS = ("heave", "pitch", "roll")
"""Body degrees of freedom, in state order (the pitch-plane vehicles drop ``roll``)."""

_BODY_RATES = ("heave_vel", "pitch_rate", "roll_rate")
_BODY_OUTPUTS = (("heave_acc", "body_acc"), ("pitch_acc", "pitch_acc"), ("roll_acc", "roll_acc"))


class ParameterSet:
    """``replace()`` and ``field_names()`` for the frozen parameter dataclasses."""

    def replace(self, **changes: Any) -> Any:
        """Return a copy with some fields changed (validated like the constructor)."""
        names = self.field_names()
        unknown = set(changes) - set(names)
        if unknown:
            raise ValueError(
                f"unknown {type(self).__name__} field(s) {sorted(unknown)}; allowed: {list(names)}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the parameter fields, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))


def validate_fields(
    params: Any, positive: Sequence[str], non_negative: Sequence[str] = (), real: Sequence[str] = ()
) -> None:
    """Check and coerce to float the named fields of a frozen dataclass, in place.

    ``positive`` fields must be finite and > 0, ``non_negative`` finite and >= 0, ``real``
    finite. Errors name ``ClassName.field``, the value and the allowed range.
    """
    cls = type(params).__name__
    for names, low, strict in (
        (positive, 0.0, True),
        (non_negative, 0.0, False),
        (real, None, True),
    ):
        for name in names:
            value = real_number(f"{cls}.{name}", getattr(params, name), low=low, strict=strict)
            object.__setattr__(params, name, value)


@dataclass(frozen=True)
class Station:
    """One suspension station: element, wheel, tyre and road contact.

    Attributes
    ----------
    name : str
        Actuator and contact name (``"front_left"``, ``"station_1"``).
    label : str
        Suffix of the station's state and output names (``susp_defl_<label>``).
    x, y : float
        Body attachment point from the CG, m (front and left positive).
    mu : float
        Wheel (unsprung) mass, kg, > 0.
    ks, bs : float
        Suspension stiffness (N/m, > 0) and damping (N s/m, >= 0).
    kt, bt : float
        Tyre stiffness (N/m, > 0) and damping (N s/m, >= 0).
    track : int
        Road track of the contact (0 left or single track, 1 right).
    offset : float
        Distance of the contact behind the vehicle's front contact, m (>= 0).
    """

    name: str
    label: str
    x: float
    y: float
    mu: float
    ks: float
    bs: float
    kt: float
    bt: float
    track: int = 0
    offset: float = 0.0

    def __post_init__(self) -> None:
        validate_fields(self, ("mu", "ks", "kt"), ("bs", "bt", "offset"), ("x", "y"))


@dataclass(frozen=True, eq=False)
class MechanicalModel:
    """A vehicle in second-order form ``M q'' + Cd q' + K q = Gamma u + Lk r + Lb p``.

    Attributes
    ----------
    body_dofs : tuple of str
        ``("heave", "pitch")`` or ``("heave", "pitch", "roll")``; ``nb`` of them.
    stations : tuple of Station
        ``m`` of them: one actuator, wheel and contact each (so ``q = m`` contacts).
    M, K, Cd : (nq, nq) ndarray
        Mass (kg, kg m^2), stiffness and damping matrices, ``nq = nb + m``.
    Gamma, Lk, Lb : (nq, m) ndarray
        Generalised forces of the actuator forces, road heights and road velocities.
    S : (m, nq) ndarray
        Suspension deflections ``s = S q``.
    W : (m, nq) ndarray
        Wheel displacements ``z_u = W q``.
    gravity : (nq,) ndarray
        Generalised gravity load (N): the weight of the body at its CG and of each wheel.
    """

    body_dofs: tuple[str, ...]
    stations: tuple[Station, ...]
    M: FloatArray
    K: FloatArray
    Cd: FloatArray
    Gamma: FloatArray
    Lk: FloatArray
    Lb: FloatArray
    S: FloatArray
    W: FloatArray
    gravity: FloatArray

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)  # frozen means frozen, arrays included

    @property
    def n_body(self) -> int:
        return len(self.body_dofs)

    @property
    def n_q(self) -> int:
        return self.M.shape[0]

    def state_space(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(A (n, n), B (n, m), E (n, q), Eh (n, q))`` with ``x = [q; dq/dt]``, ``n = 2 nq``."""
        nq = self.n_q
        # M is diagonal (a rigid body about its principal axes at the CG, point-mass wheels):
        # dividing rows by its diagonal is M^-1 exactly, with no solve.
        inv_m = 1.0 / np.diag(self.M)[:, None]
        A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-inv_m * self.K, -inv_m * self.Cd]])
        lower = np.zeros((nq, self.Gamma.shape[1]))
        B = np.vstack([lower, inv_m * self.Gamma])
        E = np.vstack([lower, inv_m * self.Lb])
        Eh = np.vstack([lower, inv_m * self.Lk])
        return A, B, E, Eh

    def output_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(C (p, n), Du (p, m), Dr (p, q))`` of ``y = C x + Du u + Dr r``.

        ``y`` = body accelerations (m/s^2, rad/s^2; the acceleration rows of ``A`` and
        ``B``), suspension deflections ``S q`` and tyre deflections ``W q - r`` (m).
        """
        A, B, _, _ = self.state_space()
        nb, nq, m = self.n_body, self.n_q, len(self.stations)
        acc = slice(nq, nq + nb)
        zeros_q = np.zeros((m, nq))
        C = np.vstack([A[acc], np.hstack([self.S, zeros_q]), np.hstack([self.W, zeros_q])])
        Du = np.vstack([B[acc], np.zeros((2 * m, m))])
        Dr = np.vstack([np.zeros((nb + m, m)), -np.eye(m)])
        return C, Du, Dr

    def names(self) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
        """``(states, outputs, output_kinds)``, in the order of ``x`` and ``y``."""
        nb = self.n_body
        labels = [s.label for s in self.stations]
        states = (
            *self.body_dofs,
            *(f"wheel_{lab}" for lab in labels),
            *_BODY_RATES[:nb],
            *(f"wheel_{lab}_vel" for lab in labels),
        )
        outputs = (
            *(o for o, _ in _BODY_OUTPUTS[:nb]),
            *(f"susp_defl_{lab}" for lab in labels),
            *(f"tire_defl_{lab}" for lab in labels),
        )
        kinds = (
            *(k for _, k in _BODY_OUTPUTS[:nb]),
            *["susp_defl"] * len(labels),
            *["tire_defl"] * len(labels),
        )
        return states, outputs, kinds

    def static_displacement(self) -> FloatArray:
        """(nq,) static sag under gravity, ``K q = gravity`` (m, rad), from the unloaded state.

        With more stations than body degrees of freedom the support is statically
        indeterminate; this is the elastic solution of the springs in series.
        """
        return np.linalg.solve(self.K, self.gravity)

    def static_tire_load(self) -> FloatArray:
        """(m,) static tyre loads (N, positive in compression): ``-kt_i z_ui,static``."""
        kt = np.array([s.kt for s in self.stations])
        return -kt * (self.W @ self.static_displacement())


def assemble(
    ms: float, iy: float, stations: Sequence[Station], ix: float | None = None
) -> MechanicalModel:
    """Assemble ``M, K, Cd, Gamma, Lk, Lb`` of a rigid body on ``stations``.

    Parameters
    ----------
    ms : float
        Body (sprung) mass, kg.
    iy : float
        Pitch moment of inertia about the CG, kg m^2.
    stations : sequence of Station
        The suspension stations, front first; every ``y`` must be 0 when ``ix`` is None.
    ix : float or None
        Roll moment of inertia about the CG, kg m^2; None for a pitch-plane model (no roll
        degree of freedom).

    Returns
    -------
    MechanicalModel
    """
    ms = real_number("ms", ms, low=0.0)
    iy = real_number("iy", iy, low=0.0)
    stations = tuple(stations)
    if not stations or not all(isinstance(s, Station) for s in stations):
        raise ValueError(f"stations must be a non-empty sequence of Station, got {stations!r}")
    inertia = [ms, iy]
    if ix is not None:
        inertia.append(real_number("ix", ix, low=0.0))
    elif any(s.y != 0.0 for s in stations):
        raise ValueError("a pitch-plane model (ix=None) needs every station at y = 0")
    nb, m = len(inertia), len(stations)
    mu, ks, bs, kt, bt = (
        np.array([getattr(s, f) for s in stations]) for f in ("mu", "ks", "bs", "kt", "bt")
    )

    # P: body point above each station, z + x theta (+ y phi).
    P = np.array([[1.0, s.x, s.y][:nb] for s in stations])
    S = np.hstack([P, -np.eye(m)])
    W = np.hstack([np.zeros((m, nb)), np.eye(m)])
    M = np.diag(np.concatenate([inertia, mu]))
    K = S.T @ (ks[:, None] * S) + W.T @ (kt[:, None] * W)
    Cd = S.T @ (bs[:, None] * S) + W.T @ (bt[:, None] * W)
    # Symmetric in exact arithmetic; make it so in floating point (eigvalsh, Cholesky).
    K, Cd = (K + K.T) / 2, (Cd + Cd.T) / 2
    gravity = -GRAVITY * np.concatenate([[ms], np.zeros(nb - 1), mu])
    return MechanicalModel(
        body_dofs=BODY_DOFS[:nb],
        stations=stations,
        M=M,
        K=K,
        Cd=Cd,
        Gamma=S.T.copy(),
        Lk=W.T * kt,
        Lb=W.T * bt,
        S=S,
        W=W,
        gravity=gravity,
    )


def _check_supported(model: MechanicalModel, name: str) -> FloatArray:
    """Static tyre loads, or a ValueError if the body is not carried (free or tipping)."""
    stiffness = np.linalg.eigvalsh(model.K)
    # A (numerically) singular K is a free rigid-body mode (one station cannot hold the
    # pitch): its poles sit at 0, where rounding could let a stability check pass.
    if stiffness[0] <= 1e-12 * stiffness[-1]:
        raise ValueError(
            f"the {name} vehicle is not carried by its stations: its stiffness matrix is "
            "singular, so the body can move without deflecting a spring (a single station "
            "cannot hold the pitch); use stations that span every body degree of freedom"
        )
    loads = model.static_tire_load()
    if np.any(loads <= 0.0):
        bad = [s.name for s, f in zip(model.stations, loads, strict=True) if f <= 0.0]
        raise ValueError(
            f"the {name} vehicle's static tyre load is <= 0 at {bad} (loads {np.round(loads, 1)} "
            "N): the centre of gravity must lie within the stations' support"
        )
    return loads


def build_vehicle(name: str, model: MechanicalModel, params: Any) -> LinearVehicle:
    """The :class:`LinearVehicle` of ``model`` (see the module docstring for the maths).

    Raises ValueError when the body is not carried (singular stiffness) or a static tyre
    load is not positive; LinearVehicle itself refuses a model that is not stable.
    """
    loads = _check_supported(model, name)
    A, B, E, Eh = model.state_space()
    C, Du, Dr = model.output_matrices()
    nb, nq, m = model.n_body, model.n_q, len(model.stations)
    zeros_q = np.zeros((m, nq))
    acc = slice(nq, nq + nb)  # the body-acceleration rows of A and B
    P = model.S[:, :nb]
    kt = np.array([s.kt for s in model.stations])
    bt = np.array([s.bt for s in model.stations])
    states, outputs, kinds = model.names()
    return LinearVehicle(
        name=name,
        A=A,
        B=B,
        E=E,
        Eh=Eh,
        C=C,
        Du=Du,
        Dr=Dr,
        states=states,
        inputs=tuple(s.name for s in model.stations),
        outputs=outputs,
        output_kinds=kinds,
        contacts=tuple(Contact(s.name, s.track, s.offset) for s in model.stations),
        actuator_velocity=np.hstack([zeros_q, model.S]),
        body_velocity=np.hstack([zeros_q, P, np.zeros((m, m))]),
        body_acc_at_actuators=(P @ A[acc], P @ B[acc]),
        tire=TireForce(
            Tx=np.hstack([kt[:, None] * model.W, bt[:, None] * model.W]),
            Th=-np.diag(kt),
            Tv=-np.diag(bt),
            static_load=loads,
        ),
        params=params,
    )
