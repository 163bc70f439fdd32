"""LQG on the ``state`` observation: the road estimated from the state's history.

The ``state`` observation holds the vehicle's state ``x_k`` exactly (over its passive RMS)
and, for the vehicles in absolute coordinates, the road heights under the contacts. It does
not hold the road's velocity or its future, yet the road is coloured and a vehicle's rear
contacts ride the front's road later: the state's history says much about the road to come.
State feedback (:class:`baselines.policies.LQRPolicy`) throws that away.
:class:`StateLQGPolicy` keeps it: the Kalman filter of :mod:`baselines.observer` (vehicle
state and the road's exosystem per track, each harmonic a narrow-band process decorrelating
with time constant ``tau``, default one episode) with the ``state`` observation as its
reading, and the discrete full-information law on the estimate. Every step's state tells
the filter the last step's road input, ``x_{k+1} - Ad x_k - Bd u_k = Gamma w_k``, and the
heights where the observation holds them; the filter turns that into the road harmonics'
phases. By certainty equivalence this is the LQG law of that information for the filter's
road model (its H2 optimum, :func:`baselines.control.gauss_markov_cost`), the best causal
law of the ``state`` observation the baselines have: its cost is the information-limited
optimum J° of the mode (``docs/yardsticks.md``). An episode's first reading sets the
estimate: the state as read, the road harmonics at their minimum-variance estimate from the
heights (0 where the observation has none); the vehicles start at rest on a road the
filter's zero prior would otherwise contradict by centimetres.

Measurement noise. The state is exact (to the observation's float32 rounding, 6e-8
relative), but a steady-state filter with an exact reading of the state is singular, so
the filter assumes a reading noise of ``noise_floor`` times each entry's passive RMS
(default 1e-4, the sensor LQG's floor). A smaller floor trusts the reading more and costs
a little less where the heights are read: measured mean costs on the 10 default test roads
for floors 1e-6, 1e-5, 1e-4, 1e-3: quarter car 0.10165, 0.10165, 0.10168, 0.10173; half car
0.2247, 0.2271, 0.2311, 0.2327. At 1e-7 the filter's Riccati equation no longer solves to
its residual check on the half car, the full car and the tracked vehicle (a ValueError);
the default keeps three decades from there. J° of the state is the cost of this law at the
default floor (on the half car 2.8 % above the law at 1e-6).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.control import DynamicLaw
from baselines.kalman import (
    DEFAULT_NOISE_FLOOR,
    SensorFilterState,
    check_filter_options,
)
from baselines.observer import filter_dynamic_law, road_filter_design, state_units
from baselines.policies import BaselinePolicy
from gym_suspension.envs.config import VehicleConfig

FloatArray = npt.NDArray[np.float64]


def state_reading(config: VehicleConfig) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(Hx (p, n), obs_scale (p,), filter_scale (p,))`` of the ``state`` observation.

    The observation's first p entries are ``[x; r]`` (the heights r only where the
    observation holds them) over ``obs_scale``; the filter reads them over
    ``filter_scale`` (the passive RMS, with the median for a state the road does not
    excite: :func:`baselines.observer.state_units`). ``Hx`` is ``[I; 0]``.
    """
    v = config.description
    n = v.n_states
    rms = np.asarray(config.vehicle_rms["states"], dtype=float)
    obs_scale, filter_scale = rms, state_units(rms)
    Hx = np.eye(n)
    if config.road_in_state_obs:
        heights = np.full(v.n_contacts, float(config.road_rms))
        obs_scale = np.concatenate([obs_scale, heights])
        filter_scale = np.concatenate([filter_scale, heights])
        Hx = np.vstack([Hx, np.zeros((v.n_contacts, n))])
    return Hx, obs_scale, filter_scale


def state_lqg_design(
    config: VehicleConfig,
    road_time_constant: float | None = None,
    noise_floor: float = DEFAULT_NOISE_FLOOR,
) -> dict[str, np.ndarray]:
    """Filter and law of :class:`StateLQGPolicy` in scaled units (cached); keys as
    :func:`baselines.observer.sensor_lqg_design`'s."""
    tau, floor = _checked_options(config, road_time_constant, noise_floor)
    Hx, _, filter_scale = state_reading(config)
    p, m = Hx.shape[0], config.description.n_inputs
    V = floor**2 * np.eye(p)
    heights = bool(config.road_in_state_obs)
    return road_filter_design(config, tau, Hx, np.zeros((p, m)), filter_scale, V, heights)


