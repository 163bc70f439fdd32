"""The episode's road on the device: phases from ``jax.random``, tables by one inverse FFT.

The same sums as :func:`gym_suspension.physics.discrete.vehicle_inputs`: track t's road
velocity has the complex harmonic coefficients ``V_tj = a_j w_j e^{i theta_tj}``; the
exact per-step input is ``d_k = Re(sum_j sum_t V_tj g_jt e^{i w_j t_k})``, the height
under contact c is ``V e^{-i w tau_c} / (i w)``, its velocity ``V e^{-i w tau_c}``, the
previewed heights ``V e^{i w tau} / (i w)``. Every harmonic sits on bin ``b_j`` of the
period's grid (``w_j = b_j 2 pi / (P dt)``), so one period of every series is
``irfft(spectrum, P, norm="forward")`` with half of each coefficient in its bin, as
numpy's :func:`gym_suspension.road.random_phase.harmonic_series` computes it.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from gym_suspension.functional.export import FunctionalParams


def draw_phases(key: jax.Array, params: FunctionalParams) -> jax.Array:
    """(n_tracks, h) phases uniform on [0, 2 pi) (rad): one draw per track, or one shared.

    The distribution of :func:`gym_suspension.physics.discrete.draw_track_phases` (not its
    numbers: those come from numpy's generator).
    """
    p = params
    dtype = p.frequencies.dtype
    if p.coherent_tracks or p.n_tracks == 1:
        one = jax.random.uniform(key, (p.n_harmonics,), dtype, 0.0, 2.0 * math.pi)
        return jnp.broadcast_to(one, (p.n_tracks, p.n_harmonics))
    return jax.random.uniform(key, (p.n_tracks, p.n_harmonics), dtype, 0.0, 2.0 * math.pi)


def road_coefficients(phases: jax.Array, params: FunctionalParams) -> jax.Array:
    """(h, cols) complex harmonic coefficients of the table columns (see FunctionalParams)."""
    p = params
    vel = (p.amplitudes * p.frequencies) * jnp.exp(1j * phases)  # (tracks, h), m/s
    inv_iw = (-1j / p.frequencies)[:, None]  # velocity -> height: 1 / (i w)
    tracks = jnp.asarray(p.tracks)
    contact_vel = vel[tracks].T * p.contact_phase  # (h, q)
    disturbance = jnp.einsum("th,hnt->hn", vel, p.gains)  # (h, n)
    columns = [disturbance, contact_vel * inv_iw, contact_vel]
    if p.n_preview:
        ahead = (vel.T * inv_iw)[:, None, :] * p.preview_shift[:, :, None]  # (h, P, tracks)
        columns.append(ahead.reshape(p.n_harmonics, p.n_preview * p.n_tracks))
    return jnp.concatenate(columns, axis=1)


def road_tables(phases: jax.Array, params: FunctionalParams) -> jax.Array:
    """(n_period, cols) one road period of every table column (real, default float).

    Row k holds step k's values (k mod P: the road repeats with its period, so step P,
    the one after the last, reads row 0 as numpy's wrapped row does).
    """
    p = params
    coefficients = road_coefficients(phases, params)
    spectrum = jnp.zeros((p.n_period // 2 + 1, coefficients.shape[1]), coefficients.dtype)
    # norm="forward" sums the Hermitian spectrum without 1/P: half of each coefficient
    # in its bin gives Re(sum_j c_j e^{i w_j t_k}).
    spectrum = spectrum.at[p.bins].add(0.5 * coefficients)
    return jnp.fft.irfft(spectrum, n=p.n_period, axis=0, norm="forward")
