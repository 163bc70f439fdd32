"""LQG from the car's own sensors: a Kalman filter over the car and the road exosystem.

The ``sensors`` observation holds what a car can measure, the body acceleration
``C[0] x_k + Du[0] u_{k-1}`` (with the force applied over the previous step) and the
suspension deflection ``x1``, each over its passive RMS, plus optional Gaussian noise.
:class:`SensorLQGPolicy` estimates the car's state and the road's exosystem state from
them with a steady-state Kalman filter and applies the discrete full-information LQ law
to the estimate (certainty equivalence), so it is the LQG controller of that
information by the separation principle.

Filter model, on the augmented state ``z = [x; w]`` (4 + 2m entries)::

    x_{k+1} = Ad x_k + Bd u_k + Gamma w_k
    w_{k+1} = rho Phi w_k + e_k,        rho = exp(-dt / tau),  E[e e'] = (1 - rho^2) Sigma
    y_k     = [C[0] x_k + Du[0] u_{k-1},  x1_k] + v_k,        E[v v'] = diag(std^2)

``Phi`` is the exact one-step transition of the road exosystem and ``Sigma`` its prior
covariance over the random phases, ``diag(a_j^2 / 2)`` for the heights and
``diag((a_j w_j)^2 / 2)`` for the velocities. The road itself is deterministic given its
phases, but then a steady-state filter is not well posed (the exosystem is undamped): it
would eventually stop listening to the sensors. The filter therefore treats each harmonic
as a narrow-band Gauss-Markov process whose phase and amplitude decorrelate with the
time constant ``tau`` (default: one episode, ``road_length / speed``, i.e. what the filter
learns about the road stays valid for about one pass). ``Phi`` preserves ``Sigma`` (it is
a rotation in the per-harmonic units of the ``full`` observation), so this process has
the true prior covariance at every step; ``tau -> inf`` would be the exact exosystem.

Measurement noise is the configured ``sensor_noise``, floored at ``noise_floor`` times the
passive RMS of each reading (default 1e-4). The floor keeps the Riccati equation well
conditioned when ``sensor_noise`` is 0; it is far above the float32 rounding of the
observation (6e-8 relative) and on the default road any floor from 1e-6 to 1e-3 changes
the mean cost by less than 0.2 %.

Measured on the default env (paper grade D, 20 m/s, 200 harmonics, noise-free sensors):
the sensors do not reveal the road's future. The exact time-varying filter of the
deterministic road (``tau = inf`` from the prior) learns the phases only linearly over the
episode and costs the same as the steady-state filter, as does a time-varying start of 300
steps from the prior (below 0.3 % on the first 50 steps), so the steady-state gain
applies from step 0. The LQG sits within 1 % of the discrete LQR with the full state,
slightly below it (the road model predicts the road velocity a few steps ahead), far from
the full-information law.

The Riccati equation of the filter (404 states by default) is solved by the
structure-preserving doubling algorithm in the scaled units of the ``state``/``full``
observations: 23 iterations of a few 404-sized products, 0.7 s on one idle core (scipy's
dense ``solve_discrete_are`` takes 5-14 s at that size); a filter pole near z = 1 (the sensors
do not see the absolute road height) sets the iteration count. Designs are cached per
model and noise. The filter and the law are the family's
(:mod:`baselines.vehicle_observer`, numerics in :mod:`baselines.kalman`); this module
keeps the quarter car's v1 name. Each step then costs a 2-column and a few 4-row products on the
404-vector of every env (about 60 us per ``predict`` of one env).
"""

from __future__ import annotations

from typing import Any

from baselines.kalman import (
    DEFAULT_NOISE_FLOOR,
    STATE_NOISE,
    SensorFilterState,
    applied_force,
    cache_design,
    check_filter_options,
    filter_riccati,
    filter_time_update,
    single_blas_thread,
)
from baselines.policies import BaselinePolicy
from baselines.vehicle_observer import VehicleSensorLQGPolicy


class SensorLQGPolicy(BaselinePolicy, VehicleSensorLQGPolicy):
    """LQG on the quarter car's ``sensors`` observation: Kalman filter over ``[x; w]``.

    The family's sensor LQG (:class:`baselines.vehicle_observer.VehicleSensorLQGPolicy`)
    on the quarter vehicle, built from the env's configuration (``env.unwrapped.config``,
    ``obs_mode="sensors"``): ``u_k = -K x_hat_k - Kw w_hat_k`` with the stationary
    discrete full-information gains and the filtered estimate (module docstring). The
    filter and the law use the nominal car (``param_ranges`` are not modelled).

    Parameters
    ----------
    config : EnvConfig
        The env's configuration.
    road_time_constant : float, optional
        ``tau`` (s) of the filter's road model, finite and > 0; default the episode
        duration.
    noise_floor : float, optional
        Smallest sensor noise std assumed, relative to each reading's passive RMS, >= 0
        (0 only with noisy sensors).
    """

    def __init__(
        self,
        config: Any,
        *,
        road_time_constant: float | None = None,
        noise_floor: float = DEFAULT_NOISE_FLOOR,
    ) -> None:
        super().__init__(config, road_time_constant=road_time_constant, noise_floor=noise_floor)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(obs_mode={self.config.obs_mode!r}, "
            f"road_time_constant={self.road_time_constant:g}, noise_floor={self.noise_floor:g})"
        )


__all__ = [  # the filter numerics stay importable from here (baselines.kalman)
    "DEFAULT_NOISE_FLOOR",
    "STATE_NOISE",
    "SensorFilterState",
    "SensorLQGPolicy",
    "applied_force",
    "cache_design",
    "check_filter_options",
    "filter_riccati",
    "filter_time_update",
    "single_blas_thread",
]
