"""The analytic baselines of every vehicle (quarter, half, full car, tracked) as SB3-style policies.

Every policy is built for one env (``gym.make("gym_suspension/HalfCar-v0", ...)``, or its
``unwrapped``), or for the env's :class:`~gym_suspension.envs.config.VehicleConfig`, or
for a plain quarter-car :class:`~gym_suspension.envs.quarter_config.EnvConfig` (the
quarter vehicle with the same options, :func:`vehicle_config`), and reads the
observation scaling, the force limits and the model from it:

| policy                       | obs_mode             | law                                       |
|------------------------------|----------------------|-------------------------------------------|
| PassivePolicy                | any                  | u = 0                                     |
| SkyhookPolicy                | state, preview, full | u_i = -c (body_velocity x)_i, one tuned c |
| LQRPolicy                    | state, preview, full | u = -K x - Kr r (r: heights, if observed) |
| FullInformationPolicy        | full                 | u = -K x - f(t) Kw w (3 forms)            |
| PreviewPolicy                | preview              | u = -K x - Kh eta (wheelbase preview)     |
| ClairvoyantPolicy            | any (oracle)         | replays the episode's exact optimum J*    |
| ConstrainedClairvoyantPolicy | any (oracle)         | replays J*_c (within max_force)           |

The sensor LQG (``sensors``) is :class:`baselines.observer.SensorLQGPolicy` and MPC under
the force limits :class:`baselines.mpc.MPCPolicy`.

Observations are decoded as the env writes them (:meth:`VehicleEnv._observe`): the first
``n`` entries are ``x`` over the passive state RMS (``config.vehicle_rms["states"]``), then
in ``state`` mode of vehicles in absolute coordinates the heights under the contacts over
the road RMS (``config.road_in_state_obs``), in ``full`` mode per track ``sin`` and ``cos``
of every harmonic's angle, in ``preview`` mode the heights over the road RMS (point p of
track t at ``p n_tracks + t``). Actions are
``clip(force / max_forces, -1, 1)`` (float32). ``predict`` takes one observation (D,) or a
batch (B, D), like SB3; time-varying laws (the published Theorem 1 and the oracle) count
steps since ``episode_start``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.constrained import ConstrainedSolution
from baselines.control import (
    Feedforward,
    VehicleClairvoyant,
    clairvoyant_optimum,
    decode_exosystem_features,
    discrete_full_information,
    exosystem_feedforward,
    height_feedforward,
    preview_design,
    preview_feedforward,
    road_lqr,
    skyhook_gain,
    theorem1,
    vehicle_exosystem,
)
from baselines.policy_base import ForcePolicy
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.observations import observation_space
from gym_suspension.envs.options import OBS_MODES
from gym_suspension.envs.quarter_config import EnvConfig
from gym_suspension.physics.discrete import VehicleModel

FloatArray = npt.NDArray[np.float64]
FULL_INFORMATION_FORMS = ("discrete", "exact", "published")


def vehicle_config(source: Any, owner: str) -> tuple[VehicleConfig, Any]:
    """``(config, unwrapped env or None)`` of an env, an unwrapped env or a config.

    An env (or wrapper) gives its ``unwrapped`` config; a :class:`VehicleConfig` is used
    as is; a plain quarter-car :class:`EnvConfig` becomes the quarter vehicle's
    :class:`VehicleConfig` with the same options. A TypeError names anything else.
    """
    if isinstance(source, VehicleConfig):
        return source, None
    if isinstance(source, EnvConfig):
        return _as_vehicle_config(source), None
    unwrapped = getattr(source, "unwrapped", source)
    config = getattr(unwrapped, "config", None)
    if not isinstance(config, VehicleConfig):
        raise TypeError(
            f"{owner} needs an env of gym_suspension (QuarterCar-v0, QuarterCar-v1, HalfCar-v0, "
            "FullCar-v0, TrackedVehicle-v0), its unwrapped env, its VehicleConfig or a "
            f"quarter-car EnvConfig, got {source!r}"
        )
    return config, unwrapped


def _as_vehicle_config(config: EnvConfig) -> VehicleConfig:
    """A quarter-car :class:`EnvConfig` as the quarter vehicle's :class:`VehicleConfig`."""
    options = {f.name: getattr(config, f.name) for f in dataclasses.fields(EnvConfig)}
    return VehicleConfig(**options, vehicle="quarter")


