"""The vehicles' step functions: compiled (``physics/_kernel.c``) or, without it, numpy.

Both come from one :class:`~gym_suspension.physics.discrete.VehicleModel`:
:func:`kernel_constants` hands its matrices to the compiled step, and
:class:`PythonScalarStep` runs :func:`gym_suspension.physics.step.vehicle_step` behind the
same interface (``step(action)``, ``get_state()``, ``set_state(x, k, u)``), so the env does
not know which one it holds. The tests hold them equal.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.options import OBS_LIMIT
from gym_suspension.physics.discrete import VehicleInputs, VehicleModel
from gym_suspension.physics.piecewise import piecewise_vehicle_step
from gym_suspension.physics.step import vehicle_step

try:
    from gym_suspension.physics import _kernel as compiled
except ImportError:  # no compiler at install time: the numpy step below
    compiled = None

FloatArray = npt.NDArray[np.float64]
THREADS_VARIABLE = "GYM_SUSPENSION_THREADS"


def default_threads(environ: Mapping[str, str] | None = None) -> int:
    """Threads the compiled vector step may use for 1024 or more vehicles: 1 or 2.

    ``GYM_SUSPENSION_THREADS=2`` asks for a second thread; by default, or with ``1``, the
    step runs on the calling thread. Two threads pay only where a second core is free and
    stays free: a helper thread that the host preempts holds up the step it works on.
    """
    environ = os.environ if environ is None else environ
    given = environ.get(THREADS_VARIABLE)
    if given is None or given.strip() == "":
        return 1
    if given.strip() not in ("1", "2"):
        raise ValueError(f"{THREADS_VARIABLE} must be 1 or 2, got {given!r}")
    return int(given)


WIDTH_VARIABLE = "GYM_SUSPENSION_VECTOR_WIDTH"


def forced_width(environ: Mapping[str, str] | None = None) -> int | None:
    """The compiled step's vector width asked for by ``GYM_SUSPENSION_VECTOR_WIDTH``.

    512, 256 or 128 (bits) runs the blocks of vehicles at that width instead of the widest
    this CPU has; CI runs the suite's bit-for-bit tests at each width, so a result that
    held at one width only would fail there. Unset or empty: None (the widest).
    """
    environ = os.environ if environ is None else environ
    given = environ.get(WIDTH_VARIABLE, "").strip()
    if given == "":
        return None
    if given not in ("512", "256", "128"):
        raise ValueError(f"{WIDTH_VARIABLE} must be 512, 256 or 128, got {given!r}")
    return int(given)


if compiled is not None:
    compiled.threads(default_threads())
    _width = forced_width()
    if _width is not None:
        compiled.vector_width(_width)  # ValueError if this CPU cannot run it


CACHE_LINE = 64
"""Bytes the compiled step's vectors span (8 doubles): its arrays start at multiples of it."""


Shape = int | tuple[int, ...]


def aligned_empty(shape: Shape, dtype: npt.DTypeLike = np.float64) -> npt.NDArray[Any]:
    """An uninitialised C-ordered array whose data starts at a multiple of :data:`CACHE_LINE`.

    numpy's allocations are 16-byte aligned, so each 64-byte vector the compiled step loads
    from them (the state, the forces, the road tables) spans two cache lines; aligned, the
    step of 4096 full cars takes about 10 % less time (AMD EPYC). The array is a view of a
    slightly larger buffer; it behaves as any other array.
    """
    dtype = np.dtype(dtype)
    dims = (shape,) if isinstance(shape, int) else tuple(shape)
    size = math.prod(dims) * dtype.itemsize
    buffer = np.empty(size + CACHE_LINE, dtype=np.uint8)
    start = -buffer.ctypes.data % CACHE_LINE
    return buffer[start : start + size].view(dtype).reshape(dims)


def aligned_zeros(shape: Shape, dtype: npt.DTypeLike = np.float64) -> npt.NDArray[Any]:
    """:func:`aligned_empty`, filled with zeros."""
    out = aligned_empty(shape, dtype)
    out.fill(0)
    return out


