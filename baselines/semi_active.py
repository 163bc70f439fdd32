"""Semi-active damper laws as SB3-style policies, and the references they are measured by.

For an env with ``actuator="semi_active"`` (:mod:`gym_suspension.vehicles.semi_active`):
each law picks a damping ``c_i`` per station from the state it observes and returns the
action of that ``c`` (:func:`~gym_suspension.vehicles.semi_active.action_of_damping`:
under ``damper_command="force"`` the demand of the force ``-c_i v_i``, which the damper
realises with the same ``c_i``, so every law costs the same under either command).
Most are written as the force they want; the damper realises the dissipative force
closest to it, ``c = clip(-f_wanted / v, c_min, c_max)``
(:func:`baselines.semi_active_best.closest_damping`), ``v`` the relative velocity across
the station (body point minus wheel) and ``v_b`` the body point's velocity:

| policy                     | name                     | wanted force or damping                  |
|----------------------------|--------------------------|------------------------------------------|
| SemiActivePassivePolicy    | passive                  | c = the passive damping it replaced      |
| OnOffSkyhookPolicy         | skyhook_on_off           | c = c_max if v_b v > 0, else c_min       |
| ContinuousSkyhookPolicy    | skyhook_continuous       | f = -c_sky v_b                           |
| GroundhookPolicy           | groundhook               | f = c_g v_w (v_w = v_b - v, the wheel)   |
| ClippedOptimalPolicy       | clipped_lqr (*)          | the LQ demand of the observation mode    |
| SemiActiveBestPolicy       | semi_active_best         | replays the clairvoyant best found       |

(*) ``clipped_preview`` in the preview mode, ``clipped_full_information`` in the full mode.

``c_sky`` and ``c_g`` default to ``c_max``. The clipped optimal law realises the closest
dissipative force to the discrete LQR's ``-K x - Kr r`` (``state``), the LQ preview's
(``preview``) or the discrete full-information law's (``full``), each designed on the
semi-active env's model (the vehicle without its passive dampers, the force the whole
damper force).

The yardsticks of an episode: the active optimum as a lower bound (every dissipative
force is also an active one), ``J*``, or ``J*_c`` under the same force limit where the
unconstrained optimum exceeds it (:func:`active_lower_bound`), and the clairvoyant
semi-active best found as an upper reference (:mod:`baselines.semi_active_best`); the
true semi-active optimum lies between.

Every policy subclasses :class:`~baselines.policies.BaselinePolicy`, with the
action scale 1: its ``force`` method returns the action itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.constrained import vehicle_constrained_plan
from baselines.evaluation.common import ControllerSpec
from baselines.policies import (
    BaselinePolicy,
    FullInformationPolicy,
    LQRPolicy,
    PreviewPolicy,
    episode_optimum,
)
from baselines.semi_active_best import SemiActiveBest, closest_damping, episode_semi_active_best
from gym_suspension.vehicles.semi_active import action_of_damping, semi_active_vehicle

FloatArray = npt.NDArray[np.float64]


class SemiActivePolicy(BaselinePolicy):
    """Base class: a damping law; ``force`` returns the action of its damping."""

    obs_modes = ("state", "preview", "full")

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        damper = self.config.damper
        if damper is None:
            raise ValueError(
                f"{type(self).__name__} needs an env with actuator='semi_active', got "
                f"actuator={self.config.actuator!r}"
            )
        self.damper = damper
        self._max_forces = np.ones(self.vehicle.n_inputs)  # predict returns force() as is

    def velocities(self, obs: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(v, v_b)`` (B, m): relative and body-point velocity at each station, m/s."""
        x = self.decode_state(obs)
        return x @ self.damper.velocity.T, x @ self.vehicle.body_velocity.T

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        """Damping (B, m), N s/m."""
        raise NotImplementedError

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        v, _ = self.velocities(obs)  # damper_command="force": the demand of the force -c v
        return action_of_damping(self.damper, self.damping(obs, steps), v)


class SemiActivePassivePolicy(SemiActivePolicy):
    """The passive vehicle: each damper at the passive damping it replaced (clipped to range)."""

    name = "passive"

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        return np.broadcast_to(self.damper.passive_damping, (obs.shape[0], self.vehicle.n_inputs))


class OnOffSkyhookPolicy(SemiActivePolicy):
    """On-off skyhook: ``c_max`` where the damper's force would oppose the body's velocity."""

    name = "skyhook_on_off"

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        v, vb = self.velocities(obs)
        return np.where(vb * v > 0.0, self.damper.c_max, self.damper.c_min)


def _gain(value: float | None, default: float, name: str) -> float:
    if value is None:
        return default
    if isinstance(value, bool) or not np.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0 N s/m, got {value!r}")
    return float(value)


class ContinuousSkyhookPolicy(SemiActivePolicy):
    """Continuous skyhook: the closest dissipative force to ``-c_sky v_b`` (default c_max)."""

    name = "skyhook_continuous"

    def __init__(self, env: Any, gain: float | None = None) -> None:
        super().__init__(env)
        self.gain = _gain(gain, self.damper.c_max, "gain")

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        v, vb = self.velocities(obs)
        return closest_damping(self.damper, -self.gain * vb, v)


class GroundhookPolicy(SemiActivePolicy):
    """Continuous groundhook: the closest dissipative force to ``c_g v_w`` on the body
    (``-c_g v_w`` on the wheel, damping its hop), ``v_w`` the wheel's velocity."""

    name = "groundhook"

    def __init__(self, env: Any, gain: float | None = None) -> None:
        super().__init__(env)
        self.gain = _gain(gain, self.damper.c_max, "gain")

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        v, vb = self.velocities(obs)
        return closest_damping(self.damper, self.gain * (vb - v), v)