class BaselinePolicy(ForcePolicy):
    """Base class: decodes observations, clips forces, counts steps within episodes."""

    name = "baseline"
    obs_modes: tuple[str, ...] = OBS_MODES

    def __init__(self, env: Any) -> None:
        config, unwrapped = vehicle_config(env, type(self).__name__)
        if config.obs_mode not in self.obs_modes:
            raise ValueError(
                f"{type(self).__name__} needs obs_mode in {self.obs_modes}, "
                f"got obs_mode={config.obs_mode!r}"
            )
        self.config = config
        self.env = unwrapped
        self.model: VehicleModel = config.vehicle_model
        self.vehicle = config.description
        self._obs_dim = int(observation_space(config).shape[0])
        self._scale = np.asarray(config.vehicle_rms["states"], dtype=float)
        self._max_forces = np.asarray(config.max_forces, dtype=float)
        self._steps = np.zeros(1, dtype=np.int64)

    def decode_state(self, obs: FloatArray) -> FloatArray:
        """SI state (B, n) from the first n observation entries."""
        return obs[:, : self.vehicle.n_states] * self._scale

    @property
    def linear_law(self) -> tuple[FloatArray, Feedforward | None] | None:
        """``(K, feedforward)`` of a stationary law linear in x and the road, else None.

        For :func:`baselines.control.closed_loop_response` and the figures.
        """
        return None

    def __repr__(self) -> str:
        mode = self.config.obs_mode
        return f"{type(self).__name__}(vehicle={self.vehicle.name!r}, obs_mode={mode!r})"


class PassivePolicy(BaselinePolicy):
    """The open loop (passive suspension): no actuator force."""

    name = "passive"

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        return np.zeros((obs.shape[0], self.vehicle.n_inputs))

    @property
    def linear_law(self) -> tuple[FloatArray, Feedforward | None]:
        return np.zeros((self.vehicle.n_inputs, self.vehicle.n_states)), None


class _StateFeedback(BaselinePolicy):
    K: FloatArray

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        return -(self.decode_state(obs) @ self.K.T)

    @property
    def linear_law(self) -> tuple[FloatArray, Feedforward | None]:
        return self.K, None


class SkyhookPolicy(_StateFeedback):
    """Skyhook at every station, ``u_i = -c (body_velocity @ x)_i``, one ``c`` for all.

    ``c`` (N s/m) defaults to the minimiser of the env's exact stationary mean cost on
    its road spectrum (:func:`baselines.control.skyhook_gain`), searched on
    ``log c`` to ``tolerance``.
    """

    name = "skyhook"
    obs_modes = ("state", "preview", "full")

    def __init__(self, env: Any, damping: float | None = None, *, tolerance: float = 1e-4) -> None:
        super().__init__(env)
        c = self.config
        if damping is None:
            damping, _ = skyhook_gain(self.model, c.amplitudes, c.coherent_tracks, xatol=tolerance)
        if isinstance(damping, bool) or not np.isfinite(damping) or damping < 0:
            raise ValueError(f"damping must be a finite number >= 0 N s/m, got {damping!r}")
        self.damping = float(damping)
        self.K = self.damping * self.vehicle.body_velocity


class LQRPolicy(BaselinePolicy):
    """LQ state feedback, ``u = -K x - Kr r`` with the road heights ``r`` under the contacts.

    ``discrete=True`` (default): the discrete LQR of the env's exact model and stage cost,
    discounted by ``gamma``. ``discrete=False``: the continuous LQ with decay rate
    ``alpha`` (Theorem 1's state feedback), the force held over each step.

    ``road`` (default: whether the observation holds the heights, as the ``state``
    observation of the vehicles in absolute coordinates does): use the heights, the road
    held at them (:func:`baselines.control.road_lqr`); ``road=False``: ``u = -K x``,
    the road taken as 0 (:func:`baselines.control.vehicle_lqr`).
    """

    name = "lqr"
    obs_modes = ("state", "preview", "full")

    def __init__(
        self,
        env: Any,
        *,
        discrete: bool = True,
        gamma: float = 1.0,
        alpha: float = 0.0,
        road: bool | None = None,
    ) -> None:
        super().__init__(env)
        has_heights = bool(self.config.road_in_state_obs)
        road = has_heights if road is None else bool(road)
        if road and not has_heights:
            raise ValueError(
                "road=True needs the road heights in the observation (obs_mode='state' of a "
                f"vehicle in absolute coordinates), got obs_mode={self.config.obs_mode!r} for "
                f"the {self.vehicle.name} vehicle"
            )
        self.road = road
        self.design: Any = road_lqr(self.model, discrete=discrete, gamma=gamma, alpha=alpha)
        self.K = np.asarray(self.design.K, dtype=float)
        q = self.vehicle.n_contacts
        self.Kr = (
            np.asarray(self.design.Kr, dtype=float) if road else np.zeros((self.K.shape[0], q))
        )

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        u = -(self.decode_state(obs) @ self.K.T)
        if self.road:
            n, q = self.vehicle.n_states, self.vehicle.n_contacts
            u = u - (obs[:, n : n + q] * self.config.road_rms) @ self.Kr.T
        return u

    @property
    def linear_law(self) -> tuple[FloatArray, Feedforward | None]:
        return self.K, (height_feedforward(self.model, self.Kr) if self.road else None)


