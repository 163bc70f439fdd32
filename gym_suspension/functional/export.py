"""The arrays the JAX env runs on, exported once from the numpy side (no jax here).

:func:`functional_params` reads a :class:`~gym_suspension.envs.config.VehicleConfig`
(its exact discrete :class:`~gym_suspension.physics.discrete.VehicleModel`, observation
units and road spectrum) into a frozen :class:`FunctionalParams`: numpy arrays (the
pytree's leaves) and a few static sizes and switches (its metadata, which fix shapes and
branches under ``jax.jit``). The JAX side (:mod:`gym_suspension.functional.pytrees`)
registers the class as a pytree and moves the leaves to the device; nothing there
recomputes a matrix, so there is one physics.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.options import OBS_LIMIT
from gym_suspension.road.random_phase import fft_period

FloatArray = npt.NDArray[np.float64]


def static(default: Any = dataclasses.MISSING) -> Any:
    """A field that is pytree metadata (hashable, fixed under jit), not a leaf."""
    return field(default=default, metadata={"static": True})


@dataclass(frozen=True, eq=False)
class FunctionalParams:
    """Everything one JAX env step needs; leaves are arrays, ``static`` fields metadata.

    Road tables (built at reset, :mod:`gym_suspension.functional.road`) have one row per
    step of the road's period ``n_period`` and the columns ``[d (n), r (q), p (q),
    preview (n_preview * n_tracks)]``: the exact per-step input, the road height and
    velocity under each contact (m, m/s) and the previewed heights (m, point-major).

    Shapes: n states, m actuators, q contacts, p outputs, ns suspension outputs, h
    harmonics, T tracks. Units as in :class:`~gym_suspension.physics.discrete.VehicleModel`
    (SI, forces in N, frequencies in rad/s, ``dt`` in s).
    """

    # ----- static: sizes and switches ------------------------------------------------------
    vehicle: str = static()
    obs_mode: str = static()
    actuator: str = static()  # "ideal", "lag" or "semi_active"
    damper_command: str = static()  # semi-active: "damping" or "force" (what the action sets)
    n_steps: int = static()  # steps of an episode (truncation)
    n_period: int = static()  # rows of the road tables: the FFT grid's period
    n_states: int = static()
    n_inputs: int = static()
    n_contacts: int = static()
    n_tracks: int = static()
    n_harmonics: int = static()
    n_preview: int = static()  # preview points per track (0 outside obs_mode="preview")
    tracks: tuple[int, ...] = static()  # (q,) the track of each contact
    susp: tuple[int, ...] = static()  # (ns,) rows of the suspension deflection outputs
    coherent_tracks: bool = static()
    road_in_state_obs: bool = static()
    terminate_on_bump_stop: bool = static()
    terminate_on_liftoff: bool = static()
    obs_dim: int = static()
    # ----- leaves: the discrete model and the cost -------------------------------------
    dt: FloatArray  # () s
    Ad: FloatArray  # (n, n)
    Bd: FloatArray  # (n, m)
    C: FloatArray  # (p, n)
    Du: FloatArray  # (p, m)
    Dr: FloatArray  # (p, q)
    W: FloatArray  # (p,) output weights
    force_weight: FloatArray  # () 1/N^2
    reward_scale: FloatArray  # ()
    max_forces: FloatArray  # (m,) N
    rattle_space: FloatArray  # () m
    Tx: FloatArray  # (q, n) tyre force
    Th: FloatArray  # (q, q)
    Tv: FloatArray  # (q, q)
    static_load: FloatArray  # (q,) N
    rest_map: FloatArray  # (n, q) x0 = M r0
    # [x'; y; tyre forces] = step_map @ [x; u; d; r; v]: the step's maps above side by
    # side (zeros elsewhere), one product per step instead of eight small ones.
    step_map: FloatArray  # (n + p + q, n + m + n + 2q)
    # ----- leaves: actuators ---------------------------------------------------------------
    damper_velocity: FloatArray  # (m, n)
    damping_range: FloatArray  # (2,) N s/m
    passive_damping: FloatArray  # (m,) N s/m, the dampers the semi-active ones replace (0 else)
    # ----- leaves: observations ------------------------------------------------------------
    inv_state_scale: FloatArray  # (n,)
    road_rms: FloatArray  # () m
    obs_limit: FloatArray  # ()
    Ca: FloatArray  # (m, n)
    Da: FloatArray  # (m, m)
    sensor_acc_rms: FloatArray  # (m,)
    susp_rms: FloatArray  # (ns,) m
    sensor_noise: FloatArray  # (2,) SI std
    # ----- leaves: the road spectrum ---------------------------------------------------------
    amplitudes: FloatArray  # (h,) m
    frequencies: FloatArray  # (h,) rad/s
    bins: npt.NDArray[np.int64]  # (h,)
    gains: npt.NDArray[np.complex128]  # (h, n, T)
    contact_phase: npt.NDArray[np.complex128]  # (h, q)
    preview_shift: npt.NDArray[np.complex128]  # (h, P)

    @property
    def max_steps_in_episode(self) -> int:
        """gymnax's name of the episode length (rejax's evaluation reads it)."""
        return self.n_steps

    def replace(self, **changes: Any) -> FunctionalParams:
        """A copy with ``changes`` (gymnax/flax's ``params.replace``)."""
        return dataclasses.replace(self, **changes)


STATIC_FIELDS = tuple(f.name for f in dataclasses.fields(FunctionalParams) if f.metadata)
ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(FunctionalParams) if not f.metadata)


