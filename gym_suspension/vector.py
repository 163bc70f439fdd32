"""QuarterCarVectorEnv: many quarter cars on independent roads, stepped by the family's step.

The physics is the vehicle family's, as in the single env: the compiled step
(``_vehicle_kernel.c``'s ``BatchStep``, the same loops as the single env's ``ScalarStep``)
or, without it and under domain randomisation, the numpy reference step
:func:`gym_suspension.vehicles.step.vehicle_step`; the road inputs are
:func:`~gym_suspension.vehicles.discrete.vehicle_inputs` and the observations
:func:`gym_suspension.vehicle_observations.observe`. This module keeps the episodes of many
cars: per-car roads, parameters and step indices, the three autoreset modes and
``reset_mask``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gym_suspension.checks import (
    INFO_KEYS,
    add_final_step,
    check_actions,
    check_road_seed,
    check_vector_args,
    parse_reset_options,
)
from gym_suspension.env import check_road, random_road
from gym_suspension.params import QuarterCarParams
from gym_suspension.road import RoadProfile
from gym_suspension.vector_cars import Cars, RoadTables, aligned_copy
from gym_suspension.vehicle_config import VehicleConfig, make_vehicle_config
from gym_suspension.vehicle_env import expose_configuration
from gym_suspension.vehicle_kernel import aligned_zeros, compiled, kernel_constants
from gym_suspension.vehicle_observations import ObservationInputs, observation_space, observe
from gym_suspension.vehicles.discrete import VehicleModel
from gym_suspension.vehicles.step import vehicle_step

FloatArray = npt.NDArray[np.float64]


@expose_configuration  # the configuration fields read-only, as on the single env
class QuarterCarVectorEnv(VectorEnv):
    """``num_envs`` independent quarter cars, the batched twin of :class:`QuarterCarEnv`.

    Takes the single env's keyword arguments. Car i behaves exactly like a single env
    driven over car i's road (to rounding; ``road_height`` and ``road_velocity`` are stored
    as float32). Each car draws its road at reset from ``self.np_random``, car after car
    (parameters first when ``param_ranges`` is set, then the phases), so a one-car vector
    env reproduces the single env of the same seed.

    Parameters
    ----------
    num_envs : int
        Number of cars.
    render_mode : None
        The vector env does not render; use the single env.
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default: the step after a done returns the reset observation with
        reward 0), ``SAME_STEP`` (the done step returns the reset observation and puts the
        final one in ``info["final_obs"]``) or ``DISABLED`` (reset with ``reset_mask``).
    **kwargs
        The single env's keyword arguments (``actuator="semi_active"`` excepted).

    Notes
    -----
    Observations are (num_envs, dim) float32; in state mode they are the transpose of a
    (n, num_envs) array (Fortran ordered, as CartPoleVectorEnv's), which saves a copy.
    ``info`` is a dict of fresh (num_envs,) arrays with the single env's keys, describing
    the start of the step. On a next-step autoreset the reset cars' entries describe their
    new start state with no force (cost 0). ``reset(options=...)`` takes ``x0`` ((n,) or
    (num_envs, n)), ``road`` (a RoadProfile, or one or None per car), ``road_seed`` (an
    int, or one int or None per car) and ``reset_mask`` (bool (num_envs,): reset only
    those cars). The env pickles and deep-copies (the copy resumes bit for bit); the
    compiled step is rebuilt from the configuration.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        n, mode = check_vector_args(num_envs, render_mode, autoreset_mode)
        config = make_vehicle_config(kwargs, "QuarterCarVectorEnv.__init__", "quarter")
        unsupported = []
        if config.actuator == "semi_active":
            unsupported.append("actuator='semi_active'")
        if config.bump_stops:
            unsupported.append("bump_stops=True")
        if config.tire_contact != "bilateral":
            unsupported.append(f"tire_contact={config.tire_contact!r}")
        if unsupported:
            raise ValueError(
                f"QuarterCarVectorEnv does not take {', '.join(unsupported)}; use "
                "gym_suspension.vehicle_vector.QuarterCarFamilyVectorEnv (the family's vector "
                "env of the quarter car), which does"
            )
        self._config = config
        self.num_envs = n
        self.render_mode = None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.vehicle = config.description
        self.model = config.model  # v1's DiscreteModel of the nominal parameters
        self.vehicle_model = config.vehicle_model  # the family's, what the step runs on
        self.single_observation_space = observation_space(config)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        states = self.vehicle.n_states
        self._params: list[Any] = [config.params] * n
        # One model per car under domain randomisation, stepped by the numpy step.
        self._models: list[VehicleModel] | None = None
        if config.param_ranges:
            self._models = [self.vehicle_model] * n
        self._tables: RoadTables | None = None
        self._X = aligned_zeros((states, n))  # the state (aligned for the compiled step)
        self._U = aligned_zeros((1, n))  # the forces of the last step (N)
        self._phases = np.zeros((config.n_harmonics, n))
        self._k: int | None = 0  # common step index while the cars are in sync
        self._steps = np.zeros(n, dtype=np.int64)  # per-car step index otherwise
        self._pending: npt.NDArray[np.intp] | None = None
        self._done = np.zeros(n, dtype=bool)
        self._done_any = False  # some car is done and waits for reset_mask (DISABLED)
        self._obs: npt.NDArray[np.float32] | None = None
        self._all = np.arange(n)
        self._state_obs = config.obs_mode == "state"
        stops = (config.terminate_on_bump_stop, config.terminate_on_liftoff)
        self._stops = stops if any(stops) else ()
        # Bound once: a property or a Python float costs a conversion at every step.
        self._dt, self._T = config.dt, config.n_episode_steps
        self._neg_scale = np.float64(-config.reward_scale)
        self._batch = self._compiled_step()

    def _compiled_step(self) -> Any:
        """The compiled step, or None: not built, or per-car models (the numpy step)."""
        if compiled is None or self._models is not None:
            return None
        return compiled.BatchStep(kernel_constants(self.vehicle_model, self._config))

    # ----- pickling ------------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_batch"] = None  # an extension object: rebuilt from the configuration
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        # Unpickled arrays lose the cache-line alignment the compiled step is fastest on.
        self._X, self._U = aligned_copy(self._X), aligned_copy(self._U)
        self._batch = self._compiled_step()

    # ----- read-only views ---------------------------------------------------------------------
    @property
    def config(self) -> VehicleConfig:
        """The validated configuration (all keyword arguments, resolved)."""
        return self._config

    @property
    def passive_rms(self) -> FloatArray:
        """RMS of ``[x1, x2, x3, x4, body_acc]`` of the passive car: the observation units."""
        return self._config.passive_rms.copy()

    @property
    def n_episode_steps(self) -> int:
        return self._config.n_episode_steps

    def cost_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Q, N, R)`` of the stage cost of the nominal parameters (u in N)."""
        m = self.model
        return m.Q.copy(), m.N.copy(), m.R.copy()

    @property
    def state(self) -> FloatArray:
        """(num_envs, n) SI state of every car (a copy)."""
        return self._X.T.copy()

    @property
    def step_index(self) -> npt.NDArray[np.int64]:
        """(num_envs,) index k of each car's next step."""
        return np.full(self.num_envs, self._k) if self._k is not None else self._steps.copy()

    @property
    def time(self) -> FloatArray:
        return self.step_index * self._config.dt

    @property
    def last_force(self) -> FloatArray:
        """(num_envs,) force of each car's last step (N); 0 after a reset."""
        return self._U[0].copy()

    @property
    def phases(self) -> FloatArray:
        """(h, num_envs) road phases of the current episodes."""
        return self._phases.copy()

    @property
    def episode_params(self) -> list[QuarterCarParams]:
        return list(self._params)

    def road(self, car: int) -> RoadProfile:
        """Car ``car``'s current road as a :class:`RoadProfile`."""
        c = self._config
        return RoadProfile(c.frequencies, c.amplitudes, self._phases[:, car], c.road_standard,
                           c.road_class, c.speed, c.road_length)  # fmt: skip

    def road_from_seed(self, road_seed: int) -> RoadProfile:
        """The road that ``reset(options={"road_seed": road_seed})`` gives a car."""
        return random_road(self._config, np.random.default_rng(check_road_seed(road_seed)))

    def _check_road(self, road: Any) -> RoadProfile:
        return check_road(self._config, road)

    def _require_reset(self) -> None:
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step() or reading the state")

    # ----- reset --------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        n_states = self.vehicle.n_states
        x0, roads, mask = parse_reset_options(
            options, self.num_envs, self._check_road, self.road_from_seed, n_states
        )
        if mask is None:
            self._start_cars(None, x0, roads)
            obs = self._observe(None)
        else:
            self._require_reset()
            cars = np.flatnonzero(mask)
            self._start_cars(cars, x0[cars] if x0.ndim == 2 else x0, [roads[i] for i in cars])
            obs = self._obs.copy()  # type: ignore[union-attr]
            obs[cars] = self._observe(cars)
        self._obs = obs
        return obs, {}

    def _start_cars(self, cars: npt.NDArray[np.intp] | None, x0: FloatArray,
                    roads: list[Any]) -> None:  # fmt: skip
        """Draw new episodes for ``cars`` (None: all) and put them at ``x0``, step 0."""
        config, rng, n = self._config, self.np_random, self.num_envs
        count = n if cars is None else cars.size
        sel: Cars = slice(0, n) if cars is None else cars
        h = config.n_harmonics
        models = None
        if config.param_ranges is None and all(r is None for r in roads):
            # Row i of one draw is what car i would draw alone: the same stream in order.
            phases = rng.uniform(0.0, 2.0 * math.pi, size=(count, h)).T
        else:
            phases = np.empty((h, count))
            models = []
            for j, road in enumerate(roads):
                params = config.draw_params(rng)  # the single env's order: parameters first
                models.append(config.vehicle_model_of(params))
                phases[:, j] = rng.uniform(0.0, 2.0 * math.pi, size=h) if road is None else road
            if self._models is None:  # shared parameters, given roads
                models = None
            else:
                index = range(n)[sel] if isinstance(sel, slice) else sel.tolist()
                for i, model in zip(index, models, strict=True):
                    self._models[i] = model
                    self._params[i] = model.vehicle.params
        phases = np.ascontiguousarray(phases)
        if self._tables is None:
            self._tables = RoadTables(config, n)
        self._tables.fill(sel, phases, models)
        self._phases[:, sel] = phases
        self._X[:, sel] = x0.T if x0.ndim == 2 else x0[:, None]
        self._U[:, sel] = 0.0
        self._done[sel] = False
        self._done_any = bool(self._done.any())
        self._restart_steps(cars)
        if cars is None:
            self._pending = None
        elif self._pending is not None:
            rest = np.setdiff1d(self._pending, cars)
            self._pending = rest if rest.size else None

    def _restart_steps(self, cars: npt.NDArray[np.intp] | None) -> None:
        """Put ``cars`` (None: all) at step 0 of their episodes.

        The cars share one index ``_k`` while they are in sync and keep per-car indices
        ``_steps`` otherwise: a restart of some cars leaves the common index for per-car
        ones, and a restart that brings every car to the same step returns to it.
        """
        if cars is None:
            self._k = 0
            return
        if self._k is not None:
            self._steps = np.full(self.num_envs, self._k, dtype=np.int64)
        self._steps[cars] = 0
        self._k = int(self._steps[0]) if np.all(self._steps == self._steps[0]) else None

    # ----- step ---------------------------------------------------------------------------------
    def step(self, actions: npt.ArrayLike) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        a = check_actions(actions, self.num_envs)
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._done_any:
            self._refuse_done_cars()
        n, tables, dt, T = self.num_envs, self._tables, self._dt, self._T
        pend = self._pending
        if pend is not None:
            every = pend.size == n
            self._start_cars(None if every else pend, np.zeros(self.vehicle.n_states),
                             [None] * pend.size)  # fmt: skip
            a = a.copy()
            a[pend] = 0.0  # a resetting car only reports its new start state
        k = self._k
        if k is not None:
            d, h, v = tables.disturbance[k], tables.height[k], tables.velocity[k]  # type: ignore[union-attr]
            time = np.empty(n)
            time.fill(k * dt)
        else:
            steps, cars = self._steps, self._all
            d = np.ascontiguousarray(tables.disturbance[steps, :, cars].T)  # type: ignore[union-attr]
            h, v = tables.height[steps, cars], tables.velocity[steps, cars]  # type: ignore[union-attr]
            time = steps * dt
        height, velocity = h.astype(np.float64), v.astype(np.float64)
        # Actuator lag: info's force is the force state at the start of the step.
        applied = self._X[-1].copy() if self._config.actuator == "lag" else None
        obs = None
        if self._batch is not None:
            y, cost = np.empty((3, n)), np.empty(n)
            flags = np.empty((2, n), dtype=bool)
            if self._state_obs:
                obs = np.empty(self._X.shape, dtype=np.float32)
            if a.dtype.char not in "fd" or not a.flags.c_contiguous:
                a = np.ascontiguousarray(a, dtype=np.float64)
            self._batch(a, self._X, self._U, d, height, velocity, y, cost, flags, obs)
            bump, liftoff = flags[0], flags[1]
        else:
            y, cost, bump, liftoff = self._numpy_step(a, d, height, velocity)
        info = {"time": time, "body_acc": y[0], "susp_defl": y[1], "tire_defl": y[2],
                "force": self._U[0].copy(), "road_height": height, "road_velocity": velocity,
                "cost": cost, "bump_stop": bump, "tire_liftoff": liftoff}  # fmt: skip
        if applied is not None:
            info["force_command"], info["force"] = info["force"], applied
        reward = cost * self._neg_scale
        if k is not None:
            self._k = k = k + 1
            truncated = np.ones(n, dtype=bool) if k >= T else np.zeros(n, dtype=bool)
        else:
            steps += 1
            truncated = steps >= T
        terminated = np.zeros(n, dtype=bool)
        if self._stops:
            if self._stops[0]:
                terminated |= bump
            if self._stops[1]:
                terminated |= liftoff
        if pend is not None:
            # The step only reported the reset cars' start state: back to step 0. Their
            # restart above may have put every car in sync, so the step advanced the common
            # index, which the reset cars must leave.
            self._X[:, pend] = 0.0
            self._restart_steps(None if every else pend)
            reward[pend] = 0.0
            terminated[pend] = truncated[pend] = False
        # The kernel's (n, B) rows are the (B, n) observation, F-ordered (no copy).
        obs = self._observe(None) if obs is None or pend is not None else obs.T
        if self._k is None or self._stops:
            done = terminated | truncated
            if done.any():
                self._end_episodes(np.flatnonzero(done), obs, info)
        elif self._k >= T:  # in sync, no termination: all end together
            self._end_episodes(self._all, obs, info)
        self._obs = obs
        return obs, reward, terminated, truncated, info

    def _numpy_step(self, a: npt.NDArray[Any], d: FloatArray, r: FloatArray,
                    p: FloatArray) -> tuple[FloatArray, FloatArray, Any, Any]:  # fmt: skip
        """The numpy reference step of every car: one model, or each car's own."""
        config = self._config
        u = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)[None] * config.max_forces[:, None]
        r, p = r[None], p[None]
        if self._models is None:
            res = vehicle_step(self.vehicle_model, self._X, u, d, r, p, config.rattle_space)
            y, cost, bump, liftoff = res.outputs, res.cost, res.bump_stop, res.tire_liftoff
            self._X[:] = res.x_next
        else:
            parts = [vehicle_step(model, self._X[:, i : i + 1], u[:, i : i + 1], d[:, i : i + 1],
                                  r[:, i : i + 1], p[:, i : i + 1], config.rattle_space)
                     for i, model in enumerate(self._models)]  # fmt: skip
            y = np.concatenate([res.outputs for res in parts], axis=1)
            cost = np.concatenate([res.cost for res in parts])
            bump = np.concatenate([res.bump_stop for res in parts])
            liftoff = np.concatenate([res.tire_liftoff for res in parts])
            self._X[:] = np.concatenate([res.x_next for res in parts], axis=1)
        self._U[:] = u
        return y, cost, bump, liftoff

    def _refuse_done_cars(self) -> None:
        raise ValueError(
            "autoreset_mode=DISABLED: cars "
            f"{np.flatnonzero(self._done)[:8].tolist()} are done; reset them with "
            "reset(options={'reset_mask': mask}) before stepping"
        )

    def _end_episodes(
        self, ended: npt.NDArray[np.intp], obs: npt.NDArray[np.float32], info: dict[str, Any]
    ) -> None:
        mode = self.autoreset_mode
        if mode is AutoresetMode.NEXT_STEP:
            self._pending = ended
        elif mode is AutoresetMode.DISABLED:
            self._done[ended] = True
            self._done_any = True
        else:
            add_final_step(info, obs, ended)
            every = ended.size == self.num_envs
            self._start_cars(None if every else ended, np.zeros(self.vehicle.n_states),
                             [None] * ended.size)  # fmt: skip
            obs[ended] = self._observe(None if every else ended)

    # ----- observations -------------------------------------------------------------------------
    def _observe(self, cars: npt.NDArray[np.intp] | None) -> npt.NDArray[np.float32]:
        """Observation of ``cars`` (None: all) from the current state, as the single env's."""
        config, tables = self._config, self._tables
        sel: Any = slice(None) if cars is None else cars
        mode = config.obs_mode
        count = self.num_envs if cars is None else cars.size
        preview = None
        if mode == "preview":
            if self._k is not None:
                preview = tables.preview[self._k][:, sel].T  # type: ignore[union-attr,index]
            else:
                preview = tables.preview[self._steps[sel], :, self._all[sel]]  # type: ignore[union-attr,index]
        steps = np.full(count, self._k) if self._k is not None else self._steps[sel]
        inputs = ObservationInputs(
            last_force=self._U[:, sel],
            heights=np.empty((0, count)),  # the quarter car's state holds no road height
            preview=preview,
            phases=self._phases[None, :, sel] if mode == "full" else self._phases[None, :0],
            time=steps * config.dt,
        )
        obs = observe(config, self._X[:, sel], inputs, self.np_random)
        # State observations stay F-ordered (the transpose of the state); the longer rows
        # of the other modes are C-ordered, one car's observation contiguous.
        return obs if mode == "state" else np.ascontiguousarray(obs)

    def close_extras(self, **kwargs: Any) -> None:
        if self._tables is not None:
            self._tables.close()
        self._tables = None


__all__ = ["INFO_KEYS", "QuarterCarVectorEnv"]