class ClippedOptimalPolicy(SemiActivePolicy):
    """The closest dissipative force to the LQ demand of the observation mode.

    ``state``: the discrete LQR (:class:`~baselines.policies.LQRPolicy`, with
    the heights under the contacts where observed); ``preview``: the LQ preview; ``full``:
    the discrete full-information law. All designed on the env's model.
    """

    name = "clipped_optimal"
    DEMANDS = {
        "state": "clipped_lqr",
        "preview": "clipped_preview",
        "full": "clipped_full_information",
    }

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        mode = self.config.obs_mode
        if mode == "state":
            self.demand: BaselinePolicy = LQRPolicy(self.config)
        elif mode == "preview":
            self.demand = PreviewPolicy(self.config)
        else:
            self.demand = FullInformationPolicy(self.config, form="discrete")
        self.name = self.DEMANDS[mode]

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        v, _ = self.velocities(obs)
        return closest_damping(self.damper, self.demand.force(obs, steps), v)


class SemiActiveBestPolicy(SemiActivePolicy):
    """Oracle: replays the clairvoyant semi-active best found for the episode (not causal).

    At each episode start it reads the env's road and state and searches the damping
    sequence (:func:`baselines.semi_active_best.episode_semi_active_best`). Single env only.
    """

    name = "semi_active_best"
    obs_modes = ("state", "preview", "full", "sensors")

    def __init__(self, env: Any, **search: Any) -> None:
        super().__init__(env)
        if self.env is None:
            raise TypeError("SemiActiveBestPolicy needs the env itself, not its config")
        self.search = search
        self.solution: SemiActiveBest | None = None
        self.solve_times: list[float] = []  # per episode searched, s

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        self.solution = episode_semi_active_best(self.env, **self.search)
        self.solve_times.append(self.solution.solve_time)

    def damping(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        if obs.shape[0] != 1:
            raise ValueError("SemiActiveBestPolicy serves a single env (one observation)")
        if self.solution is None:
            raise RuntimeError("call predict(..., episode_start=True) or reset() first")
        plan = self.solution.damping
        return plan[min(int(steps[0]), plan.shape[0] - 1)][None]


def active_lower_bound(env: Any) -> tuple[float, str]:
    """The active optimum of the env's current episode, a lower bound: ``(J/T, label)``.

    ``J*`` (:func:`baselines.policies.episode_optimum`); where its forces exceed
    ``max_force``, ``J*_c`` under the same limits
    (:func:`baselines.constrained.vehicle_constrained_plan`).
    """
    solution = episode_optimum(env)
    if np.all(np.abs(solution.forces) <= env.unwrapped.config.max_forces):
        return solution.mean_cost, "J*"
    return vehicle_constrained_plan(env).mean_cost, "J*_c"


def active_twin_kwargs(vehicle: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """Keyword arguments of the ideal-actuator env with the same model as the semi-active one.

    The same vehicle with its passive dampers removed (``params`` with that damping 0)
    and ``actuator="ideal"``: its active controllers (the active LQR, the prototype's
    denominator) act on exactly the semi-active env's dynamics and cost.
    """
    from gym_suspension.vehicles.registry import vehicle_spec

    semi_active_only = ("damping_range", "damper_command")
    kwargs = {k: v for k, v in env_kwargs.items() if k not in semi_active_only}
    params = kwargs.get("params") or vehicle_spec(vehicle).params()
    kwargs.update(actuator="ideal", params=semi_active_vehicle(vehicle, params)[0].params)
    return kwargs


def semi_active_controllers() -> dict[str, ControllerSpec]:
    """Every semi-active law and the clairvoyant best found, in the mode each needs."""
    return {
        "passive": ControllerSpec("state", SemiActivePassivePolicy, "passive dampers (c = bs)"),
        "skyhook_on_off": ControllerSpec("state", OnOffSkyhookPolicy, "on-off skyhook"),
        "skyhook_continuous": ControllerSpec(
            "state", ContinuousSkyhookPolicy, "continuous skyhook, c_sky = c_max"
        ),
        "groundhook": ControllerSpec(
            "state", GroundhookPolicy, "continuous groundhook, c_g = c_max"
        ),
        "clipped_lqr": ControllerSpec(
            "state", ClippedOptimalPolicy, "closest dissipative force to the discrete LQR"
        ),
        "clipped_full_information": ControllerSpec(
            "full", ClippedOptimalPolicy, "closest dissipative force to the full-information LQ"
        ),
        "semi_active_best": ControllerSpec(
            "state", SemiActiveBestPolicy, "clairvoyant semi-active best found (upper reference)"
        ),
    }


ACTIVE_REFERENCES = {
    "active_lqr": ControllerSpec(
        "state", LQRPolicy, "active discrete LQR, ideal actuator on the same model"
    ),
}
"""Active controllers shown beside the semi-active laws, run on :func:`active_twin_kwargs`."""


__all__ = [
    "ACTIVE_REFERENCES",
    "ClippedOptimalPolicy",
    "ContinuousSkyhookPolicy",
    "GroundhookPolicy",
    "OnOffSkyhookPolicy",
    "SemiActiveBestPolicy",
    "SemiActivePassivePolicy",
    "SemiActivePolicy",
    "active_lower_bound",
    "active_twin_kwargs",
    "semi_active_controllers",
]