def _checked_options(
    config: VehicleConfig, road_time_constant: object, noise_floor: object
) -> tuple[float, float]:
    """``(tau, floor)``, checked; the floor must be > 0 (the state reading is exact)."""
    real = not isinstance(noise_floor, bool) and isinstance(noise_floor, (int, float))
    if real and noise_floor == 0:
        raise ValueError(
            "noise_floor must be > 0 for the state observation (an exact reading of the "
            f"state makes the filter singular), got {noise_floor!r}"
        )
    return check_filter_options(config, road_time_constant, noise_floor)


def _first_estimate_gain(design: dict[str, np.ndarray], n: int, p: int) -> FloatArray:
    """``G`` (p, nz): the estimate ``reading @ G`` (scaled units) of an episode's first step.

    The state is read exactly: ``x_hat = x``. The road harmonics get their minimum-variance
    estimate from the heights under the contacts where the reading holds them (the prior
    of every scaled harmonic entry has variance 1/2: ``w_hat = Hh' (Hh Hh' + 2 V)^-1 r``),
    else their prior mean 0.
    """
    nz = design["F"].shape[0]
    G = np.zeros((p, nz))
    G[:n, :n] = np.eye(n)
    if p > n:
        Hh, Vh = design["H"][n:, n:], design["V"][n:, n:]
        G[n:, n:] = np.linalg.solve(Hh @ Hh.T + 2.0 * Vh, Hh)
    return G


class StateLQGPolicy(SensorFilterState, BaselinePolicy):
    """LQG on the ``state`` observation: Kalman filter over ``[x; w]``, full-information law.

    ``u_k = -K x_hat_k - Kw w_hat_k`` with the vehicle's stationary discrete
    full-information gains and ``[x_hat; w_hat]`` the filtered estimate after the reading
    of step k (module docstring).

    Parameters
    ----------
    env : gymnasium.Env, its unwrapped env, VehicleConfig or EnvConfig
        A vehicle env with ``obs_mode="state"`` (or its config).
    road_time_constant : float, optional
        ``tau`` (s) of the filter's road model, finite and > 0; default the episode duration.
    noise_floor : float, optional
        The reading noise std the filter assumes, relative to each entry's passive RMS,
        finite and > 0.

    The filter of each env of a batch restarts at ``episode_start`` (or :meth:`reset`) from
    ``z_hat = 0``; it remembers the force the env applied (clipped to ``max_force`` through
    the float32 action) for its time update: feed it every step's observation and apply its
    actions unchanged. ``state_estimate`` is ``[x_hat; w_hat]`` (B, n + 2M) in SI, as
    :class:`baselines.observer.SensorLQGPolicy`'s.
    """

    name = "state_lqg"
    obs_modes = ("state",)

    def __init__(
        self,
        env: Any,
        *,
        road_time_constant: float | None = None,
        noise_floor: float = DEFAULT_NOISE_FLOOR,
    ) -> None:
        super().__init__(env)
        self.road_time_constant, self.noise_floor = _checked_options(
            self.config, road_time_constant, noise_floor
        )
        self.design = state_lqg_design(self.config, self.road_time_constant, self.noise_floor)
        d = self.design
        _, obs_scale, filter_scale = state_reading(self.config)
        self._obs_gain = obs_scale / filter_scale
        self._p = obs_scale.size
        self._H_T = np.ascontiguousarray(d["H"].T)
        self._n = self.vehicle.n_states
        self._start_gain = _first_estimate_gain(d, self._n, self._p)
        self._start_estimate(d["F"].shape[0], self.vehicle.n_inputs)

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        self._resize(obs.shape[0])
        d, n = self.design, self._n
        z = self._z
        reading = obs[:, : self._p] * self._obs_gain
        start = steps == 0
        if start.any():  # the first reading: the state as read, the road from the heights
            z[start] = reading[start] @ self._start_gain
        z = z + (reading - z @ self._H_T) @ d["L_T"]
        return self._act_on_estimate(z, n, self._max_forces)

    @property
    def dynamic_law(self) -> DynamicLaw:
        """The filter and its law as a :class:`baselines.control.DynamicLaw` (forces
        unclipped), for :func:`baselines.control.dynamic_stationary_cost`."""
        Hx, _, filter_scale = state_reading(self.config)
        n, q = self._n, self.vehicle.n_contacts
        Mr = np.zeros((self._p, q))
        if self._p > n:
            Mr[n:] = np.eye(q)
        return filter_dynamic_law(
            self.config, self.design, Hx / filter_scale[:, None], Mr / filter_scale[:, None]
        )


__all__ = ["StateLQGPolicy", "state_lqg_design", "state_reading"]