def kernel_constants(model: VehicleModel, config: VehicleConfig) -> dict[str, Any]:
    """The compiled step's constants: sizes, matrices (C order, float64) and scalars."""
    v = model.vehicle
    t = v.tire
    susp = v.outputs_of_kind("susp_defl")

    def flat(a: npt.ArrayLike) -> FloatArray:
        return np.ascontiguousarray(a, dtype=np.float64).ravel()

    return {
        "n": v.n_states,
        "m": v.n_inputs,
        "q": v.n_contacts,
        "p": v.n_outputs,
        "ns": susp.size,
        "road": int(v.senses_road_height or np.any(t.Th)),
        "Ad": flat(model.Ad),
        "Bd": flat(model.Bd),
        "C": flat(v.C),
        "Du": flat(v.Du),
        "Dr": flat(v.Dr),
        "W": flat(model.W),
        "Tx": flat(t.Tx),
        "Th": flat(t.Th),
        "Tv": flat(t.Tv),
        "static_load": flat(t.static_load),
        "inv_scale": flat(1.0 / config.vehicle_rms["states"]),
        "max_force": flat(config.max_forces),
        "susp_rows": flat(susp),
        "force_weight": float(model.weights.force),
        "reward_scale": float(config.reward_scale),
        "rattle": float(config.rattle_space),
        "limit": float(OBS_LIMIT),
        "inv_road_rms": 1.0 / config.road_rms,
        "road_obs": int(config.road_in_state_obs),
        # Actuator lag: info's force is the force states, the command has its own key.
        "lag": int(config.actuator == "lag"),
    }