def check_ported(config: VehicleConfig) -> int:
    """The road period ``P`` (steps) of ``config``, or a ValueError for what is numpy-only.

    Bump stops and unilateral tyres make the step event-driven (the exact piecewise
    integrator of :mod:`gym_suspension.physics.piecewise`); ``param_ranges`` rebuilds
    the discrete model every episode; a road off the FFT grid needs the direct sum; road
    scenarios and the ISO 2631 cost weighting are the numpy envs' too. None of these is in
    the JAX env.
    """
    if config.nonlinear:
        raise ValueError(
            "bump_stops=True and tire_contact='unilateral' are numpy-only: their exact "
            "event-driven step is not ported to the JAX env; use the numpy envs "
            "(gym_suspension/<Vehicle>-v0) for them, or leave bump_stops=False and "
            f"tire_contact='bilateral' (got bump_stops={config.bump_stops!r}, "
            f"tire_contact={config.tire_contact!r})"
        )
    if config.param_ranges is not None:
        raise ValueError(
            "param_ranges (domain randomisation) is numpy-only: the JAX env runs one "
            f"discrete model; got param_ranges={config.param_ranges!r}"
        )
    if config.road is not None or config.cost_weighting != "none":
        raise ValueError(
            "road scenarios and cost_weighting are numpy-only: the JAX env drives the random "
            f"road with the raw outputs' cost; got road={config.road!r}, "
            f"cost_weighting={config.cost_weighting!r}"
        )
    grid = fft_period(config.frequencies, config.dt)
    if grid is None or grid[0] != config.n_episode_steps:
        raise ValueError(
            "the JAX env synthesises the road by an inverse FFT over one road period: it "
            "needs road_length / (speed * dt) to be a whole number of steps P and "
            f"n_harmonics < P / 2; got road_length={config.road_length}, "
            f"speed={config.speed}, dt={config.dt}, n_harmonics={config.n_harmonics}"
        )
    return grid[0]


