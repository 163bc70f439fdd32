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
model and noise. Each step then costs a 2-column and a few 4-row products on the
404-vector of every env (about 60 us per ``predict`` of one env).
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.lq import frozen
from baselines.lq_discrete import discrete_full_information
from baselines.policies import BaselinePolicy, FloatArray
from gym_suspension.config import EnvConfig

try:  # optional (a dev dependency): see single_blas_thread
    from threadpoolctl import ThreadpoolController
except ImportError:  # pragma: no cover
    ThreadpoolController = None
_controller: Any = None

DEFAULT_NOISE_FLOOR = 1e-4
"""Smallest sensor noise std the filter assumes, relative to each reading's passive RMS."""

STATE_NOISE = 1e-6
"""Process noise std on the car's state per step, relative to its passive RMS: the model
is exact, this only keeps the filter's covariance positive definite."""

_SDA_TOL = 1e-13
_SDA_MAX_ITER = 80
_CACHE_SIZE = 4
_design_cache: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}


def single_blas_thread() -> contextlib.AbstractContextManager[Any]:
    """One BLAS thread for the Riccati solve (and MPC steps), when threadpoolctl is installed.

    At 404 states one thread is nearly as fast as two on an idle machine (0.8 s against
    0.65 s) and 4-10 times faster when another process competes for the cores, where
    OpenBLAS's threads wait on each other. The libraries are inspected once (a cached
    ``ThreadpoolController``), so entering the context is cheap enough for every step.
    """
    global _controller
    if ThreadpoolController is None:  # pragma: no cover
        return contextlib.nullcontext()
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    return float(value)


def check_filter_options(
    config: Any, road_time_constant: object, noise_floor: object
) -> tuple[float, float]:
    """``(tau, noise_floor)`` of a sensor LQG filter, checked (``config.episode_duration``
    for ``road_time_constant=None``).

    Raises TypeError for a value that is not a real number, ValueError for a ``tau`` that
    is not finite and > 0 s, a floor that is not finite and >= 0, or a zero floor with a
    noise-free sensor.
    """
    tau = config.episode_duration if road_time_constant is None else road_time_constant
    tau_s = _real("road_time_constant", tau)
    if not (np.isfinite(tau_s) and tau_s > 0.0):
        raise ValueError(f"road_time_constant must be finite and > 0 s, got {tau!r}")
    floor = _real("noise_floor", noise_floor)
    if not (np.isfinite(floor) and floor >= 0.0):
        raise ValueError(f"noise_floor must be finite and >= 0, got {noise_floor!r}")
    if floor == 0.0 and min(config.sensor_noise) == 0.0:
        raise ValueError(
            "noise_floor=0 needs both sensor_noise std > 0 (the filter would trust a "
            f"noise-free reading exactly), got sensor_noise={config.sensor_noise}"
        )
    return tau_s, floor


