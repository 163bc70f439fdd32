"""The batched twin of :class:`~gym_suspension.envs.env.VehicleEnv`: many vehicles, one step.

The state of all vehicles is kept as (n, num_envs) float64 and stepped by the same array
functions as the single env (:mod:`gym_suspension.envs.vector_step`); each vehicle's whole
episode of road inputs is synthesised at its reset into the road tables
(:class:`gym_suspension.envs.road_tables.RoadTables`). This module holds the episodes: the
reset options, each vehicle's road, parameters and step index, and the observations.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gym_suspension.envs.checks import check_road_seed, check_track_road, check_vector_args
from gym_suspension.envs.config import VehicleConfig, make_vehicle_config
from gym_suspension.envs.env import expose_configuration
from gym_suspension.envs.observations import ObservationInputs, observation_space, observe
from gym_suspension.envs.reset_road import EpisodeScenario, configured_scenario, reset_scenario
from gym_suspension.envs.road_tables import RoadTables, aligned_copy, check_road_dtype
from gym_suspension.envs.vector_options import ResetRequest, Road, parse_vector_options
from gym_suspension.envs.vector_step import VectorStep
from gym_suspension.physics.discrete import VehicleModel, draw_track_phases
from gym_suspension.physics.kernel import aligned_zeros, compiled, kernel_constants
from gym_suspension.physics.piecewise import ContactRoad
from gym_suspension.road.tracks import TrackRoads

FloatArray = npt.NDArray[np.float64]


@expose_configuration  # the configuration fields read-only, as on the single env
class VehicleVectorEnv(VectorStep, VectorEnv):
    """``num_envs`` vehicles on independent roads (see :class:`VehicleEnv` for the rest).

    Vehicle i draws its road at reset from ``self.np_random`` after vehicle i - 1, so a
    one-vehicle vector env reproduces the single env of the same seed. ``info`` holds, per
    key of the single env's info, an array with the vehicles on the first axis (``force``
    (num_envs, m), ``road_height`` and ``road_velocity`` (num_envs, q), the rest
    (num_envs,)). ``autoreset_mode``: ``NEXT_STEP`` (default: the step after a done
    returns the reset observation, reward 0), ``SAME_STEP`` (``final_obs`` and
    ``final_info`` as Gymnasium's SyncVectorEnv) or ``DISABLED`` (a done vehicle must be
    reset with ``reset_mask`` before the next step).

    ``reset(options=...)`` takes ``x0`` ((n,) or (num_envs, n); default: each vehicle at
    rest on its road), ``road`` (a :class:`TrackRoads` or a road of the ``road=`` kind
    (a scenario, a spec string, a profile path; see :mod:`gym_suspension.envs.reset_road`)
    for every vehicle, or one or None per vehicle, a road per track inside its entry),
    ``road_seed`` (an int, or one int or None per vehicle) and ``reset_mask`` (bool
    (num_envs,): reset only those vehicles; the others keep their episodes and their last
    observation).

    ``road_dtype`` ("float64", default, or "float32"): the dtype of the road height and
    velocity tables. float32 synthesises them in single precision (1e-7 of their
    amplitude) and halves their memory: 4096 quarter cars' tables take 313 MB instead of
    375 MB (the peak of a reset and an episode: 399 MB instead of 461 MB). The per-step
    disturbance, which the dynamics integrate, stays float64.

    With ``param_ranges`` (domain randomisation) each vehicle draws its parameters at each
    reset from ``self.np_random``, before its road, as the single env does; those vehicles
    are stepped by the numpy step, each on its own model.

    The env pickles and deep-copies (the copy resumes bit for bit); the compiled step is
    rebuilt from the configuration.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    VEHICLE: ClassVar[str] = "half"
    ROAD_TYPE: ClassVar[type] = TrackRoads  # the type of the reset option ``road``

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        road_dtype: npt.DTypeLike = "float64",
        **kwargs: Any,
    ) -> None:
        n, mode = check_vector_args(num_envs, render_mode, autoreset_mode)
        self._road_dtype = check_road_dtype(road_dtype)
        config = make_vehicle_config(kwargs, f"{type(self).__name__}.__init__", self.VEHICLE)
        self._check_config(config)
        self._config = config
        self.vehicle = config.description
        self.model = self.vehicle_model = config.vehicle_model
        self.num_envs = n
        self.render_mode = None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        v = self.vehicle
        self.single_observation_space = observation_space(config)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(v.n_inputs,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._init_episodes(config, n)
        self._init_step(config, n)
        self._batch = self._compiled_step()

    def _check_config(self, config: VehicleConfig) -> None:
        """Refuse what this env cannot run (every configuration, here)."""

    def _init_episodes(self, config: VehicleConfig, n: int) -> None:
        v = self.vehicle
        # The compiled step's arrays start at cache lines (see physics.kernel.aligned_empty).
        self._X = aligned_zeros((v.n_states, n))
        self._U = aligned_zeros((v.n_inputs, n))  # the last forces (N)
        self._steps = np.zeros(n, dtype=np.int64)
        self._phases = np.zeros((v.n_tracks, config.n_harmonics, n))
        self._tables: RoadTables | None = None  # made at the first reset
        self._pending: npt.NDArray[np.intp] | None = None  # NEXT_STEP: reset at the next step
        self._done = np.zeros(n, dtype=bool)  # DISABLED: ended, waiting for reset_mask
        self._done_any = False
        self._obs: npt.NDArray[np.float32] | None = None  # the last observation (None: no reset)
        self._all = np.arange(n)
        self._sync = True  # every vehicle at the same step of its episode
        # Bump stops / unilateral tyres: each car's road for the exact event-driven step,
        # which loops over the cars in numpy (no compiled step).
        self._roads: list[ContactRoad | None] = [None] * n
        self._params: list[Any] = [config.params] * n  # each vehicle's episode parameters
        self._scenarios = [configured_scenario(config)] * n  # each vehicle's episode scenario
        # One model per vehicle under domain randomisation, stepped by the numpy step.
        self._models: list[VehicleModel] | None = None
        if config.param_ranges:
            self._models = [self.vehicle_model] * n

    def _compiled_step(self) -> Any:
        """The compiled step (the same loops as the single env's), or None: not built, or
        the configuration needs the numpy steps (contacts, per-vehicle models)."""
        config = self._config
        if compiled is None or config.nonlinear or self._models is not None:
            return None
        return compiled.BatchStep(
            kernel_constants(self.vehicle_model, config),
            n_steps=config.n_episode_steps,
            dt=config.dt,
            stop_on_bump=config.terminate_on_bump_stop,
            stop_on_liftoff=config.terminate_on_liftoff,
            output_keys=tuple(self.vehicle.outputs),
        )

    # ----- pickling ------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_batch"] = None  # an extension object: rebuilt from the configuration
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        # Unpickled arrays lose the cache-line alignment the compiled step is fastest on
        # (the road tables realign their own).
        self._X, self._U = aligned_copy(self._X), aligned_copy(self._U)
        self._batch = self._compiled_step()

    # ----- read-only views -----------------------------------------------------------------
    @property
    def config(self) -> VehicleConfig:
        return self._config

    @property
    def n_episode_steps(self) -> int:
        return self._config.n_episode_steps

    @property
    def road_dtype(self) -> np.dtype[Any]:
        """The dtype of the road height and velocity tables (the ``road_dtype`` argument)."""
        return self._road_dtype

    @property
    def state(self) -> FloatArray:
        """(num_envs, n) SI state of every vehicle (a copy)."""
        return self._X.T.copy()

    @property
    def step_index(self) -> npt.NDArray[np.int64]:
        """(num_envs,) index k of each vehicle's next step."""
        return self._steps.copy()

    @property
    def time(self) -> FloatArray:
        return self._steps * self._config.dt

    @property
    def last_force(self) -> FloatArray:
        """(num_envs, m) forces of the last step (N); 0 after a reset."""
        return self._U.T.copy()

    @property
    def episode_params(self) -> list[Any]:
        """Each vehicle's parameters of its current episode (see ``param_ranges``)."""
        return list(self._params)

    def road(self, car: int) -> TrackRoads:
        """Vehicle ``car``'s current road."""
        c = self._config
        return TrackRoads(c.frequencies, c.amplitudes, self._phases[:, :, car], c.road_standard,
                          c.road_class, c.speed, c.road_length)  # fmt: skip

    def episode_scenario(self, car: int) -> EpisodeScenario:
        """Vehicle ``car``'s scenario of its current episode (the single env's
        ``episode_scenario``: the configured one unless the reset option ``road`` gave
        another)."""
        return self._scenarios[car]

    def road_from_seed(self, road_seed: int) -> TrackRoads:
        """The road that ``reset(options={"road_seed": road_seed})`` gives a vehicle."""
        c, v = self._config, self.vehicle
        rng = np.random.default_rng(check_road_seed(road_seed))
        phases = draw_track_phases(rng, v.n_tracks, c.n_harmonics, c.coherent_tracks)
        return TrackRoads(c.frequencies, c.amplitudes, phases, c.road_standard, c.road_class,
                          c.speed, c.road_length)  # fmt: skip

    def cost_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        m = self.vehicle_model
        return m.Q.copy(), m.N.copy(), m.R.copy()

    def close_extras(self, **kwargs: Any) -> None:
        if self._tables is not None:
            self._tables.close()

    # ----- reset ---------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        return self._reset_cars(self._reset_request(options)), {}

    def _reset_request(self, options: Any) -> ResetRequest:
        return parse_vector_options(options, self.num_envs, self.vehicle.n_states,
                                    self.ROAD_TYPE, self._check_road,
                                    self._check_scenario)  # fmt: skip

    def _check_scenario(self, value: Any) -> EpisodeScenario:
        """The scenario of a vehicle's reset option ``road`` of the ``road=`` kind."""
        return reset_scenario(value, self._config, self.vehicle.n_tracks)

    def _check_road(self, road: Any) -> FloatArray:
        """The phases (n_tracks, h) of a road given as the reset option ``road``."""
        road = check_track_road(road, self._config, self.vehicle.n_tracks,
                                "env.road_from_seed(seed)")  # fmt: skip
        return road.phases

    def _reset_cars(self, request: ResetRequest) -> npt.NDArray[np.float32]:
        """Start the episodes ``request`` asks for; the observation of every vehicle."""
        scenarios = request.scenarios
        if request.mask is None:
            self._start(self._all, request.x0, request.roads, scenarios)
            obs = self._observe(self._all)
        else:
            if self._obs is None:
                raise gym.error.ResetNeeded("call reset() before step() or reading the state")
            cars = np.flatnonzero(request.mask)
            chosen = None if scenarios is None else [scenarios[i] for i in cars.tolist()]
            self._start(cars, request.x0, [request.roads[i] for i in cars.tolist()], chosen)
            obs = self._obs.copy()  # the others keep their observation (no new noise draw)
            obs[cars] = self._observe(cars)
        self._obs = obs
        return obs

    def _start(self, cars: npt.NDArray[np.intp], x0: FloatArray | None,
               roads: list[Road] | None,
               scenarios: list[EpisodeScenario | None] | None = None) -> None:  # fmt: skip
        """New episodes for ``cars``: parameters and roads drawn car after car, inputs
        synthesised (each car's scenario, None: the configured one), the vehicles at ``x0``
        (n, num_envs), or at rest on their roads."""
        c, v = self._config, self.vehicle
        phases, models = self._draw_episodes(cars, roads)
        self._phases[:, :, cars] = phases
        configured = configured_scenario(c)
        for j, car in enumerate(cars.tolist()):
            own = None if scenarios is None else scenarios[j]
            self._scenarios[car] = configured if own is None else own
        if c.piecewise is not None:
            for j, car in enumerate(cars.tolist()):
                self._roads[car] = c.piecewise.road(c.amplitudes, phases[:, :, j])
        if self._tables is None:
            self._tables = RoadTables(c, self.num_envs, self._road_dtype)
        self._tables.fill(cars, phases, models, scenarios)
        if x0 is None:
            self._X[:, cars] = v.at_rest_on(self._tables.height[0][:, cars])
        else:
            self._X[:, cars] = x0[:, cars]
        self._U[:, cars] = 0.0
        self._steps[cars] = 0
        self._done[cars] = False
        self._done_any = bool(self._done.any())
        if self._pending is not None:
            rest = np.setdiff1d(self._pending, cars)
            self._pending = rest if rest.size else None
        self._sync = cars.size == self.num_envs or bool(np.all(self._steps == self._steps[0]))

    def _draw_episodes(
        self, cars: npt.NDArray[np.intp], roads: list[Road] | None
    ) -> tuple[FloatArray, list[VehicleModel] | None]:
        """Phases (n_tracks, h, c) of ``cars``' roads and their models (None: nominal),
        drawn car after car from ``self.np_random`` in the single env's order (the
        parameters under ``param_ranges``, then the road unless given)."""
        c, v, rng = self._config, self.vehicle, self.np_random
        tracks, h, count = v.n_tracks, c.n_harmonics, cars.size
        shared = c.coherent_tracks or tracks == 1
        if self._models is None and (roads is None or all(r is None for r in roads)):
            # Row i of one draw is what car i would draw alone: the same stream, in order.
            size = (count, h) if shared else (count, tracks, h)
            drawn = rng.uniform(0.0, 2.0 * math.pi, size=size)
            full = np.broadcast_to(drawn[:, None], (count, tracks, h)) if shared else drawn
            return np.ascontiguousarray(full.transpose(1, 2, 0)), None
        phases = np.empty((tracks, h, count))
        models: list[VehicleModel] | None = None if self._models is None else []
        for j, car in enumerate(cars.tolist()):
            if self._models is not None and models is not None:
                self._params[car] = c.draw_params(rng)
                self._models[car] = c.vehicle_model_of(self._params[car])
                models.append(self._models[car])
            road = None if roads is None else roads[j]
            if road is None or isinstance(road, (int, np.integer)):
                source = rng if road is None else np.random.default_rng(road)
                phases[:, :, j] = draw_track_phases(source, tracks, h, c.coherent_tracks)
            else:
                phases[:, :, j] = road
        return phases, models

    # ----- observations --------------------------------------------------------------------
    def _observe(self, cars: npt.NDArray[np.intp]) -> npt.NDArray[np.float32]:
        c, tables = self._config, self._tables
        assert tables is not None  # made at the first reset
        every = cars.size == self.num_envs  # all vehicles (cars is arange): no gathers
        sel: Any = slice(None) if every else cars
        steps = self._steps[sel]
        mode = c.obs_mode
        # Only what the mode reads: gathering every vehicle's 2 x 200 phases per step
        # would cost more than the step itself.
        heights = np.empty((0, steps.size))
        if mode == "state" and c.road_in_state_obs:
            k = int(steps[0])
            sync = bool(np.all(steps == k))
            heights = tables.height[k][:, sel] if sync else tables.height[steps, :, cars].T
        inputs = ObservationInputs(
            last_force=self._U[:, sel],
            heights=heights,
            preview=tables.preview[steps, :, cars] if mode == "preview" else None,  # type: ignore[index]
            phases=self._phases[:, :, sel] if mode == "full" else self._phases[:, :0],
            time=steps * c.dt,
        )
        obs = observe(c, self._X[:, sel], inputs, self.np_random)
        # State observations stay F-ordered (the transpose of the state, no copy); the
        # longer rows of the other modes are C-ordered, one vehicle's row contiguous.
        return obs if mode == "state" else np.ascontiguousarray(obs)


class QuarterCarVectorEnv(VehicleVectorEnv):
    """``QuarterCar-v1``'s vector env: the quarter car's :class:`VehicleVectorEnv`.

    :class:`gym_suspension.envs.quarter_vector.QuarterCarVectorEnv` (``QuarterCar-v0``'s
    vector entry point) is this env behind v0's interface: float info per car,
    ``RoadProfile`` roads, float32 road tables, the ideal or lag actuator without nonlinear
    elements.
    """

    VEHICLE = "quarter"


class HalfCarVectorEnv(VehicleVectorEnv):
    VEHICLE = "half"


class FullCarVectorEnv(VehicleVectorEnv):
    VEHICLE = "full"


class TrackedVehicleVectorEnv(VehicleVectorEnv):
    VEHICLE = "tracked"


__all__ = [
    "FullCarVectorEnv",
    "HalfCarVectorEnv",
    "QuarterCarVectorEnv",
    "TrackedVehicleVectorEnv",
    "VehicleVectorEnv",
]