def coerce_action(m: int) -> Callable[[Any], FloatArray]:
    """The slow path of action checking: any array-like to (m,) float64, or a clear error."""

    def coerce(action: Any) -> FloatArray:
        wrong = TypeError(f"action must be a number array of shape ({m},), got {action!r}")
        if action is None or isinstance(action, (str, bytes)):
            raise wrong  # numpy would make NaN or a string array of them
        try:
            a = np.asarray(action)
        except (TypeError, ValueError) as e:
            raise wrong from e
        if a.dtype.kind not in "biuf":
            raise TypeError(
                f"action must be a number array of shape ({m},), got dtype {a.dtype}: {action!r}"
            )
        a = a.astype(np.float64)
        if a.shape == () and m == 1:
            a = a.reshape(1)
        if a.shape != (m,):
            raise ValueError(f"action must have shape ({m},), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        return np.ascontiguousarray(a)

    return coerce


class PythonScalarStep:
    """The single env's step on the numpy reference step (when nothing is compiled)."""

    def __init__(self, model: VehicleModel, config: VehicleConfig, inputs: VehicleInputs,
                 observe: Callable[[], npt.NDArray[np.float32]] | None,
                 road: Any = None) -> None:  # fmt: skip
        v = model.vehicle
        self._model, self._config, self._inputs, self._observe = model, config, inputs, observe
        # Bump stops / unilateral tyres: the exact event-driven step on the episode's road.
        self._road = None
        if config.piecewise is not None:
            if road is None:
                raise ValueError("the nonlinear elements' step needs the episode's road")
            phases = np.reshape(road.phases, (v.n_tracks, -1))
            self._road = config.piecewise.road(config.amplitudes, phases)
        self._coerce = coerce_action(v.n_inputs)
        self._outputs = v.outputs
        self._inv_scale = 1.0 / config.vehicle_rms["states"]
        self._max_forces = config.max_forces
        self._x = np.zeros(v.n_states)
        self._u = np.zeros(v.n_inputs)
        self._k = 0

    def get_state(self) -> tuple[FloatArray, int, FloatArray]:
        return self._x.copy(), self._k, self._u.copy()

    def set_state(self, x: npt.ArrayLike, k: int, u: npt.ArrayLike) -> None:
        T = self._config.n_episode_steps
        if not 0 <= int(k) <= T:  # the compiled step's check
            raise ValueError(f"step index must be in [0, {T}], got {k}")
        self._x = np.array(x, dtype=float)
        self._k = int(k)
        self._u = np.array(u, dtype=float)

    def __call__(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        c, inputs, k = self._config, self._inputs, self._k
        a = self._coerce(action)
        if k >= c.n_episode_steps:
            raise gym.error.ResetNeeded(
                "the episode has ended (truncated at the end of the road); call reset()"
            )
        u = np.clip(a, -1.0, 1.0) * self._max_forces
        r, p = inputs.height[k], inputs.velocity[k]
        args = (self._x[:, None], u[:, None], inputs.disturbance[k][:, None], r[:, None],
                p[:, None])  # fmt: skip
        if self._road is None:
            res = vehicle_step(self._model, *args, c.rattle_space)
        else:
            res = piecewise_vehicle_step(c.piecewise, self._model, [self._road], *args,  # type: ignore[arg-type]
                                         np.array([k]), c.rattle_space)  # fmt: skip
        cost = float(res.cost[0])
        bump, liftoff = bool(res.bump_stop[0]), bool(res.tire_liftoff[0])
        info: dict[str, Any] = {"time": k * c.dt, "cost": cost, **force_info(c, self._x, u)}
        for name, value in zip(self._outputs, res.outputs[:, 0], strict=True):
            info[name] = float(value)
        info.update(road_height=r.copy(), road_velocity=p.copy(), bump_stop=bump,
                    tire_liftoff=liftoff)  # fmt: skip
        self._x, self._u, self._k = res.x_next[:, 0], u, k + 1
        if self._observe is None:
            obs = np.clip(self._x * self._inv_scale, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)
            if c.road_in_state_obs:
                heights = (inputs.height[self._k] / c.road_rms).astype(np.float32)
                obs = np.concatenate([obs, heights])
        else:
            obs = self._observe()
        terminated = (bump and c.terminate_on_bump_stop) or (liftoff and c.terminate_on_liftoff)
        return obs, -c.reward_scale * cost, terminated, self._k >= c.n_episode_steps, info


def force_info(config: VehicleConfig, x: FloatArray, u: FloatArray) -> dict[str, FloatArray]:
    """The info's forces of a step from state ``x`` (n,) with the clipped command ``u`` (m,) N.

    ``force`` is the force applied at the start of the step, as every other info entry
    describes the start of the step: the command for the ideal actuator; with actuator lag
    the force states (the last m of ``x``), and the command is ``force_command``.
    """
    if config.actuator != "lag":
        return {"force": u}
    return {"force": x[-u.size :].copy(), "force_command": u}


SCALAR_INFO_KEYS = ("force", "force_command", "road_height", "road_velocity")
"""The info entries a one-actuator, one-contact step reports as floats with ``scalar_info``
(``force_command`` with actuator lag only)."""


def with_scalar_info(step: Any) -> Any:
    """``step`` with the entries of :data:`SCALAR_INFO_KEYS` as floats, not (1,) arrays.

    The quarter car's info keeps v1's scalar keys (its single actuator's force, its single
    contact's road height and velocity). ``get_state`` and ``set_state`` are the step's.
    """

    def scalar_step(action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        out = step(action)
        info = out[4]
        for key in SCALAR_INFO_KEYS:
            if key in info:
                info[key] = info[key].item()
        return out

    scalar_step.get_state = step.get_state  # type: ignore[attr-defined]
    scalar_step.set_state = step.set_state  # type: ignore[attr-defined]
    return scalar_step


def make_scalar_step(model: VehicleModel, config: VehicleConfig, inputs: VehicleInputs,
                     observe: Callable[[], npt.NDArray[np.float32]] | None,
                     use_compiled: bool = True, scalar_info: bool = False,
                     road: Any = None) -> Any:  # fmt: skip
    """The single env's step of one episode: compiled when available, else numpy.

    With bump stops or unilateral tyres (``config.nonlinear``) always the numpy step, which
    integrates them exactly on ``road`` (the episode's TrackRoads).

    ``scalar_info`` (one actuator and one contact only): see :func:`with_scalar_info`.
    """
    v = model.vehicle
    if scalar_info and (v.n_inputs, v.n_contacts) != (1, 1):
        raise ValueError(
            "scalar_info needs one actuator and one contact, got "
            f"{v.n_inputs} actuators and {v.n_contacts} contacts"
        )
    if config.nonlinear:
        step = PythonScalarStep(model, config, inputs, observe, road)
    elif compiled is None or not use_compiled:
        step = PythonScalarStep(model, config, inputs, observe)
    else:  # the compiled step writes the scalar entries itself
        return _compiled_scalar_step(model, config, inputs, observe, scalar_info)
    return with_scalar_info(step) if scalar_info else step


def _compiled_scalar_step(model: VehicleModel, config: VehicleConfig, inputs: VehicleInputs,
                          observe: Callable[[], npt.NDArray[np.float32]] | None,
                          scalar_info: bool) -> Any:  # fmt: skip
    return compiled.ScalarStep(
        {**kernel_constants(model, config), "scalar_info": int(scalar_info)},
        config.n_episode_steps,
        config.dt,
        config.terminate_on_bump_stop,
        config.terminate_on_liftoff,
        np.ascontiguousarray(inputs.disturbance),
        np.ascontiguousarray(inputs.height),
        np.ascontiguousarray(inputs.velocity),
        tuple(model.vehicle.outputs),
        observe,
        coerce_action(model.vehicle.n_inputs),
        gym.error.ResetNeeded,
    )
