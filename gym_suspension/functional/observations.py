"""The JAX env's observations: the maps of :mod:`gym_suspension.envs.observations`.

Every observation is float32, as the numpy env's (its observation space): computed in the
default precision and cast at the end, so under ``jax_enable_x64`` the same state gives
the numpy env's float32 numbers.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from gym_suspension.functional.export import FunctionalParams
from gym_suspension.functional.pytrees import EnvState


def table_row(state: EnvState, params: FunctionalParams) -> jax.Array:
    """(cols,) the road tables' row of step ``state.k`` (the period repeats)."""
    return state.tables[state.k % params.n_period]


def scaled_state(x: jax.Array, params: FunctionalParams) -> jax.Array:
    """(n,) ``x`` over the passive vehicle's RMS of each state, clipped to +-obs_limit."""
    limit = params.obs_limit
    return jnp.clip(x * params.inv_state_scale, -limit, limit)


def harmonic_features(state: EnvState, params: FunctionalParams) -> jax.Array:
    """(n_tracks * 2h,) per track ``sin(w_j t + theta_j)``, then ``cos(...)``.

    ``w_j t_k = 2 pi ((b_j k) mod P) / P`` in integers: exact at any k, where ``w_j k dt``
    in float32 would lose ~1e-4 rad by the end of a 2000-step road.
    """
    p = params
    turns = (p.bins * (state.k % p.n_period)) % p.n_period  # (h,) whole steps of the period
    angles = (2.0 * math.pi / p.n_period) * turns.astype(state.phases.dtype) + state.phases
    return jnp.concatenate([jnp.sin(angles), jnp.cos(angles)], axis=1).reshape(-1)


def sensor_readings(state: EnvState, key: jax.Array, params: FunctionalParams) -> jax.Array:
    """(m + ns,) body acceleration above each actuator (with the last force) and each
    suspension deflection, plus Gaussian noise ``sensor_noise`` (SI std), over their RMS."""
    p = params
    acc = p.Ca @ state.x + p.Da @ state.last_force
    defl = p.C[jnp.asarray(p.susp)] @ state.x
    key_acc, key_defl = jax.random.split(key)
    acc = acc + p.sensor_noise[0] * jax.random.normal(key_acc, acc.shape, acc.dtype)
    defl = defl + p.sensor_noise[1] * jax.random.normal(key_defl, defl.shape, defl.dtype)
    raw = jnp.concatenate([acc / p.sensor_acc_rms, defl / p.susp_rms])
    return jnp.clip(raw, -p.obs_limit, p.obs_limit)


def observe(state: EnvState, key: jax.Array, params: FunctionalParams) -> jax.Array:
    """(obs_dim,) float32 observation of ``state`` (``key``: the sensors' noise)."""
    p = params
    if p.obs_mode == "sensors":
        return sensor_readings(state, key, p).astype(jnp.float32)
    scaled = scaled_state(state.x, p)
    if p.obs_mode == "state" and not p.road_in_state_obs:
        return scaled.astype(jnp.float32)
    if p.obs_mode == "full":
        extra = harmonic_features(state, p)
    else:
        row, n, q = table_row(state, p), p.n_states, p.n_contacts
        extra = row[n : n + q] if p.obs_mode == "state" else row[n + 2 * q :]
        extra = extra / p.road_rms
    return jnp.concatenate([scaled.astype(jnp.float32), extra.astype(jnp.float32)])
