"""Paired rollouts of policies on seeded roads, and the per-episode metrics.

One loop serves analytic baselines and SB3 agents alike: anything with
``predict(obs, state, episode_start, deterministic) -> (action, state)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from baselines.policies import optimal_plan
from gym_suspension import ENV_ID, comfort
from gym_suspension.physics.quarter_dynamics import tire_force

FloatArray = npt.NDArray[np.float64]

METRICS = (
    "mean_cost",
    "optimality_ratio",
    "rms_body_acc",
    "wk_rms_body_acc",
    "vdv",
    "rms_susp_defl",
    "max_susp_defl",
    "rms_tire_defl",
    "rms_tire_load_ratio",
    "rms_force",
    "max_force",
    "bump_stop_steps",
    "liftoff_steps",
)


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
    """Run one episode on the road of ``road_seed`` (parameters drawn with the same seed).

    The road and any randomised parameters depend only on ``road_seed``, not on the
    observation mode, so rollouts of different policies on the same seed are paired.
    """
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


def episode_metrics(traj: Trajectory, env: gym.Env) -> dict[str, float]:
    """The metrics of :data:`METRICS` for one episode."""
    unwrapped = env.unwrapped
    dt = unwrapped.dt
    p = unwrapped.episode_params
    mean_cost = float(np.mean(traj.cost))
    acc = traj.body_acc
    return {
        "mean_cost": mean_cost,
        "optimality_ratio": mean_cost / traj.optimal_mean_cost,
        "rms_body_acc": float(comfort.rms(acc)),
        "wk_rms_body_acc": float(comfort.weighted_rms(acc, dt)),
        "vdv": float(comfort.vdv(acc, dt)),
        "rms_susp_defl": float(comfort.rms(traj.susp_defl)),
        "max_susp_defl": float(np.max(np.abs(traj.susp_defl))),
        "rms_tire_defl": float(comfort.rms(traj.tire_defl)),
        "rms_tire_load_ratio": float(comfort.rms(traj.tire_force / p.static_tire_load)),
        "rms_force": float(comfort.rms(traj.force)),
        "max_force": float(np.max(np.abs(traj.force))),
        "bump_stop_steps": float(np.sum(traj.bump_stop)),
        # The env's info["tire_liftoff"] flags, i.e. tire_force > static load.
        "liftoff_steps": float(np.sum(traj.tire_liftoff)),
    }


def summarize(per_episode: Sequence[Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """Mean, standard deviation, min and max over episodes of every metric."""
    out: dict[str, dict[str, float]] = {}
    for name in METRICS:
        values = np.array([ep[name] for ep in per_episode], dtype=float)
        out[name] = {
            "mean": float(np.mean(values)),
            "std": float(np.std(values, ddof=1)) if values.size > 1 else 0.0,
            "min": float(np.min(values)),
            "max": float(np.max(values)),
        }
    return out


PolicyFactory = Callable[[gym.Env], Any]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller to evaluate: the observation mode it needs and how to build it."""

    obs_mode: str
    build: PolicyFactory
    label: str = ""


def evaluate_controllers(
    controllers: Mapping[str, ControllerSpec],
    env_kwargs: Mapping[str, Any],
    road_seeds: Sequence[int],
    *,
    progress: bool = True,
    keep_trajectories: bool = False,
) -> tuple[dict[str, list[dict[str, float]]], dict[str, list[Trajectory]]]:
    """Run every controller on every road seed (paired); metrics per episode.

    Returns ``(metrics, trajectories)``: ``metrics[name]`` is a list with one dict per
    seed, ``trajectories[name]`` the rollouts when ``keep_trajectories``.
    """
    if not controllers:
        raise ValueError("controllers must name at least one controller")
    if len(road_seeds) == 0:
        raise ValueError("road_seeds must hold at least one seed")
    bar = Progress(len(controllers) * len(road_seeds), progress)
    metrics: dict[str, list[dict[str, float]]] = {}
    trajectories: dict[str, list[Trajectory]] = {}
    for name, spec in controllers.items():
        env = make_env(env_kwargs, spec.obs_mode)
        policy = spec.build(env)
        metrics[name] = []
        trajectories[name] = []
        for seed in road_seeds:
            traj = rollout(env, policy, int(seed))
            metrics[name].append(episode_metrics(traj, env))
            if keep_trajectories:
                trajectories[name].append(traj)
            bar.update(1, name)
        env.close()
    bar.close()
    return metrics, trajectories


class Progress:
    """A tqdm bar when tqdm is installed and wanted, else a quiet counter."""

    def __init__(self, total: int, enabled: bool) -> None:
        self._bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, desc="episodes", unit="ep")
            except ImportError:
                self._bar = None

    def update(self, n: int, name: str) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(name)
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
