"""The vector env's step: every vehicle's step k, the info, the autoresets.

:class:`VectorStep` is the step side of
:class:`~gym_suspension.envs.vector.VehicleVectorEnv` (which holds the episodes, the
road tables and the observations). Two paths give the same numbers: the common step, one
call of the compiled ``BatchStep.episode_step`` when every vehicle is at the same step and
none resets (the fast path of shared parameters), and the general step for the rest
(vehicles out of sync, a next-step autoreset, semi-active dampers, nonlinear contacts,
per-vehicle models, no compiled extension).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.physics.piecewise import piecewise_vehicle_step
from gym_suspension.physics.step import StepResult, vehicle_step
from gym_suspension.vehicles.semi_active import semi_active_forces

FloatArray = npt.NDArray[np.float64]
StepReturn = tuple[Any, Any, Any, Any, dict[str, Any]]


class VectorStep:
    """The step of the vector env (a mixin: the env provides the episodes' attributes)."""

    # Provided by the env (see VehicleVectorEnv._init_episodes).
    _config: VehicleConfig
    _X: FloatArray
    _U: FloatArray
    _steps: npt.NDArray[np.int64]
    _tables: Any
    _pending: npt.NDArray[np.intp] | None
    _done: npt.NDArray[np.bool_]
    _done_any: bool
    _obs: npt.NDArray[np.float32] | None
    _all: npt.NDArray[np.intp]
    _sync: bool
    _models: list[Any] | None
    _roads: list[Any]
    _batch: Any
    num_envs: int
    autoreset_mode: AutoresetMode
    vehicle: Any
    vehicle_model: Any

    def _init_step(self, config: VehicleConfig, n: int) -> None:
        self._max_forces = config.max_forces[:, None]
        self._damper = config.damper  # semi-active dampers, or None
        self._state_obs = config.obs_mode == "state"
        # Bound once: the configuration's property computes it at each call.
        self._road_obs = config.road_in_state_obs
        self._action_shape = (n, self.vehicle.n_inputs)

    def step(self, actions: npt.ArrayLike) -> StepReturn:
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._done_any:
            raise ValueError(
                "autoreset_mode=DISABLED: cars "
                f"{np.flatnonzero(self._done)[:8].tolist()} are done; reset them with "
                "reset(options={'reset_mask': mask}) before stepping"
            )
        fast = self._batch is not None and self._damper is None
        if fast and self._sync and self._pending is None:
            return self._common_step(actions)
        return self._general_step(actions)

    def _common_step(self, actions: npt.ArrayLike) -> StepReturn:
        """The step when every vehicle is at the same step k and none resets: one call of
        the compiled ``episode_step`` builds the info, rewards, flags and (state mode) the
        observations; the other modes observe here."""
        a = actions
        if not (
            isinstance(a, np.ndarray)
            and a.shape == self._action_shape
            and a.dtype.char in "fd"
            and a.flags.c_contiguous
        ):
            # Lists, (n,) for one actuator, other dtypes, strided views; the compiled step
            # refuses non-finite actions itself.
            a = np.ascontiguousarray(self._check_actions(actions))
        k = int(self._steps[0])
        d, r, p = self._tables.rows(k)
        # Row k + 1: the road heights of the state observation after the step.
        r_next = self._tables.heights(k + 1) if self._road_obs else r
        obs, reward, terminated, truncated, info, done = self._batch.episode_step(
            a, k, self._X, self._U, d, r, p, r_next, self._state_obs
        )
        self._steps += 1
        if obs is None:
            obs = self._observe(self._all)
        if done:
            self._end_episodes(np.flatnonzero(terminated | truncated), obs, info)
        self._obs = obs
        return obs, reward, terminated, truncated, info

    def _general_step(self, actions: npt.ArrayLike) -> StepReturn:
        """Every other step: per-vehicle step indices, resets, the numpy steps."""
        c, v = self._config, self.vehicle
        a = self._check_actions(actions)
        pending = self._pending
        if pending is not None:
            self._start(pending, None, None)
            self._pending = None
        steps = self._steps
        if bool(np.all(steps == steps[0])):
            d, r, p = self._tables.rows(int(steps[0]))
        else:
            d, r, p = self._tables.gather(steps, self._all)
        damping = None
        if self._damper is not None:  # the action sets c; the force, from the state, is held
            damping, force = semi_active_forces(self._damper, a.T, self._X)
            a = (force / self._max_forces).T
        if pending is not None:
            a = a.copy()
            a[pending] = 0.0  # a car that resets only reports its new start state
        # Actuator lag: info's force is the force states at the start of the step.
        applied = self._X[-v.n_inputs :].T.copy() if c.actuator == "lag" else None
        y, cost, bump, liftoff, obs = self._physics(a, d, r, p, steps)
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
        reward, terminated, truncated = self._outcome(cost, bump, liftoff)
        if pending is not None:  # the step only reported the reset cars' start state
            self._X[:, pending] = v.at_rest_on(self._tables.height[0][:, pending])
            self._steps[pending] = 0
            self._sync = bool(np.all(self._steps == self._steps[0]))
            reward[pending] = 0.0
            terminated[pending] = truncated[pending] = False
        # The kernel's (n, B) rows are the (B, n) observation, F-ordered (no copy).
        obs = self._observe(self._all) if obs is None or pending is not None else obs.T
        done = np.flatnonzero(terminated | truncated)
        if done.size:
            self._end_episodes(done, obs, info)
        self._obs = obs
        return obs, reward, terminated, truncated, info

    def _physics(self, a: FloatArray, d: FloatArray, r: FloatArray, p: FloatArray,
                 steps: npt.NDArray[np.int64]) -> tuple[Any, Any, Any, Any, Any]:  # fmt: skip
        """``(y, cost, bump, liftoff, obs rows or None)`` of one step; updates X and U."""
        c, v, n = self._config, self.vehicle, self.num_envs
        if self._batch is not None:
            y, cost = np.empty((v.n_outputs, n)), np.empty(n)
            flags = np.empty((2, n), dtype=bool)
            obs = None
            if self._state_obs and not self._road_obs:
                obs = np.empty((v.n_states, n), dtype=np.float32)
            contiguous = np.ascontiguousarray
            self._batch(contiguous(a), self._X, self._U, contiguous(d), contiguous(r),
                        contiguous(p), y, cost, flags, obs)  # fmt: skip
            return y, cost, flags[0], flags[1], obs
        u = np.clip(a.T, -1.0, 1.0) * self._max_forces
        if self._models is not None:
            res = self._randomised_step(u, d, r, p)
        elif c.piecewise is None:
            res = vehicle_step(self.vehicle_model, self._X, u, d, r, p, c.rattle_space)
        else:
            res = piecewise_vehicle_step(c.piecewise, self.vehicle_model, self._roads, self._X,
                                         u, d, r, p, steps, c.rattle_space)  # fmt: skip
        self._X, self._U = res.x_next, u
        return res.outputs, res.cost, res.bump_stop, res.tire_liftoff, None

    def _outcome(self, cost: FloatArray, bump: Any, liftoff: Any) -> tuple[Any, Any, Any]:
        """``(reward, terminated, truncated)`` of the step that led to ``self._steps``."""
        c = self._config
        reward = -c.reward_scale * cost
        terminated = np.zeros(self.num_envs, dtype=bool)
        if c.terminate_on_bump_stop:
            terminated |= bump
        if c.terminate_on_liftoff:
            terminated |= liftoff
        return reward, terminated, self._steps >= c.n_episode_steps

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

    def _end_episodes(self, ended: npt.NDArray[np.intp], obs: npt.NDArray[np.float32],
                      info: dict[str, Any]) -> None:  # fmt: skip
        """The autoreset of the vehicles whose episode ``ended`` at this step."""
        mode = self.autoreset_mode
        if mode is AutoresetMode.NEXT_STEP:
            self._pending = ended
        elif mode is AutoresetMode.DISABLED:
            self._done[ended] = True
            self._done_any = True
        else:
            self._same_step_reset(ended, obs, info)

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

    # Provided by the env.
    def _start(self, cars: Any, x0: Any, roads: Any) -> None:
        raise NotImplementedError

    def _observe(self, cars: npt.NDArray[np.intp]) -> npt.NDArray[np.float32]:
        raise NotImplementedError
