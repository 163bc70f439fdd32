"""Validated configuration of an environment of any vehicle of the family.

:class:`VehicleConfig` takes every option the envs share
(:class:`~gym_suspension.envs.options.SuspensionConfig`: the same names, units and checks
for every env) and adds what the family's vehicles need: which ``vehicle``, its own
parameter set, a force limit per actuator, ``track_coherence`` for two-track vehicles and
the actuator model (``actuator``, ``actuator_time_constant``; see
:mod:`gym_suspension.vehicles.actuators`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.options import SuspensionConfig, force_limit, make_config
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.piecewise import PiecewiseVehicle
from gym_suspension.road.spec import parse_road
from gym_suspension.validation import real_number, short_repr
from gym_suspension.vehicles.actuators import (
    ACTUATORS,
    DEFAULT_TIME_CONSTANT,
    check_time_constant,
    with_actuator_lag,
)
from gym_suspension.vehicles.description import LinearVehicle
from gym_suspension.vehicles.elements import (
    BUMP_STOP_RATIO,
    TIRE_CONTACTS,
    check_bump_stop_stiffness,
    station_stiffness,
)
from gym_suspension.vehicles.registry import VEHICLES, vehicle_spec
from gym_suspension.vehicles.semi_active import (
    DAMPER_FIELDS,
    DEFAULT_DAMPING_RANGE,
    SemiActiveDamper,
    check_damper_command,
    check_damping_range,
    semi_active_vehicle,
)
from gym_suspension.vehicles.weighting import COST_WEIGHTINGS, with_comfort_weighting

FloatArray = npt.NDArray[np.float64]

ACTUATOR_MODELS = (*ACTUATORS, "semi_active")
"""Every ``actuator`` option: "ideal", "lag" (force lag), "semi_active" (controllable damper)."""

TRACK_COHERENCES = (0.0, 1.0)
"""0: left and right tracks independent (default); 1: identical tracks."""

QUIET_RMS_RATIO = 1e-6
"""Relative floor of a state's passive RMS, the unit of its observation: below this share
of what independent roads would excite of it, the state is unexcited by the road's geometry
(its RMS is rounding, ~1e-13 of the reference or less) and takes that reference as its
unit (:meth:`VehicleConfig.vehicle_rms`); only a cancellation exact up to rounding falls
below the floor."""


@dataclass(frozen=True)
class VehicleConfig(SuspensionConfig):
    """All options of a vehicle's environment; :class:`SuspensionConfig` has the shared ones.

    ``vehicle`` is fixed by the env id (not a keyword argument). ``params`` defaults to the
    vehicle's published set; ``max_force`` is one limit (N) for every actuator or one per
    actuator, each in (0, :data:`~gym_suspension.envs.options.MAX_FORCE_LIMIT`] (1e7 N);
    ``track_coherence`` (two-track vehicles only) is 0 for independent left and right
    tracks or 1 for identical ones.

    ``actuator`` is "ideal" (default: the force is the action) or "lag": a first-order lag
    ``df/dt = (u_cmd - f) / tau`` per actuator, ``tau = actuator_time_constant`` (s, in
    :data:`~gym_suspension.vehicles.actuators.TIME_CONSTANT_RANGE`, 1e-5 to 1e3 s; default
    :data:`~gym_suspension.vehicles.actuators.DEFAULT_TIME_CONSTANT`, 0.02 s, a force
    bandwidth of ~8 Hz; giving it with the ideal actuator is an error).
    With the lag, the description is :func:`~gym_suspension.vehicles.actuators.
    with_actuator_lag` of the vehicle: the action is the force command ``u_cmd``, the
    physical forces ``f`` are states (the last ``m`` of ``env.unwrapped.state``, named
    ``"force_<actuator>"``, the quarter car's ``"actuator_force"``; the ``state``
    observation scales them by ``max_force``), and the outputs, the costs, every baseline
    and J* see the physical force. The stage cost's force term stays on the command,
    ``R = force_weight I``; ``info["force"]`` is the force applied at the start of the step
    (the force states) and ``info["force_command"]`` the command (clipped, N). The lag is
    an option of every vehicle's env, the quarter car's (``QuarterCar-v0``) included; the
    quarter car's v1 baselines (:mod:`baselines.policies`) assume its ideal actuator.

    ``actuator="semi_active"``: a controllable damper per station
    (:mod:`gym_suspension.vehicles.semi_active`) REPLACING the passive damper there (the
    description is the vehicle with that passive damping set to zero), force
    ``-c (v_body - v_wheel)`` computed from the state at the start of the step and held
    over it, ``c`` in ``damping_range = (c_min, c_max)`` (N s/m, default
    :data:`~gym_suspension.vehicles.semi_active.DEFAULT_DAMPING_RANGE`, (300, 5000));
    ``max_force`` also bounds the force. ``damper_command`` says what the action sets:
    "damping" (default) maps it affinely to ``c`` (-1: c_min, 1: c_max); "force" reads it
    as a force demand ``a max_force`` added to the passive damper's force ``-b v`` and sets
    ``c = clip(b - a max_force / v, c_min, c_max)``, the damping of the dissipative force
    closest to the demand (action 0: the passive damper; docs/semi_active.md).
    ``damping_range`` or ``damper_command`` with another actuator is an error, as is
    ``param_ranges`` drawing the passive damping the dampers replace. The state
    observation keeps the units of the passive vehicle (its RMS with the nominal dampers),
    so zero tyre damping is allowed: the model without the passive dampers is then
    undamped, the dampers close it.

    Nonlinear elements (off by default; see docs/nonlinear.md): ``bump_stops=True`` adds a
    stop spring at every station beyond ``rattle_space``, ``bump_stop_stiffness`` N/m (one
    number or one per station, each at most
    :data:`~gym_suspension.vehicles.elements.BUMP_STOP_STIFFNESS_LIMIT` = 1e8; default
    :data:`~gym_suspension.vehicles.elements.BUMP_STOP_RATIO` = 10 times each station's
    suspension spring); ``tire_contact="unilateral"`` (default "bilateral") lets the tyres
    lift off. Either makes the step the exact event-driven one of :attr:`piecewise`.
    """

    params: Any = None
    max_force: Any = SuspensionConfig.max_force
    vehicle: str = "half"
    track_coherence: float | None = None
    actuator: str = "ideal"
    actuator_time_constant: float | None = None
    damping_range: Any = None
    damper_command: Any = None
    bump_stops: bool = False
    bump_stop_stiffness: Any = None
    tire_contact: str = "bilateral"
    road: Any = None
    cost_weighting: str = "none"

    def __post_init__(self) -> None:
        self._check_road_scenario()  # first: a random road it names sets the road's class
        super().__post_init__()
        self._check_nonlinear()
        self._check_semi_active_ranges()

    def _check_road_scenario(self) -> None:
        """``road`` (:mod:`gym_suspension.road.spec`): ``scenario`` holds each track's
        scenario (None without one), ``random_road`` whether the random road is driven too."""
        scenario, random_road = None, True
        if self.road is not None:
            spec = vehicle_spec(self.vehicle)
            choice = parse_road(self.road, spec.build(spec.params()).n_tracks)
            scenario = choice.tracks
            random_road = choice.standard is not None or scenario is None
            if choice.standard is not None:
                given = (self.road_standard, self.road_class)
                if given not in (("paper", "D"), (choice.standard, choice.road_class)):
                    raise ValueError(
                        f"road {self.road!r} names the random road {choice.standard}:"
                        f"{choice.road_class}; give it once (road_standard={given[0]!r}, "
                        f"road_class={given[1]!r} differ)"
                    )
                object.__setattr__(self, "road_standard", choice.standard)
                object.__setattr__(self, "road_class", choice.road_class)
        object.__setattr__(self, "scenario", scenario)
        object.__setattr__(self, "random_road", random_road)

    def _check_nonlinear(self) -> None:
        """Bump stops and tyre contact (see :mod:`gym_suspension.vehicles.elements`)."""
        if not isinstance(self.bump_stops, (bool, np.bool_)):
            raise TypeError(f"bump_stops must be True or False, got {self.bump_stops!r}")
        if self.tire_contact not in TIRE_CONTACTS:
            raise ValueError(
                f"tire_contact must be one of {TIRE_CONTACTS}, got {self.tire_contact!r}"
            )
        stiffness = self.bump_stop_stiffness
        if not self.bump_stops:
            if stiffness is not None:
                raise ValueError(
                    "bump_stop_stiffness is an option of bump_stops=True; got "
                    f"bump_stop_stiffness={stiffness!r} with bump_stops=False"
                )
        else:
            m = self.description.n_inputs
            if stiffness is None:
                value = BUMP_STOP_RATIO * station_stiffness(self.description)
            else:
                value = check_bump_stop_stiffness(stiffness, m)
            object.__setattr__(self, "bump_stop_stiffness", tuple(float(k) for k in value))
        if self.nonlinear and self.scenario is not None:
            raise ValueError(
                f"road={short_repr(self.road)} is not available with bump_stops=True or "
                "tire_contact='unilateral' (their event-driven step integrates the random road "
                f"only); got bump_stops={self.bump_stops!r}, tire_contact={self.tire_contact!r}"
            )
        if self.nonlinear and self.param_ranges is not None:
            raise ValueError(
                "bump_stops and tire_contact='unilateral' are not available with param_ranges "
                f"(domain randomisation); got param_ranges={self.param_ranges!r}"
            )

    def _check_semi_active_ranges(self) -> None:
        """The semi-active dampers replace the passive damping: a draw of it (``bs``) would
        leave the model unchanged, so param_ranges may not draw it."""
        if self.actuator != "semi_active" or not self.param_ranges:
            return
        inert = [name for name in DAMPER_FIELDS[self.vehicle] if name in self.param_ranges]
        if inert:
            raise ValueError(
                f"param_ranges draws {inert}, the passive damping that actuator='semi_active' "
                "replaces by its dampers: the draw would have no effect (draw the other "
                f"parameters); got param_ranges={self.param_ranges!r}"
            )

    def _check_drawn(self, params: Any) -> None:
        # An end of a param_ranges range must give a vehicle the episode can be built of
        # (stable: e.g. a mass of 1e200 kg leaves a pole at 0 up to rounding).
        self.description_of(params)

    def _check_cost_weighting(self) -> None:
        if not isinstance(self.cost_weighting, str) or self.cost_weighting not in COST_WEIGHTINGS:
            raise ValueError(
                f"cost_weighting must be one of {COST_WEIGHTINGS}, got {self.cost_weighting!r}"
            )

    def _check_actuator(self) -> None:
        if not isinstance(self.actuator, str) or self.actuator not in ACTUATOR_MODELS:
            raise ValueError(f"actuator must be one of {ACTUATOR_MODELS}, got {self.actuator!r}")
        if self.actuator != "semi_active":
            for name in ("damping_range", "damper_command"):
                if getattr(self, name) is not None:
                    raise ValueError(
                        f"{name} is an option of actuator='semi_active'; got "
                        f"{name}={getattr(self, name)!r} with actuator={self.actuator!r}"
                    )
        tau = self.actuator_time_constant
        if self.actuator == "semi_active":
            if tau is not None:
                raise ValueError(
                    "actuator_time_constant is an option of actuator='lag'; got "
                    f"actuator_time_constant={tau!r} with actuator='semi_active'"
                )
            given = self.damping_range
            pair = DEFAULT_DAMPING_RANGE if given is None else check_damping_range(given)
            object.__setattr__(self, "damping_range", pair)
            command = self.damper_command
            command = "damping" if command is None else check_damper_command(command)
            object.__setattr__(self, "damper_command", command)
            return
        if self.actuator == "ideal":
            if tau is not None:
                raise ValueError(
                    "actuator_time_constant is an option of actuator='lag' (the ideal "
                    f"actuator has no lag); got actuator_time_constant={tau!r} with "
                    "actuator='ideal'"
                )
            return
        value = DEFAULT_TIME_CONSTANT if tau is None else check_time_constant(tau)
        object.__setattr__(self, "actuator_time_constant", value)

    def _check_params(self) -> None:
        self._check_actuator()  # first: the description below depends on it
        self._check_cost_weighting()
        spec = vehicle_spec(self.vehicle)
        if self.params is None:
            object.__setattr__(self, "params", spec.params())
        if not isinstance(self.params, spec.params):
            raise TypeError(
                f"params must be a {spec.params.__name__} (the {self.vehicle} vehicle's "
                f"parameters), got {self.params!r}"
            )
        if self.param_ranges is not None and self.vehicle != "quarter":
            raise ValueError(
                f"param_ranges (domain randomisation) is available for the quarter car only, "
                f"not the {self.vehicle} vehicle; got {self.param_ranges!r}"
            )
        two_tracks = self.description.n_tracks == 2
        coherence = self.track_coherence
        if coherence is None:
            object.__setattr__(self, "track_coherence", 0.0 if two_tracks else None)
        elif not two_tracks:
            raise ValueError(
                f"track_coherence is an option of two-track vehicles (the full car); the "
                f"{self.vehicle} vehicle has one track; got track_coherence={coherence!r}"
            )
        else:
            value = real_number("track_coherence", coherence, low=0.0, strict=False)
            if value not in TRACK_COHERENCES:
                raise ValueError(
                    f"track_coherence must be one of {TRACK_COHERENCES} (independent or "
                    f"identical tracks), got {coherence!r}"
                )
            object.__setattr__(self, "track_coherence", value)

    def _check_max_force(self) -> None:
        m = self.description.n_inputs
        value = self.max_force
        per_actuator = isinstance(value, (tuple, list)) or (
            isinstance(value, np.ndarray) and value.ndim > 0  # a 0-d array is one number
        )
        if per_actuator:
            if (isinstance(value, np.ndarray) and value.ndim != 1) or len(value) != m:
                raise ValueError(
                    f"max_force must be one number or {m} (one per actuator "
                    f"{self.description.inputs}), got {short_repr(value)}"
                )
            forces = tuple(force_limit(f"max_force[{i}]", v) for i, v in enumerate(value))
            object.__setattr__(self, "max_force", forces)
        else:
            object.__setattr__(self, "max_force", force_limit("max_force", value))

    # ----- derived ---------------------------------------------------------------------------
    @cached_property
    def description(self) -> LinearVehicle:
        """The vehicle's continuous linear description (nominal parameters).

        With ``actuator="lag"``, the vehicle with its actuators' force states
        (:func:`~gym_suspension.vehicles.actuators.with_actuator_lag`).
        """
        params = self.params if self.params is not None else vehicle_spec(self.vehicle).params()
        return self.description_of(params)

    def description_of(self, params: Any) -> LinearVehicle:
        """The description of this configuration's vehicle with the parameters ``params``."""
        vehicle = vehicle_spec(self.vehicle).build(params)
        if self.actuator == "lag":
            assert self.actuator_time_constant is not None
            vehicle = with_actuator_lag(vehicle, self.actuator_time_constant)
        if self.actuator == "semi_active":
            vehicle = semi_active_vehicle(self.vehicle, params)[0]
        if self.cost_weighting == "iso2631":
            vehicle = with_comfort_weighting(vehicle)
        return vehicle

    def vehicle_model_of(self, params: Any) -> VehicleModel:
        """The exact discrete model with the parameters ``params`` (an episode's draw from
        ``param_ranges``); :attr:`vehicle_model` for the nominal ones."""
        if params is self.params:
            return self.vehicle_model
        return VehicleModel.build(
            self.description_of(params), self.dt, self.cost_weights, self.frequencies, self.speed
        )

    @cached_property
    def damper(self) -> SemiActiveDamper | None:
        """The semi-active dampers (``actuator="semi_active"``), else None."""
        if self.actuator != "semi_active":
            return None
        passive = semi_active_vehicle(self.vehicle, self.params)[1]
        c_min, c_max = self.damping_range
        return SemiActiveDamper(self.description.actuator_velocity, c_min, c_max,
                                self.max_forces.copy(), passive, self.damper_command)  # fmt: skip

    @cached_property
    def passive_model(self) -> VehicleModel:
        """The exact discrete model of the nominal vehicle with its passive dampers.

        The vehicle model itself, except with ``actuator="semi_active"``, whose model has
        the passive dampers removed.
        """
        if self.actuator != "semi_active":
            return self.vehicle_model
        vehicle = vehicle_spec(self.vehicle).build(self.params)
        return VehicleModel.build(vehicle, self.dt, self.cost_weights, self.frequencies,
                                  self.speed)  # fmt: skip

    @property
    def nonlinear(self) -> bool:
        """Whether bump stops or unilateral tyres make the vehicle piecewise linear."""
        return bool(self.bump_stops) or self.tire_contact == "unilateral"

    @cached_property
    def piecewise(self) -> PiecewiseVehicle | None:
        """The exact event-driven integrator of the nonlinear elements, None when linear."""
        if not self.nonlinear:
            return None
        stiffness = self.bump_stop_stiffness if self.bump_stops else None
        k = None if stiffness is None else np.asarray(stiffness)
        unilateral = self.tire_contact == "unilateral"
        return PiecewiseVehicle(self.description, self.dt, self.frequencies, self.speed,
                                self.rattle_space, k, unilateral)  # fmt: skip

    @cached_property
    def vehicle_model(self) -> VehicleModel:
        """The exact discrete model of the nominal vehicle."""
        return VehicleModel.build(
            self.description, self.dt, self.cost_weights, self.frequencies, self.speed
        )

    @property
    def max_forces(self) -> FloatArray:
        """(m,) force limit of each actuator (N), the force at action 1."""
        return np.broadcast_to(
            np.asarray(self.max_force, dtype=float), (self.description.n_inputs,)
        )

    @property
    def road_in_state_obs(self) -> bool:
        """Whether the ``state`` observation also holds the road heights under the contacts.

        For vehicles in absolute coordinates the state alone does not say where the road is,
        and the cost depends on it (tyre deflection ``z_u - r``): the heights make the
        observation as complete as the quarter car's deflection state.
        """
        return self.obs_mode == "state" and self.description.senses_road_height

    @property
    def coherent_tracks(self) -> bool:
        return self.track_coherence == 1.0

    @cached_property
    def preview_offsets(self) -> FloatArray:
        """Time offsets (s) of the preview points, relative to the front contact.

        From the rearmost contact (its road is the front's past) to ``preview_distance``
        ahead, every ``preview_distance / preview_points`` metres (for one contact: 0, d,
        ..., preview_distance, as v1).
        """
        spacing = self.preview_distance / self.preview_points
        behind = int(np.ceil(float(self.description.offsets.max()) / spacing - 1e-9))
        distances = spacing * np.arange(-behind, self.preview_points + 1)
        return distances / self.speed

    @cached_property
    def vehicle_rms(self) -> dict[str, FloatArray]:
        """Passive vehicle's RMS of the states, outputs and sensor readings on this road."""
        model = self.passive_model  # semi-active: the units of the vehicle with its dampers
        rms = model.passive_rms(self.amplitudes, coherent_tracks=self.coherent_tracks)
        rms["states"] = self._excited_units(model, rms["states"])
        Ca, _ = model.vehicle.body_acc_at_actuators
        Hx, _ = model.frequency_response()
        if self.coherent_tracks:
            Hx = Hx.sum(axis=2, keepdims=True)
        V = (self.amplitudes * self.frequencies)[:, None, None]
        acc = np.einsum("mn,hnt->hmt", Ca, Hx) * V
        rms["sensor_acc"] = np.sqrt(0.5 * np.sum(np.abs(acc) ** 2, axis=(0, 2)))
        if self.actuator == "lag":  # the passive vehicle's forces are 0: scale by the limit
            states = rms["states"].copy()
            states[-self.description.n_inputs :] = self.max_forces
            rms["states"] = states
        return rms

    def _excited_units(self, model: VehicleModel, states: FloatArray) -> FloatArray:
        """The passive RMS ``states`` with every unexcited state given a physical unit.

        The road's coherence can leave a state unexcited: identical tracks cancel roll, and a
        road whose wavelengths divide the wheel spacing cancels pitch. Its RMS is then
        rounding (~1e-17 of its other units) and its observation, rounding noise scaled up.
        A state below :data:`QUIET_RMS_RATIO` of a reference takes the reference as its
        unit (its observation stays O(1) when it is excited, ~0 while it is not): first its
        RMS on independent tracks, then with every contact on an independent road.
        """
        states = states.copy()
        references = []
        if self.coherent_tracks:
            references.append(model.passive_rms(self.amplitudes, coherent_tracks=False)["states"])
        references.append(model.contact_rms(self.amplitudes))
        for reference in references:
            quiet = states < QUIET_RMS_RATIO * reference
            states[quiet] = reference[quiet]
        return states

    @cached_property
    def passive_rms(self) -> FloatArray:
        """(n + m,) passive RMS of the states (the state observation's units), then of the
        vertical body acceleration above each actuator (the sensors mode's): for the
        quarter car v1's ``[x1, x2, x3, x4, body_acc]``."""
        rms = self.vehicle_rms
        return np.concatenate([rms["states"], rms["sensor_acc"]])


def make_vehicle_config(kwargs: Mapping[str, Any], owner: str, vehicle: str) -> VehicleConfig:
    """A :class:`VehicleConfig` of ``vehicle``; unknown keywords worded as Python's own."""
    if vehicle not in VEHICLES:
        raise ValueError(f"vehicle must be one of {sorted(VEHICLES)}, got {vehicle!r}")
    config = make_config(kwargs, owner, VehicleConfig, vehicle=vehicle)
    assert isinstance(config, VehicleConfig)
    return config
