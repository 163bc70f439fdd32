"""Episodes of a policy on a seeded road of any vehicle: :func:`rollout`, :class:`Trajectory`.

One loop serves analytic baselines and trained agents alike: anything with
``predict(obs, state, episode_start, deterministic) -> (action, state)``. The road (and
any randomised parameter) depends only on the road seed, not on the observation mode, so
rollouts of different policies on the same seed are paired.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from baselines.policies import episode_optimum

FloatArray = npt.NDArray[np.float64]

STARTS = ("rest", "flat")
"""Episode starts: the env's (at rest on the road), or ``x0 = 0``."""


OptimumOf = Callable[[gym.Env], Any]
"""The clairvoyant optimum of a reset env's episode (an object with ``mean_cost`` and
``forces``): :func:`baselines.policies.episode_optimum` unless said otherwise."""


def optimum_summary(solution: Any) -> tuple[float, float]:
    """``(J*/T, peak force)`` of a clairvoyant optimum."""
    return float(solution.mean_cost), float(np.max(np.abs(solution.forces)))


@dataclass
class Trajectory:
    """One episode, step by step (SI units; each row describes the start of a step).

    ``states`` (T, n), ``outputs`` (T, p) in the order of ``output_names`` (the vehicle's
    outputs), ``force`` (T, m), ``road_height`` and ``road_velocity`` (T, q) under the
    contacts, ``cost`` and the flags (T,), and the episode's clairvoyant optimum (mean
    cost and peak force).
    """

    time: FloatArray
    states: FloatArray
    outputs: FloatArray
    output_names: tuple[str, ...]
    force: FloatArray
    road_height: FloatArray
    road_velocity: FloatArray
    cost: FloatArray
    bump_stop: npt.NDArray[np.bool_]
    tire_liftoff: npt.NDArray[np.bool_]
    optimal_mean_cost: float
    optimal_peak_force: float

    def output(self, name: str) -> FloatArray:
        """The output ``name`` (T,), e.g. ``"body_acc"`` of the quarter car."""
        if name not in self.output_names:
            raise KeyError(f"no output {name!r}; the outputs are {list(self.output_names)}")
        return self.outputs[:, self.output_names.index(name)]


def reset_on_road(env: gym.Env, road_seed: int, start: str = "rest") -> Any:
    """Reset an env on the road of ``road_seed`` with the episode start ``start``
    (:data:`STARTS`); returns the first observation."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    options: dict[str, Any] = {"road_seed": int(road_seed)}
    if start == "flat":
        options["x0"] = np.zeros(env.unwrapped.vehicle.n_states)
    obs, _ = env.reset(seed=int(road_seed), options=options)
    return obs


def rollout(
    env: gym.Env,
    policy: Any,
    road_seed: int,
    *,
    start: str = "rest",
    optimum: tuple[float, float] | None = None,
    optimum_of: OptimumOf = episode_optimum,
    deterministic: bool = True,
) -> Trajectory:
    """One episode of ``policy`` on the road of ``road_seed`` (parameters drawn with the same seed).

    ``optimum`` is the episode's ``(J*/T, peak force)`` if already known (it depends on
    the road and the start only); else ``optimum_of`` computes it here.
    """
    obs = reset_on_road(env, road_seed, start)
    u = env.unwrapped
    if optimum is None:
        optimum = optimum_summary(optimum_of(env))
    v, T = u.vehicle, u.n_episode_steps
    rows = {
        "states": np.empty((T, v.n_states)),
        "outputs": np.empty((T, v.n_outputs)),
        "force": np.empty((T, v.n_inputs)),
        "road_height": np.empty((T, v.n_contacts)),
        "road_velocity": np.empty((T, v.n_contacts)),
    }
    columns = {k: np.empty(T) for k in ("time", "cost")}
    flags = {k: np.zeros(T, dtype=bool) for k in ("bump_stop", "tire_liftoff")}
    steps = 0
    for k in range(T):
        rows["states"][k] = u.state
        action, _ = policy.predict(
            obs, state=None, episode_start=np.array([k == 0]), deterministic=deterministic
        )
        obs, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        rows["outputs"][k] = [info[name] for name in v.outputs]
        for key in ("force", "road_height", "road_velocity"):
            rows[key][k] = info[key]
        for key, column in {**columns, **flags}.items():
            column[k] = info[key]
        steps = k + 1
        if terminated or truncated:
            break
    cut = slice(0, steps)
    return Trajectory(
        **{key: value[cut] for key, value in {**rows, **columns, **flags}.items()},
        output_names=tuple(v.outputs),
        optimal_mean_cost=float(optimum[0]),
        optimal_peak_force=float(optimum[1]),
    )


__all__ = ["STARTS", "OptimumOf", "Trajectory", "optimum_summary", "reset_on_road", "rollout"]
