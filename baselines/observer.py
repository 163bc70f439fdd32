"""LQG from the ``sensors`` observation of any vehicle of the family.

The ``sensors`` observation (:func:`gym_suspension.envs.observations.sensor_observation`)
holds, over their passive RMS and with optional Gaussian noise, the vertical body
acceleration above each actuator, ``Ca x_k + Da u_{k-1}`` (with the force applied over the
previous step; the road acts on the wheels only), and each suspension deflection
``Cs x_k``. :class:`SensorLQGPolicy` estimates the vehicle's state and the road's
exosystem state from them with a steady-state Kalman filter and applies the discrete
full-information law of the vehicle (:func:`baselines.control.
discrete_full_information`, road-height cost terms included) to the estimate: the LQG
controller of that information by certainty equivalence (for the quarter car: the
body acceleration ``C[0] x_k + Du[0] u_{k-1}`` and the suspension deflection ``x1``).

Road model: one exosystem per track, the contacts' delays inside it
------------------------------------------------------------------------
The filter's road is :func:`baselines.control.vehicle_exosystem`: per track, the
harmonic exosystem of the front road, ``w = [xi_(t, j); dxi_(t, j)]`` (2 h n_tracks
entries), and contact c's road is its track's front road ``tau_c = offset_c / speed``
earlier, a phase per harmonic inside ``Gamma`` (``d_k = Gamma w_k``). This is chosen over
a shaping filter per contact because it is exact for the env's road: a rear contact's road
*is* the front's, delayed, and a per-contact filter would model the two as independent (or
need a delay line of ``tau / dt`` states per contact), losing the wheelbase correlation
that lets the sensors at the front wheels tell the filter what the rear wheels will meet.
It is also the model the full-information law is designed on, so the estimate feeds its
gain ``Kw`` directly. The road itself is deterministic given its phases, but then a
steady-state filter is not well posed (the exosystem is undamped): it would eventually
stop listening to the sensors. The filter therefore treats each harmonic as a narrow-band
Gauss-Markov process whose phase and amplitude decorrelate with the time constant ``tau``
(default: one episode, ``road_length / speed``, i.e. what the filter learns about the
road stays valid for about one pass); ``Phi`` preserves ``Sigma``, so this process has the
true prior covariance at every step (``tau -> inf`` would be the exact exosystem):

    z = [x; w],  x_{k+1} = Ad x_k + Bd u_k + Gamma w_k,   w_{k+1} = rho Phi w_k + e_k,
    E[e e'] = (1 - rho^2) Sigma,   y_k = [Ca x_k + Da u_{k-1};  Cs x_k] + v_k,

``Sigma`` the prior covariance of the random phases, ``diag(a_j^2 / 2)`` and
``diag((a_j w_j)^2 / 2)`` per track; for ``track_coherence=1`` the filter holds one road
for both tracks (``w = [w_f; w_f]``: ``Gamma`` and ``Kw`` summed over the tracks), since a
second copy of it would be unobservable noise-free. The Riccati equation is solved in the
scaled units of the ``state``/``full`` observations by :func:`baselines.kalman.filter_riccati`
(the structure-preserving doubling algorithm; designs are cached per model and noise).

Measurement noise is the configured ``sensor_noise`` (acceleration std, deflection std;
SI), floored at ``noise_floor`` times the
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
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.control import (
    DynamicLaw,
    discrete_full_information,
    estimator_law,
    vehicle_exosystem,
)
from baselines.kalman import (
    DEFAULT_NOISE_FLOOR,
    STATE_NOISE,
    SensorFilterState,
    cache_design,
    check_filter_options,
    filter_riccati,
    single_blas_thread,
)
from baselines.policies import BaselinePolicy
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.physics.exact import exosystem_transition

FloatArray = npt.NDArray[np.float64]

_design_cache: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}


def state_units(rms: FloatArray) -> FloatArray:
    """The filter's state units: the passive RMS, or for a state the road does not excite
    (the full car's roll on identical tracks, RMS ~1e-17) the median RMS instead, which
    keeps the scaled filter model well conditioned."""
    rms = np.asarray(rms, dtype=float)
    return np.where(rms > 1e-9 * rms.max(), rms, np.median(rms))


def sensor_matrices(config: VehicleConfig) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(Hx (p, n), Hu (p, m), scale (p,))`` of the ``sensors`` reading, in SI.

    The reading of step k is ``(Hx x_k + Hu u_{k-1}) / scale`` (plus noise): the body
    accelerations above the actuators, then the suspension deflections.
    """
    v = config.description
    susp = list(v.outputs_of_kind("susp_defl"))
    Ca, Da = v.body_acc_at_actuators
    Hx = np.vstack([Ca, v.C[susp]])
    Hu = np.vstack([Da, np.zeros((len(susp), v.n_inputs))])
    rms = config.vehicle_rms
    scale = np.concatenate([rms["sensor_acc"], rms["outputs"][susp]])
    return Hx, Hu, scale


def _design_key(
    config: VehicleConfig,
    tau: float,
    V: FloatArray,
    Hx: FloatArray,
    Hu: FloatArray,
    scale: FloatArray,
    sensor_scale: FloatArray,
    heights: bool,
) -> tuple[Any, ...]:
    """The cache key of a design: its options and the bytes of every matrix it is built from."""
    model = config.vehicle_model
    return (
        tau,
        V.tobytes(),
        heights,
        bool(config.coherent_tracks),
        *(np.ascontiguousarray(a).tobytes() for a in (model.Ad, model.Bd, model.Q, model.N,
                                                      model.R, model.Sxr, model.Sur)),
        model.gains.tobytes(),
        Hx.tobytes(),
        Hu.tobytes(),
        scale.tobytes(),
        sensor_scale.tobytes(),
    )  # fmt: skip


def _filter_road_expansion(config: VehicleConfig, n_exo_harmonics: int, T: int) -> FloatArray:
    """The map ``w = expand @ w_f`` from the filter's road to the exosystem's.

    The filter's road w_f is every track's own (independent tracks: the identity), or the
    one road under both (identical tracks: the tracks' columns summed).
    """
    expand = np.eye(n_exo_harmonics * 2)
    if config.description.n_tracks > T:
        h = config.n_harmonics
        copies = np.kron(np.ones((config.description.n_tracks, 1)), np.eye(h))
        expand = np.kron(np.eye(2), copies)
    return expand


def _scaled_filter_model(
    config: VehicleConfig,
    Gamma: FloatArray,
    Hx: FloatArray,
    Hw: FloatArray | None,
    exo_w: FloatArray,
    rho: float,
    scale: FloatArray,
    sensor_scale: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(F, H, W)``: the filter's transition, measurement and process noise, scaled units.

    ``Hx`` (p, n) and ``Hw`` (p, 2M, or None for 0) the reading's terms in the car's state
    and the filter's road (SI)."""
    model = config.vehicle_model
    n = config.description.n_states
    M = exo_w.size
    nz = n + 2 * M
    inv = 1.0 / scale
    F = np.zeros((nz, nz))
    F[:n, :n] = model.Ad
    F[:n, n:] = Gamma
    F[n:, n:] = rho * exosystem_transition(exo_w, config.dt)
    F = inv[:, None] * F * scale[None, :]
    H = np.zeros((Hx.shape[0], nz))
    H[:, :n] = Hx
    if Hw is not None:
        H[:, n:] = Hw
    H = H * scale[None, :] / sensor_scale[:, None]
    road = 0.5 * (1.0 - rho**2) * np.eye(M)
    W = np.zeros((nz, nz))
    W[:n, :n] = STATE_NOISE**2 * np.eye(n)
    W[n : n + M, n : n + M] = W[n + M :, n + M :] = road
    return F, H, W


def _sensor_noise_covariance(
    config: VehicleConfig, n_readings: int, sensor_scale: FloatArray, floor: float
) -> FloatArray:
    """``V``: the configured sensor noise in scaled units, floored at ``floor``."""
    noise = np.asarray(config.sensor_noise, dtype=float)
    n_acc = config.description.n_inputs
    std_si = np.concatenate([np.full(n_acc, noise[0]), np.full(n_readings - n_acc, noise[1])])
    std = np.maximum(std_si / sensor_scale, floor)
    return np.diag(std**2)


def _per_step_pieces(
    config: VehicleConfig,
    design: dict[str, np.ndarray],
    Hu: FloatArray,
    exo_w: FloatArray,
    rho: float,
) -> dict[str, np.ndarray]:
    """The contiguous transposed blocks and rotation terms the policy's step multiplies by."""
    n = config.description.n_states
    F, H, L, K_z = design["F"], design["H"], design["L"], design["K_z"]
    inv = 1.0 / design["scale"]
    sensor_scale = design["sensor_scale"]
    c, s = np.cos(exo_w * config.dt), np.sin(exo_w * config.dt)
    return {
        "L_T": np.ascontiguousarray(L.T),
        "H_x_T": np.ascontiguousarray(H[:, :n].T),
        "H_u_T": np.ascontiguousarray((Hu / sensor_scale[:, None]).T),
        "F_xx_T": np.ascontiguousarray(F[:n, :n].T),
        "F_xw_T": np.ascontiguousarray(F[:n, n:].T),
        "B_x_T": np.ascontiguousarray((inv[:n, None] * config.vehicle_model.Bd).T),
        "K_z_T": np.ascontiguousarray(K_z.T),
        "rot_c": rho * c,
        "rot_s": rho * s,
    }


def sensor_lqg_design(
    config: VehicleConfig,
    road_time_constant: float | None = None,
    noise_floor: float = DEFAULT_NOISE_FLOOR,
) -> dict[str, np.ndarray]:
    """Filter and law of :class:`SensorLQGPolicy` in scaled units (cached).

    Keys: ``F``, ``H``, ``W``, ``V`` (the filter model), ``P`` (one-step prediction error
    covariance), ``L`` (nz, p) measurement gain, ``K_z`` (m, nz) the law on the scaled
    estimate, ``scale`` (nz,), ``sensor_scale`` (p,), ``iterations``; the rest are the
    per-step pieces.
    """
    tau, floor = check_filter_options(config, road_time_constant, noise_floor)
    Hx, Hu, sensor_scale = sensor_matrices(config)
    V = _sensor_noise_covariance(config, Hx.shape[0], sensor_scale, floor)
    return road_filter_design(config, tau, Hx, Hu, sensor_scale, V)


def road_filter_design(
    config: VehicleConfig,
    tau: float,
    Hx: FloatArray,
    Hu: FloatArray,
    sensor_scale: FloatArray,
    V: FloatArray,
    heights: bool = False,
) -> dict[str, np.ndarray]:
    """The steady-state Kalman filter over ``[x; w]`` of a reading, and the law on it (cached).

    The reading of step k is ``(Hx x_k + Hu u_{k-1} + heights r_k) / sensor_scale`` plus
    noise of covariance ``V`` (in those units): ``Hx`` (p, n), ``Hu`` (p, m) SI; with
    ``heights`` its last q entries also hold the road heights under the contacts
    (``r_k = H w_k`` of the filter's road). The road model is the module docstring's, with
    ``rho = exp(-dt / tau)``; keys as :func:`sensor_lqg_design`'s.
    """
    model, v = config.vehicle_model, config.description
    T = 1 if config.coherent_tracks else v.n_tracks  # identical tracks: one road
    amps = np.tile(config.amplitudes, T)
    exo_w = np.tile(config.frequencies, T)
    scale = np.concatenate([state_units(config.vehicle_rms["states"]), amps, amps * exo_w])
    key = _design_key(config, tau, V, Hx, Hu, scale, sensor_scale, heights)
    if key in _design_cache:
        return _design_cache[key]
    exo = vehicle_exosystem(model)
    law = discrete_full_information(model, exo)
    expand = _filter_road_expansion(config, exo.n_harmonics, T)
    Gamma, Kw = exo.Gamma @ expand, law.Kw @ expand
    Hw = None
    if heights:
        Hw = np.zeros((Hx.shape[0], expand.shape[1]))
        Hw[-v.n_contacts :] = exo.heights @ expand
    rho = float(np.exp(-config.dt / tau))
    F, H, W = _scaled_filter_model(config, Gamma, Hx, Hw, exo_w, rho, scale, sensor_scale)
    with single_blas_thread():
        P, iterations = filter_riccati(F, H, W, V)
    S = H @ P @ H.T + V
    L = np.linalg.solve(S, H @ P).T  # z_post = z_prior + L (y - y_prior)
    K_z = np.hstack([law.K, Kw]) * scale[None, :]
    design = {
        "F": F,
        "H": H,
        "W": W,
        "V": V,
        "P": P,
        "L": L,
        "K_z": K_z,
        "scale": scale,
        "sensor_scale": sensor_scale,
        "iterations": np.array(iterations),
    }
    design.update(_per_step_pieces(config, design, Hu, exo_w, rho))
    return cache_design(_design_cache, key, design)


def filter_dynamic_law(
    config: VehicleConfig, design: dict[str, np.ndarray], Mx: FloatArray, Mr: FloatArray
) -> DynamicLaw:
    """The :class:`baselines.control.DynamicLaw` of a :func:`road_filter_design`: the
    reading ``Mx x + Mr r`` in the filter's units, the force ``-K_z z_post``."""
    n, m = config.description.n_states, config.description.n_inputs
    F = design["F"]
    B = np.zeros((F.shape[0], m))
    B[:n] = config.vehicle_model.Bd / design["scale"][:n, None]
    return estimator_law(F, design["H"], design["L"], design["K_z"], B, Mx, Mr)


class SensorLQGPolicy(SensorFilterState, BaselinePolicy):
    """LQG on the ``sensors`` observation of a vehicle: Kalman filter over ``[x; w]``.

    ``u_k = -K x_hat_k - Kw w_hat_k`` with the vehicle's stationary discrete
    full-information gains and ``[x_hat; w_hat]`` the filtered estimate after the reading
    of step k (module docstring).

    Parameters
    ----------
    env : gymnasium.Env, its unwrapped env, VehicleConfig or EnvConfig
        A vehicle env with ``obs_mode="sensors"`` (or its config). The filter and the law
        use its nominal vehicle.
    road_time_constant : float, optional
        ``tau`` (s) of the filter's road model, finite and > 0; default the episode duration.
    noise_floor : float, optional
        Smallest sensor noise std assumed, relative to each reading's passive RMS, >= 0
        (0 only with noisy sensors).

    The filter of each env of a batch restarts at ``episode_start`` (or :meth:`reset`) from
    ``z_hat = 0`` (the prior mean: the phases are uniform, the vehicle at rest on a road of
    mean height 0). It remembers the force the env applied (its command clipped to
    ``max_force`` through the float32 action) to remove ``Da u_{k-1}`` from the next
    reading: feed it every step's observation and apply its actions unchanged.

    ``state_estimate`` is ``[x_hat; w_hat]`` (B, n + 2M) in SI: ``w_hat`` the filter's
    road, every track's (M = h n_tracks harmonics), or with identical tracks the one road
    under both (M = h).
    """

    name = "sensor_lqg"
    obs_modes = ("sensors",)

    def __init__(
        self,
        env: Any,
        *,
        road_time_constant: float | None = None,
        noise_floor: float = DEFAULT_NOISE_FLOOR,
    ) -> None:
        super().__init__(env)
        self.road_time_constant, self.noise_floor = check_filter_options(
            self.config, road_time_constant, noise_floor
        )
        self.design = sensor_lqg_design(self.config, self.road_time_constant, self.noise_floor)
        d = self.design
        self._n = self.vehicle.n_states
        self._start_estimate(self._n + 2 * d["rot_c"].size, self.vehicle.n_inputs)

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        self._resize(obs.shape[0])
        d, n = self.design, self._n
        z = self._z
        predicted = z[:, :n] @ d["H_x_T"] + self._u @ d["H_u_T"]
        z = z + (obs - predicted) @ d["L_T"]
        return self._act_on_estimate(z, n, self._max_forces)

    @property
    def dynamic_law(self) -> DynamicLaw:
        """The filter and its law as a :class:`baselines.control.DynamicLaw` (the prior
        estimate its state; forces unclipped), for
        :func:`baselines.control.dynamic_stationary_cost`."""
        d = self.design
        Hx, _, sensor_scale = sensor_matrices(self.config)
        Mr = np.zeros((Hx.shape[0], self.vehicle.n_contacts))
        return filter_dynamic_law(self.config, d, Hx / sensor_scale[:, None], Mr)


__all__ = [
    "SensorLQGPolicy",
    "filter_dynamic_law",
    "road_filter_design",
    "sensor_lqg_design",
    "sensor_matrices",
    "state_units",
]
