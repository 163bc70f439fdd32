"""The quarter car's analytic controllers by their v1 names, each the family's law.

Every class here is a thin construction of the vehicle family's policy
(:mod:`baselines.vehicle_policies`) on the quarter vehicle, from the quarter car's
configuration (``env.unwrapped.config``, or a plain :class:`EnvConfig`), so the quarter
car and every other vehicle run one implementation of each law:

| policy | obs_mode | family law |
|---|---|---|
| PassivePolicy | any | VehiclePassivePolicy, u = 0 |
| SkyhookPolicy | state, preview, full | VehicleSkyhookPolicy, c searched to 1e-5 (v1) |
| LQRPolicy | state, preview, full | VehicleLQRPolicy (no heights: u = -K x) |
| FullInformationPolicy | full | VehicleFullInformationPolicy, form="exact" |
| PreviewPolicy | preview | VehiclePreviewPolicy |
| ClairvoyantPolicy | any (oracle) | VehicleClairvoyantPolicy(within_limits=True) |

The quarter car is in deflection coordinates (no road-height cost terms), so the family's
laws are the quarter car's v1 laws exactly (tests/test_vehicle_baselines.py). What stays
the quarter car's own: its exact stationary cost (:func:`harmonic_average_cost`), the
preview road model written as a velocity map (:func:`preview_velocity_map`) and ``J*``
of an episode (:func:`optimal_plan`).

``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``
accepts one observation or a batch, like SB3.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.lq_discrete import clairvoyant_optimum
from baselines.vehicle_policies import (
    VehicleClairvoyantPolicy,
    VehicleFullInformationPolicy,
    VehicleLQRPolicy,
    VehiclePassivePolicy,
    VehiclePolicy,
    VehiclePreviewPolicy,
    VehicleSkyhookPolicy,
)
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.quarter_config import EnvConfig
from gym_suspension.physics.quarter_model import DiscreteModel

FloatArray = npt.NDArray[np.float64]

SKYHOOK_TOLERANCE = 1e-5
"""The quarter car's v1 skyhook searched ``log c`` to scipy's default ``xatol``, 1e-5 (the
family's default is 1e-4); kept so its damping, and its table, do not move."""


def quarter_config(config: Any, owner: str) -> VehicleConfig:
    """The quarter vehicle's :class:`VehicleConfig` of a quarter-car configuration.

    v1's policies take the env's config, never the env: a ``QuarterCar-v0`` env's config
    is already the family's (returned as is); a plain :class:`EnvConfig` gets the quarter
    vehicle with the same options.
    """
    if not isinstance(config, EnvConfig):
        raise TypeError(f"{owner} needs the env's EnvConfig (env.unwrapped.config), got {config!r}")
    if isinstance(config, VehicleConfig):
        if config.vehicle != "quarter":
            raise TypeError(f"{owner} serves the quarter car, got the {config.vehicle} vehicle")
        return config
    options = {f.name: getattr(config, f.name) for f in dataclasses.fields(EnvConfig)}
    return VehicleConfig(**options, vehicle="quarter")


class BaselinePolicy(VehiclePolicy):
    """A family policy built from the quarter car's configuration (v1's argument)."""

    def __init__(self, config: Any, *args: Any, **kwargs: Any) -> None:
        super().__init__(quarter_config(config, type(self).__name__), *args, **kwargs)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(obs_mode={self.config.obs_mode!r})"


class PassivePolicy(BaselinePolicy, VehiclePassivePolicy):
    """The open-loop (passive) car: no actuator force."""


def harmonic_average_cost(model: DiscreteModel, K: FloatArray, amplitudes: FloatArray) -> float:
    """Exact stationary mean stage cost of ``u = -K x`` on the env's harmonic road.

    Each harmonic ``c_j e^{i w_j t}`` of road velocity (|c_j| = a_j w_j) drives the
    discrete closed loop ``x_{k+1} = (Ad - Bd K) x_k + d_k`` to the steady state
    ``X_j = (e^{i w_j dt} I - Acl)^{-1} h_j c_j``; the stage cost averages to
    ``sum_j X_j^H M X_j / 2`` with ``M = Q - N K - K'N' + K'R K``.
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    Acl = model.Ad - np.outer(model.Bd, K[0])
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1.0:
        return float("inf")
    w = model.frequencies
    z = np.exp(1j * w * model.dt)
    lhs = z[:, None, None] * np.eye(4) - Acl
    rhs = model.gains * (amplitudes * w)[:, None]
    X = np.linalg.solve(lhs, rhs[..., None])[..., 0]
    M = model.Q - model.N @ K - K.T @ model.N.T + K.T @ model.R @ K
    return float(0.5 * np.real(np.einsum("ji,ik,jk->", X.conj(), M, X)))


class SkyhookPolicy(BaselinePolicy, VehicleSkyhookPolicy):
    """Active skyhook ``u = -c dxs/dt``, ``c`` minimising the exact stationary cost.

    The family's skyhook on the quarter vehicle, searched to v1's tolerance
    (:data:`SKYHOOK_TOLERANCE`) unless ``damping`` (N s/m) is given.
    """

    def __init__(self, config: Any, damping: float | None = None) -> None:
        super().__init__(config, damping, tolerance=SKYHOOK_TOLERANCE)


class LQRPolicy(BaselinePolicy, VehicleLQRPolicy):
    """State feedback ``u = -K x``: the discrete LQR (``discrete=True``, discount
    ``gamma``) or the continuous LQ with decay rate ``alpha`` (Theorem 1's state feedback).
    """

    def __init__(
        self, config: Any, *, discrete: bool = True, gamma: float = 1.0, alpha: float = 0.0
    ) -> None:
        super().__init__(config, discrete=discrete, gamma=gamma, alpha=alpha, road=False)


class FullInformationPolicy(BaselinePolicy, VehicleFullInformationPolicy):
    """The paper's full-information law on the ``full`` observation (x and w).

    ``form="exact"`` (v1's default): the corrected Theorem 1; ``"published"``: as printed,
    the feedforward faded by ``e^{-alpha t}``; ``"discrete"``: the stationary discrete law.
    """

    def __init__(self, config: Any, *, form: str = "exact", alpha: float = 0.0) -> None:
        super().__init__(config, form=form, alpha=alpha)


class PreviewPolicy(BaselinePolicy, VehiclePreviewPolicy):
    """Discrete LQ preview control from the ``preview`` observation alone."""


def preview_velocity_map(config: EnvConfig) -> FloatArray:
    """(H, P+1) matrix from the preview heights to the mean road velocity of each step.

    Assumes the road is linear between preview points, so the velocity over step i is
    ``(h(t + (i+1) dt) - h(t + i dt)) / dt`` of the piecewise-linear interpolant; the
    horizon is the preview time ``H = floor(preview_distance / (speed dt))`` steps.
    """
    tau = config.preview_offsets
    horizon = int(np.floor(tau[-1] / config.dt + 1e-9))
    edges = config.dt * np.arange(horizon + 1)
    # Linear interpolation weights of every edge on the preview grid.
    interp = np.zeros((horizon + 1, tau.size))
    for row, t in enumerate(edges):
        j = min(int(np.searchsorted(tau, t, side="right")) - 1, tau.size - 2)
        frac = (t - tau[j]) / (tau[j + 1] - tau[j])
        interp[row, j] = 1.0 - frac
        interp[row, j + 1] = frac
    return (interp[1:] - interp[:-1]) / config.dt


class ClairvoyantPolicy(VehicleClairvoyantPolicy):
    """Oracle: replays the episode's ``J*``, or ``J*_c`` where ``J*`` leaves the limits.

    The family's oracle with ``within_limits=True``: a plan beyond ``max_force`` (or, with
    ``rattle_space`` in m, beyond that suspension travel) is replaced by the constrained
    optimum (PIQP). ``solution`` holds the plan, ``plan`` its forces (T,) in N.
    """

    name = "clairvoyant"

    def __init__(self, env: Any, *, rattle_space: float | None = None) -> None:
        super().__init__(env, within_limits=True, rattle_space=rattle_space)

    @property
    def plan(self) -> FloatArray | None:
        """The episode's planned forces (T,), N; None before the first episode."""
        if self.solution is None:
            return None
        return np.reshape(self.solution.forces, (self.solution.stage_costs.size, -1))[:, 0]


def optimal_plan(env: Any):
    """Clairvoyant optimum of the env's current episode from its present state."""
    unwrapped = env.unwrapped
    m = unwrapped.model
    T = unwrapped.n_episode_steps
    d = unwrapped.episode_inputs.disturbance[:T]
    return clairvoyant_optimum(m.Ad, m.Bd, m.Q, m.R, m.N, d, unwrapped.state)
