"""Checks of what users pass to the envs (reset options, actions) and the info keys."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from gym_suspension.envs.reset_road import wrong_road_kind
from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.road.tracks import TrackRoads
from gym_suspension.validation import short_repr

FloatArray = npt.NDArray[np.float64]
RESET_OPTIONS = ("x0", "road", "road_seed", "reset_mask")
INFO_KEYS = (
    "time",
    "body_acc",
    "susp_defl",
    "tire_defl",
    "force",
    "road_height",
    "road_velocity",
    "cost",
    "bump_stop",
    "tire_liftoff",
)
"""The single env's info keys: the vector env's info holds one (num_envs,) array each."""

X0_LIMIT = 1e7
"""Largest magnitude of an entry of the reset option ``x0`` (SI: m, rad, m/s, rad/s, and N
for the lag actuator's force states, which this also allows up to the largest
``max_force``). Far beyond any physical state of a vehicle, yet the squares in the cost stay
finite (in float32 too) on every vehicle, with bump stops or a lag."""

NUM_ENVS_LIMIT = 2**20
"""Largest ``num_envs`` of a vector env: a fixed cap, not an estimate of the memory. At the
defaults (2000 steps) one car's road tables take 0.25-0.7 MB (quarter to tracked vehicle),
so 2**20 cars already need 250-700 GB; a larger number can only fail in numpy's
allocations, with a MemoryError that names no argument."""


def check_x0(value: Any, n_states: int, num_envs: int | None = None) -> FloatArray:
    """The reset option ``x0`` as a float array, or a clear error.

    ``(n_states,)`` for the single env; for a vector env of ``num_envs`` cars also one
    state per car, ``(num_envs, n_states)``. Every entry finite with ``|x| <=``
    :data:`X0_LIMIT`: TypeError for what is not numbers, ValueError for the rest.
    """
    shapes = [(n_states,)] if num_envs is None else [(n_states,), (num_envs, n_states)]
    allowed = (
        f"{n_states} finite numbers (SI state), shape {' or '.join(map(str, shapes))}, each "
        f"|x0| <= {X0_LIMIT:.0e}".replace("e+0", "e")
    )
    try:
        # Strings and bools are not numbers here, although numpy would convert them.
        if np.asarray(value).dtype.kind not in "iufO":
            raise TypeError
        x0 = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise TypeError(f"reset option x0 must be {allowed}, got {short_repr(value)}") from e
    if x0.shape not in shapes:
        got = short_repr(value)
        shape = "" if got.startswith("array of shape") else f" (shape {x0.shape})"
        raise ValueError(f"reset option x0 must be {allowed}, got {got}{shape}")
    if not np.max(np.abs(x0), initial=0.0) <= X0_LIMIT:  # False for NaN too
        raise ValueError(f"reset option x0 must be {allowed}, got {short_repr(value)}")
    return x0


def check_option_keys(options: Any, allowed: Sequence[str]) -> dict[str, Any]:
    """``options`` as a dict ({} for None), or a clear error for a non-dict or unknown key."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict or None, got {options!r}")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(allowed)}")
    return options


def parse_reset_options(
    options: dict[str, Any] | None,
    num_envs: int,
    check_road: Callable[[Any], RoadProfile],
    road_from_seed: Callable[[int], RoadProfile],
    n_states: int = 4,
) -> tuple[FloatArray, list[FloatArray | None], npt.NDArray[np.bool_] | None]:
    """``(x0, phases per car or None, reset_mask or None)`` from the reset options.

    ``x0`` is (n_states,) or (num_envs, n_states); ``road`` a RoadProfile or one (or None)
    per car; ``road_seed`` an int or one (or None) per car; ``reset_mask`` bool (num_envs,).
    """
    n, s = num_envs, n_states
    x0: FloatArray = np.zeros(s)
    roads: list[FloatArray | None] = [None] * n
    if options is None:
        return x0, roads, None
    options = check_option_keys(options, RESET_OPTIONS)
    if options.get("x0") is not None:
        x0 = check_x0(options["x0"], s, n)
    road, seed = options.get("road"), options.get("road_seed")
    if road is not None and seed is not None:
        raise ValueError("give at most one of the reset options 'road' and 'road_seed'")
    if road is not None:
        items = _per_car("road", road, RoadProfile, n)
        roads = [None if r is None else check_road(r).phases for r in items]
    elif seed is not None:
        roads = [None if s is None else road_from_seed(s).phases for s in check_road_seeds(seed, n)]
    mask = options.get("reset_mask")
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(
                f"reset option reset_mask must be a bool array of shape ({n},) with at "
                f"least one True, got {options['reset_mask']!r}"
            )
    return x0, roads, mask


