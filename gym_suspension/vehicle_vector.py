"""The batched twin of :class:`~gym_suspension.vehicle_env.VehicleEnv`: many vehicles, one step.

The state of all vehicles is kept as (n, num_envs) float64 and stepped by the same array
functions as the single env (:func:`gym_suspension.vehicles.step.vehicle_step`); each
vehicle's whole episode of road inputs is synthesised at its reset, by inverse FFTs over
blocks of vehicles (:func:`gym_suspension.vehicles.discrete.vehicle_inputs`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gym_suspension.checks import (
    check_option_keys,
    check_road_seeds,
    check_vector_args,
    check_x0,
)
from gym_suspension.vector_cars import aligned_copy
from gym_suspension.vehicle_config import VehicleConfig, make_vehicle_config
from gym_suspension.vehicle_env import expose_configuration
from gym_suspension.vehicle_kernel import aligned_empty, aligned_zeros, compiled, kernel_constants
from gym_suspension.vehicle_observations import ObservationInputs, observation_space, observe
from gym_suspension.vehicles.discrete import VehicleModel, draw_track_phases, vehicle_inputs
from gym_suspension.vehicles.piecewise import ContactRoad, piecewise_vehicle_step
from gym_suspension.vehicles.roads import TrackRoads
from gym_suspension.vehicles.semi_active import semi_active_forces
from gym_suspension.vehicles.step import StepResult, vehicle_step

FloatArray = npt.NDArray[np.float64]
ROAD_BLOCK = 64  # vehicles whose roads one FFT call synthesises
RESET_OPTIONS = ("x0", "road_seed")


@expose_configuration  # the configuration fields read-only, as on the single env
class VehicleVectorEnv(VectorEnv):
    """``num_envs`` vehicles on independent roads (see :class:`VehicleEnv` for the rest).

    Vehicle i draws its road at reset from ``self.np_random`` after vehicle i - 1, so a
    one-vehicle vector env reproduces the single env of the same seed. ``info`` holds, per
    key of the single env's info, an array with the vehicles on the first axis (``force``
    (num_envs, m), ``road_height`` and ``road_velocity`` (num_envs, q), the rest
    (num_envs,)). Autoreset ``NEXT_STEP`` (default) or ``SAME_STEP`` (``final_obs`` and
    ``final_info`` as Gymnasium's SyncVectorEnv).

    With ``param_ranges`` (domain randomisation, the quarter car) each vehicle draws its
    parameters at each reset from ``self.np_random``, before its road, as the single env
    does; those vehicles are stepped by the numpy step, each on its own model.

    The env pickles and deep-copies (the copy resumes bit for bit); the compiled step is
    rebuilt from the configuration.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    VEHICLE: ClassVar[str] = "half"

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        allowed = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
        n, mode = check_vector_args(num_envs, render_mode, autoreset_mode, allowed)
        config = make_vehicle_config(kwargs, f"{type(self).__name__}.__init__", self.VEHICLE)
        self._config = config
        self.vehicle = config.description
        self.model = config.vehicle_model
        self.num_envs = n
        self.render_mode = None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        v, n = self.vehicle, self.num_envs
        self.single_observation_space = observation_space(config)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(v.n_inputs,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._max_forces = config.max_forces[:, None]
        self._damper = config.damper  # semi-active dampers, or None
        # The compiled step's arrays start at cache lines (see vehicle_kernel.aligned_empty).
        self._X = aligned_zeros((v.n_states, n))
        self._U = aligned_zeros((v.n_inputs, n))  # the last forces (N)
        self._steps = np.zeros(n, dtype=np.int64)
        self._phases = np.zeros((v.n_tracks, config.n_harmonics, n))
        self._pending: npt.NDArray[np.intp] | None = None
        self._started = False
        self._all = np.arange(n)
        T = config.n_episode_steps + 1  # the observation after the last step needs row T
        self._disturbance = aligned_empty((T, v.n_states, n))
        self._height = aligned_empty((T, v.n_contacts, n))
        self._velocity = aligned_empty((T, v.n_contacts, n))
        self._state_obs = config.obs_mode == "state"
        # Bump stops / unilateral tyres: each car's road for the exact event-driven step,
        # which loops over the cars in numpy (no compiled step).
        self._roads: list[ContactRoad | None] = [None] * n
        self._params: list[Any] = [config.params] * n  # each vehicle's episode parameters
        # One model per vehicle under domain randomisation, stepped by the numpy step.
        self._models: list[VehicleModel] | None = None
        if config.param_ranges:
            self._models = [self.model] * n
        self._batch = self._compiled_step()
        self._sync = True  # every vehicle at the same step of its episode
        self._action_shape = (n, v.n_inputs)
        self._preview: npt.NDArray[np.float32] | None = None
        if config.obs_mode == "preview":
            P = config.preview_offsets.size * v.n_tracks
            self._preview = np.empty((T, P, n), dtype=np.float32)

    def _compiled_step(self) -> Any:
        """The compiled step (the same loops as the single env's), or None: not built, or
        the configuration needs the numpy steps (contacts, per-vehicle models)."""
        config = self._config
        if compiled is None or config.nonlinear or self._models is not None:
            return None
        return compiled.BatchStep(
            kernel_constants(self.model, config),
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
        state.pop("_road_work", None)  # FFT scratch, made again at the next reset
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        # Unpickled arrays lose the cache-line alignment the compiled step is fastest on.
        for name in ("_X", "_U", "_disturbance", "_height", "_velocity"):
            setattr(self, name, aligned_copy(getattr(self, name)))
        self._batch = self._compiled_step()

    @property
    def config(self) -> VehicleConfig:
        return self._config

    @property
    def n_episode_steps(self) -> int:
        return self._config.n_episode_steps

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

    def cost_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        m = self.model
        return m.Q.copy(), m.N.copy(), m.R.copy()

    # ----- reset ---------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        options = check_option_keys(options, RESET_OPTIONS)
        v, n = self.vehicle, self.num_envs
        x0 = None  # default: at rest on each episode's road (see LinearVehicle.at_rest_on)
        if options.get("x0") is not None:
            x0 = np.zeros((v.n_states, n))
            given = check_x0(options["x0"], v.n_states, n)
            x0[:] = given.T if given.ndim == 2 else given[:, None]
        seeds = options.get("road_seed")
        if seeds is not None:
            seeds = check_road_seeds(seeds, n)
        self._start(self._all, x0, seeds)
        self._pending = None
        self._started = True
        return self._observe(self._all), {}

    def _start(
        self, cars: npt.NDArray[np.intp], x0: FloatArray | None, seeds: list[Any] | None
    ) -> None:
        """New episodes for ``cars``: roads drawn car after car, inputs synthesised, the
        vehicles at ``x0`` (n, num_envs), or at rest on their roads when None."""
        c, v = self._config, self.vehicle
        for j, car in enumerate(cars.tolist()):
            if self._models is not None:  # the single env's order: parameters, then road
                self._params[car] = c.draw_params(self.np_random)
                self._models[car] = c.vehicle_model_of(self._params[car])
            rng = self.np_random
            if seeds is not None and seeds[j] is not None:
                rng = np.random.default_rng(seeds[j])
            self._phases[:, :, car] = draw_track_phases(rng, v.n_tracks, c.n_harmonics,
                                                        c.coherent_tracks)  # fmt: skip
            if c.piecewise is not None:
                self._roads[car] = c.piecewise.road(c.amplitudes, self._phases[:, :, car])
        offsets = c.preview_offsets if self._preview is not None else None
        T = c.n_episode_steps + 1
        from gym_suspension.vehicles.discrete import VehicleInputs  # noqa: PLC0415

        work = self.__dict__.setdefault("_road_work", {})  # zeroed FFT spectra, kept
        # The road inputs depend on the model: one vehicle per block under param_ranges.
        per_block = ROAD_BLOCK if self._models is None else 1
        for b0 in range(0, cars.size, per_block):
            block: Any = cars[b0 : b0 + per_block]
            model = self.model if self._models is None else self._models[int(block[0])]
            # Consecutive cars (all, at resets): the inputs go straight into the tables'
            # columns; scattered ones into block arrays, then gathered in.
            size, direct = block.size, bool(np.all(np.diff(block) == 1))
            if direct:
                block = slice(int(block[0]), int(block[-1]) + 1)
            into = (self._height, self._velocity, self._disturbance, self._preview)
            height, velocity, disturbance, preview = (
                None if a is None
                else a[:, :, block] if direct else np.empty((T, a.shape[1], size), a.dtype)
                for a in into
            )  # fmt: skip
            if preview is not None:  # (T, P * tracks, B) as (T, P, tracks, B), a view
                preview = np.reshape(preview, (T, -1, v.n_tracks, preview.shape[-1]), copy=False)
            vehicle_inputs(model, c.amplitudes, self._phases[:, :, block], T, offsets,
                           work=work, out=VehicleInputs(height, velocity, disturbance, preview),
                           preview_unit=c.road_rms)  # fmt: skip
            if not direct:
                self._disturbance[:, :, block] = disturbance
                self._height[:, :, block] = height
                self._velocity[:, :, block] = velocity
                if self._preview is not None and preview is not None:
                    self._preview[:, :, block] = preview.reshape(T, -1, preview.shape[-1])
        if x0 is None:
            self._X[:, cars] = v.at_rest_on(self._height[0][:, cars])
        else:
            self._X[:, cars] = x0[:, cars]
        self._U[:, cars] = 0.0
        self._steps[cars] = 0
        self._sync = cars.size == self.num_envs or bool(np.all(self._steps == self._steps[0]))

    # ----- step ----------------------------------------------------------------------------
    def step(self, actions: npt.ArrayLike) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        fast = self._batch is not None and self._damper is None
        if fast and self._sync and self._pending is None:
            return self._common_step(actions)
        c, v, n = self._config, self.vehicle, self.num_envs
        a = self._check_actions(actions)
        pending = self._pending
        if pending is not None:
            self._start(pending, None, None)
            self._pending = None
        steps = self._steps
        sync = bool(np.all(steps == steps[0]))
        if sync:
            k = int(steps[0])
            d, r, p = self._disturbance[k], self._height[k], self._velocity[k]
        else:
            d = self._disturbance[steps, :, self._all].T
            r, p = self._height[steps, :, self._all].T, self._velocity[steps, :, self._all].T
        damping = None
        if self._damper is not None:  # the action sets c; the force, from the state, is held
            damping, force = semi_active_forces(self._damper, a.T, self._X)
            a = (force / self._max_forces).T
        if pending is not None:
            a = a.copy()
            a[pending] = 0.0  # a car that resets only reports its new start state
        # Actuator lag: info's force is the force states at the start of the step.
        applied = self._X[-v.n_inputs :].T.copy() if c.actuator == "lag" else None
        obs = None
        if self._batch is not None:
            y, cost = np.empty((v.n_outputs, n)), np.empty(n)
            flags = np.empty((2, n), dtype=bool)
            if self._state_obs and not c.road_in_state_obs:
                obs = np.empty((v.n_states, n), dtype=np.float32)
            contiguous = np.ascontiguousarray
            self._batch(contiguous(a), self._X, self._U, contiguous(d), contiguous(r),
                        contiguous(p), y, cost, flags, obs)  # fmt: skip
            bump, liftoff = flags[0], flags[1]
        else:
            u = np.clip(a.T, -1.0, 1.0) * self._max_forces
            if self._models is not None:
                res = self._randomised_step(u, d, r, p)
            elif c.piecewise is None:
                res = vehicle_step(self.model, self._X, u, d, r, p, c.rattle_space)
            else:
                res = piecewise_vehicle_step(c.piecewise, self.model, self._roads, self._X, u,  # type: ignore[arg-type]
                                             d, r, p, steps, c.rattle_space)  # fmt: skip
            y, cost, bump, liftoff = res.outputs, res.cost, res.bump_stop, res.tire_liftoff
            self._X, self._U = res.x_next, u
        info: dict[str, Any] = {"time": steps * c.dt, "cost": cost, "force": self._U.T.copy()}
        if applied is not None:
            info["force"], info["force_command"] = applied, info["force"]
        if damping is not None:
            info["damping"] = damping.T
        for name, row in zip(v.outputs, y, strict=True):
            info[name] = row
        info.update(road_height=r.T.copy(), road_velocity=p.T.copy(), bump_stop=bump,
                    tire_liftoff=liftoff)  # fmt: skip
        self._steps = steps + 1
        reward = -c.reward_scale * cost
        terminated = np.zeros(n, dtype=bool)
        if c.terminate_on_bump_stop:
            terminated |= bump
        if c.terminate_on_liftoff:
            terminated |= liftoff
        truncated = self._steps >= c.n_episode_steps
        if pending is not None:
            self._X[:, pending] = v.at_rest_on(self._height[0][:, pending])
            self._steps[pending] = 0
            self._sync = bool(np.all(self._steps == self._steps[0]))
            reward[pending] = 0.0
            terminated[pending] = truncated[pending] = False
        # The kernel's (n, B) rows are the (B, n) observation, F-ordered (no copy).
        obs = self._observe(self._all) if obs is None or pending is not None else obs.T
        done = np.flatnonzero(terminated | truncated)
        if done.size:
            if self.autoreset_mode is AutoresetMode.NEXT_STEP:
                self._pending = done
            else:
                self._same_step_reset(done, obs, info)
        return obs, reward, terminated, truncated, info

    def _randomised_step(self, u: FloatArray, d: FloatArray, r: FloatArray,
                         p: FloatArray) -> StepResult:  # fmt: skip
        """The numpy step of every vehicle on its own model (``param_ranges``)."""
        rattle = self._config.rattle_space
        parts = [vehicle_step(model, self._X[:, i : i + 1], u[:, i : i + 1], d[:, i : i + 1],
                              r[:, i : i + 1], p[:, i : i + 1], rattle)
                 for i, model in enumerate(self._models)]  # type: ignore[arg-type]  # fmt: skip
        return StepResult(
            x_next=np.concatenate([res.x_next for res in parts], axis=1),
            outputs=np.concatenate([res.outputs for res in parts], axis=1),
            cost=np.concatenate([res.cost for res in parts]),
            bump_stop=np.concatenate([res.bump_stop for res in parts]),
            tire_liftoff=np.concatenate([res.tire_liftoff for res in parts]),
        )

    def _common_step(self, actions: npt.ArrayLike) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """The step when every vehicle is at the same step k and none resets: one call of
        the compiled ``episode_step`` builds the info, rewards, flags and (state mode) the
        observations; the other modes observe here."""
        a = actions
        if not (
            isinstance(a, np.ndarray)
            and a.shape == self._action_shape
            and a.dtype in (np.float32, np.float64)
            and a.flags.c_contiguous
        ):
            # Lists, (n,) for one actuator, other dtypes, strided views; the compiled step
            # refuses non-finite actions itself.
            a = np.ascontiguousarray(self._check_actions(actions))
        k = int(self._steps[0])
        obs, reward, terminated, truncated, info, done = self._batch.episode_step(  # type: ignore[union-attr]
            a, k, self._X, self._U, self._disturbance[k], self._height[k], self._velocity[k],
            self._height[k + 1], self._state_obs,
        )  # fmt: skip
        self._steps += 1
        if obs is None:
            obs = self._observe(self._all)
        if done:
            ended = np.flatnonzero(terminated | truncated)
            if self.autoreset_mode is AutoresetMode.NEXT_STEP:
                self._pending = ended
            else:
                self._same_step_reset(ended, obs, info)
        return obs, reward, terminated, truncated, info

    def _same_step_reset(self, done: npt.NDArray[np.intp], obs: npt.NDArray[np.float32],
                         info: dict[str, Any]) -> None:  # fmt: skip
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[done] = True
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in done.tolist():
            final_obs[i] = obs[i].copy()
        final_info = {}
        for key in list(info):
            final_info[key], final_info[f"_{key}"] = np.array(info[key], copy=True), mask
        info.update(final_obs=final_obs, _final_obs=mask, final_info=final_info, _final_info=mask)
        self._start(done, None, None)
        obs[done] = self._observe(done)

    def _check_actions(self, actions: npt.ArrayLike) -> FloatArray:
        n, m = self.num_envs, self.vehicle.n_inputs
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise TypeError(
                f"actions must be a number array of shape ({n}, {m}), got {actions!r}"
            ) from e
        if a.shape == (n,) and m == 1:
            a = a[:, None]
        if a.shape != (n, m):
            raise ValueError(f"actions must have shape ({n}, {m}), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            raise ValueError(f"actions must be finite; vehicle(s) {bad[:8].tolist()} got NaN/inf")
        return a

    # ----- observations --------------------------------------------------------------------
    def _observe(self, cars: npt.NDArray[np.intp]) -> npt.NDArray[np.float32]:
        c = self._config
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
            heights = self._height[k][:, sel] if sync else self._height[steps, :, cars].T
        inputs = ObservationInputs(
            last_force=self._U[:, sel],
            heights=heights,
            preview=self._preview[steps, :, cars] if mode == "preview" else None,  # type: ignore[index]
            phases=self._phases[:, :, sel] if mode == "full" else self._phases[:, :0],
            time=steps * c.dt,
        )
        return observe(c, self._X[:, sel], inputs, self.np_random)


class QuarterCarFamilyVectorEnv(VehicleVectorEnv):
    """The quarter car on the family's vector env, with every option of the family.

    :class:`~gym_suspension.vector.QuarterCarVectorEnv` is the quarter car's own vector
    env (per-car parameters and episodes, three autoreset modes); this one takes the
    family's options it does not (``actuator="semi_active"`` or ``"lag"``, bump stops,
    unilateral tyre contact), as the other vehicles' vector envs do.
    """

    VEHICLE = "quarter"


class HalfCarVectorEnv(VehicleVectorEnv):
    VEHICLE = "half"


class FullCarVectorEnv(VehicleVectorEnv):
    VEHICLE = "full"


class TrackedVehicleVectorEnv(VehicleVectorEnv):
    VEHICLE = "tracked"


__all__ = ["FullCarVectorEnv", "HalfCarVectorEnv", "TrackedVehicleVectorEnv", "VehicleVectorEnv"]
