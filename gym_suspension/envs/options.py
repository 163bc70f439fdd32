"""The options every environment of the package shares, and their limits.

:class:`SuspensionConfig` holds and checks the road, speed, time step, force limit,
observation mode, cost, preview, sensor-noise, domain-randomisation and bump-stop options
of every env; each env's configuration derives from it and adds its vehicle's own
(:class:`~gym_suspension.envs.config.VehicleConfig`, the family's;
:class:`~gym_suspension.envs.quarter_config.EnvConfig`, ``QuarterCar-v0``'s).
:func:`make_config` builds one from keyword arguments, refusing unknown ones by name.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.physics.cost import CostWeights
from gym_suspension.road.random_phase import (
    ROAD_STANDARDS,
    harmonic_amplitudes,
    harmonic_frequencies,
    road_classes,
)
from gym_suspension.validation import flag, integer, real_number

FloatArray = npt.NDArray[np.float64]


OBS_MODES = ("state", "preview", "full", "sensors")
OBS_LIMIT = 50.0
"""Observations of ``state``, ``preview`` and ``sensors`` are clipped to +/- this bound."""

DEFAULT_MAX_FORCE = 2000.0
"""Default actuator limit (N). On paper grade D roads at 20 m/s the clairvoyant optimum
peaks near 600 N and every analytic baseline below 1000 N, so none saturates there, while
the action keeps a useful resolution for learning agents."""

MAX_FORCE_LIMIT = 1e7
"""Largest ``max_force`` taken (N), per actuator: 1000 tonnes-force, thousands of times any
suspension actuator's force, so never a physical limit; with it the cost's squares stay
finite (in float32 too) however long the force is applied."""

OBS_MODE_OPTIONS = {
    "sensor_noise": "sensors",
    "preview_distance": "preview",
    "preview_points": "preview",
}
"""The options that only one observation mode reads; elsewhere they must keep their
defaults (a value given there would have no effect)."""


def force_limit(label: str, value: Any) -> float:
    """``value`` as a force limit in (0, MAX_FORCE_LIMIT] N, or an error naming ``label``.

    A 0-d array is one number (what ``np.asarray`` or a numpy reduction gives).
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    limit = real_number(label, value, low=0.0)
    if limit > MAX_FORCE_LIMIT:
        raise ValueError(
            f"{label} must be <= 1e7 N (far above any suspension actuator; the bound keeps "
            f"the cost finite), got {value!r}"
        )
    return limit


REWARD_SCALE_LIMIT = 1e4
"""Largest ``reward_scale`` taken: 1000 times the default. With every other option inside
its range (x0 and max_force <= 1e7, weights <= :data:`~gym_suspension.physics.quarter_dynamics.
WEIGHT_LIMIT`, bump stops <= 1e8 N/m) a stage cost stays below ~1e33, so a reward stays
below ~1e37: finite in float32 too (an RL library's reward buffer)."""

SIZE_LIMITS = {"n_harmonics": 20_000, "preview_points": 1_000}
"""Largest road harmonics and preview intervals taken: 100 and 50 times the defaults, far
finer than any road spectrum or preview needs, small enough that the per-harmonic and
per-point tables fit in memory."""

MAX_EPISODE_STEPS = 10_000_000
"""Longest episode taken (steps, ``road_length / (speed dt)``): every per-step road table of
an episode is built at reset."""

PREVIEW_DISTANCE_LIMIT = 1e4
"""Largest ``preview_distance`` taken (m): 10 km, 500 times the default."""

PREVIEW_SPACING_MIN = 1e-6
"""Smallest spacing of the preview points taken, ``preview_distance / preview_points`` (m):
a micrometre, far below any road feature; a finer one would be rounding (at 5e-324 m it
is zero and the points coincide)."""


