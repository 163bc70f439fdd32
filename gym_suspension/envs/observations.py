"""Observations of the vehicle family: one batched function for the single and vector env.

Every function takes B vehicles on a trailing axis; the single env passes B = 1. See
:mod:`gym_suspension.envs.env` for what each mode holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.options import OBS_LIMIT
from gym_suspension.envs.reset_road import configured_scenario, road_bound

FloatArray = npt.NDArray[np.float64]


def observation_space(config: VehicleConfig) -> spaces.Box:
    """Box with finite bounds for ``config.obs_mode``: +-OBS_LIMIT, the road bound, [-1, 1]."""
    v = config.description
    n, h, tracks = v.n_states, config.n_harmonics, v.n_tracks
    bound = road_bound(config, configured_scenario(config)) / config.road_rms * (1 + 1e-6)
    if config.obs_mode == "sensors":
        high = np.full(2 * v.n_inputs, OBS_LIMIT)
    elif config.obs_mode == "full":
        high = np.concatenate([np.full(n, OBS_LIMIT), np.ones(2 * h * tracks)])
    elif config.obs_mode == "preview":
        high = np.concatenate(
            [np.full(n, OBS_LIMIT), np.full(config.preview_offsets.size * tracks, bound)]
        )
    else:
        high = np.full(n, OBS_LIMIT)
        if config.road_in_state_obs:
            high = np.concatenate([high, np.full(v.n_contacts, bound)])
    high = high.astype(np.float32)
    return spaces.Box(-high, high, dtype=np.float32)


@dataclass(frozen=True)
class ObservationInputs:
    """What an observation of B vehicles reads besides their state.

    ``last_force`` (m, B) N; ``heights`` (q, B) the road under the contacts now;
    ``preview`` (B, P * n_tracks) float32 scaled heights ahead, or None; ``phases``
    (n_tracks, h, B) rad; ``time`` (B,) s.
    """

    last_force: FloatArray
    heights: FloatArray
    preview: npt.NDArray[np.float32] | None
    phases: FloatArray
    time: FloatArray


def observe(
    config: VehicleConfig, x: FloatArray, inputs: ObservationInputs, rng: np.random.Generator
) -> npt.NDArray[np.float32]:
    """(B, dim) float32 observations of B vehicles in state ``x`` (n, B)."""
    c = config
    if c.obs_mode == "sensors":
        return sensor_observation(c, x, inputs.last_force, rng)
    # Times the reciprocals, not divided: the compiled step multiplies, and both must round
    # alike (the single env's steps come from it, its resets from here).
    inv_scale = (1.0 / c.vehicle_rms["states"])[:, None]
    state = np.clip(x * inv_scale, -OBS_LIMIT, OBS_LIMIT).T
    if c.obs_mode == "state":
        if not c.road_in_state_obs:
            return state.astype(np.float32)
        heights = inputs.heights * (1.0 / c.road_rms)
        return np.concatenate([state, heights.T], axis=1).astype(np.float32)
    if c.obs_mode == "preview":
        return np.concatenate([state.astype(np.float32), inputs.preview], axis=1)
    angles = inputs.time[None, None, :] * c.frequencies[None, :, None] + inputs.phases
    features = np.concatenate([np.sin(angles), np.cos(angles)], axis=1)  # (tracks, 2h, B)
    features = features.transpose(2, 0, 1).reshape(x.shape[1], -1)
    return np.concatenate([state, features], axis=1).astype(np.float32)


def sensor_observation(
    config: VehicleConfig, x: FloatArray, last_force: FloatArray, rng: np.random.Generator
) -> npt.NDArray[np.float32]:
    """Body acceleration above each actuator and each suspension deflection, scaled.

    The acceleration includes the force just applied; suspension deflections carry no
    road term. Gaussian noise of ``sensor_noise`` (SI std) is drawn from ``rng``.
    """
    v = config.description
    susp = v.outputs_of_kind("susp_defl")
    Ca, Da = v.body_acc_at_actuators
    acc = Ca @ x + Da @ last_force
    defl = v.C[susp] @ x
    std = config.sensor_noise
    if std[0] > 0.0:
        acc = acc + rng.normal(0.0, std[0], size=acc.shape)
    if std[1] > 0.0:
        defl = defl + rng.normal(0.0, std[1], size=defl.shape)
    rms = config.vehicle_rms
    raw = np.concatenate([acc / rms["sensor_acc"][:, None], defl / rms["outputs"][susp][:, None]])
    return np.clip(raw.T, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)