def cache_design(
    cache: dict[tuple[Any, ...], dict[str, np.ndarray]],
    key: tuple[Any, ...],
    design: dict[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """Freeze ``design``'s arrays and keep it in ``cache`` under ``key`` (the oldest of
    ``_CACHE_SIZE`` designs dropped first); returns ``design``."""
    for array in design.values():
        frozen(array)
    if len(cache) >= _CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = design
    return design


def applied_force(force: FloatArray, max_force: float | FloatArray) -> FloatArray:
    """The force exactly as the env applies it: clipped to ``max_force``, through the float32
    action."""
    action = np.clip(force / max_force, -1.0, 1.0).astype(np.float32)
    return action.astype(np.float64) * max_force


def filter_time_update(
    z: FloatArray, car: FloatArray, rot_c: FloatArray, rot_s: FloatArray
) -> FloatArray:
    """The estimate ``[x; xi; dxi]`` (B, n + 2M) at the next step start: the car's part
    ``car`` (B, n) as predicted, each road harmonic rotated (and damped) by ``rot_c``,
    ``rot_s`` (M,)."""
    n, M = car.shape[1], rot_c.size
    nxt = np.empty_like(z)
    xi, dxi = z[:, n : n + M], z[:, n + M :]
    nxt[:, :n] = car
    nxt[:, n : n + M] = rot_c * xi + rot_s * dxi
    nxt[:, n + M :] = rot_c * dxi - rot_s * xi
    return nxt


class SensorFilterState:
    """The per-env estimate of a sensor LQG policy (a mixin before its policy base class).

    A subclass sets ``design`` (with ``"scale"``), ``_z`` (B, nz) the prior estimate of the
    coming reading in scaled units, ``_z_post`` the estimate after the last reading and
    ``_u`` (B,) or (B, m) the force applied over the previous step.
    """

    design: dict[str, np.ndarray]
    _z: FloatArray
    _z_post: FloatArray
    _u: FloatArray
    _steps: npt.NDArray[np.int64]

    @property
    def state_estimate(self) -> FloatArray:
        """SI estimate ``[x_hat; w_hat]`` (B, nz) after the last reading (a copy)."""
        return self._z_post * self.design["scale"]

    def _resize(self, n: int) -> None:
        if self._z.shape[0] != n:
            self._z = np.zeros((n, self._z.shape[1]))
            self._u = np.zeros((n, *self._u.shape[1:]))
            self._z_post = np.zeros_like(self._z)

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        self._resize(self._steps.shape[0])
        self._z[index] = 0.0
        self._u[index] = 0.0


def filter_riccati(
    F: FloatArray, H: FloatArray, W: FloatArray, V: FloatArray
) -> tuple[FloatArray, int]:
    """Stabilizing solution of the filter Riccati equation, by doubling.

    ``P = F P F' - F P H' (H P H' + V)^-1 H P F' + W`` (``P`` the one-step prediction
    error covariance), solved with the structure-preserving doubling algorithm (Chu, Fan
    and Lin 2005) on the dual control problem: with ``A0 = F'``, ``G0 = H' V^-1 H`` and
    ``H0 = W``, iterate ``A <- A (I + G H)^-1 A``, ``G <- G + A (I + G H)^-1 G A'``,
    ``H <- H + A' H (I + G H)^-1 A``; after k steps ``H`` is the covariance reached after
    ``2^k`` steps of the Riccati recursion from ``W``, so it converges quadratically once
    ``2^k`` exceeds the slowest time constant of the filter.

    Returns ``(P, iterations)``; raises ValueError if it does not converge or the residual
    is not small.
    """
    n = F.shape[0]
    A = np.array(F.T, dtype=float)
    G = H.T @ np.linalg.solve(V, H)
    X = np.array(W, dtype=float)
    eye = np.eye(n)
    iterations = 0
    while iterations < _SDA_MAX_ITER:
        iterations += 1
        solved = np.linalg.solve(eye + G @ X, np.hstack([A, G]))
        WA, WG = solved[:, :n], solved[:, n:]
        X_new = X + A.T @ (X @ WA)
        G = G + A @ (WG @ A.T)
        A = A @ WA
        X_new = 0.5 * (X_new + X_new.T)
        G = 0.5 * (G + G.T)
        change = np.abs(X_new - X).max() / max(np.abs(X_new).max(), 1e-300)
        X = X_new
        if change <= _SDA_TOL:
            break
    else:
        raise ValueError(f"filter Riccati doubling did not converge in {_SDA_MAX_ITER} steps")
    X, residual = _newton_refined(F, H, W, V, X)
    if not residual <= 1e-8 * max(np.abs(X).max(), 1e-300):
        raise ValueError(f"filter Riccati residual too large: {residual:.2e}")
    return X, iterations


def _riccati_residual(
    F: FloatArray, H: FloatArray, W: FloatArray, V: FloatArray, X: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(Ric(X) - X, Fc)``: the residual and the closed-loop ``Fc = F (I - K H)``."""
    FPH = F @ X @ H.T
    S = H @ X @ H.T + V
    residual = F @ X @ F.T - FPH @ np.linalg.solve(S, FPH.T) + W - X
    Fc = F - np.linalg.solve(S, FPH.T).T @ H
    return 0.5 * (residual + residual.T), Fc


def _newton_refined(
    F: FloatArray, H: FloatArray, W: FloatArray, V: FloatArray, X: FloatArray
) -> tuple[FloatArray, float]:
    """Up to 3 Newton steps on the doubling's ``X`` when its residual is not tiny.

    Doubling with a large ``H' V^-1 H`` (sensors far more precise than the road's prior,
    as the vehicles' in absolute coordinates) can stop ~1e-7 (relative) short of the
    fixed point. Newton's step solves the Stein equation ``E - Fc E Fc' = Ric(X) - X``
    (by doubling: ``E <- E + A E A'``, ``A <- A^2``), the derivative of the Riccati map
    at ``X`` being ``E -> Fc E Fc'``. Solutions already accurate to 1e-10 (the quarter
    car's) are returned unchanged. Returns ``(X, max |residual|)``.
    """
    residual, Fc = _riccati_residual(F, H, W, V, X)
    size = max(np.abs(X).max(), 1e-300)
    for _ in range(3):
        if np.abs(residual).max() <= 1e-10 * size:
            break
        E, A = residual.copy(), Fc.copy()
        for _ in range(_SDA_MAX_ITER):
            step = A @ E @ A.T
            E = E + step
            A = A @ A
            if np.abs(step).max() <= 1e-16 * max(np.abs(E).max(), 1e-300):
                break
        X = X + 0.5 * (E + E.T)
        residual, Fc = _riccati_residual(F, H, W, V, X)
    return X, float(np.abs(residual).max())


def _design(config: EnvConfig, tau: float, floor: float) -> dict[str, np.ndarray]:
    """Gains of the sensor LQG in scaled units (see :class:`SensorLQGPolicy`)."""
    model = config.model
    m = config.n_harmonics
    n = 4 + 2 * m
    sensor_scale = np.array([config.passive_rms[4], config.passive_rms[0]])
    scale = np.concatenate(
        [config.passive_rms[:4], config.amplitudes, config.amplitudes * config.frequencies]
    )
    key = (
        tau,
        floor,
        tuple(config.sensor_noise),
        *(
            np.ascontiguousarray(a).tobytes()
            for a in (model.Ad, model.Bd, model.C, model.Du, model.Q, model.N, model.R)
        ),
        model.gains.tobytes(),
        model.frequencies.tobytes(),
        scale.tobytes(),
        sensor_scale.tobytes(),
    )
    if key in _design_cache:
        return _design_cache[key]
    Gamma, Phi = model.exosystem_input_matrix(), model.exosystem_transition()
    law = discrete_full_information(model.Ad, model.Bd, Gamma, Phi, model.Q, model.R, model.N)
    rho = float(np.exp(-config.dt / tau))
    # Everything below is in scaled units: z_s = z / scale, y_s = y / sensor_scale.
    inv = 1.0 / scale
    F = np.zeros((n, n))
    F[:4, :4] = model.Ad
    F[:4, 4:] = Gamma
    F[4:, 4:] = rho * Phi
    F = inv[:, None] * F * scale[None, :]
    H = np.zeros((2, n))
    H[0, :4] = model.C[0]
    H[1, 0] = 1.0
    H = H * scale[None, :] / sensor_scale[:, None]
    W = np.concatenate([np.full(4, STATE_NOISE**2), np.full(2 * m, 0.5 * (1.0 - rho**2))])
    std = np.maximum(np.asarray(config.sensor_noise, dtype=float) / sensor_scale, floor)
    V = np.diag(std**2)
    with single_blas_thread():
        P, iterations = filter_riccati(F, H, np.diag(W), V)
    S = H @ P @ H.T + V
    L = np.linalg.solve(S, H @ P).T  # (n, 2): z_post = z_prior + L (y - y_prior)
    c, s = np.cos(config.frequencies * config.dt), np.sin(config.frequencies * config.dt)
    design = {
        "L_T": np.ascontiguousarray(L.T),
        "H_x_T": np.ascontiguousarray(H[:, :4].T),
        "F_xx_T": np.ascontiguousarray(F[:4, :4].T),
        "F_xw_T": np.ascontiguousarray(F[:4, 4:].T),
        "B_x": np.ravel(model.Bd) * inv[:4],
        "rot_c": rho * c,
        "rot_s": rho * s,
        "K_z": np.concatenate([np.ravel(law.K), np.ravel(law.Kw)]) * scale,
        "acc_force": np.array(float(model.Du[0]) / sensor_scale[0]),
        "P": P,
        "L": L,
        "scale": scale,
        "sensor_scale": sensor_scale,
        "iterations": np.array(iterations),
    }
    return cache_design(_design_cache, key, design)


class SensorLQGPolicy(SensorFilterState, BaselinePolicy):
    """LQG on the ``sensors`` observation: Kalman filter over ``[x; w]`` + full-information LQ.

    ``u_k = -K x_hat_k - Kw w_hat_k`` with the stationary discrete full-information gains
    (:func:`baselines.lq_discrete.discrete_full_information`) and ``[x_hat; w_hat]`` the
    filtered estimate after the reading of step k. See the module docstring for the
    filter model.

    Parameters
    ----------
    config : EnvConfig
        The env's configuration (``env.unwrapped.config``), ``obs_mode="sensors"``. The
        filter and the law use its nominal car (``param_ranges`` are not modelled).
    road_time_constant : float, optional
        ``tau`` (s) of the filter's road model, finite and > 0; default the episode
        duration.
    noise_floor : float, optional
        Smallest sensor noise std assumed, relative to each reading's passive RMS, >= 0
        (0 only with noisy sensors).

    The filter of each env of a batch restarts at ``episode_start`` (or :meth:`reset`)
    from ``z_hat = 0``, the prior mean (the car starts at rest, the road's phases are
    uniform). It remembers the force it commanded, as the env applies it (clipped to
    ``max_force`` after the float32 action), to remove ``Du[0] u_{k-1}`` from the next
    reading: feed it every step's observation and apply its actions unchanged.
    """

    name = "sensor_lqg"
    obs_modes = ("sensors",)

    def __init__(
        self,
        config: EnvConfig,
        *,
        road_time_constant: float | None = None,
        noise_floor: float = DEFAULT_NOISE_FLOOR,
    ) -> None:
        super().__init__(config)
        self.road_time_constant, self.noise_floor = check_filter_options(
            config, road_time_constant, noise_floor
        )
        self.design = _design(config, self.road_time_constant, self.noise_floor)
        d = self.design
        self._L_T, self._H_x_T = d["L_T"], d["H_x_T"]
        self._F_xx_T, self._F_xw_T, self._B_x = d["F_xx_T"], d["F_xw_T"], d["B_x"]
        self._c, self._s, self._K_z = d["rot_c"], d["rot_s"], d["K_z"]
        self._acc_force = float(d["acc_force"])
        self._m = config.n_harmonics
        self._z = np.zeros((1, 4 + 2 * self._m))  # prior estimate of the coming reading
        self._u = np.zeros(1)  # force applied over the previous step (N)
        self._z_post = np.zeros_like(self._z)  # estimate after the last reading

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        self._resize(obs.shape[0])
        z = self._z
        # Measurement update with the reading of this step (its force term is known).
        predicted = z[:, :4] @ self._H_x_T
        predicted[:, 0] += self._acc_force * self._u
        z = z + (obs - predicted) @ self._L_T
        self._z_post = z
        force = -(z @ self._K_z)
        u = applied_force(force, self.config.max_force)
        # Time update to the next step start: the car, then the road's rotation.
        car = z[:, :4] @ self._F_xx_T + z[:, 4:] @ self._F_xw_T + np.outer(u, self._B_x)
        self._z, self._u = filter_time_update(z, car, self._c, self._s), u
        return force

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(obs_mode={self.config.obs_mode!r}, "
            f"road_time_constant={self.road_time_constant:g}, noise_floor={self.noise_floor:g})"
        )