@dataclass(frozen=True)
class SuspensionConfig:
    """The options every env of the package shares, checked once; defaults reproduce the
    paper's Section 4 (grade D road at 20 m/s, 400 m, 200 harmonics, dt = 0.01 s).

    ``params`` is the vehicle's parameter set; each env's configuration
    (:class:`~gym_suspension.envs.config.VehicleConfig` for the family,
    :class:`~gym_suspension.envs.quarter_config.EnvConfig` for ``QuarterCar-v0``) says which
    class it takes and what it derives from it. See the environment docstrings for the
    meaning and units of each field.
    """

    params: Any = None
    road_standard: str = "paper"
    road_class: str = "D"
    speed: float = 20.0
    road_length: float = 400.0
    n_harmonics: int = 200
    dt: float = 0.01
    max_force: float = DEFAULT_MAX_FORCE
    obs_mode: str = "state"
    cost_weights: CostWeights = field(default_factory=CostWeights)
    reward_scale: float = 10.0
    preview_distance: float = 20.0
    preview_points: int = 20
    sensor_noise: tuple[float, float] = (0.0, 0.0)
    param_ranges: Mapping[str, tuple[float, float]] | None = None
    rattle_space: float = 0.08
    terminate_on_bump_stop: bool = False
    terminate_on_liftoff: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        self._check_params()
        self._check_road_options()
        self._check_episode_length()
        self._check_max_force()
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {self.obs_mode!r}")
        self._check_cost_options()
        self._check_preview_options()
        self._check_sensor_noise()
        self._check_obs_mode_options()
        set_(self, "param_ranges", self._checked_ranges(self.param_ranges))
        set_(self, "rattle_space", real_number("rattle_space", self.rattle_space, low=0.0))
        for name in ("terminate_on_bump_stop", "terminate_on_liftoff"):
            set_(self, name, flag(name, getattr(self, name)))

    def _check_road_options(self) -> None:
        """Check the road (standard, class, harmonics), the speed and the time step."""
        set_ = object.__setattr__
        if self.road_standard not in ROAD_STANDARDS:
            raise ValueError(
                f"road_standard must be one of {ROAD_STANDARDS}, got {self.road_standard!r}"
            )
        road_classes(self.road_standard)  # validated together with road_class below
        if self.road_class not in road_classes(self.road_standard):
            raise ValueError(
                f"road_class for road_standard={self.road_standard!r} must be one of "
                f"{road_classes(self.road_standard)}, got {self.road_class!r}"
            )
        set_(self, "speed", real_number("speed", self.speed, low=0.0))
        if self.speed > 100.0:
            raise ValueError(f"speed must be <= 100 m/s, got {self.speed!r}")
        set_(self, "road_length", real_number("road_length", self.road_length, low=0.0))
        n_harmonics = integer(
            "n_harmonics", self.n_harmonics, low=1, high=SIZE_LIMITS["n_harmonics"]
        )
        set_(self, "n_harmonics", n_harmonics)
        set_(self, "dt", real_number("dt", self.dt, low=0.0))
        if self.dt > 0.1:
            raise ValueError(f"dt must be <= 0.1 s, got {self.dt!r}")

    def _check_cost_options(self) -> None:
        """Check the cost weights (a CostWeights or a dict of its fields) and the reward scale."""
        set_ = object.__setattr__
        weights = self.cost_weights
        if isinstance(weights, Mapping):
            allowed = [f.name for f in dataclasses.fields(CostWeights)]
            unknown = sorted(set(weights) - set(allowed))
            if unknown:
                raise ValueError(f"unknown cost_weights key(s) {unknown}; allowed: {allowed}")
            weights = CostWeights(**weights)
        if not isinstance(weights, CostWeights):
            raise TypeError(f"cost_weights must be a CostWeights or a dict, got {weights!r}")
        set_(self, "cost_weights", weights)
        set_(self, "reward_scale", real_number("reward_scale", self.reward_scale, low=0.0))
        if self.reward_scale > REWARD_SCALE_LIMIT:
            raise ValueError(
                f"reward_scale must be <= 1e4 (the bound keeps the reward finite), got "
                f"{self.reward_scale!r}"
            )

    def _check_preview_options(self) -> None:
        """Check the preview distance and number of preview intervals."""
        set_ = object.__setattr__
        set_(
            self,
            "preview_distance",
            real_number("preview_distance", self.preview_distance, low=0.0),
        )
        if self.preview_distance > PREVIEW_DISTANCE_LIMIT:
            raise ValueError(f"preview_distance must be <= 1e4 m, got {self.preview_distance!r}")
        points = integer("preview_points", self.preview_points, low=1,
                          high=SIZE_LIMITS["preview_points"])  # fmt: skip
        set_(self, "preview_points", points)
        if self.preview_distance / points < PREVIEW_SPACING_MIN:
            raise ValueError(
                f"preview_distance / preview_points (the spacing of the preview points) must be "
                f">= 1e-6 m, got preview_distance={self.preview_distance!r} with "
                f"preview_points={points}"
            )

    def _check_sensor_noise(self) -> None:
        """Check the sensor noise: one std for both readings or a pair, each >= 0."""
        noise = self.sensor_noise
        if isinstance(noise, (int, float)) and not isinstance(noise, bool):
            noise = (noise, noise)
        if not isinstance(noise, (tuple, list)) or len(noise) != 2:
            raise TypeError(
                "sensor_noise must be a pair (body_acc std in m/s^2, susp_defl std in m), "
                f"got {self.sensor_noise!r}"
            )
        noise = tuple(real_number("sensor_noise", v, low=0.0, strict=False) for v in noise)
        object.__setattr__(self, "sensor_noise", noise)

    def _check_episode_length(self) -> None:
        """One pass over the road, ``road_length / (speed dt)``, is 1 to 1e7 steps."""
        per_step = self.speed * self.dt  # m; 0.0 when a tiny speed and dt underflow
        steps = self.road_length / per_step if per_step > 0.0 else math.inf
        ratio = f"{self.road_length!r} / ({self.speed!r} * {self.dt!r})"
        given = f"road_length / (speed * dt) = {ratio}"
        if steps < 1.0:
            raise ValueError(f"road_length / (speed * dt) must be >= 1 step, got {ratio}")
        # The float test first: n_episode_steps cannot round an infinite count.
        if steps > 2.0 * MAX_EPISODE_STEPS or self.n_episode_steps > MAX_EPISODE_STEPS:
            raise ValueError(
                f"an episode of {steps:.4g} steps ({given}) is too long (at most 1e7 steps); "
                "shorten road_length or increase speed or dt"
            )

    def _check_params(self) -> None:
        """Set and check ``params`` (each env's configuration says which class it takes)."""
        raise NotImplementedError(f"{type(self).__name__} does not say which params it takes")

    def _check_max_force(self) -> None:
        object.__setattr__(self, "max_force", force_limit("max_force", self.max_force))

    def _check_obs_mode_options(self) -> None:
        """Refuse an option of another observation mode unless it keeps its default: the
        env would ignore it (e.g. sensor noise with the exact state observed)."""
        for name, mode in OBS_MODE_OPTIONS.items():
            value, default = getattr(self, name), getattr(SuspensionConfig, name)
            if self.obs_mode != mode and value != default:
                raise ValueError(
                    f"{name} is an option of obs_mode={mode!r}; got {name}={value!r} with "
                    f"obs_mode={self.obs_mode!r} (leave it at its default {default!r})"
                )

    def _check_drawn(self, params: Any) -> None:
        """Raise a ValueError if an episode could not be built with ``params`` (a draw)."""

    def _checked_ranges(self, ranges: Any) -> dict[str, tuple[float, float]] | None:
        if ranges is None:
            return None
        if not isinstance(ranges, Mapping):
            raise TypeError(
                f"param_ranges must be a dict field -> (low, high) or None, got {ranges!r}"
            )
        allowed = type(self.params).field_names()
        checked: dict[str, tuple[float, float]] = {}
        for name, bounds in ranges.items():
            if name not in allowed:
                raise ValueError(
                    f"param_ranges key {name!r} is not a parameter; allowed: {allowed}"
                )
            if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
                raise TypeError(f"param_ranges[{name!r}] must be (low, high), got {bounds!r}")
            low = real_number(f"param_ranges[{name!r}] low", bounds[0])
            high = real_number(f"param_ranges[{name!r}] high", bounds[1])
            if low > high:
                raise ValueError(f"param_ranges[{name!r}] needs low <= high, got {bounds!r}")
            # Validate both ends with the parameter's own rules (e.g. masses > 0).
            try:
                for end in (low, high):
                    self._check_drawn(self.params.replace(**{name: end}))
            except ValueError as e:
                raise ValueError(f"param_ranges[{name!r}] = {bounds!r}: {e}") from e
            checked[name] = (low, high)
        return checked or None

    # ----- derived quantities -------------------------------------------------------------
    @property
    def n_episode_steps(self) -> int:
        """Steps per episode: one pass over the road, ``road_length / (speed dt)``."""
        steps = self.road_length / (self.speed * self.dt)
        nearest = round(steps)
        return int(nearest if abs(steps - nearest) < 1e-9 * steps else math.floor(steps))

    @property
    def episode_duration(self) -> float:
        return self.n_episode_steps * self.dt

    @cached_property
    def frequencies(self) -> FloatArray:
        return harmonic_frequencies(self.speed, self.road_length, self.n_harmonics)

    @cached_property
    def amplitudes(self) -> FloatArray:
        return harmonic_amplitudes(
            self.road_standard, self.road_class, self.road_length, self.n_harmonics
        )

    @cached_property
    def preview_offsets(self) -> FloatArray:
        """Time offsets (s) of the preview points at distances 0, d, 2d, ..., preview_distance."""
        distances = np.linspace(0.0, self.preview_distance, self.preview_points + 1)
        return distances / self.speed

    @cached_property
    def road_rms(self) -> float:
        return float(np.sqrt(0.5 * np.sum(self.amplitudes**2)))

    def draw_params(self, rng: np.random.Generator) -> Any:
        """Parameters of one episode: nominal, with ``param_ranges`` fields drawn uniformly."""
        if not self.param_ranges:
            return self.params
        changes = {name: rng.uniform(low, high) for name, (low, high) in self.param_ranges.items()}
        return self.params.replace(**changes)


def make_config(
    kwargs: Mapping[str, Any],
    owner: str,
    config_class: type[SuspensionConfig],
    **fixed: Any,
) -> SuspensionConfig:
    """Build a ``config_class`` of ``kwargs``, rejecting unknown keywords by name.

    The error begins in Python's own words (``<owner>() got an unexpected keyword argument
    'x'``) because RL libraries match that text: TorchRL's ``GymEnv`` passes ``frameskip``
    and drops it when the TypeError says so. What is allowed follows. ``fixed`` are fields
    the env sets itself (a vehicle env's ``vehicle``), which users cannot pass.
    """
    cls = config_class
    allowed = [f.name for f in dataclasses.fields(cls) if f.name not in fixed]
    unknown = [name for name in kwargs if name not in allowed]
    if unknown:
        more = f" (and {', '.join(map(repr, unknown[1:]))})" if len(unknown) > 1 else ""
        raise TypeError(
            f"{owner}() got an unexpected keyword argument {unknown[0]!r}{more}; allowed: {allowed}"
        )
    return cls(**kwargs, **fixed)
