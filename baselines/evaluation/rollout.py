"""Episodes of a policy on a seeded road: the quarter car's and the family's rollouts.

One loop per path serves analytic baselines and trained agents alike: anything with
``predict(obs, state, episode_start, deterministic) -> (action, state)``. The road (and
any randomised parameter) depends only on the road seed, not on the observation mode, so
rollouts of different policies on the same seed are paired.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from baselines.policies import optimal_plan
from baselines.vehicle_policies import episode_optimum
from gym_suspension import ENV_ID
from gym_suspension.physics.quarter_dynamics import tire_force

FloatArray = npt.NDArray[np.float64]

STARTS = ("rest", "flat")
"""Episode starts of the family's rollouts: the env's (at rest on the road), or ``x0 = 0``."""


# ----- the quarter car's own rollouts ------------------------------------------------------
@dataclass
class Trajectory:
    """One episode, step by step (SI units; each row describes the start of a step)."""

    time: FloatArray
    states: FloatArray  # (T, 4) state at the start of each step
    body_acc: FloatArray
    force: FloatArray
    road_height: FloatArray
    road_velocity: FloatArray
    cost: FloatArray
    tire_force: FloatArray  # dynamic tyre force, dynamics.tire_force (N, positive unloading)
    bump_stop: npt.NDArray[np.bool_]
    tire_liftoff: npt.NDArray[np.bool_]
    optimal_mean_cost: float

    @property
    def susp_defl(self) -> FloatArray:
        return self.states[:, 0]

    @property
    def tire_defl(self) -> FloatArray:
        return self.states[:, 1]


def make_env(env_kwargs: Mapping[str, Any], obs_mode: str) -> gym.Env:
    """The registered env with ``env_kwargs`` and the given observation mode."""
    kwargs = dict(env_kwargs)
    kwargs["obs_mode"] = obs_mode
    return gym.make(ENV_ID, **kwargs)


def rollout(env: gym.Env, policy: Any, road_seed: int, *, deterministic: bool = True) -> Trajectory:
    """Run one episode on the road of ``road_seed`` (parameters drawn with the same seed)."""
    obs, _ = env.reset(seed=road_seed, options={"road_seed": road_seed})
    unwrapped = env.unwrapped
    T = unwrapped.n_episode_steps
    optimum = optimal_plan(env).mean_cost
    states = np.empty((T, 4))
    columns = {k: np.empty(T) for k in ("time", "body_acc", "force", "road_height")}
    columns.update({k: np.empty(T) for k in ("road_velocity", "cost")})
    flags = {k: np.zeros(T, dtype=bool) for k in ("bump_stop", "tire_liftoff")}
    episode_start = True
    steps = 0
    for k in range(T):
        states[k] = unwrapped.state
        action, _ = policy.predict(
            obs, state=None, episode_start=np.array([episode_start]), deterministic=deterministic
        )
        episode_start = False
        obs, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        for key, column in columns.items():
            column[k] = info[key]
        flags["bump_stop"][k] = info["bump_stop"]
        flags["tire_liftoff"][k] = info["tire_liftoff"]
        steps = k + 1
        if terminated or truncated:
            break
    cut = slice(0, steps)
    # The env's own tyre force (its lift-off rule: above the static load), not a copy.
    tyre = tire_force(states[cut].T, columns["road_velocity"][cut], unwrapped.episode_params)
    return Trajectory(
        time=columns["time"][cut],
        states=states[cut],
        body_acc=columns["body_acc"][cut],
        force=columns["force"][cut],
        road_height=columns["road_height"][cut],
        road_velocity=columns["road_velocity"][cut],
        cost=columns["cost"][cut],
        tire_force=np.asarray(tyre, dtype=float),
        bump_stop=flags["bump_stop"][cut],
        tire_liftoff=flags["tire_liftoff"][cut],
        optimal_mean_cost=float(optimum),
    )


# ----- the family's rollouts ---------------------------------------------------------------
@dataclass
class VehicleTrajectory:
    """One episode (each row the start of a step, SI units).

    ``outputs`` (T, p) in the vehicle's output order, ``force`` (T, m), ``cost`` (T,),
    flags (T,), and the episode's clairvoyant optimum (mean cost and peak force).
    """

    time: FloatArray
    outputs: FloatArray
    force: FloatArray
    cost: FloatArray
    bump_stop: npt.NDArray[np.bool_]
    tire_liftoff: npt.NDArray[np.bool_]
    optimal_mean_cost: float
    optimal_peak_force: float


def reset_on_road(env: gym.Env, road_seed: int, start: str = "rest") -> Any:
    """Reset a family env on the road of ``road_seed`` with the episode start ``start``
    (:data:`STARTS`); returns the first observation."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    options: dict[str, Any] = {"road_seed": int(road_seed)}
    if start == "flat":
        options["x0"] = np.zeros(env.unwrapped.vehicle.n_states)
    obs, _ = env.reset(seed=int(road_seed), options=options)
    return obs


def vehicle_rollout(
    env: gym.Env,
    policy: Any,
    road_seed: int,
    *,
    start: str = "rest",
    optimum: tuple[float, float] | None = None,
) -> VehicleTrajectory:
    """One episode of ``policy`` on the road of ``road_seed``.

    ``optimum`` is the episode's ``(J*/T, peak force)`` if already known (it depends on
    the road and the start only); else it is computed here.
    """
    obs = reset_on_road(env, road_seed, start)
    u = env.unwrapped
    if optimum is None:
        solution = episode_optimum(env)
        optimum = (solution.mean_cost, float(np.max(np.abs(solution.forces))))
    v, T = u.vehicle, u.n_episode_steps
    outputs = np.empty((T, v.n_outputs))
    force = np.empty((T, v.n_inputs))
    cost = np.empty(T)
    bump = np.zeros(T, dtype=bool)
    lift = np.zeros(T, dtype=bool)
    steps = 0
    for k in range(T):
        action, _ = policy.predict(obs, state=None, episode_start=np.array([k == 0]))
        obs, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        outputs[k] = [info[name] for name in v.outputs]
        force[k] = info["force"]
        cost[k] = info["cost"]
        bump[k], lift[k] = info["bump_stop"], info["tire_liftoff"]
        steps = k + 1
        if terminated or truncated:
            break
    cut = slice(0, steps)
    return VehicleTrajectory(
        time=u.config.dt * np.arange(steps),
        outputs=outputs[cut],
        force=force[cut],
        cost=cost[cut],
        bump_stop=bump[cut],
        tire_liftoff=lift[cut],
        optimal_mean_cost=float(optimum[0]),
        optimal_peak_force=float(optimum[1]),
    )


__all__ = [
    "STARTS",
    "Trajectory",
    "VehicleTrajectory",
    "make_env",
    "reset_on_road",
    "rollout",
    "vehicle_rollout",
]
