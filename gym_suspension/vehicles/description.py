"""The linear-vehicle description every vehicle of the family is one instance of.

A vehicle is the continuous linear system

    dx/dt = A x + B u + E p + Eh r,      y = C x + Du u + Dr r

with state ``x`` (n), actuator forces ``u`` (m, N), and, per road contact c (q of them),
the road height ``r_c`` (m) and velocity ``p_c = dr_c/dt`` (m/s) under it. Contact c rides
track ``track(c)`` at ``offset_c`` metres behind the front contact, so its road is the
front road of its track delayed by ``offset_c / speed``.

Vehicles written in deflection coordinates (the quarter car: ``x = [xs - xu, xu - xr,
dxs, dxu]``) see the road through its velocity alone (``Eh = 0``, ``Dr = 0``). Vehicles
with more contacts than body degrees of freedom cannot: the road's shape under the wheels
(not a plane) enters their deflections, so they are written in absolute coordinates from
static equilibrium, and the tyre sees ``r`` through its stiffness (``Eh``) and ``p``
through its damping (``E``); their tyre deflections ``z_u - r`` carry ``Dr``.

Everything else (discretisation, road inputs, observations, info keys, costs, the envs and
every controller) is computed from this description.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

OUTPUT_KINDS = (
    "body_acc", "pitch_acc", "roll_acc", "susp_defl", "tire_defl",
    "weighted_body_acc", "weighted_pitch_acc", "weighted_roll_acc",
)  # fmt: skip
"""What an output measures; the cost weights are given per kind (see CostWeights;
``weighted_body_acc``, the Wk-weighted vertical acceleration of
:mod:`gym_suspension.vehicles.weighting`, takes the ``body_acc`` weight, and the
We-weighted ``weighted_pitch_acc`` and ``weighted_roll_acc`` the ``pitch_acc`` and
``roll_acc`` weights)."""

_UNDAMPED_ALLOWED: ContextVar[bool] = ContextVar("undamped_allowed", default=False)


@contextmanager
def undamped_allowed() -> Iterator[None]:
    """Within it, :class:`LinearVehicle` also takes undamped modes (poles on the imaginary
    axis, up to rounding); poles to the right of it are still refused.

    For internal models whose loop a dissipative feedback closes: the semi-active vehicle
    without the passive dampers its dampers replace, which has no damping left when the
    tyres have none (:func:`gym_suspension.vehicles.semi_active.semi_active_vehicle`).
    """
    token = _UNDAMPED_ALLOWED.set(True)
    try:
        yield
    finally:
        _UNDAMPED_ALLOWED.reset(token)


@dataclass(frozen=True)
class Contact:
    """One road contact (a wheel or a road wheel station).

    ``track`` is the index of the road track it rides (0 for a single-track vehicle; 0 left
    and 1 right for two tracks); ``offset`` (m, >= 0) its distance behind the front contact
    of the vehicle, so its road is the front's, ``offset / speed`` seconds later.
    """

    name: str
    track: int
    offset: float

    def __post_init__(self) -> None:
        if not isinstance(self.track, (int, np.integer)) or self.track < 0:
            raise ValueError(
                f"Contact {self.name!r}: track must be an int >= 0, got {self.track!r}"
            )
        offset = float(self.offset)
        if not np.isfinite(offset) or offset < 0.0:
            raise ValueError(
                f"Contact {self.name!r}: offset must be finite and >= 0 m (behind the front "
                f"contact), got {self.offset!r}"
            )
        object.__setattr__(self, "offset", offset)


@dataclass(frozen=True)
class TireForce:
    """Dynamic tyre force per contact, positive when it unloads the tyre (N):

    ``f = Tx x + Th r + Tv p``; the tyre lifts off where ``f`` exceeds ``static_load``.
    Shapes (q, n), (q, q), (q, q), (q,).
    """

    Tx: FloatArray
    Th: FloatArray
    Tv: FloatArray
    static_load: FloatArray


def as_matrix(value: Any, shape: tuple[int, int], name: str) -> FloatArray:
    """``value`` as a read-only float (rows, cols) array, or a ValueError naming it."""
    array = np.array(value, dtype=float, ndmin=2)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class LinearVehicle:
    """A vehicle as a linear system with named states, actuators, outputs and contacts.

    Attributes
    ----------
    name : str
        "quarter", "half", "full", "tracked".
    A, B, E, Eh : (n, n), (n, m), (n, q), (n, q) ndarray
        Dynamics; ``E`` takes the contacts' road velocities (m/s), ``Eh`` their heights (m).
    C, Du, Dr : (p, n), (p, m), (p, q) ndarray
        Controlled outputs (the cost is on them; they are the info keys).
    states, inputs, outputs : tuple of str
        Names (inputs are the actuators).
    output_kinds : tuple of str
        Kind of every output, one of :data:`OUTPUT_KINDS`.
    contacts : tuple of Contact
    actuator_velocity : (m, n) ndarray
        Relative velocity across each actuator, body point minus wheel (m/s): a passive
        damper there makes ``-c * actuator_velocity @ x``.
    body_velocity : (m, n) ndarray
        Vertical velocity of the body point above each actuator (skyhook's reference).
    body_acc_at_actuators : ((m, n), (m, m)) ndarrays
        ``(Ca, Da)``: vertical body acceleration above each actuator, ``Ca x + Da u``
        (where the sensors mode measures it).
    tire : TireForce
    params : the vehicle's parameter dataclass (nominal)
    """

    name: str
    A: FloatArray
    B: FloatArray
    E: FloatArray
    Eh: FloatArray
    C: FloatArray
    Du: FloatArray
    Dr: FloatArray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    output_kinds: tuple[str, ...]
    contacts: tuple[Contact, ...]
    actuator_velocity: FloatArray
    body_velocity: FloatArray
    body_acc_at_actuators: tuple[FloatArray, FloatArray]
    tire: TireForce
    params: Any = field(repr=False)

    def __post_init__(self) -> None:
        n, m, q, p = len(self.states), len(self.inputs), len(self.contacts), len(self.outputs)
        if min(n, m, q, p) < 1:
            raise ValueError(
                f"a vehicle needs states, inputs, contacts and outputs; got n={n}, m={m}, "
                f"q={q}, p={p}"
            )
        set_ = object.__setattr__
        for name, shape in {
            "A": (n, n),
            "B": (n, m),
            "E": (n, q),
            "Eh": (n, q),
            "C": (p, n),
            "Du": (p, m),
            "Dr": (p, q),
            "actuator_velocity": (m, n),
            "body_velocity": (m, n),
        }.items():
            set_(self, name, as_matrix(getattr(self, name), shape, name))
        Ca, Da = self.body_acc_at_actuators
        set_(
            self,
            "body_acc_at_actuators",
            (as_matrix(Ca, (m, n), "Ca"), as_matrix(Da, (m, m), "Da")),
        )
        t = self.tire
        set_(
            self,
            "tire",
            TireForce(
                as_matrix(t.Tx, (q, n), "Tx"),
                as_matrix(t.Th, (q, q), "Th"),
                as_matrix(t.Tv, (q, q), "Tv"),
                as_matrix(t.static_load, (1, q), "static_load")[0],
            ),
        )
        if len(self.output_kinds) != p or any(k not in OUTPUT_KINDS for k in self.output_kinds):
            raise ValueError(
                f"output_kinds must give one of {OUTPUT_KINDS} per output, got {self.output_kinds}"
            )
        for names, label in ((self.states, "states"), (self.inputs, "inputs"),
                             (self.outputs, "outputs"), ([c.name for c in self.contacts],
                                                         "contacts")):  # fmt: skip
            if len(set(names)) != len(names):
                raise ValueError(f"{label} names must be unique, got {names}")
        if self.contacts[0].offset != 0.0 or min(c.offset for c in self.contacts) != 0.0:
            raise ValueError("the first contact is the front one: its offset must be 0")
        poles = np.linalg.eigvals(self.A)
        # An undamped mode's poles lie on the imaginary axis, but rounding puts their computed
        # real parts within ~eps ||A|| of 0 on either side: count those as not stable.
        margin = 1e3 * np.finfo(float).eps * np.linalg.norm(self.A, 1)
        undamped_ok = _UNDAMPED_ALLOWED.get() and np.max(poles.real) <= margin
        if np.max(poles.real) >= -margin and not undamped_ok:
            raise ValueError(
                f"the {self.name} vehicle is not stable open loop (pole "
                f"{poles[np.argmax(poles.real)]:.4g} has a real part >= 0, up to rounding); "
                "check its masses, stiffnesses and dampings"
            )

    # ----- sizes and names ------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    @property
    def n_contacts(self) -> int:
        return len(self.contacts)

    @property
    def n_outputs(self) -> int:
        return len(self.outputs)

    @property
    def n_tracks(self) -> int:
        return 1 + max(c.track for c in self.contacts)

    @property
    def offsets(self) -> FloatArray:
        """(q,) distance of each contact behind the front contact (m)."""
        return np.array([c.offset for c in self.contacts])

    @property
    def tracks(self) -> npt.NDArray[np.intp]:
        """(q,) track index of each contact."""
        return np.array([c.track for c in self.contacts], dtype=np.intp)

    def outputs_of_kind(self, kind: str) -> npt.NDArray[np.intp]:
        """Indices of the outputs of ``kind`` (see :data:`OUTPUT_KINDS`)."""
        if kind not in OUTPUT_KINDS:
            raise ValueError(f"kind must be one of {OUTPUT_KINDS}, got {kind!r}")
        return np.array([i for i, k in enumerate(self.output_kinds) if k == kind], dtype=np.intp)

    def at_rest_on(self, heights: npt.ArrayLike) -> FloatArray:
        """The static state on a road at ``heights`` (q,) or (q, B) under the contacts (m).

        ``x = -A^-1 Eh r``: zero velocities, the springs balanced over the road (the static
        loads of gravity are already in the equilibrium ``x = 0``). Zero for vehicles in
        deflection coordinates, which see only the road's velocity.
        """
        r = np.asarray(heights, dtype=float)
        if not np.any(self.Eh):
            return np.zeros((self.n_states, *r.shape[1:]))
        return -np.linalg.solve(self.A, self.Eh @ r)

    @property
    def senses_road_height(self) -> bool:
        """Whether the road height enters the dynamics or the outputs (not only its velocity)."""
        return bool(np.any(self.Eh) or np.any(self.Dr))
