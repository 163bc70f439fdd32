"""The steady-state Kalman filter numerics every sensor LQG shares.

The filter model of :mod:`baselines.observer` (the car or vehicle and the road
exosystem, each harmonic a narrow-band Gauss-Markov process) is solved here: the filter
Riccati equation by the structure-preserving doubling algorithm (:func:`filter_riccati`,
with Newton refinement), the per-step time update of the road's harmonics
(:func:`filter_time_update`), the force as the env applies it (:func:`applied_force`), the
per-env estimate of a policy (:class:`SensorFilterState`), the design cache and the option
checks. See :mod:`baselines.observer` for the filter's road model and its measured costs.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.riccati import frozen

FloatArray = npt.NDArray[np.float64]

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

    def _start_estimate(self, nz: int, n_inputs: int) -> None:
        """One env's estimate before its first reading: ``z_hat = 0``, no force applied."""
        self._z = np.zeros((1, nz))  # prior estimate of the coming reading (scaled)
        self._u = np.zeros((1, n_inputs))  # force applied over the last step, N
        self._z_post = np.zeros_like(self._z)

    def _act_on_estimate(self, z: FloatArray, n: int, max_forces: Any) -> FloatArray:
        """The law on ``z``, the estimate after this step's reading (``n`` vehicle states),
        then the filter's time update with the force the env applies; the forces."""
        d = self.design
        self._z_post = z
        force = -(z @ d["K_z_T"])
        u = applied_force(force, max_forces)
        car = z[:, :n] @ d["F_xx_T"] + z[:, n:] @ d["F_xw_T"] + u @ d["B_x_T"]
        self._z, self._u = filter_time_update(z, car, d["rot_c"], d["rot_s"]), u
        return force

    def __repr__(self) -> str:
        vehicle = self.vehicle.name  # type: ignore[attr-defined]
        tau, floor = self.road_time_constant, self.noise_floor  # type: ignore[attr-defined]
        return (
            f"{type(self).__name__}(vehicle={vehicle!r}, road_time_constant={tau:g}, "
            f"noise_floor={floor:g})"
        )

    def applied(self, force: FloatArray) -> None:
        """Tell the filter the force (B, m) in N the env applied over the last step, when it
        was not this law's own command (a residual agent's action added to it).

        The filter predicted the coming reading with its own clipped command; this moves
        that prediction by the difference (the car's part is linear in the force), so the
        estimate follows the car that was driven. With the law's own command, nothing
        changes.
        """
        u = np.asarray(force, dtype=float).reshape(self._u.shape)
        n = self.design["B_x_T"].shape[1]
        self._z[:, :n] += (u - self._u) @ self.design["B_x_T"]
        self._u = u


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
