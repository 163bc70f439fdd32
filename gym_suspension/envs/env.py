"""Environments of the vehicle family: quarter car, half car, full car, tracked vehicle.

Every vehicle is a :class:`~gym_suspension.vehicles.LinearVehicle`; this one env class
serves them all through the exact discrete model (:mod:`gym_suspension.physics.discrete`)
and the numpy reference step (:mod:`gym_suspension.physics.step`).

## Description

``dx/dt = A x + B u + E p + Eh r``: state ``x`` in absolute coordinates from static
equilibrium (body heave, pitch (and roll), wheel displacements, then their rates), one
actuator force per station between body and wheel, and under each road contact the road
height ``r_c`` and velocity ``p_c`` of its track delayed by ``offset_c / speed``. Each step
holds the forces for ``dt`` and integrates the road exactly (see docs/vehicles.md).

## Action Space

``Box(-1, 1, (m,), float32)``: one entry per actuator, times ``max_force`` (N) of that
actuator; out-of-range entries are clipped, NaN/inf or wrongly shaped actions raise.
With ``actuator="semi_active"`` each entry sets a damper's coefficient instead, and the
force is ``-c`` times the relative velocity ``v`` across the station at the start of the
step (clipped to ``max_force``), held over the step; ``info["damping"]`` holds ``c`` (see
:mod:`gym_suspension.vehicles.semi_active` and docs/semi_active.md). ``damper_command``
says how: ``"damping"`` (default) ``c = c_min + (a + 1) / 2 (c_max - c_min)``;
``"force"`` ``c = clip(b - a max_force / v, c_min, c_max)``, the damping of the
dissipative force closest to the demand ``-b v + a max_force`` (``b`` the passive damping
replaced: action 0 is the passive damper), the posing under which a policy linear in the
state is a force law that can learn to switch the damper.

## Observation Space

- ``state``: ``x`` over the passive vehicle's RMS of each state on this road, clipped to
  +-50.
- ``preview``: ``state``, then per track the road height at distances from the rearmost
  contact (whose road is the front's past) to ``preview_distance`` ahead of the front
  contact, over the road's RMS height.
- ``full``: ``state``, then per track ``sin(w_j t + theta_j)`` and ``cos(w_j t + theta_j)``
  of every harmonic (the exosystem state per harmonic amplitude).
- ``sensors``: the vertical body acceleration above each actuator (with the force just
  applied) and each suspension deflection, over their passive RMS, plus optional noise.

## Rewards

``-reward_scale * c_k`` with ``c_k = sum_i W_i y_i^2 + r |u_k|^2`` on the controlled
outputs ``y = C x + Du u + Dr r`` (body accelerations, suspension and tyre deflections).

## Starting State

At rest in static equilibrium on the road (``x0 = 0``; override with
``reset(options={"x0": ...})`` in SI units). The road is drawn from the env's generator,
or fixed with ``options={"road_seed": int}`` or ``options={"road": TrackRoads}``. The
``road`` option also takes what the ``road`` keyword takes (a scenario, a spec string, a
profile path) for one episode: ``options={"road": "bump(height=0.08,length=0.5,at=20)"}``
(see :mod:`gym_suspension.envs.reset_road`); ``episode_scenario`` says what it drives.

## Episode End

Truncation at the end of the road (``road_length / (speed dt)`` steps); termination only
when opted in (``terminate_on_bump_stop``, ``terminate_on_liftoff``).

## Arguments

Those of ``QuarterCar-v0`` (see :class:`gym_suspension.envs.quarter_env.QuarterCarEnv`) with
the vehicle's own ``params``, ``max_force`` as one limit or one per actuator, and, for the full
car, ``track_coherence`` (0: independent tracks, 1: identical tracks). Options of the family
(``QuarterCar-v1`` and every other vehicle):

| Parameter              | Default     | Description |
|------------------------|-------------|-------------|
| actuator               | "ideal"     | "ideal", "lag" (force lag), "semi_active" (dampers) |
| actuator_time_constant | 0.02        | s, the lag's time constant (``actuator="lag"``) |
| damping_range          | (300, 5000) | N s/m, the dampers' range (``"semi_active"``) |
| bump_stops             | False       | stiff springs beyond ``rattle_space`` |
| bump_stop_stiffness    | 10 ks       | N/m, one or one per station (``bump_stops=True``) |
| tire_contact           | "bilateral" | "unilateral": a tyre can lift off |
| road                   | None        | a road scenario: events, measured profiles, specs |
| cost_weighting         | "none"      | "iso2631": Wk (vertical), We (pitch, roll) weighting |
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from gym_suspension.envs.checks import (
    check_option_keys,
    check_road_seed,
    check_track_road,
    check_x0,
    chosen_road,
)
from gym_suspension.envs.config import VehicleConfig, make_vehicle_config
from gym_suspension.envs.observations import ObservationInputs, observation_space, observe
from gym_suspension.envs.reset_road import (
    EpisodeScenario,
    configured_scenario,
    is_scenario_road,
    reset_scenario,
)
from gym_suspension.physics.discrete import (
    VehicleInputs,
    VehicleModel,
    draw_track_phases,
)
from gym_suspension.physics.kernel import coerce_action, make_scalar_step
from gym_suspension.physics.profile_inputs import road_inputs
from gym_suspension.road.tracks import TrackRoads
from gym_suspension.vehicles.description import LinearVehicle
from gym_suspension.vehicles.semi_active import semi_active_forces

FloatArray = npt.NDArray[np.float64]
RESET_OPTIONS = ("x0", "road", "road_seed")


def fixed_configuration_error(env: object, name: str) -> AttributeError:
    """The error of assigning configuration field ``name`` on ``env``."""
    make = (
        "gym.make_vec(env_id, num_envs"
        if isinstance(env, gym.vector.VectorEnv)
        else "gym.make(env_id"
    )
    return AttributeError(
        f"{type(env).__name__}.{name} is part of the configuration, fixed at construction "
        f"(the model, the spaces and the road tables are built from it): pass it to "
        f"{make}, {name}=...) instead"
    )


class ConfigField:
    """``env.<name>``: the resolved configuration field ``name``, read-only.

    A data descriptor, so that an assignment raises instead of landing in the instance's
    ``__dict__``, where the step, which runs on what was built from the configuration,
    would never see it. Mutable values (``param_ranges``) come as copies.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.__doc__ = f"Resolved ``{name}`` (read-only: pass it to gym.make)."

    def __get__(self, env: Any, owner: type | None = None) -> Any:
        if env is None:
            return self
        value = getattr(env._config, self.name)
        return dict(value) if isinstance(value, dict) else value

    def __set__(self, env: Any, value: Any) -> None:
        raise fixed_configuration_error(env, self.name)

    def __delete__(self, env: Any) -> None:
        raise fixed_configuration_error(env, self.name)