def _per_car(name: str, value: Any, kind: Any, n: int) -> list[Any]:
    if isinstance(value, kind) and not isinstance(value, bool):
        return [value] * n
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != n:
        raise ValueError(
            f"reset option {name} must be one value or a sequence of {n} "
            f"(one per car, None for a random road), got {value!r}"
        )
    return list(value)


def check_actions(actions: npt.ArrayLike, n: int) -> npt.NDArray[Any]:
    """The (n,) view of actions of shape (n, 1) or (n,), or a clear error."""
    if type(actions) is np.ndarray and actions.shape == (n, 1) and actions.dtype.kind == "f":
        a = actions.reshape(n)
    else:
        try:
            arr = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise TypeError(
                f"actions must be a number array of shape ({n}, 1), got {actions!r}"
            ) from e
        if arr.shape not in ((n, 1), (n,)):
            raise ValueError(f"actions must have shape ({n}, 1), got shape {arr.shape}")
        a = arr.reshape(n)
    # a.a is one fast call and is NaN or inf whenever an entry is (or when huge finite
    # entries overflow): only then look for the culprits.
    if not math.isfinite(a.dot(a)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"actions must be finite; car(s) {bad[:8].tolist()} got {a[bad[:8]]}")
    return a


def check_vector_args(
    num_envs: Any,
    render_mode: Any,
    autoreset_mode: Any,
    allowed: Sequence[AutoresetMode] = tuple(AutoresetMode),
) -> tuple[int, AutoresetMode]:
    """``(num_envs, autoreset mode)`` of a vector env, or a clear error."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise TypeError(f"num_envs must be an int, got {num_envs!r}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    if num_envs > NUM_ENVS_LIMIT:
        raise ValueError(
            f"num_envs must be <= 2**20 = {NUM_ENVS_LIMIT} (a fixed cap, not a memory estimate: "
            f"at the defaults 2**20 cars' road tables already need ~250 GB), got {num_envs}"
        )
    if render_mode is not None:
        raise ValueError(
            f"the vector env does not render (got render_mode={render_mode!r}); "
            "render a single env from gym.make instead"
        )
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError:
        mode = None
    if mode not in allowed:
        raise ValueError(
            f"autoreset_mode must be one of {[m.value for m in allowed]}, got {autoreset_mode!r}"
        )
    return int(num_envs), mode


def check_road_seed(road_seed: Any, name: str = "road_seed") -> int:
    """``road_seed`` as an int >= 0 (the seed of a reproducible road), or a clear error."""
    if isinstance(road_seed, bool) or not isinstance(road_seed, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {short_repr(road_seed)}")
    if road_seed < 0:
        raise ValueError(f"{name} must be >= 0, got {road_seed!r}")
    return int(road_seed)


def check_road_seeds(road_seed: Any, num_envs: int) -> list[int | None]:
    """The vector envs' reset option ``road_seed``: one seed per car (None: a random road).

    One int for every car, or a sequence of ``num_envs`` ints or None; each seed checked
    as the single env checks its own (:func:`check_road_seed`).
    """
    if isinstance(road_seed, (int, np.integer)):  # bools too: refused by check_road_seed
        return [check_road_seed(road_seed)] * num_envs
    per_car = isinstance(road_seed, Sequence) and not isinstance(road_seed, str)
    if not per_car or len(road_seed) != num_envs:
        raise ValueError(
            f"reset option road_seed must be one int or a sequence of {num_envs} (one per "
            f"car: an int >= 0, or None for a random road), got {short_repr(road_seed)}"
        )
    return [None if s is None else check_road_seed(s, f"road_seed[{i}]")
            for i, s in enumerate(road_seed)]  # fmt: skip


def chosen_road(
    options: dict[str, Any], check_road: Callable[[Any], Any], road_from_seed: Callable[[int], Any]
) -> Any:
    """The road the reset options ``road`` or ``road_seed`` ask for (at most one), else None."""
    road, seed = options.get("road"), options.get("road_seed")
    if road is not None and seed is not None:
        raise ValueError("give at most one of the reset options 'road' and 'road_seed'")
    if road is not None:
        return check_road(road)
    if seed is not None:
        return road_from_seed(seed)
    return None


def check_track_road(road: Any, config: Any, n_tracks: int, remedy: str) -> Any:
    """The reset option ``road`` of a vehicle env, checked: a ``TrackRoads`` with the env's
    number of tracks, frequencies and amplitudes (``config``'s); ``remedy`` says how to get
    one (the env's ``road_from_seed``)."""
    if not isinstance(road, TrackRoads):
        raise wrong_road_kind(road)
    if road.n_tracks != n_tracks or not (
        np.allclose(road.frequencies, config.frequencies, rtol=1e-12, atol=0.0)
        and np.allclose(road.amplitudes, config.amplitudes, rtol=1e-12, atol=0.0)
    ):
        raise ValueError(
            f"reset option road must have {n_tracks} track(s) and this env's "
            f"frequencies and amplitudes; use {remedy}"
        )
    return road