def functional_params(config: VehicleConfig) -> FunctionalParams:
    """The JAX env's parameters of ``config`` (numpy float64 leaves; see the class)."""
    n_period = check_ported(config)
    model, v, c = config.vehicle_model, config.description, config
    susp = v.outputs_of_kind("susp_defl")
    preview = c.obs_mode == "preview"
    offsets = c.preview_offsets if preview else np.zeros(0)
    rest = np.zeros((v.n_states, v.n_contacts))
    if np.any(v.Eh):  # LinearVehicle.at_rest_on: x0 = -A^-1 Eh r0
        rest = -np.linalg.solve(v.A, v.Eh)
    damping = c.damping_range if c.actuator == "semi_active" else (0.0, 0.0)
    passive = c.damper.passive_damping if c.damper is not None else np.zeros(v.n_inputs)
    Ca, Da = v.body_acc_at_actuators
    arrays: dict[str, Any] = {
        "dt": c.dt, "Ad": model.Ad, "Bd": model.Bd, "C": v.C, "Du": v.Du, "Dr": v.Dr,
        "W": model.W, "force_weight": model.weights.force, "reward_scale": c.reward_scale,
        "max_forces": c.max_forces, "rattle_space": c.rattle_space, "Tx": v.tire.Tx,
        "Th": v.tire.Th, "Tv": v.tire.Tv, "static_load": v.tire.static_load,
        "rest_map": rest, "damper_velocity": v.actuator_velocity, "damping_range": damping,
        "passive_damping": passive,
        "inv_state_scale": 1.0 / c.vehicle_rms["states"], "road_rms": c.road_rms,
        "obs_limit": OBS_LIMIT, "Ca": Ca, "Da": Da,
        "sensor_acc_rms": c.vehicle_rms["sensor_acc"],
        "susp_rms": c.vehicle_rms["outputs"][susp], "sensor_noise": c.sensor_noise,
        "amplitudes": c.amplitudes, "frequencies": model.frequencies,
        "bins": fft_period(c.frequencies, c.dt)[1],  # type: ignore[index]
        "gains": model.gains, "contact_phase": model.contact_phase,
        "preview_shift": np.exp(1j * np.multiply.outer(model.frequencies, offsets)),
    }  # fmt: skip
    arrays["step_map"] = step_map(model.Ad, model.Bd, v.C, v.Du, v.Dr, v.tire)
    leaves = {name: np.array(value) for name, value in arrays.items()}
    return FunctionalParams(
        vehicle=c.vehicle, obs_mode=c.obs_mode, actuator=c.actuator,
        damper_command=c.damper.command if c.damper is not None else "damping",
        n_steps=c.n_episode_steps, n_period=n_period, n_states=v.n_states,
        n_inputs=v.n_inputs, n_contacts=v.n_contacts, n_tracks=v.n_tracks,
        n_harmonics=c.n_harmonics, n_preview=offsets.size,
        tracks=tuple(int(t) for t in v.tracks), susp=tuple(int(i) for i in susp),
        coherent_tracks=c.coherent_tracks, road_in_state_obs=c.road_in_state_obs,
        terminate_on_bump_stop=c.terminate_on_bump_stop,
        terminate_on_liftoff=c.terminate_on_liftoff, obs_dim=obs_dim(config), **leaves,
    )  # fmt: skip


def step_map(Ad: FloatArray, Bd: FloatArray, C: FloatArray, Du: FloatArray, Dr: FloatArray,
             tire: Any) -> FloatArray:  # fmt: skip
    """``[x'; y; f] = M [x; u; d; r; v]``: the next state ``Ad x + Bd u + d``, the outputs
    ``C x + Du u + Dr r`` and the tyre forces ``Tx x + Th r + Tv v`` as one block matrix."""
    n, m = Bd.shape
    p, q = C.shape[0], Dr.shape[1]
    out = np.zeros((n + p + q, n + m + n + 2 * q))
    cols = np.cumsum([0, n, m, n, q, q])  # where x, u, d, r, v start
    blocks = [(0, 0, Ad), (0, 1, Bd), (0, 2, np.eye(n)), (1, 0, C), (1, 1, Du), (1, 3, Dr),
              (2, 0, tire.Tx), (2, 3, tire.Th), (2, 4, tire.Tv)]  # fmt: skip
    rows = np.cumsum([0, n, p, q])
    for i, j, block in blocks:
        out[rows[i] : rows[i + 1], cols[j] : cols[j + 1]] = block
    return out


def obs_dim(config: VehicleConfig) -> int:
    """Length of an observation of ``config`` (as the numpy env's observation space)."""
    v, c = config.description, config
    if c.obs_mode == "sensors":
        return v.n_inputs + int(v.outputs_of_kind("susp_defl").size)
    if c.obs_mode == "full":
        return v.n_states + 2 * c.n_harmonics * v.n_tracks
    if c.obs_mode == "preview":
        return v.n_states + c.preview_offsets.size * v.n_tracks
    return v.n_states + (v.n_contacts if c.road_in_state_obs else 0)