CONFIG_FIELDS = tuple(
    name for name in VehicleConfig.__dataclass_fields__ if name not in ("vehicle", "road")
)
"""The configuration fields every env exposes as read-only attributes: all but
``vehicle``, the vehicle's name, which the env id fixes (``env.vehicle`` is its
description, ``env.config.vehicle`` the name), and the ``road`` option (``env.road`` is
the episode's random road, ``env.config.road`` the option, ``env.config.scenario`` its
scenario per track)."""

EnvClass = TypeVar("EnvClass", bound=type)


def expose_configuration(cls: EnvClass) -> EnvClass:
    """Class decorator: every field of :data:`CONFIG_FIELDS` as a read-only
    :class:`ConfigField` of ``cls``, whose instances hold their configuration as ``_config``.

    The one mechanism of every env, single and vector, so that they cannot drift apart.
    """
    for name in CONFIG_FIELDS:
        setattr(cls, name, ConfigField(name))
    return cls


@expose_configuration
class VehicleEnv(gym.Env):
    """One vehicle of the family on seeded random roads (see the module docstring).

    Every env of the family (the quarter car's included) has the same read-only surface
    (the docs' environments page, "What every env exposes"): each configuration field
    (``dt``, ``speed``, ``max_force``, ...; assigning one raises), ``config``, ``params``,
    ``episode_params``, ``vehicle``, ``road``, ``state``, ``n_episode_steps``,
    ``max_forces`` and :meth:`cost_matrices`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 50}
    VEHICLE: ClassVar[str] = "half"
    SCALAR_INFO: ClassVar[bool] = False
    """Report ``force``, ``road_height`` and ``road_velocity`` as floats (one actuator and
    one contact: the quarter car's v1 info keys) instead of (m,) and (q,) arrays."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        config = make_vehicle_config(kwargs, f"{type(self).__name__}.__init__", self.VEHICLE)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self._config = config
        self.render_mode = render_mode
        # Drawn after reset and each step (the quarter car, passing None here, draws itself).
        self._human = render_mode == "human"
        self._renderer: Any = None  # gym_suspension.envs.render.VehicleRenderer, lazily
        self._vehicle = config.description
        self.vehicle_model = config.vehicle_model  # the exact discrete model the step runs on
        m = self._vehicle.n_inputs
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        self.observation_space = observation_space(config)
        self._kernel: Any = None  # the episode's step function (see physics.kernel)
        self._inputs: VehicleInputs | None = None
        self._road: Any = None  # the episode's road (TrackRoads; the quarter car's RoadProfile)
        self._scenario = configured_scenario(config)  # the episode's (the reset option road)
        self._preview: npt.NDArray[np.float32] | None = None
        self._damper = config.damper  # semi-active dampers, or None
        self._coerce = coerce_action(m)
        self._episode_params: Any = config.params  # this episode's (see param_ranges)

    # ----- read-only views (every configuration field too: see ConfigField below) ----------
    @property
    def config(self) -> VehicleConfig:
        """The resolved configuration (a frozen :class:`VehicleConfig`)."""
        return self._config

    @property
    def vehicle(self) -> LinearVehicle:
        """The nominal vehicle's continuous description (``A``, ``B``, ``E``, ``C``, ``Du``,
        ``states``, ``inputs``, ``outputs``, ``contacts``); this episode's is
        ``vehicle_model.vehicle`` (they differ under ``param_ranges``)."""
        return self._vehicle

    @property
    def road(self) -> Any:
        """This episode's road (a :class:`TrackRoads`; the quarter car's a ``RoadProfile``),
        None before the first reset."""
        return self._road

    @property
    def episode_scenario(self) -> EpisodeScenario:
        """This episode's scenario: each track's (``tracks``, None without events) and
        whether it drives the random road too (``random_road``); the configured road's
        (``config.scenario``) unless the reset option ``road`` gave another."""
        return self._scenario

    @property
    def episode_params(self) -> Any:
        """This episode's parameters: ``params``, or its draw from ``param_ranges``."""
        return self._episode_params

    @property
    def n_episode_steps(self) -> int:
        """Steps of one episode, ``road_length / (speed dt)``."""
        return self._config.n_episode_steps

    @property
    def max_forces(self) -> FloatArray:
        """(m,) force limit of each actuator (N), whatever ``max_force`` holds (a copy)."""
        return self._config.max_forces.copy()

    @property
    def passive_rms(self) -> FloatArray:
        """RMS of the passive vehicle's states, then of its body accelerations above the
        actuators, on this road: the units of the observations (a copy)."""
        return self._config.passive_rms.copy()

    _spec: Any = None

    @property
    def spec(self) -> Any:  # type: ignore[override]
        """The registration spec, with ``max_episode_steps`` of this configuration."""
        return self._spec

    @spec.setter
    def spec(self, value: Any) -> None:
        import dataclasses

        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.n_episode_steps)
        self._spec = value

    @property
    def model(self) -> Any:
        """The exact discrete model of this episode (a :class:`VehicleModel`; the quarter
        car's env gives v1's :class:`~gym_suspension.physics.quarter_model.DiscreteModel`)."""
        return self.vehicle_model

    def cost_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Q, N, R)`` of ``c = x'Qx + 2x'Nu + u'Ru`` (u in N) plus the road terms of
        :meth:`road_cost_matrices`."""
        m = self.vehicle_model
        return m.Q.copy(), m.N.copy(), m.R.copy()

    def road_cost_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Sxr, Sur, Srr)``: the cost's road-height terms ``2x'Sxr r + 2u'Sur r + r'Srr r``."""
        return tuple(a.copy() for a in self.vehicle_model.road_terms())  # type: ignore[return-value]

    @property
    def state(self) -> FloatArray:
        """Current SI state (a copy)."""
        self._require_reset()
        return self._kernel.get_state()[0]

    @property
    def step_index(self) -> int:
        """Index k of the next step (0 after reset)."""
        return self._kernel.get_state()[1] if self._kernel is not None else 0

    @property
    def time(self) -> float:
        return self.step_index * self._config.dt

    @property
    def last_force(self) -> FloatArray:
        """(m,) force commands of the last step (N, clipped); 0 after reset. With the ideal
        actuator the forces applied; with the lag these are the last ``m`` states."""
        if self._kernel is None:
            return np.zeros(self.vehicle.n_inputs)
        return self._kernel.get_state()[2]

    @property
    def episode_inputs(self) -> VehicleInputs:
        self._require_reset()
        return self._inputs  # type: ignore[return-value]

    def _require_reset(self) -> None:
        if self._kernel is None:
            raise gym.error.ResetNeeded("call reset() before step() or reading the state")

    # ----- episode -------------------------------------------------------------------------
    def road_from_seed(self, road_seed: int) -> TrackRoads:
        """The road that ``reset(options={"road_seed": road_seed})`` uses."""
        road_seed = check_road_seed(road_seed)
        return self._draw_road(np.random.default_rng(road_seed))

    def _draw_road(self, rng: np.random.Generator) -> TrackRoads:
        c = self._config
        phases = draw_track_phases(rng, self.vehicle.n_tracks, c.n_harmonics, c.coherent_tracks)
        return TrackRoads(c.frequencies, c.amplitudes, phases, c.road_standard, c.road_class,
                          c.speed, c.road_length)  # fmt: skip

    def _check_road(self, road: Any) -> TrackRoads:
        return check_track_road(road, self._config, self.vehicle.n_tracks,
                                "env.unwrapped.road_from_seed(seed)")  # fmt: skip

    def _check_scenario(self, value: Any) -> EpisodeScenario:
        """The episode's scenario of the reset option ``road`` of the ``road=`` kind."""
        return reset_scenario(value, self._config, self.vehicle.n_tracks)

    def _reset_road(self, options: dict[str, Any]) -> tuple[Any, EpisodeScenario]:
        """``(road, scenario)`` of the reset options: the random road the options fix (None:
        drawn) and the episode's scenario (see :mod:`gym_suspension.envs.reset_road`)."""
        value = options.get("road")
        if value is None or not is_scenario_road(value):
            road = chosen_road(options, self._check_road, self.road_from_seed)
            return road, configured_scenario(self._config)
        if options.get("road_seed") is not None:
            raise ValueError("give at most one of the reset options 'road' and 'road_seed'")
        return None, self._check_scenario(value)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        options = check_option_keys(options, RESET_OPTIONS)
        n = self.vehicle.n_states
        x0 = None  # default: at rest on the episode's road (see LinearVehicle.at_rest_on)
        if options.get("x0") is not None:
            x0 = check_x0(options["x0"], n)
        road, scenario = self._reset_road(options)
        self.vehicle_model = self._episode_model()  # drawn before the road, same generator
        if road is None:
            road = self._draw_road(self.np_random)
        c = self._config
        offsets = c.preview_offsets if c.obs_mode == "preview" else None
        self._inputs = road_inputs(self.vehicle_model, c.amplitudes, self._track_phases(road),
                                   c.n_episode_steps + 1, offsets, scenario.tracks,
                                   scenario.random_road)  # fmt: skip
        self._scenario = scenario
        if self._inputs.preview is not None:
            P = self._inputs.preview
            self._preview = (P.reshape(P.shape[0], -1) / c.road_rms).astype(np.float32)
        self._road = road
        if x0 is None:
            x0 = self.vehicle.at_rest_on(self._inputs.height[0])
        self._build_kernel(x0, 0, np.zeros(self.vehicle.n_inputs))
        if self._human:
            self.render()
        return self._observe(), {}

    def _episode_model(self) -> VehicleModel:
        """The model of the next episode; sets ``episode_params``.

        With ``param_ranges`` (domain randomisation, the quarter car) the parameters named
        there are drawn uniformly from ``self.np_random``; otherwise the nominal model.
        """
        c = self._config
        self._episode_params = c.draw_params(self.np_random)
        return c.vehicle_model_of(self.episode_params)

    def _track_phases(self, road: Any) -> FloatArray:
        """(n_tracks, h) phases of ``road`` (a TrackRoads, or a one-track RoadProfile)."""
        return np.reshape(road.phases, (self.vehicle.n_tracks, -1))

    def _build_kernel(self, x: FloatArray, k: int, u: FloatArray) -> None:
        observe = None if self._config.obs_mode == "state" else self._observe
        kernel = make_scalar_step(self.vehicle_model, self._config, self._inputs, observe,  # type: ignore[arg-type]
                                  scalar_info=self.SCALAR_INFO, road=self.road)  # fmt: skip
        kernel.set_state(np.array(x, dtype=float), int(k), np.array(u, dtype=float))
        self._kernel = kernel
        # Bound on the instance: `env.step(a)` calls the step function directly (in human
        # render mode the method below, which draws after the step).
        if self._human:
            self.__dict__.pop("step", None)
        else:
            self.__dict__["step"] = kernel if self._damper is None else self._semi_active_step

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("step", None)
        state.pop("_coerce", None)  # a closure: rebuilt on unpickling
        state.pop("_renderer", None)  # pygame surfaces: rebuilt on the next render()
        kernel = state.pop("_kernel")
        state["_saved_step_state"] = None if kernel is None else kernel.get_state()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        saved = state.pop("_saved_step_state")
        self.__dict__.update(state)
        self.__dict__.setdefault("_human", False)
        self._renderer = None
        self._coerce = coerce_action(self.vehicle.n_inputs)
        self._kernel = None
        if saved is not None:
            self._build_kernel(*saved)

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one step of ``dt`` (after reset, the episode's step function)."""
        self._require_reset()
        semi_active = self._damper is not None
        out = self._semi_active_step(action) if semi_active else self._kernel(action)
        if self._human:
            self.render()
        return out

    def _semi_active_step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """The step with semi-active dampers: the action sets ``c``, the state the force."""
        damper = self._damper
        assert damper is not None
        a = action
        # Fast path for the common (m,) float array; anything else through the full check.
        if not (type(a) is np.ndarray and a.shape == self.action_space.shape
                and a.dtype.kind == "f" and np.isfinite(a).all()):  # fmt: skip
            a = self._coerce(action)
        x = self._kernel.get_state()[0]
        damping, force = semi_active_forces(damper, a[:, None], x[:, None])
        # |force| <= max_force: the step's clip(a) * max_force returns it (to rounding).
        out = self._kernel(force[:, 0] / damper.max_forces)
        out[4]["damping"] = damping[:, 0]
        return out

    # ----- observations --------------------------------------------------------------------
    def _observe(self) -> npt.NDArray[np.float32]:
        c = self._config
        x, k, last_force = self._kernel.get_state()
        inputs = ObservationInputs(
            last_force=last_force[:, None],
            heights=self._inputs.height[k][:, None],  # type: ignore[union-attr]
            preview=None if self._preview is None else self._preview[k][None],
            phases=self._track_phases(self.road)[:, :, None],
            time=np.array([k * c.dt]),
        )
        return observe(c, x[:, None], inputs, self.np_random)[0]

    # ----- rendering ------------------------------------------------------------------------
    def render(self) -> npt.NDArray[np.uint8] | None:  # type: ignore[override]
        """The frame (``rgb_array``: (400, 600, 3) uint8) or None (``human``: drawn in the
        window); see :mod:`gym_suspension.envs.render` (pygame, the ``render`` extra)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        self._require_reset()
        from gym_suspension.envs.render import VehicleRenderer

        if self._renderer is None:
            self._renderer = VehicleRenderer(self._config, self.vehicle, self.render_mode)
        return self._renderer.draw(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class QuarterCarEnv(VehicleEnv):
    """The quarter car (body on one suspension, one wheel on its tyre): ``QuarterCar-v1``.

    ## Description

    The paper's quarter car (Table 2) as one vehicle of the family: states
    ``[xs - xu, xu - xr, dxs/dt, dxu/dt]``, one actuator between body and wheel, one road
    contact. The module docstring gives the spaces, reward and episode end every vehicle
    shares; ``info`` has ``force`` (1,), ``body_acc``, ``susp_defl``, ``tire_defl``,
    ``road_height`` (1,) and ``road_velocity`` (1,), and the ``road`` reset option is a
    :class:`~gym_suspension.road.tracks.TrackRoads` of one track, as for every vehicle.

    ## Version History

    * v1: the quarter car as one vehicle of the family, with every vehicle's surface: forces
      and the road under the contacts as arrays in ``info``, ``TrackRoads`` roads, the
      family's renderer; every option of the family (``actuator``, ``bump_stops``,
      ``param_ranges`` applied per car in the vector env, ...). Later, same id: the
      ``damper_command`` option of ``actuator="semi_active"`` (default ``"damping"``, the
      behaviour before it, unchanged bit for bit; ``"force"``, the force demand).
    * v0: :class:`gym_suspension.envs.quarter_env.QuarterCarEnv` (float ``force``,
      ``road_height`` and ``road_velocity``, ``RoadProfile`` roads), kept unchanged.
    """

    VEHICLE = "quarter"


class HalfCarEnv(VehicleEnv):
    """The half car (pitch plane: body heave and pitch, front and rear wheel): ``HalfCar-v1``
    (and ``HalfCar-v0``).

    ## Description

    A rigid body in heave and pitch on a front and a rear suspension, each wheel on its tyre;
    the rear wheel rides the front wheel's road ``wheelbase / speed`` later. Two actuators,
    two contacts on one track; ``info`` has ``heave_acc``, ``pitch_acc`` and the front and
    rear suspension and tyre deflections.

    ## Version History

    * v1: default ``cost_weights`` normalised by the passive RMS,
      ``VEHICLE_COST_WEIGHTS["half"]`` (each output kind ``1 / RMS_passive^2`` on the
      default road, the force ``1 / max_force^2``): the optimum and the LQR improve every
      output over passive. Everything else as v0, which is kept unchanged.
    * v0: initial release, with the quarter car's weights (``W = I``, ``r = 1e-6``), under
      which the deflections are a negligible part of the cost. Later, same id: the
      ``damper_command`` option of ``actuator="semi_active"`` (default ``"damping"``,
      unchanged; ``"force"``).
    """

    VEHICLE = "half"


class FullCarEnv(VehicleEnv):
    """The 7-DOF full car (heave, pitch, roll, four wheels on two tracks): ``FullCar-v1``
    (and ``FullCar-v0``).

    ## Description

    A rigid body in heave, pitch and roll on four suspensions; the left wheels ride the left
    track, the right wheels the right one (``track_coherence`` sets how alike the two are),
    each rear wheel its front wheel's road delayed by the wheelbase. Four actuators, four
    contacts; ``info`` has ``heave_acc``, ``pitch_acc``, ``roll_acc`` and every suspension
    and tyre deflection.

    ## Version History

    * v1: default ``cost_weights`` normalised by the passive RMS,
      ``VEHICLE_COST_WEIGHTS["full"]`` (each output kind ``1 / RMS_passive^2`` on the
      default road, the force ``1 / max_force^2``): the optimum and the LQR improve every
      output over passive. Everything else as v0, which is kept unchanged.
    * v0: initial release, with the quarter car's weights (``W = I``, ``r = 1e-6``), under
      which the deflections are a negligible part of the cost. Later, same id: the
      ``damper_command`` option of ``actuator="semi_active"`` (default ``"damping"``,
      unchanged; ``"force"``).
    """

    VEHICLE = "full"


class TrackedVehicleEnv(VehicleEnv):
    """The tracked vehicle in the pitch plane (hull heave and pitch on N road-wheel
    stations): ``TrackedVehicle-v1`` (and ``TrackedVehicle-v0``).

    ## Description

    The paper's tracked vehicle: a hull in heave and pitch on road-wheel stations along one
    track, each station's road the first one's delayed by its offset. One actuator and one
    contact per station; ``info`` has ``heave_acc``, ``pitch_acc`` and every station's
    suspension and tyre deflection.

    ## Version History

    * v1: default ``cost_weights`` normalised by the passive RMS,
      ``VEHICLE_COST_WEIGHTS["tracked"]`` (each output kind ``1 / RMS_passive^2`` on the
      default road, the force ``1 / max_force^2``): the optimum and the LQR improve every
      output over passive. Everything else as v0, which is kept unchanged.
    * v0: initial release, with the quarter car's weights (``W = I``, ``r = 1e-6``), under
      which the deflections are a negligible part of the cost. Later, same id: the
      ``damper_command`` option of ``actuator="semi_active"`` (default ``"damping"``,
      unchanged; ``"force"``).
    """

    VEHICLE = "tracked"


__all__ = ["CONFIG_FIELDS", "ConfigField", "FullCarEnv", "HalfCarEnv", "QuarterCarEnv",
           "TrackedVehicleEnv", "VehicleEnv", "expose_configuration"]  # fmt: skip
