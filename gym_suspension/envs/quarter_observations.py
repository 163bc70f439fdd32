"""The quarter car's observation layout, as its analytic baselines decode it.

The observations themselves are the vehicle family's
(:func:`gym_suspension.envs.observations.observe`, one function for the single and the
vector env); for the quarter car (four states, one actuator, one contact, one track) they
are, every entry O(1) on the configured road:

- ``state``: ``x / s`` with ``s`` the passive car's RMS of each state on this road.
- ``preview``: ``state`` then road heights at distances 0, d, ..., preview_distance ahead
  of the wheel, divided by the road's RMS height.
- ``full``: ``state`` then the exosystem state normalised per harmonic,
  ``xi_j / a_j = sin(w_j t + theta_j)`` and ``dxi_j / (a_j w_j) = cos(w_j t + theta_j)``.
- ``sensors``: body acceleration (with the force just applied) and suspension deflection,
  divided by their passive RMS, plus optional Gaussian noise.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.quarter_config import EnvConfig

FloatArray = npt.NDArray[np.float64]


def observation_size(config: EnvConfig) -> int:
    """Entries of one observation of the quarter car in ``config.obs_mode``."""
    mode = config.obs_mode
    if mode == "state":
        return 4
    if mode == "preview":
        return 4 + config.preview_points + 1
    if mode == "full":
        return 4 + 2 * config.n_harmonics
    return 2


def state_scale(config: EnvConfig) -> FloatArray:
    """(4,) the passive car's RMS of each state: the ``state`` observation's units."""
    return config.passive_rms[:4]


def unscale_full(obs: npt.ArrayLike, config: EnvConfig) -> tuple[FloatArray, FloatArray]:
    """Invert the ``full`` observation: (x (n, 4) in SI, w (n, 2m) in m and m/s)."""
    o = np.atleast_2d(np.asarray(obs, dtype=float))
    m = config.n_harmonics
    x = o[:, :4] * state_scale(config)
    xi = o[:, 4 : 4 + m] * config.amplitudes
    dxi = o[:, 4 + m :] * (config.amplitudes * config.frequencies)
    return x, np.concatenate([xi, dxi], axis=1)