class FullInformationPolicy(BaselinePolicy):
    """Full information on the ``full`` observation: ``u = -K x - f(t) Kw w``.

    ``form="discrete"``: the stationary discrete law with the road-height terms
    (:func:`baselines.control.discrete_full_information`, ``alpha`` must be 0).
    ``form="exact"``: the corrected Theorem 1 with decay rate ``alpha`` (continuous design,
    held over each step). ``form="published"``: Theorem 1 as printed, its feedforward
    faded by ``f(t) = exp(-alpha t)``, t the time since the episode start.
    """

    name = "full_information"
    obs_modes = ("full",)

    def __init__(self, env: Any, *, form: str = "discrete", alpha: float = 0.0) -> None:
        super().__init__(env)
        if form not in FULL_INFORMATION_FORMS:
            raise ValueError(f"form must be one of {FULL_INFORMATION_FORMS}, got {form!r}")
        self.form = form
        self.alpha = float(alpha)
        self.exosystem = vehicle_exosystem(self.model)
        if form == "discrete":
            if alpha != 0.0:
                raise ValueError(
                    f"form='discrete' has no decay rate; alpha must be 0, got {alpha!r}"
                )
            self.design: Any = discrete_full_information(self.model, self.exosystem)
        else:
            self.design = theorem1(self.model, self.exosystem, alpha=alpha, form=form)
        self.K = np.asarray(self.design.K, dtype=float)
        self.Kw = np.asarray(self.design.Kw, dtype=float)

    def decode_road(self, obs: FloatArray) -> FloatArray:
        """Exosystem state ``w`` (B, 2M) from the road features of the observation."""
        c = self.config
        return decode_exosystem_features(
            obs[:, self.vehicle.n_states :], c.amplitudes, c.frequencies, self.vehicle.n_tracks
        )

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        feedforward = self.decode_road(obs) @ self.Kw.T
        if self.form == "published" and self.alpha > 0.0:
            feedforward = feedforward * np.exp(-self.alpha * steps * self.config.dt)[:, None]
        return -(self.decode_state(obs) @ self.K.T) - feedforward

    @property
    def linear_law(self) -> tuple[FloatArray, Feedforward | None] | None:
        if self.form == "published" and self.alpha > 0.0:
            return None  # time-varying
        return self.K, exosystem_feedforward(self.exosystem, self.Kw, self.vehicle.n_tracks)


class PreviewPolicy(BaselinePolicy):
    """LQ preview from the ``preview`` observation alone (wheelbase preview).

    See :func:`baselines.control.preview_design`: the road linear between the
    preview points, unknown (mean zero) outside the window.
    """

    name = "preview_lq"
    obs_modes = ("preview",)

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.design = preview_design(self.model, self.config.preview_offsets)
        self.K = np.asarray(self.design.K, dtype=float)
        self.height_gain = np.asarray(self.design.Kh, dtype=float) * self.config.road_rms

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        n = self.vehicle.n_states
        return -(self.decode_state(obs) @ self.K.T) - obs[:, n:] @ self.height_gain.T

    @property
    def linear_law(self) -> tuple[FloatArray, Feedforward | None]:
        return self.K, preview_feedforward(self.design, self.vehicle.n_tracks)


class ClairvoyantPolicy(BaselinePolicy):
    """Oracle: replays the exact optimum ``J*`` of the current episode (not causal).

    At each episode start it reads the env's road inputs and state (``env.unwrapped``)
    and plans the whole episode (:func:`baselines.control.clairvoyant_optimum`).
    By default the plan is unconstrained: where it exceeds ``max_force`` the env clips it
    and the replay costs more than ``J*`` (``J*`` stays a lower bound). With
    ``within_limits=True`` (the QuarterCar-v0 table's ``clairvoyant``) a plan that leaves the
    force limits, or the suspension travel ``rattle_space`` (m) when given, is replaced
    by the constrained optimum ``J*_c`` (:func:`baselines.constrained.
    vehicle_constrained_plan`, PIQP); one within them is ``J*`` itself. Single env only.
    """

    name = "clairvoyant"

    def __init__(
        self, env: Any, *, within_limits: bool = False, rattle_space: float | None = None
    ) -> None:
        super().__init__(env)
        if self.env is None:
            raise TypeError(f"{type(self).__name__} needs the env itself, not its config")
        self.within_limits = bool(within_limits)
        self.rattle_space = check_rattle_space(rattle_space)
        if self.rattle_space is not None and not self.within_limits:
            raise ValueError("rattle_space is a limit of the plan: it needs within_limits=True")
        self.solution: VehicleClairvoyant | ConstrainedSolution | None = None

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        solution = episode_optimum(self.env)
        if self.within_limits and self._binds(solution):
            # J* leaves the limits: replay J*_c, the best within them (PIQP).
            from baselines.constrained import vehicle_constrained_plan

            solution = vehicle_constrained_plan(self.env, rattle_space=self.rattle_space)
        self.solution = solution

    def _binds(self, solution: VehicleClairvoyant) -> bool:
        """Whether the plan's forces exceed ``max_forces`` (or its deflections the rattle
        space) somewhere."""
        if np.any(np.abs(solution.forces) > self._max_forces):
            return True
        if self.rattle_space is None:
            return False
        susp = self.vehicle.C[list(self.vehicle.outputs_of_kind("susp_defl"))]
        return bool(np.max(np.abs(solution.states[:-1] @ susp.T)) > self.rattle_space)

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        if obs.shape[0] != 1:
            raise ValueError("ClairvoyantPolicy serves a single env (one observation)")
        if self.solution is None:
            raise RuntimeError("call predict(..., episode_start=True) or reset() first")
        plan = self.solution.forces
        return plan[min(int(steps[0]), plan.shape[0] - 1)][None]


def check_rattle_space(rattle_space: object) -> float | None:
    """``rattle_space`` as a float (m), or None; a ValueError unless finite and > 0."""
    if rattle_space is None:
        return None
    if (
        isinstance(rattle_space, bool)
        or not isinstance(rattle_space, (int, float, np.integer, np.floating))
        or not np.isfinite(rattle_space)
        or rattle_space <= 0
    ):
        raise ValueError(
            f"rattle_space must be None or a finite number > 0 m, got {rattle_space!r}"
        )
    return float(rattle_space)


class ConstrainedClairvoyantPolicy(ClairvoyantPolicy):
    """Oracle under the force limits: replays the episode's constrained optimum ``J*_c``.

    At each episode start it solves :func:`baselines.constrained.vehicle_constrained_plan`
    (the env's ``max_force`` per actuator, PIQP); its forces are within the limits, so the
    replay reaches ``J*_c`` (the lowest cost of any policy under those limits). Single env.
    """

    name = "clairvoyant_constrained"

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        from baselines.constrained import vehicle_constrained_plan

        self.solution = vehicle_constrained_plan(self.env)  # type: ignore[assignment]


def episode_optimum(env: Any) -> VehicleClairvoyant:
    """``J*`` of the env's current episode from its present state (over the whole road)."""
    unwrapped = env.unwrapped
    T = unwrapped.n_episode_steps
    inputs = unwrapped.episode_inputs
    return clairvoyant_optimum(
        unwrapped.vehicle_model, inputs.disturbance[:T], inputs.height[:T], unwrapped.state
    )


__all__ = [
    "FULL_INFORMATION_FORMS",
    "ClairvoyantPolicy",
    "ConstrainedClairvoyantPolicy",
    "FullInformationPolicy",
    "LQRPolicy",
    "PassivePolicy",
    "BaselinePolicy",
    "PreviewPolicy",
    "SkyhookPolicy",
    "episode_optimum",
]
